"""The new clock (timing/warp.py): the same path on a quicker clock from linear programs, every limit kept."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from palplan.cellfile.pattern import box_tasks
from palplan.collision.fast import FastWorld
from palplan.planning.motions import motion_paths, rest_states
from palplan.planning.subspace import level_subspace
from palplan.robot.kinematics import tool_positions
from palplan.timing.fit import _tip_levers, fit_limits, peak_ratios, setup_candidates
from palplan.timing.warp import _Basis, _knots, _program, _resampled, _solve, new_clock, path_rates, warped
from palplan.validate.derivatives import fd_acceleration, fd_velocity


@pytest.fixture(scope="module")
def held_motion(cell, robot):
    """Motion 2 (box 1 from the conveyor to its slot) and its plain law (stopping at every via)."""
    subspace = level_subspace(cell, robot)
    tasks = box_tasks(cell, 1)
    states = rest_states(cell, robot, subspace, tasks)[:3]
    inflate = cell.motion.clearance_min + cell.planner.padding
    world = FastWorld(cell, robot, inflate, tasks)
    motion = motion_paths(cell, robot, subspace, tasks, states, world, 0.004)[1]
    assert motion.held == 0
    setup = setup_candidates(robot, cell, motion)
    plain = ("planned", (0.0, 0.0), 0.0, (0.0, 0.0))
    timed, law = fit_limits(robot, cell, subspace, motion, motion.transit, plain, setup)
    return timed, law, motion


def test_a_held_transit_starts_within_the_box_limits_through_each_joints_lever(cell, robot, held_motion):
    """The transit's starting bounds of a held motion: each free joint moving alone at its bound
    moves the tool tip at no more than the box's limits. The levers, independently: central
    differences of the tool tip along each free joint of the sub-space, at both line tops."""
    _, _, motion = held_motion
    subspace = level_subspace(cell, robot)
    levers = _tip_levers(robot, (motion.retreat.points[-1], motion.approach.points[-1]))
    measured = np.zeros(4)
    for line in (motion.retreat, motion.approach):
        x = subspace.reduced(line.points[-1])
        for i in range(4):
            step = np.zeros(4)
            step[i] = 1e-6
            tips = tool_positions(robot, subspace.full_many(np.array([x - step, x + step])))
            measured[i] = max(measured[i], float(np.linalg.norm(tips[1] - tips[0])) / 2e-6)
    assert np.allclose(levers, np.maximum(measured, 1e-9), rtol=1e-6, atol=1e-8)
    joint = setup_candidates(robot, cell, motion).transit
    scale = cell.timing.limit_scale
    assert np.all(joint.acceleration * levers <= cell.motion.box_acceleration_max * scale * (1 + 1e-12))
    assert np.all(joint.jerk * levers <= cell.motion.box_jerk_max * scale * (1 + 1e-12))
    assert np.all(joint.acceleration <= robot.acceleration_limit[[0, 1, 2, 5]] * scale)


def test_a_rate_of_one_gives_back_the_same_samples(cell, held_motion):
    timed, law, _ = held_motion
    h = cell.motion.sample_period
    grid = np.arange(len(timed.positions)) * h
    knots = _knots(timed.duration, cell.timing.clock_knot_spacing)
    same, old_times = _resampled(law, timed, BSpline(knots, np.ones(len(knots) - 4), 3), h)
    assert abs(same.duration - timed.duration) < 1e-9
    assert np.allclose(old_times, np.minimum(grid, timed.duration)[: len(old_times)], atol=1e-9)
    assert np.max(np.abs(same.positions - timed.positions[: len(same.positions)])) < 1e-9


def test_the_warped_law_is_quicker_on_the_same_path_within_every_limit(robot, cell, held_motion):
    timed, law, motion = held_motion
    quicker = warped(robot, cell, motion, law, timed)
    assert quicker.duration < timed.duration - 0.05  # the plain law stops at its vias: slack to take
    ratios = peak_ratios(robot, cell, quicker.positions, True)
    assert max(float(np.max(v)) for v in ratios.values()) <= 1.0
    # every warped sample lies on the old law's path (found on a fine grid of old times)
    fine = np.linspace(0.0, timed.duration, 40 * len(timed.positions))
    path, _, _, _ = law.states(fine)
    for q in quicker.positions[:: 7]:
        assert np.min(np.max(np.abs(path - q), axis=1)) < 2e-4  # within the fine grid's spacing
    # the stored rates are the samples' own (as the validator measures them)
    h = cell.motion.sample_period
    inner = slice(2, -2)
    assert np.max(np.abs(fd_velocity(quicker.positions, h) - quicker.velocities)[inner]) < 1e-3
    assert np.max(np.abs(fd_acceleration(quicker.positions, h) - quicker.accelerations)[inner]) < 0.2
    # rest at both ends, spans in order and covering the motion
    assert np.allclose(quicker.velocities[[0, -1]], 0.0) and np.allclose(quicker.positions[-1], timed.positions[-1])
    assert quicker.spans[0][1] == 0.0 and abs(quicker.spans[-1][2] - quicker.duration) < 1e-9


def test_path_rates_match_finite_differences_of_the_tool_positions(robot, held_motion):
    """The tool's velocity and classical acceleration (pinocchio) and its jerk against central
    differences of the forward kinematics of positions alone."""
    timed, law, _ = held_motion
    times = np.linspace(0.05, law.duration - 0.05, 40)
    rates = path_rates(robot, law, times, np.ones(len(times), dtype=bool))
    _, qd, qdd, _ = law.states(times)
    q1, q2, _ = rates.joint
    assert np.allclose(q1, qd) and np.allclose(q2, qdd)
    step = 1e-3
    p = [tool_positions(robot, law.states(times + k * step)[0]) for k in (-2, -1, 0, 1, 2)]
    velocity = (p[3] - p[1]) / (2 * step)
    acceleration = (p[3] - 2 * p[2] + p[1]) / step**2
    jerk = (p[4] - 2 * p[3] + 2 * p[1] - p[0]) / (2 * step**3)
    tool_velocity, tool_acceleration, tool_jerk = rates.tool
    assert np.max(np.abs(tool_velocity - velocity)) < 1e-4
    assert np.max(np.abs(tool_acceleration - acceleration)) < 1e-2
    # the law's jerk is piecewise constant: compare where the stencils see no switch
    close = np.linalg.norm(tool_jerk - jerk, axis=1) < 0.05 * np.maximum(1.0, np.linalg.norm(jerk, axis=1))
    assert np.mean(close) > 0.8


def test_the_clock_keeps_every_bound_at_its_instants(robot, cell, held_motion):
    """The programs' bounds, evaluated exactly on the spline they return (its own derivatives, the
    true jerk with sqrt(b), the box's vectors' norms): each within the aim, so the linearisations
    (the jerk's tangent, the box's frames) err on the safe side."""
    timed, law, _ = held_motion
    clock = _bounded_clock(robot, cell, law, np.full(len(_instants(cell, law)), cell.timing.clock_aim))
    # and it is quicker: somewhere the rate is well above one
    assert np.max(clock(_instants(cell, law))) > 1.2


@settings(max_examples=8, deadline=None)
@given(aim=st.floats(0.8, 1.0), dip_at=st.floats(0.0, 1.0), dip=st.floats(0.82, 1.0))
def test_any_aim_is_kept_at_every_instant(robot, cell, held_motion, aim, dip_at, dip):
    """Aims as the retries make them (one level, lowered further around one instant by up to a
    peak ratio of 1.2), all reachable within the first program's trust region (b >= 1 / trust)."""
    timed, law, _ = held_motion
    times = _instants(cell, law)
    aims = np.full(len(times), aim)
    aims[np.abs(times - dip_at * law.duration) <= cell.timing.clock_knot_spacing] *= dip
    _bounded_clock(robot, cell, law, aims)


