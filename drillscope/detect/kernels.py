"""The detector's compiled passes: many windows' period searches at once, and the block and
window statistics, each in one pass over the samples.

They compute exactly what numpy computed window by window before (drillscope.detect.windows
keeps the rules; tests/detect_reference.py keeps the old per-window code, and
tests/test_detect_batched.py compares the window tables bit for bit): sums follow numpy's
pairwise summation (:func:`_pairwise`; ``np.add.reduceat`` adds a segment's first value to
the pairwise sum of the rest, ``np.sum`` and ``np.mean`` sum pairwise from zero), the
resampling follows ``np.arange`` and ``np.interp`` step for step, and the autocorrelations
are numpy's own FFTs, one call for all windows of one grid length. The complex product of
each spectrum with its conjugate runs row by row as its own numpy loop (rows laid out with
a gap, so that numpy cannot merge them): numpy's vector loop and its scalar tail round that
product differently, and a merged loop would move the tail.

Segments are numpy's ``reduceat`` segments of the given start indices: ``starts[i]`` to
``starts[i + 1]`` (the last to the end), and the single value at ``starts[i]`` where the
next start is not larger.
"""

from __future__ import annotations

import numpy as np

from .._numba import kernel_input, njit

__all__ = ["KERNELS", "batched_periods", "block_medians", "block_values", "mostly_usable", "window_sums",
           "windup_flags"]


@njit
def _block_sum(a, lo, n):  # type: ignore[no-untyped-def]
    """numpy's pairwise sum of at most 128 values: eight accumulators, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit
def _pairwise(a, lo, n):  # type: ignore[no-untyped-def]
    """numpy's pairwise sum of ``a[lo:lo + n]`` (numpy/_core/src/umath/loops_utils.h.src):
    blocks of at most 128 values, halves (cut at a multiple of eight) added in pairs. Its
    recursion is unrolled onto a stack here: numba's cache cannot load a recursive function
    that another cached function calls."""
    if n <= 128:
        return _block_sum(a, lo, n)
    los, ns, left = np.empty(64, np.int64), np.empty(64, np.int64), np.empty(64)
    done = np.zeros(64, np.bool_)  # the frame's left half is summed
    los[0], ns[0], done[0], top = lo, n, False, 0
    while True:
        if ns[top] > 128:  # descend into the left half
            half = ns[top] // 2
            half -= half % 8
            los[top + 1], ns[top + 1], done[top + 1] = los[top], half, False
            top += 1
            continue
        value = _block_sum(a, los[top], ns[top])
        top -= 1
        while top >= 0:
            half = ns[top] // 2
            half -= half % 8
            if not done[top]:  # the left half is summed: now the right one
                left[top], done[top] = value, True
                los[top + 1], ns[top + 1], done[top + 1] = los[top] + half, ns[top] - half, False
                top += 1
                break
            value = left[top] + value
            top -= 1
        if top < 0:
            return value


@njit
def _segment(starts, i, size):  # type: ignore[no-untyped-def]
    """numpy's ``reduceat`` segment ``i`` of ``starts`` over ``size`` values: (first, end)."""
    s = starts[i]
    e = starts[i + 1] if i + 1 < starts.size else size
    return s, (e if e > s else s + 1)


@njit
def _reduceat_sum(buffer, n):  # type: ignore[no-untyped-def]
    """``np.add.reduceat``'s sum of a segment copied to ``buffer[:n]``: its first value plus
    the pairwise sum of the rest."""
    return buffer[0] + _pairwise(buffer, 1, n - 1) if n > 1 else buffer[0]


@njit
def _block_values(x, idx):  # type: ignore[no-untyped-def]
    size = x.size
    out = np.empty(idx.size)
    longest = 1
    for i in range(idx.size):
        s, e = _segment(idx, i, size)
        longest = max(longest, min(e, size) - s)
    buffer = np.empty(longest)
    for i in range(idx.size):
        s, e = _segment(idx, i, size)
        if s >= size:  # a block after the samples (np.add.reduceat would refuse it)
            out[i] = np.nan
            continue
        hi, lo, count = -np.inf, np.inf, 0
        for j in range(s, e):
            v = x[j]
            if np.isfinite(v):
                buffer[j - s] = v
                count += 1
                hi = max(hi, v)
                lo = min(lo, v)
            else:
                buffer[j - s] = 0.0
        mean = _reduceat_sum(buffer, e - s) / count if count else np.nan
        empty = i + 1 < idx.size and idx[i + 1] == idx[i] or i + 1 == idx.size and idx[i] == size
        out[i] = np.nan if count < 2 or not mean > 0 or empty else (hi - lo) / mean
    return out


