"""Long logs in bounded memory: read, estimate and detect in time chunks.

:func:`analyze_chunked` gives what :func:`drillscope.pipeline.analysis.analyze` and
:func:`drillscope.pipeline.analysis.write_outputs` give for the whole log, from a
:class:`~drillscope.io.chunks.ChunkedLog`, holding a few chunks at a time (docs/model.md, 14):

1. **Scan** (a pass over the file): sample count and span, the strided subsamples of the
   whole log (:mod:`drillscope.io.strided`: median step, sensor noise, spike limits, turning
   direction), each channel's finite range, the rotating segments.
2. **Estimate** (a second pass): the log is cut at every ``chunk_s`` seconds of the
   provisional-window grid. Each chunk is estimated by :func:`drillscope.estimation.estimator.estimate`
   with the whole log's settings over the chunk and an overlap of ``overlap`` seconds on
   each side: the filter, started at the wide prior one overlap before the chunk, has
   forgotten its start by the chunk's first sample, and the smoother, started at the filter
   one overlap after the chunk's end, has forgotten its end by the chunk's last one, so each
   chunk's estimates equal the whole log's to rounding (the overlap is 50 time constants of
   the steady filter, at least 60 s). Gaps and spikes are found on the way, the table is
   written chunk by chunk, and the detector's inputs are spilled to disk.
3. **Detect** (over the spilled inputs): the window length from the provisional windows'
   periods, then the windows in batches of whole windows.

Modules: ``firstpass`` (the first pass), ``spans`` (where each chunk's estimate starts and ends,
the samples kept meanwhile, what is carried across), ``kept`` (channels kept whole through
the first pass), ``rig`` (rig states, depths and stands), ``alongdepth`` (a string
geometry rebuilt along the bit depth).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ...detect.rigstate import RigStates, classify_rig_states
from ...detect.windows import (
    Clipped,
    DetectorSettings,
    Stages,
    check_lengths,
    classify_windows,
    detector_inputs,
    plan_stages,
    resolves,
    sample_masks,
    stage_provisional_periods,
    stage_window_edges,
    stage_window_lengths,
    staged_detection,
    windup_mask,
    with_rotating_speed,
)
from ...errors import FormatError
from ...estimation.estimator import Estimates, count_warnings, estimate, restart_gap_for, table_counts
from ...estimation.fit import FitSums, band_block, window_fits
from ...io import qc
from ...io.chunks import ChunkedLog
from ...io.log import Log
from ...io.noise import Noise
from ...string.geometry import Geometry
from ...string.params import DrillString
from .. import steps
from ..analysis import period_source
from ..memory import tune_allocator
from ..settings import Settings
from ..summary import depth_role, rig_summary, source_entry, summary_document, window_depth_entry, window_depths
from ..tables import rescale_table, table, table_writer
from .alongdepth import DEPTH_ROLES, DepthRuns, chunk_estimate, depth_runs, steady_std, stops_warning
from .firstpass import Scan
from .kept import KeptChannels
from .rig import RIG_ROLES, has_rig_channels, rig_columns
from .spans import (
    MIN_OVERLAP,
    OVERLAP_TIME_CONSTANTS,
    Buffer,
    chunk_bounds,
    complete_samples,
    gaps_and_spikes,
    held_torque,
    left_start,
    merge_spans,
    overlap_for,
    padded,
    right_end,
)

__all__ = ["analyze_chunked", "Scan", "overlap_for", "MIN_OVERLAP", "OVERLAP_TIME_CONSTANTS"]


@dataclass
class _Settings:
    """What every chunk of one log is estimated and detected with."""

    log: ChunkedLog
    string: DrillString
    model: str
    smoother: bool
    levels: Noise
    detector: DetectorSettings
    step: float
    restart_gap: float
    overlap: float
    bounds: np.ndarray
    per: int
    provisional: np.ndarray
    backwards: bool
    measured_bit: bool
    depth: str | None
    rig: RigStates | None = None  # the whole log's rig states (.rig), None without rig channels
    rig_time: np.ndarray | None = None  # the times [s] of all samples, when ``rig`` is set
    along: DepthRuns | None = None  # a geometry's stretches of one string each (.alongdepth)
    natural_s: float | None = None  # the natural period the detector takes, when not the string's
    steady_std: float | None = None  # the estimates' steady bit-speed std, when not each chunk's
    stages: Stages | None = None  # the detector's stages (detect.plan_stages): the provisional grid's

    @property
    def natural(self) -> float:
        """The string's first natural period [s] (along the depth: the stretches' median)."""
        return steps.natural_period_of(self.string) if self.natural_s is None else self.natural_s

    @property
    def measured(self) -> list[str]:
        return [r for r in ("surface_speed", "surface_angle") if r in self.log]

    @property
    def need(self) -> int:
        """Samples with every measured channel that an overlap holds."""
        return int(math.ceil(self.overlap / self.step))


class _Estimation:
    """The second pass: chunks estimated as their data arrive (module notes), the table
    written and the detector's inputs spilled chunk by chunk, the counts summed."""

    def __init__(self, s: _Settings, folder: Path, table_format: str, recording: Any) -> None:
        self.s, self.recording = s, recording
        self.spill = folder / ".spill"
        self.spill.mkdir()
        self.writer = table_writer(folder / f"estimates.{table_format}", table_format, s.rig is not None)
        self.buffer = Buffer()
        self.free = False  # the bit broke free before this chunk (detect.windup_mask)
        # the provisional windows' periods with their stage (detect.stage_provisional_periods), of the
        # bit speed and of the torque (where the model does not fit)
        self.torque_periods: list[tuple[int, float | None]] = []
        self.fit: FitSums | None = None  # the normalised innovations' sums (drillscope.estimation.fit)
        self.held = math.nan  # the last finite torque before the buffer's samples
        self.gaps: list[tuple[float, float]] = []
        self.blind: list[tuple[float, float]] = []
        self.periods: list[tuple[int, float | None]] = []
        self.settings: Any = None  # the estimator's (the same for every chunk)
        # an estimate's samples read as zero below zero, summed over the chunks (detect.clip_estimate)
        self.clipped: Clipped | None = None if s.measured_bit else Clipped()
        self.totals = dict.fromkeys(("speed_missing_predicted", "torque_held", "restarts", "irregular_steps",
                                     "covariance_propagated", "samples_unestimated",
                                     *table_counts(*(np.zeros(0),) * 3)), 0)

    def run(self, pieces: ChunkedLog, spike_limits: dict[str, float]) -> dict[str, int]:
        """Read the log again, estimate every chunk; return the spike counts."""
        s = self.s
        spikes = dict.fromkeys(spike_limits, 0)
        tail: dict[str, np.ndarray] = {}
        k = 0
        try:
            for piece in pieces:
                gaps_and_spikes(piece, tail, qc.GAP_FACTOR * s.step, spike_limits, self.gaps, spikes)
                self.buffer.append({"time": piece.time, **piece.values})
                while k < s.bounds.size - 2 and self._ready(s.bounds[k + 1]):
                    self._chunk(k, last=False)
                    k += 1
            while k < s.bounds.size - 1:
                self._chunk(k, last=k == s.bounds.size - 2)
                k += 1
        finally:
            self.writer.close()
        self.blind = merge_spans(self.blind)
        return spikes

    def _ready(self, edge: float) -> bool:
        """Whether the buffer holds all that the chunk ending at ``edge`` needs after it."""
        s = self.s
        if self.buffer.last_time() < edge + s.overlap:
            return False
        cols = self.buffer.columns()
        t = cols["time"]
        return right_end(t, complete_samples(cols, s.measured), edge, s.overlap, s.need, s.restart_gap, False) < t.size

    def _chunk(self, k: int, last: bool) -> None:
        s = self.s
        cols = self.buffer.columns()
        t = cols.get("time", np.empty(0))
        complete = complete_samples(cols, s.measured)
        lo = int(np.searchsorted(t, left_start(t, complete, s.bounds[k], s.overlap, s.need, s.restart_gap)))
        hi = t.size if last else right_end(t, complete, s.bounds[k + 1], s.overlap, s.need, s.restart_gap, True)
        a = int(np.searchsorted(t, s.bounds[k])) - lo
        b = (t.size if last else int(np.searchsorted(t, s.bounds[k + 1]))) - lo
        sub = Log(time=t[lo:hi], channels={role: replace(s.log.channels[role], values=v[lo:hi])
                                           for role, v in cols.items() if role != "time"}, source=s.log.source)
        raw_torque = sub["surface_torque"] if "surface_torque" in sub else None
        sub = held_torque(sub, self.held)
        following = math.inf if last else left_start(t, complete, s.bounds[k + 1], s.overlap, s.need, s.restart_gap)
        cut = int(np.searchsorted(t, following))  # what the next chunk does not need
        if raw_torque is not None and (finite := np.flatnonzero(np.isfinite(cols["surface_torque"][:cut]))).size:
            self.held = float(cols["surface_torque"][finite[-1]])
        self.buffer.drop_before(following)
        if b <= a:  # the chunk lies in a gap
            return
        if s.along is None:
            est = _estimate_span(padded(sub, s.restart_gap), s.string, s.model, s.smoother, s.levels, s.restart_gap,
                                 s.step, a, b)
        else:
            est = chunk_estimate(sub, int(np.searchsorted(s.along.t, sub.time[0])), a, b, s.along, s.model,
                                 {"smoother": s.smoother, "noise": s.levels, "restart_gap": s.restart_gap,
                                  "median_step": s.step})
        self.settings = self.settings or est.settings
        if s.steady_std is not None:
            self.settings = replace(self.settings, steady_bit_speed_std=s.steady_std)
        _tally(self.totals, est, sub, raw_torque, a, b, first=k == 0 and s.along is None)
        self.blind.extend(span for span in est.blind if span[0] < sub.time[-1])  # not the padding's
        interior = {name: v[a:b] for name, v in est.columns.items()}
        if s.rig is not None:
            self.writer.write_table(table({**interior, **rig_columns(s.rig, s.rig_time, interior["time_s"])}, True))
        else:
            self.writer.write_table(table(interior))
        from ...viewer import log_estimates

        log_estimates(self.recording, Log(time=interior["time_s"], channels={
            role: replace(ch, values=ch.values[a:b]) for role, ch in sub.channels.items()}), interior, self.gaps,
            more=True)
        bit, surface, torque = steps.oriented(s.backwards,
                                              sub["downhole_speed"][a:b] if s.measured_bit else interior["bit_speed"],
                                              interior["surface_speed"], interior["surface_torque"])
        std = np.full(b - a, np.nan) if s.measured_bit else interior["bit_speed_std"]
        # as detect(): after the sign flip; the table keeps the estimate
        bit, settled, stopped, counts = detector_inputs(bit, surface, None if s.measured_bit else std,
                                                        self.settings.steady_bit_speed_std, s.detector,
                                                        estimated=not s.measured_bit)
        if self.clipped is not None and counts is not None:
            self.clipped = self.clipped.add(counts)
        det = {"time": interior["time_s"], "bit": bit, "surface": surface, "torque": torque, "std": std}
        if s.depth is not None:
            det["depth"] = sub[s.depth][a:b]
        self.fit = self.fit or FitSums(est.settings.measured, band_block(s.step, s.natural))
        self.fit.add(est.innovations[:, a:b])
        for r, z in enumerate(est.innovations[:, a:b]):
            det[f"z{r}"] = z
        np.savez(self.spill / f"{k:06d}.npz", **det)
        stages = s.stages
        assert stages is not None
        if s.detector.window_s is None and (s.measured_bit or any(resolves(n, s.step) for n in stages.natural
                                                                  if n is not None)):
            windup, self.free = windup_mask(det["bit"], det["surface"], stopped, self.free, settled)
            first, last = k * s.per, min((k + 1) * s.per, s.provisional.size - 1)  # this chunk's provisional windows
            usable = settled & ~stopped & ~windup
            self.periods.extend(stage_provisional_periods(det["time"], det["bit"], usable, stages, first, last,
                                                          s.detector, s.step, s.measured_bit))
            self.torque_periods.extend(stage_provisional_periods(det["time"], det["torque"], usable, stages, first,
                                                                 last, s.detector, s.step, s.measured_bit,
                                                                 swing=False))


