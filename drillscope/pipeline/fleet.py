"""Analyze many logs: one job per log, run through :mod:`drillscope.pipeline.pool`, and the fleet summary.

A job holds everything a worker process needs (paths, channel map, estimator and detector
settings), so the same job runs in this process, on a local pool or on a Dask worker. Each
job writes its own output folder atomically (:func:`drillscope.pipeline.analysis.write_outputs`); a
failing log is reported in the fleet summary and the others finish. The fleet summary,
schema ``drillscope.pipeline.fleet/1`` (docs/formats.md), lists per log its severity shares, worst
events and period, and is written atomically as ``fleet.json``.

Every job of one fleet run carries the run's token (:func:`run_token`), written into the
manifest of the folder it finishes. A job that finds its folder already finished by its own
run (Dask ran it again after the worker holding its result died) returns that folder's
``summary.json`` instead of analysing the log again or failing on the existing folder.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from ..detect.windows import SEVERITIES, DetectorSettings
from ..string.geometry import Geometry
from ..string.params import PAPER_STRING, DrillString
from .pool import Outcome
from ..io.noise import Noise
from ..detect.rigstate import DRILLING, RigStateSettings
from ..tomlio import atomic_write_bytes

__all__ = ["ReadOptions", "AnalyzeOptions", "AnalyzeJob", "analyze_file", "read_log", "fleet_summary",
           "write_json", "write_fleet", "FLEET_SCHEMA", "worst_stands", "run_token"]

if TYPE_CHECKING:
    from ..io.chunks import ChunkedLog
    from ..io.log import Log

FLEET_SCHEMA = "drillscope.pipeline.fleet/1"
#: Files larger than this [bytes] are analysed in chunks when the reader can stream them.
AUTO_CHUNK_BYTES = 512 << 20
#: Chunk length [s] of a long log by default.
AUTO_CHUNK_S = 3600.0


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
    ``chunk`` is the chunk length [s] of a long log analysed in bounded memory
    (drillscope.pipeline.longlog), 0 for the whole log at once, ``None`` for whole logs unless the
    file is larger than :data:`AUTO_CHUNK_BYTES`, then chunks of :data:`AUTO_CHUNK_S`.
    ``rig_state``, ``start_depth`` [m], ``states`` and ``depth_step`` [m] go to
    :func:`drillscope.pipeline.analysis.analyze` (rig states, depth, stands and depth intervals);
    ``identify`` identifies the string from the log first (``analyze --identify``; whole logs only).
    """

    string: DrillString | Geometry = PAPER_STRING
    string_source: str = "paper"
    depth: float | None = None
    model: str = "chain"
    smoother: bool = True
    noise: Noise = field(default_factory=lambda: Noise(0.0, 0.0, 0.0))
    detector: DetectorSettings = field(default_factory=DetectorSettings)
    table_format: str = "parquet"
    force: bool = False
    report: bool = True
    viewer: str = "none"
    url: str | None = None
    chunk: float | None = None
    rig_state: RigStateSettings = field(default_factory=RigStateSettings)
    start_depth: float | None = None
    states: tuple[str, ...] = DRILLING
    depth_step: float = 10.0
    identify: bool = False


@dataclass(frozen=True)
class AnalyzeJob:
    """One log to analyze into one output folder.

    ``path`` and ``out`` should be absolute (a worker's working folder is its own);
    ``source`` is the path as the user gave it, for the summary (default ``path``).
    ``run`` is the token of the fleet run the job belongs to (:func:`run_token`; ``""``:
    none), so that the job run again finds the folder it finished (module docstring).
    """

    path: Path
    out: Path
    read: ReadOptions = ReadOptions()
    options: AnalyzeOptions = AnalyzeOptions()
    source: str = ""
    run: str = ""


def run_token() -> str:
    """A new token for one fleet run (random, 128 bits, hexadecimal)."""
    import secrets

    return secrets.token_hex(16)


def _finished(job: AnalyzeJob) -> dict[str, Any] | None:
    """The result of ``job`` when its output folder was already finished by the same run
    (:func:`drillscope.pipeline.outputs.finished_by`), read from its ``summary.json``; else None."""
    from .outputs import finished_by

    if not finished_by(job.out, job.run):
        return None
    try:
        doc = json.loads((job.out / "summary.json").read_bytes())
    except (OSError, ValueError):
        return None
    return {"summary": doc, "notes": []}


