"""Benchmark: a whole well in one go, a month of an EDR export at 1 s (issue 26).

The log is a generated Pason-style EDR CSV export (``YYYY/MM/DD,HH:MM:SS,Hole Depth
(feet),...``): 32 channels at 1 s, 16 that drillscope maps (date, time, depths, block,
hook load, WOB, ``Convertible Torque (kft_lb)``, ``Top Drive RPM (RPM)``, ROP, pump output,
standpipe pressure, strokes, the return-flow paddle, ``On Bottom`` and ``In Slip``) and 16
it leaves out (gamma, gases, pits, temperatures, single pumps ...), -999.25 nulls in a few
cells and a daily 5-minute hook-load drop-out. It is a stand schedule, seeded: each stand
drilled at its own ROP (10 to 40 m/h) with stick-slip (a 6 s torque and RPM oscillation) on
about 40 % of them, then the pick-up, circulation, slips, connection and run back to
bottom of a connection, about 15 stands a day.

For 3, 10 and 30 days (``python bench/month.py [DAYS,...]``): ``drillscope analyze LOG``
as a user runs it (the whole path: summary, parquet table, report; ``--viewer none``), in
its own process, wall time and peak resident memory (``ru_maxrss`` of the child); and, in
the same run, the baseline: a pandas read (``engine="pyarrow"``) of the 16 columns
drillscope maps, in its own process too. With ``--chunk`` the analyses run with
``--chunk 3600`` as well. Printed: each run, the growth exponent of analyze's time from the
shortest to the longest log (least squares over log time against log length), and a last
line that is one JSON object (``bench``, ``baseline`` = the pandas read of the longest log
[s], ``ratio`` = analyze over it, ``cpu_ratio`` the same in CPU time (steadier on a shared
machine), ``exponent`` and ``cpu_exponent``, ``peak_mb``, ``runs``).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ARGS = [a for a in sys.argv[1:] if not a.startswith("--")]
DAYS = [float(d) for d in (ARGS[0] if ARGS else "3,10,30").split(",")]
CHUNKED = "--chunk" in sys.argv

#: (header, kind): the export's columns in order; kind is what the generator writes.
MAPPED = ["YYYY/MM/DD", "HH:MM:SS", "Hole Depth (feet)", "Bit Depth (feet)", "Block Height (feet)",
          "Hook Load (klbs)", "Weight on Bit (klbs)", "Convertible Torque (kft_lb)", "Top Drive RPM (RPM)",
          "Rate Of Penetration (ft_per_hr)", "Total Pump Output (gal_per_min)", "Standpipe Pressure (psi)",
          "Pump Total Strokes Rate (SPM)", "Flow (flow_percent)", "On Bottom (unitless)", "In Slip (unitless)"]
OTHERS = ["Gamma (api)", "Rig Gas (percent)", "Total Gas (percent)", "H2S (ppm)", "Pit Volume Active (bbl)",
          "Trip Tank Volume (bbl)", "Mud Temperature In (degF)", "Mud Temperature Out (degF)",
          "Mud Density In (ppg)", "Pump 1 SPM (SPM)", "Pump 2 SPM (SPM)", "Pump 3 SPM (SPM)",
          "Casing Pressure (psi)", "Differential Pressure (psi)", "Line Wear (ton_miles)", "Overpull (klbs)"]
FT = 0.3048

_WRAP = r"""
import json, resource, subprocess, sys, time
t0 = time.perf_counter()
subprocess.run(sys.argv[1:], check=True)
seconds = time.perf_counter() - t0
use = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"seconds": seconds, "cpu_seconds": use.ru_utime + use.ru_stime, "peak_mb": use.ru_maxrss / 1024}))
"""

_PANDAS = r"""
import sys
import pandas as pd
frame = pd.read_csv(sys.argv[1], usecols=sys.argv[2].split("|"), engine="pyarrow")
assert len(frame) > 0
"""


def _stand(rng: np.random.Generator, hole: float) -> tuple[dict[str, np.ndarray], float]:
    """One stand drilled and its connection, 1 s samples, SI-ish units converted below."""
    rop = rng.uniform(10, 40) / 3600  # [m/s]
    stroke = 28.0  # [m] of block travel drilled per stand
    n_drill = int(stroke / rop)
    stick = rng.random() < 0.4
    t = np.arange(n_drill)
    rpm = np.full(n_drill, rng.uniform(100, 160))
    torque = np.full(n_drill, rng.uniform(12, 20))  # [kft.lbf]
    if stick:
        phase = 2 * np.pi * t / rng.uniform(5, 8)
        rpm = np.maximum(rpm * (1 + 0.8 * np.sin(phase)), 0.0)
        torque = torque * (1 + 0.3 * np.sin(phase - 1.0))
    parts = {  # (samples, block from, block to, hook share, rpm, torque, pumps, on bottom, in slips)
        "drill": (n_drill, 30.0, 30.0 - stroke, "drill", rpm, torque, 1.0, 1.0, 0.0),
        "pick_up": (30, 2.0, 3.0, "hang", 60.0, 5.0, 1.0, 0.0, 0.0),
        "circulate": (120, 3.0, 3.0, "hang", 0.0, 0.0, 1.0, 0.0, 0.0),
        "pumps_off": (30, 3.0, 3.0, "hang", 0.0, 0.0, 0.0, 0.0, 0.0),
        "slips": (90, 3.0, 31.0, "slips", 0.0, 0.0, 0.0, 0.0, 1.0),
        "make_up": (60, 31.0, 31.0, "slips", 20.0, 2.0, 0.0, 0.0, 1.0),
        "pumps_on": (60, 31.0, 31.0, "hang", 0.0, 0.0, 1.0, 0.0, 0.0),
        "rotate": (60, 31.0, 31.0, "hang", 120.0, 8.0, 1.0, 0.0, 0.0),
        "lower": (30, 31.0, 30.0, "hang", 120.0, 8.0, 1.0, 0.0, 0.0),
    }
    string, block_weight, wob = 250.0 + hole / 100.0, 60.0, rng.uniform(15, 30)  # [klbf]
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("block", "hook", "wob", "rpm", "torque", "pumps", "on",
                                                         "slips", "bit", "hole", "rop")}
    bit = hole
    for n, b0, b1, hook, speed, tq, pumps, on, slips in parts.values():
        block = np.linspace(b0, b1, n)
        cols["block"].append(block)
        weight = {"drill": string - wob, "hang": string, "slips": block_weight}[hook]
        cols["hook"].append(np.full(n, weight))
        cols["wob"].append(np.full(n, wob if hook == "drill" else 0.0))
        cols["rpm"].append(np.broadcast_to(np.asarray(speed, float), (n,)).copy())
        cols["torque"].append(np.broadcast_to(np.asarray(tq, float), (n,)).copy())
        cols["pumps"].append(np.full(n, pumps))
        cols["on"].append(np.full(n, on))
        cols["slips"].append(np.full(n, slips))
        if hook == "drill":
            depth = bit + (b0 - block)
            cols["bit"].append(depth)
            cols["hole"].append(depth)
            cols["rop"].append(np.full(n, rop))
            bit = hole = float(depth[-1])
        else:
            moved = (b0 - block) if hook == "hang" else np.zeros(n)
            cols["bit"].append(bit + moved)
            cols["hole"].append(np.full(n, hole))
            cols["rop"].append(np.zeros(n))
            bit = float(bit + moved[-1])
    return {k: np.concatenate(v) for k, v in cols.items()}, hole


def write_export(path: Path, days: float, seed: int = 26) -> int:
    """The EDR export of ``days`` at 1 s (module notes), written a day at a time; its rows."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.csv as pacsv

    rng = np.random.default_rng(seed)
    total = int(round(days * 86400))
    start = np.datetime64("2026-03-01T00:00:00", "s")
    hole = 1500.0
    pending: dict[str, np.ndarray] = {}
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(",".join(MAPPED + OTHERS) + "\n")
    written = 0
    options = pacsv.WriteOptions(include_header=False, quoting_style="none")
    with open(path, "ab") as sink:
        while written < total:
            day = min(86400, total - written)
            while not pending or pending["block"].size < day:
                stand, hole = _stand(rng, hole)
                pending = stand if not pending else {k: np.concatenate((pending[k], stand[k])) for k in stand}
            cut = {k: v[:day] for k, v in pending.items()}
            pending = {k: v[day:] for k, v in pending.items()}
            n = day
            stamps = pa.array(start + np.arange(written, written + n).astype("timedelta64[s]"))
            hook = cut["hook"] + rng.normal(0, 0.8, n)
            hook[rng.integers(0, max(1, n - 300)):][:300] = -999.25  # a 5-minute drop-out each day
            pumps = cut["pumps"]
            flow = pumps * 600 + rng.normal(0, 3, n) * pumps
            values = {
                "Hole Depth (feet)": cut["hole"] / FT, "Bit Depth (feet)": cut["bit"] / FT,
                "Block Height (feet)": cut["block"] / FT + rng.normal(0, 0.02, n), "Hook Load (klbs)": hook,
                "Weight on Bit (klbs)": cut["wob"] + rng.normal(0, 0.3, n),
                "Convertible Torque (kft_lb)": cut["torque"] + rng.normal(0, 0.2, n),
                "Top Drive RPM (RPM)": np.maximum(cut["rpm"] + rng.normal(0, 1.0, n), 0),
                "Rate Of Penetration (ft_per_hr)": cut["rop"] * 3600 / FT, "Total Pump Output (gal_per_min)": flow,
                "Standpipe Pressure (psi)": pumps * 3000 + rng.normal(0, 10, n),
                "Pump Total Strokes Rate (SPM)": pumps * 120, "Flow (flow_percent)": pumps * 45 + rng.normal(0, 1, n),
                "On Bottom (unitless)": cut["on"], "In Slip (unitless)": cut["slips"],
            }
            for k, name in enumerate(OTHERS):
                x = 50 + 10 * k + rng.normal(0, 1 + k, n)
                x[rng.random(n) < 0.001] = -999.25
                values[name] = x
            columns = {"YYYY/MM/DD": pc.strftime(stamps, format="%Y/%m/%d"),
                       "HH:MM:SS": pc.strftime(stamps, format="%H:%M:%S")}
            columns.update({k: pa.array(np.round(v, 2)) for k, v in values.items()})
            pacsv.write_csv(pa.table(columns), sink, write_options=options)
            written += n
    return total


