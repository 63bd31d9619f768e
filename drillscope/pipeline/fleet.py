"""Analyze many logs: one job per log (drillscope.pipeline.run), run through :mod:`drillscope.pipeline.pool`,
and the fleet summary.

A job holds everything a worker process needs (paths, channel map, the analysis settings),
so the same job runs in this process, on a local pool or on a Dask worker. Each job writes
its own output folder atomically; a failing log is reported in the fleet summary and the
others finish. The fleet summary, schema ``drillscope.pipeline.fleet/1`` (docs/formats.md),
lists per log its severity shares, worst events and period, and is written atomically as
``fleet.json``.

Every job of one fleet run carries the run's token (:func:`run_token`), written into the
manifest of the folder it finishes. A job that finds its folder already finished by its own
run (Dask ran it again after the worker holding its result died) returns that folder's
``summary.json`` instead of analysing the log again or failing on the existing folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

from ..detect.windows import SEVERITIES
from ..tomlio import atomic_write_bytes
from .pool import Outcome
from .run import AnalyzeJob

__all__ = ["fleet_summary", "write_json", "write_fleet", "FLEET_SCHEMA", "worst_stands", "run_token"]

FLEET_SCHEMA = "drillscope.pipeline.fleet/1"


def run_token() -> str:
    """A new token for one fleet run (random, 128 bits, hexadecimal)."""
    import secrets

    return secrets.token_hex(16)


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
