"""Round the corners of a motion path, keeping its vertical approach and retreat lines exact.

The free stretch (blend zones above the lines and the transit) is resampled evenly and averaged
over a window that shrinks to nothing at the protected lines; averaging keeps points in the
level-tool sub-space (it is affine). The result is re-checked for collisions by the caller.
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


def smooth_free_stretch(points: np.ndarray, half_width: int, passes: int = 2) -> np.ndarray:
    """Moving average whose half-window at index i is min(half_width, i, n-1-i): ends stay fixed."""
    out = points.copy()
    n = len(points)
    if n < 3 or half_width < 1:
        return out
    for _ in range(passes):
        source = out.copy()
        cumulative = np.vstack([np.zeros((1, points.shape[1])), np.cumsum(source, axis=0)])
        for i in range(1, n - 1):
            k = min(half_width, i, n - 1 - i)
            out[i] = (cumulative[i + k + 1] - cumulative[i - k]) / (2 * k + 1)
    return out
