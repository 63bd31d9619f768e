"""Analyze many logs: one job per log, run through :mod:`drillscope.pool`, and the fleet summary.

A job holds everything a worker process needs (paths, channel map, estimator and detector
settings), so the same job runs in this process, on a local pool or on a Dask worker. Each
job writes its own output folder atomically (:func:`drillscope.analysis.write_outputs`); a
failing log is reported in the fleet summary and the others finish. The fleet summary,
schema ``drillscope.fleet/1`` (docs/formats.md), lists per log its severity shares, worst
events and period, and is written atomically as ``fleet.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from .detect import SEVERITIES, DetectorSettings
from .params import PAPER_STRING, DrillString
from .pool import Outcome
from .scenario import Noise
from .tomlio import atomic_write_bytes

__all__ = ["ReadOptions", "AnalyzeOptions", "AnalyzeJob", "analyze_file", "read_log", "fleet_summary",
           "write_json", "FLEET_SCHEMA"]

if TYPE_CHECKING:
    from .log import Log

FLEET_SCHEMA = "drillscope.fleet/1"


@dataclass(frozen=True)
class ReadOptions:
    """How to read a log: channel map (roles to column specs), QC policy, reader plugin."""

    channel_map: dict[str, Any] | None = None
    policy: str = "strict"
    reader: str | None = None


@dataclass(frozen=True)
class AnalyzeOptions:
    """How to analyze a log and what to write.

    ``viewer`` is a rerun sink of :data:`drillscope.viewer.SINKS` (``save`` writes
    ``<stem>.rrd`` into the output folder); ``url`` is the viewer address for ``connect``.
    """

    string: DrillString = PAPER_STRING
    string_source: str = "paper"
    model: str = "chain"
    smoother: bool = True
    noise: Noise = field(default_factory=lambda: Noise(0.0, 0.0, 0.0))
    detector: DetectorSettings = field(default_factory=DetectorSettings)
    table_format: str = "parquet"
    force: bool = False
    report: bool = True
    viewer: str = "none"
    url: str | None = None


@dataclass(frozen=True)
class AnalyzeJob:
    """One log to analyze into one output folder.

    ``path`` and ``out`` should be absolute (a worker's working folder is its own);
    ``source`` is the path as the user gave it, for the summary (default ``path``).
    """

    path: Path
    out: Path
    read: ReadOptions = ReadOptions()
    options: AnalyzeOptions = AnalyzeOptions()
    source: str = ""


def read_log(path: Path, read: ReadOptions) -> "Log":
    """Read ``path`` into a canonical :class:`~drillscope.log.Log` through the installed readers."""
    from .formats import reader_for

    return reader_for(path, read.reader).read(path, channel_map=read.channel_map or None, policy=read.policy)


def _report(analysis: Any, doc: dict[str, Any], folder: Path, *, name: str) -> None:
    from .report import Result, render_report, write_report

    write_report(render_report([Result(doc, analysis.estimates.columns, name)]), folder / "report.html")


def analyze_file(job: AnalyzeJob) -> dict[str, Any]:
    """Read, analyze and write one log; return ``{"summary": ..., "notes": [...]}``.

    ``notes`` are sentences for the user (where the rerun recording went).
    """
    from .analysis import analyze, write_outputs

    opts = job.options
    log = read_log(job.path, job.read)
    log.source = job.source or log.source
    analysis = analyze(log, opts.string, model=opts.model, smoother=opts.smoother, noise=opts.noise,
                       detector=opts.detector, string_source=opts.string_source)
    notes: list[str] = []
    extras: list[Any] = [partial(_report, name=job.path.stem)] if opts.report else []
    if opts.viewer not in ("none", "serve"):  # serving blocks: the caller serves the returned analysis
        # a saved recording goes into the temporary folder that becomes the output folder
        extras.append(lambda a, doc, folder: notes.append(
            _stream(a, doc, folder, job.path.stem, opts).replace(str(folder), str(job.out))))
    doc = write_outputs(analysis, job.out, fmt=opts.table_format, force=opts.force, extras=extras)
    result: dict[str, Any] = {"summary": doc, "notes": notes}
    if opts.viewer == "serve":
        result["analysis"] = analysis
    return result


def _stream(analysis: Any, doc: dict[str, Any], folder: Path, stem: str, opts: AnalyzeOptions) -> str:
    """Send one analysis to a rerun sink that does not block; return the sentence saying
    where it went."""
    from .viewer import close_stream, log_analysis, open_stream

    rec, sentence = open_stream(opts.viewer, application_id="drillscope", recording_name=stem,
                                save_path=folder / f"{stem}.rrd", url=opts.url)
    try:
        log_analysis(rec, analysis, doc)
    finally:
        close_stream(rec, opts.viewer)
    return sentence


def _rank(label: str | None) -> int:
    return SEVERITIES.index(label) if label in SEVERITIES else -1


def fleet_summary(jobs: Sequence[AnalyzeJob], outcomes: Sequence[Outcome[dict[str, Any]]]) -> dict[str, Any]:
    """The ``drillscope.fleet/1`` document: one entry per log, in the order given."""
    from . import __version__

    logs = []
    for job, outcome in zip(jobs, outcomes):
        entry: dict[str, Any] = {"path": job.source or str(job.path), "out": str(job.out), "ok": outcome.ok}
        if not outcome.ok:
            entry["error"] = outcome.error
            logs.append(entry)
            continue
        doc = outcome.value["summary"]  # type: ignore[index]
        worst = sorted(doc["events"], key=lambda e: (-_rank(e["worst"]), -(e["t_end"] - e["t_start"])))[:3]
        entry.update({
            "start_time": doc["source"]["start_time"], "duration_s": doc["duration_s"], "samples": doc["samples"],
            "severity": doc["overall"]["severity"], "worst": doc["overall"]["worst"], "ssi": doc["overall"]["ssi"],
            "period_s": doc["period_s"], "natural_period_s": doc["natural_period_s"],
            "stick_fraction": doc["overall"]["stick_fraction"], "severity_fraction": doc["severity_fraction"],
            "events": len(doc["events"]), "worst_events": worst, "warnings": len(doc["warnings"]),
        })
        logs.append(entry)
    return {"schema": FLEET_SCHEMA, "drillscope_version": __version__, "logs_total": len(logs),
            "logs_failed": sum(not e["ok"] for e in logs), "logs": logs}


def write_json(doc: Any, path: Path) -> None:
    """Write ``doc`` as JSON atomically (a temporary file beside ``path``, then a rename)."""
    atomic_write_bytes(path, (json.dumps(doc, indent=1, ensure_ascii=False) + "\n").encode("utf-8"))
