"""Long logs in bounded memory: read, estimate and detect in time chunks.

:func:`analyze_chunked` gives what :func:`drillscope.analysis.analyze` and
:func:`drillscope.analysis.write_outputs` give for the whole log, from a
:class:`~drillscope.chunks.ChunkedLog`, holding a few chunks at a time (docs/model.md, 14):

1. **Scan** (a pass over the file): sample count and span, the strided subsamples of the
   whole log (:mod:`drillscope.strided`: median step, sensor noise, spike limits, turning
   direction), each channel's finite range, the rotating segments.
2. **Estimate** (a second pass): the log is cut at every ``chunk_s`` seconds of the
   provisional-window grid. Each chunk is estimated by :func:`drillscope.estimation.estimate`
   with the whole log's settings over the chunk and an overlap of ``overlap`` seconds on
   each side: the filter, started at the wide prior one overlap before the chunk, has
   forgotten its start by the chunk's first sample, and the smoother, started at the filter
   one overlap after the chunk's end, has forgotten its end by the chunk's last one, so each
   chunk's estimates equal the whole log's to rounding (the overlap is 50 time constants of
   the steady filter, at least 60 s). Gaps and spikes are found on the way, the table is
   written chunk by chunk, and the detector's inputs are spilled to disk.
3. **Detect** (over the spilled inputs): the window length from the provisional windows'
   periods, then the windows in batches of whole windows.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from . import qc
from .analysis import DIRECTION_POINTS, depth_role, document, source_entry, window_depths
from .chunks import Chunk, ChunkedLog
from .detect import (DetectorSettings, check_lengths, classify_windows, natural_period, provisional_edges,
                     provisional_periods, sample_masks, summarise, window_edges, window_length)
from .discretize import discretize
from .errors import FormatError
from .estimation import COLUMNS, RESTART_GAP, Estimates, count_warnings, estimate, measured_roles, weights
from .kalman import steady_state
from .log import Log
from .params import PAPER_STRING, DrillString
from .scenario import Noise
from .sensornoise import MAX_POINTS, NOISE_PERIODS, noise_of_triples
from .statespace import state_model
from .strided import STEP_POINTS, Strided

__all__ = ["analyze_chunked", "Scan", "overlap_for", "MIN_OVERLAP", "OVERLAP_TIME_CONSTANTS"]

#: Overlap of the chunks, in time constants of the steady filter's slowest mode.
OVERLAP_TIME_CONSTANTS = 50.0
#: Shortest overlap [s] (the filter's covariance reaches its steady state from the wide
#: prior in about 30 s).
MIN_OVERLAP = 60.0


def _fixed_mmap_threshold(size: int = 128 << 10) -> None:
    """Have glibc map every allocation above ``size`` bytes on its own (``mallopt``).

    A chunked analysis allocates and frees arrays of the same sizes chunk after chunk; with
    glibc's adaptive threshold (which rises to the largest block freed) they come from the
    heap instead, which fragments: +1.5 MB of resident memory per chunk, measured. A no-op
    where the C library is not glibc."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt(-3, size)  # M_MMAP_THRESHOLD
    except (OSError, AttributeError):
        pass


