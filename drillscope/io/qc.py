"""Quality control at ingest: pure functions on a time axis and channel arrays.

Every repair is counted by the caller into the log's warnings; nothing is dropped silently.
Gaps are kept as gaps (never interpolated across), spikes and dead channels are flagged, not
changed, except samples beyond what any rig's sensor reads (:data:`PHYSICAL_LIMITS`), which
are set missing and counted.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._numba import kernel_input, njit
from ..errors import FormatError
from . import plausibility
from .log import DEPTH_ROLES, MAX_WELL_DEPTH, ROLES, Log
from .strided import STEP_POINTS, median_step, stride_for

__all__ = ["KERNELS", "long_steps", "NULL_SENTINELS", "null_sentinels", "POLICIES", "check_policy", "clean_time",
           "TimeOrder", "find_gaps", "count_spikes",
           "dead_channel", "dead_reason", "finite_range", "count_outliers", "rotating_segments", "Rotating",
           "channel_warnings", "step_stats", "convert_channel", "finish", "spike_limit", "mask_non_finite",
           "non_finite_warning", "MAX_SPAN_RATIO", "span_check", "PHYSICAL_LIMITS", "SPIKE_SHARE", "beyond_limit",
           "beyond_mask", "spikes_beyond",
           "beyond_warning", "check_span", "stamps_ns", "STAMP_RANGE"]

#: Values that mean "no data" in field exports (LAS convention and common variants); four,
#: as :func:`convert_channel` compares them unrolled.
NULL_SENTINELS = (-999.25, -9999.0, -999.0, -99999.0)


def null_sentinels(null: float | None) -> np.ndarray:
    """The values that mean "no data" in a log whose own null value is ``null``: it first
    (if finite), then :data:`NULL_SENTINELS`, four in all (as :func:`convert_channel`
    compares them)."""
    found = [null] if null is not None and np.isfinite(null) else []
    found += [s for s in NULL_SENTINELS if s not in found]
    return np.asarray(found[:4], dtype=np.float64)


#: ``strict``: a backward time step or a non-numeric cell is an error. ``lenient``: such rows
#: and cells are dropped or set missing, and counted.
POLICIES = ("strict", "lenient")
#: A time step longer than this many median steps is a gap.
GAP_FACTOR = 3.0
#: A time log may span at most this many times its sampled time (its samples times its
#: median step): its gaps take at most 95 % of its span. A jump past that (one stamp in the
#: year 2200 after an hour of data) is a wrong stamp, refused before any work is sized by
#: the span (docs/reliability.md).
MAX_SPAN_RATIO = 20.0
#: The date-times a reader holds (nanoseconds since 1970 in int64): from
#: 1677-09-21T00:12:44Z to 2262-04-11T23:47:16Z; a stamp outside is refused (strict) or
#: set missing and counted (lenient).
STAMP_RANGE = ("1677-09-21T00:12:44Z", "2262-04-11T23:47:16Z")
#: Speed above which the string counts as rotating [rad/s] (about 5 rpm).
ROTATING_SPEED = 0.5
#: Shortest rotating segment reported [s].
MIN_SEGMENT = 10.0
#: A spike is farther than this many noise deviations from its 3-sample median.
SPIKE_THRESHOLD = 10.0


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
    line_of : sequence of int
        File line number of each row (for messages): an array, or a ``range`` when the
        rows are consecutive lines (nothing is computed until a message needs it).

    Returns
    -------
    keep : ndarray of bool
    warnings : list of str
    """
    order = TimeOrder(policy, where)
    keep = order.add(t, line_of)
    return keep, order.warnings()


