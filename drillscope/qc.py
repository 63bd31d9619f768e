"""Quality control at ingest: pure functions on a time axis and channel arrays.

Every repair is counted by the caller into the log's warnings; nothing is dropped silently.
Gaps are kept as gaps (never interpolated across), spikes and dead channels are flagged, not
changed.
"""

from __future__ import annotations

import numpy as np

from .errors import FormatError

__all__ = ["NULL_SENTINELS", "POLICIES", "clean_time", "find_gaps", "count_spikes", "dead_channel",
           "rotating_segments", "step_stats"]

#: Values that mean "no data" in field exports (LAS convention and common variants).
NULL_SENTINELS = (-999.25, -9999.0, -999.0, -99999.0)
#: ``strict``: a backward time step or a non-numeric cell is an error. ``lenient``: such rows
#: and cells are dropped or set missing, and counted.
POLICIES = ("strict", "lenient")
#: A time step longer than this many median steps is a gap.
GAP_FACTOR = 3.0
#: Speed above which the string counts as rotating [rad/s] (about 5 rpm).
ROTATING_SPEED = 0.5
#: Shortest rotating segment reported [s].
MIN_SEGMENT = 10.0


def clean_time(t: np.ndarray, policy: str, where: str, line_of: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Rows to keep so that time is finite and strictly increasing.

    Parameters
    ----------
    t : ndarray
        Time [s] as read.
    policy : str
        ``strict`` or ``lenient`` (:data:`POLICIES`).
    where : str
        File name for messages.
    line_of : ndarray of int
        File line number of each row (for messages).

    Returns
    -------
    keep : ndarray of bool
    warnings : list of str
    """
    warnings: list[str] = []
    keep = np.isfinite(t)
    if (~keep).any():
        warnings.append(f"time: {(~keep).sum()} rows without a time stamp dropped")
    idx = np.flatnonzero(keep)
    if idx.size:
        running = np.maximum.accumulate(t[idx])
        previous = np.concatenate([[-np.inf], running[:-1]])
        dup = t[idx] == previous
        back = t[idx] < previous
        if back.any():
            first = idx[np.argmax(back)]
            if policy == "strict":
                raise FormatError(
                    f"{where}: line {line_of[first]}: time goes back ({t[first]:g} s after {previous[np.argmax(back)]:g} s); "
                    "sort the file by time, or read it with policy lenient to drop such rows."
                )
            warnings.append(f"time: {back.sum()} rows with a backward time step dropped (first at line {line_of[first]})")
        if dup.any():
            warnings.append(f"time: {dup.sum()} rows with a repeated time stamp dropped (first kept)")
        keep[idx[dup | back]] = False
    return keep, warnings


def step_stats(t: np.ndarray) -> dict[str, float]:
    """Median, minimum and maximum time step [s] and the sample rate [Hz]."""
    if t.size < 2:
        return {"median_step_s": float("nan"), "min_step_s": float("nan"), "max_step_s": float("nan"),
                "sample_rate_hz": float("nan"), "jitter_s": float("nan")}
    dt = np.diff(t)
    median = float(np.median(dt))
    normal = dt[dt <= GAP_FACTOR * median]
    return {
        "median_step_s": median,
        "min_step_s": float(dt.min()),
        "max_step_s": float(dt.max()),
        "sample_rate_hz": 1.0 / median if median > 0 else float("nan"),
        "jitter_s": float(np.std(normal - median)) if normal.size else 0.0,
    }


def find_gaps(t: np.ndarray, factor: float = GAP_FACTOR) -> list[tuple[float, float]]:
    """Intervals ``(start, end)`` [s] where the step exceeds ``factor`` median steps."""
    if t.size < 3:
        return []
    dt = np.diff(t)
    big = np.flatnonzero(dt > factor * np.median(dt))
    return [(float(t[i]), float(t[i + 1])) for i in big]


def count_spikes(x: np.ndarray, threshold: float = 10.0) -> int:
    """Isolated outliers: samples farther from the median of themselves and their two
    neighbours than ``threshold`` noise deviations and 5 % of the channel's 1-99 % range.
    The noise deviation is estimated robustly from the first differences; steps and ramps,
    which a 3-sample median follows, are not spikes. Vectorised (no rolling window)."""
    finite = np.isfinite(x)
    if finite.sum() < 10:
        return 0
    a, b, c = x[:-2], x[1:-1], x[2:]
    med = np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
    values = x[finite]
    step = max(1, values.size // 200_000)  # the noise and range statistics from a subsample
    diffs = np.abs(values[1::step] - values[:-1:step])
    sigma = 1.4826 * float(np.median(diffs)) / np.sqrt(2.0)
    lo, hi = np.percentile(values[::step], [1, 99])
    limit = max(threshold * sigma, 0.05 * (hi - lo))
    if limit <= 0:
        return 0
    with np.errstate(invalid="ignore"):
        return int(np.count_nonzero(np.abs(b - med) > limit))


def dead_channel(x: np.ndarray) -> str | None:
    """Why a channel carries no information (all missing, or constant), or ``None``."""
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        return "all values missing"
    if finite.size > 1 and np.ptp(finite) == 0.0:
        return f"constant at {finite[0]:g}"
    return None


def rotating_segments(t: np.ndarray, speed: np.ndarray, threshold: float = ROTATING_SPEED,
                      min_duration: float = MIN_SEGMENT) -> list[tuple[float, float]]:
    """Intervals ``(start, end)`` [s] where the surface speed stays above ``threshold``.

    Missing speed samples end a segment. Segments shorter than ``min_duration`` are left out.
    """
    on = np.isfinite(speed) & (np.abs(speed) > threshold)
    if not on.any():
        return []
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends) if t[b] - t[a] >= min_duration]
