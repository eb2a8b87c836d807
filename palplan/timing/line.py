"""The time law of a vertical line: a jerk-limited height h(t) from rest to a chosen top speed.

The tool point moves straight up (or, run backwards, down), so the box's acceleration and jerk are
exactly h'' and h'''; the joints follow q(h), a spline through the IK points of the line, with
q' = q_h h', q'' = q_hh h'^2 + q_h h''. Ruckig gives the time-optimal h(t) under constant bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory
from scipy.interpolate import CubicSpline

from palplan.errors import RetimingError
from palplan.timing.sampled import states_at


@dataclass(frozen=True)
class LineBounds:
    """Bounds on the height's speed, acceleration and jerk (m/s, m/s^2, m/s^3)."""

    speed: float
    acceleration: float
    jerk: float

    def divided(self, speed: float, acceleration: float, jerk: float) -> LineBounds:
        """The bounds with each divided by its factor (a time stretch k is k, k^2, k^3)."""
        return LineBounds(self.speed / speed, self.acceleration / acceleration, self.jerk / jerk)


@dataclass(frozen=True)
class LineLaw:
    """h(t) from rest at the line's foot to (length, top_speed, top_acceleration); reversed for an
    approach (h'' keeps its sign when time runs backwards)."""

    shape: LineShape  # q(h), h in [0, length]
    trajectory: Trajectory
    length: float
    top_speed: float
    reversed: bool
    top_acceleration: float = 0.0  # h'' at the top (forward time)

    @property
    def duration(self) -> float:
        return float(self.trajectory.duration)

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q', q'' at times t (0 = start of this piece)."""
        t = np.clip(t, 0.0, self.duration)
        local = self.duration - t if self.reversed else t
        h, hd, hdd = (x[:, 0] for x in states_at(self.trajectory, local))
        h = np.clip(h, 0.0, self.length)
        q_h, q_hh = self.shape(h, 1), self.shape(h, 2)
        sign = -1.0 if self.reversed else 1.0
        return (self.shape(h), sign * q_h * hd[:, None], q_hh * (hd * hd)[:, None] + q_h * hdd[:, None])

    def top_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q', q'' where the line meets the transit (its top)."""
        q, q_h, q_hh = self.shape.top
        sign = -1.0 if self.reversed else 1.0
        return q.copy(), sign * q_h * self.top_speed, q_hh * self.top_speed**2 + q_h * self.top_acceleration


@dataclass(frozen=True)
class LineShape:
    """q(h) along a line, a spline through its IK points, with q, q_h, q_hh at its top kept (every
    candidate law joins the transit there)."""

    spline: CubicSpline
    top: tuple[np.ndarray, np.ndarray, np.ndarray]

    def __call__(self, h, nu: int = 0) -> np.ndarray:
        return self.spline(h, nu)


def line_shape(heights: np.ndarray, points: np.ndarray) -> LineShape:
    spline = CubicSpline(heights, points, bc_type="not-a-knot")
    top = float(heights[-1])
    return LineShape(spline, (spline(top), spline(top, 1), spline(top, 2)))


def reachable_speed(length: float, acceleration: float, jerk: float) -> float:
    """The highest speed reached from rest within `length` (ending with zero acceleration)."""
    corner = acceleration**2 / jerk  # speed gained by one jerk-up, jerk-down pair at full acceleration
    # without a constant-acceleration phase the distance is v sqrt(v / j)
    v = (length * math.sqrt(jerk)) ** (2.0 / 3.0)
    if v <= corner:
        return v
    # else v^2/(2a) + v a/(2j) = length
    b = acceleration**2 / jerk
    return (-b + math.sqrt(b * b + 8.0 * acceleration * length)) / 2.0


def line_law(shape: LineShape, length: float, bounds: LineBounds, top: float, reversed_: bool,
             label: str, top_acceleration: float = 0.0) -> LineLaw:
    """Time-optimal h(t) from rest to the top at speed `top` (within reach: see reachable_speed)
    and acceleration `top_acceleration`."""
    otg, inp, trajectory = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [length], [top], [top_acceleration]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [bounds.speed], [bounds.acceleration], [bounds.jerk]
    inp.min_velocity = [0.0]  # straight up, never back
    inp.synchronization = Synchronization.Time
    try:
        result = otg.calculate(inp, trajectory)
    except (RuckigError, ValueError) as exc:
        raise RetimingError(f"{label}: no time law for the vertical line ({exc})") from None
    if result != Result.Working:
        raise RetimingError(f"{label}: no time law for the vertical line (Ruckig: {result})")
    return LineLaw(shape=shape, trajectory=trajectory, length=length, top_speed=top, reversed=reversed_,
                   top_acceleration=top_acceleration)


def line_bounds(shape: LineShape, length: float, velocity: np.ndarray, acceleration: np.ndarray,
                jerk: np.ndarray, box_acceleration: float | None, box_jerk: float | None) -> LineBounds:
    """Height bounds that keep q_h h' (and, to first order, q_h h'', q_h h''') within the joint
    limits, and h'', h''' within the box's while one is held. The curvature terms are measured on
    the samples afterwards."""
    probe = np.linspace(0.0, length, 41)
    slope = np.max(np.abs(shape(probe, 1)), axis=0) + 1e-12  # rad per metre, per joint
    speed = float(np.min(velocity / slope))
    acc = float(np.min(acceleration / slope))
    jrk = float(np.min(jerk / slope))
    if box_acceleration is not None:
        acc = min(acc, box_acceleration)
    if box_jerk is not None:
        jrk = min(jrk, box_jerk)
    return LineBounds(speed, acc, jrk)