def _first_pass(log: ChunkedLog, along_depth: bool) -> tuple[Scan, KeptChannels | None, KeptChannels | None]:
    """One pass over ``log``: its :class:`Scan`, and the rig channels and (``along_depth``)
    the depth channels kept whole."""
    scan = Scan(log)
    rig_channels = KeptChannels(log, RIG_ROLES) if has_rig_channels(log.channels) else None
    depth_channels = KeptChannels(log, DEPTH_ROLES) if along_depth else None
    for piece in log:
        scan.add(piece)
        if rig_channels is not None:
            rig_channels.add(piece)
        if depth_channels is not None:
            depth_channels.add(piece)
    return scan, rig_channels, depth_channels


def analyze_chunked(log: ChunkedLog, folder: Path, *, chunk_s: float, settings: Settings | None = None,
                    table_format: str = "parquet", recording: Any = None) -> dict[str, Any]:
    """Analyze a log chunk by chunk into ``folder`` (the estimates table); return the
    summary (:func:`drillscope.pipeline.summary.summary_document`). See the module notes.

    Parameters
    ----------
    log : ChunkedLog
        The log, read in pieces (drillscope.io.chunks).
    folder : Path
        An empty folder to write into (the caller makes it appear atomically).
    chunk_s : float
        Chunk length [s], rounded to whole 120 s provisional windows.
    settings : Settings, optional
        How to analyse (drillscope.pipeline.settings), as for the whole log; a string
        geometry is rebuilt along the log's bit depth (module ``alongdepth``) unless
        ``settings.depth`` [m] fixes it. ``settings.identify`` needs the whole log.
    table_format : str
        ``parquet`` or ``csv``.
    recording : rerun.RecordingStream, optional
        Where to stream the log and its estimates chunk by chunk, then the results
        (drillscope.viewer; ``None``: nowhere).
    """
    from ...viewer import log_results

    settings = settings or Settings()
    string, model, smoother, depth = settings.string, settings.model, settings.smoother, settings.depth
    use_downhole, string_source = settings.use_downhole, settings.string_source
    where = log.source or "the log"
    geometry = string if isinstance(string, Geometry) else None
    tune_allocator()  # the same arrays chunk after chunk: reused, not faulted in again (pipeline.memory)
    kept = log.keep_beyond
    scan, rig_channels, depth_channels = _first_pass(log, geometry is not None)
    if log.keep_beyond != kept:  # a channel beyond its limit throughout (a unit, not spikes): read again, kept
        scan, rig_channels, depth_channels = _first_pass(log, geometry is not None)
    if scan.n < 2:
        raise FormatError(f"{where}: {scan.n} sample; the estimator needs at least two.")
    if log.metadata.get("index") != "depth":
        scan.check_span(where)  # a stamp decades off is refused as the whole read refuses it
    if "surface_torque" not in log or ("surface_speed" not in log and "surface_angle" not in log):
        raise FormatError(f"{where}: the estimator needs surface_torque and surface_speed (or surface_angle); map "
                          "them with --map ROLE=COLUMN:UNIT.")
    reader_warnings, history = list(log.warnings), list(log.history)
    step = scan.median_step()
    restart_gap = restart_gap_for(step)
    given = settings.noise
    levels = Noise(*(g if g > 0 else m for g, m in zip(_fields(given), _fields(scan.noise()))))
    depth_log = depth_channels.log() if geometry is not None and depth_channels is not None else None
    along = depth_runs(depth_log, geometry, restart_gap, depth) if depth_log is not None else None
    strings = [string] if along is None else [r.string for r in along.strings]
    string = strings[0]
    overlap = max(*(overlap_for(x, model, step, levels, log.channels) for x in strings), 2.0 * restart_gap)
    if not math.isfinite(overlap):
        raise FormatError(f"{where}: the estimator does not settle for this string and log; analyze it whole "
                          "(--chunk off).")
    natural = steps.natural_period_of(string, along.segments if along is not None else ())
    # along the depth, each stage's windows follow its own natural period (detect.plan_stages)
    stops = steps.stop_spans(depth_log, restart_gap) if depth_log is not None else None  # as the whole log's
    stages = plan_stages(0.0, scan.t_last, steps.natural_periods_of(string, along.segments if along is not None
                                                                     else (), stops), settings.detector.periods)
    bounds, per = chunk_bounds(scan.t_last, chunk_s, natural, stages.provisional if stages.staged else None)
    rig_log = rig_channels.log() if rig_channels is not None else None
    rig = classify_rig_states(rig_log, settings.rig_state, start_depth=settings.start_depth) if rig_log else None
    s = _Settings(log, string, model, smoother, levels,
                  with_rotating_speed(settings.detector, scan.direction.values()), step, restart_gap,
                  overlap, bounds, per, stages.provisional, scan.backwards(),
                  use_downhole and "downhole_speed" in log, depth_role(log),
                  rig if rig is not None and rig.available else None, None if rig_log is None else rig_log.time,
                  along, None if along is None else natural,
                  None if along is None else max(steady_std(x, model, step, levels, log.channels, smoother)
                                                 for x in strings), stages)
    second = _Estimation(s, folder, table_format, recording)
    spikes = second.run(log, scan.spike_limits())
    if along is not None:  # estimate_along_depth's count
        second.totals["restarts_at_stops"] = int(along.stops.size)
    if second.settings is None:
        raise FormatError(f"{where}: no two samples lie within {overlap:.4g} s of each other; there is nothing to "
                          "estimate.")
    est_settings = replace(second.settings, noise={
        "speed": levels.speed, "torque": levels.torque, "angle": levels.angle,
        "measured_on_log": [r for r, g in zip(("speed", "torque", "angle"), _fields(given)) if g <= 0]})
    fit = second.fit.statistics() if second.fit is not None else None
    torque_first = period_source(fit, s.measured_bit) == "surface_torque"
    lengths, provisional = stage_window_lengths(second.torque_periods if torque_first else second.periods, stages,
                                                s.detector, step)
    check_lengths(min(lengths), s.detector, step, where)
    scales = steps.fit_scales(fit, second.fit) if fit is not None else None  # type: ignore[arg-type]
    edges, owner = stage_window_edges(stages, lengths)
    windows, depths, per_window = _detect(second.spill, edges,
                                          sorted([*second.gaps, *second.blind]), restart_gap, s.detector,
                                          est_settings.steady_bit_speed_std, s.measured_bit, step,
                                          np.array(stages.natural, float)[owner] if stages.staged else natural,
                                          est_settings.measured, scales["applied_scale"] if scales else 1.0,
                                          min(lengths) if stages.staged else None)
    if fit is not None:
        fit = steps.fit_with_windows(fit, scales, per_window)  # type: ignore[arg-type]
        # the table was written before the fit was known; the recording keeps the model's bands
        if fit["applied_scale"] != 1.0:
            if rescale_table(folder / f"estimates.{table_format}", table_format, fit["applied_scale"]):
                est_settings = replace(est_settings,
                                       steady_bit_speed_std=est_settings.steady_bit_speed_std * fit["applied_scale"])
            else:
                reader_warnings.append(f"The estimates table ({table_format}, a plugin's format, cannot be read back) "
                                       f"keeps the model's ±2σ bands; scale them by {fit['applied_scale']:.3g} "
                                       "(model_fit.applied_scale), or analyze the log whole (--chunk off).")
    shutil.rmtree(second.spill)
    length = per * (s.provisional[1] - s.provisional[0]) if bounds.size > 2 else scan.t_last
    if stages.staged and bounds.size > 2:  # the stages' provisional windows differ: the longest chunk
        length = float(np.max(np.diff(bounds[:-1])))
    history.append(f"analysed in {bounds.size - 1} chunk{'s' if bounds.size > 2 else ''} of up to {length:g} s with "
                   f"{overlap:.4g} s of overlap (drillscope.pipeline.longlog)")
    detection = staged_detection(windows, stages, lengths, provisional, owner, natural, s.detector, scan.t_last, step,
                                 clipped=second.clipped, measured=s.measured_bit)
    if s.rig is not None and rig_log is not None:
        rig_log.gaps = second.gaps
        steps.label_windows(windows, rig_log.time, s.rig,
                            rig_log["surface_speed"] if "surface_speed" in rig_log else None)
    doc = summary_document(
        source=source_entry(log), samples=scan.n, duration=scan.t_last,
        warnings=[*reader_warnings, *(qc.beyond_warning(r, n) for r, n in log.beyond.items()),
                  *qc.channel_warnings(scan.dead(), spikes, second.gaps),
                  *scan.plausibility.warnings(),
                  *count_warnings(second.totals, len(second.blind), restart_gap),
                  *(stops_warning(along.stops, restart_gap) if along is not None else []),
                  *(f"rig states: {n}" for n in (rig.notes if rig is not None else ()))],  # as the whole log's
        history=history, gaps=second.gaps, rotating=scan.rotating.close() if "surface_speed" in log else [],
        settings=est_settings, counts=second.totals, string_source=string_source,
        detection=detection, bit_speed_source="downhole_speed" if s.measured_bit else "estimate",
        depth=window_depth_entry(s.depth, depths if s.depth is not None else None, s.rig,
                                 rig_log.time if rig_log is not None else None, windows),
        fit=fit, rig_sections=rig_summary(rig_log, s.rig, detection, settings.states, settings.depth_step,
                                          steps.bit_diameter(s.rig, geometry or string, settings.bit_diameter),
                                          settings.start_depth)
        if s.rig is not None and rig_log is not None else {},
        segments=along.segments if along is not None else ())
    log_results(recording, doc, 0.0, scan.t_last, log.start_time, log.source)
    return doc


