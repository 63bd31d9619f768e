"""Sensor-noise levels measured on the log itself.

White noise of standard deviation ``σ`` on a smooth signal gives second differences
``x[k+1] − 2 x[k] + x[k−1]`` of variance ``6 σ²``, while the signal itself contributes only
``ẍ h²``. drillscope takes the robust spread (1.4826 × median absolute deviation) of the
second differences over ``√6``; for a quantised channel that mostly holds its value (most
second differences exactly zero), not less than its resolution (its smallest step over
``√12``). At 100 Hz the surface signals of a stick-slip cycle add
well under 1 % to it; at 1 Hz their curvature inflates the estimate (by about a factor two
for torque in the ``pi`` case), so give the levels explicitly when they are known.
"""

from __future__ import annotations

import numpy as np

from .log import Log
from .scenario import Noise

__all__ = ["sensor_noise", "noise_std"]

_MAX_POINTS = 1_000_000


def noise_std(x: np.ndarray, period: float | None = None) -> float:
    """White-noise standard deviation of ``x`` (units of ``x``); NaN-aware, 0 if too short.

    With ``period`` (2π for an angle), second differences are taken modulo the period, so
    a wrapped angle channel gives the same answer as an unwrapped one.
    """
    x = np.asarray(x, dtype=np.float64)
    mid = np.arange(1, x.size - 1, max(1, (x.size - 2) // _MAX_POINTS))
    d2 = x[mid + 1] - 2.0 * x[mid] + x[mid - 1]
    if period is not None:
        d2 = np.mod(d2 + period / 2, period) - period / 2
    d2 = d2[np.isfinite(d2)]
    if d2.size < 10:
        return 0.0
    sigma = float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))
    if np.mean(d2 == 0.0) < 0.5:
        return sigma
    # a quantised channel that mostly holds its value has no spread at all: it is then
    # only known to its resolution, the smallest step it takes (uniform error, q/√12)
    steps = np.abs(x[mid + 1] - x[mid])
    steps = steps[np.isfinite(steps) & (steps > 0)]
    if period is not None:
        steps = steps[steps < period / 2]
    floor = float(steps.min()) / np.sqrt(12.0) if steps.size else 0.0
    return max(sigma, floor)


def sensor_noise(log: Log) -> Noise:
    """Noise levels of the surface speed [rad/s], torque [N·m] and angle [rad] of ``log``
    (0 for a channel the log does not have)."""
    periods = {"surface_speed": None, "surface_torque": None, "surface_angle": 2 * np.pi}
    return Noise(*(noise_std(log[role], period) if role in log else 0.0 for role, period in periods.items()))
