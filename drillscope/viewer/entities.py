"""What an analysis and a simulation send to a recording (:func:`log_analysis`,
:func:`log_simulation`; the entities are listed in :mod:`drillscope.viewer.paths`).

Series of one entity share its rows, which keeps a day at 100 Hz (8.64 million samples)
under ten seconds to an ``.rrd``: a row costs its time and row id (24 bytes) plus 8 bytes
per series. Values are float64, rerun's scalar type. A missing sample (NaN) of a
single-series entity is an empty row, which rerun draws as a break in the line; so is an
empty row put in the middle of every gap of the log (:attr:`drillscope.io.log.Log.gaps`).
Scalars are sent in chunks of :data:`CHUNK_ROWS` rows with ``rr.send_columns``; styling
(``rr.SeriesLines`` names, colours, widths, min-max aggregation when zoomed out) is
logged once, static. Each entity is sent once per recording: logging an analysis of a
simulated log and the simulation itself shares the surface and truth channels.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..io.log import TRUTH_PREFIX
from ..report import COLOURS
from ..report.wells import STATE_COLOURS
from .blueprint import _blueprint, plot_range
from .paths import (
    ANGLE_SURFACE,
    COLLAR_CENTRE,
    COLLAR_PATH,
    COLLAR_WALL,
    EVENTS,
    GAPS,
    RIG_DEPTH,
    RIG_STATE,
    SEVERITY_CLASS,
    SEVERITY_SSI,
    SEVERITY_THRESHOLDS,
    SPEED_BIT,
    SPEED_DOWNHOLE,
    SPEED_SURFACE,
    TIMELINE,
    TORQUE_FRICTION,
    TORQUE_SURFACE,
    truth_path,
)
from .sinks import _flush, _Stream, _stream

if TYPE_CHECKING:
    import rerun as rr

    from ..estimation.estimator import Estimates
    from ..io.log import Log
    from ..sim.simulate import Simulation


class AnalysisLike(Protocol):
    """What :func:`log_analysis` and :func:`log_rig_states` read of an analysis (a
    ``drillscope.pipeline.analysis.Analysis``): the log, its estimates and its rig states
    (``drillscope.detect.rigstate.RigStates`` or None)."""

    log: "Log"
    estimates: "Estimates"
    rig: Any


#: Rows per chunk of ``rr.send_columns`` (2^16 to 2^18 were fastest in trials on a day at
#: 100 Hz; 2^20 rows or whole columns took twice as long).
CHUNK_ROWS = 1 << 17
#: Chunks sent between flushes (backpressure from the file or the network).
_FLUSH_EVERY = 8
#: Points of the static collar path at most (the temporal centre keeps every sample).
_PATH_POINTS = 200_000

# colours 0xRRGGBBAA
_GREY, _BLUE, _PALE_BLUE, _ORANGE = 0x8C8C8CFF, 0x1F5FBFFF, 0x7FA7E6B4, 0xF28C28FF
_RED, _PALE_RED, _TRUTH, _CYAN = 0xC0392BFF, 0xE6948CB4, 0x4CD964FF, 0x33BBCCFF  # truth: bright on rerun's dark theme
#: Window labels (drillscope.detect.windows.LABELS) and their colours.
LABEL_COLORS = {label: int(colour.lstrip("#"), 16) << 8 | 0xFF for label, colour in COLOURS.items()}


def _rgba(colors: Sequence[int]) -> np.ndarray:
    """0xRRGGBBAA integers as rerun takes them unambiguously."""
    return np.asarray(colors, dtype=np.uint32)


# --------------------------------------------------------------------------- rows

def series_rows(t_ns: np.ndarray, columns: Sequence[np.ndarray], gap_ns: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Rows of a scalar entity with ``len(columns)`` series.

    Parameters
    ----------
    t_ns : ndarray of int64
        Sample times [ns], increasing.
    columns : sequence of ndarray
        One array per series, each as long as ``t_ns``.
    gap_ns : ndarray of int64, optional
        Times [ns] where an empty row (a break in the lines) goes in.

    Returns
    -------
    times : ndarray of int64
        Row times [ns] (``t_ns`` itself when nothing goes in).
    lengths : ndarray of int32 or None
        Values per row; ``None`` when every row holds one value per series. A row is
        empty at a gap, and where a single series is NaN or every series is NaN.
    values : ndarray of float64
        The rows' values, row by row.
    """
    k = len(columns)
    if k == 1:
        block = np.asarray(columns[0], dtype=np.float64)
        keep = np.isfinite(block)
    else:
        block = np.empty((t_ns.size, k))
        for j, column in enumerate(columns):
            block[:, j] = column
        keep = np.isfinite(block).any(axis=1)
    lengths = None
    values = block.reshape(-1)
    if not keep.all():
        lengths = np.where(keep, k, 0).astype(np.int32)
        values = block[keep].reshape(-1)
    times = t_ns
    if gap_ns is not None and gap_ns.size:
        at = np.searchsorted(t_ns, gap_ns)
        times = np.insert(t_ns, at, gap_ns)
        lengths = np.insert(lengths if lengths is not None else np.full(t_ns.size, k, np.int32), at, 0)
    return times, lengths, values


