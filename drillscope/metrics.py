"""Small measurements on simulated or estimated signals."""

from __future__ import annotations

import numpy as np

__all__ = ["crossing_period", "swing_index"]


def crossing_period(t: np.ndarray, x: np.ndarray, hysteresis: float = 0.1) -> float:
    """Mean period [s] between upward crossings of the mid-level of ``x``.

    A crossing counts only after ``x`` fell below ``mid - hysteresis·range/2`` since the
    previous one, so noise near the level does not add crossings. Returns ``nan`` with
    fewer than two crossings.

    Parameters
    ----------
    t : ndarray
        Time [s].
    x : ndarray
        Signal (any unit).
    hysteresis : float
        Fraction of the half-range below the mid-level to re-arm [-].
    """
    x = np.asarray(x, dtype=float)
    lo, hi = float(np.min(x)), float(np.max(x))
    if not hi > lo:
        return float("nan")
    mid = 0.5 * (lo + hi)
    low = mid - hysteresis * 0.5 * (hi - lo)
    crossings = []
    armed = x[0] < low
    for i in range(1, x.size):
        if armed and x[i - 1] < mid <= x[i]:
            # linear interpolation of the crossing instant
            frac = (mid - x[i - 1]) / (x[i] - x[i - 1])
            crossings.append(t[i - 1] + frac * (t[i] - t[i - 1]))
            armed = False
        elif x[i] < low:
            armed = True
    if len(crossings) < 2:
        return float("nan")
    return float(np.mean(np.diff(crossings)))


def swing_index(x: np.ndarray) -> float:
    """Stick-slip severity index ``(max - min) / (2·mean)`` of a speed signal [-]."""
    x = np.asarray(x, dtype=float)
    return float((x.max() - x.min()) / (2.0 * x.mean()))
