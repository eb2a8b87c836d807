"""Derivatives of sampled signals by finite differences, so stored derivatives cannot hide anything.

All are centred on the sample clock: velocity (x[k+1]-x[k-1])/2h, acceleration
(x[k+1]-2x[k]+x[k-1])/h^2, jerk (x[k+2]-3x[k+1]+3x[k]-x[k-1])/h^3 (at k+1/2). The signal is held
at rest before the first and after the last sample, as a robot standing still is.
"""

from __future__ import annotations

import numpy as np


def _padded(x: np.ndarray, pad: int) -> np.ndarray:
    return np.concatenate([np.repeat(x[:1], pad, axis=0), x, np.repeat(x[-1:], pad, axis=0)])


def fd_velocity(x: np.ndarray, h: float) -> np.ndarray:
    p = _padded(x, 1)
    return (p[2:] - p[:-2]) / (2.0 * h)


def fd_acceleration(x: np.ndarray, h: float) -> np.ndarray:
    p = _padded(x, 1)
    return (p[2:] - 2.0 * p[1:-1] + p[:-2]) / (h * h)


def fd_jerk(x: np.ndarray, h: float) -> np.ndarray:
    """Jerk between samples k and k+1 (N-1 values, plus the two rest-padded ends: N+1 values)."""
    p = _padded(x, 2)
    return (p[3:] - 3.0 * p[2:-1] + 3.0 * p[1:-2] - p[:-3]) / h**3