def _nanos(t: np.ndarray) -> np.ndarray:
    """Seconds -> whole nanoseconds, as rerun rounds them."""
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _gap_nanos(gaps: Sequence[tuple[float, float]]) -> np.ndarray:
    """The middle of each gap [ns]."""
    return _nanos(np.array([0.5 * (a + b) for a, b in gaps], dtype=np.float64))


Column = Callable[[int, int], np.ndarray]


@dataclass(frozen=True)
class _Series:
    """A scalar entity: its series (as slices of arrays, computed chunk by chunk) and style."""

    path: str
    columns: tuple[Column, ...]
    names: tuple[str, ...]
    colors: tuple[int, ...]
    widths: tuple[float, ...]


def _col(x: np.ndarray) -> Column:
    return lambda a, b: x[a:b]


def _band(mean: np.ndarray, std: np.ndarray, sigmas: float) -> Column:
    return lambda a, b: mean[a:b] + sigmas * std[a:b]


def _send_series(rec: "rr.RecordingStream", stream: _Stream, t: np.ndarray, gaps: Sequence[tuple[float, float]],
                 entities: Sequence[_Series], more: bool = False) -> None:
    """Send entities of one time axis chunk by chunk (all entities of a chunk, then the
    next chunk, so that a live viewer fills every plot from the start); style each once.
    An entity already sent is skipped, unless ``more`` (the next piece of a log sent in
    pieces)."""
    import rerun as rr

    entities = [e for e in entities if more or e.path not in stream.sent]
    if not entities:
        return
    for e in entities:
        if e.path not in stream.styled:
            rec.log(e.path, rr.SeriesLines(names=list(e.names), colors=_rgba(e.colors), widths=list(e.widths),
                                           aggregation_policy="MinMax"), static=True)
            stream.styled.add(e.path)
    t_ns = _nanos(t)
    gap_ns = _gap_nanos(gaps)
    gap_at = np.searchsorted(t_ns, gap_ns)  # each break goes in before this sample
    for a in range(0, t_ns.size, CHUNK_ROWS):
        b = min(t_ns.size, a + CHUNK_ROWS)
        inside = gap_ns[(gap_at >= a) & (gap_at < b)]
        for e in entities:
            times, lengths, values = series_rows(t_ns[a:b], [c(a, b) for c in e.columns], inside)
            scalars = rr.Scalars.columns(scalars=values)
            if lengths is not None:
                scalars = scalars.partition(lengths)
            elif len(e.columns) > 1:
                scalars = scalars.partition(np.full(times.size, len(e.columns), np.int32))
            rec.send_columns(e.path, indexes=[rr.TimeColumn(TIMELINE, duration=times.view("timedelta64[ns]"))],
                             columns=scalars)
        stream.chunks += 1
        if stream.chunks % _FLUSH_EVERY == 0:
            _flush(rec, stream)  # bounds what waits in memory: 0.17 GB instead of 0.64 GB for a day
    stream.sent.update(e.path for e in entities)


def _measured(log: "Log", speed: np.ndarray | None = None) -> list[_Series]:
    """The log's surface (and downhole) channels."""
    out = []
    if speed is not None or "surface_speed" in log:
        name = "surface speed" if "surface_speed" in log else "surface speed (from the angle)"
        out.append(_Series(SPEED_SURFACE, (_col(speed if speed is not None else log["surface_speed"]),),
                           (name,), (_GREY,), (1.0,)))
    if "downhole_speed" in log:
        out.append(_Series(SPEED_DOWNHOLE, (_col(log["downhole_speed"]),), ("downhole speed (measured)",),
                           (_CYAN,), (1.0,)))
    if "surface_torque" in log:
        out.append(_Series(TORQUE_SURFACE, (_col(log["surface_torque"]),), ("surface torque",), (_GREY,), (1.0,)))
    if "surface_angle" in log:
        out.append(_Series(ANGLE_SURFACE, (_col(log["surface_angle"]),), ("surface angle",), (_GREY,), (1.0,)))
    return out


