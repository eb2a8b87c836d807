"""A production shift's own checks, from the samples and the cell's scenario alone (never from
the file's record of the shift): no grasp before its box's arrival, no sample of the robot, the
tool or a held box inside a station's keep-out while its pallet is exchanged, and every box that
arrived accounted for.

The arrivals follow from the scenario and the grasps: box b is due at its arrival time, and joins
the belt then, or, while the belt holds queue_max boxes, when box b - queue_max is taken. A swap
begins as the robot comes to rest after leaving the pallet's last release (and after the
layer's slip sheet), and lasts swap_s: the scheduler's rule, read from the samples.
"""

from __future__ import annotations

import math

import fcl
import numpy as np

from palplan.cellfile.pattern import BoxTask, boxes_per_pallet
from palplan.cellfile.schema import Cell
from palplan.collision.world import CollisionWorld, Scene, keep_outs
from palplan.production.rules import shift_arrivals
from palplan.robot.model import RobotModel
from palplan.types import Trajectory
from palplan.validate.result import CheckResult, sample_index

TIME_TOLERANCE_S = 1e-6  # two times this near are the same
_REQUEST = fcl.CollisionRequest()
_SEARCH_STRETCH = 4096  # samples searched at a time for the next rest or motion


def shift_checks(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask],
                 rest_tolerance: float) -> list[CheckResult]:
    """The shift's checks; none for a cell without a production scenario."""
    if cell.production is None:
        return []
    grasps = {e.box: e.time for e in traj.events if e.kind == "grasp"}
    releases = {e.box: e.time for e in traj.events if e.kind == "release"}
    dues = shift_arrivals(cell.production, boxes_per_pallet(cell))
    arrivals = arrival_times(dues, grasps, cell.production.queue_max)
    return [_arrival_check(grasps, arrivals),
            _exchange_check(robot, cell, traj, tasks, releases, rest_tolerance),
            _accounted_check(cell, traj, grasps, releases, arrivals)]


def arrival_times(dues: tuple[float, ...], grasps: dict[int, float], queue_max: int) -> list[float]:
    """Each due box's arrival: when due, or when the box queue_max ahead of it is grasped (inf if
    that box never is)."""
    out = []
    for box, due in enumerate(dues):
        ahead = box - queue_max
        room = 0.0 if ahead < 0 else grasps.get(ahead, math.inf)
        out.append(max(due, room))
    return out


def _arrival_check(grasps: dict[int, float], arrivals: list[float]) -> CheckResult:
    least, where = math.inf, "-"
    for box, time_s in sorted(grasps.items()):
        arrival = arrivals[box] if 0 <= box < len(arrivals) else math.inf
        margin = time_s - arrival
        if margin < least:
            arrived = f"arrives at {arrival:.3f} s" if math.isfinite(arrival) else "never arrives in the shift"
            least, where = margin, f"t={time_s:.3f} s, grasp box {box + 1} ({arrived})"
    value = least if math.isfinite(least) else (0.0 if not grasps else -math.inf)
    return CheckResult("shift: grasp after arrival", value >= -TIME_TOLERANCE_S, value, 0.0, "s", where,
                       "each grasp's time less its box's arrival (the scenario's, delayed by a full belt)")