def read_log(path: Path, read: ReadOptions) -> "Log":
    """Read ``path`` into a canonical :class:`~drillscope.io.log.Log` through the installed readers."""
    from ..errors import FormatError
    from ..io.formats import reader_for

    log = reader_for(path, read.reader).read(path, channel_map=read.channel_map or None, policy=read.policy)
    if log.metadata.get("index") == "depth":
        raise FormatError(f"{path}: the log is indexed by depth, not time; analyze needs a time-indexed log "
                          "(export the rig's time log, e.g. WITSML indexType date time or a LAS file indexed by TIME).")
    return log


def _report(analysis: Any, doc: dict[str, Any], folder: Path, *, name: str) -> None:
    _write_report(doc, analysis.estimates.columns, folder, name)


def _write_report(doc: dict[str, Any], estimates: Any, folder: Path, name: str) -> None:
    """``report.html`` of one analysis into ``folder``."""
    from ..report import Result, render_report, write_report

    write_report(render_report([Result(doc, estimates, name)]), folder / "report.html")


def chunked_log(job: AnalyzeJob) -> "tuple[ChunkedLog, float] | None":
    """The log in pieces and the chunk length [s] when ``job`` is analysed in chunks
    (:attr:`AnalyzeOptions.chunk`), else ``None``."""
    from ..errors import FormatError
    from ..io.formats import reader_for

    chunk = job.options.chunk
    if chunk == 0 or not job.path.is_file():  # a missing file: the reader says so
        return None
    if chunk is None and job.path.stat().st_size <= AUTO_CHUNK_BYTES:
        return None
    plugin = reader_for(job.path, job.read.reader)
    pieces = getattr(plugin, "chunks", None)
    log = pieces(job.path, channel_map=job.read.channel_map or None, policy=job.read.policy) if pieces else None
    if log is None:
        if chunk is None:
            return None
        raise FormatError(f"{job.path}: the {plugin.name} reader cannot read this file in chunks; analyze it whole "
                          "with --chunk off (memory grows with the log).")
    log.source = job.source or log.source
    return log, chunk or AUTO_CHUNK_S


def _analyze_chunked(job: AnalyzeJob, log: "ChunkedLog", chunk_s: float) -> dict[str, Any]:
    """:func:`analyze_file` for a log read in pieces (drillscope.pipeline.longlog); a served
    recording is not offered (it would hold the whole log in memory)."""
    from .analysis import _write_rig_tables, check_output_folder, is_result, write_summary
    from .longlog import analyze_chunked
    from .outputs import atomic_folder
    from ..report import load_result
    from ..viewer import close_stream, open_stream

    opts = job.options
    notes = check_output_folder(job.out, opts.force, job.run)
    with atomic_folder(job.out, opts.force, is_result, job.run) as tmp:
        mode = "none" if opts.viewer == "serve" else opts.viewer
        rec, sentence = open_stream(mode, application_id="drillscope", recording_name=job.path.stem,
                                    save_path=tmp / f"{job.path.stem}.rrd", url=opts.url)
        try:
            doc = analyze_chunked(log, tmp, chunk_s=chunk_s, string=opts.string, model=opts.model,
                                  smoother=opts.smoother, noise=opts.noise, detector=opts.detector,
                                  string_source=opts.string_source, table_format=opts.table_format, recording=rec,
                                  rig_state=opts.rig_state, start_depth=opts.start_depth, states=opts.states,
                                  depth_step=opts.depth_step, depth=opts.depth)
        finally:
            close_stream(rec, mode)
        if mode != "none":
            notes.append(sentence.replace(str(tmp), str(job.out)))
        write_summary(doc, tmp)
        _write_rig_tables(doc, tmp)
        if opts.report:  # from the table read back, thinned: the estimates were never all in memory
            result = load_result(tmp)
            _write_report(result.summary, result.estimates, tmp, job.path.stem)
    if opts.viewer == "serve":
        notes.append("not served: a log analysed in chunks is too long to hold for a viewer; use --viewer save or "
                     "connect, or analyze it whole with --chunk off.")
    return {"summary": doc, "notes": notes}


