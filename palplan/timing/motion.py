"""Time one motion: envelope (TOPP-RA) -> jerk-limited time law (Ruckig) -> sampled peaks checked.

TOPP-RA meets its limits only at its grid points and the follower only approximates the envelope,
so the sampled motion is measured by finite differences; while any peak exceeds its limit the
limits aimed at are lowered and the motion timed again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.errors import RetimingError
from palplan.robot.kinematics import tool_positions
from palplan.robot.model import RobotModel
from palplan.timing.path import SplinePath, spline_path
from palplan.timing.retime import speed_envelope
from palplan.timing.smooth import braking_envelope, follow_envelope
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
    path = spline_path(motion.waypoints, motion.label)
    holding = motion.held is not None
    scale = cell.timing.limit_scale
    h = cell.motion.sample_period
    fine = _fine_grid(path)
    derivatives = _path_derivatives(robot, path, fine, holding)
    ratios: dict[str, float] = {}
    for attempt in range(1, cell.timing.max_attempts + 1):
        grid, envelope = speed_envelope(
            robot, path, robot.velocity_limit * scale, robot.acceleration_limit * scale,
            cell.motion.box_acceleration_max * scale if holding else None, motion.label)
        max_acc, max_jerk, caps = _limits_along(robot, cell, derivatives, scale)
        speed = braking_envelope(fine, np.minimum(np.interp(fine, grid, envelope), caps), max_acc)
        law = follow_envelope(fine, speed, max_acc, max_jerk, h, motion.label)
        s, sd, sdd = law[:, 0], law[:, 1], law[:, 2]
        d1, d2 = path(s, 1), path(s, 2)
        q = path(s)
        ratios = peak_ratios(robot, cell, q, holding)
        worst = max(ratios.values())
        if worst <= 1.0:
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


def _limits_along(robot: RobotModel, cell: Cell, der: _Derivatives,
                  scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounds on sddot and sdddot, and a path-speed cap, at each grid point.

    q' sddot may take half of every acceleration budget (joints, and the tool tip while a box is
    held); the cap keeps q'' sdot^2 in the other half, and 3 q'' sdot sddot and q''' sdot^3 in a
    quarter each of the jerk budget; q' sdddot may take what jerk is left (at least half).
    """
    tiny = 1e-9
    groups = [(der.joint, robot.velocity_limit * scale, robot.acceleration_limit * scale,
               robot.jerk_limit * scale)]
    if der.tip is not None:
        tip = (der.tip[0][:, None], der.tip[1][:, None], der.tip[2][:, None])
        groups.append((tip, np.array([np.inf]), np.array([cell.motion.box_acceleration_max * scale]),
                       np.array([cell.motion.box_jerk_max * scale])))
    groups = [((np.maximum(d1, tiny), np.maximum(d2, tiny), np.maximum(d3, tiny)), v, a, j)
              for (d1, d2, d3), v, a, j in groups]
    acc = 0.5 * np.min([np.min(a / d1, axis=1) for (d1, _, _), _, a, _ in groups], axis=0)
    cap = np.full(len(acc), np.inf)
    for (d1, d2, d3), v, a, j in groups:
        cap = np.minimum(cap, np.min(v / d1, axis=1))
        cap = np.minimum(cap, np.min(np.sqrt(0.5 * a / d2), axis=1))
        cap = np.minimum(cap, np.min(0.25 * j / (3.0 * d2 * acc[:, None]), axis=1))
        cap = np.minimum(cap, np.min(np.cbrt(0.25 * j / d3), axis=1))
    speed = cap[:, None]
    jerk = np.min([np.min((j - 3.0 * d2 * speed * acc[:, None] - d3 * speed**3) / d1, axis=1)
                   for (d1, d2, d3), _, _, j in groups], axis=0)
    return acc, jerk, cap
