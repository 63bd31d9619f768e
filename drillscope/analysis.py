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
from .estimation import Estimates, estimate
from .log import Log
from .outputs import atomic_folder, check_folder
from .params import PAPER_STRING, DrillString
from .scenario import Noise

__all__ = ["Analysis", "analyze", "summary", "write_outputs", "SCHEMA", "TABLE_FORMATS"]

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
    if np.nanmedian(surface[:: max(1, surface.size // 1_000_000)]) < 0:
        bit, surface, torque = -bit, -surface, -torque
    det = detect(log.time, bit, surface, torque,
                 natural_period_s=natural_period(string), gaps=sorted([*log.gaps, *est.blind]),
                 bit_speed_std=None if measured else est["bit_speed_std"],
                 steady_std=est.settings.steady_bit_speed_std, restart_gap=est.settings.restart_gap,
                 settings=detector)
    return Analysis(log, est, det, string_source, "downhole_speed" if measured else "estimate")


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


def window_depths(log: Log, windows: list[dict[str, Any]]) -> tuple[str | None, list[float]]:
    """The median depth [m] in each window, from ``bit_depth`` (else ``hole_depth``); the role
    used, or None (and no depths) when the log has neither."""
    role = next((r for r in DEPTH_ROLES if r in log), None)
    if role is None:
        return None, []
    depth = log[role]
    depths = []
    for lo, hi in np.searchsorted(log.time, [(w["t_start"], w["t_end"]) for w in windows]).reshape(-1, 2):
        part = depth[lo:hi]
        part = part[np.isfinite(part)]
        depths.append(float(np.median(part)) if part.size else math.nan)
    return role, depths


def summary(analysis: Analysis) -> dict[str, Any]:
    """The ``drillscope.summary/1`` document (SI units, times in seconds from the log start)."""
    log, est, det = analysis.log, analysis.estimates, analysis.detection
    t = log.time
    duration = float(t[-1] - t[0]) if t.size else 0.0
    step = est.settings.median_step
    doc = {
        "schema": SCHEMA,
        "drillscope_version": __version__,
        "source": {
            "path": log.source,
            "reader": log.reader,
            "start_time": log.start_time.isoformat() if log.start_time else None,
            "channels": [{"role": role, "source_name": ch.source_name, "source_unit": ch.source_unit,
                          "unit": ch.unit, "conversion": ch.conversion}
                         for role, ch in log.channels.items()],
        },
        "samples": len(log),
        "duration_s": duration,
        "sample_rate_hz": 1.0 / step if step > 0 else None,
        "warnings": [*log.warnings, *est.warnings],
        "history": [*log.history,
                    f"estimated: {est.settings.model} model, {'RTS smoother' if est.settings.smoother else 'causal filter'}, "
                    f"string {analysis.string_source}",
                    f"detected: {det.window_s:g} s windows"],
        "estimator": {**est.settings.as_dict(), "string": analysis.string_source, "counts": est.counts},
        "detector": {**det.settings.as_dict(), "window_s": det.window_s,
                     "bit_speed_source": analysis.bit_speed_source},
        "overall": det.overall,
        "period_s": det.period_s,
        "torque_period_s": det.torque_period_s,
        "natural_period_s": det.natural_period_s,
        "severity_fraction": det.severity_fraction,
        "events": det.events,
        "gaps": [list(g) for g in log.gaps],
        "rotating": [list(r) for r in log.rotating],
        "windows": det.windows,
    }
    role, depths = window_depths(log, det.windows)
    if role is not None:
        doc["depth_source"] = role
        doc["windows"] = [{**w, "depth_m": d} for w, d in zip(det.windows, depths)]
    return _clean(doc)


def _write_table(est: Estimates, path: Path, fmt: str) -> None:
    import pyarrow as pa

    table = pa.table(est.columns)
    table = table.replace_schema_metadata({"units": json.dumps(est.units, ensure_ascii=False)})
    if fmt == "parquet":
        import pyarrow.parquet as pq

        # lz4 without dictionary pages: float channels do not repeat, and this is the fastest
        # writer that still compresses (24 h at 100 Hz: 1.0 s and 431 MB, against 2.0 s for zstd)
        pq.write_table(table, path, compression="lz4", use_dictionary=False)
    else:
        import pyarrow.csv as pacsv

        pacsv.write_csv(table, path)


_RESULT_FILES = ("summary.json", "report.html", *(f"estimates.{f}" for f in TABLE_FORMATS))


def _is_result(name: str) -> bool:
    return name in _RESULT_FILES or name.endswith(".rrd")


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
    if fmt not in TABLE_FORMATS:
        raise FormatError(f"--format {fmt!r} is unknown; use {' or '.join(TABLE_FORMATS)}.")
    out = Path(out)
    check_output_folder(out, force)
    doc = summary(analysis)
    with atomic_folder(out) as tmp:
        (tmp / "summary.json").write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
        _write_table(analysis.estimates, tmp / f"estimates.{fmt}", fmt)
        for extra in extras:
            extra(analysis, doc, tmp)
    return doc
