"""Benchmark: the post-well report (drillscope.report) of a 24 h, 100 Hz analysis.

The log is the pi preset run for 24 h at 100 Hz (bench/_daylog.py), built in memory as a
reader builds it (``drillscope.io.qc.finish``: gaps, rotating segments, warnings), with a
20-minute stop (from 06:00: surface speed and torque are sensor noise about zero) and a
2-minute gap (from 12:00: 12 000 rows removed), so 8.628 million samples. It is analysed
once (``analyze`` and ``summary``, timed on their own, for context). The measurements:

* ``render_report`` of that analysis: the first call in the process (matplotlib and its
  fonts imported inside it, as ``drillscope analyze --report`` sees it) and a second call;
  the page size;
* ``load_result`` of a folder written by ``write_outputs(analysis, folder, extras=())``
  (the load only; the write is not timed), and the parquet table's size; a table longer
  than ``THIN_ROWS`` (4 million rows, as the day's is) is thinned for plotting as it is
  read (drillscope.report.results.thin_rows), and the rows it keeps are checked to be the
  table's own, in order;
* the 150 s sample log ``sample_logs/stick_slip.mcap`` (``run.read_log``, analysed,
  then ``render_report`` timed once; its page size).

The baseline, in the same run, is the report's speed figure drawn at full resolution
without the envelope: a matplotlib ``Figure`` on the Agg canvas at the report's size
(12 × 5 in, saved at 150 dpi), ``ax.plot`` of the whole surface speed and bit speed
(8.6 million samples each) and ``fill_between`` of the whole ±2σ band, saved as PNG.
``--lines-only`` leaves the band out of the baseline. ratio = baseline seconds / the
first render's seconds (a report is rendered once per process).

Other work on the machine slows every figure: the load average (1 min) before and after
is printed.

Run: ``python bench/report.py [HOURS] [--lines-only]``. The last line is one JSON object.
"""

from __future__ import annotations

import io
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _daylog import day_surface

ARGS = [a for a in sys.argv[1:] if not a.startswith("--")]
HOURS = float(ARGS[0]) if ARGS else 24.0
LINES_ONLY = "--lines-only" in sys.argv[1:]
RATE = 100.0
STOP = (6 * 3600.0, 20 * 60.0)  # start, length [s]
GAP = (12 * 3600.0, 2 * 60.0)
SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "stick_slip.mcap"


def _log(hours: float, events: bool = True):  # type: ignore[no-untyped-def]
    """The day log with the stop and the gap (when they fit in ``hours``)."""
    from drillscope.io.log import Channel, Log
    from drillscope.io.qc import finish
    from drillscope.sim.scenario import load_preset

    t, speed, torque = day_surface(hours, RATE)
    noise = load_preset("pi").noise
    if events and t[-1] > STOP[0] + STOP[1]:
        a, b = np.searchsorted(t, [STOP[0], STOP[0] + STOP[1]])
        rng = np.random.default_rng(2)
        speed[a:b] = rng.normal(0.0, noise.speed, b - a)
        torque[a:b] = rng.normal(0.0, noise.torque, b - a)
    if events and t[-1] > GAP[0] + GAP[1]:
        keep = (t < GAP[0]) | (t >= GAP[0] + GAP[1])
        t, speed, torque = t[keep], speed[keep], torque[keep]
    log = Log(time=t, source=f"pi, {hours:g} h", reader="bench",
              channels={"surface_speed": Channel(speed, "rad/s", "", "rad/s"),
                        "surface_torque": Channel(torque, "N·m", "", "N·m")})
    return finish(log)


