"""FCL objects for the robot and the cell, and the scene a motion sees (what is where, what may touch).

Clearance is enforced by inflating the robot side (links, gripper, held box) by a margin and
asking FCL for plain overlap: for spheres this is exact, for boxes and cylinders conservative.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import fcl
import numpy as np
import pinocchio as pin

from palplan.cellfile.pattern import BoxTask, placed_box_name
from palplan.cellfile.schema import Cell, Obstacle
from palplan.collision.shapes import Primitive, link_primitives
from palplan.geometry import make_pose, pose_from_xyz_yaw, rot_x
from palplan.robot.model import RobotModel

HELD_BOX = "held_box"
CONVEYOR_BOX = "conveyor_box"
QUEUED_BOX = "queued_box_{}"  # a box waiting on the belt, by its place behind the pick (1, 2, ...)
KEEP_OUT = "keep_out_{}"  # a station's volume closed to the robot, by the station's obstacle


@dataclass(frozen=True)
class Scene:
    """What the robot must avoid during one part of a motion.

    placed: indices of boxes already on the pallet; waiting: the box on the conveyor (or None);
    held: the box in the gripper (or None); touching: (robot body, obstacle) pairs allowed to
    touch, e.g. the held box and its support along a vertical approach. In a production shift:
    queued, how many of the belt's places behind the pick hold a waiting box (the first ones);
    closed, the stations (0-based) whose keep-out volumes are closed to the robot.
    """

    placed: tuple[int, ...] = ()
    waiting: int | None = None
    held: int | None = None
    touching: frozenset[tuple[str, str]] = field(default_factory=frozenset)
    queued: int = 0
    closed: tuple[int, ...] = ()


@dataclass(frozen=True)
class ShiftObstacle:
    """A box the robot avoids in some scenes of a production shift: a waiting box on the belt, or
    a station's keep-out volume."""

    name: str
    pose: np.ndarray  # 4x4, the box's centre
    size: np.ndarray  # (3,) m, full side lengths


def queued_boxes(cell: Cell) -> list[ShiftObstacle]:
    """The belt's places behind the pick, first to last (none without a production shift)."""
    if cell.production is None:
        return []
    return [ShiftObstacle(QUEUED_BOX.format(k), pose_from_xyz_yaw(centre, cell.pick.yaw), cell.box.size.copy())
            for k, centre in enumerate(cell.production.queue_centers_m[1:], start=1)]


def keep_outs(cell: Cell) -> list[ShiftObstacle]:
    """Each station's keep-out volume, in station order (none without a production shift)."""
    if cell.production is None:
        return []
    found = []
    for station in cell.production.stations:
        pose = np.eye(4)
        pose[:3, 3] = (station.keep_out_min_m + station.keep_out_max_m) / 2.0
        found.append(ShiftObstacle(KEEP_OUT.format(station.obstacle), pose,
                                   station.keep_out_max_m - station.keep_out_min_m))
    return found


def scene_shift_obstacles(cell: Cell, scene: Scene) -> list[ShiftObstacle]:
    """The production shift's obstacles present in `scene`: its queued boxes and closed stations."""
    closed = set(scene.closed)
    return (queued_boxes(cell)[:scene.queued]
            + [o for k, o in enumerate(keep_outs(cell)) if k in closed])


def fcl_geometry(kind: str, size: np.ndarray, inflate: float) -> fcl.CollisionGeometry:
    if kind == "box":
        return fcl.Box(*(size + 2.0 * inflate))
    if kind == "cylinder":
        return fcl.Cylinder(size[0] + inflate, size[2] + 2.0 * inflate)
    if kind == "sphere":
        return fcl.Sphere(size[0] + inflate)
    raise ValueError(kind)


def _transform(pose: np.ndarray) -> fcl.Transform:
    return fcl.Transform(pose[:3, :3], pose[:3, 3])


def resting_box_conflicts(cell: Cell, tasks: list[BoxTask]) -> list[tuple[str, str]]:
    """(field, reason) for every box at rest (at the pick, and in every slot of a pallet) nearer
    than the clearance to an obstacle other than what it stands on: a cell no plan can keep."""
    found = []
    request = fcl.DistanceRequest(enable_signed_distance=True)
    box = fcl_geometry("box", cell.box.size, 0.0)
    obstacles = [(o.name, fcl.CollisionObject(fcl_geometry(o.shape, o.size, 0.0), fcl.Transform(np.eye(3), o.center)))
                 for o in cell.obstacles]
    resting = [("pick.center_m", "the box at the pick", tasks[0].pick_pose, tasks[0].pick_support)] if tasks else []
    resting += [(cell.pallet.slots[t.slot].field, f"the slot of {t.label}", t.place_pose, t.place_support)
                for t in tasks if t.pallet == t.station]  # each station's first pallet
    for field_name, what, pose, support in resting:
        placed = fcl.CollisionObject(box, _transform(pose))
        for name, obstacle in obstacles:
            if name == support:
                continue
            distance = fcl.distance(placed, obstacle, request, fcl.DistanceResult())
            if distance < cell.motion.clearance_min:
                where = (f"touching {name}" if abs(distance) < 5e-5 else
                         f"{distance * 1000:.1f} mm from {name}" if distance > 0 else
                         f"{-distance * 1000:.1f} mm into {name}")
                found.append((field_name, f"{what} is {where}, under the clearance of "
                                          f"{cell.motion.clearance_min * 1000:.0f} mm"))
    return found


def box_in_tool_frame(cell: Cell) -> np.ndarray:
    """Pose of a held box's centre in the tool frame: gripped on its top face, tool z into the box."""
    return make_pose(rot_x(np.pi), np.array([0.0, 0.0, cell.box.size[2] / 2.0]))