class Scan:
    """What the first pass learns about a log given chunk by chunk (module notes)."""

    def __init__(self, log: ChunkedLog) -> None:
        self.roles = [r for r in log.channels if not r.startswith("truth_")]
        self.n = 0
        self.t_last = math.nan
        self.steps = Strided(STEP_POINTS)
        self.pairs = {r: Strided(STEP_POINTS) for r in self.roles}
        self.triples = {r: Strided(MAX_POINTS) for r in NOISE_PERIODS if r in log}
        self.direction = Strided(DIRECTION_POINTS)
        self.ranges = {r: [0, math.inf, -math.inf] for r in self.roles}
        self.rotating = qc.Rotating()
        self._tail: dict[str, np.ndarray] = {}

    def add(self, chunk: Chunk) -> None:
        """The next chunk."""
        t = chunk.time
        tail = self._tail.get("time", np.empty(0))
        ext = np.concatenate([tail[-1:], t])
        self.steps.add(ext.size - 1, lambda p: ext[p + 1] - ext[p])
        if "surface_speed" not in chunk.values and "surface_angle" in chunk.values:  # the direction from the angle
            angle = np.concatenate([self._tail.get("surface_angle", np.empty(0))[-1:], chunk.values["surface_angle"]])
            self.direction.add(angle.size - 1, lambda p: _wrapped(angle[p + 1] - angle[p]) / (ext[p + 1] - ext[p]))
        for role in self.roles:
            x = chunk.values[role]
            old = self._tail.get(role, np.empty(0))
            two, three = np.concatenate([old[-1:], x]), np.concatenate([old[-2:], x])
            self.pairs[role].add(two.size - 1, lambda p, a=two: np.column_stack([a[p], a[p + 1]]))
            if role in self.triples:
                self.triples[role].add(max(0, three.size - 2),
                                       lambda p, a=three: np.column_stack([a[p], a[p + 1], a[p + 2]]))
            n, lo, hi = qc.finite_range(x)
            r = self.ranges[role]
            r[0], r[1], r[2] = r[0] + n, min(r[1], lo), max(r[2], hi)
            self._tail[role] = three[-2:]
        if "surface_speed" in chunk.values:
            speed = chunk.values["surface_speed"]
            self.direction.add(speed.size, lambda p: speed[p])
            self.rotating.add(t, speed)
        self._tail["time"] = ext[-2:]
        self.n += t.size
        if t.size:
            self.t_last = float(t[-1])

    def median_step(self) -> float:
        return float(np.median(self.steps.values())) if self.n > 1 else math.nan

    def noise(self) -> Noise:
        """Sensor-noise levels (:func:`drillscope.sensornoise.sensor_noise` of the whole log)."""
        levels = []
        for role, period in NOISE_PERIODS.items():
            v = self.triples[role].values() if role in self.triples else np.empty((0, 3))
            levels.append(noise_of_triples(v[:, 0], v[:, 1], v[:, 2], period) if v.size else 0.0)
        return Noise(*levels)

    def dead(self) -> dict[str, str | None]:
        return {r: qc.dead_reason(int(n), lo, hi) for r, (n, lo, hi) in self.ranges.items()}

    def spike_limits(self) -> dict[str, float]:
        """Per live channel with ten finite samples or more, its spike limit (qc.spike_limit)."""
        out = {}
        for role, reason in self.dead().items():
            if reason is None and self.ranges[role][0] >= 10:
                v = self.pairs[role].values()
                out[role] = qc.spike_limit(v[:, 0], v[:, 1])
        return out

    def backwards(self) -> bool:
        """Whether the median surface speed is negative (analysis.turns_backwards; for a log
        with an angle and no speed, the median of its wrapped steps over their time)."""
        v = self.direction.values()
        with np.errstate(invalid="ignore"):
            return bool(v.size and np.isfinite(v).any() and np.nanmedian(v) < 0)


def _wrapped(d: np.ndarray) -> np.ndarray:
    """Angle steps [rad] wrapped into [−π, π)."""
    return np.mod(d + np.pi, 2 * np.pi) - np.pi


def overlap_for(string: DrillString, model: str, step: float, noise: Noise, channels: Any) -> float:
    """Chunk overlap [s]: :data:`OVERLAP_TIME_CONSTANTS` time constants of the slowest mode of
    the steady filter at the median step ``step`` for a log with ``channels`` (at least
    :data:`MIN_OVERLAP`; infinite when the filter does not settle)."""
    sm = state_model(string, model, angle="surface_angle" in channels)
    measured = measured_roles(sm, channels)
    q, q_rate, R, input_std = weights(string, model, measured, noise, step)
    disc = discretize(sm.A, sm.B, sm.noise_intensity(q, q_rate), np.array([step]), input_std)
    idx = np.array([sm.states.index(r) for r in measured])
    gain = steady_state(disc.Ad[0], disc.Qd[0], idx, R).K
    closed = (np.eye(sm.n) - gain @ np.eye(sm.n)[idx]) @ disc.Ad[0]
    rho = float(np.max(np.abs(np.linalg.eigvals(closed))))
    if not 0 < rho < 1:
        return math.inf
    return max(MIN_OVERLAP, OVERLAP_TIME_CONSTANTS * -step / math.log(rho))


class _Buffer:
    """Consecutive samples kept in memory: appended at the end, dropped from the front."""

    def __init__(self) -> None:
        self.parts: list[dict[str, np.ndarray]] = []
        self.merged: dict[str, np.ndarray] | None = None

    def append(self, columns: dict[str, np.ndarray]) -> None:
        self.parts.append(columns)
        self.merged = None

    def columns(self) -> dict[str, np.ndarray]:
        if self.merged is None:
            if not self.parts:
                return {}
            self.merged = {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}
            self.parts = [self.merged]
        return self.merged

    def last_time(self) -> float:
        return float(self.parts[-1]["time"][-1]) if self.parts and self.parts[-1]["time"].size else -math.inf

    def drop_before(self, t: float) -> None:
        cols = self.columns()
        if cols:
            k = int(np.searchsorted(cols["time"], t))
            self.merged = {name: v[k:] for name, v in cols.items()}
            self.parts = [self.merged]