class TimeOrder:
    """:func:`clean_time` over a time column read in consecutive pieces: the last kept time
    is carried from one piece to the next, and the counts add up.

    Parameters
    ----------
    policy : str
        ``strict`` (a backward step is an error) or ``lenient`` (dropped and counted).
    where : str
        File name for messages.
    """

    def __init__(self, policy: str, where: str) -> None:
        self.policy, self.where = policy, where
        self.last = -np.inf
        self.missing = self.repeated = self.backward = 0
        self.first_line: int | None = None

    def add(self, t: np.ndarray, line_of: "np.ndarray | range") -> np.ndarray:
        """The rows of this piece to keep; ``line_of`` gives each row's file line."""
        t = np.ascontiguousarray(t, dtype=np.float64)
        keep, missing, repeated, backward, first = _time_order(t, self.last)
        if backward and self.policy == "strict":
            before = max(self.last, np.nanmax(t[:first]) if first > 0 else -np.inf)
            raise FormatError(
                f"{self.where}: line {line_of[first]}: time goes back ({t[first]:g} s after {before:g} s); "
                "sort the file by time, or read it with policy lenient to drop such rows."
            )
        if backward and self.first_line is None:
            self.first_line = int(line_of[first])
        self.missing += missing
        self.repeated += repeated
        self.backward += backward
        kept = np.flatnonzero(keep)
        if kept.size:
            self.last = float(t[kept[-1]])
        return keep

    def refuse_backward(self, policy: str, row: str = "data row", what: str = "time") -> None:
        """Under the ``strict`` ``policy``, refuse an index that went back (the readers that
        count it with a ``lenient`` order and name the row as their format calls it)."""
        if self.backward and policy == "strict":
            raise FormatError(f"{self.where}: {row} {int(self.first_line or 0)}: {what} goes back; sort the log by its "
                              "index, or read it with policy lenient to drop such rows.")

    def warnings(self) -> list[str]:
        """The repairs, as sentences for the log's warnings."""
        warnings = []
        if self.missing:
            warnings.append(f"time: {counted(self.missing, 'row')} without a time stamp dropped")
        if self.backward:
            warnings.append(f"time: {counted(self.backward, 'row')} with a backward time step dropped (first at line "
                            f"{self.first_line})")
        if self.repeated:
            warnings.append(f"time: {counted(self.repeated, 'row')} with a repeated time stamp dropped (first kept)")
        return warnings


def number_cells(text: Any, null_words: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Text cells as float64, and which of them are not numbers.

    Parameters
    ----------
    text : pandas.Series of str
        The cells, stripped, with ``.`` as the decimal mark; missing cells are NA.
    null_words : tuple of str
        Lower-case words that mean "missing" in this format (not counted as bad).

    Returns
    -------
    values : numpy.ndarray
        The numbers, NaN where a cell is missing, empty or not a number.
    bad : numpy.ndarray of bool
        Cells that hold text that is not a number (for the reader to refuse or count).
    """
    import pandas as pd

    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    filled = text.fillna("")
    bad = np.isnan(values) & text.notna().to_numpy() & (filled != "").to_numpy()
    if null_words:
        bad &= ~filled.str.lower().isin(list(null_words)).to_numpy()
    return values, bad


def non_numeric_warning(label: str, bad: np.ndarray, first_at: str) -> str:
    """The lenient policy's warning for cells set missing because they are not numbers."""
    return f"{label}: {counted(int(bad.sum()), 'non-numeric cell')} set missing (first at {first_at})"


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and the noun, singular for one: ``counted(1, "row")`` is "1 row"."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def step_stats(t: np.ndarray) -> dict[str, float]:
    """Median, minimum and maximum time step [s] and the sample rate [Hz]."""
    if t.size < 2:
        return {"median_step_s": float("nan"), "min_step_s": float("nan"), "max_step_s": float("nan"),
                "sample_rate_hz": float("nan"), "jitter_s": float("nan")}
    dt = np.diff(t)
    median = median_step(t)
    normal = dt[dt <= GAP_FACTOR * median]
    return {
        "median_step_s": median,
        "min_step_s": float(dt.min()),
        "max_step_s": float(dt.max()),
        "sample_rate_hz": 1.0 / median if median > 0 else float("nan"),
        "jitter_s": float(np.std(normal - median)) if normal.size else 0.0,
    }


def _duration(seconds: float) -> str:
    """A duration in words: seconds, hours, days or years."""
    for unit, size in (("years", 365.25 * 86400), ("days", 86400.0), ("h", 3600.0)):
        if abs(seconds) >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.4g} s"


