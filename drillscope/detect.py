"""Stick-slip detection: severity, period and events, window by window.

The log is cut into consecutive windows of equal length (the last one takes the remainder).
The default length is :attr:`DetectorSettings.periods` (three) stick-slip periods, the
period being the median over the provisional 120 s windows that mostly rotate and are
settled, and swing at least as much as ``mild`` (or the string's first natural period
when none does). Not classified, but labelled:

* ``gap``: the window overlaps a gap longer than the estimator's restart limit, or its gaps
  add up to more than a tenth of it (shorter gaps are predicted through);
* ``stopped``: the rotary is not turning for more than a tenth of it (missing samples do
  not count as stopped);
* ``unsettled``: more than half its samples have an estimated bit-speed standard deviation
  above twice the estimator's steady-state one (its start-up at the log start and after
  restarts, and stretches without measurements; such samples are left out of every
  window's statistics).

Every other window gets, from bit speed (estimated or measured):

* the swing index ``SSI = (max − min) / (2·mean)`` and its class: ``none`` < 0.2 ≤
  ``mild`` < 0.5 ≤ ``moderate`` < 1.0 ≤ ``severe`` < 1.5 ≤ ``critical`` (thresholds
  configurable);
* the stick fraction (share of time below ``stick_speed``), bit-speed minimum, mean and
  maximum, and the ratio of the maximum to the mean surface speed;
* the period from bit speed and, independently, from surface torque (the first
  autocorrelation peak between 1.5 and 60 s within 85 % of the highest, refined by a
  parabola; ``None`` when the peak correlation is below 0.3: no oscillation);
* the surface-only indices of rig practice, each the median over the ``short_window_s``
  (3 s) blocks (counted from the log start) inside the window: ``(Tmax − Tmin)/Tmean`` of
  surface torque and ``(RPMmax − RPMmin)/RPMmean`` of surface speed.

Events: runs of at least ``event_windows`` (two) consecutive windows classed above
``mild``, each with start, end, worst class and period (median of its windows).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError
from .params import DrillString
from .strided import median_step
from .tomlio import read_toml

__all__ = ["SEVERITIES", "LABELS", "DetectorSettings", "Detection", "detect", "load_detector_settings",
           "natural_period", "severity_of", "dominant_period", "provisional_edges", "provisional_periods",
           "window_length", "window_edges", "sample_masks", "check_lengths", "classify_windows", "summarise"]

SEVERITIES = ("none", "mild", "moderate", "severe", "critical")
#: Every window label: a severity class, or why the window is not classified.
LABELS = (*SEVERITIES, "stopped", "gap", "unsettled")
#: Samples whose bit-speed standard deviation exceeds this multiple of the estimator's
#: steady-state one are "unsettled" (its start-up, at the log start and after restarts,
#: and stretches predicted without measurements).
UNSETTLED_STD = 2.0
_PROVISIONAL_WINDOW = 120.0
_MIN_LAG, _MAX_LAG = 1.5, 60.0
_MIN_CORRELATION = 0.3
_PERIOD_STEP = 0.05  # [s] the finest grid the period search uses
_PEAK_SHARE = 0.85


@dataclass(frozen=True)
class DetectorSettings:
    """Detector options (TOML tables ``[severity]`` and ``[detector]``).

    Attributes
    ----------
    thresholds : tuple of 4 float
        SSI lower bounds of ``mild``, ``moderate``, ``severe``, ``critical`` [-].
    window_s : float or None
        Window length [s]; ``None`` chooses ``periods`` stick-slip periods.
    periods : float
        Periods per window when the length is chosen.
    stick_speed : float
        Bit speed below which the bit counts as stuck [rad/s].
    short_window_s : float
        Sub-window of the surface-only indices [s].
    event_windows : int
        Consecutive windows above ``mild`` that make an event.
    rotating_speed : float
        Surface speed below which the rotary counts as stopped [rad/s].
    """

    thresholds: tuple[float, float, float, float] = (0.2, 0.5, 1.0, 1.5)
    window_s: float | None = None
    periods: float = 3.0
    stick_speed: float = 1.0
    short_window_s: float = 3.0
    event_windows: int = 2
    rotating_speed: float = 0.5

    def as_dict(self) -> dict[str, Any]:
        """Plain types, for JSON."""
        d = asdict(self)
        d["thresholds"] = dict(zip(SEVERITIES[1:], self.thresholds))
        return d


def load_detector_settings(path: str | Path | None) -> DetectorSettings:
    """Read detector settings from TOML; ``None`` gives the defaults.

    ``[severity]`` takes ``mild``, ``moderate``, ``severe``, ``critical`` (SSI thresholds,
    increasing); ``[detector]`` takes the other fields of :class:`DetectorSettings`.
    """
    settings = DetectorSettings()
    if path is None:
        return settings
    doc = read_toml(path, ParameterError)
    unknown = set(doc) - {"severity", "detector"}
    if unknown:
        raise ParameterError(f"{path}: unknown table [{sorted(unknown)[0]}]; use [severity] and [detector].")
    sev = doc.get("severity", {})
    bad = set(sev) - set(SEVERITIES[1:])
    if bad:
        raise ParameterError(f"{path}: [severity] has unknown key {sorted(bad)[0]!r}; use mild, moderate, severe, critical.")
    thresholds = tuple(_number(path, f"severity.{k}", sev.get(k, d)) for k, d in zip(SEVERITIES[1:], settings.thresholds))
    if not all(0 < a < b for a, b in zip(thresholds, thresholds[1:])) or thresholds[0] <= 0:
        raise ParameterError(f"{path}: [severity] thresholds {list(thresholds)} must be positive and increasing "
                             "(mild < moderate < severe < critical).")
    det = dict(doc.get("detector", {}))
    fields = {"window_s", "periods", "stick_speed", "short_window_s", "event_windows", "rotating_speed"}
    bad = set(det) - fields
    if bad:
        raise ParameterError(f"{path}: [detector] has unknown key {sorted(bad)[0]!r}; use one of {', '.join(sorted(fields))}.")
    values = {k: _number(path, f"detector.{k}", v) for k, v in det.items()}
    for k, v in values.items():
        if v <= 0 or (k == "periods" and v < 1) or (k == "event_windows" and v != int(v)):
            raise ParameterError(f"{path}: detector.{k} = {v:g} is impossible; give a positive "
                                 f"{'whole number' if k == 'event_windows' else 'number'}.")
    if "event_windows" in values:
        values["event_windows"] = int(values["event_windows"])
    return replace(settings, thresholds=thresholds, **values)  # type: ignore[arg-type]


def _number(path: str | Path, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ParameterError(f"{path}: {key} = {value!r} is not a number; write a plain number.")
    return float(value)


def severity_of(ssi: float, thresholds: tuple[float, ...]) -> str:
    """The severity class of a swing index."""
    return SEVERITIES[int(np.searchsorted(np.asarray(thresholds), ssi, side="right"))]


def natural_period(string: DrillString) -> float:
    """First torsional natural period [s] of the string: undamped, top drive held, bit free
    (the pipe, collar and bit inertias on kp, kc, kb)."""
    M = np.diag([string.Jp, string.Jc, string.Jb])
    k = (string.kp, string.kc, string.kb)
    K = np.array([[k[0] + k[1], -k[1], 0.0], [-k[1], k[1] + k[2], -k[2]], [0.0, -k[2], k[2]]])
    w2 = np.linalg.eigvals(np.linalg.solve(M, K)).real
    return float(2 * np.pi / np.sqrt(w2.min()))


def dominant_period(t: np.ndarray, x: np.ndarray) -> float | None:
    """Period [s] of the strongest oscillation of ``x`` between 1.5 and 60 s, or ``None``.

    The samples are resampled to their median step, or to 0.05 s where that is finer. After
    the biased autocorrelation's first dip below zero, the first peak in the lag range that
    reaches 85 % of the highest one (a periodic signal's peaks at T, 2T, ... are nearly
    equal) is the period, refined by a parabola through it and its neighbours, if the
    highest peak's correlation is at least 0.3.
    """
    ok = np.isfinite(x)
    if ok.sum() < 8:
        return None
    t, x = t[ok], x[ok]
    step = max(float(np.median(np.diff(t))), _PERIOD_STEP)  # 20 Hz resolves 1.5 s periods (parabola refines)
    if not step > 0:
        return None
    grid = np.arange(t[0], t[-1], step)
    y = np.interp(grid, t, x)
    y = y - y.mean()
    n = y.size
    lo, hi = int(np.ceil(_MIN_LAG / step)), min(int(_MAX_LAG / step), n // 2)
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


@dataclass
class Detection:
    """Windows, overall figures and events of one log.

    Attributes
    ----------
    windows : list of dict
        Per window (keys as in docs/formats.md, ``summary.json``).
    window_s : float
        Window length used [s].
    period_s, torque_period_s : float or None
        Median stick-slip period over the windows, from bit speed and from surface torque [s].
    natural_period_s : float
        First torsional natural period of the string model [s].
    overall : dict
        ``severity``, ``worst``, ``ssi``, ``period_s``, ``stick_fraction``.
    severity_fraction : dict of str to float
        Share of the log's time in each label.
    events : list of dict
        Stick-slip episodes.
    settings : DetectorSettings
    """

    windows: list[dict[str, Any]]
    window_s: float
    period_s: float | None
    torque_period_s: float | None
    natural_period_s: float
    overall: dict[str, Any]
    severity_fraction: dict[str, float]
    events: list[dict[str, Any]] = field(default_factory=list)
    settings: DetectorSettings = field(default_factory=DetectorSettings)


def _median(values: list[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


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
                  stick_speed: float) -> dict[str, np.ndarray]:
    """Per window (sample ranges ``idx[i]:idx[i+1]``, none empty at the front): counts of
    settled, stopped and stuck samples, and the settled bit speed's min, mean and max."""
    starts = np.minimum(idx[:-1], bit.size - 1)
    settled_bit = np.where(settled, bit, 0.0)
    count = np.add.reduceat(settled.astype(np.int64), starts)
    finite = np.isfinite(surface)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "settled": count,
            "stopped": np.add.reduceat(stopped.astype(np.int64), starts),
            "stuck": np.add.reduceat((settled & (bit < stick_speed)).astype(np.int64), starts),
            "min": np.minimum.reduceat(np.where(settled, bit, np.inf), starts),
            "max": np.maximum.reduceat(np.where(settled, bit, -np.inf), starts),
            "mean": np.add.reduceat(settled_bit, starts) / count,
            "surface_mean": np.add.reduceat(np.where(finite, surface, 0.0), starts)
            / np.add.reduceat(finite.astype(np.int64), starts),
        }