def _fields(noise: Noise) -> tuple[float, float, float]:
    return noise.speed, noise.torque, noise.angle


def _estimate_span(sub: Log, string: DrillString, model: str, smoother: bool, levels: Noise, restart_gap: float,
                   step: float, a: int, b: int) -> Estimates:
    """:func:`estimate` of one chunk with its overlaps; a chunk with no measurement at all
    is left unestimated (NaN), as the whole log's estimate leaves such a run."""
    has = [np.isfinite(sub[r]).any() for r in ("surface_torque", "surface_speed", "surface_angle") if r in sub]
    if all(has):
        return estimate(sub, string, model, smoother=smoother, noise=levels, restart_gap=restart_gap,
                        median_step=step)
    raise FormatError(f"{sub.source}: the chunk from {sub.time[a]:g} s to {sub.time[b - 1]:g} s holds no valid "
                      "surface_torque or surface_speed sample; analyze the log whole (--chunk off), which leaves "
                      "such runs unestimated.")


def _tally(totals: dict[str, int], est: Estimates, sub: Log, raw_torque: np.ndarray | None, a: int, b: int,
           first: bool) -> None:
    """Add the counts of samples ``a:b`` of a chunk's estimate (the overlaps not counted);
    ``raw_torque`` is the chunk's torque as read (before :func:`held_torque`)."""
    n_blind = int(np.count_nonzero(np.isnan(est["bit_speed"][a:b])))

    def inside(idx: np.ndarray) -> int:
        return int(np.count_nonzero((idx >= a) & (idx < b)))

    totals["samples_unestimated"] += n_blind
    if "surface_speed" in sub:
        totals["speed_missing_predicted"] += int(np.count_nonzero(~np.isfinite(sub["surface_speed"][a:b]))) - n_blind
    if raw_torque is not None:
        totals["torque_held"] += int(np.count_nonzero(~np.isfinite(raw_torque[a:b])))
    totals["restarts"] += inside(est.starts) - (1 if first and a == 0 else 0)
    totals["irregular_steps"] += inside(est.irregular)
    totals["covariance_propagated"] += inside(est.propagated)
    for key, n in table_counts(est.constrained[a:b], est["bit_speed"][a:b], est["bit_speed_std"][a:b]).items():
        totals[key] += n


