"""The job as motions: IK for every rest pose, vertical lines, transits, and the scene of each part."""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np

from palplan.cellfile.pattern import BoxTask, footprint_half, placed_box_name, rectangle_gaps
from palplan.cellfile.schema import Cell
from palplan.collision.fast import FastWorld, LazyPathChecker
from palplan.collision.world import CONVEYOR_BOX, HELD_BOX, Scene, box_in_tool_frame
from palplan.errors import PlanningError, RetimingError, UnreachableError
from palplan.geometry import invert, make_pose, rot_z, translate
from palplan.ik.solve import IKResult, solve_ik
from palplan.parallel import SharedWork
from palplan.planning.approach import extended_line, line_heights, vertical_line
from palplan.planning.similar import Kind, examples_for, leaders_and_followers
from palplan.planning.subspace import LevelSubspace, settled
from palplan.planning.transit import TransitChecks, plan_transit
from palplan.robot.kinematics import tool_pose, tool_poses, wrist_reach
from palplan.robot.model import RobotModel
from palplan.timing.fit import transit_bounds
from palplan.timing.line import line_shape
from palplan.types import MotionPath, RestState, VerticalLine


def tool_targets(cell: Cell, box_pose: np.ndarray) -> list[np.ndarray]:
    """Tool poses that grip a box at `box_pose`: one, or two when the box is symmetric in yaw."""
    tool = box_pose @ invert(box_in_tool_frame(cell))
    targets = [tool]
    if cell.box.symmetric_yaw:
        targets.append(box_pose @ make_pose(rot_z(math.pi), np.zeros(3)) @ invert(box_in_tool_frame(cell)))
    return targets


def rest_states(cell: Cell, robot: RobotModel, subspace: LevelSubspace, tasks: list[BoxTask]) -> list[RestState]:
    """home, grasp 1, release 1, ..., home: IK for each, chosen by continuity from the one before.
    The same slot reached from the same configuration (on the next pallet) is solved once."""
    home = RestState("home", None, cell.robot.home.copy(), tool_pose(robot, cell.robot.home))
    states = [home]
    problems: list[str] = []
    previous = home.q
    solved: dict[tuple, np.ndarray | None] = {}
    known: dict[tuple, list[np.ndarray]] = {}  # solutions found per slot
    runs: dict[bytes, IKResult] = {}  # the IK's runs, by target, seed and limits
    for task in tasks:
        for kind, box_pose in (("grasp", task.pick_pose), ("release", task.place_pose)):
            key = (kind, task.station, task.slot, previous.tobytes())
            if key not in solved:
                q_level = level_rest(cell, robot, subspace, box_pose, previous, runs)
                solved[key] = None if q_level is None else _snap(q_level, known.setdefault(key[:3], []))
                if q_level is None:
                    problems.append(unreachable_rest(cell, robot, task.label, kind, box_pose, previous))
            q = solved[key]
            if q is None:
                continue
            states.append(RestState(kind, task.index, q, tool_pose(robot, q)))
            previous = q
    if problems:
        # the slots whose rest pose is reachable but whose vertical line is not are named too
        raise UnreachableError(cell.path, problems + line_problems(cell, robot, subspace, tasks, states[1:]))
    states.append(home)
    return states


def level_rest(cell: Cell, robot: RobotModel, subspace: LevelSubspace, box_pose: np.ndarray,
               previous: np.ndarray, runs: dict[bytes, IKResult]) -> np.ndarray | None:
    """The configuration gripping a box at `box_pose`, in the level-tool sub-space, nearest to
    `previous` in time at full speed (the best IK solution that settles there); None if none."""
    targets = tool_targets(cell, box_pose)
    weights = 1.0 / robot.velocity_limit
    level = (settled(robot, subspace, s.q, targets, cell.ik.position_tolerance, cell.ik.orientation_tolerance)
             for s in solve_ik(robot, targets, previous, cell.ik, weights, known=runs))
    return next((q for q in level if q is not None), None)


