"""A motion's geometric path as a C2 cubic spline q(s), s the joint-space chord length (rad)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from palplan.errors import RetimingError


@dataclass(frozen=True)
class SplinePath:
    knots: np.ndarray  # s at each waypoint
    waypoints: np.ndarray
    spline: CubicSpline

    @property
    def length(self) -> float:
        return float(self.knots[-1])

    def __call__(self, s: np.ndarray | float, order: int = 0) -> np.ndarray:
        return self.spline(np.clip(s, 0.0, self.length), order)


def spline_path(waypoints: np.ndarray, label: str) -> SplinePath:
    steps = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-9])  # a repeated waypoint has no chord length
    points = waypoints[keep]
    if len(points) < 2:
        raise RetimingError(f"{label}: the path has no length")
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return SplinePath(knots=knots, waypoints=points, spline=CubicSpline(knots, points, bc_type="not-a-knot"))