def _timed(*command: str) -> dict[str, float]:
    """Wall time, CPU time and peak memory of one child process."""
    done = subprocess.run([sys.executable, "-c", _WRAP, *command], capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{' '.join(command)} failed: {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _analyze(path: Path, out: Path, *options: str) -> dict[str, float]:
    return _timed(sys.executable, "-m", "drillscope.cli", "analyze", str(path), "--out", str(out), "--quiet", "--force",
                  "--viewer", "none", *options)


def _exponent(days: list[float], seconds: list[float]) -> float | None:
    """Slope of log(seconds) against log(days), least squares."""
    if len(days) < 2:
        return None
    x, y = np.log(days), np.log(seconds)
    return float(np.polyfit(x, y, 1)[0])


def main() -> dict[str, object]:
    runs: dict[str, dict[str, object]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        warm = folder / "warm.csv"  # compile (or load) every kernel outside the timing
        write_export(warm, 0.1)
        _analyze(warm, folder / "out-warm")
        for days in DAYS:
            log = folder / f"edr-{days:g}d.csv"
            t0 = time.perf_counter()
            rows = write_export(log, days)
            made = time.perf_counter() - t0
            run: dict[str, object] = {"rows": rows, "csv_mb": log.stat().st_size / 1e6, "generated_s": made}
            run["pandas"] = _timed(sys.executable, "-c", _PANDAS, str(log), "|".join(MAPPED))
            run["analyze"] = _analyze(log, folder / f"out-{days:g}d")
            summary = json.loads((folder / f"out-{days:g}d" / "summary.json").read_text())
            run["samples"] = summary.get("samples")
            run["stands"] = len(summary.get("stands") or [])
            run["summary_mb"] = (folder / f"out-{days:g}d" / "summary.json").stat().st_size / 1e6
            if CHUNKED:
                try:
                    run["analyze_chunked"] = _analyze(log, folder / f"out-{days:g}d-chunked", "--chunk", "3600")
                except SystemExit as exc:
                    run["analyze_chunked"] = {"error": str(exc)[-300:]}
            a, p = run["analyze"], run["pandas"]
            print(f"{days:g} days: {rows:,} rows, {run['csv_mb']:.0f} MB; analyze {a['seconds']:.1f} s, "
                  f"{a['peak_mb']:.0f} MB peak; pandas read {p['seconds']:.2f} s, {p['peak_mb']:.0f} MB; "
                  f"ratio {a['seconds'] / p['seconds']:.1f}", flush=True)
            runs[f"{days:g}"] = run
            log.unlink()
    longest = runs[f"{DAYS[-1]:g}"]
    exponent = _exponent(DAYS, [r["analyze"]["seconds"] for r in runs.values()])  # type: ignore[index]
    baseline = longest["pandas"]["seconds"]  # type: ignore[index]
    seconds = longest["analyze"]["seconds"]  # type: ignore[index]
    if exponent is not None:
        print(f"growth exponent of analyze's time, {DAYS[0]:g} to {DAYS[-1]:g} days: {exponent:.2f}")
    cpu = longest["analyze"]["cpu_seconds"] / longest["pandas"]["cpu_seconds"]  # type: ignore[index]
    cpu_exponent = _exponent(DAYS, [r["analyze"]["cpu_seconds"] for r in runs.values()])  # type: ignore[index]
    return {"bench": "month", "days": DAYS, "baseline": baseline, "seconds": seconds, "ratio": seconds / baseline,
            "cpu_ratio": cpu, "exponent": exponent, "cpu_exponent": cpu_exponent,
            "peak_mb": longest["analyze"]["peak_mb"],  # type: ignore[index]
            "runs": runs, "finite": all(math.isfinite(r["analyze"]["seconds"]) for r in runs.values())}  # type: ignore[index]


if __name__ == "__main__":
    print(json.dumps(main()))