def unreachable_rest(cell: Cell, robot: RobotModel, label: str, kind: str, box_pose: np.ndarray,
                     previous: np.ndarray) -> str:
    """Why no configuration grips a box at `box_pose` (level_rest found none), naming it."""
    return (f"{label} {kind} at {np.round(box_pose[:3, 3], 4).tolist()}: "
            + diagnose_unreachable(cell, robot, tool_targets(cell, box_pose), previous, 1.0 / robot.velocity_limit))


def line_problems(cell: Cell, robot: RobotModel, subspace: LevelSubspace, tasks: list[BoxTask],
                   states: list[RestState]) -> list[str]:
    """What stops the vertical line at each of these rest states, where one does."""
    problems: list[str] = []
    seen: set[bytes] = set()
    for state in states:
        if state.box is None or _line_key(state) in seen:
            continue
        seen.add(_line_key(state))
        try:
            _rest_line(cell, robot, subspace, _line_rule(cell, tasks, state), state,
                      f"{tasks[state.box].label} {state.kind}")
        except UnreachableError as error:
            problems.extend(error.problems)
    return problems


def _snap(q: np.ndarray, known: list[np.ndarray]) -> np.ndarray:
    """The solution found before for this slot when q is the same one to within 1e-7 rad (other
    seeds converge to it with other rounding), so that paths repeat exactly pallet after pallet."""
    for other in known:
        if np.max(np.abs(other - q)) < 1e-7:
            return other
    known.append(q)
    return q


def diagnose_unreachable(cell: Cell, robot: RobotModel, targets: list[np.ndarray], previous: np.ndarray,
                         weights: np.ndarray) -> str:
    """Say why: IK again with A1 free over a whole turn tells a range problem from a reach problem."""
    lower, upper = robot.lower.copy(), robot.upper.copy()
    lower[0], upper[0] = -math.pi * 1.25, math.pi * 1.25
    relaxed = solve_ik(robot, targets, previous, cell.ik, weights, lower, upper)
    name = robot.joint_names[0]
    limits = f"[{math.degrees(robot.lower[0]):.0f}, {math.degrees(robot.upper[0]):.0f}] deg"
    if relaxed:
        a1 = math.degrees(relaxed[0].q[0])
        if not robot.lower[0] <= relaxed[0].q[0] <= robot.upper[0]:
            return (f"no IK solution within the joint limits; it needs A1 ({name}) = {a1:.1f} deg, "
                    f"outside A1's range {limits}")
        return (f"no IK solution with the tool pointing down within the joint limits (one reaches the pose "
                f"with A1 = {a1:.1f} deg, A5 = {math.degrees(relaxed[0].q[4]):.1f} deg, but off the level-tool "
                f"sub-space or outside another joint's limits)")
    delta = targets[0][:3, 3] - robot.base_translation
    where = (f"azimuth {math.degrees(math.atan2(delta[1], delta[0])):.1f} deg, "
             f"{float(np.hypot(delta[0], delta[1])):.3f} m from the A1 axis")
    distance, reach = min(wrist_reach(robot, t) for t in targets)
    if distance > reach:
        return (f"no IK solution even with A1 free: out of the arm's reach ({where}; the wrist point "
                f"{distance:.3f} m from A2, the arm reaches {reach:.3f} m)")
    return (f"no IK solution found from any seed, though the wrist point is within the arm's reach "
            f"({where}; {distance:.3f} m from A2, the arm reaches {reach:.3f} m): a joint limit or the "
            f"wrist's singularity on the way")


# a tenth of the validator's tolerance on the clearance: a line held onto the vertical keeps a held
# box beside its neighbour at exactly the clearance within it
ON_VERTICAL_M = 1e-10
_VERTICAL_HALVINGS = 4  # the spacing of a line held onto the vertical is halved at most this often
Lines = dict[bytes, tuple[VerticalLine, dict[float, VerticalLine | None]]]  # by rest state: the spec's, longer
Failure = PlanningError | RetimingError  # a motion's, raised once every motion that can be planned is