def _baseline(est, lines_only: bool) -> float:  # type: ignore[no-untyped-def]
    """Seconds to draw and save the speed figure at full resolution (no envelope)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from drillscope.report import _SAVE_DPI, _SHOW_DPI, _WIDTH_IN

    t0 = time.perf_counter()
    t = est["time_s"]
    bit, std, surface = est["bit_speed"], est["bit_speed_std"], est["surface_speed"]
    fig = Figure(figsize=(_WIDTH_IN, 5.0), dpi=_SHOW_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if not lines_only:
        ax.fill_between(t, bit - 2 * std, bit + 2 * std, color="#9ecae1", alpha=0.55, linewidth=0)
    ax.plot(t, surface, color="#444444", linewidth=0.8)
    ax.plot(t, bit, color="#08519c", linewidth=0.9)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=_SAVE_DPI, metadata={"Software": None})
    return time.perf_counter() - t0


def main() -> dict[str, object]:
    from drillscope.pipeline.analysis import analyze, summary
    from drillscope.pipeline.folder import write_outputs
    from drillscope.pipeline.run import ReadOptions, read_log
    from drillscope.report import _COLUMNS, Result, load_result, render_report
    from drillscope.report.results import THIN_BINS, THIN_ROWS

    load_before = os.getloadavg()
    t0 = time.perf_counter()
    log = _log(HOURS)
    n = len(log)
    build_s = time.perf_counter() - t0
    analyze(_log(0.05, events=False))  # load the compiled kernels outside the timing
    t0 = time.perf_counter()
    analysis = analyze(log)
    doc = summary(analysis)
    analysis_s = time.perf_counter() - t0
    windows = doc["windows"]
    labels = {w["severity"] for w in windows}
    assert "matplotlib" not in sys.modules, "matplotlib imported before the first render"

    result = Result(doc, analysis.estimates.columns, "day")
    t0 = time.perf_counter()
    page = render_report([result])
    first_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    page2 = render_report([result])
    second_s = time.perf_counter() - t0
    assert page2 == page, "the same input gave another page"
    page_kb = len(page.encode("utf-8")) / 1e3

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "day"
        write_outputs(analysis, folder, extras=())
        table_mb = (folder / "estimates.parquet").stat().st_size / 1e6
        t0 = time.perf_counter()
        loaded = load_result(folder)
        load_s = time.perf_counter() - t0
        # a table longer than THIN_ROWS is thinned for plotting as it is read (the rows that
        # hold each time bin's extremes): fewer rows, all of them rows of the table, in order
        loaded_rows = loaded.estimates["time_s"].size
        if n > THIN_ROWS:
            t_all, t_loaded = analysis.estimates.columns["time_s"], loaded.estimates["time_s"]
            at = np.searchsorted(t_all, t_loaded)
            assert (THIN_BINS <= loaded_rows < n and np.all(np.diff(t_loaded) > 0)
                    and np.array_equal(t_all[at], t_loaded))
            assert np.array_equal(loaded.estimates["bit_speed"], analysis.estimates.columns["bit_speed"][at])
        else:
            assert loaded_rows == n
        del loaded

    sample = read_log(SAMPLE, ReadOptions())
    sample_analysis = analyze(sample)
    sample_result = Result(summary(sample_analysis), sample_analysis.estimates.columns, SAMPLE.stem)
    t0 = time.perf_counter()
    sample_page = render_report([sample_result])
    sample_s = time.perf_counter() - t0
    sample_kb = len(sample_page.encode("utf-8")) / 1e3

    baseline_s = _baseline(analysis.estimates.columns, LINES_ONLY)
    load_after = os.getloadavg()
    baseline_name = ("the same speed figure at full resolution, no envelope: matplotlib Figure + Agg, ax.plot of "
                     f"surface and bit speed ({n} samples each)"
                     + ("" if LINES_ONLY else " and fill_between of the +-2 sigma band")
                     + ", saved as PNG at 12 x 5 in, 150 dpi")

    print(f"{HOURS:g} h at {RATE:g} Hz with a {STOP[1] / 60:g}-minute stop and a {GAP[1] / 60:g}-minute gap: "
          f"{n} samples (built in {build_s:.1f} s); {len(windows)} windows of {doc['detector']['window_s']:g} s "
          f"({', '.join(sorted(labels))}); analysis (untimed below) {analysis_s:.2f} s")
    print(f"{'run':64s} {'seconds':>9s}")
    for name, s in (("render_report, first call in the process", first_s),
                    ("render_report, second call", second_s),
                    ("load_result of the output folder (load only)", load_s),
                    (f"render_report of {SAMPLE.name} (150 s)", sample_s),
                    (f"baseline: speed figure at full resolution{' (lines only)' if LINES_ONLY else ''}",
                     baseline_s)):
        print(f"{name:64s} {s:9.2f}")
    print(f"envelope: {_COLUMNS} pixel columns across the full-width figures")
    print(f"page {page_kb:.0f} kB; estimates.parquet {table_mb:.0f} MB ({loaded_rows} of its {n} rows loaded); "
          f"{SAMPLE.name} page {sample_kb:.0f} kB")
    print(f"ratio (baseline / first render) {baseline_s / first_s:.1f}")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} cores")
    out = {
        "bench": "report",
        "baseline": baseline_name,
        "ratio": round(baseline_s / first_s, 1),
        "render_first_s": round(first_s, 2),
        "render_second_s": round(second_s, 2),
        "ratio_second": round(baseline_s / second_s, 1),
        "page_kb": round(page_kb),
        "load_result_s": round(load_s, 2),
        "parquet_mb": round(table_mb),
        "loaded_rows": loaded_rows,
        "baseline_s": round(baseline_s, 2),
        "baseline_band": not LINES_ONLY,
        "samples": n,
        "windows": len(windows),
        "window_s": doc["detector"]["window_s"],
        "columns": _COLUMNS,
        "analysis_s": round(analysis_s, 2),
        "sample_render_s": round(sample_s, 2),
        "sample_page_kb": round(sample_kb),
        "load_1min": [round(load_before[0], 2), round(load_after[0], 2)],
        "cores": os.cpu_count(),
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
