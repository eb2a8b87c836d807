"""One function per named check of a sampled trajectory; each returns a CheckResult.

Derivatives come from the positions by finite differences (validate.derivatives), so stored
velocities and accelerations cannot hide a violation.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from palplan.cellfile.pattern import BoxTask
from palplan.cellfile.schema import Cell
from palplan.geometry import rotation_angle
from palplan.robot.kinematics import tool_poses
from palplan.robot.model import RobotModel
from palplan.types import Trajectory
from palplan.validate.clearance import clearance_check, touch_check
from palplan.validate.derivatives import fd_acceleration, fd_jerk, fd_velocity
from palplan.validate.derive import rest_stretches
from palplan.validate.result import CheckResult, sample_index
from palplan.validate.shift_checks import shift_checks
from palplan.work_limits import MAX_CHECKED_STATES

POSE_TOLERANCE_M = 0.001
REST_TOLERANCE_RAD_S = 1e-6
LINE_BLOCK_SAMPLES = 64  # the first block of samples a line's height is scanned in (then doubling)


def _ratio_check(name: str, values: np.ndarray, limits: np.ndarray, times: np.ndarray, unit: str,
                 joint_names: tuple[str, ...], tolerance: str) -> CheckResult:
    ratios = np.abs(values) / limits
    k, j = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
    k = min(int(k), len(times) - 1)
    return CheckResult(name, bool(ratios[k, j] <= 1.0 + 1e-9), float(abs(values[k, j])), float(limits[j]), unit,
                       f"t={times[k]:.3f} s, {joint_names[j]}", tolerance)


def joint_limit_checks(robot: RobotModel, traj: Trajectory, period: float) -> list[CheckResult]:
    """period: the cell's sample period (the structure check holds every step to it)."""
    q, t, h = traj.positions, traj.times, period
    names = robot.joint_names
    over = np.maximum(q - robot.upper, robot.lower - q)
    k, j = np.unravel_index(int(np.argmax(over)), over.shape)
    position = CheckResult("joint position", bool(over[k, j] <= 1e-9), float(q[k, j]),
                           float(robot.upper[j] if q[k, j] > 0 else robot.lower[j]), "rad",
                           f"t={t[k]:.3f} s, {names[j]}", "within [lower, upper]")
    fd = "finite differences of positions"
    return [position,
            _ratio_check("joint velocity", fd_velocity(q, h), robot.velocity_limit, t, "rad/s", names, fd),
            _ratio_check("joint acceleration", fd_acceleration(q, h), robot.acceleration_limit, t, "rad/s^2",
                         names, fd),
            _ratio_check("joint jerk", fd_jerk(q, h), robot.jerk_limit, t, "rad/s^3", names, fd)]


def held_quality_checks(robot: RobotModel, cell: Cell, traj: Trajectory,
                        poses: np.ndarray | None = None) -> list[CheckResult]:
    """Tilt, acceleration and jerk of the box (tool tip) wherever a box is held."""
    held = traj.box >= 0
    poses = tool_poses(robot, traj.positions) if poses is None else poses
    tips = poses[:, :3, 3]
    h = cell.motion.sample_period
    acc = np.linalg.norm(fd_acceleration(tips, h), axis=1)
    jerk = np.linalg.norm(fd_jerk(tips, h), axis=1)
    # jerk value k sits between samples k-1 and k: count it when either side holds a box
    jerk_held = np.concatenate([held[:1], held[1:] | held[:-1], held[-1:]])
    tilt = np.arccos(np.clip(-poses[:, 2, 2], -1.0, 1.0))  # tilt_angle(up=False) of every pose: tool z from down
    results = []
    for name, values, mask, limit, unit in (
            ("box tilt", np.degrees(tilt), held, math.degrees(cell.motion.tilt_max), "deg"),
            ("box acceleration", acc, held, cell.motion.box_acceleration_max, "m/s^2"),
            ("box jerk", jerk, jerk_held, cell.motion.box_jerk_max, "m/s^3")):
        masked = np.where(mask, values, 0.0)
        k = int(np.argmax(masked))
        ti = traj.times[min(k, len(traj.times) - 1)]
        box = int(traj.box[min(k, len(traj.box) - 1)])
        results.append(CheckResult(name, bool(masked[k] <= limit + 1e-9), float(masked[k]), limit, unit,
                                   f"t={ti:.3f} s, box {box + 1}", "while a box is held"))
    return results