def rest_lines(cell: Cell, robot: RobotModel, subspace: LevelSubspace, tasks: list[BoxTask],
               states: list[RestState], plans: list[MotionPlan] | None = None) -> Lines:
    """The vertical line at every rest state a motion leaves or reaches (home has none), and the
    line continued up by each of timing.line_extensions_m; once per rest state (one motion's
    approach is the next one's retreat), shared with the other core. plans: the motions (the
    job's between consecutive states, unless given)."""
    # each rest state's lines, labelled by the first motion that uses them: the same error as
    # when solved motion by motion (a line failing first in motion order is raised first)
    first_use: dict[bytes, tuple[RestState, str, str]] = {}
    for p in job_motion_plans(tasks, states) if plans is None else plans:
        if p.reuses is None:
            for state, name in ((p.start, "retreat"), (p.end, "approach")):
                if has_line(state):
                    first_use.setdefault(_line_key(state), (state, f"{p.label} {name}", p.label))

    def lines_of(use: tuple[RestState, str, str]) -> tuple[VerticalLine, dict[float, VerticalLine | None]] | list[str]:
        """The lines, or what stops the spec's line (every such state is named in one error)."""
        state, label, motion_label = use
        rule = _line_rule(cell, tasks, state)
        try:
            exact, spacing = _rest_line(cell, robot, subspace, rule, state, label)
        except UnreachableError as error:
            return error.problems
        return exact, _longer_lines(cell, robot, subspace, state, exact, motion_label, rule.on_vertical, spacing)

    found = SharedWork(lines_of, list(first_use.values())).results()
    problems = [problem for lines in found if isinstance(lines, list) for problem in lines]
    if problems:
        raise UnreachableError(cell.path, problems)
    return dict(zip(first_use, found))


@dataclass(frozen=True)
class LineRule:
    """How the vertical line at one rest state is made: its length, and whether its points are
    held onto the vertical exactly (a neighbour nearer than the planner's margin beside the held
    box: there the planner's padding cannot cover the IK's tolerance, nor its spline's bow)."""

    length: float  # m above the rest pose: motion.approach_length_m, or more to clear near neighbours
    on_vertical: bool


def _line_rule(cell: Cell, tasks: list[BoxTask], state: RestState) -> LineRule:
    """The line at a release beside boxes placed nearer than the planner's margin rises until
    the held box clears their tops by that margin: the transit then begins and ends with every
    box at least the margin away, as the planner checks it, and the box passes its neighbours on
    the straight line alone, which keeps the clearance exactly."""
    rule = cell.motion.approach_length
    near = _near_neighbours(cell, tasks, state)
    if not near:
        return LineRule(rule, False)
    half_height = float(cell.box.size[2]) / 2.0
    bottom = float(tasks[state.box].place_pose[2, 3]) - half_height
    tops = max(float(tasks[b].place_pose[2, 3]) + half_height for b in near)
    return LineRule(max(rule, tops + _planner_margin(cell) - bottom), True)


def _planner_margin(cell: Cell) -> float:
    return cell.motion.clearance_min + cell.planner.padding


def _near_neighbours(cell: Cell, tasks: list[BoxTask], state: RestState) -> tuple[int, ...]:
    """Boxes placed before the one released at `state` (on its pallet, other than what it stands
    on) nearer to it than the planner's margin, across and up: what its line passes beside."""
    if state.kind != "release" or state.box is None:
        return ()
    task = tasks[state.box]
    supports = task.place_supports or (task.place_support,)
    # the pallet's boxes come one after the other in the job, from its first slot on
    earlier = [t for t in tasks[task.index - task.slot:task.index] if placed_box_name(t.index) not in supports]
    if not earlier:
        return ()
    margin = _planner_margin(cell)
    size = cell.box.size
    turn = task.place_pose[:2, :2].T  # world -> the released box's frame
    centres = np.array([turn @ (t.place_pose[:2, 3] - task.place_pose[:2, 3]) for t in earlier])
    halves = np.array([footprint_half(size, _yaw(turn @ t.place_pose[:2, :2])) for t in earlier])
    across = rectangle_gaps(centres, halves, np.zeros(2), size[:2] / 2.0)
    up = np.array([abs(t.place_pose[2, 3] - task.place_pose[2, 3]) - size[2] for t in earlier])
    return tuple(t.index for t, a, u in zip(earlier, across, up) if a < margin and u < margin)


