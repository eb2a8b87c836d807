"""TOPP-RA: the fastest path speed from which every later limit can still be met (the envelope).

Constraints: joint velocity, joint acceleration and, while a box is held, the box (tool tip)
acceleration as a polytope inscribed in the ball |a| <= a_max.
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


def speed_envelope(robot: RobotModel, path: SplinePath, velocity_limit: np.ndarray,
                   acceleration_limit: np.ndarray, box_acceleration_limit: float | None,
                   label: str) -> tuple[np.ndarray, np.ndarray]:
    """(grid s, max path speed sdot at each grid point) from TOPP-RA's controllable sets."""
    count = int(np.clip(np.ceil(path.length / 0.01), 100, 1500))
    grid = np.linspace(0.0, path.length, count + 1)
    geometric = toppra.SplineInterpolator(path.knots, path.waypoints)
    constraints = [constraint.JointVelocityConstraint(velocity_limit),
                   constraint.JointAccelerationConstraint(acceleration_limit)]
    if box_acceleration_limit is not None:
        normals, factor = ball_polytope()
        bound = np.full(len(normals), box_acceleration_limit * factor)
        constraints.append(constraint.SecondOrderConstraint(
            lambda q, qd, qdd: tool_acceleration(robot, q, qd, qdd),
            lambda q: normals, lambda q: bound, dof=robot.dof))
    instance = algo.TOPPRA(constraints, geometric, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    sets = instance.compute_controllable_sets(0.0, 0.0)
    if np.isnan(sets).any() or sets[0, 1] <= 0.0:
        raise RetimingError(f"{label}: TOPP-RA finds the path uncontrollable under the limits")
    return grid, np.sqrt(np.maximum(sets[:, 1], 0.0))
