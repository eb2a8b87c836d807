"""Collision-free transits in the level-tool sub-space with OMPL; the only ompl import.

Every OMPL object lives inside `plan_transit` and the path leaves it as numpy: OMPL's states are
borrowed pointers that must not outlive the planner (see the dependency notes).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from palplan.cellfile.schema import PlannerSettings
from palplan.errors import PlanningError
from palplan.planning.subspace import FREE_JOINTS, LevelSubspace
from palplan.robot.model import RobotModel

ou.setLogLevel(ou.LogLevel.LOG_NONE)

_PLANNERS = {"RRTConnect": og.RRTConnect, "RRT": og.RRT, "BKPIECE1": og.BKPIECE1,
             "KPIECE1": og.KPIECE1, "LBKPIECE1": og.LBKPIECE1, "PRM": og.PRM}


def subdivided(points: np.ndarray, max_step: float) -> np.ndarray:
    """The polyline's points with straight subdivisions, no two neighbours further apart than
    max_step (2-norm); every segment split into equal parts."""
    parts = np.maximum(1, np.ceil(np.linalg.norm(np.diff(points, axis=0), axis=1) / max_step).astype(int))
    interval = np.repeat(np.arange(len(parts)), parts)  # the segment each new point lies on
    fraction = (np.arange(len(interval)) - np.repeat(np.cumsum(parts) - parts, parts) + 1) / parts[interval]
    return np.vstack([points[:1], points[interval] + (points[interval + 1] - points[interval]) * fraction[:, None]])


def polyline_valid(is_valid: Callable[[np.ndarray], bool], points: np.ndarray, max_step: float) -> bool:
    return all(is_valid(x) for x in subdivided(points, max_step))


def plan_transit(robot: RobotModel, subspace: LevelSubspace, start: np.ndarray, goal: np.ndarray,
                 is_valid_full: Callable[[np.ndarray], bool], settings: PlannerSettings,
                 max_step: float, seed: int, label: str,
                 preferred: Iterable[np.ndarray] = (),
                 states_free: Callable[[np.ndarray], bool] | None = None,
                 why_not: Callable[[np.ndarray], str] | None = None) -> tuple[np.ndarray, dict]:
    """Reduced-space polyline (K, 4) from start to goal (6-D configurations in the sub-space):
    the straight line if it is free, else the first free polyline of `preferred` (6-D vias
    between start and goal), else OMPL's.

    max_step: the reduced-space step (rad, 2-norm) between checked states. states_free, if given,
    checks a whole row of such states (6-D) at once, for the polylines; OMPL checks one by one.
    """
    lower = robot.lower[list(FREE_JOINTS)]
    upper = robot.upper[list(FREE_JOINTS)]
    a5_low, a5_high = robot.lower[4], robot.upper[4]

    def valid_reduced(x: np.ndarray) -> bool:
        q = subspace.full(x)
        if not a5_low <= q[4] <= a5_high:
            return False
        return bool(is_valid_full(q))

    def free_polyline(points: np.ndarray) -> bool:
        if states_free is None:
            return polyline_valid(valid_reduced, points, max_step)
        states = subspace.full_many(subdivided(points, max_step))
        return bool(np.all((states[:, 4] >= a5_low) & (states[:, 4] <= a5_high)) and states_free(states))

    x_start, x_goal = subspace.reduced(start), subspace.reduced(goal)
    for name, x in (("start", x_start), ("goal", x_goal)):
        if not valid_reduced(x):
            q = subspace.full(x)
            if not a5_low <= q[4] <= a5_high:
                reason = f"A5 at {math.degrees(q[4]):.1f} deg is outside its limits"
            else:
                reason = (why_not(q) if why_not is not None else "") or "in collision"
            raise PlanningError(f"{label}: the transit {name} (a vertical line's top) is not free: {reason}")
    stats = {"planner": "direct", "checks": 0, "time_s": 0.0}
    began = time.perf_counter()
    # the straight line is the shortest transit: take it when it is free
    direct = np.array([x_start, x_goal])
    if free_polyline(direct):
        stats["time_s"] = time.perf_counter() - began
        return direct, stats
    for number, vias in enumerate(preferred, start=1):
        polyline = np.vstack([x_start, subspace.reduced_many(vias), x_goal])
        if free_polyline(polyline):
            stats["planner"] = f"preferred {number}"
            stats["time_s"] = time.perf_counter() - began
            return polyline, stats
    path = _ompl_solve(lower, upper, x_start, x_goal, valid_reduced, settings, max_step, seed, label, stats)
    if not free_polyline(path):
        raise PlanningError(f"{label}: the simplified OMPL path failed the re-check")
    stats["time_s"] = time.perf_counter() - began
    return path, stats


def _ompl_solve(lower: np.ndarray, upper: np.ndarray, x_start: np.ndarray, x_goal: np.ndarray,
                valid_reduced: Callable[[np.ndarray], bool], settings: PlannerSettings, max_step: float,
                seed: int, label: str, stats: dict) -> np.ndarray:
    ou.RNG.setSeed(seed)  # per query, so each query is reproducible on its own
    dims = len(lower)
    space = ob.RealVectorStateSpace(dims)
    bounds = ob.RealVectorBounds(dims)
    bounds.low = [float(v) for v in lower]
    bounds.high = [float(v) for v in upper]
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    checks = [0]

    def checker(state) -> bool:
        checks[0] += 1
        return valid_reduced(np.array(state[0:dims]))

    setup.setStateValidityChecker(checker)
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(max_step / space.getMaximumExtent())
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
    stop = ob.PlannerTerminationCondition(
        lambda: checks[0] >= settings.max_state_checks or time.perf_counter() > deadline)
    setup.solve(stop)
    stats["planner"] = settings.algorithm
    if not setup.haveExactSolutionPath():
        stats["checks"] = checks[0]
        raise PlanningError(f"{label}: {settings.algorithm} found no collision-free transit within "
                            f"{checks[0]} state checks ({settings.time_budget} s budget)")
    path = og.PathGeometric(setup.getSolutionPath())
    simplifier = og.PathSimplifier(info)
    simplifier.simplifyMax(path)
    points = np.array([s[0:dims] for s in path.getStates()])
    stats["checks"] = checks[0]
    del path, simplifier, setup, planner
    return points
