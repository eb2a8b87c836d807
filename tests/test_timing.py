"""The time-law stages on their own: finite differences, the vertical line's law, Ruckig joins."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory

from palplan.errors import RetimingError
from palplan.timing.fit import clock_reach
from palplan.timing.joins import JointBounds, State, join_vias, via_velocities
from palplan.timing.line import LineBounds, line_law, line_shape, reachable_speed
from palplan.timing.sampled import states_at
from palplan.validate.derivatives import fd_acceleration, fd_jerk, fd_velocity

H = 0.004


def test_finite_differences_are_exact_on_a_cubic():
    t = np.arange(50) * H
    x = (2.0 * t**3 - t**2 + 0.5 * t)[:, None]
    inner = slice(3, -3)
    assert np.allclose(fd_velocity(x, H)[inner, 0], (6 * t**2 - 2 * t + 0.5)[inner], atol=1e-4)
    assert np.allclose(fd_acceleration(x, H)[inner, 0], (12 * t - 2)[inner], atol=1e-9)
    assert np.allclose(fd_jerk(x, H)[4:-4, 0], 12.0, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.01, 1.0), st.floats(0.5, 20.0), st.floats(5.0, 500.0))
def test_reachable_speed_matches_ruckigs_distance_to_that_speed(length, acc, jerk):
    """Independent: Ruckig's velocity interface from rest to the speed covers exactly `length`."""
    v = reachable_speed(length, acc, jerk)
    otg, inp, trajectory = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_velocity, inp.target_acceleration = [v], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v * 2.0], [acc], [jerk]
    assert otg.calculate(inp, trajectory) == Result.Working
    distance = trajectory.at_time(trajectory.duration)[0][0]
    assert abs(distance - length) <= 1e-6 * max(1.0, length)


def _straight_line_shape(length: float) -> tuple[np.ndarray, np.ndarray]:
    heights = np.linspace(0.0, length, 21)
    points = np.outer(heights, [0.0, -1.0, 2.0, 0.0, -1.0, 0.0]) + np.array([0.1, -0.9, 1.0, 0.0, 1.5, 0.2])
    return heights, points


@settings(max_examples=30, deadline=None)
@given(st.floats(0.05, 0.4), st.floats(0.3, 2.0), st.floats(1.0, 10.0), st.floats(10.0, 100.0),
       st.floats(0.0, 1.0), st.booleans())
def test_line_law_keeps_its_bounds_and_ends_where_it_should(length, speed, acc, jerk, fraction, backwards):
    heights, points = _straight_line_shape(length)
    shape = line_shape(heights, points)
    bounds = LineBounds(speed, acc, jerk)
    top = fraction * min(speed, 0.98 * reachable_speed(length, acc, jerk))
    law = line_law(shape, length, bounds, top, backwards, "test")
    t = np.arange(int(np.ceil(law.duration / H)) + 1) * H
    q, qd, _ = law.states(t)
    h = (q[:, 2] - points[0, 2]) / 2.0  # the third joint moves 2 rad per metre of height
    rising = -np.diff(h) if backwards else np.diff(h)
    assert np.all(rising >= -1e-12)  # never back down the line
    start, finish = (length, 0.0) if backwards else (0.0, length)
    assert abs(h[0] - start) < 1e-9 and abs(h[-1] - finish) < 1e-6 + top * H
    # the top is reached at the top speed; the foot at rest
    q_top, qd_top, _ = law.top_state()
    assert np.allclose(q_top, points[-1], atol=1e-9)
    assert abs(abs(qd_top[2]) - 2.0 * top) < 1e-9
    foot = qd[-1] if backwards else qd[0]
    assert np.allclose(foot, 0.0, atol=1e-9)
    # interior samples within the bounds (the ends join other pieces)
    inner = slice(2, -2)
    assert np.max(np.abs(fd_velocity(h[:, None], H)[inner])) <= speed * (1 + 1e-6)
    assert np.max(np.abs(fd_acceleration(h[:, None], H)[inner])) <= acc * (1 + 1e-6)
    assert np.max(np.abs(fd_jerk(h[:, None], H)[3:-3])) <= jerk * (1 + 1e-6)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.08, 0.3), st.floats(0.3, 1.0), st.floats(-0.6, 0.6), st.booleans())