def check_span(t: np.ndarray, where: str) -> None:
    """Refuse a time axis whose span is more than :data:`MAX_SPAN_RATIO` times its sampled
    time, in one sentence naming the longest jump (O(n), nothing sized by the span).

    Parameters
    ----------
    t : ndarray
        Time [s], finite and increasing.
    where : str
        The file, for the message.

    Raises
    ------
    FormatError
        When the span is out of proportion with the samples.
    """
    if t.size < 3:
        return

    def longest() -> tuple[int, float, float]:
        k = int(np.argmax(np.diff(t)))
        return k, float(t[k + 1] - t[k]), float(t[k] - t[0])

    span_check(t.size, float(t[-1] - t[0]), median_step(t), longest, where)


def span_check(n: int, span: float, step: float, longest: Any, where: str) -> None:
    """:func:`check_span` of a time axis known by its figures (a log read in chunks): ``n``
    samples spanning ``span`` [s] at a median ``step`` [s]; ``longest()`` gives the longest
    jump's sample index (0-based, the sample before it), length [s] and time from the start
    [s], asked only when the span is refused."""
    if n < 3 or not (step > 0 and np.isfinite(span)) or span <= MAX_SPAN_RATIO * n * step:
        return
    k, jump, into = longest()
    raise FormatError(f"{where}: the time jumps {_duration(jump)} after sample {k + 1} ({_duration(into)} into "
                      f"the log), so {n} samples at a {step:.3g} s step claim a span of {_duration(span)}, "
                      f"more than {MAX_SPAN_RATIO:g} times their {_duration(n * step)} of data; fix the stamp, "
                      "or cut the log at the jump and read each part.")


def stamps_ns(parsed: Any, where: str, policy: str, row_of: Any = None) -> tuple[np.ndarray, int]:
    """Parsed date-times (a pandas datetime Series of any unit, NaT where unreadable) as
    int64 nanoseconds since 1970, NaT (the int64 minimum) where missing; a stamp outside
    :data:`STAMP_RANGE` (it would wrap silently in nanoseconds) is an error (strict) or set
    missing and counted (lenient).

    Parameters
    ----------
    parsed : pandas.Series
        Date-times, time-zone aware or not (read as UTC).
    where : str
        The file, for messages.
    policy : str
        ``strict`` or ``lenient``.
    row_of : callable, optional
        The row's name in messages from its position (default ``data row k + 1``).

    Returns
    -------
    ns : ndarray of int64
    out_of_range : int
        Stamps set missing for lying outside the range.
    """
    nat = np.iinfo(np.int64).min
    unit = getattr(parsed.dt, "unit", "ns")
    per = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "ns": 1}[unit]
    raw = parsed.dt.tz_convert(None) if getattr(parsed.dt, "tz", None) is not None else parsed
    raw = raw.to_numpy(dtype=f"datetime64[{unit}]").astype(np.int64)
    high = np.iinfo(np.int64).max // per
    valid = (raw != nat) & (raw > -high) & (raw < high)
    outside = (raw != nat) & ~valid
    if outside.any():
        k = int(np.argmax(outside))
        if policy == "strict":
            row = row_of(k) if row_of is not None else f"data row {k + 1}"
            raise FormatError(f"{where}: {row}: the time stamp {parsed.iloc[k]} is outside {STAMP_RANGE[0]} to "
                              f"{STAMP_RANGE[1]}, the date-times drillscope holds; fix the stamp, or read with policy "
                              "lenient to drop it.")
    ns = np.where(valid, np.where(valid, raw, 0) * per, nat)
    return ns, int(outside.sum())


def find_gaps(t: np.ndarray, factor: float = GAP_FACTOR) -> list[tuple[float, float]]:
    """Intervals ``(start, end)`` [s] where the step exceeds ``factor`` median steps."""
    if t.size < 3:
        return []
    return [(float(t[i]), float(t[i + 1])) for i in _long_steps(t, factor * median_step(t))]


@njit
def _long_steps(t, limit):  # type: ignore[no-untyped-def]
    """Indices ``i`` with ``t[i + 1] - t[i] > limit``, in one pass."""
    found = [0 for _ in range(0)]
    for i in range(t.size - 1):
        if t[i + 1] - t[i] > limit:
            found.append(i)
    return found


def count_spikes(x: np.ndarray, threshold: float = SPIKE_THRESHOLD) -> int:
    """Isolated outliers: samples farther from the median of themselves and their two
    neighbours than ``threshold`` noise deviations and 5 % of the channel's 1-99 % range.
    The noise deviation is estimated robustly from the first differences; steps and ramps,
    which a 3-sample median follows, are not spikes. One compiled pass over the samples."""
    return _count_spikes(x, _finite_range(x)[0], threshold)