def _chunk_bounds(t_last: float, chunk_s: float) -> tuple[np.ndarray, int]:
    """Chunk boundaries [s] on the provisional-window grid, every ``chunk_s`` seconds (a
    whole number of provisional windows), and that number."""
    prov = provisional_edges(0.0, t_last)
    per = max(1, int(round(chunk_s / (prov[1] - prov[0] if prov.size > 2 else chunk_s))))
    return np.append(prov[:-1:per], prov[-1]), per


def _schema():  # type: ignore[no-untyped-def]
    import pyarrow as pa

    return pa.schema([(name, pa.float64()) for name in COLUMNS], metadata={"units": json.dumps(COLUMNS, ensure_ascii=False)})


def _table_writer(path: Path, fmt: str):  # type: ignore[no-untyped-def]
    """A writer of the estimates table a chunk at a time (lz4 parquet as the whole-log
    writer, or CSV)."""
    if fmt == "parquet":
        import pyarrow.parquet as pq

        return pq.ParquetWriter(path, _schema(), compression="lz4", use_dictionary=False)
    import pyarrow.csv as pacsv

    return pacsv.CSVWriter(path, _schema())


def analyze_chunked(log: ChunkedLog, folder: Path, *, chunk_s: float, string: DrillString | None = None,
                    model: str = "chain", smoother: bool = True, noise: Noise | None = None,
                    detector: DetectorSettings | None = None, use_downhole: bool = True,
                    string_source: str = "paper", table_format: str = "parquet",
                    recording: Any = None) -> dict[str, Any]:
    """Analyze a log chunk by chunk into ``folder`` (``summary.json`` and the estimates
    table); return the summary. See the module notes.

    Parameters
    ----------
    log : ChunkedLog
        The log, read in pieces (drillscope.chunks).
    folder : Path
        An empty folder to write into (the caller makes it appear atomically).
    chunk_s : float
        Chunk length [s], rounded to whole 120 s provisional windows.
    string, model, smoother, noise, detector, use_downhole, string_source
        As :func:`drillscope.analysis.analyze`.
    table_format : str
        ``parquet`` or ``csv``.
    recording : rerun.RecordingStream, optional
        Where to stream the log and its estimates chunk by chunk, then the results
        (drillscope.viewer; ``None``: nowhere).
    """
    from .viewer import log_estimates, log_results

    string = string or PAPER_STRING
    settings = detector or DetectorSettings()
    where = log.source or "the log"
    _fixed_mmap_threshold()
    scan = Scan(log)
    for chunk in log:
        scan.add(chunk)
    if scan.n < 2:
        raise FormatError(f"{where}: {scan.n} sample; the estimator needs at least two.")
    if "surface_torque" not in log or ("surface_speed" not in log and "surface_angle" not in log):
        raise FormatError(f"{where}: the estimator needs surface_torque and surface_speed (or surface_angle); map "
                          "them with --map ROLE=COLUMN:UNIT.")
    reader_warnings, history = list(log.warnings), list(log.history)
    step = scan.median_step()
    restart_gap = max(RESTART_GAP, 5.0 * step)
    given = noise or Noise()
    measured = scan.noise()
    levels = Noise(*(g if g > 0 else m for g, m in zip(_fields(given), _fields(measured))))
    overlap = max(overlap_for(string, model, step, levels, log.channels), 2.0 * restart_gap)
    if not math.isfinite(overlap):
        raise FormatError(f"{where}: the estimator does not settle for this string and log; analyze it whole "
                          "(--chunk off).")
    backwards = scan.backwards()
    spike_limits = scan.spike_limits()
    gap_limit = qc.GAP_FACTOR * step
    bounds, per = _chunk_bounds(scan.t_last, chunk_s)
    prov = provisional_edges(0.0, scan.t_last)
    measured_bit = use_downhole and "downhole_speed" in log
    depth = depth_role(log)
    spill = folder / ".spill"
    spill.mkdir()
    table = folder / f"estimates.{table_format}"
    writer = _table_writer(table, table_format)

    gaps: list[tuple[float, float]] = []
    spikes = dict.fromkeys(spike_limits, 0)
    blind: list[tuple[float, float]] = []
    totals = dict.fromkeys(("speed_missing_predicted", "torque_held", "restarts", "irregular_steps",
                            "covariance_propagated", "samples_unestimated"), 0)
    periods: list[float | None] = []
    settings_seen: list[Any] = []  # the estimator settings (the same for every chunk)
    buffer = _Buffer()
    tail: dict[str, np.ndarray] = {}
    held = [math.nan]  # the last finite torque before the current chunk's data
    measured_roles_ = [r for r in ("surface_speed", "surface_angle") if r in log]
    need = int(math.ceil(overlap / step))  # samples of every measured channel in a left overlap
    k = 0

    def _ready(buffer: _Buffer, edge: float) -> bool:
        """Whether the buffer holds all that the chunk ending at ``edge`` needs after it."""
        if buffer.last_time() < edge + overlap:
            return False
        cols = buffer.columns()
        t = cols["time"]
        return _right_end(t, _complete(cols, measured_roles_), edge, overlap, need, restart_gap, False) < t.size

    def run(k: int, last: bool) -> None:
        cols = buffer.columns()
        t = cols.get("time", np.empty(0))
        complete = _complete(cols, measured_roles_)
        lo = int(np.searchsorted(t, _left_start(t, complete, bounds[k], overlap, need, restart_gap)))
        hi = t.size if last else _right_end(t, complete, bounds[k + 1], overlap, need, restart_gap, True)
        a = int(np.searchsorted(t, bounds[k])) - lo
        b = (t.size if last else int(np.searchsorted(t, bounds[k + 1]))) - lo
        sub = Log(time=t[lo:hi], channels={role: replace(log.channels[role], values=v[lo:hi])
                                           for role, v in cols.items() if role != "time"}, source=where)
        raw_torque = sub["surface_torque"] if "surface_torque" in sub else None
        sub = _held(sub, held[0])
        following = math.inf if last else _left_start(t, complete, bounds[k + 1], overlap, need, restart_gap)
        cut = int(np.searchsorted(t, following))  # what the next chunk does not need
        if raw_torque is not None and (finite := np.flatnonzero(np.isfinite(cols["surface_torque"][:cut]))).size:
            held[0] = float(cols["surface_torque"][finite[-1]])
        buffer.drop_before(following)
        if b <= a:  # the chunk lies in a gap
            return
        est = _estimate_span(_padded(sub, restart_gap), string, model, smoother, levels, restart_gap, step, a, b)
        settings_seen[:] = settings_seen or [est.settings]
        _tally(totals, est, sub, raw_torque, a, b, first=k == 0)
        blind.extend(span for span in est.blind if span[0] < sub.time[-1])  # not the padding's
        interior = {name: v[a:b] for name, v in est.columns.items()}
        writer.write_table(_arrow(interior))
        piece = Log(time=interior["time_s"], channels={role: replace(ch, values=ch.values[a:b])
                                                         for role, ch in sub.channels.items()})
        log_estimates(recording, piece, interior, gaps, more=True)
        sign = -1.0 if backwards else 1.0
        bit = sub["downhole_speed"][a:b] if measured_bit else interior["bit_speed"]
        det = {"time": interior["time_s"], "bit": sign * bit, "surface": sign * interior["surface_speed"],
               "torque": sign * interior["surface_torque"],
               "std": np.full(b - a, np.nan) if measured_bit else interior["bit_speed_std"]}
        if depth is not None:
            det["depth"] = sub[depth][a:b]
        np.savez(spill / f"{k:06d}.npz", **det)
        if settings.window_s is None and settings_seen:
            settled, stopped = sample_masks(det["bit"], det["surface"], None if measured_bit else det["std"],
                                            settings_seen[0].steady_bit_speed_std, settings)
            edges = prov[k * per: min((k + 1) * per, prov.size - 1) + 1]
            periods.extend(provisional_periods(det["time"], det["bit"], settled & ~stopped, edges, settings))

    try:
        for chunk in log:
            _gaps_and_spikes(chunk, tail, gap_limit, spike_limits, gaps, spikes)
            buffer.append({"time": chunk.time, **chunk.values})
            while k < bounds.size - 2 and _ready(buffer, bounds[k + 1]):
                run(k, last=False)
                k += 1
        while k < bounds.size - 1:
            run(k, last=k == bounds.size - 2)
            k += 1
    finally:
        writer.close()
    blind = _merge(blind)
    if not settings_seen:
        raise FormatError(f"{where}: no two samples lie within {overlap:.4g} s of each other; there is nothing to "
                          "estimate.")
    est_settings = replace(settings_seen[0], noise={
        "speed": levels.speed, "torque": levels.torque, "angle": levels.angle,
        "measured_on_log": [r for r, g in zip(("speed", "torque", "angle"), _fields(given)) if g <= 0]})
    natural = natural_period(string)
    window, _ = window_length(periods, settings, natural)
    check_lengths(window, settings, step)
    all_gaps = sorted([*gaps, *blind])
    windows, depths = _detect(spill, window_edges(0.0, scan.t_last, window), all_gaps, restart_gap, settings,
                              est_settings.steady_bit_speed_std, measured_bit)
    shutil.rmtree(spill)
    detection = summarise(windows, window, natural, settings, scan.t_last)
    warnings = reader_warnings + qc.channel_warnings(scan.dead(), spikes, gaps)
    length = per * (prov[1] - prov[0]) if bounds.size > 2 else scan.t_last
    history.append(f"analysed in {bounds.size - 1} chunk{'s' if bounds.size > 2 else ''} of up to {length:g} s with "
                   f"{overlap:.4g} s of overlap (drillscope.longlog)")
    doc = document(
        source=source_entry(log), samples=scan.n, duration=scan.t_last, warnings=warnings
        + count_warnings(totals, len(blind), restart_gap), history=history, gaps=gaps,
        rotating=scan.rotating.close() if "surface_speed" in log else [], settings=est_settings, counts=totals,
        string_source=string_source, detection=detection,
        bit_speed_source="downhole_speed" if measured_bit else "estimate",
        depth=None if depth is None else (depth, depths))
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


