"""Stick-slip detection: severity, period and events, window by window.

Scale-free (docs/model.md, 13): every length and speed follows the log's sampling, the
string's first natural period and the surface speed, unless the detector file sets an
absolute one. The log is cut into consecutive windows of equal length (the last one takes
the remainder). The default length is :attr:`DetectorSettings.periods` (three) stick-slip
periods as computed, the period being the median over provisional windows of
:data:`PROVISIONAL_PERIODS` natural periods that mostly rotate, are settled and past the
wind-up, and swing at least as much as ``mild`` (or the string's first natural period when
none does); at least :data:`WINDOW_MIN_SAMPLES` sample steps. Along a geometry's bit depth
the natural period is a step function of time (:class:`NaturalPeriods`) and the log is cut
into stages (:func:`plan_stages`: within :data:`STAGE_RATIO` in natural period, cut in the
middle of a connection's stop), each with its own provisional windows, period search and
window length by the same rule (docs/model.md, 16). Not classified, but labelled:

* ``gap``: the window overlaps a gap longer than the estimator's restart limit, or its gaps
  add up to more than a tenth of it (shorter gaps are predicted through);
* ``stopped``: the rotary is not turning (below ``rotating_share`` of the log's 90th
  percentile of surface speed) for more than a tenth of it (missing samples do not count);
* ``windup``: more than half of it lies after rotation starts and before the bit first
  turns faster than :data:`BREAK_FREE_SHARE` of the surface speed (such samples are left
  out of every window's statistics);
* ``unsettled``: more than half its samples have an estimated bit-speed standard deviation
  above twice the estimator's steady-state one (its start-up at the log start and after
  restarts, and stretches without measurements; such samples are left out of every
  window's statistics);
* ``unresolved``: the log's step is longer than a :data:`RESOLVE_SAMPLES`-th of the first
  natural period (reason ``sampling``), or the estimated bit speed's swing is not larger
  than its own ±2σ band, a band wide enough to hide ``mild`` stick-slip (reason ``band``,
  :func:`band_hides`); the window keeps only its surface-only figures.

Each window's ``reason`` says why it is not classified (``gap``, ``stopped``, ``windup``,
``unsettled``, ``sampling``, ``band``; ``None`` for a classified window; the summary adds
the log's own reasons, drillscope.pipeline.summary).

Every other window gets, from bit speed (estimated or measured; an estimate is read as
zero where it is below zero, :func:`clip_estimate`):

* the swing index ``SSI = (max − min) / (2·mean)`` and its class: ``none`` < 0.2 ≤
  ``mild`` < 0.5 ≤ ``moderate`` < 1.0 ≤ ``severe`` < 1.5 ≤ ``critical`` (thresholds
  configurable);
* the stick fraction (share of time below ``stick_share`` of the window's mean surface
  speed, or ``stick_speed``), bit-speed minimum, mean and maximum, and the ratio of the
  maximum to the mean surface speed;
* the period from bit speed (``None`` for class ``none``) and, independently, from surface
  torque (the first autocorrelation peak within :func:`period_lags` within 85 % of the
  highest, refined by a parabola; ``None`` when the peak correlation is below 0.3: no
  oscillation);
* the surface-only indices of rig practice, each the median over the :func:`short_window`
  (3 s) blocks (counted from the log start) inside the window: ``(Tmax − Tmin)/Tmean`` of
  surface torque and ``(RPMmax − RPMmin)/RPMmean`` of surface speed.

The overall severity is the class of the time-weighted median SSI of the classified
windows. Events: runs of at least ``event_windows`` (two) consecutive windows classed
above ``mild``, each with start, end, worst class and period (median of its windows).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..io.strided import median_step
from ..string.modes import natural_period
from ..string.params import PAPER_STRING
from ..tomlio import read_toml
from .kernels import batched_periods, block_medians, block_values, mostly_usable, window_sums, windup_flags

__all__ = ["SEVERITIES", "LABELS", "DetectorSettings", "Detection", "Clipped", "clip_estimate", "detect",
           "detector_inputs",
           "load_detector_settings",
           "natural_period", "stick_speed", "severity_of", "dominant_period", "provisional_edges",
           "provisional_periods",
           "window_length", "window_edges", "sample_masks", "check_lengths", "classify_windows", "summarise",
           "period_lags", "resolves", "with_rotating_speed", "short_window", "windup_mask", "weighted_median",
           "DETECTOR_REASONS", "band_hides", "window_band", "NaturalPeriods", "Stages", "plan_stages",
           "stage_provisional_periods", "stage_window_lengths", "stage_window_edges", "stage_summary",
           "staged_detection", "STAGE_RATIO", "STAGE_MIN_WINDOWS"]

SEVERITIES = ("none", "mild", "moderate", "severe", "critical")
#: Every window label: a severity class, or why the window is not classified.
LABELS = (*SEVERITIES, "stopped", "gap", "unsettled", "windup", "unresolved")
#: Why a window is not classified, as the detector sees it (the labels, and an
#: ``unresolved`` window's two causes).
DETECTOR_REASONS = ("gap", "stopped", "windup", "unsettled", "sampling", "band")
#: Samples whose bit-speed standard deviation exceeds this multiple of the estimator's
#: steady-state one are "unsettled" (its start-up, at the log start and after restarts,
#: and stretches predicted without measurements).
UNSETTLED_STD = 2.0
#: The period search runs from this many sample steps (or a quarter of the natural period,
#: whichever is longer) ...
PERIOD_MIN_SAMPLES = 4
PERIOD_MIN_NATURAL = 0.25
#: ... to this many natural periods (or half the samples' span, whichever is shorter).
PERIOD_MAX_NATURAL = 12.0
#: A search that no string bounds (a measured bit speed, or no string: :func:`period_lags`)
#: reaches a third of a provisional window's span (three cycles at least in it), half of a
#: detection window's (docs/model.md, 18).
UNBOUNDED_SPAN_PARTS = 3
#: An unbounded search resamples a provisional window to at most this many steps (2**17:
#: 131 s at 1 kHz kept as logged; a longer or faster window gets a wider step), so its
#: cost is bounded whatever the sampling rate (docs/model.md, 18).
UNBOUNDED_MAX_POINTS = 1 << 17
#: The period search's grid is at most this fraction of its shortest period (finer
#: samples are kept as they are; the parabola refines below it).
PERIOD_GRID = 1.0 / 30.0
#: A log whose first natural period spans fewer sample steps than this cannot show the
#: string's oscillation: its windows are ``unresolved``.
RESOLVE_SAMPLES = 4.0
#: Defaults of the speed-relative thresholds (documented in :class:`DetectorSettings`).
STICK_SHARE = 0.1
ROTATING_SHARE = 0.05
ROTATING_PERCENTILE = 90.0
#: The bit breaks free (ends a wind-up) once its speed exceeds this share of the surface speed.
BREAK_FREE_SHARE = 0.5
#: Rig practice's surface-index block [s], and the fewest samples such a block must hold.
SHORT_WINDOW = 3.0
SHORT_SAMPLES = 3
_MIN_CORRELATION = 0.3
_PEAK_SHARE = 0.85
#: The summary warns of the estimate's undershoot (:func:`clip_estimate`) when more than
#: this share of the rotating samples lie below minus the stick speed (docs/model.md, 13).
CLIP_WARN_SHARE = 0.05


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
    stick_speed : float or None
        Bit speed below which the bit counts as stuck [rad/s]; ``None``: ``stick_share``
        of the window's mean surface speed.
    stick_share : float
        Share of the window's mean surface speed below which the bit is stuck [-].
    short_window_s : float or None
        Sub-window of the surface-only indices [s]; ``None``: rig practice's 3 s, or
        three sample steps where that is longer.
    event_windows : int
        Consecutive windows above ``mild`` that make an event.
    rotating_speed : float or None
        Surface speed below which the rotary counts as stopped [rad/s]; ``None``:
        ``rotating_share`` of the log's 90th percentile of the surface speed's magnitude.
    rotating_share : float
        Share of that percentile below which the rotary counts as stopped [-].
    """

    thresholds: tuple[float, float, float, float] = (0.2, 0.5, 1.0, 1.5)
    window_s: float | None = None
    periods: float = 3.0
    stick_speed: float | None = None
    stick_share: float = STICK_SHARE
    short_window_s: float | None = None
    event_windows: int = 2
    rotating_speed: float | None = None
    rotating_share: float = ROTATING_SHARE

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
    unknown = set(doc) - {"severity", "detector", "rig_state"}  # [rig_state]: drillscope.detect.rigstate
    if unknown:
        raise ParameterError(f"{path}: unknown table [{sorted(unknown)[0]}]; use [severity], [detector] and "
                             "[rig_state].")
    sev = doc.get("severity", {})
    bad = set(sev) - set(SEVERITIES[1:])
    if bad:
        raise ParameterError(f"{path}: [severity] has unknown key {sorted(bad)[0]!r}; use mild, moderate, severe, "
                             "critical.")
    thresholds = tuple(_number(path, f"severity.{k}", sev.get(k, d))
                       for k, d in zip(SEVERITIES[1:], settings.thresholds))
    if not all(0 < a < b for a, b in zip(thresholds, thresholds[1:])) or thresholds[0] <= 0:
        raise ParameterError(f"{path}: [severity] thresholds {list(thresholds)} must be positive and increasing "
                             "(mild < moderate < severe < critical).")
    det = dict(doc.get("detector", {}))
    fields = {"window_s", "periods", "stick_speed", "stick_share", "short_window_s", "event_windows", "rotating_speed",
              "rotating_share"}
    bad = set(det) - fields
    if bad:
        raise ParameterError(f"{path}: [detector] has unknown key {sorted(bad)[0]!r}; use one of "
                             f"{', '.join(sorted(fields))}.")
    values = {k: _number(path, f"detector.{k}", v) for k, v in det.items()}
    if "event_windows" in values and not values["event_windows"] <= 10_000:  # an integer field, bounded
        raise ParameterError(f"{path}: detector.event_windows = {values['event_windows']:g} is more than the 10000 "
                             "consecutive windows an event may need; give a whole number from 1 to 10000.")
    for k, v in values.items():
        if (v <= 0 or (k == "periods" and v < 1) or (k == "event_windows" and v != int(v))
                or (k.endswith("_share") and v >= 1)):
            raise ParameterError(f"{path}: detector.{k} = {v:g} is impossible; give a positive "
                                 f"{'whole number' if k == 'event_windows' else 'number'}.")
    if "event_windows" in values:
        values["event_windows"] = int(values["event_windows"])
    return replace(settings, thresholds=thresholds, **values)  # type: ignore[arg-type]


