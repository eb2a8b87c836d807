"""The clearance and allowed-touch checks: every sampled state (and the states between samples
where the robot moves further than CLEARANCE_STEP_M) against the obstacles, in its segment's scene."""


import math
from dataclasses import dataclass

import numpy as np

from palplan.cellfile.pattern import BoxTask, placed_box_name
from palplan.cellfile.schema import Cell
from palplan.collision.check import SceneChecker, pair_distance
from palplan.collision.world import CollisionWorld, Scene
from palplan.parallel import SharedWork
from palplan.planning.subspace import displacement_bounds
from palplan.robot.model import RobotModel
from palplan.types import Trajectory
from palplan.validate.result import CheckResult, sample_index
from palplan.work_limits import MAX_CHECKED_STATES

CLEARANCE_STEP_M = 0.004  # the most any robot point moves between two checked states
COARSE_REACH_M = 0.016  # what one state free with this much more margin proves around it


def clearance_check(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask]) -> CheckResult:
    """Distance of robot, gripper and held box to every obstacle and to the robot itself.

    States are checked no more than CLEARANCE_STEP_M of robot motion apart (a bound from the
    joint steps, between samples too), against geometry inflated by margin + step/2: a state that
    passes proves the margin up to its neighbours. A state that does not is measured exactly, and
    where it is closer than margin + step/2 its neighbourhood is measured at a finer step.
    Where there is room, a first pass needs fewer states: one state free at margin +
    COARSE_REACH_M proves all states within COARSE_REACH_M of robot motion of it.
    Allowed touches are excluded. The segments are shared with the other core.
    """
    margin = cell.motion.clearance_min
    worlds = _ClearanceWorlds(CollisionWorld(cell, robot, margin + CLEARANCE_STEP_M / 2.0),
                              CollisionWorld(cell, robot, margin + COARSE_REACH_M), CollisionWorld(cell, robot, 0.0),
                              margin)
    seen: set[tuple] = set()
    unique: list[tuple[Scene, int, int]] = []
    for seg in traj.segments:
        geometry = _geometry_key(seg.scene, tasks)
        for k0, k1 in moving_pieces(traj.positions, *_sample_range(traj, seg)):
            # the same samples among the same geometry (the next pallet's boxes stand where this
            # pallet's did) have the same distances: measured once
            key = (traj.positions[k0:k1 + 1].tobytes(), geometry)
            if key not in seen:
                seen.add(key)
                unique.append((seg.scene, k0, k1))
    radii = displacement_bounds(robot, worlds.boolean.link_prims, cell.box.reach_from_tool, cell.robot.tool_frame, 0.0)
    states = sum(_state_count(traj.positions[k0:k1 + 1], radii) for _, k0, k1 in unique)
    if states > MAX_CHECKED_STATES:
        return CheckResult("clearance", False, math.nan, margin, "m",
                           f"the samples would take {states:.3g} states at most {CLEARANCE_STEP_M * 1000:.0f} mm "
                           f"of robot motion apart, more than the {MAX_CHECKED_STATES} palplan checks",
                           "the motion between samples bounds the states to check")

    def one(segment: tuple[Scene, int, int]) -> tuple[float, str]:
        scene, k0, k1 = segment
        return _segment_clearance(worlds, scene, tasks, traj.times[k0:k1 + 1], traj.positions[k0:k1 + 1], radii)

    # the longest first, so that neither core is left with a long one at the end
    order = sorted(range(len(unique)), key=lambda i: unique[i][1] - unique[i][2])
    measured = dict(zip(order, SharedWork(one, [unique[i] for i in order]).results()))
    worst = (math.inf, "-")
    for i in range(len(unique)):  # in segment order: the first of equals
        distance, where = measured[i]
        if distance < worst[0]:
            worst = (distance, where)
    value = worst[0] if math.isfinite(worst[0]) else margin + CLEARANCE_STEP_M / 2.0
    return CheckResult("clearance", value >= margin - 1e-9, value, margin, "m", worst[1],
                       f"checked states at most {CLEARANCE_STEP_M * 1000:.0f} mm of robot motion apart; "
                       "allowed touches excluded")


