"""One function per named check of a sampled trajectory; each returns a CheckResult.

Derivatives come from the positions by finite differences (validate.derivatives), so stored
velocities and accelerations cannot hide a violation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from palplan.cellfile.pattern import BoxTask
from palplan.cellfile.schema import Cell
from palplan.collision.check import SceneChecker
from palplan.collision.world import CollisionWorld, box_in_tool_frame
from palplan.geometry import rotation_angle, tilt_angle
from palplan.planning.subspace import displacement_bounds
from palplan.robot.kinematics import tool_pose
from palplan.robot.model import RobotModel
from palplan.types import Trajectory
from palplan.validate.derivatives import fd_acceleration, fd_jerk, fd_velocity

POSE_TOLERANCE_M = 0.001
REST_TOLERANCE_RAD_S = 1e-6
LINE_TOLERANCE_M = 0.0005
CLEARANCE_STEP_M = 0.002


@dataclass(frozen=True)
class CheckResult:
    name: str
    ok: bool
    worst: float
    limit: float
    unit: str
    where: str
    tolerance: str

    def line(self) -> str:
        status = "pass" if self.ok else "FAIL"
        return (f"{status:4}  {self.name:28} worst {self.worst:12.6g} {self.unit:7} limit {self.limit:10.6g}"
                f"  at {self.where}  ({self.tolerance})")


def _ratio_check(name: str, values: np.ndarray, limits: np.ndarray, times: np.ndarray, unit: str,
                 joint_names: tuple[str, ...], tolerance: str) -> CheckResult:
    ratios = np.abs(values) / limits
    k, j = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
    k = min(int(k), len(times) - 1)
    return CheckResult(name, bool(ratios[k, j] <= 1.0 + 1e-9), float(abs(values[k, j])), float(limits[j]), unit,
                       f"t={times[k]:.3f} s, {joint_names[j]}", tolerance)


def joint_limit_checks(robot: RobotModel, traj: Trajectory) -> list[CheckResult]:
    q, t, h = traj.positions, traj.times, traj.period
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


def held_quality_checks(robot: RobotModel, cell: Cell, traj: Trajectory) -> list[CheckResult]:
    """Tilt, acceleration and jerk of the box (tool tip) wherever a box is held."""
    held = traj.box >= 0
    poses = np.array([tool_pose(robot, q) for q in traj.positions])
    tips = poses[:, :3, 3]
    h = traj.period
    acc = np.linalg.norm(fd_acceleration(tips, h), axis=1)
    jerk = np.linalg.norm(fd_jerk(tips, h), axis=1)
    # jerk value k sits between samples k-1 and k: count it when either side holds a box
    jerk_held = np.concatenate([held[:1], held[1:] | held[:-1], held[-1:]])
    tilt = np.array([tilt_angle(p[:3, :3], up=False) for p in poses])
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
    """Every box grasped at the pick and released at its slot, once each, at rest for the dwell."""
    offset = box_in_tool_frame(cell)
    worst_error, worst_where = 0.0, "-"
    worst_speed, speed_where = 0.0, "-"
    problems: list[str] = []
    grasped: set[int] = set()
    released: set[int] = set()
    speed = np.abs(fd_velocity(traj.positions, traj.period))
    for event in traj.events:
        k = int(round(event.time / traj.period))
        box_pose = tool_pose(robot, traj.positions[k]) @ offset
        expected = tasks[event.box].pick_pose if event.kind == "grasp" else tasks[event.box].place_pose
        error = float(np.linalg.norm(box_pose[:3, 3] - expected[:3, 3]))
        # either yaw of a symmetric box fills the slot
        angle = rotation_angle(box_pose[:3, :3], expected[:3, :3])
        if cell.box.symmetric_yaw:
            angle = min(angle, abs(math.pi - angle))
        error = max(error, angle * float(np.max(cell.box.size)) / 2.0)
        if error > worst_error:
            worst_error, worst_where = error, f"t={event.time:.3f} s, {event.kind} box {event.box + 1}"
        dwell = int(round(cell.motion.dwell / traj.period))
        # samples k+1 .. k+dwell-1: their centred differences see only dwell samples
        still = float(np.max(speed[k + 1:k + dwell], initial=0.0))
        if still > worst_speed:
            worst_speed, speed_where = still, f"t={event.time:.3f} s, {event.kind} box {event.box + 1}"
        registry = grasped if event.kind == "grasp" else released
        if event.box in registry:
            problems.append(f"box {event.box + 1} {event.kind}ed twice")
        registry.add(event.box)
    missing = [t.index + 1 for t in tasks if t.index not in released]
    if missing:
        problems.append(f"boxes never released: {missing}")
    return [
        CheckResult("box poses at grasp/release", worst_error <= POSE_TOLERANCE_M, worst_error,
                    POSE_TOLERANCE_M, "m", worst_where, "box centre and yaw, either symmetric yaw"),
        CheckResult("at rest during dwells", worst_speed <= REST_TOLERANCE_RAD_S, worst_speed,
                    REST_TOLERANCE_RAD_S, "rad/s", speed_where, "finite-difference joint speed"),
        CheckResult("every box placed once", not problems, float(len(problems)), 0.0, "issues",
                    "; ".join(problems) or "-", f"{len(tasks)} boxes"),
    ]


def vertical_line_checks(robot: RobotModel, cell: Cell, traj: Trajectory) -> list[CheckResult]:
    """Approach and retreat segments: straight up/down, at least approach_length long."""
    worst_dev, where_dev = 0.0, "-"
    shortest, where_len = math.inf, "-"
    for seg in traj.segments:
        if seg.kind not in ("approach", "retreat"):
            continue
        k0, k1 = int(round(seg.start / traj.period)), int(round(seg.end / traj.period))
        tips = np.array([tool_pose(robot, q)[:3, 3] for q in traj.positions[k0:k1 + 1]])
        rest = tips[-1] if seg.kind == "approach" else tips[0]
        deviation = float(np.max(np.linalg.norm(tips[:, :2] - rest[:2], axis=1)))
        length = float(np.max(tips[:, 2]) - rest[2])
        if deviation > worst_dev:
            worst_dev, where_dev = deviation, f"{seg.kind} t={seg.start:.3f}..{seg.end:.3f} s"
        if length < shortest:
            shortest, where_len = length, f"{seg.kind} t={seg.start:.3f}..{seg.end:.3f} s"
    rule = cell.motion.approach_length
    return [CheckResult("vertical lines: straightness", worst_dev <= LINE_TOLERANCE_M, worst_dev,
                        LINE_TOLERANCE_M, "m", where_dev, "horizontal tool offset from the rest pose"),
            CheckResult("vertical lines: length", shortest >= rule - 1e-6,
                        shortest if math.isfinite(shortest) else 0.0, rule, "m", where_len, "minimum")]


def clearance_check(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask]) -> CheckResult:
    """Distance of robot, gripper and held box to every obstacle and to the robot itself.

    States are checked wherever the largest motion of any robot point since the last checked
    state reaches CLEARANCE_STEP_M (a bound from the joint steps), so nothing passes unseen.
    """
    margin = cell.motion.clearance_min
    boolean_world = CollisionWorld(cell, robot, margin)
    exact_world = CollisionWorld(cell, robot, 0.0)
    radii = displacement_bounds(robot, boolean_world.link_prims, float(np.linalg.norm(cell.box.size) / 2.0)
                                + float(cell.box.size[2] / 2.0), cell.robot.tool_frame, 0.0)
    worst = (math.inf, "-")
    sampled = 0
    for seg in traj.segments:
        k0 = int(round(seg.start / traj.period))
        k1 = min(int(round(seg.end / traj.period)), len(traj.times) - 1)
        quick = SceneChecker(boolean_world, seg.scene, tasks)
        exact = SceneChecker(exact_world, seg.scene, tasks)
        moved = math.inf
        for k in range(k0, k1 + 1):
            if k > k0:
                moved += float(radii @ np.abs(traj.positions[k] - traj.positions[k - 1]))
            if moved < CLEARANCE_STEP_M and k != k1:
                continue
            moved = 0.0
            q = traj.positions[k]
            flagged = not quick.valid(q)
            sampled += 1
            if flagged or sampled % 50 == 0:
                body, other, distance = min(exact.clearances(q), key=lambda p: p[2])
                if distance < worst[0]:
                    worst = (distance, f"t={traj.times[k]:.3f} s, {body} - {other}")
    value = worst[0] if math.isfinite(worst[0]) else margin
    return CheckResult("clearance", value >= margin - 1e-9, value, margin, "m", worst[1],
                       f"states at most {CLEARANCE_STEP_M * 1000:.0f} mm of robot motion apart; "
                       "allowed touches excluded")


def all_checks(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask]) -> list[CheckResult]:
    return (joint_limit_checks(robot, traj) + held_quality_checks(robot, cell, traj)
            + task_checks(robot, cell, traj, tasks) + vertical_line_checks(robot, cell, traj)
            + [clearance_check(robot, cell, traj, tasks)])