def _number(path: str | Path, key: str, value: object) -> float:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**15:  # TOML integers are unbounded
        raise ParameterError(f"{path}: {key} = {value:.3g} is out of range; give a number below 1e15.")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ParameterError(f"{path}: {key} = {value!r} is not a number; write a plain number.")
    return float(value)


def severity_of(ssi: float, thresholds: tuple[float, ...]) -> str:
    """The severity class of a swing index."""
    return SEVERITIES[int(np.searchsorted(np.asarray(thresholds), ssi, side="right"))]


def stick_speed(settings: DetectorSettings, surface_mean: float) -> float:
    """Bit speed [rad/s] below which the bit is stuck: ``settings.stick_speed``, else
    ``stick_share`` of the mean surface speed ``surface_mean`` [rad/s]."""
    return settings.stick_speed if settings.stick_speed is not None else settings.stick_share * abs(surface_mean)


def period_lags(step: float, natural: float | None, measured: bool = False) -> tuple[float, float]:
    """Shortest and longest period [s] the search considers on samples every ``step`` [s]
    for a string of first natural period ``natural`` [s]: from :data:`PERIOD_MIN_SAMPLES`
    steps (or :data:`PERIOD_MIN_NATURAL` natural periods, if longer) to
    :data:`PERIOD_MAX_NATURAL` natural periods.

    A ``measured`` bit speed needs no string, and without a string (``natural`` ``None``)
    there is none to follow: the search then runs from :data:`PERIOD_MIN_SAMPLES` steps and
    is unbounded above (``inf``; the windows' spans bound it: a third of a provisional
    window's, :data:`UNBOUNDED_SPAN_PARTS`, half of a detection window's; docs/model.md, 18)."""
    if measured or natural is None or not natural > 0:
        return PERIOD_MIN_SAMPLES * step, np.inf
    return max(PERIOD_MIN_SAMPLES * step, PERIOD_MIN_NATURAL * natural), PERIOD_MAX_NATURAL * natural


#: Provisional windows last this many natural periods: 120 s for the paper's string (whose
#: first natural period is 13.63 s).
PROVISIONAL_PERIODS = 120.0 / natural_period(PAPER_STRING)
_PAPER_NATURAL = natural_period(PAPER_STRING)


def dominant_period(t: np.ndarray, x: np.ndarray, lags: tuple[float, float] | None = None) -> float | None:
    """Period [s] of the strongest oscillation of ``x`` within ``lags``, or ``None``.

    ``lags`` (shortest, longest) defaults to :func:`period_lags` without a string; the
    longest is also at most half the samples' span. The samples are resampled to their
    median step, or to :data:`PERIOD_GRID` of the shortest lag where that is finer. After
    the biased autocorrelation's first dip below zero, the first peak in the lag range that
    reaches 85 % of the highest one (a periodic signal's peaks at T, 2T, ... are nearly
    equal) is the period, refined by a parabola through it and its neighbours, if the
    highest peak's correlation is at least 0.3. (:func:`window_periods` searches many
    windows at once.)
    """
    if lags is None:
        ok = np.isfinite(x)
        if ok.sum() < 8:
            return None
        median = float(np.median(np.diff(t[ok])))
        if not median > 0:
            return None
        lags = period_lags(median, None)
    found = window_periods(t, x, np.array([0]), np.array([t.size]), lags)[0]
    return None if np.isnan(found) else float(found)


def window_periods(t: np.ndarray, x: np.ndarray, a: np.ndarray, b: np.ndarray, lags: tuple[float, float],
                   mask: np.ndarray | None = None, use_mask: np.ndarray | None = None, span_parts: int = 2,
                   max_points: int = 0) -> np.ndarray:
    """:func:`dominant_period` [s] of the samples ``a[i]:b[i]`` of ``t`` [s] and ``x``,
    every window at once (NaN where there is none); where ``use_mask[i]``, only the
    samples where ``mask`` holds count. ``span_parts`` and ``max_points`` bound the lags
    and the grid (:func:`drillscope.detect.kernels.batched_periods`)."""
    return batched_periods(t, x, a, b, lags, grid_share=PERIOD_GRID, min_correlation=_MIN_CORRELATION,
                           peak_share=_PEAK_SHARE, mask=mask, use_mask=use_mask, span_parts=span_parts,
                           max_points=max_points)


