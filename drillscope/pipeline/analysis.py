"""The analysis pipeline: estimate, detect, summarise, write.

:func:`analyze` turns a canonical log into an :class:`Analysis` (estimates and detection);
:func:`summary` makes the ``drillscope.summary/1`` document (docs/formats.md);
:func:`write_outputs` writes ``summary.json`` and the estimates table into an output
folder atomically (:mod:`drillscope.pipeline.outputs`): a result is never half written or half
overwritten, and ``--force`` replaces only a folder that holds nothing but drillscope's
results.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .. import __version__
from ..detect.windows import (SEVERITIES, Detection, DetectorSettings, detect, dominant_period, natural_period,
                              period_lags, with_rotating_speed)
from ..errors import FormatError, ParameterError
from ..estimation.estimator import (COLUMNS, RESTART_GAP, DepthSegment, Estimates, EstimatorSettings, estimate,
                                    estimate_along_depth, scaled, STD_COLUMNS)
from ..string.geometry import Geometry
from ..io.log import Log
from ..estimation.fit import FitSums, applied_scale, band_block, std_scale, window_fits
from ..estimation.identify import Identification, identify
from ..io.noise import Noise
from .outputs import BackgroundFile, atomic_folder, check_folder
from ..string.params import PAPER_STRING, DrillString
from ..detect.rigstate import DRILLING, STATES, RigStates, RigStateSettings, agreement, classify_rig_states
from ..detect.stands import intervals, sample_steps, stands, state_statistics, to_csv, window_states
from ..io.strided import median_step, stride_for

__all__ = ["Analysis", "analyze", "identify_log", "summary", "write_outputs", "SCHEMA", "TABLE_FORMATS", "table_formats",
           "preload_kernels", "ANALYSIS_KERNELS", "start_table", "write_table"]

SCHEMA = "drillscope.summary/1"
TABLE_FORMATS = ("parquet", "csv")

#: The kernels an analysis of a whole log calls from Python, in the order it first calls
#: them (the reader's quality control, the discretisation, the Kalman filter and smoother,
#: detection's compiled passes):
#: :func:`preload_kernels` loads their cached code while the log is parsed.
#: tests/test_startup.py checks that an analysis calls no other.
ANALYSIS_KERNELS = ("drillscope.io.qc:_time_order", "drillscope.io.qc:_convert_into", "drillscope.io.qc:_long_steps",
                    "drillscope.io.qc:_count_med3_outliers", "drillscope.io.qc:_rotating_runs",
                    "drillscope.estimation.discretize:_classify", "drillscope.estimation.kalman:_forward",
                    "drillscope.estimation.kalman:_backward", "drillscope.detect.kernels:_windup",
                    "drillscope.detect.kernels:_mostly_usable", "drillscope.detect.kernels:_plan",
                    "drillscope.detect.kernels:_resample", "drillscope.detect.kernels:_pick",
                    "drillscope.detect.kernels:_block_values", "drillscope.detect.kernels:_window_sums",
                    "drillscope.detect.kernels:_block_medians")


def preload_kernels(names: Sequence[str] = ANALYSIS_KERNELS):  # type: ignore[no-untyped-def]
    """Start loading the cached machine code of the kernels ``names`` (``module:function``)
    on a background thread (:func:`drillscope._numba.preload`) and return the thread. The
    modules are imported here, on the calling thread (two threads importing the same
    modules could see each other's half-initialised modules); a name that is no longer a
    kernel is skipped."""
    from importlib import import_module

    from .._numba import preload

    kernels = []
    for name in names:
        module, _, attr = name.partition(":")
        kernel = getattr(import_module(module), attr, None)
        if hasattr(kernel, "overloads"):
            kernels.append(kernel)
    return preload(kernels)


@dataclass
class Analysis:
    """A log, its estimates and its detection."""

    log: Log
    estimates: Estimates
    detection: Detection
    string_source: str
    bit_speed_source: str = "estimate"
    rig: RigStates | None = None
    states: tuple[str, ...] = DRILLING
    depth_step: float = 10.0
    bit_diameter: float = 2 * PAPER_STRING.Rh
    start_depth: float | None = None
    model_fit: dict[str, Any] | None = None
    measured_comparison: dict[str, Any] | None = None
    identification: Identification | None = None


def analyze(log: Log, string: DrillString | Geometry | None = None, *, model: str = "chain", smoother: bool = True,
            noise: Noise | None = None, detector: DetectorSettings | None = None, use_downhole: bool = True,
            string_source: str = "paper", depth: float | None = None, rig_state: RigStateSettings | None = None,
            start_depth: float | None = None, states: tuple[str, ...] = DRILLING,
            depth_step: float = 10.0, identify_string: bool = False,
            on_estimates: Callable[[Log, Estimates, RigStates], None] | None = None) -> Analysis:
    """Estimate, detect and tell the rig states.

    With ``identify_string`` the string is first identified from the log (:func:`identify_log`,
    starting from ``string``) and, where the log pins it down, the log is analysed with the
    identified string and noise levels (a geometry then gives one lumped string at the bit
    depth); where it does not, with ``string``, and the summary says why.

    The detector reads the measured ``downhole_speed`` when the log has one (and
    ``use_downhole``), else the estimated bit speed, read as zero where it is below zero
    (drillscope.detect.windows.clip_estimate; the estimates keep it); where that estimate's model does not
    fit the log (drillscope.estimation.fit), the surface torque's periods choose the window
    length. ``model_fit`` holds the fit's figures, ``std_scale`` (the factor by which the
    estimates' standard deviations fall short where the fit is inconsistent), ``band_scale``
    (their calibration from the innovations' long-run variance) and ``applied_scale``, the
    factor the estimates' standard deviations were multiplied by (drillscope.estimation.fit). A string
    that turns backwards (negative median surface speed) is classified with every sign
    flipped. A string geometry is rebuilt at the log's bit depth as it changes, or taken at
    the fixed ``depth`` [m] (:func:`drillscope.estimation.estimator.estimate_along_depth`). Rig
    states and depths (:mod:`drillscope.detect.rigstate`, ``start_depth`` [m] the bit depth at the
    first sample when depth comes from the block) label each window; ``states`` are the
    ones the summary's stick-slip statistics cover, ``depth_step`` [m] the depth intervals'
    length. ``on_estimates(log, estimates, rig_states)`` is called once the estimates and
    the rig states are known, before detection (:func:`start_table` writes the table then).
    """
    string = string or PAPER_STRING
    identification = None
    if identify_string:
        identification = identify_log(log, string, depth=depth, string_given=string_source != "paper")
        if identification.identifiable:
            string, depth = identification.string, None
            string_source = f"identified from the log (start: {string_source})"
            if noise is None or (noise.speed <= 0 and noise.torque <= 0):
                noise = Noise(identification.noise.speed, identification.noise.torque)
    measured = use_downhole and "downhole_speed" in log
    estimable = "surface_torque" in log and ("surface_speed" in log or "surface_angle" in log)
    if isinstance(string, Geometry):
        est = estimate_along_depth(log, string, model, depth=depth, smoother=smoother, noise=noise)
        natural = segments_natural_period(est.segments)
    else:
        if depth is not None:
            raise ParameterError(f"a bit depth ({depth:g} m) applies to a string geometry; the string {string_source} "
                                 "is lumped, so leave out --depth or give a geometry file with --string.")
        est = estimate(log, string, model, smoother=smoother, noise=noise) if estimable or not measured else unestimated(log)
        natural = natural_period(string)
    bit = log["downhole_speed"] if measured else est["bit_speed"]
    # a string turning the other way (negative speeds and torque) is classified as turning forwards
    surface, torque = est["surface_speed"], est["surface_torque"]
    if turns_backwards(surface):
        bit, surface, torque = -bit, -surface, -torque
    # one pass over the innovations gives the whole log's fit statistics and the bands' calibration
    sums = (FitSums(est.settings.measured, band_block(est.settings.median_step, natural)).add(est.innovations)
            if est.innovations.size else None)
    whole = sums.statistics() if sums is not None else None
    fit = dict(whole) if whole is not None else None
    unscaled = est  # the detector's settled test reads the filter's own standard deviations
    if fit is not None:  # the scale needs the whole log's figures only, so the table can start now
        fit["band_scale"] = sums.band_scale()  # type: ignore[union-attr]
        fit["applied_scale"] = applied_scale(fit)
        est = scaled(est, fit["applied_scale"])
    comparison = compare_measured(est, log["downhole_speed"]) if measured and estimable else None
    rig = classify_rig_states(log, rig_state, start_depth=start_depth)
    if on_estimates is not None:
        on_estimates(log, est, rig)
    detector = with_rotating_speed(detector or DetectorSettings(), direction_speeds(log))
    det = detect(log.time, bit, surface, torque,
                 natural_period_s=natural, gaps=sorted([*log.gaps, *est.blind]),
                 bit_speed_std=None if measured else unscaled["bit_speed_std"],
                 steady_std=unscaled.settings.steady_bit_speed_std, restart_gap=est.settings.restart_gap,
                 settings=detector, period_source=period_source(fit, measured), where=log.source,
                 estimated=not measured)  # an estimate is read as zero below zero (detect.clip_estimate)
    if fit is not None:
        scales = {key: fit[key] for key in ("band_scale", "applied_scale")}
        fit = {**whole, "windows": window_fits(log.time, est.innovations, est.settings.measured, det.windows)}
        fit["std_scale"] = std_scale(fit)
        fit.update(scales)
    if rig.available:
        speed = log["surface_speed"] if "surface_speed" in log else None
        for w, extra in zip(det.windows, window_states(log.time, rig.codes, det.windows, speed, rig.wob)):
            w.update(extra)
    diameter = rig.settings.bit_diameter or (string.bit_diameter if isinstance(string, Geometry) else 2 * string.Rh)
    return Analysis(log, est, det, string_source, "downhole_speed" if measured else "estimate", rig=rig,
                    states=tuple(states), depth_step=depth_step, bit_diameter=diameter, start_depth=start_depth,
                    model_fit=fit, measured_comparison=comparison, identification=identification)


def torque_oscillation_period(log: Log, natural: float) -> float | None:
    """Period [s] of the surface torque's strongest oscillation while the top drive turns
    (:func:`drillscope.detect.windows.dominant_period` over the lags the detector searches
    for a string of first natural period ``natural`` [s]), or ``None``."""
    t = np.asarray(log.time, dtype=np.float64)
    torque = np.asarray(log["surface_torque"], dtype=np.float64)
    if "surface_speed" in log:
        torque = np.where(np.abs(np.nan_to_num(log["surface_speed"])) >= 0.5, torque, np.nan)
    if len(log) < 8:
        return None
    return dominant_period(t, torque, period_lags(median_step(t), natural))


def identify_log(log: Log, string: DrillString | Geometry | None = None, *, depth: float | None = None,
                 string_given: bool | None = None) -> Identification:
    """Identify the string from ``log`` (drillscope.estimation.identify), starting from
    ``string`` (a geometry reduced at ``depth`` [m], else at the median bit depth of the log),
    with the period of the surface torque's oscillation for the second start and the check.
    ``string_given``: the start is the user's (not scaled to the log); by default, when
    ``string`` is given."""
    from ..estimation.estimator import string_depth
    from ..string.geometry import reduce

    string_given = string is not None if string_given is None else string_given
    if isinstance(string, Geometry):
        bit_depth, _ = string_depth(log, depth)
        start = reduce(string, float(np.nanmedian(bit_depth))).string
    else:
        if depth is not None and string is not None:
            raise ParameterError(f"a bit depth ({depth:g} m) applies to a string geometry; the string given is "
                                 "lumped, so leave out --depth or give a geometry file with --string.")
        start = string or PAPER_STRING
    period = torque_oscillation_period(log, natural_period(start)) if "surface_torque" in log else None
    return identify(log, start, torque_period_s=period, scale_start=not string_given)


def segments_natural_period(segments: Sequence[DepthSegment]) -> float:
    """The natural period [s] the detector sizes its windows by when no stick-slip period
    is found: the median over the samples of each depth segment's."""
    periods = np.array([s.natural_period_s for s in segments])
    weights = np.array([s.stop - s.start for s in segments], dtype=float)
    order = np.argsort(periods)
    cum = np.cumsum(weights[order])
    return float(periods[order][np.searchsorted(cum, 0.5 * cum[-1])])


def segment_windows(windows: list[dict[str, Any]], segments: Sequence[DepthSegment]) -> list[dict[str, Any]]:
    """Each window with the ``natural_period_s`` of the string it was analysed with (the
    depth segment holding its middle) and that string's ``depth_m`` where the window has no
    depth from a channel."""
    starts = np.array([s.t_start for s in segments])
    out = []
    for w in windows:
        seg = segments[max(0, int(np.searchsorted(starts, 0.5 * (w["t_start"] + w["t_end"]), side="right")) - 1)]
        extra = {"natural_period_s": seg.natural_period_s}
        if w.get("depth_m") is None:
            extra["depth_m"] = seg.depth_m
        out.append({**w, **extra})
    return out


def unestimated(log: Log) -> Estimates:
    """The estimates table of a log with a measured ``downhole_speed`` whose surface
    channels allow no estimate (no torque, or no speed and no angle): the measured bit
    speed, the logged surface channels, NaN for the rest."""
    t = np.asarray(log.time, dtype=np.float64)
    nan = np.full(t.size, np.nan)
    logged = {role: np.asarray(log[role], dtype=np.float64) if role in log else nan.copy()
              for role in ("surface_speed", "surface_torque", "downhole_speed")}
    columns = {name: nan.copy() for name in COLUMNS}
    columns.update(time_s=t, surface_speed=logged["surface_speed"], surface_torque=logged["surface_torque"],
                   bit_speed=logged["downhole_speed"], bit_speed_filtered=logged["downhole_speed"].copy())
    step = median_step(t) if t.size > 1 else math.nan
    settings = EstimatorSettings(model="none", smoother=False, measured=(), noise={}, friction_q=0.0,
                                 friction_rate_q=0.0, measurement_var=(), restart_gap=max(RESTART_GAP, 5.0 * step),
                                 median_step=step, steady_bit_speed_std=math.nan)
    counts = dict.fromkeys(("speed_missing_predicted", "torque_held", "restarts", "irregular_steps",
                            "covariance_propagated", "samples_unestimated"), 0)
    missing = [r for r in ("surface_torque", "surface_speed") if r not in log]
    return Estimates(columns, settings, counts, [f"no estimate: the log has no {' and no '.join(missing)}; the measured "
                                                 "downhole_speed is classified as it is"])


def compare_measured(est: Estimates, measured: np.ndarray) -> dict[str, Any]:
    """The estimated bit speed against a measured one [rad/s]: ``rms`` of the smoother and
    ``filter_rms`` [rad/s], ``coverage`` (share of measured values inside the ±2σ band) and
    ``samples``, over the samples where both are known."""
    bit, std = est["bit_speed"], est["bit_speed_std"]
    ok = np.isfinite(bit) & np.isfinite(measured) & np.isfinite(std)
    if not ok.any():
        return {"rms": None, "filter_rms": None, "coverage": None, "samples": 0}
    err = bit[ok] - measured[ok]
    return {"rms": float(np.sqrt(np.mean(err**2))),
            "filter_rms": float(np.sqrt(np.mean((est["bit_speed_filtered"][ok] - measured[ok]) ** 2))),
            "coverage": float(np.mean(np.abs(err) <= 2 * std[ok])), "samples": int(ok.sum())}


def period_source(fit: dict[str, Any] | None, measured: bool) -> str:
    """Whose periods choose the window length (detect.detect): the bit speed's, or the
    surface torque's where the bit speed is an estimate whose model does not fit."""
    return "surface_torque" if not measured and fit is not None and fit["consistent"] is False else "bit_speed"


#: Surface-speed samples whose median tells the turning direction, at most.
DIRECTION_POINTS = 1_000_000


def direction_speeds(log: Log) -> np.ndarray:
    """Every ``s``-th surface speed [rad/s] (as :func:`turns_backwards`), or of a log with an
    angle and no speed its wrapped angle steps over their time: what the long-log scan keeps
    (drillscope.pipeline.longlog.scan) for the turning direction and the rotating speed."""
    if "surface_speed" in log:
        x = log["surface_speed"]
    elif "surface_angle" in log:
        with np.errstate(invalid="ignore", divide="ignore"):
            x = (np.diff(log["surface_angle"]) + np.pi) % (2 * np.pi) - np.pi
            x = x / np.diff(log.time)
    else:
        return np.zeros(0)
    return x[::stride_for(x.size, DIRECTION_POINTS)]


def turns_backwards(surface_speed: np.ndarray) -> bool:
    """Whether the median surface speed (over every ``s``-th sample,
    :func:`drillscope.io.strided.stride_for` with :data:`DIRECTION_POINTS`) is negative."""
    s = stride_for(surface_speed.size, DIRECTION_POINTS)
    with np.errstate(invalid="ignore"):
        return bool(np.nanmedian(surface_speed[::s]) < 0) if np.isfinite(surface_speed[::s]).any() else False


def _clean(value: Any) -> Any:
    """JSON-safe: non-finite floats become null, numpy scalars plain numbers."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


DEPTH_ROLES = ("bit_depth", "hole_depth")


def window_depths(t: np.ndarray, depth: np.ndarray, windows: list[dict[str, Any]]) -> list[float]:
    """The median finite ``depth`` [m] over the samples ``t_start <= t < t_end`` of each
    window (NaN where there is none)."""
    depths = []
    for lo, hi in np.searchsorted(t, [(w["t_start"], w["t_end"]) for w in windows]).reshape(-1, 2):
        part = depth[lo:hi]
        part = part[np.isfinite(part)]
        depths.append(float(np.median(part)) if part.size else math.nan)
    return depths


def depth_role(log: Any) -> str | None:
    """The channel window depths come from: ``bit_depth``, else ``hole_depth``, else None."""
    return next((r for r in DEPTH_ROLES if r in log), None)


def source_entry(log: Any) -> dict[str, Any]:
    """The ``source`` entry of a summary, from a :class:`~drillscope.io.log.Log` or a
    :class:`~drillscope.io.chunks.ChunkedLog`."""
    return {
        "path": log.source,
        "reader": log.reader,
        "start_time": log.start_time.isoformat() if log.start_time else None,
        "channels": [{"role": role, "source_name": ch.source_name, "source_unit": ch.source_unit,
                      "unit": ch.unit, "conversion": ch.conversion}
                     for role, ch in log.channels.items()],
    }


def document(*, source: dict[str, Any], samples: int, duration: float, warnings: list[str], history: list[str],
             gaps: list[tuple[float, float]], rotating: list[tuple[float, float]], settings: EstimatorSettings,
             counts: dict[str, int], string_source: str, detection: Detection, bit_speed_source: str,
             depth: tuple[str, list[float]] | None, fit: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``drillscope.summary/1`` document (SI units, times in seconds from the log start)
    from its parts: ``warnings`` are the reader's and the estimator's, ``history`` the
    reader's, ``depth`` the depth channel's role and each window's depth, ``fit`` the
    model-fit check (drillscope.estimation.fit.model_fit, with ``std_scale``).

    Where the fit is inconsistent and the bit speed is the estimate's, the overall classes
    and the events are withheld (moved to ``withheld``), ``overall.withheld`` says why, and
    the sentence leads the warnings."""
    det = detection
    step = settings.median_step
    doc = {
        "schema": SCHEMA,
        "drillscope_version": __version__,
        "source": source,
        "samples": samples,
        "duration_s": duration,
        "sample_rate_hz": 1.0 / step if step > 0 else None,
        "warnings": [*warnings, *(f"{note}." for note in det.notes)],
        "history": [*history,
                    f"estimated: {settings.model} model, {'RTS smoother' if settings.smoother else 'causal filter'}, "
                    f"string {string_source}",
                    f"detected: {det.window_s:g} s windows"],
        "estimator": {**settings.as_dict(), "string": string_source, "counts": counts},
        "detector": {**det.settings.as_dict(), "window_s": det.window_s, "bit_speed_source": bit_speed_source,
                     "clipped": det.clipped.as_dict() if det.clipped is not None else None, "notes": det.notes},
        "overall": det.overall,
        "period_s": det.period_s,
        "torque_period_s": det.torque_period_s,
        "natural_period_s": det.natural_period_s,
        "severity_fraction": det.severity_fraction,
        "events": det.events,
        "gaps": [list(g) for g in gaps],
        "rotating": [list(r) for r in rotating],
        "windows": det.windows,
    }
    doc["overall"] = {**det.overall, "surface_indices": surface_indices(det.windows)}
    if fit is not None:
        doc["model_fit"] = {k: v for k, v in fit.items() if k != "windows"}
        doc["windows"] = [{**w, "model_fit": {"nis": f["nis"], "coverage": f["coverage"], "consistent": f["consistent"]}}
                          for w, f in zip(doc["windows"], fit["windows"])]
        if fit["consistent"] is False and bit_speed_source == "estimate":
            reason = misfit_sentence(fit)
            fractions = doc["severity_fraction"]
            doc["withheld"] = {"overall": doc["overall"], "events": doc["events"], "period_s": doc["period_s"],
                               "severity_fraction": {k: fractions[k] for k in SEVERITIES if k in fractions}}
            doc["overall"] = {**dict.fromkeys(det.overall), "withheld": reason,
                              "surface_indices": doc["overall"]["surface_indices"]}
            doc["events"], doc["period_s"] = [], None
            doc["severity_fraction"] = {**fractions, **dict.fromkeys(doc["withheld"]["severity_fraction"])}
            doc["warnings"] = [reason, *doc["warnings"]]
    if depth is not None:
        doc["depth_source"] = depth[0]
        doc["windows"] = [{**w, "depth_m": d} for w, d in zip(doc["windows"], depth[1])]
    return _clean(doc)


#: The estimate's figures in ``by_state`` and ``off_bottom``, and in each row of ``stands``
#: and ``intervals``, that :func:`withhold_rig` withholds (the drilling parameters stay).
STATE_CLASSES = ("severity", "worst", "ssi", "period_s", "stick_fraction", "severity_fraction", "events")
ROW_CLASSES = ("share", "ssi_median", "ssi_p90", "period_s")


def withhold_rig(doc: dict[str, Any], sections: dict[str, Any]) -> dict[str, Any]:
    """The rig-state ``sections`` (:func:`rig_summary`) of the summary ``doc``: where
    :func:`document` withheld the estimate's classes (the model does not fit the log), those
    of ``by_state``, ``off_bottom``, ``stands`` and ``intervals`` too. They move into
    ``doc["withheld"]`` under the same keys (the rows' as lists in the same order), and
    ``null`` (an empty ``events``, a ``share`` of ``null`` per label) takes their place. The
    states' times and the drilling parameters (RPM, WOB, torque, ROP, MSE) read the surface
    channels, so they stay."""
    if "withheld" not in doc or not sections:
        return sections
    out = dict(sections)
    for key in ("by_state", "off_bottom"):
        if isinstance(out.get(key), dict):
            doc["withheld"][key] = {k: out[key][k] for k in STATE_CLASSES if k in out[key]}
            out[key] = {**out[key], **{k: [] if k == "events" else None for k in doc["withheld"][key]}}
    for key in ("stands", "intervals"):
        if isinstance(out.get(key), list):
            doc["withheld"][key] = [{k: row[k] for k in ROW_CLASSES if k in row} for row in out[key]]
            out[key] = [{**row, **{k: dict.fromkeys(row["share"]) if k == "share" else None
                                   for k in ROW_CLASSES if k in row}} for row in out[key]]
    return out


def rig_sections(analysis: Analysis) -> dict[str, Any]:
    """The summary's rig-state keys (docs/formats.md): ``rig_state``, ``by_state``,
    ``off_bottom``, ``stands``, ``intervals``; empty when the log has no channels for rig
    states."""
    return rig_summary(analysis.log, analysis.rig, analysis.detection, analysis.states, analysis.depth_step,
                       analysis.bit_diameter, analysis.start_depth)


def rig_summary(log: Log, rig: RigStates | None, det: Detection, states: tuple[str, ...], depth_step: float,
                bit_diameter: float, start_depth: float | None) -> dict[str, Any]:
    """:func:`rig_sections` from its parts: ``log`` holds (at least) the channels rig states
    read and the log's gaps (drillscope.pipeline.longlog.rig)."""
    if rig is None or not rig.available:
        return {}
    dt = sample_steps(log.time, log.gaps)
    total = float(dt.sum())
    counts = np.bincount(rig.codes, weights=dt, minlength=len(STATES))
    entry: dict[str, Any] = {
        "settings": rig.settings.as_dict(), "thresholds": rig.thresholds, "depth_source": rig.depth_source,
        "start_depth_m": start_depth if rig.depth_source == "block" else None,
        "bit_diameter_m": bit_diameter,
        "time_s": {s: float(c) for s, c in zip(STATES, counts)},
        "time_fraction": {s: float(c / total) if total > 0 else 0.0 for s, c in zip(STATES, counts)},
        "connections": [[float(log.time[a]), float(log.time[min(b, len(log) - 1)])] for a, b in rig.connections()],
        "activity": agreement(rig, log["rig_activity"]) if "rig_activity" in log else None,
        "notes": rig.notes,
    }
    if rig.depths is not None:
        entry.update(bit_depth_end_m=float(rig.depths.bit_depth[-1]), hole_depth_end_m=float(rig.depths.hole_depth[-1]))
    thresholds = det.settings.thresholds
    off = ("rotating_off_bottom", "reaming")
    return _clean({
        "rig_state": entry,
        "by_state": state_statistics(det.windows, states, thresholds, det.events),
        "off_bottom": state_statistics(det.windows, off, thresholds, det.events),
        "stands": stands(log, rig, det.windows, bit_diameter),
        "intervals": intervals(log, rig, det.windows, bit_diameter, depth_step),
        "depth_step_m": depth_step,
    })


def misfit_sentence(fit: dict[str, Any]) -> str:
    """Why the estimate's classes are withheld: the model-fit figures, as one sentence."""
    coverage = ", ".join(f"{role} {c:.0%}" for role, c in fit["coverage"].items() if c is not None)
    return (f"The string model does not fit this log (normalised innovations {fit['nis']:.3g} against 1 expected, "
            f"±2σ coverage {coverage} against 95 %), so the estimated bit speed's classes are withheld and its "
            f"±2σ bands are widened {fit.get('applied_scale', fit.get('std_scale', 1.0)):.3g} times; rely on the surface-only "
            "indices, or give the string with --string.")


def surface_indices(windows: list[dict[str, Any]]) -> dict[str, float | None]:
    """Medians over the windows of the surface-only figures: ``torque_index``, ``rpm_index``
    [-] and ``torque_period_s`` [s]."""
    out = {}
    for key in ("torque_index", "rpm_index", "torque_period_s"):
        v = [w[key] for w in windows if w.get(key) is not None]
        out[key] = float(np.median(v)) if v else None
    return out


def summary(analysis: Analysis) -> dict[str, Any]:
    """The ``drillscope.summary/1`` document (SI units, times in seconds from the log start)."""
    log, est, det = analysis.log, analysis.estimates, analysis.detection
    t = log.time
    role = depth_role(log)
    rig = analysis.rig
    block = role is None and rig is not None and rig.depth_source == "block"
    doc = document(
        source=source_entry(log), samples=len(log), duration=float(t[-1] - t[0]) if t.size else 0.0,
        warnings=[*log.warnings, *est.warnings, *(f"rig states: {n}" for n in (rig.notes if rig is not None else ()))],
        history=log.history, gaps=log.gaps, rotating=log.rotating, settings=est.settings, counts=est.counts, string_source=analysis.string_source, detection=det,
        bit_speed_source=analysis.bit_speed_source,
        depth=(("block", window_depths(t, rig.depths.bit_depth, det.windows)) if block  # type: ignore[union-attr]
               else None if role is None else (role, window_depths(t, log[role], det.windows))),
        fit=analysis.model_fit)
    doc.update(withhold_rig(doc, _clean(rig_sections(analysis))))
    if est.segments:
        doc["windows"] = _clean(segment_windows(doc["windows"], est.segments))
        doc["estimator"]["depth_segments"] = [s.as_dict() for s in est.segments]
    if analysis.measured_comparison is not None:
        doc["measured_comparison"] = _clean(analysis.measured_comparison)
    if analysis.identification is not None:
        ident = analysis.identification
        doc["identify"] = _clean(ident.as_dict())
        sentence = identify_sentence(ident)
        if ident.identifiable:
            doc["history"].append(sentence)
        else:  # what the log cannot show comes first
            doc["warnings"] = [sentence, *doc["warnings"]]
    return doc


def identify_sentence(ident: Identification) -> str:
    """What identification found (or why it found nothing), as one sentence."""
    if not ident.identifiable:
        return (f"The string could not be identified from this log ({'; '.join(ident.reasons)}), so it is analysed "
                "with the string it started from; give the string with --string.")
    check = ident.period_check()
    torque = ("no oscillation of the surface torque to check it against" if check["agrees"] is None else
              f"the surface torque oscillates every {check['torque_period_s']:.4g} s, "
              f"{check['ratio']:.3g} times it ({'consistent with' if check['agrees'] else 'not consistent with'} "
              "stick-slip of this string)")
    return (f"string identified from the log: first natural period {ident.natural_period_s:.4g} ± "
            f"{ident.natural_period_std_s:.2g} s (the start's {ident.start_natural_period_s:.4g} s), {torque}")


#: Columns the estimates table gains when the log has rig states, and their units: the state
#: name (:data:`drillscope.detect.rigstate.STATES`) and the bit and hole depth.
RIG_COLUMNS = {"rig_state": "-", "bit_depth": "m", "hole_depth": "m"}


def table(columns: dict[str, Any], rig: bool = False):  # type: ignore[no-untyped-def]
    """The estimates table (:data:`drillscope.estimation.estimator.COLUMNS`, float64, units in the
    schema's metadata) as a pyarrow table; with ``rig``, then :data:`RIG_COLUMNS` too
    (``rig_state`` a string, the depths float64, NaN where unknown). A column may be given as
    a numpy array or as a pyarrow array (:func:`state_names`). float64 columns are wrapped
    without a copy and without pandas (``pa.table`` of numpy arrays imports pandas: 0.4 s)."""
    import pyarrow as pa

    schema = table_schema(rig)
    return pa.Table.from_arrays([_arrow(columns[field.name], field.type) for field in schema], schema=schema)


def table_schema(rig: bool = False):  # type: ignore[no-untyped-def]
    """The pyarrow schema of :func:`table` (the columns, their types and the units metadata)."""
    import pyarrow as pa

    units = {**COLUMNS, **(RIG_COLUMNS if rig else {})}
    return pa.schema([(name, pa.string() if name == "rig_state" else pa.float64()) for name in units],
                     metadata={"units": json.dumps(units, ensure_ascii=False)})


def _arrow(values: Any, kind: Any) -> Any:
    """``values`` as a pyarrow array of type ``kind``: a float64 numpy array wrapped as it is
    (NaN stays a value, as ``pa.array`` keeps it), anything else by ``pa.array``."""
    import pyarrow as pa

    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        return values
    if kind == pa.float64() and isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 1:
        data = np.ascontiguousarray(values)
        return pa.Array.from_buffers(pa.float64(), data.size, [None, pa.py_buffer(data)])
    return pa.array(values, type=kind)


def state_names(codes: np.ndarray):  # type: ignore[no-untyped-def]
    """The rig-state name (:data:`drillscope.detect.rigstate.STATES`) of each code, as a pyarrow
    string array built from buffers (as :meth:`RigStates.names` through ``pa.array``, without
    pandas)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    encoded = [name.encode() for name in STATES]
    offsets = np.concatenate(([0], np.cumsum([len(b) for b in encoded]))).astype(np.int32)
    names = pa.Array.from_buffers(pa.string(), len(encoded), [None, pa.py_buffer(offsets),
                                                              pa.py_buffer(b"".join(encoded))])
    index = np.ascontiguousarray(codes, dtype=np.int64)
    return pc.take(names, pa.Array.from_buffers(pa.int64(), index.size, [None, pa.py_buffer(index)]))


def table_formats() -> tuple[str, ...]:
    """:data:`TABLE_FORMATS` and the installed format plugins that write a table
    (a ``write_table(path, schema)`` returning a writer with ``write_table`` and ``close``)."""
    from ..io.formats import plugins

    return TABLE_FORMATS + tuple(name for name, plugin in plugins().items()
                                 if name not in TABLE_FORMATS and callable(getattr(plugin, "write_table", None)))


def table_writer(path: Path, fmt: str, rig: bool = False):  # type: ignore[no-untyped-def]
    """A writer of the estimates table at ``path``, one :func:`table` or piece of it at a
    time (``write_table``, then ``close``); a format of :func:`table_formats` beyond
    parquet and csv is its plugin's writer."""
    schema = table_schema(rig)
    if fmt not in TABLE_FORMATS:
        from ..io.formats import plugins

        return plugins()[fmt].write_table(path, schema)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        # lz4 without dictionary pages: float channels do not repeat, and this is the fastest
        # writer that still compresses (24 h at 100 Hz: 1.0 s and 431 MB, against 2.0 s for zstd);
        # the rig-state names repeat and take a dictionary
        return pq.ParquetWriter(path, schema, compression="lz4", use_dictionary=["rig_state"] if rig else False)
    import pyarrow.csv as pacsv

    return pacsv.CSVWriter(path, schema)


def rescale_table(path: Path, fmt: str, factor: float) -> bool:
    """Multiply the standard deviations (drillscope.estimation.estimator.STD_COLUMNS) of the
    estimates table at ``path`` by ``factor`` [-] in place, a row group (or a block of text)
    at a time through a file beside it: a table written in chunks before the model-fit
    check was known (drillscope.pipeline.longlog). False, and the table left as it is, for
    a plugin's format, which drillscope cannot read back."""
    import os

    import pyarrow as pa

    if fmt not in TABLE_FORMATS:
        return False
    if fmt == "parquet":
        import pyarrow.parquet as pq

        source = pq.ParquetFile(path)
        names = source.schema_arrow.names
        pieces = (source.read_row_group(i) for i in range(source.num_row_groups))
    else:
        import pyarrow.csv as pacsv

        with path.open("rb") as f:
            names = f.readline().decode("utf-8").strip().replace('"', "").split(",")
        types = {name: pa.string() if name == "rig_state" else pa.float64() for name in names}
        pieces = pacsv.open_csv(path, convert_options=pacsv.ConvertOptions(column_types=types))
    rig = "rig_state" in names
    scratch = path.with_name(path.name + ".scaling")
    writer = table_writer(scratch, fmt, rig)
    try:
        for piece in pieces:
            columns = {name: piece.column(name).to_numpy(zero_copy_only=False) for name in names}
            columns.update({name: columns[name] * factor for name in STD_COLUMNS})
            writer.write_table(table(columns, rig))
    finally:
        writer.close()
    os.replace(scratch, path)
    return True


def write_summary(doc: dict[str, Any], folder: Path) -> None:
    """``summary.json`` into ``folder`` (one space of indent, UTF-8, a final newline)."""
    (folder / "summary.json").write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")


def write_table(log: Log, estimates: Estimates, rig: RigStates | None, path: Path, fmt: str) -> None:
    """The estimates table of ``log`` (:func:`table`, with the rig-state columns where ``rig``
    is available) into the file ``path`` in the format ``fmt``."""
    rig = rig if rig is not None and rig.available else None
    columns = dict(estimates.columns)
    if rig is not None:
        nan = np.full(len(log), np.nan)
        depths = rig.depths
        columns.update(rig_state=state_names(rig.codes), bit_depth=depths.bit_depth if depths is not None else nan,
                       hole_depth=depths.hole_depth if depths is not None else nan)
    writer = table_writer(path, fmt, rig is not None)
    try:
        writer.write_table(table(columns, rig is not None))
    finally:
        writer.close()


def start_table(out: Path, fmt: str, log: Log, estimates: Estimates, rig: RigStates | None) -> BackgroundFile:
    """Start writing ``estimates.<fmt>`` of the result folder ``out`` on a background thread
    (:class:`drillscope.pipeline.outputs.BackgroundFile`, :func:`write_table`); give it to
    :func:`write_outputs` as ``table``. Check the folder first (:func:`check_output_folder`).

    The thread only reads the estimates' columns (no stage changes them after the
    estimator), and pyarrow's writer releases the GIL, so it runs beside detection."""
    if fmt not in table_formats():
        raise FormatError(f"--format {fmt!r} is unknown; use one of {', '.join(table_formats())}.")
    return BackgroundFile(out, f"estimates.{fmt}", lambda path: write_table(log, estimates, rig, path, fmt))


def _write_rig_tables(doc: dict[str, Any], folder: Path) -> None:
    """``stands.csv`` and ``intervals.csv`` (:func:`drillscope.detect.stands.to_csv`) when the
    summary has them."""
    if "stands" in doc:
        (folder / "stands.csv").write_text(to_csv(doc["stands"], ("stand",)), encoding="utf-8")
        (folder / "intervals.csv").write_text(to_csv(doc["intervals"], ("depth_from_m", "depth_to_m")),
                                              encoding="utf-8")


_RESULT_FILES = ("summary.json", "report.html", "stands.csv", "intervals.csv")


def is_result(name: str) -> bool:
    """Whether ``name`` is a file an analysis writes (for output folders without a manifest)."""
    return name in _RESULT_FILES or name.endswith(".rrd") or name in {f"estimates.{f}" for f in table_formats()}


def check_output_folder(out: Path, force: bool, run: str | None = None) -> list[str]:
    """Refuse an analysis output folder that cannot or must not be written
    (:func:`drillscope.pipeline.outputs.check_folder`); return the sentences saying which
    stale claims were taken over (``run``: the fleet run's token)."""
    return check_folder(out, force, is_result, "drillscope result", run)


Extra = Callable[[Analysis, dict[str, Any], Path], None]


def write_outputs(analysis: Analysis, out: Path, *, fmt: str = "parquet", force: bool = False,
                  extras: Sequence[Extra] = (), run: str | None = None,
                  table: BackgroundFile | None = None) -> dict[str, Any]:
    """Write ``summary.json`` and ``estimates.<fmt>`` into the folder ``out``; return the
    summary. The folder appears complete or not at all.

    Each of ``extras`` is called as ``extra(analysis, summary, folder)`` to write more files
    (the report, the rerun recording) into the folder before it takes its place. ``run``,
    a fleet run's token, goes into the folder's manifest (:func:`drillscope.pipeline.outputs.finished_by`).
    ``table``, the table already being written (:func:`start_table`, same ``out`` and
    ``fmt``), is waited for and moved in instead of writing it here; it is removed if this
    fails."""
    try:
        if fmt not in table_formats():
            raise FormatError(f"--format {fmt!r} is unknown; use one of {', '.join(table_formats())}.")
        out = Path(out)
        check_output_folder(out, force, run)
        doc = summary(analysis)
        with atomic_folder(out, force, is_result, run) as tmp:
            write_summary(doc, tmp)
            if table is not None:
                table.finish(tmp)
            else:
                write_table(analysis.log, analysis.estimates, analysis.rig, tmp / f"estimates.{fmt}", fmt)
            _write_rig_tables(doc, tmp)
            for extra in extras:
                extra(analysis, doc, tmp)
    finally:
        if table is not None:
            table.discard()
    return doc
