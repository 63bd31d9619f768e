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

from ..io.log import Log
from ..io.noise import Noise
from ..io.strided import stride_for

__all__ = ["sensor_noise", "noise_std", "noise_of_triples", "NOISE_PERIODS", "MAX_POINTS"]

#: Sample triples a noise level is measured on, at most.
MAX_POINTS = 1_000_000


def noise_std(x: np.ndarray, period: float | None = None) -> float:
    """White-noise standard deviation of ``x`` (units of ``x``); NaN-aware, 0 if too short.

    Long channels are measured on the triples around every ``s``-th sample
    (:func:`drillscope.io.strided.stride_for`, at most a million). With ``period`` (2π for an
    angle), second differences are taken modulo the period, so a wrapped angle channel
    gives the same answer as an unwrapped one.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size < 3:
        return 0.0
    mid = np.arange(1, x.size - 1, stride_for(x.size - 2, MAX_POINTS))
    return noise_of_triples(x[mid - 1], x[mid], x[mid + 1], period)


def noise_of_triples(before: np.ndarray, mid: np.ndarray, after: np.ndarray, period: float | None = None) -> float:
    """:func:`noise_std` from consecutive sample triples ``(x[k − 1], x[k], x[k + 1])``."""
    d2 = after - 2.0 * mid + before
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
    steps = np.abs(after - mid)
    steps = steps[np.isfinite(steps) & (steps > 0)]
    if period is not None:
        steps = steps[steps < period / 2]
    floor = float(steps.min()) / np.sqrt(12.0) if steps.size else 0.0
    return max(sigma, floor)


#: Channels whose noise the estimator uses, and the period of each (an angle wraps).
NOISE_PERIODS = {"surface_speed": None, "surface_torque": None, "surface_angle": 2 * np.pi}


def sensor_noise(log: Log) -> Noise:
    """Noise levels of the surface speed [rad/s], torque [N·m] and angle [rad] of ``log``
    (0 for a channel the log does not have)."""
    return Noise(*(noise_std(log[role], period) if role in log else 0.0 for role, period in NOISE_PERIODS.items()))