def _or_none(value: float) -> float | None:
    return None if np.isnan(value) else float(value)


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
        With the rotating speed resolved (:func:`with_rotating_speed`).
    notes : list of str
        What the log cannot show and why (sentences without the final period).
    clipped : Clipped or None
        The estimated bit speed's samples read as zero (:func:`clip_estimate`); ``None``
        for a measured bit speed, which is read as it is.
    stages : list of dict
        Along a geometry's depth, each stage's figures (:func:`stage_summary`: its span,
        natural period, window length, provisional and windows' stick-slip period); empty
        for a log of one stage.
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
    notes: list[str] = field(default_factory=list)
    clipped: Clipped | None = None
    stages: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class Clipped:
    """The samples of an estimated bit speed that detection reads as zero (:func:`clip_estimate`).

    Attributes
    ----------
    samples : int
        Samples below zero (read as zero).
    minimum : float or None
        The most negative estimate [rad/s] (``None`` when none is below zero).
    rotating : int
        Settled samples (:func:`sample_masks`: past the filter's start-up and restarts) with
        a known bit speed and the rotary turning (surface speed above ``rotating_speed``).
    below_stick : int
        Of those, the samples below minus the stick speed (:func:`stick_speed` at the
        sample's own surface speed).
    """

    samples: int = 0
    minimum: float | None = None
    rotating: int = 0
    below_stick: int = 0

    def add(self, other: Clipped) -> Clipped:
        """The counts of both (of consecutive parts of one log)."""
        lows = [m for m in (self.minimum, other.minimum) if m is not None]
        return Clipped(self.samples + other.samples, min(lows) if lows else None, self.rotating + other.rotating,
                       self.below_stick + other.below_stick)

    def as_dict(self) -> dict[str, Any]:
        """Plain types, for JSON (``bit_speed_min`` [rad/s] the most negative estimate)."""
        return {"samples": self.samples, "bit_speed_min": self.minimum, "rotating_samples": self.rotating,
                "below_stick": self.below_stick}

    def note(self) -> str | None:
        """The warning when more than :data:`CLIP_WARN_SHARE` of the rotating samples lie
        below minus the stick speed (a sentence without the final period), else ``None``."""
        if not self.rotating or self.below_stick <= CLIP_WARN_SHARE * self.rotating:
            return None
        lowest = f" (the lowest estimate {self.minimum:.3g} rad/s)" if self.minimum is not None else ""
        return ("the estimated bit speed is below minus the stick speed on "
                f"{100 * self.below_stick / self.rotating:.3g} % "
                f"of the settled rotating samples{lowest} and detection reads it as zero there "
                "(docs/model.md, 13); an undershoot this large may mean that the string model does not fit the log")


def clip_estimate(bit_speed: np.ndarray, surface_speed: np.ndarray, settings: DetectorSettings,
                  settled: np.ndarray | None = None) -> tuple[np.ndarray, Clipped]:
    """The estimated bit speed [rad/s] as detection reads it: zero where it is below zero,
    and the counts of those samples.

    The bit of a string turning forwards (a backwards string's signs flipped) is held at
    zero by its friction in a stick; the linear smoother cannot follow the stick's kink and
    undershoots below zero, which widens the window's ``max − min`` (docs/model.md, 13).
    Only an estimate is clipped, never a measured bit speed; the estimates table keeps the
    estimate as it is. NaN stays NaN.

    Parameters
    ----------
    bit_speed : ndarray
        Estimated bit speed [rad/s], turning forwards.
    surface_speed : ndarray
        Surface speed [rad/s] (NaN where missing), for the rotating samples and the stick
        speed.
    settings : DetectorSettings
        With ``rotating_speed`` resolved (:func:`with_rotating_speed`).
    settled : ndarray of bool or None
        The settled samples (:func:`sample_masks`), which alone count towards ``rotating``
        and ``below_stick``: the filter's start-up and restarts are not an undershoot of the
        model; ``None``: every sample.

    Returns
    -------
    clipped : ndarray
        ``max(bit_speed, 0)`` [rad/s].
    counts : Clipped
    """
    with np.errstate(invalid="ignore"):
        below = bit_speed < 0
        surface = np.abs(surface_speed)
        rotating = np.isfinite(bit_speed) & (surface > (settings.rotating_speed or 0.0))
        if settled is not None:
            rotating &= settled
        stick = settings.stick_speed if settings.stick_speed is not None else settings.stick_share * surface
        deep = rotating & (bit_speed < -stick)
    n = int(np.count_nonzero(below))
    counts = Clipped(n, float(bit_speed[below].min()) if n else None, int(np.count_nonzero(rotating)),
                     int(np.count_nonzero(deep)))
    return (np.where(below, 0.0, bit_speed) if n else bit_speed), counts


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
    return starts, block_values(x, np.searchsorted(t, starts))


def _window_stats(idx: np.ndarray, bit: np.ndarray, surface: np.ndarray, settled: np.ndarray, stopped: np.ndarray,
                  windup: np.ndarray, settings: DetectorSettings) -> dict[str, np.ndarray]:
    """Per window (sample ranges ``idx[i]:idx[i+1]``, none empty at the front): counts of
    settled, stopped, wound-up and stuck samples, and the settled bit speed's min, mean and
    max. The stick speed is ``settings.stick_speed``, else ``stick_share`` of the window's
    mean surface speed (:func:`stick_speed`)."""
    if not bit.size:  # no samples: every window is empty
        zeros = np.zeros(idx.size - 1)
        return dict.fromkeys(("settled", "stopped", "wound", "stuck", "min", "max", "mean", "surface_mean"), zeros)
    return window_sums(np.minimum(idx[:-1], bit.size - 1), bit, surface, settled, stopped, windup,
                       settings.stick_speed, settings.stick_share)


def _edges(t0: float, t1: float, length: float, max_windows: int = 1 << 21) -> np.ndarray:
    """Edges [s] of windows ``length`` [s] long from ``t0`` to ``t1``, the last taking the
    remainder; refused in one sentence past ``max_windows`` windows (2 097 152: eight months of
    10 s windows), before anything is sized by the span (the readers bound a log's span by its
    samples, :data:`drillscope.io.qc.MAX_SPAN_RATIO`)."""
    span = t1 - t0
    if not (np.isfinite(span) and np.isfinite(length) and length > 0):
        raise ParameterError(f"windows of {length:g} s over a log of {span:g} s cannot be made; give a positive "
                             "finite window length and a log with finite times.")
    if span / length > max_windows:
        raise ParameterError(f"a log spanning {span:g} s would be cut into {span / length:.3g} windows of "
                             f"{length:g} s, more than the {max_windows} drillscope makes; cut the log at its gaps, "
                             "or give a longer window.")
    count = max(1, int(span // length))
    edges = t0 + np.arange(count + 1) * length
    edges[-1] = t1
    return edges


def _overlaps(a: float, b: float, spans: list[tuple[float, float]]) -> float:
    """Total length [s] of ``spans`` inside ``[a, b]``."""
    return float(sum(max(0.0, min(b, y) - max(a, x)) for x, y in spans))


def provisional_edges(t0: float, t1: float, natural: float | None = None) -> np.ndarray:
    """Edges [s] of the provisional windows that choose the window length:
    :data:`PROVISIONAL_PERIODS` natural periods ``natural`` [s] long (120 s without one)."""
    return _edges(t0, t1, 120.0 if natural is None else PROVISIONAL_PERIODS * natural)


def provisional_periods(t: np.ndarray, bit: np.ndarray, usable: np.ndarray, edges: np.ndarray,
                        settings: DetectorSettings, lags: tuple[float, float] | None = None,
                        swing: bool = True) -> list[float | None]:
    """Periods [s] of the provisional windows between ``edges`` that are mostly usable (nine
    tenths rotating and settled; the rest is left out) and swing at least as much as
    ``mild`` (unless not ``swing``: a surface torque's periods) (``None`` where such a
    window shows no period). The arrays cover the samples from ``edges[0]`` on; the last
    window takes the rest. ``lags`` bound the period search (:func:`period_lags`); lags that
    no string bounds (an infinite longest: a measured bit speed, or no string) reach a
    third of each window's span (:data:`UNBOUNDED_SPAN_PARTS`) on a grid of at most
    :data:`UNBOUNDED_MAX_POINTS` steps."""
    idx = np.searchsorted(t, edges)
    idx[-1] = t.size
    chosen = mostly_usable(bit, usable, idx[:-1], idx[1:], 0.9, swing, settings.thresholds[0])  # none if empty
    a, b = idx[:-1][chosen], idx[1:][chosen]
    if lags is None:  # each window's own lags, from its median step
        return [dominant_period(t[i:j][usable[i:j]], bit[i:j][usable[i:j]]) for i, j in zip(a, b)]
    unbounded = not np.isfinite(lags[1])
    return [_or_none(p) for p in window_periods(t, bit, a, b, lags, usable, np.ones(a.size, bool),
                                                span_parts=UNBOUNDED_SPAN_PARTS if unbounded else 2,
                                                max_points=UNBOUNDED_MAX_POINTS if unbounded else 0)]


#: A chosen window holds at least this many sample steps (it matters only where the
#: natural period spans fewer than :data:`RESOLVE_SAMPLES` of them).
WINDOW_MIN_SAMPLES = 12


def window_length(periods: list[float | None], settings: DetectorSettings, natural: float | None,
                  step: float = 0.0) -> tuple[float, float | None]:
    """Window length [s]: the configured one, else ``periods`` times the median of the
    provisional windows' periods (the natural period when there is none; the paper's
    string's without a string, ``natural`` ``None``), at least :data:`WINDOW_MIN_SAMPLES`
    steps ``step`` [s]; and that median."""
    if settings.window_s is not None:
        return settings.window_s, None
    period = _median(periods)
    fallback = natural if natural is not None else _PAPER_NATURAL
    return max(settings.periods * (period or fallback), WINDOW_MIN_SAMPLES * step), period


#: Along a geometry's bit depth (docs/model.md, 16, "Windows that follow the string"): a
#: stage is a run of consecutive depth stretches whose first natural periods lie within this
#: ratio of each other. A stage's windows are sized by the median period of its provisional
#: windows, so its local period lies within this ratio of that median (within its square
#: root where the period grows evenly through the stage): a window of three periods holds at
#: least 3 / 1.4 = 2.1 local cycles (2.5 where it grows evenly), and the window's search,
#: which reaches half a window (1.5 periods), still reaches the longest local period.
STAGE_RATIO = 1.4
#: A stage shorter than this many windows of ``periods`` natural periods joins its
#: neighbour nearer in natural period (a connection's short stretch at a depth between).
STAGE_MIN_WINDOWS = 2.0


@dataclass(frozen=True)
class NaturalPeriods:
    """The string's first natural period as a step function of time, for a geometry rebuilt
    along the bit depth (drillscope.estimation.estimator.estimate_along_depth's segments,
    drillscope.pipeline.steps.natural_periods_of).

    Attributes
    ----------
    starts : ndarray
        Where each piece starts [s], increasing (the first holds from the log start, the
        last to its end).
    periods : ndarray
        Each piece's first natural period [s].
    median : float
        The log's one natural period [s] (the pieces' median over the samples), which the
        notes and a log of one stage take.
    stops : ndarray
        The top drive's stops (connections) as rows of start and end [s]
        (drillscope.estimation.estimator.stop_runs); stages are cut in their middle.
    """

    starts: np.ndarray
    periods: np.ndarray
    median: float
    stops: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True)
class Stages:
    """The stretches of a log whose windows are sized apart (:func:`plan_stages`).

    Attributes
    ----------
    edges : ndarray
        Stage boundaries [s] (one more than the stages).
    natural : tuple of float or None
        Each stage's first natural period [s] (``None``: no string).
    provisional : ndarray
        Edges [s] of every stage's provisional windows (:data:`PROVISIONAL_PERIODS` of its
        natural period from its start, the last taking the stage's remainder), end to end.
    owner : ndarray of int
        The stage of each provisional window.
    """

    edges: np.ndarray
    natural: tuple[float | None, ...]
    provisional: np.ndarray
    owner: np.ndarray

    @property
    def staged(self) -> bool:
        """Whether the log has more than one stage (a lumped string's has one)."""
        return len(self.natural) > 1


_Piece = tuple[float, float, float]  # start [s], end [s], natural period [s]


def plan_stages(t0: float, t1: float, natural: float | NaturalPeriods | None, periods: float = 3.0) -> Stages:
    """The stages of a log from ``t0`` to ``t1`` [s] (:class:`Stages`).

    A constant ``natural`` period [s] (or ``None``: no string) makes one stage, whose
    provisional windows are :func:`provisional_edges` (the lumped string's detection, as
    before stages). Along a geometry's depth (``natural`` a :class:`NaturalPeriods`) the
    pieces are cut until every stage's natural periods lie within :data:`STAGE_RATIO` of
    each other: at the stop (connection) across which the natural period steps most, else
    (a stage drilled without a stop) at the largest step between neighbouring pieces; a
    stage shorter than :data:`STAGE_MIN_WINDOWS` windows of ``periods`` natural periods then
    joins its neighbour nearer in natural period (the shortest first). A cut at a stop lies
    in the stop's middle, so that the windows on either side that overlap the connection
    are mostly stopped. Each stage's natural period is the time-weighted median of its
    pieces'. A log of one stage takes ``natural.median``."""
    if isinstance(natural, NaturalPeriods):
        stops = np.asarray(natural.stops, float).reshape(-1, 2)
        groups = _stage_groups(t0, t1, natural, periods, stops)
        if len(groups) > 1:
            naturals = tuple(_group_natural(g) for g in groups)
            cuts = [t0]
            for g, following in zip(groups[1:], [*(h[0][0] for h in groups[2:]), t1]):
                at = _cut(g[0][0], stops)
                cuts.append(at if cuts[-1] < at < following else g[0][0])  # within its neighbours
            edges = np.array([*cuts, t1], float)
            parts = [provisional_edges(float(a), float(b), n) for a, b, n in zip(edges[:-1], edges[1:], naturals)]
            provisional = np.concatenate([parts[0], *(p[1:] for p in parts[1:])])
            owner = np.concatenate([np.full(p.size - 1, k, np.int64) for k, p in enumerate(parts)])
            return Stages(edges, naturals, provisional, owner)
        natural = natural.median
    provisional = provisional_edges(t0, t1, natural)
    return Stages(np.array([t0, t1], float), (natural,), provisional, np.zeros(provisional.size - 1, np.int64))


def _group_natural(group: list[_Piece]) -> float:
    """The time-weighted (lower) median natural period [s] of a stage's pieces."""
    return float(weighted_median([p for _, _, p in group], [b - a for a, b, _ in group]))  # type: ignore[arg-type]


def _stop_at(times: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """Per time [s], the stop (row of ``stops``, disjoint and in order) it lies in, ends
    included; -1 for none."""
    k = np.searchsorted(stops[:, 0], times, side="right") - 1
    inside = (k >= 0) & (times <= stops[np.maximum(k, 0), 1]) if stops.size else np.zeros(times.size, bool)
    return np.where(inside, k, -1)


def _cut(time: float, stops: np.ndarray) -> float:
    """A stage boundary at ``time`` [s]: the middle of the stop it lies in, else itself."""
    k = int(_stop_at(np.array([time]), stops)[0])
    return time if k < 0 else float(0.5 * (stops[k, 0] + stops[k, 1]))


def _stage_groups(t0: float, t1: float, natural: NaturalPeriods, periods: float,
                  stops: np.ndarray) -> list[list[_Piece]]:
    """The pieces of :func:`plan_stages`'s stages."""
    starts = np.clip(np.asarray(natural.starts, float), t0, t1)
    if starts.size:
        starts[0] = t0
    ends = np.append(starts[1:], t1)
    pieces = [(float(a), float(b), float(p)) for a, b, p in zip(starts, ends, natural.periods)
              if b > a and np.isfinite(p) and p > 0]
    if not pieces:
        return [[(t0, t1, natural.median)]]
    # a piece wholly inside a stop (a depth read before the connection's end, or none while
    # stopped) goes with the stand after it: it takes that stand's period, last first
    inside = _stop_at(np.array([a for a, _, _ in pieces]), stops)
    for i in range(len(pieces) - 2, -1, -1):
        a, b, _ = pieces[i]
        if inside[i] >= 0 and b <= stops[inside[i], 1]:
            pieces[i] = (a, b, pieces[i + 1][2])
    begin = np.array([a for a, _, _ in pieces])
    value = np.log([p for _, _, p in pieces])
    # per boundary k (between pieces k - 1 and k): the step to its neighbour, and where it
    # lies in a stop, the step across the whole stop (the piece before it to the one holding its end)
    step = np.abs(np.diff(value, prepend=value[0]))
    stop = _stop_at(begin, stops)
    later = np.flatnonzero((stop >= 0) & (np.diff(stop, prepend=-1) == 0))  # a stop's later boundaries:
    step[later], stop[later] = 0.0, -1  # its pieces go with the stage after it
    across = np.zeros(begin.size)
    at = np.flatnonzero(stop >= 0)
    if at.size:
        before = np.maximum(np.searchsorted(begin, stops[stop[at], 0], side="left") - 1, 0)
        after = np.searchsorted(begin, stops[stop[at], 1], side="right") - 1
        across[at] = np.abs(value[after] - value[before])
    ranges: list[tuple[int, int]] = []
    todo = [(0, len(pieces))]
    while todo:
        lo, hi = todo.pop()
        if value[lo:hi].max() - value[lo:hi].min() <= np.log(STAGE_RATIO):
            ranges.append((lo, hi))
            continue
        inner = across[lo + 1:hi]  # a cut at the stop across which the period steps most, else the largest step
        k = lo + 1 + int(np.argmax(inner if inner.max() > 0 else step[lo + 1:hi]))
        todo += [(k, hi), (lo, k)]  # the earlier part next
    groups = [pieces[lo:hi] for lo, hi in ranges]
    naturals = [_group_natural(g) for g in groups]
    while len(groups) > 1:
        short = [(g[-1][1] - g[0][0]) / (STAGE_MIN_WINDOWS * periods * n) for g, n in zip(groups, naturals)]
        k = int(np.argmin(short))
        if short[k] >= 1.0:
            break
        near = [j for j in (k - 1, k + 1) if 0 <= j < len(groups)]
        j = min(near, key=lambda j: abs(np.log(naturals[j]) - np.log(naturals[k])))
        lo, hi = min(j, k), max(j, k)
        groups[lo:hi + 1] = [groups[lo] + groups[hi]]
        naturals[lo:hi + 1] = [_group_natural(groups[lo])]
    return groups


def stage_provisional_periods(t: np.ndarray, x: np.ndarray, usable: np.ndarray, stages: Stages, first: int,
                              last: int, settings: DetectorSettings, step: float, unbounded: bool,
                              swing: bool = True) -> list[tuple[int, float | None]]:
    """The periods [s] of the provisional windows ``first`` to ``last − 1`` of ``stages``
    (:func:`provisional_periods` over each stage's own lags, :func:`period_lags`), each with
    its stage: the arrays cover the samples from the first one's start on, the last window
    taking the rest (the whole log, or a chunk of it: drillscope.pipeline.longlog). A stage
    whose natural period the log's ``step`` does not resolve (:func:`resolves`) has none,
    unless ``unbounded`` (a measured bit speed, or no string); with a configured window
    length there are none."""
    out: list[tuple[int, float | None]] = []
    if settings.window_s is not None or last <= first:
        return out
    owner = stages.owner[first:last]
    for k in dict.fromkeys(owner.tolist()):
        natural = stages.natural[k]
        if not (unbounded or natural is None or resolves(natural, step)):
            continue
        chosen = np.flatnonzero(owner == k)
        i, j = first + int(chosen[0]), first + int(chosen[-1]) + 1
        edges = stages.provisional[i:j + 1]
        lo = int(np.searchsorted(t, edges[0]))
        hi = t.size if j == last else int(np.searchsorted(t, edges[-1]))
        lags = period_lags(step, natural, unbounded)  # as period_lags(step, natural, measured)
        found = provisional_periods(t[lo:hi], x[lo:hi], usable[lo:hi], edges, settings, lags, swing=swing)
        out.extend((k, p) for p in found)
    return out


def stage_window_lengths(found: list[tuple[int, float | None]], stages: Stages, settings: DetectorSettings,
                         step: float = 0.0) -> tuple[list[float], list[float | None]]:
    """Each stage's window length [s] and provisional period [s] (``None`` where it found
    none) from the provisional windows' periods ``found`` (:func:`stage_provisional_periods`):
    :func:`window_length` over each stage's own. Along the depth, a stage without a period
    of its own takes its natural period times the median ratio of the other stages' periods
    to their natural periods (the stick-slip period follows the natural period), or its
    natural period where no stage has one."""
    if not stages.staged:
        window, period = window_length([p for _, p in found], settings, stages.natural[0], step)
        return [window], [period]
    own = [_median([p for k, p in found if k == i]) for i in range(len(stages.natural))]
    ratios = [p / n for p, n in zip(own, stages.natural) if p is not None and n]
    ratio = float(np.median(ratios)) if ratios else None
    lengths, chosen = [], []
    for period, natural in zip(own, stages.natural):
        guess = period if period is not None or ratio is None or not natural else ratio * natural
        lengths.append(window_length([guess], settings, natural, step)[0])
        chosen.append(period)
    return lengths, chosen


def stage_window_edges(stages: Stages, lengths: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Edges [s] of the detection windows (each stage cut into windows of its own length
    from its start, the last taking its remainder: :func:`window_edges`), and each window's
    stage."""
    parts = [window_edges(float(a), float(b), w) for a, b, w in zip(stages.edges[:-1], stages.edges[1:], lengths)]
    edges = np.concatenate([parts[0], *(p[1:] for p in parts[1:])])
    owner = np.concatenate([np.full(p.size - 1, k, np.int64) for k, p in enumerate(parts)])
    return edges, owner


def stage_summary(windows: list[dict[str, Any]], stages: Stages, lengths: list[float], provisional: list[float | None],
                  owner: np.ndarray) -> tuple[float, list[dict[str, Any]]]:
    """The window length a staged detection reports (the time-weighted median of its
    stages') and each stage's figures: span, natural period, window length, provisional
    period, windows and their median stick-slip period (``None`` where no window of the
    stage shows stick-slip)."""
    spans = np.diff(stages.edges)
    rows = []
    for k, (a, b) in enumerate(zip(stages.edges[:-1], stages.edges[1:])):
        mine = [w for w, o in zip(windows, owner) if o == k]
        rows.append({"t_start": float(a), "t_end": float(b), "natural_period_s": stages.natural[k],
                     "window_s": float(lengths[k]), "provisional_period_s": provisional[k], "windows": len(mine),
                     "period_s": _median([w["period_s"] for w in mine if w["severity"] in SEVERITIES[1:]])})
    return float(weighted_median(list(lengths), list(spans))), rows  # type: ignore[arg-type]


def window_band(idx: np.ndarray, std: np.ndarray | None, usable: np.ndarray, scale: float = 1.0) -> np.ndarray | None:
    """Per window (sample ranges ``idx[i]:idx[i+1]``) the full width of the estimate's ±2σ
    band [rad/s]: four times the mean bit-speed standard deviation ``std`` over its
    ``usable`` samples, times the model fit's band ``scale`` (the bands the report draws);
    NaN where it has none. ``None`` without a standard deviation (a measured speed)."""
    if std is None:
        return None
    ok = usable & np.isfinite(std)
    total = np.concatenate([[0.0], np.cumsum(np.where(ok, std, 0.0))])
    count = np.concatenate([[0], np.cumsum(ok)])
    a, b = np.minimum(idx[:-1], std.size), np.minimum(idx[1:], std.size)
    n = count[b] - count[a]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, 4.0 * scale * (total[b] - total[a]) / n, np.nan)


def band_hides(swing: float, band: float, mean: float, mild: float) -> bool:
    """Whether a window's class cannot be told from its estimate: its swing ``max − min``
    [rad/s] is not larger than the full width of its ±2σ ``band`` [rad/s], and a swing as
    large as the band would be ``mild`` [-, the SSI threshold] or more: a band narrower
    than that cannot hide stick-slip, so a smooth bit still reads ``none`` (docs/model.md, 19)."""
    if not np.isfinite(band) or swing > band:
        return False
    return not (mean > 0 and band / (2.0 * mean) < mild)


def resolves(natural: float, step: float) -> bool:
    """Whether samples every ``step`` [s] resolve a first natural period ``natural`` [s]
    (it spans at least :data:`RESOLVE_SAMPLES` steps)."""
    return natural >= RESOLVE_SAMPLES * step


def with_rotating_speed(settings: DetectorSettings, surface_speed: np.ndarray) -> DetectorSettings:
    """The settings with an absolute ``rotating_speed`` [rad/s]: the configured one, else
    ``rotating_share`` of the 90th percentile of ``|surface_speed|`` (finite samples; a
    strided subsample of a long log will do)."""
    if settings.rotating_speed is not None:
        return settings
    x = np.abs(surface_speed[np.isfinite(surface_speed)])
    reference = float(np.percentile(x, ROTATING_PERCENTILE)) if x.size else 0.0
    return replace(settings, rotating_speed=settings.rotating_share * reference)


def short_window(settings: DetectorSettings, step: float, window: float) -> tuple[float | None, str | None]:
    """The surface-only indices' block [s] (``short_window_s``, else rig practice's 3 s or
    :data:`SHORT_SAMPLES` steps where that is longer), or ``None`` and why not: a block
    must hold two steps at least and fit twice into a window."""
    length = settings.short_window_s
    if length is None:
        length = max(SHORT_WINDOW, SHORT_SAMPLES * step)
    if length < 2 * step:
        return None, (f"the surface-only indices are unavailable: their {length:g} s blocks hold fewer than two "
                      f"samples at {step:g} s steps")
    if length > 0.5 * window:
        return None, (f"the surface-only indices are unavailable: their {length:g} s blocks do not fit twice into "
                      f"the {window:.4g} s windows")
    return length, None


def sample_masks(bit_speed: np.ndarray, surface_speed: np.ndarray, bit_speed_std: np.ndarray | None,
                 steady_std: float | None, settings: DetectorSettings) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: settled (a known bit speed, not unsettled) and stopped (the rotary below
    ``rotating_speed``, which must be resolved (:func:`with_rotating_speed`); a missing
    sample is not a stop)."""
    with np.errstate(invalid="ignore"):
        stopped = np.abs(surface_speed) <= (settings.rotating_speed or 0.0)
    if bit_speed_std is None:
        return np.isfinite(bit_speed), stopped
    reference = steady_std if steady_std is not None else float(np.median(bit_speed_std))
    return bit_speed_std <= UNSETTLED_STD * reference, stopped


def windup_mask(bit_speed: np.ndarray, surface_speed: np.ndarray, stopped: np.ndarray,
                free: bool = False, settled: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """Per sample, whether the string is winding up: rotating since the log start (unless
    ``free``: the bit had broken free before these samples) or its last stop, and the bit
    not yet faster than :data:`BREAK_FREE_SHARE` of the surface speed; and whether the bit
    is free after the last sample (to carry into the next samples of the same log). Without
    any surface speed there is no wind-up to tell.

    Only a ``settled`` sample (:func:`sample_masks`; every sample where ``None``) can show
    the bit free: the estimate just after a stop is the filter's restart, whose noise
    against the top drive's ramp would otherwise end the wind-up within a second
    (docs/model.md, 15)."""
    if not np.isfinite(surface_speed).any():
        return np.zeros(bit_speed.size, bool), free
    judged = np.ones(bit_speed.size, bool) if settled is None else settled
    return windup_flags(bit_speed, surface_speed, stopped, judged, free, BREAK_FREE_SHARE)


def check_lengths(window: float, settings: DetectorSettings, step: float, where: str = "") -> None:
    """Refuse a window shorter than two sample steps ``step`` [s]; ``where`` (the log's
    file) starts the message."""
    if not (np.isfinite(window) and window >= 2 * step):
        raise ParameterError(f"{where + ': ' if where else ''}the window of {window:g} s is impossible for this log "
                             f"(samples every {step:g} s); give a finite length of at least two sample steps "
                             f"({2 * step:g} s) with --window, or window_s in the --detector file.")


def detector_inputs(bit_speed: np.ndarray, surface_speed: np.ndarray, bit_speed_std: np.ndarray | None,
                    steady_std: float | None, settings: DetectorSettings,
                    estimated: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, Clipped | None]:
    """The bit speed the detector reads [rad/s] and its sample masks (:func:`sample_masks`):
    an estimate (``estimated``) is read as zero below zero (:func:`clip_estimate`, whose
    counts come back; ``None`` for a measured bit speed, read as it is). The first step of
    detection, over the whole log (:func:`detect`) or a chunk of it (drillscope.pipeline.longlog)."""
    settled, stopped = sample_masks(bit_speed, surface_speed, bit_speed_std, steady_std, settings)
    clipped = None
    if estimated:  # (settled reads the standard deviation, or the estimate's finiteness: the same after)
        bit_speed, clipped = clip_estimate(bit_speed, surface_speed, settings, settled)
    return bit_speed, settled, stopped, clipped


def detect(t: np.ndarray, bit_speed: np.ndarray, surface_speed: np.ndarray, surface_torque: np.ndarray, *,
           natural_period_s: float | NaturalPeriods | None, gaps: list[tuple[float, float]] | None = None,
           bit_speed_std: np.ndarray | None = None, steady_std: float | None = None,
           restart_gap: float = 5.0, settings: DetectorSettings | None = None,
           period_source: str = "bit_speed", where: str = "", estimated: bool = False,
           measured: bool = False, band_scale: float = 1.0) -> Detection:
    """Classify a log window by window.

    Parameters
    ----------
    t : ndarray
        Time from the log start [s].
    bit_speed : ndarray
        Bit speed, estimated or measured [rad/s].
    surface_speed, surface_torque : ndarray
        Surface channels [rad/s], [N·m] (NaN where missing).
    natural_period_s : float, NaturalPeriods or None
        First natural period of the string model [s] (:func:`natural_period`); along a
        geometry's bit depth a step function of time (:class:`NaturalPeriods`), whose
        stages (:func:`plan_stages`) get their own provisional windows, period search and
        window length; ``None``: no string (the period search is then that of a
        ``measured`` bit speed).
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
    period_source : str
        ``bit_speed``, or ``surface_torque`` where the bit speed cannot be trusted (an
        estimate whose model does not fit the log): whose provisional periods choose the
        window length.
    where : str
        The log's file, for messages.
    estimated : bool
        Whether ``bit_speed`` is an estimate: it is then read as zero below zero
        (:func:`clip_estimate`; the counts in ``Detection.clipped``). A measured bit speed
        is read as it is.
    measured : bool
        Whether ``bit_speed`` is measured downhole: its period search then does not follow
        the string (:func:`period_lags`: from a few samples to a third of a provisional
        window, half of a detection window), it runs whether or not the log's step
        resolves the string's natural period, and its windows are never ``unresolved``
        for the string's sake (docs/model.md, 18).
    band_scale : float
        The model fit's factor on ``bit_speed_std`` for the ±2σ bands
        (drillscope.estimation.fit ``applied_scale``): a window whose swing the band hides is
        ``unresolved`` (:func:`band_hides`).
    """
    step = median_step(t) if t.size > 1 else 1.0
    settings = with_rotating_speed(settings or DetectorSettings(), surface_speed)
    bit_speed, settled, stopped, clipped = detector_inputs(bit_speed, surface_speed, bit_speed_std, steady_std,
                                                           settings, estimated)
    windup, _ = windup_mask(bit_speed, surface_speed, stopped, settled=settled)
    natural = natural_period_s.median if isinstance(natural_period_s, NaturalPeriods) else natural_period_s
    unbounded = measured or natural is None  # no string bounds the period search
    stages = plan_stages(float(t[0]), float(t[-1]), natural_period_s, settings.periods)
    found = stage_provisional_periods(t, surface_torque if period_source == "surface_torque" else bit_speed,
                                      settled & ~stopped & ~windup, stages, 0, stages.owner.size, settings, step,
                                      unbounded, swing=period_source != "surface_torque")
    lengths, provisional = stage_window_lengths(found, stages, settings, step)
    check_lengths(min(lengths), settings, step, where)
    edges, owner = stage_window_edges(stages, lengths)
    local = {} if not stages.staged else {  # each window's stage's natural period (a measured speed: no string)
        "natural": None if unbounded else np.array(stages.natural, float)[owner], "window": min(lengths)}
    windows = classify_windows(t, bit_speed, surface_speed, surface_torque, settled, stopped,
                               edges, origin=float(t[0]), gaps=gaps or [],
                               restart_gap=restart_gap, settings=settings, windup=windup, step=step,
                               **{"natural": None if unbounded else natural, **local},  # type: ignore[arg-type]
                               bit_speed_std=bit_speed_std if estimated else None, band_scale=band_scale)
    return staged_detection(windows, stages, lengths, provisional, owner, natural, settings, float(t[-1] - t[0]),
                            step=step, clipped=clipped, measured=measured)


def staged_detection(windows: list[dict[str, Any]], stages: Stages, lengths: list[float],
                     provisional: list[float | None], owner: np.ndarray, natural: float | None,
                     settings: DetectorSettings, duration: float, step: float | None = None,
                     clipped: Clipped | None = None, measured: bool = False) -> Detection:
    """:func:`summarise` of the windows of ``stages`` (:func:`stage_window_lengths`'
    ``lengths`` and ``provisional`` periods, each window's stage ``owner``): the whole log
    (:func:`detect`) or its chunks (drillscope.pipeline.longlog) alike. Along the depth the
    :class:`Detection` reports the time-weighted median window length and each stage's
    figures (:func:`stage_summary`); a log of one stage is summarised as before stages."""
    if not stages.staged:
        return summarise(windows, lengths[0], natural, settings, duration, step=step, clipped=clipped,
                         measured=measured)
    window, rows = stage_summary(windows, stages, lengths, provisional, owner)
    det = summarise(windows, window, natural, settings, duration, step=step, clipped=clipped, measured=measured,
                    shortest=min(lengths))
    det.stages = rows
    return det


def window_edges(t0: float, t1: float, window: float) -> np.ndarray:
    """Edges [s] of the detection windows of a log from ``t0`` to ``t1`` (the last window
    takes the remainder)."""
    return _edges(t0, t1, window)


_UNCLASSIFIED = dict.fromkeys(("ssi", "period_s", "torque_period_s", "stick_fraction", "bit_speed_min",
                               "bit_speed_mean", "bit_speed_max", "max_surface_ratio", "torque_index", "rpm_index"))


def classify_windows(t: np.ndarray, bit_speed: np.ndarray, surface_speed: np.ndarray, surface_torque: np.ndarray,
                     settled: np.ndarray, stopped: np.ndarray, edges: np.ndarray, *, origin: float,
                     gaps: list[tuple[float, float]], restart_gap: float,
                     settings: DetectorSettings, windup: np.ndarray | None = None, step: float | None = None,
                     natural: float | np.ndarray | None = None, bit_speed_std: np.ndarray | None = None,
                     band_scale: float = 1.0, window: float | None = None) -> list[dict[str, Any]]:
    """The windows between ``edges`` (keys as in docs/formats.md). The arrays cover the
    samples from ``edges[0]`` on (the last window takes the rest); the surface-only indices'
    blocks are counted from ``origin``, the log start [s].

    ``windup`` marks the samples of a wind-up (:func:`windup_mask`): left out of the
    statistics, and a window more than half wound up is labelled ``windup``. ``step`` is
    the log's median step [s] (default: of ``t``); where it does not resolve the first
    natural period ``natural`` [s] (:func:`resolves`), the windows that would be classified
    are ``unresolved`` and keep only their surface-only figures. Without a string
    (``natural`` ``None``: so a measured bit speed is classified, :func:`detect`) the periods
    are searched from :data:`PERIOD_MIN_SAMPLES` steps to half a window
    (:func:`period_lags`) and no window is ``unresolved`` for the sampling's sake. An
    estimate's ``bit_speed_std`` [rad/s] (times the model fit's ``band_scale``) gives each
    window its ±2σ band (:func:`window_band`); a window whose swing the band hides
    (:func:`band_hides`) is ``unresolved`` too. ``settings.rotating_speed`` must be
    resolved (:func:`with_rotating_speed`).

    Along a geometry's depth ``natural`` is each window's stage's natural period [s] (an
    array, :func:`plan_stages`): each window's resolution and period search follow its own;
    ``window`` [s] is then the shortest stage's window length, into which the surface-only
    indices' blocks must fit twice (default: the first window's)."""
    idx = np.searchsorted(t, edges)
    idx[-1] = t.size
    step = step if step is not None else (median_step(t) if t.size > 1 else 1.0)
    local = natural is not None and np.ndim(natural) == 1
    naturals = np.asarray(natural, float) if local else None
    resolved = natural is None or (bool(np.all(resolves(naturals, step))) if local  # type: ignore[arg-type]
                                   else resolves(natural, step))  # type: ignore[arg-type]
    lags = period_lags(step, None if local else natural)  # type: ignore[arg-type]
    if window is None:
        window = float(edges[1] - edges[0]) if edges.size > 2 else float(edges[-1] - edges[0])
    blocks, _ = short_window(settings, step, window)
    if blocks is not None:
        torque_blocks = _block_index(t, surface_torque, blocks, origin, float(edges[0]))
        rpm_blocks = _block_index(t, surface_speed, blocks, origin, float(edges[0]))
    windup = np.zeros(t.size, bool) if windup is None else windup
    usable = settled & ~windup
    stats = _window_stats(idx, bit_speed, surface_speed, usable, stopped, windup, settings)
    bands = window_band(idx, bit_speed_std, usable, band_scale)
    windows: list[dict[str, Any]] = []
    surface_only: list[int] = []  # windows given the surface-only figures
    oscillating: list[int] = []  # classified windows above "none": a bit-speed period
    for i, ((a, b), (ta, tb)) in enumerate(zip(zip(idx[:-1], idx[1:]), zip(edges[:-1], edges[1:]))):
        w: dict[str, Any] = {"t_start": float(ta), "t_end": float(tb)}
        n, n_ok = b - a, stats["settled"][i]
        gap_time = _overlaps(float(ta), float(tb), gaps)
        long_gap = any(b_ - a_ > restart_gap and a_ < tb and b_ > ta for a_, b_ in gaps)
        mean, lo, hi = stats["mean"][i], stats["min"][i], stats["max"][i]
        if gap_time > 0.1 * (tb - ta) or long_gap or n < 2:
            w["severity"] = w["reason"] = "gap"
        elif stats["stopped"][i] > 0.1 * n:
            w["severity"] = w["reason"] = "stopped"
        elif stats["wound"][i] > 0.5 * n:
            w["severity"] = w["reason"] = "windup"
        elif n_ok < 0.5 * n:
            w["severity"] = w["reason"] = "unsettled"
        elif ((unsampled := not resolved and (not local or not resolves(float(naturals[i]), step)))  # type: ignore[index]
              or (bands is not None and band_hides(float(hi - lo), float(bands[i]), float(mean),
                                                   settings.thresholds[0]))):
            w.update(_UNCLASSIFIED, severity="unresolved", reason="sampling" if unsampled else "band")
            surface_only.append(i)
        else:
            ssi = float((hi - lo) / (2 * mean)) if mean > 0 else float("inf")
            surface_mean = stats["surface_mean"][i]
            severity = severity_of(ssi, settings.thresholds)
            w.update(
                severity=severity, ssi=ssi, period_s=None,  # no oscillation ("none"), no period
                stick_fraction=float(stats["stuck"][i] / n_ok),
                bit_speed_min=float(lo), bit_speed_mean=float(mean), bit_speed_max=float(hi),
                max_surface_ratio=float(hi / surface_mean) if surface_mean > 0 else None,
            )
            surface_only.append(i)
            if severity != "none":
                oscillating.append(i)
        if w["severity"] not in (*SEVERITIES, "unresolved"):
            w.update(_UNCLASSIFIED)
        windows.append({k: w.get(k) for k in ("t_start", "t_end", "severity", "reason", *_UNCLASSIFIED)})
    # the period searches and block medians of all those windows at once
    a, b = idx[:-1], idx[1:]
    if local:  # each stage's windows over its own lags
        _local_periods(t, bit_speed, surface_torque, a, b, oscillating, surface_only, naturals, step, usable,
                       stats["settled"], windows)
        torque_periods = np.array([windows[i].pop("torque_period_s") for i in surface_only], float)
    else:
        chosen = np.array(oscillating, np.int64)
        partial = stats["settled"][chosen] != b[chosen] - a[chosen]  # only the usable samples count
        for i, period in zip(oscillating, window_periods(t, bit_speed, a[chosen], b[chosen], lags, usable, partial)):
            windows[i]["period_s"] = _or_none(period)
        chosen = np.array(surface_only, np.int64)
        torque_periods = window_periods(t, surface_torque, a[chosen], b[chosen], lags)
    chosen = np.array(surface_only, np.int64)
    if blocks is not None:
        torque_index = block_medians(*torque_blocks, edges[:-1][chosen], edges[1:][chosen], blocks)
        rpm_index = block_medians(*rpm_blocks, edges[:-1][chosen], edges[1:][chosen], blocks)
    for k, i in enumerate(surface_only):
        windows[i].update(torque_period_s=_or_none(torque_periods[k]),
                          torque_index=None if blocks is None else _or_none(torque_index[k]),
                          rpm_index=None if blocks is None else _or_none(rpm_index[k]))
    return windows


def _local_periods(t: np.ndarray, bit: np.ndarray, torque: np.ndarray, a: np.ndarray, b: np.ndarray,
                   oscillating: list[int], surface_only: list[int], naturals: np.ndarray, step: float,
                   usable: np.ndarray, settled: np.ndarray, windows: list[dict[str, Any]]) -> None:
    """:func:`classify_windows`'s period searches where each window has its own natural
    period (``naturals`` [s]): the windows of one natural period at once, over its lags;
    each window's ``period_s`` (oscillating) and ``torque_period_s`` (surface-only) set."""
    for value in np.unique(naturals):
        lags = period_lags(step, float(value))
        mine = [i for i in oscillating if naturals[i] == value]
        chosen = np.array(mine, np.int64)
        partial = settled[chosen] != b[chosen] - a[chosen]
        for i, period in zip(mine, window_periods(t, bit, a[chosen], b[chosen], lags, usable, partial)):
            windows[i]["period_s"] = _or_none(period)
        mine = [i for i in surface_only if naturals[i] == value]
        chosen = np.array(mine, np.int64)
        for i, period in zip(mine, window_periods(t, torque, a[chosen], b[chosen], lags)):
            windows[i]["torque_period_s"] = float(period)


def weighted_median(values: list[float], weights: list[float]) -> float | None:
    """The lower weighted median: the smallest value whose share of the total weight, with
    every smaller value's, reaches one half."""
    if not values:
        return None
    order = np.argsort(values, kind="stable")
    v, w = np.asarray(values, float)[order], np.asarray(weights, float)[order]
    cum = np.cumsum(w)
    return float(v[int(np.searchsorted(cum, 0.5 * cum[-1] - 1e-12 * abs(cum[-1])))])


def summarise(windows: list[dict[str, Any]], window: float, natural: float | None, settings: DetectorSettings,
              duration: float, step: float | None = None, clipped: Clipped | None = None,
              measured: bool = False, shortest: float | None = None) -> Detection:
    """The :class:`Detection` of classified ``windows``: overall figures (the severity of
    the time-weighted median SSI), label shares, events, and the notes on what the log
    cannot show at samples every ``step`` [s]; ``clipped`` (an estimate's samples read as
    zero, :func:`clip_estimate`) adds its warning (:meth:`Clipped.note`). A ``measured``
    bit speed (or no string, ``natural`` ``None``) gets no note on the string's natural
    period (:func:`classify_windows` does not withhold it for that). ``shortest`` [s]: the
    shortest window of a staged detection, into which the surface-only indices' blocks must
    fit (default ``window``)."""
    classified = [w for w in windows if w["severity"] in SEVERITIES]
    lengths = np.array([w["t_end"] - w["t_start"] for w in classified])
    oscillating = [w for w in classified if w["severity"] != "none"]
    if classified:
        ssi = weighted_median([w["ssi"] for w in classified], list(lengths))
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
    notes = []
    if step is not None:
        if not measured and natural is not None and not resolves(natural, step):
            notes.append(f"samples every {step:g} s cannot resolve the string's first natural period of {natural:.3g} "
                         "s "
                         f"(it needs {RESOLVE_SAMPLES:g} samples a period, a step of {natural / RESOLVE_SAMPLES:.3g} s "
                         "or less): the windows are unresolved, and only the surface-only indices are given")
        _, why = short_window(settings, step, window if shortest is None else shortest)
        if why is not None:
            notes.append(why)
    hidden = sum(w["t_end"] - w["t_start"] for w in windows if w.get("reason") == "band")
    if hidden > 0 and duration > 0:
        notes.append(f"{hidden / duration:.0%} of the log is unresolved because the estimated bit speed's swing there "
                     "is not larger than its own ±2σ band (the estimate cannot tell its class; a measured bit speed or "
                     "a string that fits the log narrows the band)")
    if clipped is not None and (sentence := clipped.note()) is not None:
        notes.append(sentence)
    return Detection(
        windows=windows, window_s=window,
        period_s=_median([w["period_s"] for w in oscillating]),
        torque_period_s=_median([w["torque_period_s"] for w in oscillating]),
        natural_period_s=natural, overall=overall, severity_fraction=share, events=events, settings=settings,
        notes=notes, clipped=clipped,
    )