def _yaw(rotation: np.ndarray) -> float:
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def _rest_line(cell: Cell, robot: RobotModel, subspace: LevelSubspace, rule: LineRule, state: RestState,
              label: str) -> tuple[VerticalLine, float]:
    """The line at a rest state as its rule says, and its points' spacing. A line held onto the
    vertical has its points settled there, at planner.line_point_spacing_m or halved until the
    spline through them (the time law's path) keeps to the vertical too."""
    spacing = cell.planner.line_point_spacing
    for _ in range(_VERTICAL_HALVINGS + 1 if rule.on_vertical else 1):
        heights = line_heights(cell.motion.approach_length, rule.length, spacing)
        points = vertical_line(robot, subspace, state.q, state.tool_pose, heights, cell.ik, label, cell.path)
        if not rule.on_vertical:
            return VerticalLine(heights, points), spacing
        points = _onto_vertical(cell, robot, subspace, state.tool_pose, heights, points, label)
        off = _spline_off_vertical(cell, robot, state.tool_pose, heights, points)
        if off <= ON_VERTICAL_M:
            return VerticalLine(heights, points), spacing
        spacing /= 2.0
    raise UnreachableError(cell.path, [f"{label}: the vertical line's spline leaves the vertical by {off:.1e} m "
                                       f"with its points {spacing * 2.0 * 1000:.2f} mm apart, more than the "
                                       f"{ON_VERTICAL_M:.0e} m a box beside its neighbour at the clearance allows"])


def _onto_vertical(cell: Cell, robot: RobotModel, subspace: LevelSubspace, rest_pose: np.ndarray,
                   heights: np.ndarray, points: np.ndarray, label: str) -> np.ndarray:
    """The line's points settled onto the vertical through the rest pose to within ON_VERTICAL_M."""
    settled_points = [points[0]]
    for height, q in zip(heights[1:], points[1:]):
        target = translate(rest_pose, np.array([0.0, 0.0, float(height)]))
        on = settled(robot, subspace, q, [target], ON_VERTICAL_M, cell.ik.orientation_tolerance)
        if on is None:
            raise UnreachableError(cell.path, [f"{label}: the vertical line cannot be held within "
                                               f"{ON_VERTICAL_M:.0e} m of the vertical {height:.3f} m above the "
                                               "rest pose"])
        settled_points.append(on)
    return np.array(settled_points)


def _spline_off_vertical(cell: Cell, robot: RobotModel, rest_pose: np.ndarray, heights: np.ndarray,
                         points: np.ndarray) -> float:
    """How far the held box's corners stray from their verticals along the line's spline, midway
    between its points (where a spline strays most): the tool tip's offset plus its yaw's."""
    middle = (heights[:-1] + heights[1:]) / 2.0
    poses = tool_poses(robot, line_shape(heights, points)(middle))
    offset = np.hypot(poses[:, 0, 3] - rest_pose[0, 3], poses[:, 1, 3] - rest_pose[1, 3])
    yaw = np.abs(np.arctan2(poses[:, 1, 0] * rest_pose[0, 0] - poses[:, 0, 0] * rest_pose[1, 0],
                            poses[:, 0, 0] * rest_pose[0, 0] + poses[:, 1, 0] * rest_pose[1, 0]))
    return float(np.max(offset + yaw * np.linalg.norm(cell.box.size[:2]) / 2.0))


def motion_paths(cell: Cell, robot: RobotModel, subspace: LevelSubspace, tasks: list[BoxTask],
                 states: list[RestState], world: FastWorld, max_step: float,
                 lines: Lines | None = None) -> list[MotionPath]:
    """One path per pair of consecutive rest states: exact vertical lines at both ends (rest_lines,
    solved here if not given), a planned transit (a polyline of vias) between their tops. The
    transits are shared with the other core; every result depends only on its own inputs."""
    plans = job_motion_plans(tasks, states)
    if lines is None:
        lines = rest_lines(cell, robot, subspace, tasks, states)
    return planned_motions(cell, robot, subspace, plans, world, max_step, lines)