def moving_pieces(positions: np.ndarray, first: int, last: int) -> list[tuple[int, int]]:
    """(first, last) samples of the stretches of first..last where the robot moves, and one
    sample of each stretch where it stands still (a dwell, a wait: its samples are all one
    state); together they hold every state of first..last."""
    if last <= first:
        return [(first, last)]
    still = np.all(positions[first + 1:last + 1] == positions[first:last], axis=1)  # interval k -> k + 1
    pieces: list[tuple[int, int]] = []
    k = first
    changes = np.flatnonzero(np.diff(still.astype(np.int8))) + 1  # where a run of intervals ends
    for end in [*changes.tolist(), len(still)]:
        stop = first + end  # the run covers samples k .. stop
        pieces.append((k, k) if still[k - first] else (k, stop))
        k = stop
    return pieces


def _state_count(positions: np.ndarray, radii: np.ndarray) -> float:
    """At most how many states _segment_clearance checks over these samples: every sample, and
    the states a step longer than CLEARANCE_STEP_M of robot motion is divided into."""
    moves = np.abs(np.diff(positions, axis=0)) @ radii
    return float(len(positions) + np.sum(np.ceil(moves[moves > CLEARANCE_STEP_M] / CLEARANCE_STEP_M)))


def _sample_range(traj: Trajectory, seg) -> tuple[int, int]:
    """The first and last sample of a segment."""
    return sample_index(traj.times, seg.start), sample_index(traj.times, seg.end)


def touch_check(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask]) -> CheckResult:
    """An allowed touch (the held box on its support, the gripper on the box it takes or leaves,
    along a vertical line) is a touch, not an overlap: the clearance check skips those pairs, so a
    box tilting or sinking into the belt as it rises would pass it. Their signed distance at every
    sample where they are allowed: their overlap (minus the signed distance) at most
    motion.touch_overlap_max_m."""
    exact = CollisionWorld(cell, robot, 0.0)
    deepest, where = math.inf, "-"
    seen: set[tuple] = set()
    for seg in traj.segments:
        if not seg.scene.touching:
            continue
        k0, k1 = _sample_range(traj, seg)
        key = (traj.positions[k0:k1 + 1].tobytes(), _geometry_key(seg.scene, tasks))
        if key in seen:
            continue  # the same samples touching the same geometry: measured once
        seen.add(key)
        obstacles = exact.obstacles(seg.scene, tasks)
        pairs = [(body, obstacle) for body, obstacle in sorted(seg.scene.touching) if obstacle in obstacles]
        bodies = sorted({body for body, _ in pairs})
        for k in range(k0, k1 + 1):
            exact.place(traj.positions[k], bodies, with_self=False)
            for body, obstacle in pairs:
                for _, obj in exact.bodies[body]:
                    distance = pair_distance(obj, obstacles[obstacle])
                    if distance < deepest:
                        deepest, where = distance, f"t={traj.times[k]:.3f} s, {body} - {obstacle}"
    overlap = -deepest if math.isfinite(deepest) else 0.0
    limit = cell.motion.touch_overlap_max
    return CheckResult("allowed touches", overlap <= limit + 1e-12, overlap, limit, "m", where,
                       "overlap (minus the signed distance) of each allowed touch where it is allowed, at every sample")


@dataclass(frozen=True)
class _ClearanceWorlds:
    boolean: CollisionWorld  # inflated by margin + step / 2
    coarse: CollisionWorld  # by margin + COARSE_REACH_M
    exact: CollisionWorld  # not inflated: distances
    margin: float