def _complete(cols: dict[str, np.ndarray], roles: list[str]) -> np.ndarray:
    """Samples where every measured channel (``roles``) is present."""
    ok = np.ones(cols["time"].size, bool) if "time" in cols else np.ones(0, bool)
    for role in roles:
        ok &= np.isfinite(cols[role])
    return ok


def _left_start(t: np.ndarray, complete: np.ndarray, edge: float, overlap: float, need: int,
                restart_gap: float) -> float:
    """Where the estimate of the chunk that starts at ``edge`` [s] starts: ``overlap``
    before it, or earlier, so that ``need`` samples with every measured channel precede
    the chunk (a channel missing for longer than the overlap leaves a state, the angle,
    that only its own samples fix), but not before the filter's last restart (a step
    longer than ``restart_gap``), where the whole log's filter starts afresh too."""
    j = int(np.searchsorted(t, edge))
    start = int(np.searchsorted(t, edge - overlap))
    have = np.flatnonzero(complete[:j])
    if have.size and have.size >= need:
        start = min(start, int(have[-need]))
    elif j:
        start = 0
    steps = np.flatnonzero(np.diff(t[start:j]) > restart_gap)
    if steps.size:
        start = max(start, start + int(steps[-1]) + 1)
    return float(t[start]) if start < t.size else edge


