"""The analysis of one log, whole: estimate, detect, tell the rig states, summarise.

:func:`analyze` turns a canonical log and its :class:`~drillscope.pipeline.settings.Settings`
into an :class:`Analysis` (estimates and detection); :func:`summary` makes its
``drillscope.summary/2`` document (:mod:`drillscope.pipeline.summary`). The steps it shares
with the chunked path (:mod:`drillscope.pipeline.longlog`) live in
:mod:`drillscope.pipeline.steps`, detection's in :mod:`drillscope.detect.windows`; the
result folder is :mod:`drillscope.pipeline.folder`'s, the table :mod:`drillscope.pipeline.tables`'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..detect.rigstate import DRILLING, RigStates, classify_rig_states
from ..detect.windows import Detection, detect, dominant_period, period_lags, with_rotating_speed
from ..errors import ParameterError
from ..estimation.estimator import (
    COLUMNS,
    Estimates,
    EstimatorSettings,
    estimate,
    estimate_along_depth,
    restart_gap_for,
    scaled,
)
from ..estimation.fit import FitSums, band_block, window_fits
from ..estimation.identify import Identification, identify
from ..io.log import Log
from ..io.noise import Noise
from ..io.strided import median_step, stride_for
from ..string.geometry import Geometry
from ..string.modes import natural_period
from ..string.params import PAPER_STRING, DrillString
from . import steps
from .settings import Settings
from .summary import depth_role, rig_summary, source_entry, summary_document, window_depth_entry, window_depths

__all__ = ["Analysis", "analyze", "identify_log", "summary", "rig_sections", "preload_kernels", "analysis_kernels",
           "KERNEL_MODULES",
           "turns_backwards", "direction_speeds", "period_source", "compare_measured", "unestimated",
           "DIRECTION_POINTS"]

#: The modules whose compiled kernels an analysis of a whole log calls from Python, in the
#: order it first calls them (the reader's quality control, the discretisation, the Kalman
#: filter and smoother, detection's compiled passes); each declares them in its ``KERNELS``.
#: :func:`preload_kernels` loads their cached code while the log is parsed;
#: tests/test_startup.py checks that an analysis calls no other.
KERNEL_MODULES = ("drillscope.io.qc", "drillscope.estimation.discretize", "drillscope.estimation.kalman",
                  "drillscope.detect.kernels")


def analysis_kernels(modules: Sequence[str] = KERNEL_MODULES) -> tuple[str, ...]:
    """The kernels (``module:function``) the ``modules`` declare in their ``KERNELS``."""
    from importlib import import_module

    return tuple(f"{m}:{name}" for m in modules for name in import_module(m).KERNELS)


def preload_kernels(names: Sequence[str] | None = None):  # type: ignore[no-untyped-def]
    """Start loading the cached machine code of the kernels ``names`` (``module:function``;
    default: :func:`analysis_kernels`) on a background thread (:func:`drillscope._numba.preload`)
    and return the thread. The
    modules are imported here, on the calling thread (two threads importing the same
    modules could see each other's half-initialised modules); a name that is no longer a
    kernel is skipped."""
    from importlib import import_module

    from .._numba import preload

    kernels = []
    for name in analysis_kernels() if names is None else names:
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
    bit_diameter: float | None = None
    start_depth: float | None = None
    model_fit: dict[str, Any] | None = None
    measured_comparison: dict[str, Any] | None = None
    identification: Identification | None = None
    settings: Settings | None = None

def analyze(log: Log, string: DrillString | Geometry | None = None, *, settings: Settings | None = None,
            on_estimates: Callable[[Log, Estimates, RigStates], None] | None = None, **options: Any) -> Analysis:
    """Estimate, detect and tell the rig states of a whole log.

    Parameters
    ----------
    log : Log
        The canonical log (SI units, drillscope.io.log).
    string : DrillString or Geometry, optional
        The string (default: ``settings.string``, the paper's); a geometry is rebuilt at the
        log's bit depth as it changes, or taken at the fixed ``settings.depth`` [m].
    settings : Settings, optional
        How to analyse (:class:`drillscope.pipeline.settings.Settings`); ``options`` are its
        fields as keywords (``model=``, ``detector=``, ...), checked as the command line
        checks them.
    on_estimates : callable, optional
        Called as ``on_estimates(log, estimates, rig_states)`` once the estimates and the rig
        states are known, before detection (:func:`drillscope.pipeline.tables.start_table`
        writes the table then).

    Returns
    -------
    Analysis

    Notes
    -----
    With ``settings.identify`` the string is first identified from the log
    (:func:`identify_log`, starting from the string) and, where the log pins it down, the log
    is analysed with the identified string and noise levels (a geometry then gives one lumped
    string at the bit depth); where it does not, with the string given, and the summary says
    why. The detector reads the measured ``downhole_speed`` when the log has one (and
    ``settings.use_downhole``), else the estimated bit speed, read as zero where it is below
    zero (drillscope.detect.windows.clip_estimate; the estimates keep it); where that
    estimate's model does not fit the log (drillscope.estimation.fit), the surface torque's
    periods choose the window length. ``model_fit`` holds the fit's figures, ``std_scale``,
    ``band_scale`` and ``applied_scale``, the factor the estimates' standard deviations were
    multiplied by. A string that turns backwards (negative median surface speed) is
    classified with every sign flipped. Rig states and depths (drillscope.detect.rigstate)
    label each window.
    """
    if settings is None:
        settings = Settings(**({"string": string} if string is not None else {}), **options)
    elif string is not None or options:
        settings = settings.replace(**({"string": string} if string is not None else {}), **options)
    s = settings
    string, depth, string_source, noise = s.string, s.depth, s.string_source, s.noise
    identification = None
    if s.identify:
        identification = identify_log(log, string, depth=depth, string_given=string_source != "paper")
        if identification.identifiable:
            string, depth = identification.string, None
            string_source = f"identified from the log (start: {string_source})"
            if noise.speed <= 0 and noise.torque <= 0:
                noise = Noise(identification.noise.speed, identification.noise.torque)
    measured = s.use_downhole and "downhole_speed" in log
    estimable = "surface_torque" in log and ("surface_speed" in log or "surface_angle" in log)
    if isinstance(string, Geometry):
        est = estimate_along_depth(log, string, s.model, depth=depth, smoother=s.smoother, noise=noise)
    elif estimable or not measured:
        est = estimate(log, string, s.model, smoother=s.smoother, noise=noise)
    else:
        est = unestimated(log)
    natural = steps.natural_period_of(string, est.segments)
    # along the depth each stage's natural period, its stages cut at the top drive's stops
    stops = steps.stop_spans(log, est.settings.restart_gap) if est.segments else None
    bit, surface, torque = steps.oriented(turns_backwards(est["surface_speed"]),
                                          log["downhole_speed"] if measured else est["bit_speed"],
                                          est["surface_speed"], est["surface_torque"])
    # one pass over the innovations gives the whole log's fit statistics and the bands' calibration
    sums = (FitSums(est.settings.measured, band_block(est.settings.median_step, natural)).add(est.innovations)
            if est.innovations.size else None)
    whole = sums.statistics() if sums is not None else None
    scales = steps.fit_scales(whole, sums) if whole is not None else None  # type: ignore[arg-type]
    unscaled = est  # the detector's settled test reads the filter's own standard deviations
    if scales is not None:  # the scale needs the whole log's figures only, so the table can start now
        est = scaled(est, scales["applied_scale"])
    comparison = compare_measured(est, log["downhole_speed"]) if measured and estimable else None
    rig = classify_rig_states(log, s.rig_state, start_depth=s.start_depth)
    if on_estimates is not None:
        on_estimates(log, est, rig)
    detector = with_rotating_speed(s.detector, direction_speeds(log))
    det = detect(log.time, bit, surface, torque,
                 natural_period_s=steps.natural_periods_of(string, est.segments, stops),
                 gaps=sorted([*log.gaps, *est.blind]),
                 bit_speed_std=None if measured else unscaled["bit_speed_std"],
                 steady_std=unscaled.settings.steady_bit_speed_std, restart_gap=est.settings.restart_gap,
                 settings=detector, period_source=period_source(whole, measured), where=log.source,
                 estimated=not measured,  # an estimate is read as zero below zero (detect.clip_estimate)
                 measured=measured,  # a measured speed's period search does not follow the string
                 band_scale=scales["applied_scale"] if scales is not None else 1.0)  # the bands the report draws
    fit = None
    if whole is not None:
        fit = steps.fit_with_windows(whole, scales,  # type: ignore[arg-type]
                                     window_fits(log.time, est.innovations, est.settings.measured, det.windows))
    steps.label_windows(det.windows, log.time, rig, log["surface_speed"] if "surface_speed" in log else None)
    return Analysis(log, est, det, string_source, "downhole_speed" if measured else "estimate", rig=rig,
                    states=s.states, depth_step=s.depth_step,
                    bit_diameter=steps.bit_diameter(rig, string, s.bit_diameter),
                    start_depth=s.start_depth, model_fit=fit, measured_comparison=comparison,
                    identification=identification, settings=s)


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
                                 friction_rate_q=0.0, measurement_var=(), restart_gap=restart_gap_for(step),
                                 median_step=step, steady_bit_speed_std=math.nan)
    counts = dict.fromkeys(("speed_missing_predicted", "torque_held", "restarts", "irregular_steps",
                            "covariance_propagated", "samples_unestimated"), 0)
    missing = [r for r in ("surface_torque", "surface_speed") if r not in log]
    return Estimates(columns, settings, counts, [f"no estimate: the log has no {' and no '.join(missing)}; the "
                                                 "measured "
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
    (drillscope.pipeline.longlog.firstpass) for the turning direction and the rotating speed."""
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


def rig_sections(analysis: Analysis) -> dict[str, Any]:
    """The summary's rig-state keys (docs/formats.md): ``rig_state``, ``by_state``,
    ``off_bottom``, ``stands``, ``intervals``; empty when the log has no channels for rig
    states."""
    return rig_summary(analysis.log, analysis.rig, analysis.detection, analysis.states, analysis.depth_step,
                       analysis.bit_diameter, analysis.start_depth)


def summary(analysis: Analysis) -> dict[str, Any]:
    """The ``drillscope.summary/2`` document (SI units, times in seconds from the log start;
    :func:`drillscope.pipeline.summary.summary_document`)."""
    log, est, det, rig = analysis.log, analysis.estimates, analysis.detection, analysis.rig
    t = log.time
    role = depth_role(log)
    depths = window_depths(t, log[role], det.windows) if role is not None else None
    return summary_document(
        source=source_entry(log), samples=len(log), duration=float(t[-1] - t[0]) if t.size else 0.0,
        warnings=[*log.warnings, *est.warnings, *(f"rig states: {n}" for n in (rig.notes if rig is not None else ()))],
        history=log.history, gaps=log.gaps, rotating=log.rotating, settings=est.settings, counts=est.counts,
        string_source=analysis.string_source, detection=det, bit_speed_source=analysis.bit_speed_source,
        depth=window_depth_entry(role, depths, rig, t, det.windows), fit=analysis.model_fit,
        rig_sections=rig_sections(analysis), segments=est.segments,
        measured_comparison=analysis.measured_comparison, identification=analysis.identification)