def _edges(t0: float, t1: float, length: float) -> np.ndarray:
    count = max(1, int((t1 - t0) // length))
    edges = t0 + np.arange(count + 1) * length
    edges[-1] = t1
    return edges


def _overlaps(a: float, b: float, spans: list[tuple[float, float]]) -> float:
    """Total length [s] of ``spans`` inside ``[a, b]``."""
    return float(sum(max(0.0, min(b, y) - max(a, x)) for x, y in spans))


def provisional_edges(t0: float, t1: float) -> np.ndarray:
    """Edges [s] of the provisional windows that choose the window length."""
    return _edges(t0, t1, _PROVISIONAL_WINDOW)


def provisional_periods(t: np.ndarray, bit: np.ndarray, usable: np.ndarray, edges: np.ndarray,
                        settings: DetectorSettings) -> list[float | None]:
    """Periods [s] of the provisional windows between ``edges`` that are mostly usable (nine
    tenths rotating and settled; the rest is left out) and swing at least as much as
    ``mild`` (``None`` where such a window shows no period). The arrays cover the samples
    from ``edges[0]`` on; the last window takes the rest."""
    idx = np.searchsorted(t, edges)
    idx[-1] = t.size
    periods = []
    for a, b in zip(idx[:-1], idx[1:]):
        ok = usable[a:b]
        x = bit[a:b][ok]
        if not ok.size or ok.mean() < 0.9 or x.size < 8 or not x.mean() > 0:  # a window inside a gap is empty
            continue
        if (x.max() - x.min()) / (2 * x.mean()) >= settings.thresholds[0]:
            periods.append(dominant_period(t[a:b][ok], x))
    return periods


def window_length(periods: list[float | None], settings: DetectorSettings, natural: float) -> tuple[float, float | None]:
    """Window length [s]: the configured one, else ``periods`` times the median of the
    provisional windows' periods (the natural period when there is none); and that median."""
    if settings.window_s is not None:
        return settings.window_s, None
    period = _median(periods)
    return float(np.ceil(settings.periods * (period or natural))), period


def sample_masks(bit_speed: np.ndarray, surface_speed: np.ndarray, bit_speed_std: np.ndarray | None,
                 steady_std: float | None, settings: DetectorSettings) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: settled (a known bit speed, not unsettled) and stopped (the rotary below
    ``rotating_speed``; a missing sample is not a stop)."""
    with np.errstate(invalid="ignore"):
        stopped = np.abs(surface_speed) < settings.rotating_speed
    if bit_speed_std is None:
        return np.isfinite(bit_speed), stopped
    reference = steady_std if steady_std is not None else float(np.median(bit_speed_std))
    return bit_speed_std <= UNSETTLED_STD * reference, stopped


def check_lengths(window: float, settings: DetectorSettings, step: float, where: str = "") -> None:
    """Refuse a window or short window shorter than two sample steps ``step`` [s]; ``where``
    (the log's file) starts the message."""
    for name, value, setting in (("window", window, "--window, or window_s in the --detector file"),
                                 ("short window", settings.short_window_s,
                                  "short_window_s in the [detector] table of a --detector file")):
        if not (np.isfinite(value) and value >= 2 * step):
            raise ParameterError(f"{where + ': ' if where else ''}the {name} of {value:g} s is impossible for this log "
                                 f"(samples every {step:g} s); give a finite length of at least two sample steps "
                                 f"({2 * step:g} s) with {setting}.")


def detect(t: np.ndarray, bit_speed: np.ndarray, surface_speed: np.ndarray, surface_torque: np.ndarray, *,
           natural_period_s: float, gaps: list[tuple[float, float]] | None = None,
           bit_speed_std: np.ndarray | None = None, steady_std: float | None = None,
           restart_gap: float = 5.0, settings: DetectorSettings | None = None, where: str = "") -> Detection:
    """Classify a log window by window.

    Parameters
    ----------
    t : ndarray
        Time from the log start [s].
    bit_speed : ndarray
        Bit speed, estimated or measured [rad/s].
    surface_speed, surface_torque : ndarray
        Surface channels [rad/s], [N·m] (NaN where missing).
    natural_period_s : float
        First natural period of the string model [s] (:func:`natural_period`).
    gaps : list of (float, float), optional
        Gaps of the log [s] (Log.gaps).
    bit_speed_std : ndarray, optional
        Standard deviation of an estimated bit speed [rad/s]; marks unsettled samples.
    steady_std : float, optional
        The estimator's steady-state bit-speed standard deviation [rad/s] (default: the
        median of ``bit_speed_std``).
    restart_gap : float
        The estimator's restart limit [s]: a window that overlaps a longer gap, or whose
        gaps add up to more than a tenth of it, is labelled ``gap``; shorter gaps were
        predicted through and the window is classified.
    settings : DetectorSettings, optional
    where : str
        The log's file, for messages.
    """
    settings = settings or DetectorSettings()
    settled, stopped = sample_masks(bit_speed, surface_speed, bit_speed_std, steady_std, settings)
    periods = ([] if settings.window_s is not None else
               provisional_periods(t, bit_speed, settled & ~stopped, provisional_edges(t[0], t[-1]), settings))
    window, _ = window_length(periods, settings, natural_period_s)
    check_lengths(window, settings, median_step(t) if t.size > 1 else 1.0, where)
    windows = classify_windows(t, bit_speed, surface_speed, surface_torque, settled, stopped,
                               _edges(t[0], t[-1], window), origin=float(t[0]), gaps=gaps or [],
                               restart_gap=restart_gap, settings=settings)
    return summarise(windows, window, natural_period_s, settings, float(t[-1] - t[0]))


def window_edges(t0: float, t1: float, window: float) -> np.ndarray:
    """Edges [s] of the detection windows of a log from ``t0`` to ``t1`` (the last window
    takes the remainder)."""
    return _edges(t0, t1, window)


def classify_windows(t: np.ndarray, bit_speed: np.ndarray, surface_speed: np.ndarray, surface_torque: np.ndarray,
                     settled: np.ndarray, stopped: np.ndarray, edges: np.ndarray, *, origin: float,
                     gaps: list[tuple[float, float]], restart_gap: float,
                     settings: DetectorSettings) -> list[dict[str, Any]]:
    """The windows between ``edges`` (keys as in docs/formats.md). The arrays cover the
    samples from ``edges[0]`` on (the last window takes the rest); the surface-only indices'
    blocks are counted from ``origin``, the log start [s]."""
    idx = np.searchsorted(t, edges)
    idx[-1] = t.size
    blocks = settings.short_window_s
    torque_blocks = _block_index(t, surface_torque, blocks, origin, float(edges[0]))
    rpm_blocks = _block_index(t, surface_speed, blocks, origin, float(edges[0]))
    stats = _window_stats(idx, bit_speed, surface_speed, settled, stopped, settings.stick_speed)
    windows: list[dict[str, Any]] = []
    for i, ((a, b), (ta, tb)) in enumerate(zip(zip(idx[:-1], idx[1:]), zip(edges[:-1], edges[1:]))):
        w: dict[str, Any] = {"t_start": float(ta), "t_end": float(tb)}
        n, n_ok = b - a, stats["settled"][i]
        gap_time = _overlaps(float(ta), float(tb), gaps)
        long_gap = any(b_ - a_ > restart_gap and a_ < tb and b_ > ta for a_, b_ in gaps)
        if gap_time > 0.1 * (tb - ta) or long_gap or n < 2:
            w["severity"] = "gap"
        elif stats["stopped"][i] > 0.1 * n:
            w["severity"] = "stopped"
        elif n_ok < 0.5 * n:
            w["severity"] = "unsettled"
        else:
            mean, lo, hi = stats["mean"][i], stats["min"][i], stats["max"][i]
            ssi = float((hi - lo) / (2 * mean)) if mean > 0 else float("inf")
            if n_ok == n:
                ts, bit = t[a:b], bit_speed[a:b]
            else:
                ok = settled[a:b]
                ts, bit = t[a:b][ok], bit_speed[a:b][ok]
            surface_mean = stats["surface_mean"][i]
            w.update(
                severity=severity_of(ssi, settings.thresholds), ssi=ssi,
                period_s=dominant_period(ts, bit),
                torque_period_s=dominant_period(t[a:b], surface_torque[a:b]),
                stick_fraction=float(stats["stuck"][i] / n_ok),
                bit_speed_min=float(lo), bit_speed_mean=float(mean), bit_speed_max=float(hi),
                max_surface_ratio=float(hi / surface_mean) if surface_mean > 0 else None,
                torque_index=_median_in(*torque_blocks, ta, tb, blocks),
                rpm_index=_median_in(*rpm_blocks, ta, tb, blocks),
            )
        if w["severity"] not in SEVERITIES:
            w.update(ssi=None, period_s=None, torque_period_s=None, stick_fraction=None, bit_speed_min=None,
                     bit_speed_mean=None, bit_speed_max=None, max_surface_ratio=None, torque_index=None,
                     rpm_index=None)
        windows.append(w)
    return windows


def summarise(windows: list[dict[str, Any]], window: float, natural: float, settings: DetectorSettings,
               duration: float) -> Detection:
    classified = [w for w in windows if w["severity"] in SEVERITIES]
    lengths = np.array([w["t_end"] - w["t_start"] for w in classified])
    oscillating = [w for w in classified if w["severity"] != "none"]
    if classified:
        ssi = float(np.median([w["ssi"] for w in classified]))
        stick = float(np.sum(lengths * [w["stick_fraction"] for w in classified]) / lengths.sum())
        worst = max((w["severity"] for w in classified), key=SEVERITIES.index)
        overall = {"severity": severity_of(ssi, settings.thresholds), "worst": worst, "ssi": ssi,
                   "period_s": _median([w["period_s"] for w in oscillating]), "stick_fraction": stick}
    else:
        overall = {"severity": None, "worst": None, "ssi": None, "period_s": None, "stick_fraction": None}
    share = {label: 0.0 for label in LABELS}
    for w in windows:
        share[w["severity"]] += (w["t_end"] - w["t_start"]) / duration if duration > 0 else 0.0
    events = []
    run: list[dict[str, Any]] = []
    for w in [*windows, {"severity": "none"}]:
        if w["severity"] in SEVERITIES[2:]:
            run.append(w)
            continue
        if len(run) >= settings.event_windows:
            events.append({
                "t_start": run[0]["t_start"], "t_end": run[-1]["t_end"],
                "worst": max((r["severity"] for r in run), key=SEVERITIES.index),
                "period_s": _median([r["period_s"] for r in run]),
                "windows": len(run),
            })
        run = []
    return Detection(
        windows=windows, window_s=window,
        period_s=_median([w["period_s"] for w in oscillating]),
        torque_period_s=_median([w["torque_period_s"] for w in oscillating]),
        natural_period_s=natural, overall=overall, severity_fraction=share, events=events, settings=settings,
    )