def planned_motions(cell: Cell, robot: RobotModel, subspace: LevelSubspace, plans: list[MotionPlan],
                    world: FastWorld, max_step: float, lines: Lines) -> list[MotionPath]:
    """The path of every motion planned (a motion that reuses an earlier one takes its path).
    Where motions cannot be planned, the error is the earliest one's, naming the others."""
    unique = [p for p in plans if p.reuses is None]

    def planned(p: MotionPlan, examples: list[np.ndarray]) -> MotionPath | Failure:
        try:
            return _plan_motion(cell, robot, subspace, world, p, max_step, lines, examples)
        except (PlanningError, RetimingError) as error:  # raised once every motion that can be planned is
            error.__traceback__ = error.__context__ = None  # not the search's frames, kept till then
            return error

    # the first motion of each kind first; a path it had to search is tried for the others
    leaders, followers = leaders_and_followers(unique, _kind)
    # a leader no follower takes an example from (a kind of its own, such as the last motion
    # home) waits for nothing and is planned with the followers
    wanted = {kind for p in followers for kind in (_kind(p), _kind(p)[::-1])}
    alone = [p for p in leaders if _kind(p) not in wanted]
    leaders = [p for p in leaders if _kind(p) in wanted]
    paths = dict(zip((p.index for p in leaders), SharedWork(lambda p: planned(p, []), leaders).results()))
    # a kind whose first motion failed: the others go round the same obstacles, and each search
    # would spend the whole budget to fail the same way
    failed_kinds = {_kind(p) for p in leaders if isinstance(paths[p.index], Failure)}
    untried = [p for p in followers if _kind(p) in failed_kinds]
    followers = [p for p in followers if _kind(p) not in failed_kinds]
    searched = {_kind(p): paths[p.index].transit for p in leaders
                if not isinstance(paths[p.index], Failure) and paths[p.index].plan_stats.get("searched")}
    # the longest work first (started last, one core would finish it alone): the leaders with no
    # example to try, then the followers furthest from their leader (their example is the least
    # likely to fit)
    leader_of = {_kind(p): p for p in leaders}
    rest = alone + sorted(followers, key=lambda p: -_ends_apart(p, leader_of[_kind(p)]))
    examples = {p.index: examples_for(_kind(p), searched) for p in followers}
    paths |= dict(zip((p.index for p in rest), SharedWork(
        lambda p: planned(p, examples.get(p.index, [])), rest).results()))
    _raise_earliest_failure(plans, paths, untried)
    motions: list[MotionPath] = []
    for p in plans:
        if p.reuses is None:
            motions.append(paths[p.index])
        else:
            motions.append(replace(motions[p.reuses], label=p.label, start=p.start, end=p.end, held=p.held,
                                   scenes=p.scenes, plan_stats={"planner": "reused", "checks": 0, "time_s": 0.0},
                                   reuses=p.reuses))
    return motions


def _raise_earliest_failure(plans: list[MotionPlan], paths: dict[int, MotionPath | Failure],
                            untried: list[MotionPlan]) -> None:
    """The earliest motion's error, if any failed, naming the other motions that failed and those
    not tried (of a kind whose first motion failed)."""
    failed = sorted(index for index, path in paths.items() if isinstance(path, Failure))
    if not failed:
        return
    first = paths[failed[0]]
    label = {p.index: p.label for p in plans}

    def named(labels: list[str]) -> str:
        return ", ".join(f"'{name}'" for name in labels)

    notes = []
    if failed[1:]:
        notes.append("also not planned: " + named([label[i] for i in failed[1:]]))
    if untried:
        notes.append("not tried, as the first of their kind failed: "
                     + named([p.label for p in sorted(untried, key=lambda p: p.index)]))
    if notes:
        first = copy.copy(first)
        first.args = (f"{first}; {'; '.join(notes)}",)
    raise first


def _ends_apart(plan: MotionPlan, other: MotionPlan) -> float:
    """How far apart two motions' rest states are, start to start plus end to end (rad)."""
    return float(np.linalg.norm(plan.start.q - other.start.q) + np.linalg.norm(plan.end.q - other.end.q))


@dataclass(frozen=True)
class MotionPlan:
    """A motion before its path: its rest states, what it holds, its scenes, and the earlier
    motion it repeats, if any."""

    index: int
    label: str
    start: RestState
    end: RestState
    held: int | None
    scenes: dict[str, Scene]
    reuses: int | None