def analyze_file(job: AnalyzeJob) -> dict[str, Any]:
    """Read, analyze and write one log; return ``{"summary": ..., "notes": [...]}``.

    ``notes`` are sentences for the user (where the rerun recording went). A job whose
    folder its own run already finished (:attr:`AnalyzeJob.run`) returns that folder's
    summary, without notes, and touches nothing.
    """
    from .analysis import analyze, check_output_folder, preload_kernels, start_table, write_outputs

    if (done := _finished(job)) is not None:
        return done
    opts = job.options
    if (pieces := chunked_log(job)) is not None:
        if opts.identify:
            from ..errors import ParameterError

            raise ParameterError(f"{job.source or job.path}: --identify needs the whole log, and this one is analysed "
                                 "in chunks; identify the string from a part of it with drillscope identify, then "
                                 "analyze with --string, or give --chunk off.")
        return _analyze_chunked(job, *pieces)
    taken = check_output_folder(job.out, opts.force, job.run)  # before the log is read and the table started
    preload_kernels()  # the kernels' cache loads overlap the parse
    log = read_log(job.path, job.read)
    log.source = job.source or log.source
    tables = []  # the estimates table, written while detection runs

    def on_estimates(log: Any, est: Any, rig: Any) -> None:
        tables.append(start_table(job.out, opts.table_format, log, est, rig))

    try:
        analysis = analyze(log, opts.string, model=opts.model, smoother=opts.smoother, noise=opts.noise,
                           detector=opts.detector, string_source=opts.string_source, depth=opts.depth,
                           rig_state=opts.rig_state, start_depth=opts.start_depth, states=opts.states,
                           depth_step=opts.depth_step, identify_string=opts.identify,
                           on_estimates=on_estimates)
    except BaseException:
        for table in tables:
            table.discard()
        raise
    notes: list[str] = list(taken)  # a stale claim taken over: said in the notes
    extras: list[Any] = [partial(_report, name=job.path.stem)] if opts.report else []
    if opts.viewer not in ("none", "serve"):  # serving blocks: the caller serves the returned analysis
        # a saved recording goes into the temporary folder that becomes the output folder
        extras.append(lambda a, doc, folder: notes.append(
            _stream(a, doc, folder, job.path.stem, opts).replace(str(folder), str(job.out))))
    doc = write_outputs(analysis, job.out, fmt=opts.table_format, force=opts.force, extras=extras, run=job.run,
                        table=tables[0] if tables else None)
    result: dict[str, Any] = {"summary": doc, "notes": notes}
    if opts.viewer == "serve":
        result["analysis"] = analysis
    return result


def _stream(analysis: Any, doc: dict[str, Any], folder: Path, stem: str, opts: AnalyzeOptions) -> str:
    """Send one analysis to a rerun sink that does not block; return the sentence saying
    where it went."""
    from ..viewer import close_stream, log_analysis, open_stream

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
    """The ``drillscope.pipeline.fleet/1`` document: one entry per log, in the order given."""
    from .. import __version__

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
        if "stands" in doc:
            entry["stands"] = len(doc["stands"])
            entry["worst_stands"] = worst_stands(doc["stands"])
        logs.append(entry)
    return {"schema": FLEET_SCHEMA, "drillscope_version": __version__, "logs_total": len(logs),
            "logs_failed": sum(not e["ok"] for e in logs), "logs": logs}


#: Stands a fleet entry lists, the worst first.
WORST_STANDS = 3


def worst_stands(stands: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The :data:`WORST_STANDS` stands with the highest 90th-percentile SSI (those without
    one left out): number, time, depth, SSI median and p90, period, mean RPM and MSE."""
    keys = ("stand", "t_start", "t_end", "depth_start_m", "depth_end_m", "ssi_median", "ssi_p90", "period_s",
            "rpm_mean", "mse_pa")
    ranked = sorted((s for s in stands if s.get("ssi_p90") is not None), key=lambda s: -s["ssi_p90"])
    return [{k: s.get(k) for k in keys} for s in ranked[:WORST_STANDS]]


def write_fleet(doc: dict[str, Any], path: Path) -> None:
    """Write the fleet summary ``doc`` to ``path`` (``fleet.json``), its folder made when no
    log's output made it (every log failed); an OS error is one sentence."""
    from .outputs import output_fault

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(doc, path)
    except OSError as exc:
        raise output_fault(path, exc, "writing the fleet summary") from None


def write_json(doc: Any, path: Path) -> None:
    """Write ``doc`` as JSON atomically (a temporary file beside ``path``, then a rename)."""
    atomic_write_bytes(path, (json.dumps(doc, indent=1, ensure_ascii=False) + "\n").encode("utf-8"))
