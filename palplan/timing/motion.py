"""Time one motion: TOPP-RA's time-optimal law -> Ruckig's jerk-limited follower -> peaks checked.

TOPP-RA meets its limits only at its grid points and the follower only approximates its law, so
the sampled motion is measured by finite differences; while any peak exceeds its limit the limits
aimed at are lowered and the motion timed again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.errors import RetimingError
from palplan.robot.kinematics import tool_positions
from palplan.robot.model import RobotModel
from palplan.timing.path import SplinePath, spline_path
from palplan.timing.retime import optimal_time_law
from palplan.timing.smooth import follow_envelope
from palplan.types import MotionPath
from palplan.validate.derivatives import fd_acceleration, fd_jerk, fd_velocity


@dataclass(frozen=True)
class TimedMotion:
    path: SplinePath
    s: np.ndarray  # (K,) path parameter per sample
    positions: np.ndarray  # (K, 6)
    velocities: np.ndarray
    accelerations: np.ndarray
    scale: float  # fraction of the limits finally aimed at
    attempts: int
    peak_ratios: dict[str, float]


def peak_ratios(robot: RobotModel, cell: Cell, q: np.ndarray, holding: bool) -> dict[str, float]:
    """Largest |value| / limit of each finite-difference quantity of the samples."""
    h = cell.motion.sample_period
    ratios = {
        "joint velocity": float(np.max(np.abs(fd_velocity(q, h)) / robot.velocity_limit)),
        "joint acceleration": float(np.max(np.abs(fd_acceleration(q, h)) / robot.acceleration_limit)),
        "joint jerk": float(np.max(np.abs(fd_jerk(q, h)) / robot.jerk_limit)),
    }
    if holding:
        tip = tool_positions(robot, q)
        ratios["box acceleration"] = float(np.max(np.linalg.norm(fd_acceleration(tip, h), axis=1))
                                           / cell.motion.box_acceleration_max)
        ratios["box jerk"] = float(np.max(np.linalg.norm(fd_jerk(tip, h), axis=1)) / cell.motion.box_jerk_max)
    return ratios


def time_motion(robot: RobotModel, cell: Cell, motion: MotionPath) -> TimedMotion:
    """Time one motion rest to rest; every limit is met by the samples, or RetimingError."""
    path = spline_path(motion.waypoints, motion.label)
    holding = motion.held is not None
    scale = cell.timing.limit_scale
    h = cell.motion.sample_period
    fine = _fine_grid(path)
    derivatives = _path_derivatives(robot, path, fine, holding)
    ratios: dict[str, float] = {}
    for attempt in range(1, cell.timing.max_attempts + 1):
        cap, max_jerk = _jerk_bounds(robot, cell, derivatives, scale)
        # a path acceleration the jerk can build up within ramp_time keeps the follower close
        max_acc = max_jerk * cell.timing.ramp_time
        law = optimal_time_law(robot, path, robot.velocity_limit * scale, robot.acceleration_limit * scale,
                               cell.motion.box_acceleration_max * scale if holding else None,
                               (fine, cap), max_acc, motion.label)
        samples = follow_envelope(fine, np.interp(fine, law[:, 1], law[:, 2]), max_acc, max_jerk, h,
                                  motion.label)
        s, sd, sdd = samples[:, 0], samples[:, 1], samples[:, 2]
        q = path(s)
        ratios = peak_ratios(robot, cell, q, holding)
        worst = max(ratios.values())
        if worst <= 1.0:
            d1, d2 = path(s, 1), path(s, 2)
            return TimedMotion(path=path, s=s, positions=q, velocities=d1 * sd[:, None],
                               accelerations=d1 * sdd[:, None] + d2 * (sd * sd)[:, None],
                               scale=scale, attempts=attempt, peak_ratios=ratios)
        scale *= min(0.95, 0.98 / worst)
    detail = ", ".join(f"{k} {v:.3f}" for k, v in ratios.items())
    raise RetimingError(f"{motion.label}: limits still exceeded after {cell.timing.max_attempts} attempts "
                        f"(peak / limit: {detail})")


def _fine_grid(path: SplinePath) -> np.ndarray:
    """Grid fine enough to see every spline interval (the third derivative is constant on each)."""
    spacing = max(1e-4, min(0.004, float(np.min(np.diff(path.knots))) / 2.0))
    return np.linspace(0.0, path.length, int(np.ceil(path.length / spacing)) + 1)


@dataclass(frozen=True)
class _Derivatives:
    """|d^k x / ds^k| along the fine grid, for the joints (per joint) and the tool tip (norm)."""

    joint: tuple[np.ndarray, np.ndarray, np.ndarray]
    tip: tuple[np.ndarray, np.ndarray, np.ndarray] | None


def _path_derivatives(robot: RobotModel, path: SplinePath, fine: np.ndarray, holding: bool) -> _Derivatives:
    # the third derivative jumps at knots: take the larger side at every grid point
    d3 = np.abs(path(fine, 3))
    d3 = np.maximum(d3, np.abs(path(np.minimum(fine + 1e-7, path.length), 3)))
    d3 = np.maximum(d3, np.abs(path(np.maximum(fine - 1e-7, 0.0), 3)))
    joint = (np.abs(path(fine, 1)), np.abs(path(fine, 2)), d3)
    tip = None
    if holding:
        points = tool_positions(robot, path(fine))
        step = fine[1] - fine[0]
        t1 = np.gradient(points, step, axis=0)
        t2 = np.gradient(t1, step, axis=0)
        t3 = np.gradient(t2, step, axis=0)
        n1, n2, n3 = (_local_max(np.linalg.norm(t, axis=1)) for t in (t1, t2, t3))
        tip = (n1, n2, n3)
    return _Derivatives(joint=joint, tip=tip)


def _local_max(x: np.ndarray, width: int = 3) -> np.ndarray:
    out = x.copy()
    for k in range(1, width + 1):
        out[k:] = np.maximum(out[k:], x[:-k])
        out[:-k] = np.maximum(out[:-k], x[k:])
    return out


def _jerk_bounds(robot: RobotModel, cell: Cell, der: _Derivatives, scale: float) -> tuple[np.ndarray, float]:
    """What TOPP-RA cannot see: a path-speed cap keeping q''' sdot^3 within half of every jerk
    budget, and the path jerk bound that keeps q' sdddot within the other half (joints, and the
    tool tip while a box is held). The cross term 3 q'' sdot sddot is measured, not budgeted."""
    tiny = 1e-9
    d1, _, d3 = der.joint
    jerk = robot.jerk_limit * scale
    cap = np.min(np.cbrt(0.5 * jerk / np.maximum(d3, tiny)), axis=1)
    path_jerk = 0.5 * float(np.min(jerk / np.maximum(d1, tiny)))
    if der.tip is not None:
        box_jerk = cell.motion.box_jerk_max * scale
        cap = np.minimum(cap, np.cbrt(0.5 * box_jerk / np.maximum(der.tip[2], tiny)))
        path_jerk = min(path_jerk, 0.5 * box_jerk / max(float(np.max(der.tip[0])), tiny))
    return cap, path_jerk
