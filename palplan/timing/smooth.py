"""Ruckig: a jerk-limited time law s(t) that stays under the TOPP-RA speed envelope.

The path parameter is driven by Ruckig's online trajectory generator on the 4 ms clock, towards
the path's end at rest. At each cycle its speed limit is the lowest envelope speed within the
distance it needs to brake, so it slows down ahead of every tight spot, with acceleration and
jerk bounded all the way. The clock is the export's: every state it yields is a sample.
"""

from __future__ import annotations

import numpy as np
from ruckig import InputParameter, OutputParameter, Result, Ruckig

from palplan.errors import RetimingError


def follow_envelope(grid: np.ndarray, envelope: np.ndarray, max_acceleration: float, max_jerk: float,
                    period: float, label: str, max_samples: int = 200_000) -> np.ndarray:
    """(K, 4) samples [s, sdot, sddot, sdddot] from rest at s = 0 to rest at the path's end."""
    length = float(grid[-1])
    floor = max(1e-3, 0.02 * float(np.max(envelope)))
    otg = Ruckig(1, period)
    inp, out = InputParameter(1), OutputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [length], [0.0], [0.0]
    inp.max_acceleration, inp.max_jerk = [max_acceleration], [max_jerk]
    inp.min_velocity = [0.0]  # the path is never run backwards
    samples = [(0.0, 0.0, 0.0, 0.0)]
    for _ in range(max_samples):
        s, sd, sdd = inp.current_position[0], inp.current_velocity[0], inp.current_acceleration[0]
        brake = sd * sd / (2.0 * max_acceleration) + 2.0 * sd * max_acceleration / max_jerk \
            + abs(sdd) * sd / max_acceleration + 1e-6
        lo, hi = np.searchsorted(grid, [s, s + brake])
        lo = min(int(lo), len(grid) - 1)
        window = envelope[max(0, lo - 1):max(lo + 1, min(len(grid), int(hi) + 2))]
        inp.max_velocity = [max(floor, float(np.min(window)))]
        result = otg.update(inp, out)
        if result not in (Result.Working, Result.Finished):
            raise RetimingError(f"{label}: Ruckig failed ({result})")
        samples.append((out.new_position[0], out.new_velocity[0], out.new_acceleration[0], out.new_jerk[0]))
        if result == Result.Finished:
            return np.array(samples)
        out.pass_to_input(inp)
    raise RetimingError(f"{label}: the time law did not reach the end within {max_samples} samples")
