"""Benchmark: ``drillscope analyze`` end to end on a 24 h, 100 Hz log, CSV and MCAP.

The log is the pi preset run for 24 h at 100 Hz (8.64 million samples), written as a
vendor-style CSV and as MCAP (bench/_daylog.py). ``drillscope analyze`` runs as a user
runs it, in its own process (``python -m drillscope.cli analyze FILE --out DIR --quiet``):
read, units and quality control, sensor noise, filter and smoother, detection, and the
summary, parquet table, report and (no display: ``--viewer auto`` saves) rerun recording
written; once more on the CSV with ``--viewer none --no-report`` (the analysis alone). Its wall time is measured around the process (Python
start-up, imports and the numba cache load included) and its peak resident memory from
the operating system (``ru_maxrss`` of the child). Baselines, each in its own process:
plain ``pandas.read_csv`` of the CSV (default C engine; the pyarrow engine for
information), and the mcap library's ``iter_messages`` (undecoded) on the MCAP, timed on
the first 500 000 messages and scaled per message (the whole file takes about two minutes).

Run: ``python bench/analyze.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _daylog import make_day_logs

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0
RATE = 100.0
MCAP_MESSAGES = 500_000

_BASELINE = r"""
import json, sys, time
kind, path = sys.argv[1], sys.argv[2]
if kind.startswith("pandas"):
    import pandas as pd
    t0 = time.perf_counter()
    n = len(pd.read_csv(path, engine="pyarrow" if kind == "pandas-pyarrow" else "c"))
else:
    from mcap.reader import make_reader
    limit = int(sys.argv[3]); n = 0
    t0 = time.perf_counter()
    with open(path, "rb") as f:
        for _ in make_reader(f).iter_messages():
            n += 1
            if n >= limit:
                break
print(json.dumps({"n": n, "seconds": time.perf_counter() - t0}))
"""


_WRAP = r"""
import json, resource, subprocess, sys, time
t0 = time.perf_counter()
subprocess.run([sys.executable, "-m", "drillscope.cli", "analyze", *sys.argv[1:]], check=True)
seconds = time.perf_counter() - t0
print(json.dumps({"seconds": seconds, "peak_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""


def _analyze(path: Path, out: Path, *options: str) -> dict[str, float]:
    """Wall time and peak memory of one ``drillscope analyze`` process (measured by a small
    wrapper process, so that each run's peak is its own)."""
    done = subprocess.run([sys.executable, "-c", _WRAP, str(path), "--out", str(out), "--quiet", "--force", *options],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _baseline(kind: str, path: Path) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", _BASELINE, kind, str(path), str(MCAP_MESSAGES)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        csv, mcap, n = make_day_logs(folder, HOURS, RATE)
        print(f"{HOURS:g} h at {RATE:g} Hz: {n} samples; CSV {csv.stat().st_size / 1e6:.0f} MB, "
              f"MCAP {mcap.stat().st_size / 1e6:.0f} MB")
        # compile (or load) every kernel outside the timing, on 3 minutes of the same files
        (folder / "small").mkdir()
        for small in make_day_logs(folder / "small", 0.05, RATE)[:2]:
            _analyze(small, folder / "warm")
        csv_run = _analyze(csv, folder / "out-csv")
        mcap_run = _analyze(mcap, folder / "out-mcap")
        core_run = _analyze(csv, folder / "out-core", "--viewer", "none", "--no-report")
        pandas_c = _baseline("pandas-c", csv)
        pandas_pa = _baseline("pandas-pyarrow", csv)
        mcap_read = _baseline("mcap", mcap)
        summary = json.loads((folder / "out-csv" / "summary.json").read_text())
    mcap_scaled = mcap_read["seconds"] * n / mcap_read["n"]
    rows = [
        ("drillscope analyze day.csv (end to end)", csv_run["seconds"], f"{csv_run['peak_mb']:.0f} MB"),
        ("drillscope analyze day.mcap (end to end)", mcap_run["seconds"], f"{mcap_run['peak_mb']:.0f} MB"),
        ("drillscope analyze day.csv --viewer none --no-report", core_run["seconds"], f"{core_run['peak_mb']:.0f} MB"),
        ("pandas.read_csv, C engine (baseline)", pandas_c["seconds"], ""),
        ("pandas.read_csv, pyarrow engine", pandas_pa["seconds"], ""),
        (f"mcap iter_messages (baseline, first {MCAP_MESSAGES}, scaled)", mcap_scaled, ""),
    ]
    print(f"{'run':60s} {'seconds':>9s} {'peak memory':>12s}")
    for name, seconds, peak in rows:
        print(f"{name:60s} {seconds:9.2f} {peak:>12s}")
    print(f"result: {len(summary['windows'])} windows of {summary['detector']['window_s']:g} s, overall "
          f"{summary['overall']['severity']}, period {summary['period_s']:.2f} s")
    result = {
        "bench": "analyze",
        "baseline": "plain pandas.read_csv (C engine) of the same CSV; mcap iter_messages of the same MCAP",
        "ratio": round(csv_run["seconds"] / pandas_c["seconds"], 2),
        "csv_seconds": round(csv_run["seconds"], 2),
        "csv_peak_mb": round(csv_run["peak_mb"]),
        "pandas_c_seconds": round(pandas_c["seconds"], 2),
        "pandas_pyarrow_seconds": round(pandas_pa["seconds"], 2),
        "csv_core_seconds": round(core_run["seconds"], 2),
        "csv_core_peak_mb": round(core_run["peak_mb"]),
        "core_ratio": round(core_run["seconds"] / pandas_c["seconds"], 2),
        "mcap_seconds": round(mcap_run["seconds"], 2),
        "mcap_peak_mb": round(mcap_run["peak_mb"]),
        "mcap_read_seconds_scaled": round(mcap_scaled, 1),
        "mcap_ratio": round(mcap_run["seconds"] / mcap_scaled, 3),
        "samples": n,
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