def _count_spikes(x: np.ndarray, n_finite: int, threshold: float) -> int:
    """:func:`count_spikes` for a channel known to hold ``n_finite`` finite samples."""
    if n_finite < 10:
        return 0
    limit = spike_limit(x[:-1], x[1:], threshold)
    return int(_count_med3_outliers(x, limit)) if limit > 0 else 0


def spike_limit(first: np.ndarray, second: np.ndarray, threshold: float = SPIKE_THRESHOLD) -> float:
    """Spike limit of a channel from its consecutive sample pairs ``(x[i], x[i + 1])``,
    taken for ``i = 0, s, 2s, ...`` (:func:`drillscope.io.strided.stride_for` with
    :data:`drillscope.io.strided.STEP_POINTS`, over the ``N − 1`` pairs; the arrays may hold
    every pair or already the subsample): ``threshold`` robust noise deviations of the first
    differences, or 5 % of the 1-99 % range of ``x[i]``, whichever is larger (0: no limit)."""
    s = stride_for(first.size, STEP_POINTS)
    a, b = first[::s], second[::s]
    diffs = np.abs(b - a)
    diffs = diffs[np.isfinite(diffs)]
    a = a[np.isfinite(a)]
    if not diffs.size or not a.size:
        return 0.0
    sigma = 1.4826 * float(np.median(diffs)) / np.sqrt(2.0)
    lo, hi = np.percentile(a, [1, 99])
    return max(threshold * sigma, 0.05 * float(hi - lo))


@njit
def _count_med3_outliers(x, limit):  # type: ignore[no-untyped-def]
    count = 0
    for i in range(1, x.size - 1):
        a, b, c = x[i - 1], x[i], x[i + 1]
        med = max(min(a, b), min(max(a, b), c))
        if abs(b - med) > limit:  # False for NaN
            count += 1
    return count


def convert_channel(chunks: "list[np.ndarray]", sentinels: np.ndarray, keep: np.ndarray,
                    factor: float) -> tuple[np.ndarray, int, np.ndarray, tuple[int, float, float], int]:
    """Kept samples in SI, with the null sentinels and non-finite cells set missing, in one
    compiled pass.

    Parameters
    ----------
    chunks : sequence of ndarray
        The channel as read, in consecutive pieces (a column of a pyarrow table, or one array).
    sentinels : ndarray
        The four values that mean "no data" (:data:`NULL_SENTINELS`), compared before scaling.
    keep : ndarray of bool
        Rows to keep, over all the pieces.
    factor : float
        Scale to the SI unit.

    Returns
    -------
    values : ndarray
        The kept samples times ``factor``, NaN where the cell was empty or a sentinel.
    empty : int
        Count of empty (NaN) cells over the kept rows.
    hits : ndarray of int
        Count of each sentinel over the kept rows.
    finite_range : (int, float, float)
        Count of finite values and their NaN-ignoring minimum and maximum, as
        :func:`finish` takes them.
    non_finite : int
        Count of cells over the kept rows that were infinite, or became so when scaled
        (``inf``, ``-inf``, ``1e400``): bad cells, set missing.
    """
    out = np.empty(sum(c.size for c in chunks))
    tally = np.zeros(7, np.int64)  # empty cells, the four sentinels, finite values, non-finite cells
    bounds = np.array([np.inf, -np.inf])
    k = start = 0
    for chunk in chunks:
        k = _convert_into(kernel_input(chunk), sentinels, keep[start:start + chunk.size], factor, out, k, tally, bounds)
        start += chunk.size
    return out[:k], int(tally[0]), tally[1:5], (int(tally[5]), float(bounds[0]), float(bounds[1])), int(tally[6])


