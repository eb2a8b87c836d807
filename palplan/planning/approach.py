"""Straight vertical approach and retreat lines, solved point by point with the task-function IK."""

from __future__ import annotations

import math

import numpy as np

from palplan.cellfile.schema import IKSettings
from palplan.errors import UnreachableError
from palplan.geometry import translate
from palplan.ik.solve import accepts, iterate_to_pose
from palplan.planning.subspace import LevelSubspace
from palplan.robot.model import RobotModel


def line_heights(rule: float, total: float, spacing: float) -> np.ndarray:
    """Heights of the line's points: evenly up to `rule` (a point exactly there), then to `total`."""
    lower = np.linspace(0.0, rule, max(2, math.ceil(rule / spacing - 1e-9) + 1))
    if total <= rule:
        return lower
    upper = np.linspace(rule, total, max(2, math.ceil((total - rule) / spacing - 1e-9) + 1))
    return np.concatenate([lower, upper[1:]])


def vertical_line(robot: RobotModel, subspace: LevelSubspace, rest_q: np.ndarray, rest_pose: np.ndarray,
                  heights: np.ndarray, settings: IKSettings, label: str, cell_path: str) -> np.ndarray:
    """(N, 6) configurations from the rest pose straight up through `heights`, bottom first."""
    points = [subspace.project(rest_q)]
    q = points[0]
    for height in heights[1:]:
        target = translate(rest_pose, np.array([0.0, 0.0, float(height)]))
        result = iterate_to_pose(robot, target, q, settings)
        if not accepts(result, settings):
            raise UnreachableError(cell_path, [f"{label}: the vertical line is unreachable "
                                               f"{height:.3f} m above the rest pose "
                                               f"(IK residual {result.position_error:.2e} m)"])
        q = subspace.project(result.q)
        points.append(q)
    return np.array(points)