def task_checks(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask]) -> list[CheckResult]:
    """Every box grasped at the pick and released on its slot, once each and in order, at rest
    for a dwell around each; events are read from the box column, not from the file's claims."""
    expected_poses = {("grasp", t.index): t.pick_pose for t in tasks} | {("release", t.index): t.place_pose
                                                                           for t in tasks}
    worst_error, worst_where = 0.0, "-"
    worst_rest, rest_where = math.inf, "-"
    problems: list[str] = []
    period = cell.motion.sample_period
    rests = rest_stretches(traj.positions, period, REST_TOLERANCE_RAD_S)
    rest_starts = [start for start, _ in rests]
    order = [(e.kind, e.box) for e in traj.events]
    wanted = [(kind, t.index) for t in tasks for kind in ("grasp", "release")]
    if order != wanted:
        problems.append(f"events {_describe_events(order)} instead of {_describe_events(wanted)}")
    for event in traj.events:
        where = f"t={event.time:.3f} s, {event.kind} box {event.box + 1}"
        expected = expected_poses.get((event.kind, event.box))
        if expected is None:
            problems.append(f"{where}: no such box in the cell")
            continue
        error = float(np.linalg.norm(event.box_pose[:3, 3] - expected[:3, 3]))
        angle = rotation_angle(event.box_pose[:3, :3], expected[:3, :3])
        if cell.box.symmetric_yaw:
            angle = min(angle, abs(math.pi - angle))  # either yaw of a symmetric box fills the slot
        error = max(error, angle * float(np.max(cell.box.size)) / 2.0)
        if error > worst_error:
            worst_error, worst_where = error, where
        rest = _rest_around(rests, rest_starts, sample_index(traj.times, event.time)) * period
        if rest < worst_rest:
            worst_rest, rest_where = rest, where
    if not traj.events:
        worst_rest = 0.0
    return [
        CheckResult("task: box poses", worst_error <= POSE_TOLERANCE_M, worst_error, POSE_TOLERANCE_M, "m",
                    worst_where, "box centre at grasp and release vs pick and slot (yaw as lever arm)"),
        CheckResult("task: at rest for the dwell", worst_rest >= cell.motion.dwell - 1e-9,
                    worst_rest if math.isfinite(worst_rest) else 0.0, cell.motion.dwell, "s", rest_where,
                    f"still stretch at each event, joint speed <= {REST_TOLERANCE_RAD_S} rad/s"),
        CheckResult("task: sequence", not problems, float(len(problems)), 0.0, "issues",
                    "; ".join(problems)[:300] or "-", f"each of {len(tasks)} boxes grasped, then released, in order"),
    ]


def _rest_around(rests: list[tuple[int, int]], starts: list[int], k: int) -> int:
    """The length (in periods) of the still stretch that sample k bounds (it may start or end at
    k): the stretches are in order and apart, so only the two whose start is nearest k can."""
    i = bisect.bisect_right(starts, k)
    return max((length for start, length in rests[max(0, i - 2):i] if start <= k <= start + length), default=0)


def _describe_events(order: list[tuple[str, int]]) -> str:
    text = " ".join(f"{kind[0]}{box + 1}" for kind, box in order)
    return f"[{text[:80]}{'...' if len(text) > 80 else ''}]"


def vertical_line_checks(robot: RobotModel, cell: Cell, traj: Trajectory,
                         poses: np.ndarray | None = None) -> list[CheckResult]:
    """Before each grasp and release the tool comes straight down, and after it goes straight up,
    for at least approach_length: measured as the height over which it stays in a thin vertical
    tube above the rest pose."""
    rule = cell.motion.approach_length
    tips = (tool_poses(robot, traj.positions) if poses is None else poses)[:, :3, 3]
    shortest, where = math.inf, "-"
    budget = LineBudget(MAX_CHECKED_STATES)
    within = f"height risen within {cell.motion.line_tolerance * 1000:.1f} mm of the vertical through the pose"
    for event in traj.events:
        k = sample_index(traj.times, event.time)
        for direction, name in ((-1, "approach"), (1, "retreat")):
            height = line_height(tips, k, direction, cell.motion.line_tolerance, budget)
            if budget.spent:
                return [CheckResult("vertical approach and retreat", False, math.nan, rule, "m",
                                    f"{len(traj.events)} events would take more than {MAX_CHECKED_STATES} samples "
                                    "scanned (the tool near the vertical of too many)", within)]
            if height < shortest:
                shortest, where = height, f"{name} of {event.kind} box {event.box + 1}, t={event.time:.3f} s"
    if not traj.events:
        shortest = 0.0
    return [CheckResult("vertical approach and retreat", shortest >= rule - 1e-6, shortest, rule, "m", where, within)]