def job_motion_plans(tasks: list[BoxTask], states: list[RestState]) -> list[MotionPlan]:
    placed: list[int] = []
    plans: list[MotionPlan] = []
    seen: dict[tuple, int] = {}
    for index, (start, end) in enumerate(zip(states[:-1], states[1:])):
        held = start.box if start.kind == "grasp" else None
        waiting = end.box if end.kind == "grasp" else None
        if held is not None and placed and tasks[placed[-1]].pallet != tasks[held].pallet:
            placed = []  # the full pallet has given way to an empty one
        label = f"motion {index + 1} ({_describe(start)} -> {_describe(end)})"
        base = Scene(placed=tuple(placed), waiting=waiting, held=held)
        scenes = {"transit": base}
        if has_line(start):
            scenes["retreat"] = Scene(base.placed, base.waiting, held, touching(start, tasks, held))
        if has_line(end):
            scenes["approach"] = Scene(base.placed, base.waiting, held, touching(end, tasks, held))
        # the same slots, configurations and scene as a motion before (on an earlier pallet): the
        # same path
        key = (start.kind, _slot(start, tasks), start.q.tobytes(), end.kind, _slot(end, tasks), end.q.tobytes(),
               tuple(tasks[b].slot for b in placed), held is not None, waiting is not None)
        plans.append(MotionPlan(index, label, start, end, held, scenes, seen.get(key)))
        seen.setdefault(key, index)
        if end.kind == "release":
            placed.append(end.box)
    return plans


def _line_key(state: RestState) -> bytes:
    return state.q.tobytes() + state.tool_pose.tobytes()


def _longer_lines(cell: Cell, robot: RobotModel, subspace: LevelSubspace, state: RestState, exact: VerticalLine,
                  label: str, on_vertical: bool, spacing: float) -> dict[float, VerticalLine | None]:
    """The line continued up by each of timing.line_extensions_m, None from where it is out of
    reach; a line held onto the vertical is continued so too, at its own spacing."""
    found: dict[float, VerticalLine | None] = {}
    base: VerticalLine | None = exact
    done = 0.0
    for extra in cell.timing.line_extensions:  # each from the one below: higher is further out
        try:
            base = None if base is None else extended_line(
                robot, subspace, base, state.tool_pose, extra - done, spacing, cell.ik, label, cell.path)
            if base is not None and on_vertical:
                base = VerticalLine(base.heights, _onto_vertical(cell, robot, subspace, state.tool_pose,
                                                                 base.heights, base.points, label))
        except UnreachableError:
            base = None  # the arm cannot reach that high there
        found[extra], done = base, extra
    return found


def _kind(plan: MotionPlan) -> Kind:
    return (plan.start.kind, plan.end.kind)


def _plan_motion(cell: Cell, robot: RobotModel, subspace: LevelSubspace, world: FastWorld, plan: MotionPlan,
                 max_step: float, lines: Lines, examples: list[np.ndarray]) -> MotionPath:
    """The vertical lines at both ends (solved before) and a planned transit between their tops;
    examples: similar transits' interior vias, tried before OMPL, then again from above the ends."""
    start, end = plan.start, plan.end
    retreat = lines[_line_key(start)][0] if has_line(start) else None
    approach = lines[_line_key(end)][0] if has_line(end) else None
    longer_lines = {name: lines[_line_key(state)][1] for name, state in (("retreat", start), ("approach", end))
                    if has_line(state)}
    top_start = retreat.points[-1] if retreat is not None else start.q
    top_end = approach.points[-1] if approach is not None else end.q
    checker = world.path_checker(plan.scenes["transit"])
    roomy = LazyPathChecker(world, plan.scenes["transit"], cell.planner.shortcut_room)
    ends = ((start, top_start, retreat), (end, top_end, approach))
    tried = itertools.chain(examples, _raised_examples(cell, robot, subspace, examples, ends))
    checks = TransitChecks(checker.valid, checker.first_not_free, checker.why_not,
                           lambda: checker.calls + roomy.calls, roomy.first_not_free)
    transit, stats = plan_transit(robot, subspace, top_start, top_end, checks, cell.planner,
                                  max_step, cell.planner.seed + plan.index, plan.label,
                                  _lifted_vias(cell, robot, subspace, ends), tried,
                                  transit_bounds(robot, cell, (top_start, top_end), plan.held is not None))
    stats["checks"] = checker.calls + roomy.calls
    return MotionPath(label=plan.label, start=start, end=end, held=plan.held, retreat=retreat, transit=transit,
                      approach=approach, scenes=plan.scenes, plan_stats=stats, longer_lines=longer_lines)


