"""The time-law stages on their own: finite differences, the Ruckig follower, TOPP-RA's polytope."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from palplan.timing.retime import ball_polytope
from palplan.timing.smooth import follow_envelope
from palplan.validate.derivatives import fd_acceleration, fd_jerk, fd_velocity


def test_finite_differences_are_exact_on_a_cubic():
    h = 0.004
    t = np.arange(50) * h
    x = (2.0 * t**3 - t**2 + 0.5 * t)[:, None]
    inner = slice(3, -3)
    assert np.allclose(fd_velocity(x, h)[inner, 0], (6 * t**2 - 2 * t + 0.5)[inner], atol=1e-4)
    assert np.allclose(fd_acceleration(x, h)[inner, 0], (12 * t - 2)[inner], atol=1e-9)
    assert np.allclose(fd_jerk(x, h)[4:-4, 0], 12.0, atol=1e-6)


def test_polytope_lies_inside_the_ball():
    normals, factor = ball_polytope()
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(2000, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    # the farthest point of {n.a <= factor} along each direction is within radius 1
    reach = factor / np.max(directions @ normals.T, axis=1)
    assert np.all(reach <= 1.0 + 1e-9)
    assert factor > 0.85  # and it is not needlessly small


def _brakeable(grid, caps, acc):
    """Highest speeds from which every later cap can be met braking at half of acc."""
    out = caps.copy()
    for i in range(len(grid) - 2, -1, -1):
        out[i] = min(out[i], np.sqrt(out[i + 1] ** 2 + acc * (grid[i + 1] - grid[i])))
    return out


@settings(max_examples=25, deadline=None)
@given(st.floats(0.2, 5.0), st.floats(0.05, 3.0), st.floats(1.0, 20.0), st.floats(10.0, 300.0),
       st.integers(0, 10_000))
def test_follower_keeps_its_limits_and_ends_at_rest(length, speed, acc, jerk, seed):
    rng = np.random.default_rng(seed)
    grid = np.linspace(0.0, length, 400)
    caps = speed * (0.3 + 0.7 * rng.random(400))
    envelope = _brakeable(grid, caps, acc)
    assert np.all(envelope <= caps)
    law = follow_envelope(grid, envelope, acc, jerk, 0.004, "test")
    s, sd = law[:, 0], law[:, 1]
    assert abs(s[-1] - length) < 1e-9 and abs(sd[-1]) < 1e-9
    assert np.all(np.diff(s) >= -1e-12)  # never backwards
    h = 0.004
    assert np.max(np.abs(fd_acceleration(s[:, None], h))) <= acc * (1 + 1e-6)
    assert np.max(np.abs(fd_jerk(s[:, None], h))) <= jerk * (1 + 1e-6)
    # under the caps it was given, but for what one jerk ramp can add (a^2 / j) and the floor
    floor = max(1e-3, 0.02 * envelope.max())
    assert np.all(sd <= np.maximum(np.interp(s, grid, caps), floor) + acc * acc / jerk + 1e-9)