@dataclass
class LineBudget:
    """Samples the line checks of one trajectory may still scan."""

    left: int

    @property
    def spent(self) -> bool:
        return self.left < 0


def line_height(tips: np.ndarray, k: int, direction: int, tolerance: float, budget: LineBudget | None = None) -> float:
    """How high the tool tip rises above sample k, going from it in `direction` (+1 after it,
    -1 before it), while it stays within `tolerance` of the vertical through it. Scanned a block
    of samples at a time, the blocks growing; each block is taken from `budget`, if given."""
    rest = tips[k]
    best = 0.0
    block = LINE_BLOCK_SAMPLES
    j = k
    while 0 <= j + direction < len(tips):
        stop = j + direction * block
        stop = min(stop, len(tips) - 1) if direction > 0 else max(stop, 0)
        indices = np.arange(j + direction, stop + direction, direction)
        if budget is not None:
            budget.left -= len(indices)
            if budget.spent:
                return best
        offsets = tips[indices] - rest
        outside = np.flatnonzero(np.hypot(offsets[:, 0], offsets[:, 1]) > tolerance)
        inside = offsets[:outside[0]] if outside.size else offsets
        if len(inside):
            best = max(best, float(np.max(inside[:, 2])))
        if outside.size:
            break
        j = stop
        block *= 2
    return best


def derivative_agreement_checks(robot: RobotModel, traj: Trajectory, stored: bool,
                                period: float) -> list[CheckResult]:
    """Stored velocities and accelerations against the positions' finite differences (on the
    cell's sample period).

    A jerk-limited motion's central differences differ from the true values by at most
    h^2 j / 6 (velocity) and h j (acceleration); twice that, plus rounding, is the tolerance.
    """
    if not stored:
        return [CheckResult("stored derivatives", True, 0.0, 0.0, "-", "-", "none stored: derived from positions")]
    h = period
    out = []
    for name, values, fd, tolerance, unit in (
            ("stored velocities", traj.velocities, fd_velocity(traj.positions, h),
             2.0 * h * h * robot.jerk_limit / 6.0 + 1e-6, "rad/s"),
            ("stored accelerations", traj.accelerations, fd_acceleration(traj.positions, h),
             2.0 * h * robot.jerk_limit + 1e-6, "rad/s^2")):
        error = np.abs(values - fd)
        ratio = error / tolerance
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        out.append(CheckResult(name, bool(ratio[k, j] <= 1.0), float(error[k, j]), float(tolerance[j]), unit,
                               f"t={traj.times[k]:.3f} s, {robot.joint_names[j]}",
                               "difference from finite differences of positions"))
    return out


def all_checks(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask],
               stored_derivatives: bool = True, poses: np.ndarray | None = None) -> list[CheckResult]:
    """Every check; poses: the samples' tool poses, if already computed (they are the same here).
    A huge stored value overflows to inf in a difference or a ratio: the check reports it as such."""
    with np.errstate(over="ignore", invalid="ignore"):
        return _all_checks(robot, cell, traj, tasks, stored_derivatives, poses)


def _all_checks(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask], stored_derivatives: bool,
                poses: np.ndarray | None) -> list[CheckResult]:
    poses = tool_poses(robot, traj.positions) if poses is None else poses
    period = cell.motion.sample_period
    # a shift's boxes are those it grasps (the tasks run on: the next box waits at the pick)
    grasped = tasks if cell.production is None else tasks[:int(np.max(traj.box, initial=-1)) + 1]
    return (joint_limit_checks(robot, traj, period) + derivative_agreement_checks(robot, traj, stored_derivatives,
                                                                                  period)
            + held_quality_checks(robot, cell, traj, poses) + task_checks(robot, cell, traj, grasped)
            + vertical_line_checks(robot, cell, traj, poses) + [clearance_check(robot, cell, traj, tasks),
                                                                 touch_check(robot, cell, traj, tasks)]
            + shift_checks(robot, cell, traj, tasks))
