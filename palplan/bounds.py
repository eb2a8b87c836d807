"""Lower bounds on the job's duration, for the benchmark.

The physical bound: for every motion between two rest states, the longest single-joint
time-optimal rest-to-rest time (no path between the same configurations is faster), plus the dwells.

The line-aware bound counts the spec's vertical lines, which the physical bound ignores: it lets
every joint start at once. On the spec's vertical approach and
retreat lines A1 cannot move: the tool points down, so the wrist point stands straight above the
tool point, and the wrist point's azimuth is A1's. So a motion between two rest states takes at
least: the quickest rise of its first line (from rest, any end state), then A1's rest-to-rest time
between the two line tops, then the quickest descent of its last line; plus the dwells.

The quickest rise over a distance d from rest, any end state, under |v| <= V, |a| <= A, |j| <= J:
no law's acceleration exceeds min(A, J t), so none is faster than min(V, v_bang(t)) with
v_bang the speed of that acceleration; the bound is the time that speed needs to cover d. It is
taken for the tool height (the box's limits, while one is held) and for every joint over its own
displacement along the line (the joint's limits), and the largest counts. With a box held, the
box moves sideways only between the lines, from rest to rest sideways (its horizontal speed and
acceleration are zero on a vertical line): the box's own rest-to-rest time over that distance
counts where it is longer than A1's.
"""

from __future__ import annotations

import math

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from palplan.cellfile.schema import Cell
from palplan.robot.model import RobotModel
from palplan.types import MotionPath, VerticalLine

_UNLIMITED = 1e3  # m/s: the box has no speed limit of its own


def single_joint_time(distance: float, v: float, a: float, j: float) -> float:
    """Time-optimal rest-to-rest time of one joint under its velocity, acceleration, jerk limits."""
    if abs(distance) < 1e-12:
        return 0.0
    otg, inp, traj = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [abs(distance)]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    if otg.calculate(inp, traj) != Result.Working:
        raise RuntimeError("ruckig failed on a rest-to-rest bound")
    return float(traj.duration)


def physical_bound(robot: RobotModel, cell: Cell, motions: list[MotionPath]) -> dict:
    per_motion = []
    for motion in motions:
        delta = motion.end.q - motion.start.q
        per_motion.append(max(single_joint_time(d, robot.velocity_limit[i], robot.acceleration_limit[i],
                                                robot.jerk_limit[i]) for i, d in enumerate(delta)))
    return {"motions_s": per_motion, "dwells_s": _dwells(cell, motions),
            "total_s": float(sum(per_motion) + _dwells(cell, motions))}


def _dwells(cell: Cell, motions: list[MotionPath]) -> float:
    return sum(1 for m in motions if m.end.kind in ("grasp", "release")) * cell.motion.dwell


def free_end_time(distance: float, v: float, a: float, j: float) -> float:
    """Least time to cover `distance` from rest with any end state (a lower bound, see above)."""
    distance = abs(distance)
    if distance < 1e-15:
        return 0.0
    ramp = a / j  # end of the jerk ramp
    v_ramp = 0.5 * j * ramp * ramp

    def bang(t: float) -> float:
        """Distance under v_bang: acceleration j t up to a, then a."""
        if t <= ramp:
            return j * t**3 / 6.0
        s = t - ramp
        return j * ramp**3 / 6.0 + v_ramp * s + 0.5 * a * s * s

    # when v_bang reaches V (during the ramp or after it); from then on min(V, v_bang) = V
    reach = math.sqrt(2.0 * v / j) if v <= v_ramp else ramp + (v - v_ramp) / a

    def covered(t: float) -> float:
        """Distance under min(V, v_bang) by time t."""
        return bang(min(t, reach)) + v * max(0.0, t - reach)

    lo, hi = 0.0, 1.0
    while covered(hi) < distance:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if covered(mid) < distance else (lo, mid)
    return hi


def line_time(robot: RobotModel, cell: Cell, line: VerticalLine, holding: bool) -> float:
    """Least time for the first approach_length of the line (the spec's minimum), from rest."""
    length = min(cell.motion.approach_length, line.length)
    top = np.array([np.interp(length, line.heights, line.points[:, i]) for i in range(line.points.shape[1])])
    travel = np.abs(top - line.points[0])
    times = [free_end_time(float(d), robot.velocity_limit[i], robot.acceleration_limit[i], robot.jerk_limit[i])
             for i, d in enumerate(travel)]
    if holding:
        times.append(free_end_time(length, math.inf, cell.motion.box_acceleration_max, cell.motion.box_jerk_max))
    return max(times)


def motion_bound(robot: RobotModel, cell: Cell, motion: MotionPath) -> dict:
    """The bound of one motion: its lines' quickest times and, between them, A1's rest-to-rest
    time or, with a box held, the box's sideways rest-to-rest time if longer."""
    holding = motion.held is not None
    up = line_time(robot, cell, motion.retreat, holding) if motion.retreat is not None else 0.0
    down = line_time(robot, cell, motion.approach, holding) if motion.approach is not None else 0.0
    # A1 stands still on the lines, so it turns between them, from rest to rest
    turn = single_joint_time(float(motion.end.q[0] - motion.start.q[0]), robot.velocity_limit[0],
                             robot.acceleration_limit[0], robot.jerk_limit[0])
    if holding:
        # the box, too, moves sideways only between the lines, from rest to rest sideways: along
        # that direction its acceleration and jerk are at most the box's limits
        sideways = float(np.linalg.norm(motion.end.tool_pose[:2, 3] - motion.start.tool_pose[:2, 3]))
        turn = max(turn, single_joint_time(sideways, _UNLIMITED, cell.motion.box_acceleration_max,
                                           cell.motion.box_jerk_max))
    return {"retreat_s": up, "between_lines_s": turn, "approach_s": down, "total_s": up + turn + down}


def line_aware_bound(robot: RobotModel, cell: Cell, motions: list[MotionPath]) -> dict:
    per_motion = [motion_bound(robot, cell, m) for m in motions]
    lines = sum(b["retreat_s"] + b["approach_s"] for b in per_motion)
    return {"motions_s": [b["total_s"] for b in per_motion], "lines_s": lines, "dwells_s": _dwells(cell, motions),
            "total_s": float(sum(b["total_s"] for b in per_motion) + _dwells(cell, motions))}
