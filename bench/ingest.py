"""Benchmark: reading a 24 h, 100 Hz log (8.64 million rows or messages per channel).

The log is the pi preset run for 24 h at 100 Hz (bench/_daylog.py). CSV: a vendor-style export
(``TIME (s),TD_RPM (rpm),TQ (kft.lbf),HKLD (klbf)``), read by drillscope's reader (units,
quality control included) against plain ``pandas.read_csv`` with the pyarrow engine (and the
C engine, for information). MCAP: drillscope's layout (surface topic), read by the bulk path
against the mcap library's ``iter_decoded_messages`` with the ROS 2 decoder, timed on the
first 300 000 messages and scaled per message (the whole file would take minutes). Each
reader runs in its own process (imports done, and drillscope's compiled kernels loaded by
reading two sample logs, before the clock starts) and reports its own peak resident memory
(VmHWM). The CSV readers run ``CSV_REPEATS`` times each, taking turns, and each one's best
time counts (the machine is shared: a single run can be slowed by someone else's work).

Run: ``python bench/ingest.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _daylog import make_day_logs

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0
RATE = 100.0
BASELINE_MESSAGES = 300_000
CSV_REPEATS = 3

_CHILD = r"""
import json, sys, time
import pandas as pd
from drillscope.formats import plugins, reader_for
from drillscope.units import si_factor
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
plugins(); si_factor("rpm", "rad/s", "warm-up")  # imports and registries outside the timing
kind, path = sys.argv[1], sys.argv[2]
if kind == "drillscope":  # load the compiled kernels from numba's cache outside the timing
    from pathlib import Path
    samples = Path(sys.argv[3])
    for sample in ("recorder_1hz.csv", "stick_slip.mcap"):
        reader_for(samples / sample).read(samples / sample)
t0 = time.perf_counter()
if kind == "drillscope":
    n = len(reader_for(path).read(path))
elif kind == "pandas-pyarrow":
    n = len(pd.read_csv(path, engine="pyarrow"))
elif kind == "pandas-c":
    n = len(pd.read_csv(path, engine="c"))
elif kind == "mcap-decoded":
    limit = int(sys.argv[3]); n = 0
    with open(path, "rb") as f:
        for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            n += 1
            if n >= limit:
                break
seconds = time.perf_counter() - t0
peak = [int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM")][0] / 1024
print(json.dumps({"n": n, "seconds": seconds, "peak_mb": peak}))
"""


def _run(*args: str) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _best_csv_runs(csv: Path, samples: str) -> dict[str, dict[str, float]]:
    """Each CSV reader's fastest of :data:`CSV_REPEATS` runs, the readers taking turns."""
    kinds = {"drillscope": (str(csv), samples), "pandas-pyarrow": (str(csv),), "pandas-c": (str(csv),)}
    runs: dict[str, list[dict[str, float]]] = {kind: [] for kind in kinds}
    for _ in range(CSV_REPEATS):
        for kind, args in kinds.items():
            runs[kind].append(_run(kind, *args))
    for kind, results in runs.items():
        print(f"{kind}: " + ", ".join(f"{r['seconds']:.2f}" for r in results) + " s")
    return {kind: min(results, key=lambda r: r["seconds"]) for kind, results in runs.items()}


def main() -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        csv, mcap, n = make_day_logs(Path(tmp), HOURS, RATE)
        made = time.perf_counter() - t0
        print(f"{HOURS:g} h at {RATE:g} Hz: {n} rows; CSV {csv.stat().st_size / 1e6:.0f} MB, "
              f"MCAP {mcap.stat().st_size / 1e6:.0f} MB (made in {made:.0f} s)")
        samples = str(Path(__file__).resolve().parents[1] / "sample_logs")
        _run("drillscope", str(csv), samples)  # compile and cache numba kernels outside the timing
        best = _best_csv_runs(csv, samples)
        csv_ours, csv_pa, csv_c = best["drillscope"], best["pandas-pyarrow"], best["pandas-c"]
        mcap_ours = _run("drillscope", str(mcap), samples)
        mcap_base = _run("mcap-decoded", str(mcap), str(BASELINE_MESSAGES))
    rate = {k: v["n"] / v["seconds"] for k, v in
            {"csv_ours": csv_ours, "csv_pa": csv_pa, "csv_c": csv_c, "mcap_ours": mcap_ours, "mcap_base": mcap_base}.items()}
    rows = [
        (f"CSV drillscope reader (units + QC), best of {CSV_REPEATS}", csv_ours, rate["csv_ours"], "rows/s"),
        (f"CSV pandas.read_csv engine=pyarrow, best of {CSV_REPEATS}", csv_pa, rate["csv_pa"], "rows/s"),
        (f"CSV pandas.read_csv engine=c, best of {CSV_REPEATS}", csv_c, rate["csv_c"], "rows/s"),
        ("MCAP drillscope bulk path", mcap_ours, rate["mcap_ours"], "msg/s"),
        (f"MCAP iter_decoded_messages (first {BASELINE_MESSAGES})", mcap_base, rate["mcap_base"], "msg/s"),
    ]
    print(f"{'reader':48s} {'seconds':>9s} {'rate':>14s} {'peak MB':>9s}")
    for name, r, v, unit in rows:
        print(f"{name:48s} {r['seconds']:9.2f} {v:10.3g} {unit:6s} {r['peak_mb']:7.0f}")
    result = {
        "bench": "ingest",
        "baseline": "pandas.read_csv(engine='pyarrow') for CSV; mcap iter_decoded_messages (ROS 2 decoder) for MCAP",
        "ratio": round(rate["csv_ours"] / rate["csv_pa"], 2),
        "csv_ratio_vs_pandas_pyarrow": round(rate["csv_ours"] / rate["csv_pa"], 2),
        "mcap_ratio_vs_iter_decoded": round(rate["mcap_ours"] / rate["mcap_base"], 1),
        "rows": n,
        "csv_best_of": CSV_REPEATS,
        "csv_rows_per_s": round(rate["csv_ours"]),
        "pandas_pyarrow_rows_per_s": round(rate["csv_pa"]),
        "mcap_messages_per_s": round(rate["mcap_ours"]),
        "iter_decoded_messages_per_s": round(rate["mcap_base"]),
        "csv_peak_mb": round(csv_ours["peak_mb"]),
        "mcap_peak_mb": round(mcap_ours["peak_mb"]),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
