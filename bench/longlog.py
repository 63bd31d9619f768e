"""Benchmark: long logs in bounded memory, 1 h, 24 h and 7 days at 100 Hz.

Each log is the pi preset run without a break (bench/_daylog.py), written as the
vendor-style CSV. ``drillscope analyze LOG --chunk 3600`` runs as a user runs it, in its
own process, with the summary, parquet table and report (``--viewer none``: the rerun
recording, sent chunk by chunk, is bench/rrd.py's subject), and its peak resident memory is taken from the
operating system (``ru_maxrss`` of the child), its CPU time from ``getrusage``. Baseline, same run: the same
command on the 24 h log; the ratio is the 7-day peak over the 24 h peak (goal: at most 1.2,
flat). For comparison the 24 h log is also analysed whole (``--chunk off``).

Run: ``python bench/longlog.py [HOURS,...]`` (default ``1,24,168``; about 3 GB of CSV and
3 GB of parquet for the week, in a temporary folder). The last line is one JSON object.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _daylog import day_surface, write_vendor_csv

HOURS = [float(h) for h in (sys.argv[1] if len(sys.argv) > 1 else "1,24,168").split(",")]
RATE = 100.0
CHUNK = "3600"

_WRAP = r"""
import json, resource, subprocess, sys, time
t0 = time.perf_counter()
subprocess.run([sys.executable, "-m", "drillscope.cli", "analyze", *sys.argv[1:]], check=True)
seconds = time.perf_counter() - t0
use = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"seconds": seconds, "cpu_seconds": use.ru_utime + use.ru_stime, "peak_mb": use.ru_maxrss / 1024}))
"""


def _analyze(path: Path, out: Path, *options: str) -> dict[str, float]:
    """Wall time, CPU time and peak memory of one ``drillscope analyze`` process."""
    done = subprocess.run([sys.executable, "-c", _WRAP, str(path), "--out", str(out), "--quiet", "--force", *options],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> dict[str, object]:
    runs: dict[float, dict[str, float]] = {}
    whole: dict[str, float] | None = None
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        warm = folder / "warm.csv"  # compile (or load) every kernel outside the timing
        write_vendor_csv(warm, *day_surface(0.1, RATE))
        _analyze(warm, folder / "out-warm", "--chunk", "120", "--viewer", "none")
        for hours in HOURS:
            log = folder / f"log-{hours:g}h.csv"
            write_vendor_csv(log, *day_surface(hours, RATE))
            size = log.stat().st_size
            run = _analyze(log, folder / f"out-{hours:g}h", "--chunk", CHUNK, "--viewer", "none")
            samples = json.loads((folder / f"out-{hours:g}h" / "summary.json").read_text())["samples"]
            run.update(samples=samples, csv_mb=size / 1e6)
            runs[hours] = run
            print(f"{hours:6g} h: {samples:>10d} samples, CSV {size / 1e6:7.0f} MB: {run['seconds']:7.1f} s, "
                  f"peak {run['peak_mb']:6.0f} MB, {samples / run['cpu_seconds'] / 1e6:.2f} M samples per CPU second",
                  flush=True)
            if hours == 24:
                whole = _analyze(log, folder / "out-whole", "--chunk", "off", "--viewer", "none")
                print(f"  the same log whole (--chunk off): {whole['seconds']:.1f} s, peak {whole['peak_mb']:.0f} MB",
                      flush=True)
            for path in folder.glob(f"out-{hours:g}h/*"):
                path.unlink()
            log.unlink()
    longest, base = runs[max(HOURS)], runs.get(24.0, runs[min(HOURS)])
    result = {
        "bench": "longlog",
        "baseline": f"drillscope analyze --chunk {CHUNK} --viewer none of the "
                    f"{24 if 24.0 in runs else min(HOURS):g} h log, same run",
        "ratio": round(longest["peak_mb"] / base["peak_mb"], 3),
        "chunk_s": float(CHUNK),
        "runs": [{"hours": h, "samples": r["samples"], "csv_mb": round(r["csv_mb"]), "seconds": round(r["seconds"], 1),
                  "cpu_seconds": round(r["cpu_seconds"], 1), "peak_mb": round(r["peak_mb"]),
                  "samples_per_cpu_second": round(r["samples"] / r["cpu_seconds"])} for h, r in runs.items()],
    }
    if whole is not None:
        result["whole_24h"] = {"seconds": round(whole["seconds"], 1), "peak_mb": round(whole["peak_mb"])}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