def _spilled(spill: Path) -> Iterator[dict[str, np.ndarray]]:
    for path in sorted(spill.glob("*.npz")):
        with np.load(path) as data:
            yield {name: data[name] for name in data.files}


def _detect(spill: Path, edges: np.ndarray, gaps: list[tuple[float, float]], restart_gap: float,
            settings: DetectorSettings, steady_std: float, measured_bit: bool, step: float,
            natural: float | np.ndarray, roles: tuple[str, ...],
            band_scale: float = 1.0,
            window: float | None = None) -> tuple[list[dict[str, Any]], list[float], list[dict[str, Any]]]:
    """The windows between ``edges`` from the spilled detector inputs, a batch of whole
    windows at a time; each window's median depth (when spilled) and model-fit figures
    (drillscope.estimation.fit, of the measured ``roles``). The wind-up state is carried from
    batch to batch. Along the depth ``natural`` is each window's stage's natural period [s]
    and ``window`` [s] the shortest stage's window length (detect.classify_windows)."""
    windows: list[dict[str, Any]] = []
    depths: list[float] = []
    fits: list[dict[str, Any]] = []
    buffer = Buffer()
    i = 0  # first window not yet classified
    free = [False]  # the bit broke free before the batch

    def batch(j: int, last: bool) -> None:
        cols = buffer.columns()
        end = cols["time"].size if last else int(np.searchsorted(cols["time"], edges[j]))
        part = {name: v[:end] for name, v in cols.items()}
        settled, stopped = sample_masks(part["bit"], part["surface"], None if measured_bit else part["std"],
                                        steady_std, settings)
        windup, free[0] = windup_mask(part["bit"], part["surface"], stopped, free[0], settled)
        local = {} if window is None else {"window": window}  # a staged detection's (detect.classify_windows)
        mine = natural[i:j] if isinstance(natural, np.ndarray) else natural
        found = classify_windows(part["time"], part["bit"], part["surface"], part["torque"], settled, stopped,
                                 edges[i:j + 1], origin=0.0, gaps=gaps, restart_gap=restart_gap, settings=settings,
                                 windup=windup, step=step, natural=None if measured_bit else mine,
                                 bit_speed_std=None if measured_bit else part["std"], band_scale=band_scale,
                                 **local)
        windows.extend(found)
        z = np.stack([part[f"z{r}"] for r in range(len(roles))]) if roles else np.zeros((0, part["time"].size))
        fits.extend(window_fits(part["time"], z, roles, found, last))
        if "depth" in part:
            depths.extend(window_depths(part["time"], part["depth"], found))
        buffer.drop_before(edges[j] if not last else math.inf)

    for piece in _spilled(spill):
        buffer.append(piece)
        done = int(np.searchsorted(edges, buffer.last_time(), "right")) - 1  # edges reached
        j = min(done, edges.size - 2)  # the last window waits for the end
        if j > i:
            batch(j, last=False)
            i = j
    batch(edges.size - 1, last=True)
    return windows, depths, fits