@njit
def _convert_into(raw, sentinels, keep, factor, out, k, tally, bounds):  # type: ignore[no-untyped-def]
    """Write the kept samples of ``raw`` (sentinels set missing, then scaled) to ``out``
    from index ``k`` on, and return the next index. Adds to ``tally`` the empty cells, the
    hits of each sentinel and the finite values, and widens ``bounds`` (minimum, maximum
    ignoring NaN) to the values written, as :func:`_finite_range` counts them; an infinite
    value (read, or after scaling) is written as NaN and counted as non-finite."""
    s0, s1, s2, s3 = sentinels[0], sentinels[1], sentinels[2], sentinels[3]
    empty = h0 = h1 = h2 = h3 = finite = infinite = 0
    lo, hi = bounds[0], bounds[1]
    for i in range(raw.size):
        if keep[i]:
            v = raw[i]
            if v != v:
                empty += 1
            elif v == s0 or v == s1 or v == s2 or v == s3:
                if v == s0:
                    h0 += 1
                elif v == s1:
                    h1 += 1
                elif v == s2:
                    h2 += 1
                else:
                    h3 += 1
                v = np.nan
            v = v * factor
            if v == v and not abs(v) < np.inf:
                infinite += 1
                v = np.nan
            out[k] = v
            k += 1
            if v == v:
                lo = min(lo, v)
                hi = max(hi, v)
                finite += 1
    tally[0] += empty
    tally[1] += h0
    tally[2] += h1
    tally[3] += h2
    tally[4] += h3
    tally[5] += finite
    tally[6] += infinite
    bounds[0], bounds[1] = lo, hi
    return k


@njit
def _time_order(t, last):  # type: ignore[no-untyped-def]
    """Keep mask (finite, strictly increasing after ``last``), counts of missing, repeated
    and backward stamps, and the index of the first backward one (-1 if none)."""
    keep = np.zeros(t.size, np.bool_)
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
    return _dead_reason(x, *_finite_range(x))


def _dead_reason(x: np.ndarray | None, n_finite: int, lo: float, hi: float) -> str | None:
    """:func:`dead_channel` from the channel's count of finite samples and its range
    (:func:`_finite_range`); without ``x`` (a channel read in pieces) the constant is ``lo``."""
    if n_finite == 0:
        return "all values missing"
    if lo == hi and n_finite > 1:
        return f"constant at {np.nanmin(x) if x is not None else lo + 0.0:g}"  # numpy's pick between 0.0 and -0.0
    return None


def dead_reason(n_finite: int, lo: float, hi: float) -> str | None:
    """Why a channel with ``n_finite`` finite values between ``lo`` and ``hi`` carries no
    information, or ``None`` (:func:`dead_channel` for a channel read in pieces)."""
    return _dead_reason(None, n_finite, lo, hi)


def finite_range(x: np.ndarray) -> tuple[int, float, float]:
    """Count of finite samples of ``x``, and its minimum and maximum ignoring NaN."""
    n, lo, hi = _finite_range(x)
    return int(n), float(lo), float(hi)


def count_outliers(x: np.ndarray, limit: float) -> int:
    """Samples ``x[1:-1]`` farther than ``limit`` from the median of themselves and their
    two neighbours (:func:`count_spikes` with its limit given)."""
    return int(_count_med3_outliers(x, limit)) if limit > 0 and x.size > 2 else 0


@njit
def _finite_range(x):  # type: ignore[no-untyped-def]
    """Count of finite samples, and the minimum and maximum ignoring NaN (infinities
    included, as ``np.nanmin`` and ``np.nanmax``), in one pass."""
    n_finite = 0
    lo, hi = np.inf, -np.inf
    for v in x:
        if v == v:
            lo = min(lo, v)
            hi = max(hi, v)
            if abs(v) < np.inf:
                n_finite += 1
    return n_finite, lo, hi


def rotating_segments(t: np.ndarray, speed: np.ndarray, threshold: float = ROTATING_SPEED,
                      min_duration: float = MIN_SEGMENT) -> list[tuple[float, float]]:
    """Intervals ``(start, end)`` [s] where the surface speed stays above ``threshold``.

    A missing speed sample keeps the state of the sample before it (a null is not a stop;
    missing samples before the first known one count as stopped); segments shorter than
    ``min_duration`` are left out.
    """
    runs = Rotating(threshold, min_duration)
    runs.add(t, speed)
    return runs.close()


