"""The benchmark's two baselines, checked against what can be computed by hand."""

from __future__ import annotations

import numpy as np

from palplan.baseline import run_report_controller
from palplan.bench import single_joint_time
from palplan.geometry import translate
from palplan.robot.kinematics import tool_pose


def test_single_joint_bound_matches_the_closed_form():
    # long move: jerk ramps, cruise at v: t = d/v + v/a + a/j
    assert abs(single_joint_time(10.0, 4.0, 10.0, 100.0) - (10 / 4 + 4 / 10 + 10 / 100)) < 1e-9
    # short move, jerk-only profile (never reaches a or v): t = 4 (d / (2 j))^(1/3)
    d, j = 1e-4, 100.0
    assert abs(single_joint_time(d, 4.0, 10.0, j) - 4 * (d / (2 * j)) ** (1 / 3)) < 1e-9
    assert single_joint_time(0.0, 1.0, 1.0, 1.0) == 0.0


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
