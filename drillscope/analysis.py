"""The analysis pipeline: estimate, detect, summarise, write.

:func:`analyze` turns a canonical log into an :class:`Analysis` (estimates and detection);
:func:`summary` makes the ``drillscope.summary/1`` document (docs/formats.md);
:func:`write_outputs` writes ``summary.json`` and the estimates table into an output
folder atomically: everything goes into a fresh temporary folder beside the target, which
then takes the target's place (an old result is first renamed aside, then removed), so a
result is never half written or half overwritten. ``--force`` replaces only a folder that
holds nothing but drillscope's results.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .detect import Detection, DetectorSettings, detect, natural_period
from .errors import FormatError
from .estimation import Estimates, estimate
from .log import Log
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
                 natural_period_s=natural_period(string), gaps=log.gaps,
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


_RESULT_FILES = ("summary.json", *(f"estimates.{f}" for f in TABLE_FORMATS))


def check_output_folder(out: Path, force: bool) -> None:
    """Refuse an output folder that cannot or must not be written: one that exists (without
    ``force``), a file, the working folder or one above it, a folder under a file, or (even
    with ``force``) a folder that holds anything but drillscope's results."""
    resolved = Path(out).resolve()
    if resolved == Path.cwd() or resolved in Path.cwd().parents or resolved.parent == resolved:
        raise FormatError(f"{out}: is the working folder or above it; give a new folder with --out.")
    for parent in resolved.parents:
        if parent.exists() and not parent.is_dir():
            raise FormatError(f"{out}: {parent} is a file, not a folder; choose another --out.")
    if not out.exists():
        return
    if not out.is_dir():
        raise FormatError(f"{out}: exists and is not a folder; choose another --out.")
    if not force:
        raise FormatError(f"{out}: the output folder already exists; pass --force to replace it, or choose "
                          "another --out.")
    others = sorted(p.name for p in out.iterdir() if p.name not in _RESULT_FILES)
    if others:
        raise FormatError(f"{out}: holds {others[0]!r}, which is not a drillscope result, so --force will not "
                          "replace it; choose another --out.")


def write_outputs(analysis: Analysis, out: Path, *, fmt: str = "parquet", force: bool = False) -> dict[str, Any]:
    """Write ``summary.json`` and ``estimates.<fmt>`` into the folder ``out``; return the
    summary. The folder appears complete or not at all."""
    if fmt not in TABLE_FORMATS:
        raise FormatError(f"--format {fmt!r} is unknown; use {' or '.join(TABLE_FORMATS)}.")
    out = Path(out)
    check_output_folder(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = summary(analysis)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; results are for the team
    try:
        (tmp / "summary.json").write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
        _write_table(analysis.estimates, tmp / f"estimates.{fmt}", fmt)
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return doc
