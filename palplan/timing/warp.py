"""Speed a fitted law up where it has slack, along the very same path.

A candidate's law is timed within every limit, but its bounds are lowered piece by piece for the
worst instant of each piece: elsewhere the box and the joints run well below their limits. This
runs the same path on a new clock u whose rate r = dt/du >= 1 follows the slack: at each old
instant r is what the least-slack quantity allows (speed grows as r, acceleration as r^2, jerk as
r^3), taken as the minimum over a window and smoothed, so that the rate's own change (r' and
r'' add terms to acceleration and jerk) stays small. The new samples are measured like any
other; where one is over a limit the rate is lowered around it and the clock rebuilt. The path
does not change, so the vertical lines stay vertical and the transit stays where it was checked
collision-free.

With t(u) the old time: q_u = q' r, q_uu = q'' r^2 + q' r r_t (r_t = dr/dt).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

from palplan.cellfile.schema import Cell
from palplan.robot.model import RobotModel
from palplan.timing.fit import QUANTITY_ORDER, MotionLaw, TimedMotion, peak_ratios

_MAX_RATE = 1.3  # no faster than this anywhere (1.6 measured the same): the rate's change adds to acceleration and jerk
_WINDOW_S = 0.12  # the slack is taken as its minimum over this window, then smoothed as long
_AIM = 0.9  # of the rate the slack allows
_ATTEMPTS = 8


def warped(robot: RobotModel, cell: Cell, law: MotionLaw, timed: TimedMotion, holding: bool) -> TimedMotion:
    """The quicker law on the same path if one is found within every limit, else `timed`."""
    h = cell.motion.sample_period
    grid = np.arange(len(timed.positions)) * h  # old clock, the samples of `timed`
    allowed = _allowed_rate(peak_ratios(robot, cell, timed.positions, holding), len(grid))
    window = max(3, int(round(_WINDOW_S / h)))
    for _ in range(_ATTEMPTS):
        rate = gaussian_filter1d(minimum_filter1d(allowed, window, mode="nearest"), window / 3.0, mode="nearest")
        rate = np.clip(np.minimum(rate, allowed * 1.02), 1.0, _MAX_RATE)
        candidate, old_times = _resampled(law, timed, grid, rate, h)
        if candidate.duration >= timed.duration - 1e-9:
            return timed
        ratios = peak_ratios(robot, cell, candidate.positions, holding)
        worst = {k: float(np.max(v)) for k, v in ratios.items()}
        if max(worst.values()) <= 1.0:
            return replace(candidate, peak_ratios=worst)
        allowed = _lowered(allowed, ratios, old_times, h, window)
    return timed


def _allowed_rate(ratios: dict[str, np.ndarray], count: int) -> np.ndarray:
    """Per old sample, the rate the least-slack quantity allows."""
    allowed = np.full(count, _MAX_RATE)
    for name, values in ratios.items():
        order = QUANTITY_ORDER[name]
        at = values[1:count + 1] if len(values) == count + 1 else values[:count]  # jerk: between samples
        allowed = np.minimum(allowed, _AIM / np.maximum(at, 1e-9) ** (1.0 / order))
    return np.clip(allowed, 1.0, _MAX_RATE)


def _lowered(allowed: np.ndarray, ratios: dict[str, np.ndarray], old_times: np.ndarray, h: float,
             window: int) -> np.ndarray:
    """The allowed rate cut around every new sample over a limit (mapped back to the old clock)."""
    out = allowed.copy()
    for name, values in ratios.items():
        order = QUANTITY_ORDER[name]
        for index in np.flatnonzero(values > 1.0):
            centre = int(round(old_times[min(index, len(old_times) - 1)] / h))
            lo, hi = max(0, centre - window), min(len(out), centre + window + 1)
            out[lo:hi] = np.maximum(1.0, out[lo:hi] / (values[index] / _AIM) ** (1.0 / order))
    return out


def _resampled(law: MotionLaw, timed: TimedMotion, grid: np.ndarray, rate: np.ndarray, h: float):
    """The law on the new clock u (du = dt / r), sampled every h; and the old time of each sample."""
    spline = CubicSpline(grid, rate, bc_type="clamped")  # r(t): C2, so the jerk stays continuous
    fine = np.linspace(0.0, grid[-1], 8 * len(grid))
    new_clock = np.concatenate([[0.0], np.cumsum(np.diff(fine) / (0.5 * (spline(fine[1:]) + spline(fine[:-1]))))])
    end = float(np.interp(timed.duration, fine, new_clock))
    count = int(math.ceil(end / h - 1e-9)) + 1
    u = np.arange(count) * h
    t = np.minimum(CubicSpline(new_clock, fine)(u), timed.duration)  # C2: no kinks for the jerk to see
    q, qd, qdd, _ = law.states(t)
    r, r_t = spline(t)[:, None], spline(t, 1)[:, None]
    velocities = qd * r
    accelerations = qdd * r * r + qd * r * r_t
    past = u >= end
    velocities[past] = 0.0
    accelerations[past] = 0.0
    spans = tuple((kind, float(np.interp(t0, fine, new_clock)), float(np.interp(t1, fine, new_clock)))
                  for kind, t0, t1 in timed.spans)
    resampled = TimedMotion(positions=q, velocities=velocities, accelerations=accelerations, spans=spans,
                            duration=end, candidate=timed.candidate, attempts=timed.attempts, peak_ratios={})
    return resampled, t
