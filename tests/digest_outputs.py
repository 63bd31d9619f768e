"""Digests of drillscope's outputs, to prove a refactor changes no result.

``python tests/digest_outputs.py OUT.json [--compare REF.json] [--only NAME ...] [--day HOURS]``
analyses, with the drillscope that Python imports, each of these logs whole and in chunks
(``--chunk``), and writes one digest per output file:

* every sample log in ``sample_logs/`` (chunks of 120 s: two chunks of the 150 s logs);
* the real rig export ``sample_logs/pdc/SampleData1.csv`` with the ``--map`` options of
  ``.ci/run`` (named ``rig``; chunks of 3600 s);
* the ``well`` preset as ``drillscope simulate --preset well`` writes it (named ``well``;
  chunks of 120 s), its log digested too;
* with ``--day HOURS``, a simulated day at 100 Hz (``bench/_daylog.py``; slow, off by default).

Each output is digested as follows:

* ``summary.json``, ``report.html`` and the simulated log: their bytes;
* the estimates table: its schema (names, types, units metadata) and every column's values;
* the rerun recording: its data, entity by entity and component by component, rows in
  time order (rerun's row ids and its wall-clock ``log_time`` timeline are left out, as
  they differ from run to run by design, as does the recording's wall-clock start time);
* the manifest (``.drillscope-manifest.json``) is left out: it is bookkeeping (sizes, the
  run's token), not a result.

Every output is digested, the recording included: with those columns left out its digest is
the same from run to run and from folder to folder (checked on the sample logs and the well).

Identical code gives identical digests whatever the folder it sits in and the folder it
analyses in: every log is copied into the work folder and named by its file name only, and
no output may contain an absolute path. The tool checks that itself: it exits 2, naming
the file, when an output holds the work folder's or the checkout's path (so a digest that
would differ from folder to folder is refused, not silently recorded).

With ``--compare`` it exits 1 and names every output whose digest differs from the
reference (an output missing on either side counts as differing). Run it before a change
and after::

    python tests/digest_outputs.py /tmp/before.json
    ... change the code ...
    python tests/digest_outputs.py /tmp/after.json --compare /tmp/before.json

``.ci/run`` runs it twice on the same code in two different folders (``--only`` a few logs,
to stay cheap) and requires identical digests.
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
RIG = SAMPLES / "pdc" / "SampleData1.csv"
RIG_MAP = ["--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf"]
#: Chunk length [s] of the chunked runs, per log: at least the CLI's 120 s, short enough for several chunks.
CHUNK = {"rig": "3600", "day": "3600"}
SAMPLE_CHUNK = "120"
_SKIP_COLUMNS = ("rerun.controls.RowId", "log_time", "log_tick", "RecordingInfo:start_time")


class AbsolutePathError(RuntimeError):
    """An output names a folder of this machine, so its digest would differ from folder to folder."""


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


def check_no_absolute_paths(path: Path, folders: list[Path]) -> None:
    """Raise :class:`AbsolutePathError` when the bytes of ``path`` hold any of ``folders``
    (as given and resolved), in the text or in binary data (parquet metadata, rerun)."""
    data = path.read_bytes()
    needles = {str(f) for f in folders} | {str(f.resolve()) for f in folders}
    for needle in sorted(needles, key=len, reverse=True):
        if len(needle) > 1 and needle.encode() in data:
            raise AbsolutePathError(f"{path.name} holds the absolute path {needle!r}; its digest would differ "
                                    "from folder to folder")


def _cli(cwd: Path, *args: str) -> None:
    """``drillscope ARGS`` in ``cwd``, with the drillscope this Python imports."""
    command = [sys.executable, "-c", "import sys; from drillscope.cli import main; sys.exit(main())", *args]
    subprocess.run(command, check=True, cwd=cwd)


def _runs(work: Path, day_hours: float, only: set[str] | None) -> list[tuple[str, Path, list[str], str]]:
    """(name, log in ``work``, options, chunk length) of every log to analyse, each log copied
    or written into ``work``."""
    logs: list[tuple[str, Path | None, list[str]]] = [
        (p.name, p, []) for p in sorted(SAMPLES.glob("*.csv")) + sorted(SAMPLES.glob("*.mcap"))]
    logs.append(("rig", RIG, RIG_MAP))
    logs.append(("well", None, []))
    if day_hours > 0:
        logs.append(("day", None, []))
    runs = []
    for name, source, extra in logs:
        if only is not None and name not in only:
            continue
        if name == "well":
            _cli(work, "simulate", "--preset", "well", "--out", "well.csv", "--viewer", "none", "--quiet")
            log = work / "well.csv"
        elif name == "day":
            sys.path.insert(0, str(ROOT / "bench"))
            from _daylog import make_day_logs

            log, _, _ = make_day_logs(work, day_hours)
        else:
            assert source is not None
            log = work / source.name  # analysed by file name from the work folder: the same in every checkout
            log.write_bytes(source.read_bytes())
        runs.append((name, log, extra, CHUNK.get(name, SAMPLE_CHUNK)))
    if only is not None and (unknown := only - {name for name, _, _ in logs}):
        raise SystemExit(f"--only: no log named {sorted(unknown)}; the names are {[name for name, _, _ in logs]}")
    return runs


def digests(work: Path, day_hours: float = 0.0, only: set[str] | None = None) -> dict[str, str]:
    """Analyse every log whole and chunked into ``work`` and digest every output file."""
    found = {}
    for name, log, extra, chunk in _runs(work, day_hours, only):
        if name in ("well", "day"):
            check_no_absolute_paths(log, [work, ROOT])
            found[f"{name}/{log.name}"] = _sha(log.read_bytes())
        viewer = ["--viewer", "none"] if name == "day" else ["--viewer", "save"]
        for how, chunking in (("whole", ["--chunk", "off"]), ("chunked", ["--chunk", chunk])):
            out = work / f"out-{name}-{how}"
            _cli(work, "analyze", log.name, "--out", out.name, "--quiet", *extra, *viewer, *chunking)
            for path in sorted(out.iterdir()):
                if path.name.startswith("."):  # the manifest is bookkeeping (sizes, the run's token), not a result
                    continue
                check_no_absolute_paths(path, [work, ROOT])
                found[f"{name}/{how}/{path.name}"] = _digest(path)
    return found


def compare(found: dict[str, str], ref: dict[str, str]) -> list[str]:
    """The outputs whose digests differ (or that one side lacks)."""
    return sorted(k for k in set(ref) | set(found) if ref.get(k) != found.get(k))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="where to write the digests (JSON)")
    parser.add_argument("--compare", type=Path, help="reference digests to compare with")
    parser.add_argument("--only", action="append", metavar="NAME",
                        help="analyse only this log (a sample log's file name, rig, well or day; repeatable)")
    parser.add_argument("--day", type=float, default=0.0,
                        help="hours of a simulated 100 Hz log to add (default 0: none)")
    parser.add_argument("--work", type=Path,
                        help="an empty folder to analyse in, kept afterwards (default: a temporary one)")
    args = parser.parse_args(argv)
    only = set(args.only) if args.only else None
    try:
        if args.work is not None:
            args.work.mkdir(parents=True)
            found = digests(args.work.resolve(), args.day, only)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                found = digests(Path(tmp), args.day, only)
    except AbsolutePathError as exc:
        print(f"digest_outputs: {exc}", file=sys.stderr)
        return 2
    args.out.write_text(json.dumps(found, indent=1, sort_keys=True) + "\n")
    print(f"{len(found)} outputs digested into {args.out}")
    if args.compare is None:
        return 0
    ref = json.loads(args.compare.read_text())
    if only is not None:  # a partial run is compared with the same logs of the reference
        ref = {k: v for k, v in ref.items() if k.split("/", 1)[0] in only}
    differ = compare(found, ref)
    for key in differ:
        print(f"differs: {key}")
    print("identical" if not differ else f"{len(differ)} of {len(set(ref) | set(found))} outputs differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