@dataclass
class RobotBody:
    name: str  # link name, or HELD_BOX
    frame: str  # link frame it moves with
    origin: np.ndarray  # pose in that frame
    objects: list[fcl.CollisionObject]


class CollisionWorld:
    """All collision geometry of one cell, at one inflation of the robot side."""

    def __init__(self, cell: Cell, robot: RobotModel, inflate: float) -> None:
        self.cell = cell
        self.robot = robot
        self.inflate = inflate
        prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
        self.link_prims: dict[str, list[Primitive]] = {k: v for k, v in prims.items() if v}
        self.tool_frame = cell.robot.tool_frame
        self.box_offset = box_in_tool_frame(cell)
        # one fcl object per primitive; geometry ids map back to body names
        self.bodies: dict[str, list[tuple[Primitive, fcl.CollisionObject]]] = {}
        for link, link_prims in self.link_prims.items():
            self.bodies[link] = [(p, fcl.CollisionObject(fcl_geometry(p.kind, p.size, inflate), fcl.Transform()))
                                 for p in link_prims]
        box_prim = Primitive("box", cell.box.size.copy(), self.box_offset)
        self.bodies[HELD_BOX] = [(box_prim, fcl.CollisionObject(fcl_geometry("box", cell.box.size, inflate),
                                                                 fcl.Transform()))]
        # self pairs: both sides move, so each side takes half the margin
        self.self_bodies = {name: [(p, fcl.CollisionObject(fcl_geometry(p.kind, p.size, inflate / 2.0),
                                                           fcl.Transform())) for p, _ in items]
                            for name, items in self.bodies.items()}
        self.body_frame = {name: name for name in self.link_prims} | {HELD_BOX: self.tool_frame}
        # links on no joint (the URDF root) cannot move relative to the cell: placed once here,
        # they only take part in self checks
        frames = robot.model.frames
        self.fixed_links = {name for name in self.link_prims
                            if robot.model.existFrame(name) and frames[robot.model.getFrameId(name)].parentJoint == 0}
        allowed = cell.robot.allowed_self_pairs
        self.self_pairs = [(a, b) for a, b in combinations(sorted(self.bodies), 2)
                           if frozenset((a, b)) not in allowed]
        self._static = {o.name: self._obstacle_object(o) for o in cell.obstacles}
        self._box_objects: dict[str, fcl.CollisionObject] = {}
        # per body: its frame and, per primitive, the placement in that frame with both objects
        frame_ids = robot.link_frame_ids | {self.tool_frame: robot.tool_frame_id}
        self._placing = {name: (frame_ids[self.body_frame[name]],
                                [(pin.SE3(prim.origin), obj, self_obj)
                                 for (prim, obj), (_, self_obj) in zip(self.bodies[name], self.self_bodies[name])])
                         for name in self.bodies}
        self.place(np.zeros(robot.dof), sorted(self.fixed_links))

    @staticmethod
    def _obstacle_object(obstacle: Obstacle) -> fcl.CollisionObject:
        geometry = fcl_geometry(obstacle.shape, obstacle.size, 0.0)
        return fcl.CollisionObject(geometry, fcl.Transform(np.eye(3), obstacle.center))

    def _box_object(self, name: str, pose: np.ndarray) -> fcl.CollisionObject:
        if name not in self._box_objects:
            self._box_objects[name] = fcl.CollisionObject(fcl_geometry("box", self.cell.box.size, 0.0),
                                                          _transform(pose))
        return self._box_objects[name]

    def obstacles(self, scene: Scene, tasks: list[BoxTask]) -> dict[str, fcl.CollisionObject]:
        """Name -> object of everything the robot must avoid in `scene`."""
        objects = dict(self._static)
        for index in scene.placed:
            name = placed_box_name(index)
            objects[name] = self._box_object(name, tasks[index].place_pose)
        if scene.waiting is not None:
            objects[CONVEYOR_BOX] = self._box_object(CONVEYOR_BOX, tasks[scene.waiting].pick_pose)
        for shift_obstacle in scene_shift_obstacles(self.cell, scene):
            objects[shift_obstacle.name] = self.shift_object(shift_obstacle)
        return objects

    def shift_object(self, obstacle: ShiftObstacle) -> fcl.CollisionObject:
        """The fcl object of a queued box or a keep-out volume (made once)."""
        if obstacle.name not in self._box_objects:
            self._box_objects[obstacle.name] = fcl.CollisionObject(fcl_geometry("box", obstacle.size, 0.0),
                                                                   _transform(obstacle.pose))
        return self._box_objects[obstacle.name]

    def moving_bodies(self, scene: Scene) -> list[str]:
        names = [n for n in self.bodies if n not in self.fixed_links and n != HELD_BOX]
        if scene.held is not None:
            names.append(HELD_BOX)
        return names

    def place(self, q: np.ndarray, names: list[str] | None = None, with_self: bool = True) -> None:
        """Move the robot bodies' fcl objects to configuration q (with_self: the self-check copies too)."""
        model, data, base = self.robot.model, self.robot.data, self.robot.base_translation
        pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
        for name in names or list(self.bodies):
            frame, prims = self._placing[name]
            frame_pose = pin.updateFramePlacement(model, data, frame)
            for origin, obj, self_obj in prims:
                placed = frame_pose * origin  # SE3 product in C++
                transform = fcl.Transform(placed.rotation, placed.translation + base)
                obj.setTransform(transform)
                if with_self:
                    self_obj.setTransform(transform)
