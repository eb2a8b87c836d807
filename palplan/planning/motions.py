"""The job as motions: IK for every rest pose, vertical lines, transits, and the scene of each part."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from palplan.cellfile.pattern import BoxTask, placed_box_name
from palplan.cellfile.schema import Cell
from palplan.collision.check import SceneChecker
from palplan.collision.world import CONVEYOR_BOX, HELD_BOX, CollisionWorld, Scene, box_in_tool_frame
from palplan.errors import PlanningError, UnreachableError
from palplan.geometry import invert, make_pose, rot_z
from palplan.ik.solve import solve_ik
from palplan.planning.approach import line_heights, vertical_line
from palplan.planning.smoothing import resample, smooth_free_stretch
from palplan.planning.subspace import LevelSubspace
from palplan.planning.transit import plan_transit, polyline_valid
from palplan.robot.kinematics import tool_pose
from palplan.robot.model import RobotModel
from palplan.types import MotionPath, Portion, RestState


def tool_targets(cell: Cell, box_pose: np.ndarray) -> list[np.ndarray]:
    """Tool poses that grip a box at `box_pose`: one, or two when the box is symmetric in yaw."""
    tool = box_pose @ invert(box_in_tool_frame(cell))
    targets = [tool]
    if cell.box.symmetric_yaw:
        targets.append(box_pose @ make_pose(rot_z(math.pi), np.zeros(3)) @ invert(box_in_tool_frame(cell)))
    return targets


def rest_states(cell: Cell, robot: RobotModel, subspace: LevelSubspace, tasks: list[BoxTask]) -> list[RestState]:
    """home, grasp 1, release 1, ..., home: IK for each, chosen by continuity from the one before."""
    weights = 1.0 / robot.velocity_limit  # joint distance in seconds at full speed
    home = RestState("home", None, cell.robot.home.copy(), tool_pose(robot, cell.robot.home))
    states = [home]
    problems: list[str] = []
    previous = home.q
    for task in tasks:
        for kind, box_pose in (("grasp", task.pick_pose), ("release", task.place_pose)):
            targets = tool_targets(cell, box_pose)
            solutions = [s for s in solve_ik(robot, targets, previous, cell.ik, weights)
                         if subspace.distance(s.q) < 1e-4]
            if not solutions:
                problems.append(f"{task.label} {kind} at {np.round(box_pose[:3, 3], 4).tolist()}: "
                                + diagnose_unreachable(cell, robot, targets, previous, weights))
                continue
            q = subspace.project(solutions[0].q)
            states.append(RestState(kind, task.index, q, tool_pose(robot, q)))
            previous = q
    if problems:
        raise UnreachableError(cell.path, problems)
    states.append(home)
    return states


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
        return (f"no IK solution within the joint limits; it needs A1 ({name}) = {a1:.1f} deg, "
                f"outside A1's range {limits}")
    delta = targets[0][:3, 3] - robot.base_translation
    return (f"no IK solution even with A1 free: out of the arm's reach "
            f"(azimuth {math.degrees(math.atan2(delta[1], delta[0])):.1f} deg, "
            f"{float(np.hypot(delta[0], delta[1])):.3f} m from the A1 axis)")


def motion_paths(cell: Cell, robot: RobotModel, subspace: LevelSubspace, tasks: list[BoxTask],
                 states: list[RestState], world: CollisionWorld, wide_world: CollisionWorld,
                 max_step: float) -> list[MotionPath]:
    """One path per pair of consecutive rest states: exact vertical lines at both ends, a planned
    and smoothed transit between their tops."""
    rule = cell.motion.approach_length
    heights = line_heights(rule, rule + cell.planner.blend_length, cell.planner.line_point_spacing)
    keep = int(np.searchsorted(heights, rule - 1e-12)) + 1  # points up to and including `rule`
    placed: list[int] = []
    motions: list[MotionPath] = []
    for index, (start, end) in enumerate(zip(states[:-1], states[1:])):
        held = start.box if start.kind == "grasp" else None
        waiting = end.box if end.kind == "grasp" else None
        label = f"motion {index + 1} ({_describe(start)} -> {_describe(end)})"
        base = Scene(placed=tuple(placed), waiting=waiting, held=held)
        retreat = approach = None
        if start.kind != "home":
            retreat = vertical_line(robot, subspace, start.q, start.tool_pose, heights, cell.ik,
                                    f"{label} retreat", cell.path)
        if end.kind != "home":
            approach = vertical_line(robot, subspace, end.q, end.tool_pose, heights, cell.ik,
                                     f"{label} approach", cell.path)[::-1]
        top_start = retreat[-1] if retreat is not None else start.q
        top_end = approach[0] if approach is not None else end.q
        checker = SceneChecker(world, base, tasks)
        wide = SceneChecker(wide_world, base, tasks, include_self=False)  # a berth from the cell, not from itself
        transit, stats = _plan_with_berth(robot, subspace, top_start, top_end, checker, wide, cell,
                                          max_step, index, label)
        # the lines' bottom approach_length is kept exactly; everything above is free to blend
        free = [subspace.full_many(transit)]
        ramps = [0.0, 0.0]  # joint-space length of the blend zones, where the rounding fades in
        if retreat is not None:
            free.insert(0, retreat[keep - 1:])
            ramps[0] = _chord(retreat[keep - 1:])
        if approach is not None:
            free.append(approach[:len(approach) - keep + 1])
            ramps[1] = _chord(approach[:len(approach) - keep + 1])
        free_path = _chain(free)
        smoothed, stats["smoothing_half_width_rad"] = _smooth_checked(
            free_path, subspace, checker.valid, cell.planner.waypoint_spacing, max_step,
            cell.planner.smoothing_half_width, ramps)
        stats["checks"] = stats.get("checks", 0) + checker.calls
        parts: list[tuple[str, np.ndarray, Scene]] = []
        if retreat is not None:
            parts.append(("retreat", retreat[:keep], Scene(base.placed, base.waiting, held,
                                                            _touching(start, tasks, held))))
        parts.append(("transit", smoothed, base))
        if approach is not None:
            parts.append(("approach", approach[len(approach) - keep:],
                          Scene(base.placed, base.waiting, held, _touching(end, tasks, held))))
        waypoints, portions = _join(parts)
        motions.append(MotionPath(label=label, start=start, end=end, held=held, waypoints=waypoints,
                                  portions=tuple(portions), plan_stats=stats))
        if end.kind == "release":
            placed.append(end.box)
    return motions


def _plan_with_berth(robot: RobotModel, subspace: LevelSubspace, start: np.ndarray, goal: np.ndarray,
                     checker: SceneChecker, wide: SceneChecker, cell: Cell, max_step: float, index: int,
                     label: str) -> tuple[np.ndarray, dict]:
    """Plan keeping a wider berth (smoothing_margin_m more) away from the line tops, so that the
    corners can be rounded afterwards; without one, plan with the plain margin."""
    near = cell.planner.berth_exemption
    x_start, x_goal = subspace.reduced(start), subspace.reduced(goal)

    def roomy(q: np.ndarray) -> bool:
        x = subspace.reduced(q)
        if min(np.linalg.norm(x - x_start), np.linalg.norm(x - x_goal)) < near:
            return checker.valid(q)
        return wide.valid(q) and checker.valid(q)

    seed = cell.planner.seed + index
    # the berth is a wish, not a need: give it a quarter of the state-check budget
    wish = replace(cell.planner, max_state_checks=max(1, cell.planner.max_state_checks // 4))
    try:
        path, stats = plan_transit(robot, subspace, start, goal, roomy, wish, max_step, seed, label)
        stats["berth_m"] = cell.planner.smoothing_margin
    except PlanningError:
        path, stats = plan_transit(robot, subspace, start, goal, checker.valid, cell.planner, max_step, seed,
                                   label)
        stats["berth_m"] = 0.0
    stats["checks"] = stats.get("checks", 0) + wide.calls
    return path, stats


def _chain(parts: list[np.ndarray]) -> np.ndarray:
    out = [parts[0]]
    for part in parts[1:]:
        out.append(part[1:] if np.allclose(part[0], out[-1][-1], atol=1e-12) else part)
    return np.vstack(out)


def _chord(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _smooth_checked(points: np.ndarray, subspace: LevelSubspace, is_valid, spacing: float, max_step: float,
                    half_width: float, ramps: list[float]) -> tuple[np.ndarray, float]:
    """The widest corner rounding (halving from half_width) whose path stays collision-free."""
    even = resample(points, spacing)
    width = half_width
    ramp_start, ramp_end = (max(2, int(round(r / spacing))) for r in ramps)
    while width >= spacing:
        candidate = smooth_free_stretch(even, int(round(width / spacing)), ramp_start, ramp_end)
        if polyline_valid(lambda q: is_valid(subspace.project(q)), candidate, max_step):
            return candidate, width
        width /= 2.0
    return even, 0.0


def _describe(state: RestState) -> str:
    return "home" if state.box is None else f"{state.kind} box {state.box + 1}"


def _touching(state: RestState, tasks: list[BoxTask], held: int | None) -> frozenset[tuple[str, str]]:
    """Contacts allowed on a vertical line: gripper on the box it takes or leaves, and the held
    box on what it stands on."""
    task = tasks[state.box]
    if state.kind == "grasp":
        pairs = {("gripper", CONVEYOR_BOX)} if held is None else {(HELD_BOX, task.pick_support)}
    else:
        pairs = {("gripper", placed_box_name(task.index))} if held is None else {(HELD_BOX, task.place_support)}
    return frozenset(pairs)


def _join(parts: list[tuple[str, np.ndarray, Scene]]) -> tuple[np.ndarray, list[Portion]]:
    waypoints: list[np.ndarray] = []
    portions: list[Portion] = []
    for kind, points, scene in parts:
        skip = 1 if waypoints else 0  # consecutive parts share their joining point
        first = max(0, len(waypoints) - 1)
        waypoints.extend(points[skip:])
        portions.append(Portion(kind, first, len(waypoints) - 1, scene))
    return np.array(waypoints), portions