def _raised_examples(cell: Cell, robot: RobotModel, subspace: LevelSubspace, examples: list[np.ndarray],
                     ends: tuple[tuple[RestState, np.ndarray, VerticalLine | None], ...]) -> Iterator[np.ndarray]:
    """The examples (interior vias, reduced) through a via above an end, then with their own vias
    raised. Lazy: each pose is solved, once, only when the candidates before it were not free."""
    if not examples:
        return
    solved: dict[tuple[int, float], np.ndarray | None] = {}

    def above(end: int, lift: float) -> np.ndarray | None:
        """The reduced configuration `lift` above end's line top (0: the start, 1: the end)."""
        if (end, lift) not in solved:
            solved[end, lift] = _above_line_top(cell, robot, subspace, *ends[end], lift)
        return solved[end, lift]

    yield from _through_above_ends(cell.planner.lift_heights, examples, above)
    yield from _with_vias_raised(cell, robot, subspace, examples, above)


AboveEnd = Callable[[int, float], "np.ndarray | None"]  # (end: 0 the start, 1 the end; lift) -> via or None


def _through_above_ends(heights: tuple[float, ...], examples: list[np.ndarray],
                        above: AboveEnd) -> Iterator[np.ndarray]:
    """The examples again through a via straight above one end's line top, or both, by each of
    planner.lift_heights_m: where the leader's way in or out passes through boxes placed since,
    the same way from above them."""
    for lift in heights:
        after = above(1, lift)
        if after is not None:
            yield from (np.vstack([vias, after]) for vias in examples)
        before = above(0, lift)
        if before is not None:
            yield from (np.vstack([before, vias]) for vias in examples)
            if after is not None:
                yield from (np.vstack([before, vias, after]) for vias in examples)


def _with_vias_raised(cell: Cell, robot: RobotModel, subspace: LevelSubspace, examples: list[np.ndarray],
                      above: AboveEnd) -> Iterator[np.ndarray]:
    """The examples with the vias nearest the end raised by each of planner.lift_heights_m (or
    those nearest the start), alone or with a via above that end: a slot a layer higher than the
    leader's is reached over the layers placed since."""
    for rise in cell.planner.lift_heights:
        for vias in examples:
            yield from _one_example_raised(cell, robot, subspace, vias, rise, above)


def _one_example_raised(cell: Cell, robot: RobotModel, subspace: LevelSubspace, vias: np.ndarray, rise: float,
                        above: AboveEnd) -> Iterator[np.ndarray]:
    """The example with its last vias raised by `rise` (the last alone first), then its first ones,
    each alone or with a via above that end; each candidate once, each raised via solved when a
    candidate first needs it."""
    count, heights = len(vias), cell.planner.lift_heights
    up: dict[int, np.ndarray | None] = {}

    def raised(i: int) -> np.ndarray | None:
        if i not in up:
            up[i] = _raised_via(cell, robot, subspace, vias[i], rise)
        return up[i]

    for k in range(count - 1, -1, -1):  # the vias from k on raised
        if all(raised(i) is not None for i in range(k, count)):
            for lift in (None, *heights):
                after = None if lift is None else above(1, lift)
                if lift is None or after is not None:
                    yield _stacked([vias[:k], *(raised(i) for i in range(k, count)), after])
    for k in range(1, count + 1):  # the vias before k raised
        if all(raised(i) is not None for i in range(k)):
            for lift in (None, *heights):
                before = None if lift is None else above(0, lift)
                if (lift is None and k < count) or before is not None:  # all raised alone: yielded above
                    yield _stacked([before, *(raised(i) for i in range(k)), vias[k:]])


def _stacked(parts: list[np.ndarray | None]) -> np.ndarray:
    return np.vstack([part for part in parts if part is not None])