def _segment_clearance(worlds: _ClearanceWorlds, scene: Scene, tasks: list[BoxTask], times: np.ndarray,
                       positions: np.ndarray, radii: np.ndarray) -> tuple[float, str]:
    """The least distance measured over one segment's samples (and where), every state within
    the margin proven or measured (clearance_check)."""
    margin, step = worlds.margin, CLEARANCE_STEP_M
    worst = (math.inf, "-")
    coarse = SceneChecker(worlds.coarse, scene, tasks)
    quick = SceneChecker(worlds.boolean, scene, tasks)
    exact = SceneChecker(worlds.exact, scene, tasks)

    def measure(t: float, q: np.ndarray) -> float:
        nonlocal worst
        body, other, distance = exact.nearest(q)
        if distance < worst[0]:
            worst = (distance, f"t={t:.3f} s, {body} - {other}")
        return distance

    # the states to check: samples, thinned or subdivided so that neighbours are <= step apart;
    # `travel` is the bound on robot motion from the segment's first state
    states: list[tuple[float, np.ndarray]] = [(times[0], positions[0])]
    travel = [0.0]
    moved, total = 0.0, 0.0
    last = len(times) - 1
    for k in range(1, last + 1):
        move = float(radii @ np.abs(positions[k] - positions[k - 1]))
        if move > step:
            parts = math.ceil(move / step)
            for f in np.arange(1, parts + 1) / parts:
                states.append((times[k - 1] + (times[k] - times[k - 1]) * f,
                               positions[k - 1] + (positions[k] - positions[k - 1]) * f))
                travel.append(total + move * f)
            moved = 0.0
        elif moved + move > step or k == last:
            states.append((times[k], positions[k]))
            travel.append(total + move)
            moved = 0.0
        else:
            moved += move
        total += move
    # first pass: a state free at margin + COARSE_REACH_M proves every state within that much
    # robot motion of it; only the rest are checked one by one
    along = np.array(travel)
    proven = np.zeros(len(states), dtype=bool)
    index = 0
    while index < len(states):
        if proven[index]:
            index += 1
            continue
        # the farthest state whose reach still covers this one
        anchor = int(np.searchsorted(along, along[index] + COARSE_REACH_M, side="right")) - 1
        t, q = states[anchor]
        if coarse.valid(q):
            # `along` only grows: the states within reach lie in one window of it, found by bisection
            lo = int(np.searchsorted(along, along[anchor] - 2.0 * COARSE_REACH_M, side="left"))
            hi = int(np.searchsorted(along, along[anchor] + 2.0 * COARSE_REACH_M, side="right"))
            proven[lo:hi] |= np.abs(along[lo:hi] - along[anchor]) <= COARSE_REACH_M
            if anchor % 25 == 0:
                measure(t, q)  # for the figure reported, not for the verdict
            index += 1
        else:
            index = anchor + 1  # these are checked one by one below
    for index, (t, q) in enumerate(states):
        if proven[index]:
            continue
        if quick.valid(q):
            if index % 25 == 0:
                measure(t, q)
            continue
        if measure(t, q) < margin + step / 2.0:
            # prove (or refute) the margin between this state and its neighbours
            for neighbour in (index - 1, index + 1):
                if 0 <= neighbour < len(states):
                    t2, q2 = states[neighbour]
                    for f in np.linspace(0.0, 1.0, 9)[1:-1]:
                        measure(t + (t2 - t) * f, q + (q2 - q) * f)
    return worst


def _geometry_key(scene: Scene, tasks: list[BoxTask]) -> tuple:
    """The scene as geometry: placed boxes by station and slot, allowed touches with placed boxes
    by station and slot, the belt's queued boxes and the closed stations."""
    slot_of = {placed_box_name(i): f"slot {tasks[i].station}.{tasks[i].slot}" for i in scene.placed
               if 0 <= i < len(tasks)}
    touching = frozenset((a, slot_of.get(b, b)) for a, b in scene.touching)
    return (tuple(sorted((tasks[i].station, tasks[i].slot) for i in scene.placed if 0 <= i < len(tasks))),
            scene.waiting is None, scene.held is None, touching, scene.queued, scene.closed)
