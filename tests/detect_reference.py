"""The detector's window statistics and period searches as they were before they were
batched and compiled (drillscope.detect.kernels): numpy, window by window, kept verbatim as
the reference that tests/test_detect_batched.py compares the new code with."""

from __future__ import annotations

from typing import Any

import numpy as np

from drillscope.detect.windows import (
    _MIN_CORRELATION,
    _PEAK_SHARE,
    _UNCLASSIFIED,
    BREAK_FREE_SHARE,
    PERIOD_GRID,
    SEVERITIES,
    DetectorSettings,
    _overlaps,
    period_lags,
    resolves,
    severity_of,
    short_window,
    stick_speed,
)
from drillscope.io.strided import median_step


def dominant_period(t: np.ndarray, x: np.ndarray, lags: tuple[float, float] | None = None) -> float | None:
    """Period [s] of the strongest oscillation of ``x`` within ``lags``, or ``None``.

    ``lags`` (shortest, longest) defaults to :func:`period_lags` without a string; the
    longest is also at most half the samples' span. The samples are resampled to their
    median step, or to :data:`PERIOD_GRID` of the shortest lag where that is finer. After
    the biased autocorrelation's first dip below zero, the first peak in the lag range that
    reaches 85 % of the highest one (a periodic signal's peaks at T, 2T, ... are nearly
    equal) is the period, refined by a parabola through it and its neighbours, if the
    highest peak's correlation is at least 0.3.
    """
    ok = np.isfinite(x)
    if ok.sum() < 8:
        return None
    t, x = t[ok], x[ok]
    median = float(np.median(np.diff(t)))
    if not median > 0:
        return None
    shortest, longest = lags if lags is not None else period_lags(median, None)
    step = max(median, PERIOD_GRID * shortest)
    grid = np.arange(t[0], t[-1], step)
    y = np.interp(grid, t, x)
    y = y - y.mean()
    n = y.size
    lo, hi = int(np.ceil(shortest / step)), min(int(longest / step) if np.isfinite(longest) else n, n // 2)
    if hi <= lo + 1:
        return None
    spec = np.fft.rfft(y, 2 * n)
    r = np.fft.irfft(spec * np.conj(spec))[:n]
    if not r[0] > 0:
        return None
    r = r / r[0]
    negative = np.flatnonzero(r[:hi + 1] < 0)  # the peak sought comes after the first dip below zero
    if negative.size == 0:
        return None
    start = max(lo, int(negative[0]))
    seg = r[start:hi + 1]
    if seg.size < 3:
        return None
    best = float(seg.max())
    if best < _MIN_CORRELATION:
        return None
    # the first local peak within _PEAK_SHARE of the highest: on a periodic signal the
    # peaks at T, 2T, ... are nearly equal, and the highest may be a multiple
    peaks = np.flatnonzero((seg[1:-1] >= seg[:-2]) & (seg[1:-1] > seg[2:]) & (seg[1:-1] >= _PEAK_SHARE * best)) + 1
    if peaks.size == 0:
        return None
    lag = start + int(peaks[0])
    a, b, c = r[lag - 1], r[lag], r[lag + 1]
    denom = a - 2 * b + c
    shift = 0.5 * (a - c) / denom if denom < 0 else 0.0
    return float((lag + shift) * step)


def _block_index(t: np.ndarray, x: np.ndarray, length: float, origin: float,
                 start: float) -> tuple[np.ndarray, np.ndarray]:
    """(max − min) / mean of ``x`` in the blocks ``[origin + k·length, origin + (k+1)·length)``
    that start from ``start`` on and before ``t[-1]``; the block start times and the values
    (NaN where a block has fewer than two samples or a non-positive mean). Missing samples
    are left out."""
    first = max(0, int(np.ceil((start - origin) / length - 1e-9)))
    last = int(np.ceil((t[-1] - origin) / length - 1e-9))
    starts = origin + length * np.arange(first, last)
    if not starts.size:  # the samples end before the first block starts
        return starts, starts.copy()
    idx = np.searchsorted(t, starts)
    ok = np.isfinite(x)
    hi = np.maximum.reduceat(np.where(ok, x, -np.inf), idx)
    lo = np.minimum.reduceat(np.where(ok, x, np.inf), idx)
    total = np.add.reduceat(np.where(ok, x, 0.0), idx)
    count = np.add.reduceat(ok.astype(np.int64), idx)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count
        value = (hi - lo) / mean
    value[(count < 2) | ~(mean > 0) | (np.diff(np.append(idx, t.size)) == 0)] = np.nan
    return starts, value


def _median_in(starts: np.ndarray, values: np.ndarray, a: float, b: float, length: float) -> float | None:
    """Median of the block values whose blocks lie inside ``[a, b]``."""
    inside = values[(starts >= a - 1e-9) & (starts + length <= b + 1e-9)]
    inside = inside[np.isfinite(inside)]
    return float(np.median(inside)) if inside.size else None


def _window_stats(idx: np.ndarray, bit: np.ndarray, surface: np.ndarray, settled: np.ndarray, stopped: np.ndarray,
                  settings: DetectorSettings) -> dict[str, np.ndarray]:
    """Per window (sample ranges ``idx[i]:idx[i+1]``, none empty at the front): counts of
    settled, stopped and stuck samples, and the settled bit speed's min, mean and max. The
    stick speed is ``settings.stick_speed``, else ``stick_share`` of the window's mean
    surface speed."""
    starts = np.minimum(idx[:-1], bit.size - 1)
    settled_bit = np.where(settled, bit, 0.0)
    count = np.add.reduceat(settled.astype(np.int64), starts)
    finite = np.isfinite(surface)
    with np.errstate(invalid="ignore", divide="ignore"):
        surface_mean = (np.add.reduceat(np.where(finite, surface, 0.0), starts)
                        / np.add.reduceat(finite.astype(np.int64), starts))
        bit_mean = np.add.reduceat(settled_bit, starts) / count  # where the surface speed is unknown
        stick = np.array([stick_speed(settings, m if np.isfinite(m) else b) for m, b in zip(surface_mean, bit_mean)])
        sizes = np.diff(np.append(starts, bit.size))
        below = bit < np.repeat(stick, sizes)
        return {
            "settled": count,
            "stopped": np.add.reduceat(stopped.astype(np.int64), starts),
            "stuck": np.add.reduceat((settled & below).astype(np.int64), starts),
            "min": np.minimum.reduceat(np.where(settled, bit, np.inf), starts),
            "max": np.maximum.reduceat(np.where(settled, bit, -np.inf), starts),
            "mean": np.add.reduceat(settled_bit, starts) / count,
            "surface_mean": surface_mean,
        }


def provisional_periods(t: np.ndarray, bit: np.ndarray, usable: np.ndarray, edges: np.ndarray,
                        settings: DetectorSettings, lags: tuple[float, float] | None = None,
                        swing: bool = True) -> list[float | None]:
    """Periods [s] of the provisional windows between ``edges`` that are mostly usable (nine
    tenths rotating and settled; the rest is left out) and swing at least as much as
    ``mild`` (unless not ``swing``: a surface torque's periods) (``None`` where such a
    window shows no period). The arrays cover the samples from ``edges[0]`` on; the last
    window takes the rest. ``lags`` bound the period search (:func:`period_lags`)."""
    idx = np.searchsorted(t, edges)
    idx[-1] = t.size
    periods = []
    for a, b in zip(idx[:-1], idx[1:]):
        ok = usable[a:b]
        x = bit[a:b][ok]
        if not ok.size or ok.mean() < 0.9 or x.size < 8 or not x.mean() > 0:  # a window inside a gap is empty
            continue
        if not swing or (x.max() - x.min()) / (2 * x.mean()) >= settings.thresholds[0]:
            periods.append(dominant_period(t[a:b][ok], x, lags))
    return periods


def classify_windows(t: np.ndarray, bit_speed: np.ndarray, surface_speed: np.ndarray, surface_torque: np.ndarray,
                     settled: np.ndarray, stopped: np.ndarray, edges: np.ndarray, *, origin: float,
                     gaps: list[tuple[float, float]], restart_gap: float,
                     settings: DetectorSettings, windup: np.ndarray | None = None, step: float | None = None,
                     natural: float | None = None) -> list[dict[str, Any]]:
    """The windows between ``edges`` (keys as in docs/formats.md). The arrays cover the
    samples from ``edges[0]`` on (the last window takes the rest); the surface-only indices'
    blocks are counted from ``origin``, the log start [s].

    ``windup`` marks the samples of a wind-up (:func:`windup_mask`): left out of the
    statistics, and a window more than half wound up is labelled ``windup``. ``step`` is
    the log's median step [s] (default: of ``t``); where it does not resolve the first
    natural period ``natural`` [s] (:func:`resolves`), the windows that would be classified
    are ``unresolved`` and keep only their surface-only figures. ``settings.rotating_speed``
    must be resolved (:func:`with_rotating_speed`)."""
    idx = np.searchsorted(t, edges)
    idx[-1] = t.size
    step = step if step is not None else (median_step(t) if t.size > 1 else 1.0)
    resolved = natural is None or resolves(natural, step)
    lags = period_lags(step, natural)
    window = float(edges[1] - edges[0]) if edges.size > 2 else float(edges[-1] - edges[0])
    blocks, _ = short_window(settings, step, window)
    if blocks is not None:
        torque_blocks = _block_index(t, surface_torque, blocks, origin, float(edges[0]))
        rpm_blocks = _block_index(t, surface_speed, blocks, origin, float(edges[0]))
    windup = np.zeros(t.size, bool) if windup is None else windup
    usable = settled & ~windup
    stats = _window_stats(idx, bit_speed, surface_speed, usable, stopped, settings)
    wound = np.add.reduceat(windup.astype(np.int64), np.minimum(idx[:-1], max(t.size - 1, 0))) if t.size else idx[:-1]
    windows: list[dict[str, Any]] = []
    for i, ((a, b), (ta, tb)) in enumerate(zip(zip(idx[:-1], idx[1:]), zip(edges[:-1], edges[1:]))):
        w: dict[str, Any] = {"t_start": float(ta), "t_end": float(tb)}
        n, n_ok = b - a, stats["settled"][i]
        gap_time = _overlaps(float(ta), float(tb), gaps)
        long_gap = any(b_ - a_ > restart_gap and a_ < tb and b_ > ta for a_, b_ in gaps)

        def surface_only() -> dict[str, Any]:
            return {"torque_period_s": dominant_period(t[a:b], surface_torque[a:b], lags),
                    "torque_index": None if blocks is None else _median_in(*torque_blocks, ta, tb, blocks),
                    "rpm_index": None if blocks is None else _median_in(*rpm_blocks, ta, tb, blocks)}

        if gap_time > 0.1 * (tb - ta) or long_gap or n < 2:
            w["severity"] = "gap"
        elif stats["stopped"][i] > 0.1 * n:
            w["severity"] = "stopped"
        elif wound[i] > 0.5 * n:
            w["severity"] = "windup"
        elif n_ok < 0.5 * n:
            w["severity"] = "unsettled"
        elif not resolved:
            w.update(_UNCLASSIFIED, severity="unresolved", **surface_only())
        else:
            mean, lo, hi = stats["mean"][i], stats["min"][i], stats["max"][i]
            ssi = float((hi - lo) / (2 * mean)) if mean > 0 else float("inf")
            if n_ok == n:
                ts, bit = t[a:b], bit_speed[a:b]
            else:
                ok = usable[a:b]
                ts, bit = t[a:b][ok], bit_speed[a:b][ok]
            surface_mean = stats["surface_mean"][i]
            severity = severity_of(ssi, settings.thresholds)
            w.update(
                severity=severity, ssi=ssi,
                period_s=None if severity == "none" else dominant_period(ts, bit, lags),  # no oscillation, no period
                stick_fraction=float(stats["stuck"][i] / n_ok),
                bit_speed_min=float(lo), bit_speed_mean=float(mean), bit_speed_max=float(hi),
                max_surface_ratio=float(hi / surface_mean) if surface_mean > 0 else None,
                **surface_only(),
            )
        if w["severity"] not in (*SEVERITIES, "unresolved"):
            w.update(_UNCLASSIFIED)
        windows.append({k: w.get(k) for k in ("t_start", "t_end", "severity", *_UNCLASSIFIED)})
    return windows


def windup_mask(bit_speed: np.ndarray, surface_speed: np.ndarray, stopped: np.ndarray,
                free: bool = False, settled: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """Per sample, whether the string is winding up: rotating since the log start (unless
    ``free``: the bit had broken free before these samples) or its last stop, and the bit
    not yet faster than :data:`BREAK_FREE_SHARE` of the surface speed; and whether the bit
    is free after the last sample (to carry into the next samples of the same log). Without
    any surface speed there is no wind-up to tell. Only a ``settled`` sample shows the bit
    free (added with the compiled mask's same rule, after issue 19)."""
    if not np.isfinite(surface_speed).any():
        return np.zeros(bit_speed.size, bool), free
    with np.errstate(invalid="ignore"):
        breaks = (bit_speed > BREAK_FREE_SHARE * np.abs(surface_speed)) & ~stopped
    if settled is not None:
        breaks &= settled
    count = np.cumsum(breaks)
    since_stop = count - np.maximum.accumulate(np.where(stopped, count, 0))
    before_stop = ~np.logical_or.accumulate(stopped) if stopped.size else stopped
    is_free = (since_stop > 0) | (before_stop & free)
    windup = ~stopped & ~is_free
    return windup, bool(is_free[-1]) if is_free.size else free
