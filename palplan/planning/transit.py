"""Collision-free transits in the level-tool sub-space with OMPL; the only ompl import.

Every OMPL object lives inside `plan_transit` and the path leaves it as numpy: OMPL's states are
borrowed pointers that must not outlive the planner (see the dependency notes).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from palplan.cellfile.schema import PlannerSettings
from palplan.errors import PlanningError, RetimingError
from palplan.planning.path_time import polyline_time
from palplan.planning.shortcut import path_length, shortened
from palplan.planning.subspace import FREE_JOINTS, LevelSubspace
from palplan.robot.model import RobotModel
from palplan.timing.joins import JointBounds

ou.setLogLevel(ou.LogLevel.LOG_NONE)

_PLANNERS = {"RRTConnect": og.RRTConnect, "RRT": og.RRT, "BKPIECE1": og.BKPIECE1,
             "KPIECE1": og.KPIECE1, "LBKPIECE1": og.LBKPIECE1}
# planners that check an edge only whole (checkMotion(a, b)): they take the row check below; the
# KPIECE family asks where an edge stops being free, which OMPL's own discrete check answers
_WHOLE_EDGE_PLANNERS = ("RRTConnect", "RRT")
_SLIVER_RAD = 1e-9  # the sampling range of an axis whose two ends (and margin) leave none


class _RowMotionValidator(ob.MotionValidator):
    """OMPL's edge check by the path checker's row of states (a sparse screen, then the coarse
    margin proving neighbours): a fraction of the one-by-one checks OMPL's own check makes."""

    def __init__(self, info, dims: int, edge_free: Callable[[np.ndarray], bool]) -> None:
        super().__init__(info)
        self._dims, self._edge_free = dims, edge_free

    def checkMotion(self, a, b, *_) -> bool:  # noqa: N802 (OMPL's name)
        # the states are OMPL's borrowed pointers: their values are copied out at once
        return bool(self._edge_free(np.array([a[0:self._dims], b[0:self._dims]])))


_FEW_POINTS = 5  # up to this many, a polyline is split segment by segment (quicker than one pass)


def subdivided(points: np.ndarray, max_step: float) -> np.ndarray:
    """The polyline's points with straight subdivisions, no two neighbours further apart than
    max_step (2-norm); every segment split into equal parts, its end vertex exact (a segment's
    states are the same, bit for bit, in any polyline). Segment by segment for a few points (the
    planner's candidates), in one pass for many (the time law's samples): the same bits."""
    parts = np.maximum(1, np.ceil(np.linalg.norm(np.diff(points, axis=0), axis=1) / max_step).astype(int))
    if len(points) <= _FEW_POINTS:
        rows = [points[:1]]
        for k, count in enumerate(parts.tolist()):
            start, end = points[k], points[k + 1]
            segment = start + (end - start) * (np.arange(1, count + 1) / count)[:, None]
            segment[-1] = end
            rows.append(segment)
        return np.concatenate(rows)
    interval = np.repeat(np.arange(len(parts)), parts)  # the segment each new point lies on
    fraction = (np.arange(len(interval)) - np.repeat(np.cumsum(parts) - parts, parts) + 1) / parts[interval]
    states = np.vstack([points[:1], points[interval] + (points[interval + 1] - points[interval]) * fraction[:, None]])
    states[np.cumsum(parts)] = points[1:]  # each vertex exactly
    return states


def polyline_valid(is_valid: Callable[[np.ndarray], bool], points: np.ndarray, max_step: float) -> bool:
    return all(is_valid(x) for x in subdivided(points, max_step))


@dataclass(frozen=True)
class TransitChecks:
    """One scene's checks for a transit query, on 6-D configurations of the sub-space."""

    valid: Callable[[np.ndarray], bool]  # one state free within the planner's margin
    # a row of states no more than the check step apart: the index of the first found not free,
    # or -1 (the polylines and OMPL's edges are checked so when given, else state by state)
    first_not_free: Callable[[np.ndarray], int] | None = None
    why_not: Callable[[np.ndarray], str] | None = None  # what is in the way at a state, for errors
    calls: Callable[[], int] | None = None  # the state checks made so far, if not only those made here
    # as first_not_free, with room to spare (planner.shortcut_room_m), for the shortcuts
    roomy_first_not_free: Callable[[np.ndarray], int] | None = None


