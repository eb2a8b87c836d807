"""The level-tool sub-space: the joint configurations that keep the tool pointing straight down.

With A4 = 0 the axes A2, A3 and A5 are parallel, so the tool's pitch is A2 + A3 + A5; holding that
sum at its home value (home has the tool pointing down) keeps the tool axis vertical whatever A1,
A2, A3 and A6 are. The set {A4 = 0, A5 = c - A2 - A3} is affine, so every straight line, spline
or time law built from its points stays in it: a carried box cannot tilt, by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.errors import CellError
from palplan.geometry import rotation_angle, tilt_angle
from palplan.robot.kinematics import tool_pose, tool_pose_and_jacobian
from palplan.robot.model import RobotModel

FREE_JOINTS = (0, 1, 2, 5)  # A1, A2, A3, A6
_SETTLE_STEPS = 8  # Newton steps onto the pose within the sub-space (quadratic: 2-3 are enough)


@dataclass(frozen=True)
class LevelSubspace:
    pitch_sum: float  # A2 + A3 + A5 that points the tool down

    def full(self, x: np.ndarray) -> np.ndarray:
        """6-D configuration of the reduced point x = (A1, A2, A3, A6)."""
        return np.array([x[0], x[1], x[2], 0.0, self.pitch_sum - x[1] - x[2], x[3]])

    def full_many(self, xs: np.ndarray) -> np.ndarray:
        xs = np.atleast_2d(xs)
        out = np.zeros((xs.shape[0], 6))
        out[:, [0, 1, 2, 5]] = xs
        out[:, 4] = self.pitch_sum - xs[:, 1] - xs[:, 2]
        return out

    def full_rates(self, xd: np.ndarray) -> np.ndarray:
        """(K, 6) joint rates (velocities, accelerations, ...) of (K, 4) free-joint rates: the map
        is linear, so A4 stays 0 and A5 moves by -(A2 + A3)."""
        xd = np.atleast_2d(xd)
        out = np.zeros((xd.shape[0], 6))
        out[:, list(FREE_JOINTS)] = xd
        out[:, 4] = -xd[:, 1] - xd[:, 2]
        return out

    def reduced(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, dtype=float)[list(FREE_JOINTS)].copy()

    def reduced_many(self, qs: np.ndarray) -> np.ndarray:
        return np.atleast_2d(np.asarray(qs, dtype=float))[:, list(FREE_JOINTS)].copy()

    def project(self, q: np.ndarray) -> np.ndarray:
        return self.full(self.reduced(q))

    def distance(self, q: np.ndarray) -> float:
        """How far q is from the sub-space (rad)."""
        return float(np.max(np.abs(q - self.project(q))))


def settled(robot: RobotModel, subspace: LevelSubspace, q: np.ndarray, targets: list[np.ndarray],
            position_tolerance: float, orientation_tolerance: float) -> np.ndarray | None:
    """q (an IK solution) projected onto the sub-space and corrected there to the nearest of the
    equivalent target poses: Newton steps on the tool's position and yaw, four equations in
    (A1, A2, A3, A6), the tool pointing down by construction. Near the wrist's singularity (A5 = 0)
    the full iteration leaves A4 and A6 trading off and the plain projection would miss the pose.
    None if the pose is not reached within the tolerances."""
    x = subspace.reduced(q)
    rates = subspace.full_rates(np.eye(len(FREE_JOINTS))).T  # (6, 4): dq/dx
    for target in sorted(targets, key=lambda t: _yaw_error(tool_pose(robot, subspace.full(x)), t) ** 2):
        y = x.copy()
        for _ in range(_SETTLE_STEPS):
            pose, jacobian = tool_pose_and_jacobian(robot, subspace.full(y))
            error = np.append(target[:3, 3] - pose[:3, 3], _yaw_error(pose, target))
            if np.max(np.abs(error)) < 1e-12:
                break
            rows = np.vstack([jacobian[:3], jacobian[5:6]]) @ rates  # position, then the turn about z
            y = y + np.linalg.lstsq(rows, error, rcond=None)[0]
        full = subspace.full(y)
        inside = bool(np.all(full >= robot.lower) and np.all(full <= robot.upper))
        if inside and at_pose(robot, full, target, position_tolerance, orientation_tolerance):
            return full
    return None


def at_pose(robot: RobotModel, q: np.ndarray, target: np.ndarray, position_tolerance: float,
            orientation_tolerance: float) -> bool:
    """Whether q puts the tool on the target pose within the tolerances (m, rad)."""
    pose = tool_pose(robot, q)
    return bool(np.linalg.norm(pose[:3, 3] - target[:3, 3]) < position_tolerance
                and rotation_angle(pose[:3, :3], target[:3, :3]) < orientation_tolerance)


def _yaw_error(pose: np.ndarray, target: np.ndarray) -> float:
    """The turn about world z that takes the pose's x axis onto the target's (tool pointing down)."""
    x, wanted = pose[:3, 0], target[:3, 0]
    return float(np.arctan2(x[0] * wanted[1] - x[1] * wanted[0], x[0] * wanted[0] + x[1] * wanted[1]))


def level_subspace(cell: Cell, robot: RobotModel) -> LevelSubspace:
    home = cell.robot.home
    if abs(home[3]) > 1e-9:
        raise CellError(cell.path, "robot.home_deg", "home must have A4 = 0 (the level-tool posture)")
    tilt = tilt_angle(tool_pose(robot, home)[:3, :3], up=False)
    if tilt > 1e-9:
        raise CellError(cell.path, "robot.home_deg",
                        f"home must point the tool straight down (it is {np.degrees(tilt):.3f} deg off)")
    return LevelSubspace(pitch_sum=float(home[1] + home[2] + home[4]))


def displacement_bounds(robot: RobotModel, world_prims: dict, box_radius: float, tool_frame: str,
                        inflate: float) -> np.ndarray:
    """R_i: the farthest any robot point (inflated) can be from joint i's origin (m), by the chain
    of link offsets; a joint step dq moves no point further than sum_i R_i |dq_i|."""
    model = robot.model
    radii = np.zeros(robot.dof)
    chain_to_joint = {}
    for joint in range(1, model.njoints):
        chain_to_joint[joint] = float(np.linalg.norm(model.jointPlacements[joint].translation))
    reach: list[tuple[int, float]] = []  # (parent joint, distance from that joint's origin)
    for frame in model.frames:
        prims = world_prims.get(frame.name, [])
        base = float(np.linalg.norm(frame.placement.translation))
        for prim in prims:
            reach.append((frame.parentJoint, base + float(np.linalg.norm(prim.origin[:3, 3]))
                          + prim.bounding_radius() + inflate))
        if frame.name == tool_frame:
            reach.append((frame.parentJoint, base + box_radius + inflate))
    for i in range(robot.dof):
        joint = i + 1
        best = 0.0
        for parent, distance in reach:
            if parent < joint:
                continue
            chain = sum(chain_to_joint[k] for k in range(joint + 1, parent + 1))
            best = max(best, chain + distance)
        radii[i] = best
    return radii


def reduced_step_factor(radii: np.ndarray) -> float:
    """Bound L with |displacement| <= L * |dx|_2 for a step dx in the reduced space.

    dq = (dx1, dx2, dx3, 0, -(dx2 + dx3), dx4), so |disp| <= R1|dx1| + (R2+R5)|dx2| + (R3+R5)|dx3|
    + R6|dx4| <= L |dx|_2 with L the 2-norm of those coefficients (Cauchy-Schwarz).
    """
    coefficients = np.array([radii[0], radii[1] + radii[4], radii[2] + radii[4], radii[5]])
    return float(np.linalg.norm(coefficients))