class Rotating:
    """:func:`rotating_segments` over a log given in consecutive pieces."""

    def __init__(self, threshold: float = ROTATING_SPEED, min_duration: float = MIN_SEGMENT) -> None:
        self.threshold, self.min_duration = threshold, min_duration
        self.state = np.array([0.0, 0.0, 0.0])  # rotating (0/1), first rotating time, last time
        self.segments: list[tuple[float, float]] = []

    def add(self, t: np.ndarray, speed: np.ndarray) -> None:
        """The next samples: times [s] and surface speeds [rad/s]."""
        if t.size:
            self.segments.extend(_rotating_runs(t, speed, self.threshold, self.min_duration, self.state))

    def close(self) -> list[tuple[float, float]]:
        """The segments, the one still running at the end included if long enough."""
        on, first, last = self.state
        if on and last - first >= self.min_duration:
            self.segments.append((float(first), float(last)))
            self.state[0] = 0.0
        return self.segments


@njit
def _rotating_runs(t, speed, threshold, min_duration, state):  # type: ignore[no-untyped-def]
    """Start and end times of the runs of rotating samples that end in this piece and last
    ``min_duration`` or more, in one pass; ``state`` (rotating, first time, last time)
    carries a run from the piece before and on to the next."""
    runs = [(0.0, 0.0) for _ in range(0)]
    on = state[0] > 0
    first, prev = state[1], state[2]
    for i in range(speed.size):
        v = speed[i]
        now = abs(v) > threshold if abs(v) < np.inf else on  # not finite: keep the state
        if now and not on:
            first = t[i]
        elif on and not now and prev - first >= min_duration:
            runs.append((first, prev))
        on = now
        prev = t[i]
    state[0], state[1], state[2] = 1.0 if on else 0.0, first, prev
    return runs


def mask_non_finite(x: np.ndarray) -> int:
    """Set the infinite values of ``x`` missing (NaN), in place; return how many there were."""
    bad = np.isinf(x)
    count = int(bad.sum())
    if count:
        x[bad] = np.nan
    return count


def non_finite_warning(role: str, count: int) -> list[str]:
    """The warning for ``count`` non-finite cells of channel ``role`` set missing (none for 0)."""
    return [f"{role}: {count} non-finite cells (inf, -inf or beyond the float range) set missing"] if count else []


def channel_warnings(dead: dict[str, str | None], spikes: dict[str, int],
                     gaps: list[tuple[float, float]]) -> list[str]:
    """The warnings :func:`finish` adds: per channel (in the order of ``dead``) why it is
    dead, else its count of ``spikes``; then the gaps."""
    warnings = []
    for role, reason in dead.items():
        if reason:
            warnings.append(f"{role}: dead channel ({reason})")
        elif spikes.get(role):
            warnings.append(f"{role}: {counted(spikes[role], 'spike')} flagged (kept)")
    if gaps:
        warnings.append(f"time: {counted(len(gaps), 'gap')} longer than {GAP_FACTOR:g} median steps, "
                        f"{sum(b - a for a, b in gaps):g} s in all (kept as gaps)")
    return warnings


#: The largest magnitude [SI] a rig's sensor of the role can read: a top drive turns at most
#: about 30 rad/s and a bit in stick-slip six times that (so 300 rad/s, 2,865 rpm, for any
#: speed); no top drive delivers 1 MN·m (about 100 kN·m at most); the largest rigs hoist
#: about 12 MN (20 MN); no bit takes 5 MN; no well is deeper than
#: :data:`drillscope.io.log.MAX_WELL_DEPTH`. A sample beyond is a spike or a unit fault.
PHYSICAL_LIMITS = {"surface_speed": 300.0, "downhole_speed": 300.0, "surface_torque": 1.0e6, "hook_load": 2.0e7,
                   "wob": 5.0e6, **dict.fromkeys(DEPTH_ROLES, MAX_WELL_DEPTH)}
#: Up to this share of a channel's samples beyond its limit are spikes, set missing and
#: counted (:func:`beyond_limit`); more, and the channel's level itself is off (a unit: the
#: plausibility warnings name it), so it is kept as read. Depths beyond any well are always
#: set missing.
SPIKE_SHARE = 0.01


def beyond_mask(role: str, values: np.ndarray) -> np.ndarray | None:
    """Which samples of ``values`` (a channel of ``role``, SI) lie beyond its
    :data:`PHYSICAL_LIMITS` (``None`` for a role without one; infinities are bad cells,
    :func:`finish`, not spikes)."""
    limit = PHYSICAL_LIMITS.get(role)
    if limit is None:
        return None
    with np.errstate(invalid="ignore"):
        return (np.abs(values) > limit) & np.isfinite(values)