def plan_transit(robot: RobotModel, subspace: LevelSubspace, start: np.ndarray, goal: np.ndarray,
                 checks: TransitChecks | Callable[[np.ndarray], bool], settings: PlannerSettings,
                 max_step: float, seed: int, label: str,
                 preferred: Iterable[np.ndarray] = (),
                 examples: Iterable[np.ndarray] = (),
                 bounds: JointBounds | None = None) -> tuple[np.ndarray, dict]:
    """Reduced-space polyline (K, 4) from start to goal (6-D configurations in the sub-space):
    the straight line if it is free, else the first free polyline of `preferred` (6-D vias
    between start and goal), else the first free one through `examples` (interior vias, reduced,
    of similar transits searched before), else OMPL's; the last two shortened (every shortcut
    checked whole).

    checks: the scene's checks (or one state's check alone). max_step: the reduced-space step
    (rad, 2-norm) between checked states. bounds: the free joints' bounds the time law starts
    from, for the shortcuts' measure of time (the joints' limits if not given).
    stats: the way taken (searched: OMPL's or an example's), the checks, the time, and the path's
    length against the straight line's and the searched one's before shortening (rad, reduced).
    """
    if not isinstance(checks, TransitChecks):
        checks = TransitChecks(checks)
    is_valid_full, why_not, calls = checks.valid, checks.why_not, checks.calls
    states_rows, roomy_rows = checks.first_not_free, checks.roomy_first_not_free
    a5_low, a5_high = robot.lower[4], robot.upper[4]
    counted = [0]

    def valid_reduced(x: np.ndarray) -> bool:
        counted[0] += 1
        q = subspace.full(x)
        if not a5_low <= q[4] <= a5_high:
            return False
        return bool(is_valid_full(q))

    # segments found free or not, by their two ends: a segment is split into the same states, bit
    # for bit, whatever polyline it is part of (subdivided), so it is never checked twice (free
    # with room is free; not free is not free with room)
    free_known: set[bytes] = set()
    roomy_known: set[bytes] = set()
    blocked: set[bytes] = set()
    roomy_blocked: set[bytes] = set()

    def free_polyline(points: np.ndarray, rows: Callable[[np.ndarray], int] | None = states_rows) -> bool:
        if rows is None:
            return polyline_valid(valid_reduced, points, max_step)
        roomy = rows is roomy_rows
        keys = [points[k].tobytes() + points[k + 1].tobytes() for k in range(len(points) - 1)]
        if any(key in blocked or (roomy and key in roomy_blocked) for key in keys):
            return False
        unknown = [k for k, key in enumerate(keys) if key not in roomy_known and (roomy or key not in free_known)]
        for first, last in _runs(unknown):  # each run of consecutive unknown segments as one row
            run = points[first:last + 2]
            states = subspace.full_many(subdivided(run, max_step))
            outside = np.flatnonzero((states[:, 4] < a5_low) | (states[:, 4] > a5_high))
            at = int(outside[0]) if len(outside) else rows(states)
            if at >= 0:
                (roomy_blocked if roomy else blocked).add(keys[first + _segment_of(run, max_step, at)])
                return False
        (roomy_known if roomy else free_known).update(keys)
        return True

    def roomy_polyline(points: np.ndarray) -> bool:
        return free_polyline(points, roomy_rows) if roomy_rows is not None else free_polyline(points)

    x_start, x_goal = subspace.reduced(start), subspace.reduced(goal)
    for name, x in (("start", x_start), ("goal", x_goal)):
        if not valid_reduced(x):
            q = subspace.full(x)
            if not a5_low <= q[4] <= a5_high:
                reason = f"A5 at {math.degrees(q[4]):.1f} deg is outside its limits"
            else:
                reason = (why_not(q) if why_not is not None else "") or "in collision"
            raise PlanningError(f"{label}: the transit {name} (a vertical line's top) is not free: {reason}")
    stats: dict = {"planner": "direct", "checks": 0, "time_s": 0.0,
                   "straight_rad": float(np.linalg.norm(x_goal - x_start))}
    began = time.perf_counter()
    count = calls or (lambda: counted[0])

    def done(path: np.ndarray, planner: str) -> tuple[np.ndarray, dict]:
        stats.update(planner=planner, time_s=time.perf_counter() - began, length_rad=path_length(path))
        return path, stats

    free = list(FREE_JOINTS)
    law_bounds = bounds or JointBounds(robot.velocity_limit[free], robot.acceleration_limit[free],
                                       robot.jerk_limit[free])

    def cost(points: np.ndarray) -> float:
        try:
            return polyline_time(law_bounds, points, settings.shortcut_via_speed)
        except RetimingError as error:
            raise RetimingError(f"{label}: shortening the transit: {error}") from None

    def short(points: np.ndarray, planner: str, smoothing_rounds: int) -> tuple[np.ndarray, dict]:
        shortcut_began, shortcut_checks = time.perf_counter(), count()
        stats.update(searched=True, searched_length_rad=path_length(points))
        searched = points
        points = shortened(points, free_polyline, roomy_polyline, cost, settings.shortcut_tries, settings.via_samples,
                           np.random.default_rng(seed), smoothing_rounds, settings.smoothing_steps)
        stats.update(shortcut_s=time.perf_counter() - shortcut_began, shortcut_checks=count() - shortcut_checks)
        if not free_polyline(points):  # a kept stretch split into states no shortcut checked
            stats["shortening_refused"] = True
            if not free_polyline(searched):
                raise PlanningError(f"{label}: the searched path failed its re-check: "
                                    f"{_in_the_way(searched, subspace, max_step, valid_reduced, why_not)}")
            points = searched
        return done(points, planner)

    # the straight line is the shortest transit: take it when it is free
    direct = np.array([x_start, x_goal])
    if free_polyline(direct):
        return done(direct, "direct")
    for number, vias in enumerate(preferred, start=1):
        polyline = np.vstack([x_start, subspace.reduced_many(vias), x_goal])
        if free_polyline(polyline):
            return done(polyline, f"preferred {number}")
    for number, vias in enumerate(examples, start=1):
        polyline = np.vstack([x_start, vias, x_goal])
        if free_polyline(polyline):
            return short(polyline, f"example {number}", 0)  # its vias are a searched path's, smoothed
    lower, upper = planning_bounds(robot, x_start, x_goal, settings)
    ompl_began, ompl_checks = time.perf_counter(), count()

    def valid_roomy(x: np.ndarray) -> bool:
        counted[0] += 1
        q = subspace.full(x)
        return bool(a5_low <= q[4] <= a5_high and roomy_rows is not None and roomy_rows(q[None]) < 0)

    # first with room to spare (the law then passes its vias at speed without touching), within
    # a smaller budget; then within the planner's margin alone
    tries = [(valid_roomy, roomy_polyline, settings.roomy_state_checks)] if (
        roomy_rows is not None and settings.roomy_state_checks > 0
        and valid_roomy(x_start) and valid_roomy(x_goal)) else []
    tries.append((valid_reduced, free_polyline, settings.max_state_checks))
    for number, (valid, edges, budget) in enumerate(tries, start=1):
        whole_edges = edges if settings.algorithm in _WHOLE_EDGE_PLANNERS else None
        try:
            path = _ompl_solve(lower, upper, x_start, x_goal, valid, whole_edges, settings, max_step, seed, label,
                               count, budget)
            stats["roomy"] = valid is valid_roomy
            break
        except OutOfTime:
            raise
        except PlanningError as error:
            if number == len(tries):
                raise PlanningError(f"{error}; in the way of the straight line: "
                                    f"{_in_the_way(direct, subspace, max_step, valid_reduced, why_not)}; "
                                    "raise planner.max_state_checks or planner.time_budget_s, or widen "
                                    "planner.a1_margin_deg / planner.a6_margin_deg") from None
    stats.update(ompl_s=time.perf_counter() - ompl_began, ompl_checks=count() - ompl_checks)
    return short(path, settings.algorithm, settings.smoothing_rounds)