def _right_end(t: np.ndarray, complete: np.ndarray, edge: float, overlap: float, need: int, restart_gap: float,
               ended: bool) -> int:
    """Where the estimate of the chunk that ends at ``edge`` [s] ends (an index of ``t``,
    exclusive): ``overlap`` after it, or later, so that ``need`` samples with every
    measured channel follow the chunk (the smoother learns about a channel's missing
    stretch from its return), but not after the filter's next restart. ``t.size`` when
    ``t`` does not reach so far (and the log goes on, unless ``ended``)."""
    j = int(np.searchsorted(t, edge))
    end = int(np.searchsorted(t, edge + overlap))
    have = np.flatnonzero(complete[j:])
    if have.size >= need:
        end = max(end, j + int(have[need - 1]) + 1)
    elif not ended:
        end = t.size
    steps = np.flatnonzero(np.diff(t[max(j - 1, 0):end]) > restart_gap)
    if steps.size:
        end = min(end, max(j - 1, 0) + int(steps[0]) + 1)
    return min(end, t.size)


def _held(sub: Log, held: float) -> Log:
    """``sub`` with its leading missing torque samples set to ``held``, the last finite
    torque before it (the whole log holds the previous sample; a chunk alone would take the
    next one)."""
    if "surface_torque" not in sub or not math.isfinite(held):
        return sub
    torque = sub["surface_torque"]
    finite = np.flatnonzero(np.isfinite(torque))
    first = int(finite[0]) if finite.size else torque.size
    if not first:
        return sub
    torque = torque.copy()
    torque[:first] = held
    return replace(sub, channels={**sub.channels, "surface_torque": replace(sub.channels["surface_torque"],
                                                                            values=torque)})


