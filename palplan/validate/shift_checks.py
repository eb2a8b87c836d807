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
from collections.abc import Callable

import fcl
import numpy as np

from palplan.cellfile.pattern import BoxTask, boxes_per_pallet
from palplan.cellfile.schema import Cell
from palplan.collision.world import CollisionWorld, Scene, box_in_tool_frame, keep_outs
from palplan.production.rules import shift_arrivals
from palplan.robot.kinematics import tool_positions
from palplan.robot.model import RobotModel
from palplan.types import Trajectory
from palplan.validate.result import CheckResult, sample_index

TIME_TOLERANCE_S = 1e-6  # two times this near are the same
_REQUEST = fcl.CollisionRequest()
_SEARCH_STRETCH = 4096  # samples searched at a time for the ready pose
READY_TOLERANCE_M = 1e-5  # the tool this near the ready point is there (the IK's tolerance is a tenth of it)
HOME_TOLERANCE_RAD = 1e-6  # a shift's last sample this near home is there


def shift_checks(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask]) -> list[CheckResult]:
    """The shift's checks; none for a cell without a production scenario."""
    if cell.production is None:
        return []
    grasps = {e.box: e.time for e in traj.events if e.kind == "grasp"}
    releases = {e.box: e.time for e in traj.events if e.kind == "release"}
    dues = shift_arrivals(cell.production, boxes_per_pallet(cell))
    arrivals = arrival_times(dues, releases, cell.production.queue_max)
    return [_arrival_check(grasps, arrivals),
            _exchange_check(robot, cell, traj, tasks, releases),
            _whole_check(robot, cell, traj, grasps, releases, arrivals)]


def arrival_times(dues: tuple[float, ...], releases: dict[int, float], queue_max: int) -> list[float]:
    """Each due box's arrival: when due, or when the belt advances for it, as the box queue_max
    ahead of it is released (inf if that box never is)."""
    out = []
    for box, due in enumerate(dues):
        ahead = box - queue_max
        room = 0.0 if ahead < 0 else releases.get(ahead, math.inf)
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


