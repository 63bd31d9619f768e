"""Digests of drillscope's outputs, to prove a refactor changes no result.

``python tests/digest_outputs.py OUT.json [--compare REF.json] [--day HOURS] [--rig PATH]``
analyses the bundled sample logs, the real 1 Hz rig export and a simulated day at 100 Hz
with the installed drillscope, and writes one digest per output file:

* ``summary.json`` and ``report.html``: their bytes;
* the estimates table: its schema (names, types, units metadata) and every column's values;
* the rerun recording: its data, entity by entity and component by component, rows in
  time order (rerun's row ids and its wall-clock ``log_time`` timeline are left out, as
  they differ from run to run by design, as does the recording's wall-clock start time).

With ``--compare`` it exits 1 and names every file whose digest differs from the
reference. Run it before a change and after (``--compare before.json``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
RIG_MAP = ["--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf"]
_SKIP_COLUMNS = ("rerun.controls.RowId", "log_time", "log_tick", "RecordingInfo:start_time")


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _table_digest(path: Path) -> str:
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    table = pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)
    digest = hashlib.sha256(str(table.schema).encode())
    digest.update(json.dumps({k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()},
                             sort_keys=True).encode())
    for name in table.column_names:
        digest.update(name.encode())
        column = table.column(name)
        if column.type in (pa.string(), pa.large_string()):  # text (the rig state): the values, not object pointers
            digest.update("\x1f".join("" if v is None else v for v in column.to_pylist()).encode())
        else:
            digest.update(np.ascontiguousarray(column.to_numpy()).tobytes())
    return digest.hexdigest()


def _recording_digest(path: Path) -> str:
    import rerun as rr

    rows: dict[str, list[str]] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n not in _SKIP_COLUMNS]
        columns = {n: batch.column(n).to_pylist() for n in names}
        key = f"{chunk.entity_path} static={chunk.is_static}"
        for i in range(batch.num_rows):
            rows.setdefault(key, []).append(json.dumps({n: columns[n][i] for n in names}, sort_keys=True, default=str))
    digest = hashlib.sha256()
    for key in sorted(rows):
        digest.update(key.encode())
        for row in sorted(rows[key]):
            digest.update(row.encode())
    return digest.hexdigest()


def _digest(path: Path) -> str:
    if path.name.startswith("estimates."):
        return _table_digest(path)
    if path.suffix == ".rrd":
        return _recording_digest(path)
    return _sha(path.read_bytes())


def _analyze(log: Path, out: Path, *extra: str) -> None:
    """``drillscope analyze`` in ``out``'s parent folder; a log in that folder is named by its
    file name only, so that the summary names it alike in every run."""
    source = log.name if log.parent == out.parent else str(log)
    command = [sys.executable, "-c", "import sys; from drillscope.cli import main; sys.exit(main())",
               "analyze", source, "--out", out.name, "--quiet", *extra]
    subprocess.run(command, check=True, cwd=out.parent)


def digests(work: Path, day_hours: float, rig: Path | None) -> dict[str, str]:
    """Analyse every log into ``work`` and digest every output file."""
    runs: list[tuple[str, Path, list[str]]] = [
        (p.name, p, ["--viewer", "save"]) for p in sorted(SAMPLES.glob("*.csv")) + sorted(SAMPLES.glob("*.mcap"))
        if p.stem != "SampleData1"]
    if rig is not None and rig.exists():
        runs.append(("rig", rig, [*RIG_MAP, "--viewer", "save"]))
    if day_hours > 0:
        sys.path.insert(0, str(ROOT / "bench"))
        from _daylog import make_day_logs

        csv, _, _ = make_day_logs(work, day_hours)
        runs.append(("day", csv, ["--viewer", "none"]))
    found = {}
    for name, log, extra in runs:
        if log.parent != work:  # analysed by file name from the work folder: the same in every checkout
            (work / log.name).write_bytes(log.read_bytes())
            log = work / log.name
        out = work / f"out-{name}"
        _analyze(log, out, *extra)
        for path in sorted(out.iterdir()):
            if not path.name.startswith("."):  # the manifest is bookkeeping (sizes, the run's token), not a result
                found[f"{name}/{path.name}"] = _digest(path)
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="where to write the digests (JSON)")
    parser.add_argument("--compare", type=Path, help="reference digests to compare with")
    parser.add_argument("--day", type=float, default=24.0, help="hours of the simulated 100 Hz log (0: none)")
    parser.add_argument("--rig", type=Path, default=ROOT.parent / "shared" / "data" / "pdc" / "SampleData1.csv",
                        help="the real rig export (skipped when absent)")
    parser.add_argument("--work", type=Path, help="an empty folder to analyse in, kept afterwards (default: a temporary one)")
    args = parser.parse_args(argv)
    if args.work is not None:
        args.work.mkdir(parents=True)
        found = digests(args.work.resolve(), args.day, args.rig)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            found = digests(Path(tmp), args.day, args.rig)
    args.out.write_text(json.dumps(found, indent=1, sort_keys=True) + "\n")
    print(f"{len(found)} outputs digested into {args.out}")
    if args.compare is None:
        return 0
    ref = json.loads(args.compare.read_text())
    differ = sorted(k for k in set(ref) | set(found) if ref.get(k) != found.get(k))
    for key in differ:
        print(f"differs: {key}")
    print("identical" if not differ else f"{len(differ)} of {len(set(ref) | set(found))} outputs differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
