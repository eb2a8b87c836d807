"""How far the wrist's bodies stay from the forearm's as A5 bends, in the level sub-space (A4 = 0).

With A4 held at zero, the pose of a body past A5 (link_5, link_6, the gripper) relative to one on
A3 or A4 (link_3, link_4) depends on A5 and A6 only: the self pairs across A5 clear each other or
not whatever A1, A2 and A3 are. So their distance, the least over a turn of A6, is a function of
A5 alone, and the range of A5 where it stays above a room is a bound on the joints' positions
(A5 = c - A2 - A3), not a matter of where the arm is. The held box is left out: it is not
symmetric about A6, so the least over A6 would hold A5 back where no box turns that way.
"""

from __future__ import annotations

import math

import numpy as np

from palplan.collision.check import pair_distance
from palplan.collision.world import HELD_BOX, CollisionWorld

# the table this fine: its slope, a few cm per rad, makes a step worth about a millimetre (within
# the optimiser's tube margin); A6 over this many values of a turn
A5_STEP_RAD = math.radians(0.5)
A6_COUNT = 8


def wrist_clearance(world: CollisionWorld, a5_step: float = A5_STEP_RAD,
                    a6_count: int = A6_COUNT) -> tuple[np.ndarray, np.ndarray]:
    """(A5 values every a5_step over its range, the least distance there of the self pairs
    across A5 over a6_count values of A6 over a turn) in `world` (m; inf with no such pair)."""
    robot = world.robot
    frames = robot.model.frames
    # the joint each body moves with (pinocchio's joints 1..6 are A1..A6: A5 is joint 5)
    joint_of = {name: frames[frame].parentJoint for name, frame in robot.link_frame_ids.items()}

    def across_a5(a: str, b: str) -> bool:
        first, second = sorted((joint_of.get(a, 0), joint_of.get(b, 0)))
        return first in (3, 4) and second >= 5

    pairs = [(a, b) for a, b in world.self_pairs if HELD_BOX not in (a, b) and across_a5(a, b)]
    a5 = np.arange(robot.lower[4], robot.upper[4] + 1e-12, a5_step)
    least = np.full(len(a5), math.inf)
    if not pairs:
        return a5, least
    names = sorted({name for pair in pairs for name in pair})
    half = world.inflate / 2.0  # each side of a self pair takes half the inflation
    q = np.zeros(robot.dof)
    q[1], q[2] = -math.pi / 2.0, math.pi / 2.0  # any arm posture: the pairs do not depend on it
    for i, value in enumerate(a5):
        for a6 in np.linspace(-math.pi, math.pi, a6_count, endpoint=False):
            q[4], q[5] = value, a6
            world.place(q, names, with_self=True)
            for a, b in pairs:
                for prim_a, first in world.self_bodies[a]:
                    for prim_b, second in world.self_bodies[b]:
                        cylinders = prim_a.kind == prim_b.kind == "cylinder"
                        both = ((prim_a.size, half), (prim_b.size, half)) if cylinders else None
                        least[i] = min(least[i], pair_distance(first, second, both))
    return a5, least


def clear_range(a5: np.ndarray, room: np.ndarray, rests: list[float], lower: float, upper: float
                ) -> tuple[float, float]:
    """The range of A5 around the rest values where room > 0 at every grid value (the run of the
    grid holding them, the rests themselves always in it); [lower, upper] if the rests are not in
    one run (the grid too coarse to say)."""
    ok = room > 0.0
    low, high = min(rests), max(rests)
    inside = np.flatnonzero((a5 >= low) & (a5 <= high))
    if len(inside) and not np.all(ok[inside]):
        return lower, upper
    below = np.flatnonzero((a5 < low) & ~ok)
    above = np.flatnonzero((a5 > high) & ~ok)
    start = float(a5[below[-1] + 1]) if len(below) else lower
    end = float(a5[above[0] - 1]) if len(above) else upper
    return max(lower, min(start, low)), min(upper, max(end, high))