def exchange_windows(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask],
                     releases: dict[int, float], inside: Callable[[int, np.ndarray, bool], bool]
                     ) -> list[tuple[int, int, float, float]]:
    """(station, pallet, start s, end s) of every swap the samples imply, the scheduler's rule
    read from them: a full pallet's swap begins once the robot's motion away from its last
    release is over (at the ready pose or the next grasp, then the layer's slip sheet) and lasts
    swap_s; none after the shift's last pallet, or once the shift's time is up. The window opens
    as the robot leaves the station's keep-out: from then on it must stay out until the end.
    inside(station, q, held): whether the robot at q is inside the station's keep-out."""
    production = cell.production
    per_pallet = boxes_per_pallet(cell)
    period = cell.motion.sample_period
    grasp_samples = np.flatnonzero(np.diff(traj.box) != 0) + 1  # where the box column changes
    ready = _ready_point(robot, cell, tasks)
    tips = None
    end_s = float(traj.times[-1])
    windows = []
    for pallet in range(len(tasks) // per_pallet):
        last = (pallet + 1) * per_pallet - 1
        if last not in releases or (production.shift_pallets is not None and pallet >= production.shift_pallets - 1):
            break
        station = tasks[last].station
        k = sample_index(traj.times, releases[last])
        leave = next((j for j in range(k, len(traj.times)) if not inside(station, traj.positions[j], False)), None)
        if leave is None:
            continue
        if tips is None:
            tips = tool_positions(robot, traj.positions)
        after = grasp_samples[grasp_samples > leave]
        near = _first_near(tips, ready, leave, READY_TOLERANCE_M)
        arrive = min(int(after[0]) if len(after) else len(traj.times) - 1, near if near is not None else len(tips))
        sheet = production.sheet_s[tasks[last].layer]
        start = float(traj.times[arrive]) + math.ceil(sheet / period - TIME_TOLERANCE_S / period) * period
        if production.shift_s is not None and start >= production.shift_s:
            continue  # the shift is over: no swap begun
        windows.append((station, pallet, float(traj.times[leave]), min(end_s, start + production.swap_s)))
    return windows


def _ready_point(robot: RobotModel, cell: Cell, tasks: list[BoxTask]) -> np.ndarray:
    """Where the tool stands at the ready pose: production.ready_above_pick_m over its grasp."""
    grasp_tool = tasks[0].pick_pose @ np.linalg.inv(box_in_tool_frame(cell))
    return grasp_tool[:3, 3] + np.array([0.0, 0.0, cell.production.ready_above_pick_m])


def _first_near(points: np.ndarray, target: np.ndarray, start: int, tolerance: float) -> int | None:
    """The first index from `start` whose point is within `tolerance` of target, a stretch at a time."""
    index = start
    while index < len(points):
        part = np.linalg.norm(points[index:index + _SEARCH_STRETCH] - target, axis=1) <= tolerance
        found = np.flatnonzero(part)
        if len(found):
            return index + int(found[0])
        index += _SEARCH_STRETCH
    return None


def _exchange_check(robot: RobotModel, cell: Cell, traj: Trajectory, tasks: list[BoxTask],
                    releases: dict[int, float]) -> CheckResult:
    """No sample in a station's keep-out during its swap (robot links, gripper, held box)."""
    world = CollisionWorld(cell, robot, 0.0)
    volumes = keep_outs(cell)
    objects = [world.shift_object(v) for v in volumes]
    checked: dict[tuple[int, bytes, bool], bool] = {}  # a wait, a repeated motion: each state once

    def inside(station: int, q: np.ndarray, held: bool) -> bool:
        key = (station, q.tobytes(), held)
        if key not in checked:
            checked[key] = _in_volume(world, q, held, objects[station])
        return checked[key]

    count, where = 0, "-"
    windows = exchange_windows(robot, cell, traj, tasks, releases, inside)
    for station, pallet, start, end in windows:
        k0, k1 = sample_index(traj.times, start), sample_index(traj.times, end)
        states = np.column_stack([traj.positions[k0:k1 + 1], traj.box[k0:k1 + 1] >= 0])
        unique, back = np.unique(states, axis=0, return_inverse=True)
        hits = np.array([inside(station, np.ascontiguousarray(state[:-1]), bool(state[-1])) for state in unique])
        found = np.flatnonzero(hits[back.reshape(-1)])
        count += len(found)
        if len(found) and where == "-":
            k = k0 + int(found[0])
            where = (f"t={traj.times[k]:.3f} s, inside {volumes[station].name} (station {station + 1}, "
                     f"pallet {pallet + 1} being exchanged {start:.3f}-{end:.3f} s)")
    return CheckResult("shift: stations closed during swaps", count == 0, float(count), 0.0, "samples", where,
                       f"{len(windows)} swaps: no sample of robot, tool or held box in the station's keep-out")


def _in_volume(world: CollisionWorld, q: np.ndarray, held: bool, volume: fcl.CollisionObject) -> bool:
    names = world.moving_bodies(Scene(held=0 if held else None))
    world.place(q, names, with_self=False)
    return any(fcl.collide(obj, volume, _REQUEST, fcl.CollisionResult()) for name in names
               for _, obj in world.bodies[name])


def _whole_check(robot: RobotModel, cell: Cell, traj: Trajectory, grasps: dict[int, float],
                 releases: dict[int, float], arrivals: list[float]) -> CheckResult:
    """The whole shift: it ends at home, at rest, holding nothing; a shift of pallets places all
    of theirs, a shift of a duration runs at least that long; every box that arrived is placed
    or still on the belt (reported)."""
    production = cell.production
    end_s = float(traj.times[-1])
    problems = []
    held_at_end = [box for box in grasps if box not in releases]
    if held_at_end:
        problems.append(f"box {held_at_end[0] + 1} is held at the end")
    home_error = float(np.max(np.abs(traj.positions[-1] - cell.robot.home)))
    period = cell.motion.sample_period
    speed = float(np.max(np.abs(traj.positions[-1] - traj.positions[-2]))) / period
    # a jerk-limited stop's last interval: at most j h^2 / 6 of speed
    stopping = float(np.max(robot.jerk_limit)) * period ** 2 / 6.0
    if home_error > HOME_TOLERANCE_RAD or speed > stopping:
        problems.append(f"the shift ends {home_error:.2e} rad from home (robot.home_deg), moving at {speed:.2e} rad/s")
    placed = sum(1 for box in releases if box in grasps)
    if production.shift_pallets is not None:
        wanted = production.shift_pallets * boxes_per_pallet(cell)
        if placed != wanted:
            problems.append(f"{placed} boxes placed, the shift's {production.shift_pallets} pallets take {wanted}")
    elif end_s < production.shift_s - TIME_TOLERANCE_S:
        problems.append(f"the trajectory ends at {end_s:.3f} s, before the shift's end (production.shift_s = "
                        f"{production.shift_s:g} s)")
    arrived = sum(1 for t in arrivals if t <= end_s + TIME_TOLERANCE_S)
    return CheckResult("shift: whole and accounted for", not problems, float(len(problems)), 0.0, "issues",
                       "; ".join(problems) or f"{arrived} arrived: {placed} placed, {arrived - len(grasps)} left "
                       "on the belt", "ends at home at rest; every pallet of the shift, or all of its time")
