"""TOPP-RA: the time-optimal path speed under joint velocity and acceleration limits, the box's
(tool tip's) acceleration while held (a polytope inscribed in the ball |a| <= a_max), and bounds
on the path parameter itself.
"""

from __future__ import annotations

import itertools
import logging
from functools import lru_cache

import numpy as np
import toppra
import toppra.algorithm as algo
import toppra.constraint as constraint

from palplan.errors import RetimingError
from palplan.robot.kinematics import tool_acceleration
from palplan.robot.model import RobotModel
from palplan.timing.path import SplinePath

logging.getLogger("toppra").setLevel(logging.ERROR)


@lru_cache(maxsize=1)
def ball_polytope() -> tuple[np.ndarray, float]:
    """26 unit directions n and the factor c such that {a : n.a <= c} lies inside the unit ball."""
    dirs = np.array([d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)], dtype=float)
    normals = dirs / np.linalg.norm(dirs, axis=1)[:, None]
    # the polytope {n.a <= 1} reaches farthest at a vertex: intersect every triple of faces
    farthest = 1.0
    for i, j, k in itertools.combinations(range(len(normals)), 3):
        matrix = normals[[i, j, k]]
        if abs(np.linalg.det(matrix)) < 1e-9:
            continue
        vertex = np.linalg.solve(matrix, np.ones(3))
        if np.all(normals @ vertex <= 1.0 + 1e-9):
            farthest = max(farthest, float(np.linalg.norm(vertex)))
    return normals, 1.0 / farthest


class PathSpeedAndAcceleration(constraint.LinearConstraint):
    """Bounds on the path parameter itself: sdot <= cap(s) at each grid point and |sddot| <= A."""

    def __init__(self, dof: int, cap_on_grid: np.ndarray, acceleration: float) -> None:
        super().__init__()
        self.dof = dof
        self.cap_on_grid = cap_on_grid
        self.acceleration = acceleration

    def compute_constraint_params(self, path, gridpoints):
        count = len(gridpoints)
        ubound = np.tile([-self.acceleration, self.acceleration], (count, 1))
        xbound = np.column_stack([np.zeros(count), self.cap_on_grid ** 2])
        return None, None, None, None, None, ubound, xbound


def optimal_time_law(robot: RobotModel, path: SplinePath, velocity_limit: np.ndarray,
                     acceleration_limit: np.ndarray, box_acceleration_limit: float | None,
                     speed_cap: tuple[np.ndarray, np.ndarray], path_acceleration: float,
                     label: str) -> np.ndarray:
    """TOPP-RA's time-optimal rest-to-rest law as (K, 4) rows [t, s, sdot, sddot] at its grid points.

    Joint velocity and acceleration, the box's acceleration while held, and the path parameter's
    own bounds: speed_cap = (fine grid, cap) on sdot (for the jerk terms TOPP-RA cannot see) and
    |sddot| <= path_acceleration (so that a jerk-limited follower can keep up).
    """
    count = int(np.clip(np.ceil(path.length / 0.01), 100, 1500))
    grid = np.linspace(0.0, path.length, count + 1)
    geometric = toppra.SplineInterpolator(path.knots, path.waypoints)
    cap_grid, cap = speed_cap
    step = grid[1] - grid[0]
    lows = np.searchsorted(cap_grid, grid - step / 2)
    highs = np.maximum(np.searchsorted(cap_grid, grid + step / 2, side="right"), lows + 1)
    # the tightest cap within half a grid step of each grid point
    local = np.array([np.min(cap[min(lo, len(cap) - 1):max(hi, lo + 1)]) for lo, hi in zip(lows, highs)])
    constraints = [constraint.JointVelocityConstraint(velocity_limit),
                   constraint.JointAccelerationConstraint(acceleration_limit),
                   PathSpeedAndAcceleration(robot.dof, local, path_acceleration)]
    if box_acceleration_limit is not None:
        normals, factor = ball_polytope()
        bound = np.full(len(normals), box_acceleration_limit * factor)
        constraints.append(constraint.SecondOrderConstraint(
            lambda q, qd, qdd: tool_acceleration(robot, q, qd, qdd),
            lambda q: normals, lambda q: bound, dof=robot.dof))
    instance = algo.TOPPRA(constraints, geometric, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    sdd, sd, _ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or np.isnan(sd).any():
        raise RetimingError(f"{label}: TOPP-RA finds no time law under the limits (path uncontrollable)")
    sd = np.maximum(sd, 0.0)
    steps = np.diff(grid)
    # constant path acceleration between grid points: dt = 2 ds / (sd_i + sd_i+1)
    dt = 2.0 * steps / np.maximum(sd[:-1] + sd[1:], 1e-12)
    times = np.concatenate([[0.0], np.cumsum(dt)])
    accel = np.concatenate([(sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * steps), [0.0]])
    return np.column_stack([times, grid, sd, accel])
