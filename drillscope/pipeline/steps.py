"""The steps the whole-log analysis and the chunked one share.

:func:`drillscope.pipeline.analysis.analyze` runs them over the whole log;
:mod:`drillscope.pipeline.longlog` runs the same functions over chunks (detection's own steps
are :mod:`drillscope.detect.windows`'s, the summary's :func:`drillscope.pipeline.summary.summary_document`).
Both call them through this module (``steps.label_windows(...)``), so a step changed here
changes both results (tests/test_pipeline_steps.py).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..detect.rigstate import RigStates
from ..detect.stands import window_states
from ..detect.windows import NaturalPeriods
from ..estimation.estimator import STOP_SPEED, DepthSegment, stop_runs
from ..estimation.fit import FitSums, applied_scale, std_scale
from ..io.log import Log
from ..string.geometry import Geometry
from ..string.modes import natural_period
from ..string.params import DrillString

__all__ = ["natural_period_of", "natural_periods_of", "stop_spans", "segments_natural_period", "oriented",
           "fit_scales",
           "fit_with_windows", "label_windows", "bit_diameter"]


def segments_natural_period(segments: Sequence[DepthSegment]) -> float:
    """The natural period [s] the detector sizes its windows by when no stick-slip period
    is found: the median over the samples of each depth segment's."""
    periods = np.array([s.natural_period_s for s in segments])
    weights = np.array([s.stop - s.start for s in segments], dtype=float)
    order = np.argsort(periods)
    cum = np.cumsum(weights[order])
    return float(periods[order][np.searchsorted(cum, 0.5 * cum[-1])])


def natural_period_of(string: DrillString, segments: Sequence[DepthSegment] = ()) -> float:
    """The first natural period [s] detection takes: a lumped string's
    (:func:`drillscope.string.params.natural_period`), or along the depth of a geometry the
    segments' median (:func:`segments_natural_period`)."""
    return segments_natural_period(segments) if segments else natural_period(string)


def natural_periods_of(string: DrillString | Geometry, segments: Sequence[DepthSegment] = (),
                       stops: np.ndarray | None = None) -> float | NaturalPeriods:
    """The first natural period detection follows: a lumped string's (a constant,
    :func:`natural_period_of`), or along the depth of a geometry each depth segment's from
    its first sample on (a step function of time, drillscope.detect.windows.NaturalPeriods,
    whose ``median`` is :func:`segments_natural_period`), with the top drive's ``stops``
    (:func:`stop_spans`), where its stages are cut."""
    if not segments:
        return natural_period_of(string)  # type: ignore[arg-type]
    return NaturalPeriods(np.array([s.t_start for s in segments], float),
                          np.array([s.natural_period_s for s in segments], float), segments_natural_period(segments),
                          np.zeros((0, 2)) if stops is None else stops)


def stop_spans(log: Log, restart_gap: float) -> np.ndarray:
    """The top drive's stops in ``log`` that restart the estimate along the depth
    (drillscope.estimation.estimator.stop_runs, restart gap ``restart_gap`` [s]), as rows of
    start (first stopped sample) and end (first turning sample, or the last sample) [s];
    none without a surface speed."""
    t, speed = log.time, log["surface_speed"] if "surface_speed" in log else None
    if speed is None or not t.size:
        return np.zeros((0, 2))
    slow = np.abs(np.nan_to_num(speed, nan=np.inf)) < STOP_SPEED
    rows = [(float(t[a]), float(t[min(b, t.size - 1)])) for a, b in stop_runs(t, speed, restart_gap)
            if slow[a:b].all()]
    return np.array(rows, float).reshape(-1, 2)


def oriented(backwards: bool, *signals: np.ndarray) -> tuple[np.ndarray, ...]:
    """The signals of a string turning the other way (negative speeds and torque) with
    their sign flipped, so that it is classified as turning forwards."""
    return tuple(-x for x in signals) if backwards else signals


def fit_scales(whole: dict[str, Any], sums: FitSums) -> dict[str, float]:
    """The factors the estimates' standard deviations take from the whole log's model fit
    (drillscope.estimation.fit): ``band_scale`` (the innovations' long-run calibration) and
    ``applied_scale`` (the one applied) [-]."""
    band = sums.band_scale()
    return {"band_scale": band, "applied_scale": applied_scale({**whole, "band_scale": band})}


def fit_with_windows(whole: dict[str, Any], scales: dict[str, float], windows: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary's model fit: the whole log's figures, each window's, ``std_scale`` and
    the ``scales`` (:func:`fit_scales`)."""
    fit = {**whole, "windows": windows}
    fit["std_scale"] = std_scale(fit)
    fit.update(scales)
    return fit


def label_windows(windows: list[dict[str, Any]], t: np.ndarray, rig: RigStates | None,
                  surface_speed: np.ndarray | None) -> None:
    """Add each window's rig states and drilling parameters
    (:func:`drillscope.detect.stands.window_states`) to it in place, where the log has rig
    states; ``t`` [s] and ``surface_speed`` [rad/s] are the rig channels' samples."""
    if rig is None or not rig.available:
        return
    for w, extra in zip(windows, window_states(t, rig.codes, windows, surface_speed, rig.wob)):
        w.update(extra)


def bit_diameter(rig: RigStates | None, string: DrillString | Geometry, given: float | None = None) -> float | None:
    """The bit diameter [m] the drilling parameters (MSE) take: ``given`` (``--bit-diameter``),
    else the rig-state settings', else a geometry's ``[bit] diameter``; ``None`` for a lumped
    string without one (its borehole radius is a model parameter, not the bit: no MSE)."""
    from_rig = rig.settings.bit_diameter if rig is not None else None
    return given or from_rig or (string.bit_diameter if isinstance(string, Geometry) else None)
