"""Benchmark: a 24 h, 100 Hz analysis logged to a rerun ``.rrd`` (drillscope.viewer).

The log is the pi preset run for 24 h at 100 Hz (8.64 million samples, speed and torque,
bench/_daylog.py), built in memory and analysed once (timed on its own, for context).
The measurement is what ``drillscope analyze --viewer save`` adds: ``open_stream("save")``,
``log_analysis`` and ``close_stream`` into a temporary folder, the file complete (footer
written) when the clock stops. It runs twice: the first run counts, as a command records
once per process (the second reuses memory pages the first had to fault in, and is
reported too); the machine is shared, so the load average is printed. rerun's import and a first small
recording happen before the clock starts. The file is checked afterwards from its manifest: every scalar entity holds
one row per sample. The peak resident memory of the process is read before and after
the recordings (the analysis sets the first).

The baseline is rerun's row-by-row API on the same entities and series (the same
grouping of series per entity, so the only difference is ``rr.log`` per sample against
``rr.send_columns`` of whole columns): ``set_time`` and one ``rr.log`` per entity per
sample for the first 20 000 samples into its own ``.rrd``, flushed, scaled per sample to
the whole log.

Run: ``python bench/rrd.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _daylog import day_surface

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0
RATE = 100.0
BASELINE_SAMPLES = 20_000
RUNS = 2


def _log(hours: float):  # type: ignore[no-untyped-def]
    from drillscope.io.log import Channel, Log
    from drillscope.io.qc import find_gaps

    t, speed, torque = day_surface(hours, RATE)
    return Log(time=t, source=f"pi, {hours:g} h", gaps=find_gaps(t),
               channels={"surface_speed": Channel(speed, "rad/s", "", "rad/s"),
                         "surface_torque": Channel(torque, "N·m", "", "N·m")})


def _peak_mb() -> float | None:
    """Peak resident memory of this process so far [MB] (Linux; None elsewhere)."""
    try:
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmHWM")) / 1024
    except (OSError, StopIteration):
        return None


def _record(analysis, doc, path: Path) -> float:  # type: ignore[no-untyped-def]
    from drillscope.viewer import close_stream, log_analysis, open_stream

    t0 = time.perf_counter()
    rec, _ = open_stream("save", application_id="drillscope-bench", recording_name=path.stem, save_path=path)
    log_analysis(rec, analysis, doc)
    close_stream(rec, "save")
    return time.perf_counter() - t0


def _contents(path: Path) -> dict[str, tuple[int, int]]:
    """Rows (from the file's manifest) and series (from its static names) of each scalar
    entity with a row per sample."""
    import rerun as rr

    store = rr.chunk.RrdReader(path).store()
    rows: dict[str, int] = {}
    for line in store.summary().splitlines():
        m = re.match(r"(\S+) rows=(\d+) static=False .*Scalars:scalars", line)
        if m and not m.group(1).startswith("/severity"):  # one row per window, not per sample
            rows[m.group(1)] = rows.get(m.group(1), 0) + int(m.group(2))
    names = {}
    for chunk in store.stream().filter(is_static=True, components="SeriesLines:names"):
        names[chunk.entity_path] = len(chunk.to_record_batch().column("SeriesLines:names")[0])
    return {e: (n, names.get(e, 1)) for e, n in rows.items()}


def _baseline(analysis, folder: Path, m: int) -> float:  # type: ignore[no-untyped-def]
    """Seconds for ``m`` samples of the same entities, one ``rr.log`` per entity per sample."""
    import rerun as rr

    est, log = analysis.estimates, analysis.log
    t = est["time_s"][:m]
    bit, bstd, fr, fstd = (est[c][:m] for c in ("bit_speed", "bit_speed_std", "friction_torque", "friction_torque_std"))
    rows = {
        "speed/surface": est["surface_speed"][:m, None],
        "speed/bit": np.column_stack([bit, bit - 2 * bstd, bit + 2 * bstd, est["bit_speed_filtered"][:m]]),
        "torque/surface": log["surface_torque"][:m, None],
        "torque/friction": np.column_stack([fr, fr - 2 * fstd, fr + 2 * fstd]),
    }
    rec = rr.RecordingStream("drillscope-bench-baseline", make_default=False)
    rec.save(folder / "baseline.rrd")
    t0 = time.perf_counter()
    for i in range(m):
        rec.set_time("time", duration=float(t[i]))
        for entity, values in rows.items():
            rec.log(entity, rr.Scalars(values[i]))
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def main() -> dict[str, object]:
    from drillscope.pipeline.analysis import analyze, summary

    t0 = time.perf_counter()
    log = _log(HOURS)
    n = len(log)
    print(f"{HOURS:g} h at {RATE:g} Hz: {n} samples (built in {time.perf_counter() - t0:.1f} s)")
    small = _log(0.05)
    analyze(small)  # load the compiled kernels outside the timing
    t0 = time.perf_counter()
    analysis = analyze(log)
    doc = summary(analysis)
    analysis_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    import rerun  # noqa: F401

    import_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        small_analysis = analyze(small)
        _record(small_analysis, summary(small_analysis), folder / "warm.rrd")  # first recording, untimed
        load_before = os.getloadavg()
        peak_before = _peak_mb()
        runs = []
        for i in range(RUNS):
            path = folder / f"day{i}.rrd"
            runs.append(_record(analysis, doc, path))
            size = path.stat().st_size
            contents = _contents(path)
            if i < RUNS - 1:
                path.unlink()
        load_after = os.getloadavg()
        peak_after = _peak_mb()
        baseline_m = _baseline(analysis, folder, BASELINE_SAMPLES)
    seconds = runs[0]  # a command records once per process: the first run is the one it sees
    assert contents and all(rows == n for rows, _ in contents.values()), contents
    series = sum(k for _, k in contents.values())
    baseline_s = baseline_m * n / BASELINE_SAMPLES
    print(f"analysis (estimate, detect, summary), untimed below: {analysis_s:.2f} s; import rerun: {import_s:.2f} s")
    print(f"{'run':62s} {'seconds':>9s}")
    for i, r in enumerate(runs):
        print(f"{f'open_stream(save) + log_analysis + close_stream, run {i + 1}':62s} {r:9.2f}")
    print(f"{f'baseline: rr.log per sample, {BASELINE_SAMPLES} samples scaled':62s} {baseline_s:9.2f}")
    print(f"entities: {', '.join(f'{e} ({k} series)' for e, (_, k) in sorted(contents.items()))}")
    print(f"{n} samples x {series} series = {n * series / 1e6:.1f} M values in {seconds:.2f} s: "
          f"{n * series / seconds / 1e6:.1f} M values/s, {n / seconds / 1e6:.2f} M samples/s; "
          f"file {size / 1e6:.0f} MB ({size / (n * series):.1f} bytes per value)")
    if peak_before is not None and peak_after is not None:
        print(f"peak resident memory {peak_before:.0f} MB after the analysis, {peak_after:.0f} MB after recording")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} cores")
    result = {
        "bench": "rerun",
        "baseline": f"rr.log per sample per entity (same entities), first {BASELINE_SAMPLES} samples scaled",
        "ratio": round(baseline_s / seconds, 1),
        "seconds": round(seconds, 2),
        "best_s": round(min(runs), 2),
        "runs_s": [round(r, 2) for r in runs],
        "baseline_seconds_scaled": round(baseline_s, 1),
        "samples": n,
        "series": series,
        "entities": len(contents),
        "values_per_s": round(n * series / seconds),
        "file_mb": round(size / 1e6),
        "analysis_s": round(analysis_s, 2),
        "import_rerun_s": round(import_s, 2),
        "peak_mb_before": None if peak_before is None else round(peak_before),
        "peak_mb_after": None if peak_after is None else round(peak_after),
        "load_1min": [round(load_before[0], 2), round(load_after[0], 2)],
        "cores": os.cpu_count(),
        "goal_s": 10.0,
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
