"""The analysis pipeline: estimate, detect, summarise, write.

:func:`analyze` turns a canonical log into an :class:`Analysis` (estimates and detection);
:func:`summary` makes the ``drillscope.summary/1`` document (docs/formats.md);
:func:`write_outputs` writes ``summary.json`` and the estimates table into an output
folder atomically (:mod:`drillscope.outputs`): a result is never half written or half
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

from . import __version__
from .detect import Detection, DetectorSettings, detect, natural_period
from .errors import FormatError
from .estimation import COLUMNS, Estimates, EstimatorSettings, estimate
from .log import Log
from .outputs import atomic_folder, check_folder
from .params import PAPER_STRING, DrillString
from .scenario import Noise
from .strided import stride_for

__all__ = ["Analysis", "analyze", "summary", "write_outputs", "SCHEMA", "TABLE_FORMATS", "table_formats"]

SCHEMA = "drillscope.summary/1"
TABLE_FORMATS = ("parquet", "csv")


@dataclass
class Analysis:
    """A log, its estimates and its detection."""

    log: Log
    estimates: Estimates
    detection: Detection
    string_source: str
    bit_speed_source: str = "estimate"


def analyze(log: Log, string: DrillString | None = None, *, model: str = "chain", smoother: bool = True,
            noise: Noise | None = None, detector: DetectorSettings | None = None, use_downhole: bool = True,
            string_source: str = "paper") -> Analysis:
    """Estimate and detect.

    The detector reads the measured ``downhole_speed`` when the log has one (and
    ``use_downhole``), else the estimated bit speed. A string that turns backwards (negative
    median surface speed) is classified with every sign flipped.
    """
    string = string or PAPER_STRING
    est = estimate(log, string, model, smoother=smoother, noise=noise)
    measured = use_downhole and "downhole_speed" in log
    bit = log["downhole_speed"] if measured else est["bit_speed"]
    # a string turning the other way (negative speeds and torque) is classified as turning forwards
    surface, torque = est["surface_speed"], est["surface_torque"]
    if turns_backwards(surface):
        bit, surface, torque = -bit, -surface, -torque
    det = detect(log.time, bit, surface, torque,
                 natural_period_s=natural_period(string), gaps=sorted([*log.gaps, *est.blind]),
                 bit_speed_std=None if measured else est["bit_speed_std"],
                 steady_std=est.settings.steady_bit_speed_std, restart_gap=est.settings.restart_gap,
                 settings=detector)
    return Analysis(log, est, det, string_source, "downhole_speed" if measured else "estimate")


#: Surface-speed samples whose median tells the turning direction, at most.
DIRECTION_POINTS = 1_000_000


def turns_backwards(surface_speed: np.ndarray) -> bool:
    """Whether the median surface speed (over every ``s``-th sample,
    :func:`drillscope.strided.stride_for` with :data:`DIRECTION_POINTS`) is negative."""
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
    """The ``source`` entry of a summary, from a :class:`~drillscope.log.Log` or a
    :class:`~drillscope.chunks.ChunkedLog`."""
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
             depth: tuple[str, list[float]] | None) -> dict[str, Any]:
    """The ``drillscope.summary/1`` document (SI units, times in seconds from the log start)
    from its parts: ``warnings`` are the reader's and the estimator's, ``history`` the
    reader's, ``depth`` the depth channel's role and each window's depth."""
    det = detection
    step = settings.median_step
    doc = {
        "schema": SCHEMA,
        "drillscope_version": __version__,
        "source": source,
        "samples": samples,
        "duration_s": duration,
        "sample_rate_hz": 1.0 / step if step > 0 else None,
        "warnings": warnings,
        "history": [*history,
                    f"estimated: {settings.model} model, {'RTS smoother' if settings.smoother else 'causal filter'}, "
                    f"string {string_source}",
                    f"detected: {det.window_s:g} s windows"],
        "estimator": {**settings.as_dict(), "string": string_source, "counts": counts},
        "detector": {**det.settings.as_dict(), "window_s": det.window_s, "bit_speed_source": bit_speed_source},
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
    if depth is not None:
        doc["depth_source"] = depth[0]
        doc["windows"] = [{**w, "depth_m": d} for w, d in zip(det.windows, depth[1])]
    return _clean(doc)


def summary(analysis: Analysis) -> dict[str, Any]:
    """The ``drillscope.summary/1`` document (SI units, times in seconds from the log start)."""
    log, est, det = analysis.log, analysis.estimates, analysis.detection
    t = log.time
    role = depth_role(log)
    return document(
        source=source_entry(log), samples=len(log), duration=float(t[-1] - t[0]) if t.size else 0.0,
        warnings=[*log.warnings, *est.warnings], history=log.history, gaps=log.gaps, rotating=log.rotating,
        settings=est.settings, counts=est.counts, string_source=analysis.string_source, detection=det,
        bit_speed_source=analysis.bit_speed_source,
        depth=None if role is None else (role, window_depths(t, log[role], det.windows)))


def table(columns: dict[str, np.ndarray]):  # type: ignore[no-untyped-def]
    """The estimates table (:data:`drillscope.estimation.COLUMNS`, float64, units in the
    schema's metadata) as a pyarrow table."""
    import pyarrow as pa

    schema = pa.schema([(name, pa.float64()) for name in COLUMNS],
                       metadata={"units": json.dumps(COLUMNS, ensure_ascii=False)})
    return pa.table({name: columns[name] for name in COLUMNS}, schema=schema)


def table_formats() -> tuple[str, ...]:
    """:data:`TABLE_FORMATS` and the installed format plugins that write a table
    (a ``write_table(path, schema)`` returning a writer with ``write_table`` and ``close``)."""
    from .formats import plugins

    return TABLE_FORMATS + tuple(name for name, plugin in plugins().items()
                                 if name not in TABLE_FORMATS and callable(getattr(plugin, "write_table", None)))


def table_writer(path: Path, fmt: str):  # type: ignore[no-untyped-def]
    """A writer of the estimates table at ``path``, one :func:`table` or piece of it at a
    time (``write_table``, then ``close``); a format of :func:`table_formats` beyond
    parquet and csv is its plugin's writer."""
    schema = table({name: np.empty(0) for name in COLUMNS}).schema
    if fmt not in TABLE_FORMATS:
        from .formats import plugins

        return plugins()[fmt].write_table(path, schema)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        # lz4 without dictionary pages: float channels do not repeat, and this is the fastest
        # writer that still compresses (24 h at 100 Hz: 1.0 s and 431 MB, against 2.0 s for zstd)
        return pq.ParquetWriter(path, schema, compression="lz4", use_dictionary=False)
    import pyarrow.csv as pacsv

    return pacsv.CSVWriter(path, schema)


def write_summary(doc: dict[str, Any], folder: Path) -> None:
    """``summary.json`` into ``folder`` (one space of indent, UTF-8, a final newline)."""
    (folder / "summary.json").write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")


def _write_table(est: Estimates, path: Path, fmt: str) -> None:
    writer = table_writer(path, fmt)
    try:
        writer.write_table(table(est.columns))
    finally:
        writer.close()


_RESULT_FILES = ("summary.json", "report.html")


def _is_result(name: str) -> bool:
    return name in _RESULT_FILES or name.endswith(".rrd") or name in {f"estimates.{f}" for f in table_formats()}


def check_output_folder(out: Path, force: bool) -> None:
    """Refuse an analysis output folder that cannot or must not be written
    (:func:`drillscope.outputs.check_folder`)."""
    check_folder(out, force, _is_result, "drillscope result")


Extra = Callable[[Analysis, dict[str, Any], Path], None]


def write_outputs(analysis: Analysis, out: Path, *, fmt: str = "parquet", force: bool = False,
                  extras: Sequence[Extra] = ()) -> dict[str, Any]:
    """Write ``summary.json`` and ``estimates.<fmt>`` into the folder ``out``; return the
    summary. The folder appears complete or not at all.

    Each of ``extras`` is called as ``extra(analysis, summary, folder)`` to write more files
    (the report, the rerun recording) into the folder before it takes its place."""
    if fmt not in table_formats():
        raise FormatError(f"--format {fmt!r} is unknown; use one of {', '.join(table_formats())}.")
    out = Path(out)
    check_output_folder(out, force)
    doc = summary(analysis)
    with atomic_folder(out) as tmp:
        write_summary(doc, tmp)
        _write_table(analysis.estimates, tmp / f"estimates.{fmt}", fmt)
        for extra in extras:
            extra(analysis, doc, tmp)
    return doc