def exchange_windows(cell: Cell, traj: Trajectory, tasks: list[BoxTask], releases: dict[int, float],
                     rest_tolerance: float) -> list[tuple[int, int, float, float]]:
    """(station, pallet, start s, end s) of every swap the samples imply: each full pallet whose
    last release the robot leaves, from its next rest (plus the layer's slip sheet) for swap_s."""
    per_pallet = boxes_per_pallet(cell)
    period = cell.motion.sample_period
    still = np.max(np.abs(np.diff(traj.positions, axis=0)), axis=1) / period <= rest_tolerance
    end_s = float(traj.times[-1])
    windows = []
    for pallet in range(len(tasks) // per_pallet):
        last = (pallet + 1) * per_pallet - 1
        if last not in releases:
            break
        away = _first(still, sample_index(traj.times, releases[last]), False)  # the dwell over
        rest = _first(still, away, True) if away is not None else None  # at rest again, out of the station
        if rest is None:
            continue
        start = float(traj.times[rest]) + cell.production.sheet_s[tasks[last].layer]
        if start >= end_s:
            continue
        windows.append((tasks[last].station, pallet, start, min(end_s, start + cell.production.swap_s)))
    return windows


def _first(mask: np.ndarray, start: int, value: bool) -> int | None:
    """The first index from `start` where mask is `value`, searched a stretch at a time."""
    index = start
    while index < len(mask):
        part = mask[index:index + _SEARCH_STRETCH]
        found = np.flatnonzero(part == value)
        if len(found):
            return index + int(found[0])
        index += _SEARCH_STRETCH
    return None


def _exchange_check(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask],
                    releases: dict[int, float], rest_tolerance: float) -> CheckResult:
    """No sample in a station's keep-out during its swap (robot links, gripper, held box)."""
    world = CollisionWorld(cell, robot, 0.0)
    volumes = keep_outs(cell)
    inside = 0
    where = "-"
    checked: dict[tuple[int, bytes, bool], bool] = {}
    windows = exchange_windows(cell, traj, tasks, releases, rest_tolerance)
    for station, pallet, start, end in windows:
        volume = world.shift_object(volumes[station])
        k0, k1 = sample_index(traj.times, start), sample_index(traj.times, end)
        states = np.column_stack([traj.positions[k0:k1 + 1], traj.box[k0:k1 + 1] >= 0])
        unique, back = np.unique(states, axis=0, return_inverse=True)  # a wait, a repeated motion: once
        hits = np.zeros(len(unique), dtype=bool)
        for row, state in enumerate(unique):
            key = (station, state.tobytes())
            if key not in checked:
                checked[key] = _in_volume(world, state[:-1], bool(state[-1]), volume)
            hits[row] = checked[key]
        found = np.flatnonzero(hits[back.reshape(-1)])
        inside += len(found)
        if len(found) and where == "-":
            k = k0 + int(found[0])
            where = (f"t={traj.times[k]:.3f} s, inside {volumes[station].name} (station {station + 1}, "
                     f"pallet {pallet + 1} being exchanged {start:.3f}-{end:.3f} s)")
    return CheckResult("shift: stations closed during swaps", inside == 0, float(inside), 0.0, "samples", where,
                       f"{len(windows)} swaps: no sample of robot, tool or held box in the station's keep-out")


def _in_volume(world: CollisionWorld, q: np.ndarray, held: bool, volume: fcl.CollisionObject) -> bool:
    names = world.moving_bodies(Scene(held=0 if held else None))
    world.place(q, names, with_self=False)
    return any(fcl.collide(obj, volume, _REQUEST, fcl.CollisionResult()) for name in names
               for _, obj in world.bodies[name])


def _accounted_check(cell: Cell, traj: Trajectory, grasps: dict[int, float], releases: dict[int, float],
                     arrivals: list[float]) -> CheckResult:
    """Every box that arrived by the end is placed or still on the belt, within queue_max; a
    shift of pallets places them all."""
    end_s = float(traj.times[-1])
    arrived = sum(1 for t in arrivals if t <= end_s + TIME_TOLERANCE_S)
    placed = sum(1 for box in releases if box in grasps)
    on_belt = arrived - len(grasps)
    problems = []
    held_at_end = [box for box in grasps if box not in releases]
    if held_at_end:
        problems.append(f"box {held_at_end[0] + 1} is held at the end")
    if not 0 <= on_belt <= cell.production.queue_max:
        problems.append(f"{arrived} boxes arrived, {len(grasps)} grasped: {on_belt} on a belt of "
                        f"{cell.production.queue_max}")
    wanted = cell.production.shift_pallets
    if wanted is not None and placed != wanted * boxes_per_pallet(cell):
        problems.append(f"{placed} boxes placed, the shift's {wanted} pallets take {wanted * boxes_per_pallet(cell)}")
    return CheckResult("shift: boxes accounted for", not problems, float(len(problems)), 0.0, "issues",
                       "; ".join(problems) or f"{arrived} arrived: {placed} placed, {on_belt} left on the belt",
                       "every box arrived placed or on the belt at the end")