def spikes_beyond(role: str, count: int, samples: int) -> bool:
    """Whether ``count`` samples beyond the limit among a channel's ``samples`` are spikes,
    to be set missing: at most :data:`SPIKE_SHARE` of them, or any for a depth. The share is
    the whole channel's, so a log read in chunks decides as the whole read does
    (drillscope.io.chunks, drillscope.pipeline.longlog)."""
    return count > 0 and (role in DEPTH_ROLES or count <= SPIKE_SHARE * samples)


def beyond_limit(role: str, values: np.ndarray) -> int:
    """Set the samples of a whole channel ``values`` beyond its :data:`PHYSICAL_LIMITS`
    missing, in place, where they are spikes (:func:`spikes_beyond`); the count set missing."""
    beyond = beyond_mask(role, values)
    count = 0 if beyond is None else int(beyond.sum())
    if not spikes_beyond(role, count, values.size):
        return 0
    values[beyond] = np.nan
    return count


def beyond_warning(role: str, count: int) -> str:
    """The warning of the ``count`` samples :func:`beyond_limit` set missing."""
    unit = ROLES[role][0]
    what = "deeper than any well: a unit or sensor fault" if role in DEPTH_ROLES else "beyond any rig's: spikes"
    return f"{role}: {counted(count, 'value')} beyond {PHYSICAL_LIMITS[role]:g} {unit} ({what}) set missing"


def finish(log: Log, ranges: dict[str, tuple[int, float, float]] | None = None) -> Log:
    """What every reader reports about the log it built, added to it in place (a time log's
    span first checked against its samples, :func:`check_span`, and the samples beyond
    :data:`PHYSICAL_LIMITS` set missing, counted, :func:`beyond_limit`): the gaps,
    the rotating segments, and warnings for gaps, for dead or spiky sensor channels
    (ground-truth channels are not checked), for infinite values (set missing) and for
    implausible units or an interpolated log (:func:`drillscope.io.plausibility.check`).

    Parameters
    ----------
    log : Log
        The log as read.
    ranges : dict of str to (int, float, float), optional
        For some channels, by role, the count of finite values and their NaN-ignoring
        minimum and maximum when the reader has them already (:func:`convert_channel`
        returns them); computed here for the others.

    Returns
    -------
    Log
        The same log.
    """
    if log.metadata.get("index") != "depth":
        check_span(log.time, log.source)
    for role, ch in log.channels.items():
        if role in PHYSICAL_LIMITS and (count := beyond_limit(role, ch.values)):
            log.warnings.append(beyond_warning(role, count))
            if ranges and role in ranges:
                del ranges[role]
    dead: dict[str, str | None] = {}
    spikes: dict[str, int] = {}
    for role, ch in log.channels.items():
        if role.startswith("truth_"):
            continue
        n_finite, lo, hi = (ranges or {}).get(role) or _finite_range(ch.values)
        if not (-np.inf < lo and hi < np.inf) and n_finite < ch.values.size:  # infinities the reader left
            log.warnings.extend(non_finite_warning(role, mask_non_finite(ch.values)))
            n_finite, lo, hi = _finite_range(ch.values)
        dead[role] = _dead_reason(ch.values, n_finite, lo, hi)
        spikes[role] = 0 if dead[role] else _count_spikes(ch.values, n_finite, SPIKE_THRESHOLD)
    log.gaps = find_gaps(log.time)
    log.warnings.extend(channel_warnings(dead, spikes, log.gaps))
    log.warnings.extend(plausibility.check(log))
    if "surface_speed" in log:
        log.rotating = rotating_segments(log.time, log["surface_speed"])
    return log


#: The compiled kernels of this module an analysis calls from Python, in the order it first calls
#: them (drillscope.pipeline.analysis.preload_kernels loads their cached code early).
KERNELS = ("_time_order", "_convert_into", "_long_steps", "_count_med3_outliers", "_rotating_runs")


def long_steps(t: np.ndarray, limit: float) -> np.ndarray:
    """Indices ``i`` [-] of the steps ``t[i + 1] - t[i]`` longer than ``limit`` [s] (the gaps)."""
    return _long_steps(t, limit)
