"""Multi-start IK on the task-function iteration; choice by continuity and margin to limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import IKSettings
from palplan.geometry import rotation_angle
from palplan.ik.task import control_steps
from palplan.robot.kinematics import tool_pose, tool_pose_and_jacobian
from palplan.robot.model import RobotModel

_STALL_ITERATIONS = 40  # a converging run gains 1 % far more often (about 1 cm per step while saturated)


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray
    converged: bool
    iterations: int
    position_error: float  # m
    orientation_error: float  # rad


def iterate_to_pose(robot: RobotModel, target: np.ndarray, seed: np.ndarray, settings: IKSettings,
                    lower: np.ndarray | None = None, upper: np.ndarray | None = None) -> IKResult:
    """Run the report's controller from `seed` until every |r_i| < converged_residual."""
    return iterate_many(robot, [target], [seed], settings, lower, upper)[0]


def iterate_many(robot: RobotModel, targets: list[np.ndarray], seeds: list[np.ndarray], settings: IKSettings,
                 lower: np.ndarray | None = None, upper: np.ndarray | None = None) -> list[IKResult]:
    """Run the report's controller from each seed towards its target, every run on its own (its own
    stop), in lockstep: one set of array operations per step serves all runs still going.

    Joint positions are clipped to [lower, upper] at every step, as the report's saturator does.
    """
    lower = robot.lower if lower is None else lower
    upper = robot.upper if upper is None else upper
    goal = np.array(targets, dtype=float)
    q = np.clip(np.array(seeds, dtype=float), lower, upper)
    runs = len(q)
    iterations = np.zeros(runs, dtype=int)
    converged = np.zeros(runs, dtype=bool)
    # the runs still going, compacted only when one stops (most steps stop none)
    going = np.arange(runs)
    q_now, goal_now = q.copy(), goal.copy()
    best, best_at = np.full(runs, math.inf), np.zeros(runs, dtype=int)
    poses, jacobians = np.empty((runs, 4, 4)), np.empty((runs, 6, 6))
    for step in range(1, settings.max_iterations + 1):
        if len(going) == 0:
            break
        count = len(going)
        for k in range(count):
            poses[k], jacobians[k] = tool_pose_and_jacobian(robot, q_now[k])
        u, residual = control_steps(poses[:count], goal_now, jacobians[:count], settings.gain, settings.tolerance,
                                    settings.damping)
        worst = np.max(np.abs(residual), axis=1)
        done = worst < settings.converged_residual
        gained = worst < 0.99 * best
        best = np.where(gained, worst, best)
        best_at = np.where(gained, step, best_at)
        # no progress for a while: stuck at a joint limit or circling, not converging
        stops = done | (~gained & (step - best_at >= _STALL_ITERATIONS))
        if stops.any():
            stopped = going[stops]
            q[stopped], iterations[stopped], converged[going[done]] = q_now[stops], step, True
            moving = ~stops
            going, q_now, goal_now, u = going[moving], q_now[moving], goal_now[moving], u[moving]
            best, best_at = best[moving], best_at[moving]
        q_now = np.minimum(np.maximum(q_now + settings.step * u, lower), upper)  # np.clip, quicker
    q[going], iterations[going] = q_now, settings.max_iterations  # out of iterations
    results = []
    for i in range(runs):
        pose = tool_pose(robot, q[i])
        position_error = float(np.linalg.norm(pose[:3, 3] - goal[i, :3, 3]))
        orientation_error = rotation_angle(pose[:3, :3], goal[i, :3, :3])
        ok = bool(converged[i]) or (position_error < settings.position_tolerance
                                    and orientation_error < settings.orientation_tolerance)
        results.append(IKResult(q=q[i].copy(), converged=ok, iterations=int(iterations[i]),
                                position_error=position_error, orientation_error=orientation_error))
    return results


def accepts(result: IKResult, settings: IKSettings) -> bool:
    return (result.converged and result.position_error < settings.position_tolerance
            and result.orientation_error < settings.orientation_tolerance)


