"""Small measurements on simulated or estimated signals, and a record classified as one
detector window."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .windows import DetectorSettings, dominant_period, severity_of, stick_speed

__all__ = ["crossing_period", "swing_index", "classify_bit_speed"]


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


def classify_bit_speed(t: np.ndarray, bit_speed: np.ndarray, surface_speed: np.ndarray | None = None, *,
                       settings: DetectorSettings | None = None) -> dict[str, Any]:
    """Classify a bit-speed record as one detector window.

    Parameters
    ----------
    t : ndarray
        Time [s].
    bit_speed : ndarray
        Bit speed [rad/s].
    surface_speed : ndarray, optional
        Top-drive speed [rad/s], for the ratio of the bit's peak to the mean surface speed.
    settings : DetectorSettings, optional
        Thresholds and stick speed (default the detector's).

    Returns
    -------
    dict
        ``severity``, ``ssi`` [-] (infinite when the mean bit speed is not positive),
        ``period_s`` [s] (None for ``none`` or no clear oscillation), ``stick_fraction``
        [-], ``bit_speed_min``, ``bit_speed_mean``, ``bit_speed_max`` [rad/s] and
        ``max_surface_ratio`` [-] (None without a positive surface speed).
    """
    settings = settings or DetectorSettings()
    x = np.asarray(bit_speed, dtype=float)
    lo, mean, hi = float(x.min()), float(x.mean()), float(x.max())
    ssi = (hi - lo) / (2.0 * mean) if mean > 0 else math.inf
    severity = severity_of(ssi, settings.thresholds)
    surface = float(np.mean(surface_speed)) if surface_speed is not None else math.nan
    return {
        "severity": severity,
        "ssi": ssi,
        "period_s": dominant_period(np.asarray(t, dtype=float), x) if severity != "none" else None,
        "stick_fraction": float(np.mean(x < stick_speed(settings, surface if surface > 0 else mean))),
        "bit_speed_min": lo,
        "bit_speed_mean": mean,
        "bit_speed_max": hi,
        "max_surface_ratio": hi / surface if surface > 0 else None,
    }