def _padded(sub: Log, restart_gap: float) -> Log:
    """A lone sample (between gaps longer than the overlap) with an empty sample after it
    beyond the restart gap, so that the estimator restarts on it as the whole log's does;
    any other chunk as it is."""
    if sub.time.size != 1:
        return sub
    return replace(sub, time=np.append(sub.time, sub.time[0] + 3.0 * restart_gap),
                   channels={role: replace(ch, values=np.append(ch.values, np.nan)) for role, ch in sub.channels.items()})


def _tally(totals: dict[str, int], est: Estimates, sub: Log, raw_torque: np.ndarray | None, a: int, b: int,
           first: bool) -> None:
    """Add the counts of samples ``a:b`` of a chunk's estimate (the overlaps not counted);
    ``raw_torque`` is the chunk's torque as read (before :func:`_held`)."""
    n_blind = int(np.count_nonzero(np.isnan(est["bit_speed"][a:b])))
    inside = (lambda idx: int(np.count_nonzero((idx >= a) & (idx < b))))
    totals["samples_unestimated"] += n_blind
    if "surface_speed" in sub:
        totals["speed_missing_predicted"] += int(np.count_nonzero(~np.isfinite(sub["surface_speed"][a:b]))) - n_blind
    if raw_torque is not None:
        totals["torque_held"] += int(np.count_nonzero(~np.isfinite(raw_torque[a:b])))
    totals["restarts"] += inside(est.starts) - (1 if first and a == 0 else 0)
    totals["irregular_steps"] += inside(est.irregular)
    totals["covariance_propagated"] += inside(est.propagated)


def _arrow(columns: dict[str, np.ndarray]):  # type: ignore[no-untyped-def]
    import pyarrow as pa

    return pa.table({name: columns[name] for name in COLUMNS}, schema=_schema())


def _gaps_and_spikes(chunk: Chunk, tail: dict[str, np.ndarray], gap_limit: float, limits: dict[str, float],
                     gaps: list[tuple[float, float]], spikes: dict[str, int]) -> None:
    """Add the chunk's gaps (steps longer than ``gap_limit``, the one into the chunk
    included) and spikes (qc.count_outliers, centred on the samples whose both neighbours
    have arrived)."""
    t = np.concatenate([tail.get("time", np.empty(0))[-1:], chunk.time])
    gaps.extend((float(t[i]), float(t[i + 1])) for i in qc._long_steps(t, gap_limit))
    for role, limit in limits.items():
        x = np.concatenate([tail.get(role, np.empty(0))[-2:], chunk.values[role]])
        spikes[role] += qc.count_outliers(x, limit)
        tail[role] = x[-2:]
    tail["time"] = t[-1:]


def _merge(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Spans sorted, the same run seen by two chunks once: equal spans, and a span cut by
    a chunk's end with the whole one, are joined (two runs that only share the measured
    sample between them are not)."""
    out: list[tuple[float, float]] = []
    for a, b in sorted(set(spans)):
        if out and a < out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _spilled(spill: Path) -> Iterator[dict[str, np.ndarray]]:
    for path in sorted(spill.glob("*.npz")):
        with np.load(path) as data:
            yield {name: data[name] for name in data.files}


def _detect(spill: Path, edges: np.ndarray, gaps: list[tuple[float, float]], restart_gap: float,
            settings: DetectorSettings, steady_std: float, measured_bit: bool) -> tuple[list[dict[str, Any]], list[float]]:
    """The windows between ``edges`` from the spilled detector inputs, a batch of whole
    windows at a time; and each window's median depth (when spilled)."""
    windows: list[dict[str, Any]] = []
    depths: list[float] = []
    buffer = _Buffer()
    i = 0  # first window not yet classified

    def batch(j: int, last: bool) -> None:
        cols = buffer.columns()
        end = cols["time"].size if last else int(np.searchsorted(cols["time"], edges[j]))
        part = {name: v[:end] for name, v in cols.items()}
        settled, stopped = sample_masks(part["bit"], part["surface"], None if measured_bit else part["std"],
                                        steady_std, settings)
        found = classify_windows(part["time"], part["bit"], part["surface"], part["torque"], settled, stopped,
                                 edges[i:j + 1], origin=0.0, gaps=gaps, restart_gap=restart_gap, settings=settings)
        windows.extend(found)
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
    return windows, depths