def _segment_of(points: np.ndarray, max_step: float, index: int) -> int:
    """Which segment of the polyline the state `index` of subdivided(points, max_step) lies on
    (a vertex: the segment that ends there)."""
    parts = np.maximum(1, np.ceil(np.linalg.norm(np.diff(points, axis=0), axis=1) / max_step).astype(int))
    return int(np.searchsorted(np.cumsum(parts), index, side="left")) if index > 0 else 0


def _runs(indices: list[int]) -> list[tuple[int, int]]:
    """The runs of consecutive numbers in a sorted list, as (first, last)."""
    runs: list[tuple[int, int]] = []
    for k in indices:
        if runs and runs[-1][1] == k - 1:
            runs[-1] = (runs[-1][0], k)
        else:
            runs.append((k, k))
    return runs


class OutOfTime(PlanningError):
    """A search ended by the wall clock (planner.time_budget_s) before its check budget."""


def _in_the_way(line: np.ndarray, subspace: LevelSubspace, max_step: float,
                valid_reduced: Callable[[np.ndarray], bool], why_not: Callable[[np.ndarray], str] | None) -> str:
    """The bodies within the margin at the first state of the straight line that is not free."""
    for x in subdivided(line, max_step):
        if not valid_reduced(x):
            return (why_not(subspace.full(x)) if why_not is not None else "") or "a state out of the joints' range"
    return "nothing (the line is free state by state)"