def _truth(log: "Log") -> list[_Series]:
    return [_Series(truth_path(role), (_col(log[role]),), (f"{role[len(TRUTH_PREFIX):].replace('_', ' ')} (truth)",),
                    (_TRUTH,), (1.0,))
            for role in log.truth_roles]


# --------------------------------------------------------------------------- analysis

def log_analysis(rec: "rr.RecordingStream | None", analysis: AnalysisLike, doc: dict[str, Any]) -> None:
    """Send an analysis: surface channels, estimates with ±2σ bands, the causal filter's
    bit speed, ground truth (simulated logs), window severities, events and gaps, the
    summary's headline figures, and the default blueprint.

    Parameters
    ----------
    rec : rerun.RecordingStream or None
        From :func:`open_stream` (``None`` does nothing).
    analysis : AnalysisLike
        A ``drillscope.pipeline.analysis.Analysis``.
    doc : dict
        ``drillscope.pipeline.analysis.summary(analysis)``.
    """
    if rec is None:
        return
    log, est = analysis.log, analysis.estimates
    log_estimates(rec, log, est.columns, log.gaps)
    log_rig_states(rec, analysis)
    log_results(rec, doc, float(est["time_s"][0]), float(est["time_s"][-1]), log.start_time, log.source)


def log_rig_states(rec: "rr.RecordingStream | None", analysis: AnalysisLike) -> None:
    """Send the rig state of every sample (a state timeline, a change where it changes) and
    the bit and hole depth, when the analysis has them (drillscope.detect.rigstate)."""
    rig = analysis.rig
    if rec is None or rig is None or not rig.available:
        return
    import rerun as rr

    from ..detect.rigstate import STATES

    stream = _stream(rec)
    t = analysis.log.time
    if RIG_STATE not in stream.sent and t.size:
        names = list(STATES)
        colours = [int(STATE_COLOURS[n].lstrip("#"), 16) << 8 | 0xFF for n in names]
        rec.log(RIG_STATE, rr.StateConfiguration(values=names, colors=_rgba(colours)), static=True)
        at = np.flatnonzero(np.diff(rig.codes, prepend=np.int16(-1)))  # where the state changes
        starts = _nanos(np.append(t[at], t[-1]))
        rec.send_columns(RIG_STATE, indexes=[rr.TimeColumn(TIMELINE, duration=starts.view("timedelta64[ns]"))],
                         columns=rr.StateChange.columns(state=[*(names[c] for c in rig.codes[at]), ""]))
        stream.sent.add(RIG_STATE)
    if rig.depths is not None:
        depths = _Series(RIG_DEPTH, (_col(rig.depths.bit_depth), _col(rig.depths.hole_depth)),
                         ("bit depth", "hole depth"), (_BLUE, _GREY), (1.5, 1.0))
        _send_series(rec, stream, t, analysis.log.gaps, [depths])


def log_estimates(rec: "rr.RecordingStream | None", log: "Log", est: dict[str, np.ndarray],
                  gaps: Sequence[tuple[float, float]], more: bool = False) -> None:
    """Send a log's channels and its estimates (columns of drillscope.estimation.estimator.COLUMNS, the
    same samples), breaking the lines at ``gaps`` [s]; with ``more``, the next piece of a
    log sent in pieces (drillscope.pipeline.longlog)."""
    if rec is None:
        return
    stream = _stream(rec)
    bit, bit_std = est["bit_speed"], est["bit_speed_std"]
    fr, fr_std = est["friction_torque"], est["friction_torque_std"]
    entities = [
        *_measured(log, est["surface_speed"]),
        _Series(SPEED_BIT, (_col(bit), _band(bit, bit_std, -2.0), _band(bit, bit_std, 2.0),
                            _col(est["bit_speed_filtered"])),
                ("bit speed (estimate)", "bit speed −2σ", "bit speed +2σ", "bit speed (causal filter)"),
                (_BLUE, _PALE_BLUE, _PALE_BLUE, _ORANGE), (1.5, 0.75, 0.75, 1.0)),
        _Series(TORQUE_FRICTION, (_col(fr), _band(fr, fr_std, -2.0), _band(fr, fr_std, 2.0)),
                ("bit-rock torque (estimate)", "bit-rock torque −2σ", "bit-rock torque +2σ"),
                (_RED, _PALE_RED, _PALE_RED), (1.5, 0.75, 0.75)),
        *_truth(log),
    ]
    _send_series(rec, stream, est["time_s"], gaps, entities, more)
    for plot, arrays in (("speed", (est["surface_speed"], bit)), ("torque", (est["surface_torque"], fr))):
        span = plot_range(arrays)
        if span is not None:
            stream.ranges.setdefault(plot, span)


