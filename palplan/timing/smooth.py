"""Ruckig: a jerk-limited time law s(t) that follows TOPP-RA's speed profile along the path.

The path parameter is driven by Ruckig's online trajectory generator on the 4 ms clock: its
velocity interface tracks the profile's speed a jerk ramp ahead, with acceleration and jerk
bounded all the way, and its position interface makes the final stop exactly at the path's end.
The clock is the export's: every state it yields is a sample.
"""

from __future__ import annotations

import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig, RuckigError, Trajectory

from palplan.errors import RetimingError


def follow_envelope(grid: np.ndarray, envelope: np.ndarray, max_acceleration: np.ndarray | float,
                    max_jerk: np.ndarray | float, period: float, label: str,
                    max_samples: int = 200_000) -> np.ndarray:
    """(K, 4) samples [s, sdot, sddot, sdddot] from rest at s = 0 to rest at the path's end.

    envelope, max_acceleration and max_jerk are bounds along the grid (or constants). Ruckig's
    velocity interface tracks the envelope's speed a jerk ramp ahead (the envelope must already
    be brakeable, see braking_envelope); within stopping distance of the end it switches to the
    position interface and stops exactly there.
    """
    length = float(grid[-1])
    acc_bound = np.broadcast_to(np.asarray(max_acceleration, dtype=float), grid.shape)
    jerk_bound = np.broadcast_to(np.asarray(max_jerk, dtype=float), grid.shape)
    if np.any(acc_bound <= 0) or np.any(jerk_bound <= 0) or np.any(envelope < 0):
        raise RetimingError(f"{label}: no acceleration or jerk is left for the path parameter")
    floor = max(1e-3, 0.02 * float(np.max(envelope)))
    otg = Ruckig(1, period)
    inp, out = InputParameter(1), OutputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [length], [0.0], [0.0]
    inp.min_velocity = [0.0]  # the path is never run backwards
    inp.control_interface = ControlInterface.Velocity
    samples = [(0.0, 0.0, 0.0, 0.0)]
    last = len(grid) - 1
    # a stop at the end is planned with the lowest bounds left on the way: as s advances these
    # only rise, so a stop found feasible stays feasible
    acc_rest = np.minimum.accumulate(acc_bound[::-1])[::-1]
    jerk_rest = np.minimum.accumulate(jerk_bound[::-1])[::-1]
    stopping = False
    planner, probe, trajectory = Ruckig(1), InputParameter(1), Trajectory(1)
    probe.target_position, probe.target_velocity, probe.target_acceleration = [length], [0.0], [0.0]
    probe.min_velocity = [0.0]
    for _ in range(max_samples):
        s, sd, sdd = inp.current_position[0], inp.current_velocity[0], inp.current_acceleration[0]
        here = min(int(np.searchsorted(grid, s)), last)
        acc, jerk = float(acc_bound[here]), float(jerk_bound[here])
        ramp = sd * (2.0 * acc + abs(sdd)) / jerk + 1e-6  # distance covered while the acceleration ramps
        ahead = min(int(np.searchsorted(grid, s + ramp)) + 2, len(grid))
        window = slice(max(0, here - 1), max(here + 1, ahead))
        limit = max(floor, float(np.min(envelope[window])))
        inp.max_acceleration = [float(np.min(acc_bound[window]))]
        inp.max_jerk = [float(np.min(jerk_bound[window]))]
        # once the end is within the ramp ahead, stop there rather than creep up to it
        stopping = stopping or _start_stop(inp, ahead >= len(grid))
        if not stopping:
            inp.max_velocity = [max(limit, sd) * 1.001 + 1e-9]
            inp.target_velocity = [limit]
            result = otg.update(inp, out)
            # keep the step only if the end can still be reached at rest from where it leads
            # (Finished here only means the target speed is reached)
            if result in (Result.Working, Result.Finished) and _can_stop(planner, probe, trajectory, out, inp,
                                                      float(acc_rest[here]), float(jerk_rest[here])):
                samples.append((out.new_position[0], out.new_velocity[0], out.new_acceleration[0],
                                out.new_jerk[0]))
                out.pass_to_input(inp)
                continue
            stopping = _start_stop(inp, True)
        # the profile here, not the lowest ahead (that is 0 at the end): above it Ruckig slows down first
        inp.max_velocity = [max(floor, float(envelope[here]))]
        inp.max_acceleration, inp.max_jerk = [float(acc_rest[here])], [float(jerk_rest[here])]
        result = otg.update(inp, out)
        if result not in (Result.Working, Result.Finished):
            raise RetimingError(f"{label}: Ruckig failed ({result})")
        samples.append((out.new_position[0], out.new_velocity[0], out.new_acceleration[0], out.new_jerk[0]))
        if result == Result.Finished:
            return np.array(samples)
        out.pass_to_input(inp)
    raise RetimingError(f"{label}: the time law did not reach the end within {max_samples} samples")


def _can_stop(planner: Ruckig, probe: InputParameter, trajectory: Trajectory, out: OutputParameter,
              inp: InputParameter, acc: float, jerk: float) -> bool:
    """Whether a forward-only, jerk-limited stop at the path's end exists from out's new state."""
    probe.current_position, probe.current_velocity = out.new_position, out.new_velocity
    probe.current_acceleration = out.new_acceleration
    probe.max_velocity = [max(out.new_velocity[0], inp.max_velocity[0])]
    probe.max_acceleration, probe.max_jerk = [acc], [jerk]
    try:
        return planner.calculate(probe, trajectory) == Result.Working
    except RuckigError:
        return False


def _start_stop(inp: InputParameter, now: bool) -> bool:
    """Switch the generator to its position interface, heading for the end at rest."""
    if now:
        inp.control_interface = ControlInterface.Position
        inp.target_velocity = [0.0]
    return now