def seed_configurations(robot: RobotModel, target: np.ndarray, previous: np.ndarray,
                        lower: np.ndarray, upper: np.ndarray) -> list[np.ndarray]:
    """Starting points: the previous configuration, then forward and over-the-top arm postures
    turned towards the target, elbow up and down, the tool pointing down and A6 turned to the
    target's yaw (from a wrong yaw the iteration can drift into the wrist's singularity, A5 = 0,
    and stall there a degree or two short)."""
    delta = target[:3, 3] - robot.base_translation
    azimuth = math.atan2(delta[1], delta[0])
    seeds = [np.asarray(previous, dtype=float)]
    # A1 turns about -z, so facing azimuth phi means A1 = -phi; over the top adds pi.
    for a1 in (-azimuth, -azimuth + math.pi, -azimuth - math.pi):
        if not lower[0] <= a1 <= upper[0]:
            continue
        backward = abs(a1 + azimuth) > 1.0
        for a2, a3 in ((-1.2, 1.6), (-0.6, 0.6), (-1.8, 2.4)):
            if backward:
                a2, a3 = -math.pi - a2, -a3 + 0.0
            a5 = math.pi / 2 - a2 - a3
            seed = np.array([a1, a2, a3, 0.0, a5, previous[5]])
            seed[5] = _a6_for_yaw(robot, seed, target, previous[5], lower[5], upper[5])
            seeds.append(seed)
    return [np.clip(s, lower, upper) for s in seeds]


def _a6_for_yaw(robot: RobotModel, seed: np.ndarray, target: np.ndarray, near: float, lower: float,
                upper: float) -> float:
    """A6 that gives the seed's tool the target's yaw (about world z), the turn closest to `near`
    within [lower, upper]. With the tool pointing down, A6 turns the tool's yaw one for one; the
    sign is read from the model."""
    def yaw(q: np.ndarray) -> float:
        x = tool_pose(robot, q)[:3, 0]
        return math.atan2(x[1], x[0])

    turned = seed.copy()
    turned[5] += 0.1
    sign = 1.0 if math.sin(yaw(turned) - yaw(seed)) > 0.0 else -1.0
    wanted = math.atan2(target[1, 0], target[0, 0])
    a6 = seed[5] + sign * math.remainder(wanted - yaw(seed), 2.0 * math.pi)
    turns = [a6 + 2.0 * math.pi * k for k in range(-3, 4) if lower <= a6 + 2.0 * math.pi * k <= upper]
    return min(turns, key=lambda a: abs(a - near)) if turns else seed[5]


def solve_ik(robot: RobotModel, targets: list[np.ndarray], previous: np.ndarray, settings: IKSettings,
             weights: np.ndarray, lower: np.ndarray | None = None, upper: np.ndarray | None = None,
             known: dict[bytes, IKResult] | None = None) -> list[IKResult]:
    """Every accepted solution for any of the equivalent `targets`, best first.

    Best = closest to `previous` (weighted joint distance) plus a penalty for closeness to limits.
    known: runs done before (same target, seed and limits give the same result: each run of the
    lockstep is on its own), filled in with the new ones; the same pose is solved again from
    every configuration before it, mostly from the same posture seeds.
    """
    lower = robot.lower if lower is None else lower
    upper = robot.upper if upper is None else upper
    runs = [(target, seed) for target in targets
            for seed in seed_configurations(robot, target, previous, lower, upper)]
    known = {} if known is None else known
    limits = lower.tobytes() + upper.tobytes()
    keys = [t.tobytes() + s.tobytes() + limits for t, s in runs]
    new = [i for i, key in enumerate(keys) if key not in known]
    fresh = iterate_many(robot, [runs[i][0] for i in new], [runs[i][1] for i in new], settings, lower,
                         upper) if new else []
    known.update((keys[i], result) for i, result in zip(new, fresh))
    results = [known[key] for key in keys]
    found: list[IKResult] = []
    for result in results:
        if accepts(result, settings):
            for candidate in _turn_equivalents(result, lower, upper):
                if not any(np.max(np.abs(candidate.q - f.q)) < 1e-6 for f in found):
                    found.append(candidate)
    found.sort(key=lambda r: _cost(r.q, previous, weights, lower, upper))
    return found


def _turn_equivalents(result: IKResult, lower: np.ndarray, upper: np.ndarray) -> list[IKResult]:
    """A6 (and A4) can turn by whole turns within their ranges: the same pose, other values."""
    out = [result]
    for joint in (3, 5):
        more = []
        for r in out:
            for turn in (-2 * math.pi, 2 * math.pi):
                q = r.q.copy()
                q[joint] += turn
                if lower[joint] <= q[joint] <= upper[joint]:
                    more.append(IKResult(q, r.converged, r.iterations, r.position_error, r.orientation_error))
        out += more
    return out


def _cost(q: np.ndarray, previous: np.ndarray, weights: np.ndarray, lower: np.ndarray,
          upper: np.ndarray) -> float:
    distance = float(np.sum(weights * np.abs(q - previous)))
    span = upper - lower
    margin = np.minimum(q - lower, upper - q) / span
    return distance + 0.1 * float(np.sum(np.maximum(0.0, 0.05 - margin)))
