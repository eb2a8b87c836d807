"""The planner's collision check, in one C++ call per configuration: pinocchio's geometry model of
the robot links, gripper, held box and cell, checked by coal (FCL's successor) with the clearance
as its security margin (a pair collides when its exact distance is below the margin).

The validator measures clearance with python-fcl (collision/world.py and check.py), so a plan is
checked by a second, independent implementation of the same geometry.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from palplan.cellfile.pattern import BoxTask, placed_box_name
from palplan.cellfile.schema import Cell
from palplan.collision.shapes import Primitive, link_primitives
from palplan.collision.world import (
    CONVEYOR_BOX,
    HELD_BOX,
    Scene,
    box_in_tool_frame,
    keep_outs,
    queued_boxes,
)
from palplan.planning.subspace import displacement_bounds, reduced_step_factor
from palplan.robot.model import RobotModel

_SLOT = "slot_{}_{}"  # a placed box, by its station and slot (every pallet on a station fills the same slots)


def _slot_name(task: BoxTask) -> str:
    return _SLOT.format(task.station, task.slot)


def _coal_shape(kind: str, size: np.ndarray) -> coal.CollisionGeometry:
    if kind == "box":
        return coal.Box(*size)
    if kind == "cylinder":
        return coal.Cylinder(float(size[0]), float(size[2]))
    if kind == "sphere":
        return coal.Sphere(float(size[0]))
    raise ValueError(kind)


@dataclass(frozen=True)
class _Pair:
    body: str  # robot body (link, gripper or held box)
    other: str  # obstacle, slot, the conveyor box, or another robot body
    kind: str  # "cell" | "self"


class FastWorld:
    """Every geometry and every pair that any scene may check; a scene switches pairs on and off."""

    def __init__(self, cell: Cell, robot: RobotModel, margin: float, tasks: list[BoxTask],
                 check_step: float | None = None) -> None:
        self.robot = robot
        self.margin = margin
        self.tasks = tasks
        # the most any robot point moves between two checked states (the planner's, unless given)
        self.check_step = cell.planner.check_step if check_step is None else check_step
        self.coarse_steps, self.screen_every = cell.planner.coarse_steps, cell.planner.screen_every
        self.witnesses, self.witness_radius = cell.planner.witnesses, cell.planner.witness_radius
        self._margins: dict[tuple[float, float], _Margins] = {}
        model = robot.model
        self.geometry = pin.GeometryModel()
        owner: list[str] = []  # body or obstacle name of each geometry object

        def add(name: str, joint: int, frame: int, placement: pin.SE3, shape: coal.CollisionGeometry) -> None:
            self.geometry.addGeometryObject(pin.GeometryObject(f"{name}#{len(owner)}", joint, frame, placement, shape))
            owner.append(name)

        moving: set[str] = set()
        fixed: set[str] = set()
        joint_of: dict[str, int] = {}  # each robot body's parent joint (0: fixed to the base)
        prims = {k: v for k, v in link_primitives(cell.robot.urdf_text, cell.robot.urdf_path).items() if v}
        for link, link_prims in prims.items():
            frame_id = model.getFrameId(link)
            frame = model.frames[frame_id]
            (fixed if frame.parentJoint == 0 else moving).add(link)
            joint_of[link] = frame.parentJoint
            for prim in link_prims:
                add(link, frame.parentJoint, frame_id, frame.placement * pin.SE3(prim.origin),
                    _coal_shape(prim.kind, prim.size))
        tool_id = model.getFrameId(cell.robot.tool_frame)
        tool = model.frames[tool_id]
        box = Primitive("box", cell.box.size.copy(), box_in_tool_frame(cell))
        add(HELD_BOX, tool.parentJoint, tool_id, tool.placement * pin.SE3(box.origin), _coal_shape("box", box.size))
        moving.add(HELD_BOX)
        joint_of[HELD_BOX] = tool.parentJoint
        # the model's root is the robot base, which stands at base_translation in the world
        def fixed_pose(world_pose: np.ndarray) -> pin.SE3:
            return pin.SE3(world_pose[:3, :3], world_pose[:3, 3] - robot.base_translation)

        for obstacle in cell.obstacles:
            centre = np.eye(4)
            centre[:3, 3] = obstacle.center
            add(obstacle.name, 0, 0, fixed_pose(centre), _coal_shape(obstacle.shape, obstacle.size))
        first_pallets = [t for t in tasks if t.pallet == t.station]  # each station's first pallet
        for task in first_pallets:
            add(_slot_name(task), 0, 0, fixed_pose(task.place_pose), _coal_shape("box", cell.box.size))
        if tasks:
            add(CONVEYOR_BOX, 0, 0, fixed_pose(tasks[0].pick_pose), _coal_shape("box", cell.box.size))
        # a production shift's: boxes waiting behind the pick, each station's keep-out
        self.queued = [o.name for o in queued_boxes(cell)]
        self.keep_outs = [o.name for o in keep_outs(cell)]
        for shift_obstacle in queued_boxes(cell) + keep_outs(cell):
            add(shift_obstacle.name, 0, 0, fixed_pose(shift_obstacle.pose), _coal_shape("box", shift_obstacle.size))
        environment = ({o.name for o in cell.obstacles} | {_slot_name(t) for t in first_pallets} | {CONVEYOR_BOX}
                       | set(self.queued) | set(self.keep_outs))
        allowed = cell.robot.allowed_self_pairs
        self.pairs: list[_Pair] = []
        bodies = sorted(moving | fixed)
        for i, a in enumerate(owner):
            for j in range(i + 1, len(owner)):
                b = owner[j]
                if a in moving and b in environment:
                    pair = _Pair(a, b, "cell")
                elif b in moving and a in environment:
                    pair = _Pair(b, a, "cell")
                elif a in bodies and b in bodies and a != b and frozenset((a, b)) not in allowed:
                    pair = _Pair(a, b, "self")
                else:
                    continue
                self.geometry.addCollisionPair(pin.CollisionPair(i, j))
                self.pairs.append(pair)
        # the share of a step's motion bound (check_step) two robot bodies can move relative to
        # each other: only the joints between them move one in the other's frame
        self.step_shares = _pair_step_shares(robot, cell, margin, prims, joint_of, self.pairs)

    def checker(self, scene: Scene, extra_margin: float = 0.0, room: float = 0.0) -> FastChecker:
        return FastChecker(self, scene, extra_margin, room)

    def margins(self, extra_margin: float, room: float) -> _Margins:
        """The shared data for these margins (made on first use; a forked child has its own copy)."""
        key = (extra_margin, room)
        if key not in self._margins:
            self._margins[key] = _Margins(self, extra_margin, room)
        return self._margins[key]

    def path_checker(self, scene: Scene, room: float = 0.0) -> PathChecker:
        return PathChecker(self, scene, room)


def _pair_step_shares(robot: RobotModel, cell: Cell, margin: float, prims: dict[str, list[Primitive]],
                      joint_of: dict[str, int], pairs: list[_Pair]) -> list[float]:
    """Per pair, the most its moving body can move relative to the other body, as a share of the
    most any robot point moves (the joints' step bound, displacement_bounds): only the joints
    between the two bodies move one in the other's frame (all of them against the cell), and only
    the moving body's own points count. The larger share of the two step rules, in the level
    sub-space (planner) and in all six joints (the optimiser's laws)."""
    radii = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, margin)
    own: dict[str, np.ndarray] = {}  # each moving body's own displacement bounds

    def body_radii(body: str) -> np.ndarray:
        if body not in own:
            own[body] = (displacement_bounds(robot, {}, cell.box.reach_from_tool, cell.robot.tool_frame, margin)
                         if body == HELD_BOX else displacement_bounds(robot, {body: prims[body]}, 0.0, "", margin))
        return own[body]

    shares = []
    for pair in pairs:
        fixed_joint = 0 if pair.kind == "cell" else min(joint_of[pair.body], joint_of[pair.other])
        moving = pair.body if pair.kind == "cell" or joint_of[pair.body] >= joint_of[pair.other] else pair.other
        past = np.array([float(i + 1 > fixed_joint) for i in range(robot.dof)])  # the joints between
        moved = body_radii(moving) * past
        reduced = reduced_step_factor(moved) / reduced_step_factor(radii)
        full = float(np.linalg.norm(moved) / np.linalg.norm(radii))
        shares.append(max(reduced, full))
    return shares


class _Margins:
    """pinocchio's data for one set of margins, shared by the checkers that use them (making it
    costs more than a hundred checks): the pairs of the checker that used it last are on."""

    def __init__(self, world: FastWorld, extra_margin: float, room: float) -> None:
        self.data = world.robot.model.createData()
        self.geometry_data = pin.GeometryData(world.geometry)
        for k, pair in enumerate(world.pairs):
            self.geometry_data.collisionRequests[k].security_margin = (
                world.margin + extra_margin * world.step_shares[k] + (room if pair.kind == "cell" else 0.0))
            self.geometry_data.deactivateCollisionPair(k)
        self.active: np.ndarray | None = np.zeros(len(world.pairs), dtype=bool)  # None: not known
        self.owner: FastChecker | None = None

    def take(self, checker: FastChecker) -> None:
        """Switch on the checker's pairs (only those that differ from the last user's; all of them
        after a switch that was interrupted)."""
        previous, self.active, self.owner = self.active, None, None  # unknown until every pair is switched
        changed = range(len(checker.active)) if previous is None else np.flatnonzero(previous != checker.active)
        for k in changed:
            if checker.active[k]:
                self.geometry_data.activateCollisionPair(int(k))
            else:
                self.geometry_data.deactivateCollisionPair(int(k))
        self.active, self.owner = checker.active, checker


class FastChecker:
    """Collision-free within the margin (plus extra_margin), in one scene, the robot's bodies kept
    `room` further from the cell than that; counts its calls."""

    def __init__(self, world: FastWorld, scene: Scene, extra_margin: float = 0.0, room: float = 0.0) -> None:
        self.world = world
        self.scene = scene
        slots = {_slot_name(world.tasks[i]): placed_box_name(i) for i in scene.placed}
        self.slots = slots
        closed = set(scene.closed)
        absent = set(world.queued[scene.queued:]) | {n for k, n in enumerate(world.keep_outs) if k not in closed}
        self.active = np.array([pair.other not in absent and self._active(pair, scene, slots) for pair in world.pairs],
                               dtype=bool)
        self._margins = world.margins(extra_margin, room)
        self.calls = 0

    def _ready(self) -> _Margins:
        if self._margins.owner is not self:
            self._margins.take(self)
        return self._margins

    @staticmethod
    def _active(pair: _Pair, scene: Scene, slots: dict[str, str]) -> bool:
        if HELD_BOX in (pair.body, pair.other) and scene.held is None:
            return False
        if pair.kind == "self":
            return True
        other = pair.other
        if other.startswith("slot_"):
            if other not in slots:
                return False
            other = slots[other]  # the placed box's own name, as allowed touches name it
        elif other == CONVEYOR_BOX and scene.waiting is None:
            return False
        return (pair.body, other) not in scene.touching

    def valid(self, q: np.ndarray) -> bool:
        self.calls += 1
        margins = self._margins if self._margins.owner is self else self._ready()
        return not pin.computeCollisions(self.world.robot.model, margins.data, self.world.geometry,
                                         margins.geometry_data, np.asarray(q, dtype=float), True)

    def collisions(self, q: np.ndarray) -> list[str]:
        """'body - other' for every active pair closer than the margin at q (for error messages)."""
        margins = self._ready()
        pin.computeCollisions(self.world.robot.model, margins.data, self.world.geometry, margins.geometry_data,
                              np.asarray(q, dtype=float), False)
        found = []
        for k, pair in enumerate(self.world.pairs):
            if self.active[k] and margins.geometry_data.collisionResults[k].isCollision():
                name = f"{pair.body} - {self.slots.get(pair.other, pair.other)}"
                if name not in found:
                    found.append(name)
        return found


def first_not_free(states: np.ndarray, fine: FastChecker, levels: Sequence[tuple[FastChecker, int]],
                   screen_every: int) -> int:
    """The index of a state found not free for `fine` (the first the checks came upon: the screen
    goes first), or -1 when every state is free; neighbours are close enough that `fine`'s margin
    covers the motion between them. A state free for a level's checker (a margin larger by at
    least `reach` such motions) proves its `reach` neighbours on either side without a check of
    their own, so roomy stretches cost about one check in 2 reach + 1. Levels come widest first;
    where one fails, it is not tried again within its reach (it is tight there). A sparse screen
    first checks every `screen_every`-th state (0: none)."""
    count = len(states)
    if count == 1:
        return 0 if not fine.valid(states[0]) else -1  # one state proves nothing around it: the plain check
    proven = np.zeros(count, dtype=bool)
    # a path that collides mostly does so over a stretch (a bulge into an obstacle): a sparse
    # screen finds it in a fraction of the checks; the states it finds free need no other check
    screen = np.arange(screen_every // 2, count, screen_every) if screen_every > 0 else np.arange(0)
    for k in screen:
        if not fine.valid(states[k]):
            return int(k)
    proven[screen] = True
    levels = [(checker, reach) for checker, reach in levels if reach > 0]
    tight_until = [-1] * len(levels)  # per level: it failed near here, up to this state
    narrowest = levels[-1][1] if levels else 0
    index = 0
    while index < count:
        if proven[index]:
            index += 1
            continue
        for number, (checker, reach) in enumerate(levels):
            if index <= tight_until[number]:
                continue
            anchor = min(index + reach, count - 1)
            if checker.valid(states[anchor]):
                proven[max(0, anchor - reach):anchor + reach + 1] = True
                break
            tight_until[number] = anchor + reach
        else:
            anchor = min(index + narrowest, count - 1)
            for k in range(index, anchor + 1):
                if not proven[k] and not fine.valid(states[k]):
                    return k
            proven[index:anchor + 1] = True
            index = anchor + 1
    return -1


class Witnesses:
    """States a scene's row checks found not free, the latest first (at most `keep`): a later row
    that passes within `radius` of one (joint space, 2-norm) checks its state nearest to it first.
    A job's candidate paths cut across the same corners of the same obstacles, so that one check
    often finds what the row's own pass finds only after several. The row's verdict is the same;
    only the state named may differ."""

    def __init__(self, keep: int, radius: float) -> None:
        self.keep, self._radius_squared = keep, radius * radius
        self._states: list[np.ndarray] = []

    def nearest_not_free(self, states: np.ndarray, valid: Callable[[np.ndarray], bool]) -> int:
        """The index of the row's state nearest a witness, within the radius, that `valid` finds not
        free (that witness then comes first), or -1: none found so (the row may still not be free).
        A row of one state is left to its own check; each state is tried once."""
        if len(states) < 2:
            return -1
        tried: set[int] = set()
        for number, witness in enumerate(self._states):
            offsets = states - witness
            distances = np.einsum("ij,ij->i", offsets, offsets)
            nearest = int(np.argmin(distances))
            if distances[nearest] > self._radius_squared or nearest in tried:
                continue
            tried.add(nearest)
            if not valid(states[nearest]):
                self._states.insert(0, self._states.pop(number))
                return nearest
        return -1

    def add(self, state: np.ndarray) -> None:
        if self.keep > 0:
            self._states.insert(0, np.array(state, dtype=float))
            del self._states[self.keep:]


class PathChecker:
    """One scene's checks for rows of states no more than the world's check_step of robot motion
    apart: one state at a time (`valid`), or a whole row with the coarse pass (`states_free`),
    the states last found not free tried first (Witnesses); with `room`, the robot kept that
    much further from the cell (not from itself)."""

    def __init__(self, world: FastWorld, scene: Scene, room: float = 0.0) -> None:
        self.fine = world.checker(scene, room=room)
        self.levels = [(world.checker(scene, extra_margin=steps * world.check_step, room=room), steps)
                       for steps in world.coarse_steps]
        self.screen_every = world.screen_every
        self.witnesses = Witnesses(world.witnesses, world.witness_radius)

    @property
    def calls(self) -> int:
        return self.fine.calls + sum(checker.calls for checker, _ in self.levels)

    def valid(self, q: np.ndarray) -> bool:
        return self.fine.valid(q)

    def why_not(self, q: np.ndarray) -> str:
        """What is within the margin at q, or '' when nothing is."""
        pairs = self.fine.collisions(q)
        return (f"{', '.join(pairs)} within the planner's margin of {self.fine.world.margin * 1000:.0f} mm "
                f"(motion.clearance_min_m plus planner.padding_m)") if pairs else ""

    def states_free(self, states: np.ndarray) -> bool:
        return self.first_not_free(states) < 0

    def first_not_free(self, states: np.ndarray) -> int:
        at = self.witnesses.nearest_not_free(states, self.fine.valid)
        if at < 0:
            at = first_not_free(states, self.fine, self.levels, self.screen_every)
            if at >= 0:
                self.witnesses.add(states[at])
        return at


class LazyPathChecker:
    """A PathChecker made on first use: for checks most motions never make, such as the
    shortcuts' room."""

    def __init__(self, world: FastWorld, scene: Scene, room: float = 0.0) -> None:
        self._make = lambda: PathChecker(world, scene, room)
        self._checker: PathChecker | None = None

    @property
    def calls(self) -> int:
        return 0 if self._checker is None else self._checker.calls

    def first_not_free(self, states: np.ndarray) -> int:
        if self._checker is None:
            self._checker = self._make()
        return self._checker.first_not_free(states)
