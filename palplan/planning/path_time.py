"""How long a polyline of the reduced space takes, as the time law would run it: jerk-limited
pieces (Ruckig, the time law's own solver) from rest to rest through its vias, passing each at a
fraction of the top speed in its direction (0: a stop at each). The planner's measure of a
shortcut: a piece that moves more joints at once costs no more than its slowest one, and a
sharp corner costs more than an open one."""

from __future__ import annotations

import numpy as np

from palplan.errors import RetimingError
from palplan.timing.joins import JointBounds, State, join_vias, via_velocities


def polyline_time(bounds: JointBounds, points: np.ndarray, via_speed: float) -> float:
    """Seconds along the (K, n) polyline from rest to rest, each via passed at `via_speed` of the
    top speed there (timing.joins.via_velocities); where no such piece exists, stopping there."""
    rest = State(np.zeros(points.shape[1]), np.zeros(points.shape[1]), np.zeros(points.shape[1]))
    pieces = [bounds] * (len(points) - 1)
    for speed in (via_speed, 0.0):
        try:
            return join_vias(rest, rest, points, via_velocities(points, bounds, speed), pieces, "cost").duration
        except RetimingError:
            continue
    raise RetimingError(f"no rest-to-rest piece along the polyline {points.round(4).tolist()}")
