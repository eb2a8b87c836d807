"""Round the corners of a motion path, keeping its vertical approach and retreat lines exact.

The free stretch (blend zones above the lines and the transit) is resampled evenly, averaged
with a constant window (repeated box filter, close to a Gaussian), and blended back into the
original with a weight that rises smoothly (C2) from 0 at both ends: the joins with the protected
lines stay smooth and the ends do not move. Averaging keeps points in the level-tool sub-space
(it is affine). The result is re-checked for collisions by the caller.
"""

from __future__ import annotations

import math

import numpy as np


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points evenly spaced (6-D chord length) along the polyline, ends kept."""
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    if lengths[-1] <= 0.0:
        return points[:1].copy()
    count = max(2, math.ceil(lengths[-1] / spacing) + 1)
    targets = np.linspace(0.0, lengths[-1], count)
    return np.column_stack([np.interp(targets, lengths, points[:, k]) for k in range(points.shape[1])])


def _box_filter(x: np.ndarray, half: int) -> np.ndarray:
    cumulative = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    out = x.copy()
    out[half:len(x) - half] = (cumulative[2 * half + 1:] - cumulative[:len(x) - 2 * half]) / (2 * half + 1)
    return out


def smootherstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def smooth_free_stretch(points: np.ndarray, half_width: int, ramp_start: int = 0, ramp_end: int = 0,
                        passes: int = 3) -> np.ndarray:
    """ramp_start, ramp_end: points over which the smoothing fades in from each end (at least 2)."""
    n = len(points)
    half = min(half_width, (n - 1) // (2 * passes + 1))
    if n < 5 or half < 1:
        return points.copy()
    pad = passes * half + 1
    # odd reflection about each end keeps a straight end straight under the filter
    left = 2.0 * points[0] - points[1:pad + 1][::-1]
    right = 2.0 * points[-1] - points[-pad - 1:-1][::-1]
    extended = np.vstack([left, points, right])
    for _ in range(passes):
        extended = _box_filter(extended, half)
    averaged = extended[pad:pad + n]
    index = np.arange(n)
    weight = np.minimum(smootherstep(index / max(2, ramp_start)), smootherstep((n - 1 - index) / max(2, ramp_end)))
    return points + weight[:, None] * (averaged - points)
