"""FK against poses computed by hand from the spec's dimensions; Jacobian against finite differences."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from palplan.robot.kinematics import tool_jacobian, tool_pose

# spec: base frame at z 0.30; A2 0.335 up and 0.075 forward; upper arm 0.365; A3 offset 0.090;
# forearm 0.405; flange 0.080; gripper 0.10 (tool frame at its suction face)
BASE_Z, H2, A1A2, UPPER, OFFSET, FOREARM, FLANGE, GRIPPER = 0.30, 0.335, 0.075, 0.365, 0.090, 0.405, 0.080, 0.10


def test_all_zeros_is_the_arm_stretched_forward(robot):
    pose = tool_pose(robot, np.zeros(6))
    expected = [A1A2 + UPPER + FOREARM + FLANGE + GRIPPER, 0.0, BASE_Z + H2 + OFFSET]
    assert np.allclose(pose[:3, 3], expected, atol=1e-12)
    assert np.allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)  # tool z out of the flange, forward


def test_home_points_the_tool_down_above_the_conveyor_side(robot, cell):
    pose = tool_pose(robot, cell.robot.home)
    wrist = np.array([A1A2 + FOREARM, 0.0, BASE_Z + H2 + UPPER + OFFSET])
    assert np.allclose(pose[:3, 3], wrist - [0.0, 0.0, FLANGE + GRIPPER], atol=1e-12)
    assert np.allclose(pose[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_a1_turns_about_minus_z(robot):
    q = np.zeros(6)
    q[0] = np.pi / 2
    pose = tool_pose(robot, q)
    assert pose[1, 3] < -1.0 and abs(pose[0, 3]) < 1e-12  # +A1 swings the arm towards -y


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6))
def test_jacobian_matches_finite_differences(robot, q):
    q = np.array(q)
    jac = tool_jacobian(robot, q)
    h = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        diff = (tool_pose(robot, q + dq)[:3, 3] - tool_pose(robot, q - dq)[:3, 3]) / (2 * h)
        assert np.allclose(jac[:3, j], diff, atol=1e-6)


def test_kuka_home_points_the_tool_forward(robot):
    """KUKA HOME {0, -90, 90, 0, 0, 0} deg: upper arm up, forearm and tool straight forward."""
    pose = tool_pose(robot, np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0]))
    expected = [A1A2 + FOREARM + FLANGE + GRIPPER, 0.0, BASE_Z + H2 + UPPER + OFFSET]
    assert np.allclose(pose[:3, 3], expected, atol=1e-12)
    assert np.allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(q=st.lists(st.floats(-1.5, 1.5), min_size=6, max_size=6))
def test_wrist_reach_is_the_a2_to_wrist_distance_of_a_configuration_with_that_tool_pose(robot, q):
    """For any configuration's tool pose, the wrist point's distance from A2 equals the distance
    between the A2 and A5 joint origins there (forward kinematics), and is within the reach."""
    import pinocchio as pin

    from palplan.robot.kinematics import wrist_reach

    q = np.array(q)
    distance, reach = wrist_reach(robot, tool_pose(robot, q))
    pin.forwardKinematics(robot.model, robot.data, q)
    a2, wrist = robot.data.oMi[2].translation, robot.data.oMi[5].translation
    expected = np.linalg.norm(wrist - a2)
    # no lateral offset: the wrist point's azimuth is -A1 or -A1 + pi, the two turns tried, and the
    # nearer A2 counts; it is this configuration's own when the wrist is on A2's side of the A1 axis
    assert distance <= expected + 1e-9
    if float(np.dot(wrist[:2], a2[:2])) >= 0.0:
        assert abs(distance - expected) < 1e-9
    assert distance <= reach + 1e-9
    assert abs(reach - (UPPER + np.hypot(FOREARM, OFFSET))) < 1e-9  # upper arm + forearm with its offset
