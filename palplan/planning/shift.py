"""A production shift's motions, each planned once for the whole shift: home to the ready pose
above the pick and back, the ready pose to the grasp, and at every slot of every station the
carry there, the way back to the next grasp and the way to the ready pose.

The same slot from the same pick is the same motion on every pallet of a station, so these are
all the motions a shift of any length needs; the timeline says when each runs. Each is planned
in the shift's worst case for it: every place on the belt behind the pick holds a waiting box,
and every station but the one the motion serves is closed (its keep-out volume an obstacle),
whether being exchanged or not. So a motion is free at every moment the timeline may run it.
"""

from __future__ import annotations

from dataclasses import dataclass

from palplan.cellfile.pattern import BoxTask, box_tasks, station_obstacles
from palplan.cellfile.schema import Cell
from palplan.collision.world import Scene
from palplan.errors import UnreachableError
from palplan.ik.solve import IKResult
from palplan.planning.approach import line_heights, vertical_line
from palplan.planning.motions import (
    MotionPlan,
    level_rest,
    line_problems,
    touching,
    unreachable_rest,
)
from palplan.planning.subspace import LevelSubspace
from palplan.production.timeline import (
    CARRY,
    HOME_TO_READY,
    READY_TO_GRASP,
    READY_TO_HOME,
    RELEASE_TO_GRASP,
    RELEASE_TO_READY,
)
from palplan.robot.kinematics import tool_pose
from palplan.robot.model import RobotModel
from palplan.types import RestState

READY_FIELD = "production.ready_above_pick_m"


@dataclass(frozen=True)
class ShiftStates:
    """Where a shift's robot stops: home, the ready pose, the grasp at the pick (the same for
    every box), and the release at every slot of every station."""

    home: RestState
    ready: RestState
    grasp: RestState
    releases: tuple[tuple[RestState, ...], ...]  # [station][slot], fill order

    @property
    def all(self) -> list[RestState]:
        return [self.home, self.ready, self.grasp, *(r for row in self.releases for r in row)]


def slot_tasks(cell: Cell) -> list[BoxTask]:
    """One pallet on each station: box s * slots + k is slot k of station s (its first pallet)."""
    return box_tasks(cell, len(station_obstacles(cell)))


def shift_states(cell: Cell, robot: RobotModel, subspace: LevelSubspace, tasks: list[BoxTask]) -> ShiftStates:
    """IK for the grasp (from home), the ready pose (straight above the grasp) and every release
    (from the grasp). Every rest pose that cannot be reached is named, station and slot, in one
    UnreachableError."""
    home = RestState("home", None, cell.robot.home.copy(), tool_pose(robot, cell.robot.home))
    runs: dict[bytes, IKResult] = {}
    first = tasks[0]
    q_grasp = level_rest(cell, robot, subspace, first.pick_pose, home.q, runs)
    if q_grasp is None:
        raise UnreachableError(cell.path, [unreachable_rest(cell, robot, "the box at the pick", "grasp",
                                                            first.pick_pose, home.q)])
    grasp = RestState("grasp", first.index, q_grasp, tool_pose(robot, q_grasp))
    ready = _ready_state(cell, robot, subspace, grasp)
    problems: list[str] = []
    releases: list[list[RestState]] = [[] for _ in station_obstacles(cell)]
    for task in tasks:
        q = level_rest(cell, robot, subspace, task.place_pose, grasp.q, runs)
        if q is None:
            problems.append(unreachable_rest(cell, robot, task.label, "release", task.place_pose, grasp.q))
            continue
        releases[task.station].append(RestState("release", task.index, q, tool_pose(robot, q)))
    if problems:
        found = [r for row in releases for r in row]
        raise UnreachableError(cell.path, problems + line_problems(cell, robot, subspace, tasks, [grasp, *found]))
    return ShiftStates(home, ready, grasp, tuple(tuple(row) for row in releases))


def _ready_state(cell: Cell, robot: RobotModel, subspace: LevelSubspace, grasp: RestState) -> RestState:
    """The tool production.ready_above_pick_m straight above its pose at the grasp, solved up the
    vertical from the grasp (so on its branch)."""
    height = cell.production.ready_above_pick_m
    heights = line_heights(cell.motion.approach_length, height, cell.planner.line_point_spacing)
    try:
        points = vertical_line(robot, subspace, grasp.q, grasp.tool_pose, heights, cell.ik,
                               f"the ready pose ({READY_FIELD})", cell.path)
    except UnreachableError as error:
        raise UnreachableError(cell.path, [f"{p}: a lower {READY_FIELD}" for p in error.problems]) from None
    q = points[-1]
    return RestState("ready", None, q, tool_pose(robot, q))


@dataclass(frozen=True)
class ShiftPlans:
    """Every motion of a shift, as plans (planning/motions.py's MotionPlan), and where each is."""

    plans: list[MotionPlan]
    by_name: dict[tuple[str, int | None, int | None], int]  # (timeline motion, station, slot) -> plan index


def shift_plans(cell: Cell, tasks: list[BoxTask], states: ShiftStates) -> ShiftPlans:
    """The shift's motions in the worst case of their scenes (the module's docstring). Boxes are
    the slot tasks' (slot_tasks): a motion at station s sees that station's earlier slots."""
    stations = len(states.releases)
    queued = cell.production.queue_max - 1
    every = tuple(range(stations))
    plans: list[MotionPlan] = []
    by_name: dict[tuple[str, int | None, int | None], int] = {}
    at_pick = tasks[0].index  # a box at the pick: every box's pick pose is the same

    def add(name: tuple[str, int | None, int | None], label: str, start: RestState, end: RestState,
            held: int | None, placed: tuple[int, ...], waiting: int | None, closed: tuple[int, ...]) -> None:
        base = Scene(placed=placed, waiting=waiting, held=held, queued=queued, closed=closed)
        scenes = {"transit": base}
        for part, state in (("retreat", start), ("approach", end)):
            if state.kind in ("grasp", "release"):
                scenes[part] = Scene(placed, waiting, held, touching(state, tasks, held), queued, closed)
        by_name[name] = len(plans)
        plans.append(MotionPlan(len(plans), label, start, end, held, scenes, None))

    add((HOME_TO_READY, None, None), "home -> ready", states.home, states.ready, None, (), at_pick, every)
    add((READY_TO_GRASP, None, None), "ready -> grasp", states.ready, states.grasp, None, (), at_pick, every)
    for station, row in enumerate(states.releases):
        others = tuple(k for k in every if k != station)
        for slot, release in enumerate(row):
            task = tasks[release.box]
            earlier = tuple(range(task.index - slot, task.index))
            where = f"station {station + 1}, slot {slot + 1} ({task.label})"
            add((CARRY, station, slot), f"carry to {where}", states.grasp, release, task.index, earlier, None,
                others)
            done = (*earlier, task.index)
            add((RELEASE_TO_GRASP, station, slot), f"{where} -> grasp", release, states.grasp, None, done,
                at_pick, others)
            add((RELEASE_TO_READY, station, slot), f"{where} -> ready", release, states.ready, None, done,
                at_pick, others)
    add((READY_TO_HOME, None, None), "ready -> home", states.ready, states.home, None, (), at_pick, every)
    return ShiftPlans(plans, by_name)