def log_results(rec: "rr.RecordingStream | None", doc: dict[str, Any], t0: float, t1: float,
                start: datetime | None, source: str) -> None:
    """Send what the summary ``doc`` says (window severities, events, gaps, headline
    figures) for a log from ``t0`` to ``t1`` [s] that started at ``start``, then the default
    blueprint."""
    if rec is None:
        return
    import rerun as rr

    stream = _stream(rec)
    _log_severity(rec, stream, doc, t0, t1)
    _log_events(rec, stream, doc)
    _send_start_time(rec, start)
    overall = doc.get("overall") or {}
    rec.send_property("drillscope", rr.AnyValues(
        source=doc.get("source", {}).get("path") or source, samples=doc.get("samples"),
        duration_s=doc.get("duration_s"), severity=overall.get("severity"), worst=overall.get("worst"),
        ssi=overall.get("ssi"), period_s=doc.get("period_s"), natural_period_s=doc.get("natural_period_s"),
        drillscope_version=doc.get("drillscope_version")))
    rec.send_blueprint(_blueprint(stream), make_active=True, make_default=True)


def _log_severity(rec: "rr.RecordingStream", stream: _Stream, doc: dict[str, Any], t0: float, t1: float) -> None:
    import rerun as rr

    windows = doc.get("windows") or []
    if not windows or SEVERITY_CLASS in stream.sent:
        return
    labels = [w["severity"] for w in windows]
    known = list(LABEL_COLORS)
    rec.log(SEVERITY_CLASS, rr.StateConfiguration(values=known, colors=_rgba([LABEL_COLORS[k] for k in known])),
            static=True)
    # each window's label from its start; the timeline ends (a reset) at the last window's end
    starts = _nanos([w["t_start"] for w in windows] + [windows[-1]["t_end"]])
    rec.send_columns(SEVERITY_CLASS, indexes=[rr.TimeColumn(TIMELINE, duration=starts.view("timedelta64[ns]"))],
                     columns=rr.StateChange.columns(state=[*labels, ""]))
    # the swing index as a step line, one colour per class; unclassified windows are breaks
    ssi = [w.get("ssi") for w in windows]
    ssi.append(ssi[-1])  # holds the last window's value to its end
    colors = [LABEL_COLORS.get(s, _GREY) for s in labels] + [LABEL_COLORS.get(labels[-1], _GREY)]
    lengths = np.array([0 if v is None else 1 for v in ssi], dtype=np.int32)
    if lengths.any():
        rec.log(SEVERITY_SSI, rr.SeriesLines(names=["SSI"], widths=[2.0], interpolation_mode="StepAfter"),
                static=True)
        values = np.array([v for v in ssi if v is not None], dtype=np.float64)
        rec.send_columns(SEVERITY_SSI, indexes=[rr.TimeColumn(TIMELINE, duration=starts.view("timedelta64[ns]"))],
                         columns=[*rr.Scalars.columns(scalars=values).partition(lengths),
                                  *rr.SeriesLines.columns(colors=_rgba(colors))])
        stream.sent.add(SEVERITY_SSI)
    thresholds = (doc.get("detector") or {}).get("thresholds") or {}
    if thresholds:
        names = list(thresholds)
        rec.log(SEVERITY_THRESHOLDS, rr.SeriesLines(names=[f"{n} ≥ {thresholds[n]:g}" for n in names],
                                                    colors=_rgba([LABEL_COLORS.get(n, _GREY) for n in names]),
                                                    widths=[0.5] * len(names)), static=True)
        ends = _nanos([t0, t1])
        rec.send_columns(SEVERITY_THRESHOLDS, indexes=[rr.TimeColumn(TIMELINE, duration=ends.view("timedelta64[ns]"))],
                         columns=rr.Scalars.columns(scalars=np.tile([float(thresholds[n]) for n in names], 2)
                                                    ).partition([len(names)] * 2))
        stream.sent.add(SEVERITY_THRESHOLDS)
    stream.sent.add(SEVERITY_CLASS)


def _fmt(value: float | None, unit: str) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.2f} {unit}"