def test_a_line_law_hands_its_top_acceleration_to_the_transit(length, fraction, pull, backwards):
    """With an acceleration at the top, the law ends in (length, speed, acceleration), and the top
    state the transit takes over is the joints' own, read from finite differences of the sampled
    positions of a curved line (q'' = q_hh h'^2 + q_h h'': both terms count)."""
    heights = np.linspace(0.0, length, 21)
    points = (np.array([0.1, -0.9, 1.0, 0.0, 1.5, 0.2]) + np.outer(heights, [0.0, -1.0, 2.0, 0.0, -1.0, 0.3])
              + np.outer(heights**2, [0.0, 3.0, -2.0, 0.0, -1.0, 0.0]))
    shape = line_shape(heights, points)
    speed, acc, jerk = 1.5, 5.0, 50.0
    top = fraction * min(speed, 0.98 * reachable_speed(length, acc, jerk))
    try:
        law = line_law(shape, length, LineBounds(speed, acc, jerk), top, backwards, "test", pull * acc)
    except RetimingError:
        assume(False)  # that state is out of reach within the line (Ruckig says so)
    h_end = law.trajectory.at_time(law.trajectory.duration)
    assert abs(h_end[0][0] - length) < 1e-9 and abs(h_end[1][0] - top) < 1e-9
    assert abs(h_end[2][0] - pull * acc) < 1e-9
    q_top, qd_top, qdd_top = law.top_state()
    # the top is the law's end (rising) or its start (run backwards); a short step, as a jerk phase
    # may end anywhere within the stencil (its error grows with the jerk's jump times the step)
    step = 1e-5
    at = np.array([law.duration - k * step for k in range(4)]) if not backwards else np.arange(4) * step
    q = law.states(at)[0]
    sign = 1.0 if not backwards else -1.0  # differences towards the line's foot
    velocity = sign * (3.0 * q[0] - 4.0 * q[1] + q[2]) / (2.0 * step)
    acceleration = (2.0 * q[0] - 5.0 * q[1] + 4.0 * q[2] - q[3]) / step**2
    assert np.allclose(q[0], q_top, atol=1e-9)
    assert np.allclose(velocity, qd_top, atol=1e-6)
    assert np.allclose(acceleration, qdd_top, atol=5e-3)
    # and within its bounds on the way
    t = np.arange(int(np.ceil(law.duration / H)) + 1) * H
    hd = np.array([law.trajectory.at_time(float(x))[1][0] for x in np.minimum(t, law.duration)])
    hdd = np.array([law.trajectory.at_time(float(x))[2][0] for x in np.minimum(t, law.duration)])
    assert np.all(hd >= -1e-9) and np.all(hd <= speed * (1 + 1e-9)) and np.all(np.abs(hdd) <= acc * (1 + 1e-9))


def test_the_clocks_reach_speeds_each_sample_by_its_most_binding_quantity(cell):
    """At the aim everywhere, nothing to take; an order-n quantity at a fraction f of the aim lets
    its samples run f^(-1/n) times quicker; the clock's range caps both ways."""
    h, aim, (low, high) = cell.motion.sample_period, cell.timing.clock_aim, cell.timing.clock_rate_range
    n = 100
    at_aim = {"joint velocity": np.full(n, aim), "joint acceleration": np.full(n, aim)}
    assert abs(clock_reach(cell, at_aim, n) - n * h) < 1e-12
    slack = {"joint velocity": np.full(n, 0.8 * aim), "joint jerk": np.full(n, 0.8**3 * aim)}
    assert abs(clock_reach(cell, slack, n) - 0.8 * n * h) < 1e-12
    idle = {"joint acceleration": np.zeros(n)}
    assert abs(clock_reach(cell, idle, n) - n * h / high) < 1e-12
    over = {"box jerk": np.full(n, 10.0 * aim)}
    assert abs(clock_reach(cell, over, n) - n * h / low) < 1e-12


BOUNDS = JointBounds(np.array([4.36, 4.36, 4.36, 11.3]), np.array([10.0, 10.0, 10.0, 20.0]),
                     np.array([100.0, 100.0, 100.0, 200.0]))


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    u = float(np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
    return float(np.linalg.norm(x - (a + u * (b - a))))


vias_strategy = st.lists(st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4), min_size=2, max_size=5)