def _raised_via(cell: Cell, robot: RobotModel, subspace: LevelSubspace, via: np.ndarray,
                lift: float) -> np.ndarray | None:
    """The via with the tool `lift` higher (Newton steps from it), None where out of reach."""
    full = subspace.full(via)
    up = _settled_above(cell, robot, subspace, full, tool_pose(robot, full), lift)
    return None if up is None else subspace.reduced(up)[None]


def _above_line_top(cell: Cell, robot: RobotModel, subspace: LevelSubspace, state: RestState, top: np.ndarray,
                    line: VerticalLine | None, lift: float) -> np.ndarray | None:
    """The reduced configuration `lift` above the line's top (Newton steps from it), None at home
    or where it is out of reach."""
    if not has_line(state) or line is None:
        return None
    via = _straight_above(cell, robot, subspace, state, top, line.length + lift)
    return None if via is None else subspace.reduced(via)[None]


def _straight_above(cell: Cell, robot: RobotModel, subspace: LevelSubspace, state: RestState, top: np.ndarray,
                    rise: float) -> np.ndarray | None:
    """The configuration with the tool `rise` straight above the rest pose, by Newton steps in the
    sub-space from the line's top (the same pose as the IK's, quicker: such poses are often tried
    and found not free); None where it is out of reach."""
    return _settled_above(cell, robot, subspace, top, state.tool_pose, rise)


def _settled_above(cell: Cell, robot: RobotModel, subspace: LevelSubspace, q: np.ndarray, pose: np.ndarray,
                   rise: float) -> np.ndarray | None:
    """The configuration with the tool `rise` straight above `pose`, by Newton steps in the
    sub-space from q; None where it is out of reach."""
    return settled(robot, subspace, q, [translate(pose, np.array([0.0, 0.0, rise]))],
                   cell.ik.position_tolerance, cell.ik.orientation_tolerance)


def _lifted_vias(cell: Cell, robot: RobotModel, subspace: LevelSubspace,
                 ends: tuple[tuple[RestState, np.ndarray, VerticalLine | None], ...]) -> Iterator[np.ndarray]:
    """Transits that go up the vertical lines to a common height (the higher line top plus each of
    planner.lift_heights_m), cross over at that height, and come down the other line: the usual
    way over a conveyor's edge or a stack. Heights out of reach are left out. Lazy: each lift's pose
    is solved only when the ones before it were not free. ends: each end's rest state, line top
    and line (None at home)."""
    lines = [(state, top, line.length) for state, top, line in ends if has_line(state) and line is not None]
    highest = max(state.tool_pose[2, 3] + length for state, _, length in lines) if lines else 0.0
    for lift in (0.0, *cell.planner.lift_heights):
        vias = []
        for state, top, length in lines:
            rise = highest + lift - state.tool_pose[2, 3]  # above this rest pose
            if rise <= length + 1e-6:
                continue  # already there: the line top itself is the via
            via = _straight_above(cell, robot, subspace, state, top, rise)
            if via is None:
                vias = None
                break
            vias.append(via)
        if vias:
            yield np.array(vias)


def has_line(state: RestState) -> bool:
    """Whether a motion leaves or reaches this rest state by a vertical line: a grasp or a
    release (home and a shift's ready pose have none)."""
    return state.kind in ("grasp", "release")


def _slot(state: RestState, tasks: list[BoxTask]) -> int | None:
    return None if state.box is None else tasks[state.box].slot


def _describe(state: RestState) -> str:
    return "home" if state.box is None else f"{state.kind} box {state.box + 1}"


def touching(state: RestState, tasks: list[BoxTask], held: int | None) -> frozenset[tuple[str, str]]:
    """Contacts allowed on a vertical line: gripper on the box it takes or leaves, and the held
    box on what it stands on."""
    task = tasks[state.box]
    if state.kind == "grasp":
        pairs = {("gripper", CONVEYOR_BOX)} if held is None else {(HELD_BOX, task.pick_support)}
    else:
        pairs = ({("gripper", placed_box_name(task.index))} if held is None
                 else {(HELD_BOX, support) for support in task.place_supports or (task.place_support,)})
    return frozenset(pairs)