def block_values(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``(max − min) / mean`` of the finite ``x`` in the segments starting at ``idx`` [-]
    (NaN where a segment is empty, has fewer than two finite values or a non-positive
    mean)."""
    return _block_values(kernel_input(x), kernel_input(idx, np.int64))


@njit
def _window_sums(starts, bit, surface, settled, stopped, windup, stick_speed, stick_share):  # type: ignore[no-untyped-def]
    size = bit.size
    m = starts.size
    n_settled, n_stopped, n_wound, n_stuck = (np.zeros(m, np.int64), np.zeros(m, np.int64), np.zeros(m, np.int64),
                                              np.zeros(m, np.int64))
    low, high, mean, surface_mean = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    stick = np.empty(m)
    longest = 1
    for i in range(m):
        s, e = _segment(starts, i, size)
        longest = max(longest, e - s)
    bits, surfaces = np.empty(longest), np.empty(longest)
    for i in range(m):
        s, e = _segment(starts, i, size)
        lo, hi, n_ok, n_surface = np.inf, -np.inf, 0, 0
        for j in range(s, e):
            v = bit[j]
            if settled[j]:
                n_ok += 1
                bits[j - s] = v
                if np.isnan(v) or np.isnan(lo):  # np.minimum and np.maximum carry a NaN on
                    lo, hi = np.nan, np.nan
                else:
                    lo, hi = min(lo, v), max(hi, v)
            else:
                bits[j - s] = 0.0
            w = surface[j]
            if np.isfinite(w):
                surfaces[j - s] = w
                n_surface += 1
            else:
                surfaces[j - s] = 0.0
            if stopped[j]:
                n_stopped[i] += 1
            if windup[j]:
                n_wound[i] += 1
        n_settled[i] = n_ok
        low[i], high[i] = lo, hi
        mean[i] = _reduceat_sum(bits, e - s) / n_ok if n_ok else np.nan
        surface_mean[i] = _reduceat_sum(surfaces, e - s) / n_surface if n_surface else np.nan
        if not np.isnan(stick_speed):
            stick[i] = stick_speed
        else:
            stick[i] = stick_share * abs(surface_mean[i] if np.isfinite(surface_mean[i]) else mean[i])
    for i in range(m):
        s, e = _segment(starts, i, size)
        owner = i  # np.repeat of the sticks over the segments' sizes: a sample's window
        if e - s == 1 and i + 1 < m and starts[i + 1] <= s:
            while owner + 1 < m and starts[owner + 1] <= s:
                owner += 1
        for j in range(s, e):
            if settled[j] and bit[j] < stick[owner]:
                n_stuck[i] += 1
    return n_settled, n_stopped, n_wound, n_stuck, low, high, mean, surface_mean


def window_sums(starts: np.ndarray, bit: np.ndarray, surface: np.ndarray, settled: np.ndarray, stopped: np.ndarray,
                windup: np.ndarray, stick_speed: float | None, stick_share: float) -> dict[str, np.ndarray]:
    """Per segment starting at ``starts``: counts of settled, stopped, wound-up and stuck
    samples, the settled bit speed's min, max and mean [rad/s] and the mean finite surface
    speed [rad/s]. A sample is stuck below ``stick_speed`` [rad/s], else below
    ``stick_share`` of its window's mean surface speed (of its mean settled bit speed
    where the surface speed is unknown)."""
    names = ("settled", "stopped", "wound", "stuck", "min", "max", "mean", "surface_mean")
    values = _window_sums(kernel_input(starts, np.int64), kernel_input(bit), kernel_input(surface),
                          kernel_input(settled, np.bool_), kernel_input(stopped, np.bool_),
                          kernel_input(windup, np.bool_), float("nan") if stick_speed is None else float(stick_speed),
                          float(stick_share))
    return dict(zip(names, values))


@njit
def _block_medians(values, lo, hi):  # type: ignore[no-untyped-def]
    out = np.empty(lo.size)
    buffer = np.empty(max(values.size, 1))
    for i in range(lo.size):
        k = 0
        for j in range(lo[i], hi[i]):
            if np.isfinite(values[j]):
                buffer[k] = values[j]
                k += 1
        out[i] = np.median(buffer[:k]) if k else np.nan
    return out


def block_medians(starts: np.ndarray, values: np.ndarray, a: np.ndarray, b: np.ndarray, length: float) -> np.ndarray:
    """Per window from ``a`` to ``b`` [s], the median of the finite block ``values`` whose
    blocks (``starts`` [s], sorted, ``length`` [s] long) lie inside it (1e-9 s slack), NaN
    where there is none."""
    lo = np.searchsorted(starts, np.asarray(a, float) - 1e-9, "left")
    hi = np.maximum(np.searchsorted(starts + length, np.asarray(b, float) + 1e-9, "right"), lo)
    return _block_medians(kernel_input(values), kernel_input(lo, np.int64), kernel_input(hi, np.int64))


@njit
def _next(t, x, mask, j, b, use_mask):  # type: ignore[no-untyped-def]
    """The first sample from ``j`` on, before ``b``, that counts (finite, and where ``mask``
    holds if ``use_mask``); ``b`` if none does."""
    while j < b and not ((not use_mask or mask[j]) and np.isfinite(x[j])):
        j += 1
    return j


@njit
def _plan(t, x, mask, a, b, use_mask, shortest, longest, finest, parts, points):  # type: ignore[no-untyped-def]
    """Per window: the resampling grid's length (-1: no period to search), step [s] and
    the lag range searched (in grid steps): at most a ``parts``-th of the grid; the grid
    holds at most ``points`` steps where ``points`` is positive (its step is widened)."""
    w = a.size
    length, step, lag_lo, lag_hi = np.full(w, -1, np.int64), np.empty(w), np.zeros(w, np.int64), np.zeros(w, np.int64)
    longest_window = 1
    for i in range(w):
        longest_window = max(longest_window, b[i] - a[i])
    diffs = np.empty(longest_window)
    for i in range(w):
        j = _next(t, x, mask, a[i], b[i], use_mask[i])
        first, last, m = j, j, 0
        below, nonpositive, nan = 0, 0, False
        while j < b[i]:
            if m:
                d = t[j] - t[last]
                below += d < finest
                nonpositive += d <= 0
                nan |= np.isnan(d)
            last = j
            m += 1
            j = _next(t, x, mask, j + 1, b[i], use_mask[i])
        nd = m - 1
        if m < 8 or nan:
            continue
        if below > nd // 2 and nonpositive <= (nd - 1) // 2:
            h = finest  # both middle steps lie in (0, finest): so does their mean, np.median's
        else:
            j, k = first, 0
            while True:
                following = _next(t, x, mask, j + 1, b[i], use_mask[i])
                if following >= b[i]:
                    break
                diffs[k] = t[following] - t[j]
                j, k = following, k + 1
            median = np.median(diffs[:nd])
            if not median > 0:
                continue
            h = max(median, finest)
        if points > 0 and t[last] - t[first] > points * h:  # a bounded grid: fewer, wider steps
            h = (t[last] - t[first]) / points
        span = (t[last] - t[first]) / h  # np.arange's length
        n = int(np.ceil(span)) if span > 0 else 0
        lo = int(np.ceil(shortest / h))
        hi = min(int(longest / h) if np.isfinite(longest) else n, n // parts)
        if hi <= lo + 1:
            continue
        length[i], step[i], lag_lo[i], lag_hi[i] = n, h, lo, hi
    return length, step, lag_lo, lag_hi


@njit
def _resample(t, x, mask, a, b, use_mask, step, n):  # type: ignore[no-untyped-def]
    """Rows of ``n`` samples: each window's counted samples resampled to its grid
    (``np.arange`` from the first sample by ``step``, ``np.interp``), less their mean."""
    rows = np.empty((a.size, n))
    for i in range(a.size):
        end, use = b[i], use_mask[i]
        j = _next(t, x, mask, a[i], end, use)  # the last counted sample at or before the grid point
        following = _next(t, x, mask, j + 1, end, use)
        y = rows[i]
        t0 = t[j]
        delta = (t0 + step[i]) - t0  # np.arange fills start + k·(second − start)
        for k in range(n):
            g = t0 if k == 0 else (t0 + step[i] if k == 1 else t0 + k * delta)
            if np.isnan(g) or g < t0:  # np.interp: NaN stays NaN, the first value before the first time
                y[k] = g if np.isnan(g) else x[j]
                continue
            while following < end and t[following] <= g:
                j, following = following, _next(t, x, mask, following + 1, end, use)
            if following >= end or t[j] == g:
                y[k] = x[j]
            else:
                slope = (x[following] - x[j]) / (t[following] - t[j])
                v = slope * (g - t[j]) + x[j]
                if np.isnan(v):  # np.interp tries the other end, then a flat segment
                    v = slope * (g - t[following]) + x[following]
                    if np.isnan(v) and x[j] == x[following]:
                        v = x[j]
                y[k] = v
        mean = _pairwise(y, 0, n) / n
        for k in range(n):
            y[k] = y[k] - mean
    return rows


@njit
def _pick(r, lo, hi, step, min_correlation, peak_share):  # type: ignore[no-untyped-def]
    """Per row of autocorrelations ``r``: the period [s] (NaN: none) after the first dip
    below zero, the first peak within ``peak_share`` of the highest in ``lo..hi``, refined
    by a parabola, if the highest reaches ``min_correlation``."""
    out = np.full(r.shape[0], np.nan)
    for i in range(r.shape[0]):
        r0 = r[i, 0]
        if not r0 > 0:
            continue
        h = hi[i]
        norm = np.empty(h + 1)
        for k in range(h + 1):
            norm[k] = r[i, k] / r0
        start = -1
        for k in range(h + 1):
            if norm[k] < 0:
                start = k
                break
        if start < 0:
            continue
        start = max(lo[i], start)
        size = h + 1 - start
        if size < 3:
            continue
        best = norm[start]
        for k in range(start, h + 1):
            v = norm[k]
            if np.isnan(v) or np.isnan(best):
                best = np.nan
            elif v > best:
                best = v
        if best < min_correlation:
            continue
        lag = -1
        for k in range(start + 1, h):
            v = norm[k]
            if v >= norm[k - 1] and v > norm[k + 1] and v >= peak_share * best:
                lag = k
                break
        if lag < 0:
            continue
        p, q, s = norm[lag - 1], norm[lag], norm[lag + 1]
        denom = p - 2 * q + s
        shift = 0.5 * (p - s) / denom if denom < 0 else 0.0
        out[i] = (lag + shift) * step[i]
    return out


def batched_periods(t: np.ndarray, x: np.ndarray, a: np.ndarray, b: np.ndarray, lags: tuple[float, float], *,
                    grid_share: float, min_correlation: float, peak_share: float,
                    mask: np.ndarray | None = None, use_mask: np.ndarray | None = None,
                    span_parts: int = 2, max_points: int = 0) -> np.ndarray:
    """The period search (drillscope.detect.windows.dominant_period) of every window
    ``a[i]:b[i]`` of ``t`` [s] and ``x`` at once; NaN where a window shows none.

    ``lags`` (shortest, longest) [s]; each window is resampled to the longer of its
    median step and ``grid_share`` of the shortest lag. Where ``use_mask[i]``, only the
    samples where ``mask`` holds count (default: every finite sample counts). The lags
    searched reach at most a ``span_parts``-th of each window's span (half by default);
    with ``max_points`` positive, a window's grid holds at most that many steps (a longer
    window is resampled to a wider step, which also raises its shortest lag to
    ``ceil(shortest / step)`` steps of it; 0: unbounded).
    """
    t_in, x_in = kernel_input(t), kernel_input(x)
    a_in, b_in = kernel_input(np.asarray(a), np.int64), kernel_input(np.asarray(b), np.int64)
    mask_in = kernel_input(np.ones(1, bool) if mask is None else mask, np.bool_)
    use = kernel_input(np.zeros(a_in.size, bool) if use_mask is None else use_mask, np.bool_)
    shortest, longest = float(lags[0]), float(lags[1])
    length, step, lag_lo, lag_hi = _plan(t_in, x_in, mask_in, a_in, b_in, use, shortest, longest,
                                         float(grid_share * shortest), int(span_parts), int(max_points))
    out = np.full(a_in.size, np.nan)
    for n in np.unique(length[length > 0]):
        rows = np.flatnonzero(length == n)
        n = int(n)
        y = _resample(t_in, x_in, mask_in, kernel_input(a_in[rows], np.int64), kernel_input(b_in[rows], np.int64),
                      kernel_input(use[rows], np.bool_), kernel_input(step[rows]), n)
        spec = np.fft.rfft(y, 2 * n, axis=1)
        # each row's product as its own numpy loop (module notes): rows one element apart
        width = spec.shape[1]
        spaced = np.empty((rows.size, width + 1), complex)[:, :width]
        spaced[...] = spec
        conj = np.conjugate(spaced, out=np.empty((rows.size, width + 1), complex)[:, :width])
        power = np.multiply(spaced, conj, out=np.empty((rows.size, width + 1), complex)[:, :width])
        r = np.fft.irfft(power, axis=1)
        out[rows] = _pick(kernel_input(r), kernel_input(lag_lo[rows], np.int64), kernel_input(lag_hi[rows], np.int64),
                          kernel_input(step[rows]), float(min_correlation), float(peak_share))
    return out


@njit
def _windup(bit, surface, stopped, judged, free, share):  # type: ignore[no-untyped-def]
    size = bit.size
    windup = np.empty(size, np.bool_)
    count, at_stop, stopped_yet, is_free = 0, 0, False, free
    for i in range(size):
        if bit[i] > share * abs(surface[i]) and not stopped[i] and judged[i]:
            count += 1
        if stopped[i]:
            at_stop = count
            stopped_yet = True
        is_free = count - at_stop > 0 or (not stopped_yet and free)
        windup[i] = not stopped[i] and not is_free
    return windup, is_free


def windup_flags(bit: np.ndarray, surface: np.ndarray, stopped: np.ndarray, judged: np.ndarray, free: bool,
                 share: float) -> tuple[np.ndarray, bool]:
    """Per sample, whether the string winds up: rotating since the start (unless ``free``)
    or its last stop, and the bit not yet once faster than ``share`` of the surface speed
    at a ``judged`` sample; and whether it is free after the last sample
    (drillscope.detect.windows.windup_mask)."""
    windup, is_free = _windup(kernel_input(bit), kernel_input(surface), kernel_input(stopped, np.bool_),
                              kernel_input(judged, np.bool_), bool(free), float(share))
    return windup, bool(is_free)


@njit
def _mostly_usable(x, usable, a, b, share, swing, threshold):  # type: ignore[no-untyped-def]
    chosen = np.zeros(a.size, np.bool_)
    longest = 1
    for i in range(a.size):
        longest = max(longest, b[i] - a[i])
    values = np.empty(longest)
    for i in range(a.size):
        size = b[i] - a[i]
        m = 0
        lo, hi = np.inf, -np.inf
        for j in range(a[i], b[i]):
            if usable[j]:
                v = x[j]
                values[m] = v
                m += 1
                if np.isnan(v) or np.isnan(lo):  # np.min and np.max carry a NaN on
                    lo, hi = np.nan, np.nan
                else:
                    lo, hi = min(lo, v), max(hi, v)
        if not size or m / size < share or m < 8:
            continue
        mean = _pairwise(values, 0, m) / m
        if not mean > 0:
            continue
        chosen[i] = not swing or (hi - lo) / (2 * mean) >= threshold
    return chosen


def mostly_usable(x: np.ndarray, usable: np.ndarray, a: np.ndarray, b: np.ndarray, share: float, swing: bool,
                  threshold: float) -> np.ndarray:
    """Per window ``a[i]:b[i]``: at least ``share`` of its samples ``usable`` and eight of
    them, their mean ``x`` positive and (if ``swing``) their swing index at least
    ``threshold`` (drillscope.detect.windows.provisional_periods)."""
    return _mostly_usable(kernel_input(x), kernel_input(usable, np.bool_), kernel_input(a, np.int64),
                          kernel_input(b, np.int64), float(share), bool(swing), float(threshold))


#: The compiled kernels of this module an analysis calls from Python, in the order it first calls
#: them (drillscope.pipeline.analysis.preload_kernels loads their cached code early).
KERNELS = ("_windup", "_mostly_usable", "_plan", "_resample", "_pick", "_block_values", "_window_sums",
           "_block_medians")
