"""Benchmark: page faults and CPU of a day at 100 Hz, whole and chunked, with the program's allocator settings.

The log is the pi preset run for 24 h at 100 Hz written as the vendor-style CSV
(bench/_daylog.py). ``drillscope analyze LOG --viewer none`` runs in its own process, with
the default outputs (summary, parquet table, report), whole (``--chunk off``) and chunked
(``--chunk 3600``), each twice: with the allocator settings the command sets itself
(drillscope.pipeline.memory) and with glibc's as they were before it (``GLIBC_TUNABLES``
naming a malloc setting makes the command leave the allocator alone: the whole run gets
glibc's adaptive default, the chunked run the fixed 128 kB threshold it used to set).
Minor page faults, user and system CPU time and peak resident memory come from
``getrusage`` of the child. Baseline, same run: the whole-log run with the program's
settings; the ratio is the chunked run's CPU over it (goal: at most 1.3, same results).

Run: ``python bench/memory.py [HOURS]`` (default 24). The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _daylog import day_surface, write_vendor_csv

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0

_WRAP = r"""
import json, resource, subprocess, sys
subprocess.run([sys.executable, "-m", "drillscope.cli", "analyze", *sys.argv[1:]], check=True)
use = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"user_s": use.ru_utime, "sys_s": use.ru_stime, "minor_faults": use.ru_minflt,
                  "peak_mb": use.ru_maxrss / 1024}))
"""

#: glibc's own behaviour before the command set it: any glibc.malloc tunable makes
#: drillscope.pipeline.memory stand aside; check=0 changes nothing, the threshold is the old chunked one
BEFORE = {"off": "glibc.malloc.check=0", "3600": "glibc.malloc.mmap_threshold=131072"}


def _analyze(path: Path, out: Path, chunk: str, tunables: str | None) -> dict[str, float]:
    env = dict(os.environ)
    env.pop("GLIBC_TUNABLES", None)
    if tunables:
        env["GLIBC_TUNABLES"] = tunables
    done = subprocess.run([sys.executable, "-c", _WRAP, str(path), "--out", str(out), "--quiet", "--force",
                           "--viewer", "none", "--chunk", chunk], capture_output=True, text=True, check=True, env=env)
    got = json.loads(done.stdout.strip().splitlines()[-1])
    got["cpu_s"] = got["user_s"] + got["sys_s"]
    got["summary"] = json.loads((out / "summary.json").read_text())
    return got


def _same(a: dict, b: dict) -> bool:
    """The detection and counts of two summaries agree (the whole and chunked paths are
    tested equal in tests/test_longlog.py; here the allocator must change nothing)."""
    keys = ("samples", "counts", "detection")
    return all(a.get(k) == b.get(k) for k in keys)


def main() -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        warm = folder / "warm.csv"
        write_vendor_csv(warm, *day_surface(0.1))
        _analyze(warm, folder / "warm", "120", None)
        log = folder / "day.csv"
        write_vendor_csv(log, *day_surface(HOURS))
        runs = {}
        for chunk in ("off", "3600"):
            for setting in ("program", "before"):
                runs[chunk, setting] = _analyze(log, folder / f"out-{chunk}-{setting}", chunk,
                                                None if setting == "program" else BEFORE[chunk])
    for (chunk, setting), r in runs.items():
        print(f"--chunk {chunk:4s} allocator {setting:8s}: user {r['user_s']:6.2f} s, system {r['sys_s']:6.2f} s, "
              f"{r['minor_faults']:>9d} minor faults, peak {r['peak_mb']:6.0f} MB")
    same = all(_same(runs[c, "program"]["summary"], runs[c, "before"]["summary"]) for c in ("off", "3600"))
    whole, chunked = runs["off", "program"], runs["3600", "program"]
    result = {
        "bench": "memory",
        "baseline": f"drillscope analyze --chunk off --viewer none of the same {HOURS:g} h log, "
                    "program's allocator settings, same run",
        "ratio": round(chunked["cpu_s"] / whole["cpu_s"], 3),
        "ratio_before": round(runs["3600", "before"]["cpu_s"] / runs["off", "before"]["cpu_s"], 3),
        "same_results": same,
        "runs": [{"chunk": c, "allocator": s, "user_s": round(r["user_s"], 2), "sys_s": round(r["sys_s"], 2),
                  "minor_faults": r["minor_faults"], "peak_mb": round(r["peak_mb"])} for (c, s), r in runs.items()],
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
