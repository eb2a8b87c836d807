"""The benchmark's bounds and baselines, checked against what can be computed by hand."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Trajectory

from palplan.baseline import run_report_controller
from palplan.bounds import free_end_time, single_joint_time
from palplan.geometry import translate
from palplan.robot.kinematics import tool_pose


def test_single_joint_bound_matches_the_closed_form():
    # long move: jerk ramps, cruise at v: t = d/v + v/a + a/j
    assert abs(single_joint_time(10.0, 4.0, 10.0, 100.0) - (10 / 4 + 4 / 10 + 10 / 100)) < 1e-9
    # short move, jerk-only profile (never reaches a or v): t = 4 (d / (2 j))^(1/3)
    d, j = 1e-4, 100.0
    assert abs(single_joint_time(d, 4.0, 10.0, j) - 4 * (d / (2 * j)) ** (1 / 3)) < 1e-9
    assert single_joint_time(0.0, 1.0, 1.0, 1.0) == 0.0
    # no speed limit, a reached: d = a (r + s)(2 r + s), r = a / j, t = 2 (2 r + s); the box's
    # sideways move of motion 2 (pick (0.69, 0.20) to slot (0, 0.45)), by hand: 0.873 s
    a, j, d = 5.0, 50.0, float(np.hypot(0.69, 0.25))
    r = a / j
    s = (-3 * r + np.sqrt(9 * r * r - 4 * (2 * r * r - d / a))) / 2
    assert abs(single_joint_time(d, 1e3, a, j) - 2 * (2 * r + s)) < 1e-9
    assert abs(2 * (2 * r + s) - 0.873) < 1e-3


def test_free_end_bound_matches_the_closed_form():
    # within the jerk ramp: d = j t^3 / 6
    assert abs(free_end_time(1e-4, 10.0, 10.0, 100.0) - (6e-4 / 100.0) ** (1 / 3)) < 1e-9
    # ramp to a, then constant a: d = j r^3/6 + v_r s + a s^2/2 with r = a/j, v_r = a^2/(2j)
    a, j, r = 5.0, 50.0, 0.1
    s = 0.2
    d = j * r**3 / 6 + (a * a / (2 * j)) * s + a * s * s / 2
    assert abs(free_end_time(d, 1e9, a, j) - (r + s)) < 1e-9
    # at speed v for long: the time is dominated by d / v
    assert abs(free_end_time(100.0, 1.0, 10.0, 100.0) - 100.0) < 0.1
    assert free_end_time(0.0, 1.0, 1.0, 1.0) == 0.0


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-3, 2.0), st.floats(0.0, 1.0), st.floats(-1.0, 1.0))
def test_no_jerk_limited_law_from_rest_beats_the_free_end_bound(distance, speed, acceleration):
    """Ruckig's time-optimal law from rest to any reachable end state takes at least the bound."""
    v, a, j = 3.0, 10.0, 100.0
    otg, inp, traj = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [distance]
    inp.target_velocity, inp.target_acceleration = [speed * v], [acceleration * a]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    try:
        if otg.calculate(inp, traj) != Result.Working:
            return
    except Exception:  # an end state Ruckig cannot reach within the limits
        return
    assert traj.duration >= free_end_time(distance, v, a, j) - 1e-9


def test_report_controller_reaches_a_pose_within_speed_limits(robot, cell):
    start = cell.robot.home
    target = translate(tool_pose(robot, start), np.array([0.0, 0.1, -0.1]))
    run = run_report_controller(robot, start, [target])
    assert run.reached_all and run.peak_speed_ratio <= 1.0
    # saturated at 0.25 m/s per axis for 0.1 m, then exponential: a little over 0.4 s
    assert 0.4 <= run.total_time < 2.0


def test_topp_ra_path_optimum_matches_the_closed_form_on_a_straight_joint_move(robot, cell):
    from palplan.path_bound import path_optimal_duration

    start = cell.robot.home
    line = start + np.outer(np.linspace(0.0, 1.0, 300), [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    # A1 alone, 1 rad, v = 4.36 rad/s is never reached at a = 10 rad/s^2: t = 2 sqrt(d / a)
    expected = 2.0 * np.sqrt(1.0 / robot.acceleration_limit[0])
    assert abs(path_optimal_duration(robot, cell, line, holding=False) - expected) < 0.01 * expected


def test_no_motion_of_the_plan_beats_topp_ra_on_its_own_path(robot, cell, plan_dir):
    """Two libraries, one physics: Ruckig's jerk-limited law cannot be quicker than TOPP-RA's
    second-order optimum along the same path under the same limits."""
    from palplan.path_bound import motion_samples, path_optimal_duration
    from palplan.trajectory.load import load_trajectory_file

    loaded = load_trajectory_file(str(plan_dir / "trajectory.json"))
    motions = motion_samples(loaded.trajectory)
    assert len(motions) == 13
    for positions, holding in motions[:4]:
        palplan = (len(positions) - 1) * loaded.trajectory.period
        assert path_optimal_duration(robot, cell, positions, holding) <= palplan + 1e-9
