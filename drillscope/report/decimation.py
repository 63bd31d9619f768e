"""Decimation for plotting: long series reduced to a min/max envelope per pixel column
(:func:`envelope`), so a day at 100 Hz renders in about a second with every peak and gap
still visible.
"""

from __future__ import annotations

import numpy as np

# --------------------------------------------------------------------------- decimation


def _extremes(t: np.ndarray, y: np.ndarray, columns: int,
              span: tuple[float, float] | None) -> tuple[np.ndarray, ...]:
    """Per pixel column of ``span``: centre, minimum, maximum and whether a sample in it is
    missing; or, for a short series (at most three samples per column), the samples in
    ``span`` with ``None`` for the flags."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size == 0:
        return t, y, y, None
    lo, hi = span if span is not None else (float(t[0]), float(t[-1]))
    if span is not None:
        a, b = np.searchsorted(t, lo, side="left"), np.searchsorted(t, hi, side="right")
        t, y = t[a:b], y[a:b]
    columns = max(1, int(columns))
    if t.size <= 3 * columns or not hi > lo:
        return t, y, y, None
    edges = np.linspace(lo, hi, columns + 1)
    start = np.searchsorted(t, edges[:-1], side="left")
    filled = np.diff(np.append(start, t.size)) > 0
    first = start[filled]  # increasing: each reduceat segment is exactly one column's samples
    vmin = np.full(columns, np.nan)
    vmax = np.full(columns, np.nan)
    broken = np.ones(columns, dtype=bool)  # an empty column breaks the line too
    vmin[filled] = np.fmin.reduceat(y, first)  # fmin/fmax skip NaN; an all-NaN column stays NaN
    vmax[filled] = np.fmax.reduceat(y, first)
    broken[filled] = np.logical_or.reduceat(np.isnan(y), first)
    return 0.5 * (edges[:-1] + edges[1:]), vmin, vmax, broken


def envelope(t: np.ndarray, y: np.ndarray, columns: int,
             span: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A line that looks like ``y(t)`` drawn ``columns`` pixels wide, from a few points.

    Each pixel column of ``span`` keeps the minimum and the maximum of its samples (missing
    samples left out), so every peak and trough stays visible. A column without a finite
    sample is NaN, and a column that holds a missing sample ends its line, so gaps wider
    than a pixel stay gaps. Short series (at most three samples per column) come back as
    they are. Vectorised: 8.64 million samples take about 0.1 s.

    Parameters
    ----------
    t : ndarray
        Sample times, increasing [any unit].
    y : ndarray
        Values (NaN where missing).
    columns : int
        Pixel columns of the plot.
    span : (float, float), optional
        The plotted time range, in the unit of ``t`` (default: ``t[0]`` to ``t[-1]``).

    Returns
    -------
    x, v : ndarray
        Points to draw as one line: per column its centre three times, with the minimum,
        the maximum, and the maximum again (NaN where the column breaks the line).
    """
    x, vmin, vmax, broken = _extremes(t, y, columns, span)
    if broken is None:
        return x, vmin
    return np.repeat(x, 3), np.column_stack([vmin, vmax, np.where(broken, np.nan, vmax)]).ravel()


def _band(t: np.ndarray, lower: np.ndarray, upper: np.ndarray, columns: int,
          span: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A band to fill: per pixel column the lowest ``lower`` and the highest ``upper``."""
    x, lo, _, _ = _extremes(t, lower, columns, span)
    _, _, up, _ = _extremes(t, upper, columns, span)  # a short series comes back as it is, twice
    return x, lo, up
