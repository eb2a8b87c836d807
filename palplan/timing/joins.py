"""Ruckig through the transit's vias: jerk-limited, time-optimal pieces that join without a stop.

The transit runs in the level-tool sub-space's free joints (A1, A2, A3, A6); A4 and A5 follow
linearly, so the tool stays level along every piece. Each piece goes from one via's state to the
next with the via's velocity (zero at a stop) and zero acceleration, except at the two ends, where
the transit takes over the state of the vertical lines. Rest-to-rest pieces with phase
synchronisation lie exactly on the straight segment between their vias.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from palplan.errors import RetimingError
from palplan.timing.sampled import states_at


@dataclass(frozen=True)
class JointBounds:
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def divided(self, speed: float, acceleration: float, jerk: float) -> JointBounds:
        """The bounds with each divided by its factor (a time stretch k is k, k^2, k^3)."""
        return JointBounds(self.velocity / speed, self.acceleration / acceleration, self.jerk / jerk)


@dataclass(frozen=True)
class State:
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@dataclass(frozen=True)
class JoinedTransit:
    pieces: tuple[Trajectory, ...]
    starts: np.ndarray  # start time of each piece (s), from 0

    @property
    def duration(self) -> float:
        return float(self.starts[-1] + self.pieces[-1].duration)

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(t, 0.0, self.duration)
        which = self.piece_of(t)
        dofs = self.pieces[0].degrees_of_freedom
        x, xd, xdd = (np.empty((len(t), dofs)) for _ in range(3))
        for i in np.unique(which):
            mask = which == i
            x[mask], xd[mask], xdd[mask] = states_at(self.pieces[i], t[mask] - self.starts[i])
        return x, xd, xdd

    def piece_of(self, t: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.pieces) - 1)


def via_velocities(vias: np.ndarray, bounds: JointBounds, fraction: float | Sequence[float]) -> np.ndarray:
    """A velocity at every interior via: along the bisector of its two segments, at `fraction` of
    the top speed in that direction (one for all vias, or one per interior via), less the sharper
    the corner (zero for a turn back)."""
    out = np.zeros_like(vias)
    inner = max(len(vias) - 2, 0)
    fractions = tuple(fraction) if np.ndim(fraction) else (float(fraction),) * inner
    if len(fractions) != inner:
        raise ValueError(f"{len(fractions)} via speed fractions for {inner} interior vias")
    if max(fractions, default=0.0) <= 0.0:
        return out
    steps = np.diff(vias, axis=0)
    top_speeds = bounds.velocity.tolist()
    for i in range(1, len(vias) - 1):
        before, after = steps[i - 1], steps[i]
        # the 2-norms as np.linalg.norm takes them (the square root of the dot product)
        u, w = before / math.sqrt(before.dot(before)), after / math.sqrt(after.dot(after))
        direction = u + w
        norm = math.sqrt(direction.dot(direction))
        if norm < 1e-9:
            continue
        direction /= norm
        top = min(speed / max(abs(d), 1e-12) for speed, d in zip(top_speeds, direction.tolist(), strict=True))
        out[i] = direction * top * fractions[i - 1] * 0.5 * (1.0 + float(u @ w))
    return out


def join_vias(start: State, end: State, vias: np.ndarray, velocities: np.ndarray,
              bounds: list[JointBounds], label: str) -> JoinedTransit:
    """vias (K, n) from the start state's position to the end state's; bounds per piece (K - 1)."""
    dofs = vias.shape[1]
    otg, pieces, starts, clock = Ruckig(dofs), [], [], 0.0
    count = len(vias) - 1
    at_rest = [0.0] * dofs
    limits: dict[int, tuple[list[float], list[float], list[float]]] = {}  # each piece's bounds as lists, once
    inp = InputParameter(dofs)  # every field is set again for each piece
    inp.synchronization = Synchronization.Phase
    for i in range(count):
        first, last = i == 0, i == count - 1
        if first:
            inp.current_position, inp.current_velocity = vias[0].tolist(), start.velocity.tolist()
            inp.current_acceleration = start.acceleration.tolist()
        else:
            # from where the piece before really ended (Ruckig lands within ~1e-8 of its target;
            # a jump of that size would be a jerk spike of 0.2 rad/s^3 on the 4 ms clock), with
            # the via's exact velocity and acceleration: a stop stays a stop, so phase
            # synchronisation keeps a rest-to-rest piece on its straight segment
            inp.current_position = pieces[-1].at_time(pieces[-1].duration)[0]
            top = bounds[i - 1].velocity
            inp.current_velocity = np.minimum(np.maximum(velocities[i], -top), top).tolist()
            inp.current_acceleration = at_rest
        inp.target_position = vias[i + 1].tolist()
        # a via's speed cannot be above a slower piece's limit (the end's is kept within them by the caller)
        top = bounds[i].velocity
        inp.target_velocity = (end.velocity.tolist() if last else
                               np.minimum(np.maximum(velocities[i + 1], -top), top).tolist())
        inp.target_acceleration = end.acceleration.tolist() if last else at_rest
        if id(bounds[i]) not in limits:
            limits[id(bounds[i])] = (top.tolist(), bounds[i].acceleration.tolist(), bounds[i].jerk.tolist())
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = limits[id(bounds[i])]
        trajectory = Trajectory(dofs)
        try:
            result = otg.calculate(inp, trajectory)
        except RuckigError as exc:
            raise RetimingError(f"{label}: Ruckig rejects transit piece {i + 1} ({exc})") from None
        except ValueError:  # an error code the binding has no name for (-101: no synchronised profile)
            raise RetimingError(f"{label}: Ruckig finds no transit piece {i + 1} (no synchronised profile)") from None
        if result != Result.Working:
            raise RetimingError(f"{label}: Ruckig finds no transit piece {i + 1} ({result})")
        pieces.append(trajectory)
        starts.append(clock)
        clock += float(trajectory.duration)
    return JoinedTransit(pieces=tuple(pieces), starts=np.array(starts))