@settings(max_examples=30, deadline=None)
@given(vias_strategy)
def test_stopping_at_every_via_stays_on_the_polyline(raw):
    vias = np.array(raw)
    steps = np.linalg.norm(np.diff(vias, axis=0), axis=1)
    if np.any(steps < 0.05):
        return
    rest = State(vias[0], np.zeros(4), np.zeros(4))
    goal = State(vias[-1], np.zeros(4), np.zeros(4))
    transit = join_vias(rest, goal, vias, np.zeros_like(vias), [BOUNDS] * (len(vias) - 1), "test")
    t = np.linspace(0.0, transit.duration, 400)
    x, _, _ = transit.states(t)
    piece = transit.piece_of(t)
    worst = max(_segment_distance(p, vias[i], vias[i + 1]) for p, i in zip(x, piece))
    assert worst < 1e-7
    assert np.allclose(x[-1], vias[-1], atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(vias_strategy, st.floats(0.1, 1.0))
def test_joins_through_moving_vias_keep_every_joint_limit(raw, fraction):
    vias = np.array(raw)
    if np.any(np.linalg.norm(np.diff(vias, axis=0), axis=1) < 0.3):
        return
    velocities = via_velocities(vias, BOUNDS, fraction)
    rest = State(vias[0], np.zeros(4), np.zeros(4))
    goal = State(vias[-1], np.zeros(4), np.zeros(4))
    try:
        transit = join_vias(rest, goal, vias, velocities, [BOUNDS] * (len(vias) - 1), "test")
    except Exception as exc:  # a join Ruckig cannot synchronise is reported as such, never bent
        assert "Ruckig" in str(exc)
        return
    t = np.arange(int(np.ceil(transit.duration / H)) + 1) * H
    x, xd, _ = transit.states(t)
    # Ruckig keeps its bounds to its own precision (seen: 5.5e-4 of the jerk at a join); the
    # pipeline aims at limit_scale of every limit and measures, so this is within its margin
    tolerance = 1.0 + 1e-3
    assert np.all(np.max(np.abs(fd_velocity(x, H)), axis=0) <= BOUNDS.velocity * tolerance)
    assert np.all(np.max(np.abs(fd_acceleration(x, H)), axis=0) <= BOUNDS.acceleration * tolerance)
    assert np.all(np.max(np.abs(fd_jerk(x, H)), axis=0) <= BOUNDS.jerk * tolerance)
    # every via is passed with its velocity
    for i in range(1, len(transit.pieces)):
        _, v, _ = transit.pieces[i].at_time(0.0)
        assert np.allclose(v, velocities[i], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(vias_strategy, st.data())
def test_each_via_takes_its_own_speed_fraction(raw, data):
    vias = np.array(raw)
    assume(np.all(np.linalg.norm(np.diff(vias, axis=0), axis=1) > 1e-3))
    inner = len(vias) - 2
    assume(inner > 0)
    own = tuple(data.draw(st.lists(st.sampled_from([0.0, 0.15, 0.3, 0.6, 0.9]), min_size=inner, max_size=inner)))
    velocities = via_velocities(vias, BOUNDS, own)
    for i, fraction in enumerate(own, start=1):
        # the same velocity as every via at that fraction: a stop at 0, or at a turn back
        assert np.array_equal(velocities[i], via_velocities(vias, BOUNDS, fraction)[i])
        turn_back = not via_velocities(vias, BOUNDS, 1.0)[i].any()
        assert bool(velocities[i].any()) == (fraction > 0.0 and not turn_back)
    assert not velocities[0].any() and not velocities[-1].any()
    with pytest.raises(ValueError, match="via speed fractions"):
        via_velocities(vias, BOUNDS, own + (0.5,))


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 4), st.integers(0, 2**32 - 1), st.sampled_from(["phase", "time", "none"]))
def test_vectorised_sampling_matches_ruckigs_own_evaluation(dofs, seed, sync):
    """states_at reads Ruckig's profiles (brake pre-phase included: start speeds over the limit)
    and must give what Trajectory.at_time gives, before, inside and past the end."""
    rng = np.random.default_rng(seed)
    otg, inp, trajectory = Ruckig(dofs), InputParameter(dofs), Trajectory(dofs)
    inp.current_position, inp.target_position = rng.uniform(-1, 1, dofs).tolist(), rng.uniform(-1, 1, dofs).tolist()
    inp.current_velocity, inp.target_velocity = rng.uniform(-3, 3, dofs).tolist(), rng.uniform(-1, 1, dofs).tolist()
    inp.current_acceleration = rng.uniform(-5, 5, dofs).tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [2.0] * dofs, [10.0] * dofs, [100.0] * dofs
    inp.synchronization = {"phase": Synchronization.Phase, "time": Synchronization.Time,
                           "none": Synchronization.No}[sync]
    try:
        if otg.calculate(inp, trajectory) != Result.Working:
            return
    except Exception:  # no synchronised profile for this draw
        return
    times = np.linspace(0.0, 1.1 * trajectory.duration, 257)
    expected = np.array([trajectory.at_time(float(t)) for t in times])
    got = np.stack(states_at(trajectory, times), axis=1)
    assert np.max(np.abs(got - expected)) < 1e-12


def test_a_grasps_arrival_counts_the_box_over_its_last_samples_as_the_whole_motion_would(robot, cell):
    """motion_ratios of a motion ending in a grasp, box quantities from its tail only: the same
    last values as from all its samples, zero before them (the validator counts the box from the
    arrival sample, and the differences reaching it)."""
    from types import SimpleNamespace

    from palplan.timing.fit import ARRIVAL_SAMPLES, motion_ratios, peak_ratios

    rng = np.random.default_rng(3)
    q = cell.robot.home + np.cumsum(np.cumsum(rng.normal(0.0, 1e-4, (300, 6)), axis=0), axis=0)
    motion = SimpleNamespace(held=None, end=SimpleNamespace(kind="grasp"))
    got = motion_ratios(robot, cell, q, motion)
    whole = peak_ratios(robot, cell, q, True)
    for name in whole:
        assert len(got[name]) == len(whole[name])
    for name in ("box acceleration", "box jerk"):
        assert np.allclose(got[name][-ARRIVAL_SAMPLES:], whole[name][-ARRIVAL_SAMPLES:], rtol=1e-12, atol=1e-12)
        assert np.all(got[name][:-ARRIVAL_SAMPLES] == 0.0) and np.any(whole[name][:-ARRIVAL_SAMPLES] > 0.0)
    free = motion_ratios(robot, cell, q, SimpleNamespace(held=None, end=SimpleNamespace(kind="release")))
    assert "box jerk" not in free