def planning_bounds(robot: RobotModel, x_start: np.ndarray, x_goal: np.ndarray,
                    settings: PlannerSettings) -> tuple[np.ndarray, np.ndarray]:
    """OMPL's box in the reduced space: A2 and A3 over their ranges, A1 and A6 over the span of
    the two ends widened by their margins (within their limits). A6 only turns the tool about
    its vertical axis, so a path that leaves the span winds it for no gain but the box's yaw."""
    lower = robot.lower[list(FREE_JOINTS)].copy()
    upper = robot.upper[list(FREE_JOINTS)].copy()
    for axis, margin in ((0, settings.a1_margin), (3, settings.a6_margin)):
        low, high = min(x_start[axis], x_goal[axis]) - margin, max(x_start[axis], x_goal[axis]) + margin
        lower[axis], upper[axis] = max(lower[axis], low), min(upper[axis], high)
        if upper[axis] - lower[axis] < _SLIVER_RAD:  # OMPL needs low < high
            upper[axis] = lower[axis] + _SLIVER_RAD
    return lower, upper


def _ompl_solve(lower: np.ndarray, upper: np.ndarray, x_start: np.ndarray, x_goal: np.ndarray,
                valid_reduced: Callable[[np.ndarray], bool], edge_free: Callable[[np.ndarray], bool] | None,
                settings: PlannerSettings, max_step: float, seed: int, label: str,
                calls: Callable[[], int], budget: int) -> np.ndarray:
    """OMPL's path (K, 4) within the bounds and `budget` state checks; edge_free, if given,
    checks each edge whole."""
    ou.RNG.setSeed(seed)  # per query, so each query is reproducible on its own
    dims = len(lower)
    space = ob.RealVectorStateSpace(dims)
    bounds = ob.RealVectorBounds(dims)
    bounds.low = [float(v) for v in lower]
    bounds.high = [float(v) for v in upper]
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)

    def checker(state) -> bool:
        return valid_reduced(np.array(state[0:dims]))

    setup.setStateValidityChecker(checker)
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(max_step / space.getMaximumExtent())
    validator = None if edge_free is None else _RowMotionValidator(info, dims, edge_free)
    if validator is not None:
        info.setMotionValidator(validator)
    planner = _PLANNERS[settings.algorithm](info)
    if hasattr(planner, "setRange"):
        planner.setRange(settings.range)
    setup.setPlanner(planner)
    start, goal = space.allocState(), space.allocState()
    start[0:dims] = [float(v) for v in x_start]
    goal[0:dims] = [float(v) for v in x_goal]
    setup.setStartAndGoalStates(start, goal)
    deadline = time.perf_counter() + settings.time_budget
    # a check budget keeps the result independent of machine speed; the clock is a backstop
    first = calls()
    stop = ob.PlannerTerminationCondition(
        lambda: calls() - first >= budget or time.perf_counter() > deadline)
    setup.solve(stop)
    if not setup.haveExactSolutionPath() and calls() - first < budget:
        # the clock, not the check budget, ended it: another machine's speed, another result
        raise OutOfTime(f"{label}: {settings.algorithm} stopped by its clock after {settings.time_budget} s "
                        f"(planner.time_budget_s) within {calls() - first} of its {budget} state checks; the "
                        "result would depend on the machine's speed: raise planner.time_budget_s")
    if not setup.haveExactSolutionPath():
        raise PlanningError(f"{label}: {settings.algorithm} found no collision-free transit within "
                            f"{calls() - first} state checks ({settings.time_budget} s budget)")
    path = og.PathGeometric(setup.getSolutionPath())
    points = np.array([s[0:dims] for s in path.getStates()])
    del path, setup, planner, validator
    return points
