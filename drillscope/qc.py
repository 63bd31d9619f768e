"""Quality control at ingest: pure functions on a time axis and channel arrays.

Every repair is counted by the caller into the log's warnings; nothing is dropped silently.
Gaps are kept as gaps (never interpolated across), spikes and dead channels are flagged, not
changed.
"""

from __future__ import annotations

import numpy as np

from ._numba import njit
from .errors import FormatError
from .log import Log

__all__ = ["NULL_SENTINELS", "POLICIES", "check_policy", "clean_time", "find_gaps", "count_spikes",
           "dead_channel", "rotating_segments", "step_stats", "convert_channel", "finish"]

#: Values that mean "no data" in field exports (LAS convention and common variants); four,
#: as :func:`convert_channel` compares them unrolled.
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


def check_policy(policy: str, where: str) -> None:
    """Raise for a policy name that is not one of :data:`POLICIES`."""
    if policy not in POLICIES:
        raise FormatError(f"{where}: unknown policy {policy!r}; use one of {', '.join(POLICIES)}.")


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
    keep, missing, repeated, backward, first = _time_order(np.ascontiguousarray(t, dtype=np.float64))
    if missing:
        warnings.append(f"time: {missing} rows without a time stamp dropped")
    if backward:
        if policy == "strict":
            before = np.nanmax(t[:first]) if first > 0 else float("nan")
            raise FormatError(
                f"{where}: line {line_of[first]}: time goes back ({t[first]:g} s after {before:g} s); "
                "sort the file by time, or read it with policy lenient to drop such rows."
            )
        warnings.append(f"time: {backward} rows with a backward time step dropped (first at line {line_of[first]})")
    if repeated:
        warnings.append(f"time: {repeated} rows with a repeated time stamp dropped (first kept)")
    return keep, warnings


def step_stats(t: np.ndarray) -> dict[str, float]:
    """Median, minimum and maximum time step [s] and the sample rate [Hz]."""
    if t.size < 2:
        return {"median_step_s": float("nan"), "min_step_s": float("nan"), "max_step_s": float("nan"),
                "sample_rate_hz": float("nan"), "jitter_s": float("nan")}
    dt = np.diff(t)
    median = _median_step(dt)
    normal = dt[dt <= GAP_FACTOR * median]
    return {
        "median_step_s": median,
        "min_step_s": float(dt.min()),
        "max_step_s": float(dt.max()),
        "sample_rate_hz": 1.0 / median if median > 0 else float("nan"),
        "jitter_s": float(np.std(normal - median)) if normal.size else 0.0,
    }