def _instants(cell, law):
    return np.append(np.arange(0.0, law.duration, cell.motion.sample_period), law.duration)


def _bounded_clock(robot, cell, law, aims):
    """The clock for these aims, after checking every bound at every instant, exactly."""
    rates = path_rates(robot, law, _instants(cell, law), np.ones(len(_instants(cell, law)), dtype=bool))
    clock = new_clock(robot, cell, rates, law.duration, aims)
    assert clock is not None
    b, db, ddb = (clock(rates.times, nu)[:, None] for nu in range(3))
    low, high = cell.timing.clock_rate_range
    assert np.all(b >= low**2 - 1e-9) and np.all(b <= high**2 + 1e-9)
    aim = aims[:, None] * (1 + 1e-6)
    q1, q2, q3 = rates.joint
    assert np.all(np.abs(q1 * np.sqrt(b)) <= aim * robot.velocity_limit)
    assert np.all(np.abs(q2 * b + 0.5 * q1 * db) <= aim * robot.acceleration_limit)
    assert np.all(np.abs(np.sqrt(b) * (q3 * b + 1.5 * q2 * db + 0.5 * q1 * ddb)) <= aim * robot.jerk_limit)
    p1, p2, p3 = rates.tool
    box_acceleration = np.linalg.norm(p2 * b + 0.5 * p1 * db, axis=1)
    box_jerk = np.linalg.norm(np.sqrt(b) * (p3 * b + 1.5 * p2 * db + 0.5 * p1 * ddb), axis=1)
    assert np.all(box_acceleration <= aim[:, 0] * cell.motion.box_acceleration_max)
    assert np.all(box_jerk <= aim[:, 0] * cell.motion.box_jerk_max)
    return clock


def test_the_next_program_started_from_the_last_basis_reaches_the_same_optimum(robot, cell, held_motion):
    """The second program, re-linearised at the first's answer, starts from the first's final
    basis: the same optimum as solved from nothing, within every one of its bounds."""
    _, law, _ = held_motion
    rates = path_rates(robot, law, _instants(cell, law), np.ones(len(_instants(cell, law)), dtype=bool))
    basis = _Basis.at(_knots(law.duration, cell.timing.clock_knot_spacing), rates.times)
    aim = np.full(len(rates.times), cell.timing.clock_aim)
    first = _program(robot, cell, rates, basis, np.ones(basis.count), aim)
    coefficients, active, warm = _solve(*first)
    gain, rows, right, trust, trust_limits, kept = _program(robot, cell, rates, basis, coefficients, aim)
    cold = _solve(gain, rows, right, trust, trust_limits, kept | active)
    warmed = _solve(gain, rows, right, trust, trust_limits, kept | active, warm)
    assert cold is not None and warmed is not None
    assert abs(gain @ warmed[0] - gain @ cold[0]) <= 1e-9 * abs(gain @ cold[0])
    assert np.all(rows @ warmed[0] <= right + 1e-9 * np.maximum(np.abs(right), 1.0))
    assert np.all(trust @ warmed[0] <= trust_limits + 1e-9)
    assert gain @ warmed[0] < gain @ coefficients  # the second program gains on the first


def test_a_law_that_takes_no_time_keeps_its_clock(cell, robot):
    """No spline spans no time: the new clock is refused (None), not a scipy error."""
    from palplan.timing.warp import new_clock

    assert new_clock(robot, cell, None, 0.0, None) is None
