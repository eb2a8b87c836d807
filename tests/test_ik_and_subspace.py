"""IK by the task-function iteration reaches every pose; the level sub-space keeps the tool down."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from palplan.cellfile.pattern import box_tasks
from palplan.collision.world import box_in_tool_frame
from palplan.geometry import rotation_angle, tilt_angle
from palplan.ik.task import task_residual
from palplan.planning.motions import rest_states
from palplan.planning.subspace import level_subspace
from palplan.robot.kinematics import tool_pose


def test_task_function_is_zero_exactly_at_the_target(robot, cell):
    pose = tool_pose(robot, cell.robot.home)
    assert np.allclose(task_residual(pose, pose), 0.0, atol=1e-15)
    moved = pose.copy()
    moved[0, 3] += 0.01
    assert task_residual(pose, moved)[0] == np.float64(pose[0, 3] - moved[0, 3])


def test_ik_reaches_every_grasp_and_slot(robot, cell):
    tasks = box_tasks(cell)
    subspace = level_subspace(cell, robot)
    states = rest_states(cell, robot, subspace, tasks)
    assert [s.kind for s in states] == ["home"] + ["grasp", "release"] * 6 + ["home"]
    offset = box_in_tool_frame(cell)
    for state in states[1:-1]:
        task = tasks[state.box]
        expected = task.pick_pose if state.kind == "grasp" else task.place_pose
        box = tool_pose(robot, state.q) @ offset
        assert np.linalg.norm(box[:3, 3] - expected[:3, 3]) < 1e-6
        angle = rotation_angle(box[:3, :3], expected[:3, :3])
        assert min(angle, abs(np.pi - angle)) < 1e-5  # either yaw of the symmetric box
        assert np.all(state.q >= robot.lower) and np.all(state.q <= robot.upper)


def test_an_extended_line_continues_the_line_straight_up(robot, cell):
    from palplan.planning.approach import extended_line, line_heights, vertical_line
    from palplan.types import VerticalLine

    subspace = level_subspace(cell, robot)
    state = rest_states(cell, robot, subspace, box_tasks(cell))[2]  # release of box 1, on the pallet
    heights = line_heights(0.1, 0.1, 0.01)
    line = VerticalLine(heights, vertical_line(robot, subspace, state.q, state.tool_pose, heights, cell.ik, "l", "c"))
    longer = extended_line(robot, subspace, line, state.tool_pose, 0.05, 0.01, cell.ik, "l", "c")
    assert np.array_equal(longer.points[: len(line.points)], line.points)
    assert np.all(np.diff(longer.heights) > 0) and abs(longer.length - 0.15) < 1e-12
    for h, q in zip(longer.heights, longer.points):
        tip = tool_pose(robot, q)[:3, 3]
        assert np.linalg.norm(tip - (state.tool_pose[:3, 3] + [0.0, 0.0, h])) < 1e-6
        assert subspace.distance(q) < 1e-12


@settings(max_examples=60, deadline=None)
@given(st.floats(-2.9, 2.9), st.floats(-2.0, 0.5), st.floats(-1.5, 2.5), st.floats(-6.0, 6.0))
def test_level_subspace_points_the_tool_straight_down(robot, cell, a1, a2, a3, a6):
    subspace = level_subspace(cell, robot)
    q = subspace.full(np.array([a1, a2, a3, a6]))
    assert tilt_angle(tool_pose(robot, q)[:3, :3], up=False) < 1e-7