def _median_step(dt: np.ndarray) -> float:
    """Median time step, from a subsample of long logs (a median needs no more)."""
    step = max(1, dt.size // 200_000)
    return float(np.median(dt[::step]))


def find_gaps(t: np.ndarray, factor: float = GAP_FACTOR) -> list[tuple[float, float]]:
    """Intervals ``(start, end)`` [s] where the step exceeds ``factor`` median steps."""
    if t.size < 3:
        return []
    dt = np.diff(t)
    big = np.flatnonzero(dt > factor * _median_step(dt))
    return [(float(t[i]), float(t[i + 1])) for i in big]


def count_spikes(x: np.ndarray, threshold: float = 10.0) -> int:
    """Isolated outliers: samples farther from the median of themselves and their two
    neighbours than ``threshold`` noise deviations and 5 % of the channel's 1-99 % range.
    The noise deviation is estimated robustly from the first differences; steps and ramps,
    which a 3-sample median follows, are not spikes. One compiled pass over the samples."""
    finite = np.isfinite(x)
    if finite.sum() < 10:
        return 0
    values = x[finite]
    step = max(1, values.size // 200_000)  # the noise and range statistics from a subsample
    diffs = np.abs(values[1::step] - values[:-1:step])
    sigma = 1.4826 * float(np.median(diffs)) / np.sqrt(2.0)
    lo, hi = np.percentile(values[::step], [1, 99])
    limit = max(threshold * sigma, 0.05 * (hi - lo))
    if limit <= 0:
        return 0
    return int(_count_med3_outliers(x, limit))


@njit
def _count_med3_outliers(x, limit):  # type: ignore[no-untyped-def]
    count = 0
    for i in range(1, x.size - 1):
        a, b, c = x[i - 1], x[i], x[i + 1]
        med = max(min(a, b), min(max(a, b), c))
        if abs(b - med) > limit:  # False for NaN
            count += 1
    return count


@njit
def convert_channel(raw, sentinels, keep, factor):  # type: ignore[no-untyped-def]
    """Kept samples in SI, with the sentinels set missing.

    Returns the values, the count of empty (NaN) cells and the count of each of the four
    sentinels, all over the kept rows.
    """
    s0, s1, s2, s3 = sentinels[0], sentinels[1], sentinels[2], sentinels[3]
    out = np.empty(raw.size)
    hits = np.zeros(4, np.int64)
    empty = 0
    k = 0
    for i in range(raw.size):
        if keep[i]:
            v = raw[i]
            if v != v:
                empty += 1
            elif v == s0 or v == s1 or v == s2 or v == s3:
                hits[0 if v == s0 else 1 if v == s1 else 2 if v == s2 else 3] += 1
                v = np.nan
            out[k] = v * factor
            k += 1
    return out[:k], empty, hits


@njit
def _time_order(t):  # type: ignore[no-untyped-def]
    """Keep mask (finite, strictly increasing), counts of missing, repeated and backward
    stamps, and the index of the first backward one (-1 if none)."""
    keep = np.zeros(t.size, np.bool_)
    last = -np.inf
    missing = repeated = backward = 0
    first_back = -1
    for i in range(t.size):
        v = t[i]
        if not np.isfinite(v):
            missing += 1
        elif v > last:
            keep[i] = True
            last = v
        elif v == last:
            repeated += 1
        else:
            backward += 1
            if first_back < 0:
                first_back = i
    return keep, missing, repeated, backward, first_back


def dead_channel(x: np.ndarray) -> str | None:
    """Why a channel carries no information (all missing, or constant), or ``None``."""
    finite = np.isfinite(x)
    if not finite.any():
        return "all values missing"
    lo, hi = np.nanmin(x), np.nanmax(x)
    if lo == hi and np.count_nonzero(finite) > 1:
        return f"constant at {lo:g}"
    return None


def rotating_segments(t: np.ndarray, speed: np.ndarray, threshold: float = ROTATING_SPEED,
                      min_duration: float = MIN_SEGMENT) -> list[tuple[float, float]]:
    """Intervals ``(start, end)`` [s] where the surface speed stays above ``threshold``.

    A missing speed sample keeps the state of the sample before it (a null is not a stop);
    segments shorter than ``min_duration`` are left out.
    """
    finite = np.isfinite(speed)
    if not finite.any():
        return []
    on = np.abs(np.where(finite, speed, 0.0)) > threshold
    if not finite.all():  # carry the last known state across missing samples
        idx = np.where(finite, np.arange(speed.size), 0)
        np.maximum.accumulate(idx, out=idx)
        on = on[idx] & finite[idx]
    if not on.any():
        return []
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends) if t[b] - t[a] >= min_duration]


def finish(log: Log) -> Log:
    """What every reader reports about the log it built, added to it in place: the gaps,
    the rotating segments, and warnings for gaps and for dead or spiky sensor channels
    (ground-truth channels are not checked). Returns the same log."""
    for role, ch in log.channels.items():
        if role.startswith("truth_"):
            continue
        reason = dead_channel(ch.values)
        if reason:
            log.warnings.append(f"{role}: dead channel ({reason})")
        elif spikes := count_spikes(ch.values):
            log.warnings.append(f"{role}: {spikes} spikes flagged (kept)")
    log.gaps = find_gaps(log.time)
    if log.gaps:
        log.warnings.append(f"time: {len(log.gaps)} gaps longer than {GAP_FACTOR:g} median steps, "
                            f"{sum(b - a for a, b in log.gaps):g} s in all (kept as gaps)")
    if "surface_speed" in log:
        log.rotating = rotating_segments(log.time, log["surface_speed"])
    return log