def _log_events(rec: "rr.RecordingStream", stream: _Stream, doc: dict[str, Any]) -> None:
    import rerun as rr

    events = doc.get("events") or []
    if events and EVENTS not in stream.sent:
        text = [f"stick-slip {e['t_start']:.1f}–{e['t_end']:.1f} s: worst {e['worst']}, period "
                f"{_fmt(e.get('period_s'), 's')}, {e['windows']} windows" for e in events]
        rec.send_columns(EVENTS, indexes=[rr.TimeColumn(TIMELINE, duration=_nanos([e["t_start"] for e in events])
                                                        .view("timedelta64[ns]"))],
                         columns=rr.TextLog.columns(text=text,
                                                    level=["ERROR" if e["worst"] == "critical" else "WARN"
                                                           for e in events],
                                                    color=_rgba([LABEL_COLORS.get(e["worst"], _GREY) for e in events])))
        stream.sent.add(EVENTS)
    gaps = doc.get("gaps") or []
    if gaps and GAPS not in stream.sent:
        rec.send_columns(GAPS, indexes=[rr.TimeColumn(TIMELINE, duration=_nanos([g[0] for g in gaps])
                                                      .view("timedelta64[ns]"))],
                         columns=rr.TextLog.columns(text=[f"gap: no samples from {a:.2f} to {b:.2f} s ({b - a:.2f} s)"
                                                          for a, b in gaps], level=["INFO"] * len(gaps)))
        stream.sent.add(GAPS)


def _send_start_time(rec: "rr.RecordingStream", start: datetime | None) -> None:
    if start is None:
        return
    if start.tzinfo is None:  # the readers take time stamps without an offset as UTC
        start = start.replace(tzinfo=timezone.utc)
    delta = start - datetime(1970, 1, 1, tzinfo=timezone.utc)
    rec.send_recording_start_time_nanos((delta.days * 86_400 + delta.seconds) * 1_000_000_000
                                        + delta.microseconds * 1000)


# --------------------------------------------------------------------------- simulation

def log_simulation(rec: "rr.RecordingStream | None", sim: "Simulation") -> None:
    """Send a simulation: its log's surface channels and ground truth (shared with
    :func:`log_analysis` of the same log, sent once), the collar centre at each sample
    and its whole path inside the wall-contact circle of radius ``Rh − R``, the
    scenario, and the default blueprint.

    Parameters
    ----------
    rec : rerun.RecordingStream or None
        From :func:`open_stream` (``None`` does nothing).
    sim : drillscope.sim.simulate.Simulation
    """
    if rec is None:
        return
    import rerun as rr

    stream = _stream(rec)
    log = sim.log()
    _send_series(rec, stream, log.time, log.gaps, [*_measured(log), *_truth(log)])
    if COLLAR_CENTRE not in stream.sent:
        _log_collar(rec, log.time, sim.trajectory.states[:, 8], sim.trajectory.states[:, 9],
                    float(sim.scenario.string.clearance))
        stream.sent.update((COLLAR_WALL, COLLAR_PATH, COLLAR_CENTRE))
    sc = sim.scenario
    rec.send_property("simulation", rr.AnyValues(
        scenario=sc.name, controller=type(sc.controller).__name__, duration_s=float(sc.duration),
        output_rate_hz=float(sc.output_rate), seed=int(sc.seed), R_m=float(sc.string.R), Rh_m=float(sc.string.Rh)))
    rec.send_blueprint(_blueprint(stream), make_active=True, make_default=True)


def wall_circle(radius: float, points: int = 361) -> np.ndarray:
    """A closed polyline of ``points`` points on the circle of ``radius`` [m] about the
    hole axis, shape (points, 2)."""
    phi = np.linspace(0.0, 2.0 * np.pi, points)
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


def _log_collar(rec: "rr.RecordingStream", t: np.ndarray, x: np.ndarray, y: np.ndarray, clearance: float) -> None:
    import rerun as rr

    rec.log(COLLAR_WALL, rr.LineStrips2D([wall_circle(clearance)], colors=_rgba([_GREY]), radii=[clearance * 0.004],
                                         labels=[f"wall contact: clearance Rh − R = {clearance:g} m"]), static=True)
    step = max(1, x.size // _PATH_POINTS)
    rec.log(COLLAR_PATH, rr.LineStrips2D([np.column_stack([x[::step], y[::step]])], colors=_rgba([_PALE_BLUE]),
                                         radii=[clearance * 0.002]), static=True)
    rec.log(COLLAR_CENTRE, rr.Points2D.from_fields(radii=[clearance * 0.03], colors=_rgba([_RED])), static=True)
    t_ns = _nanos(t)
    for a in range(0, t_ns.size, CHUNK_ROWS):
        b = min(t_ns.size, a + CHUNK_ROWS)
        rec.send_columns(COLLAR_CENTRE, indexes=[rr.TimeColumn(TIMELINE, duration=t_ns[a:b].view("timedelta64[ns]"))],
                         columns=rr.Points2D.columns(positions=np.column_stack([x[a:b], y[a:b]])))
