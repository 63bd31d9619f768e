"""Benchmark: a 400-point stick-slip map (20 set-points × 20 WOB values, 150 s runs) on 2 cores.

The sweep is the ``pi`` preset (PI at 100 Hz output, started from rest) over set-points of
4 to 30 rad/s and weights on bit of 100 to 400 kN, classified over its last 60 s
(drillscope.sim.sweep's default). It runs as ``drillscope simulate sweep`` runs it:
``run_sweep(spec, jobs=2)``, one pool task per point on a local forkserver pool, the pool's
start-up included in the wall time. The baseline, in the same run, is the same 400 points
one after another in this process (``jobs=1``), each point's end time-stamped, which also
gives the per-point cost and its spread (points where the collar whirls against the borehole wall
take up to a hundred times the steps of the others). Both tables must be identical. Writing
the results (CSV, JSON, the map) is timed apart.

Other work on the machine slows both runs: the load average before and after is printed.

Options (docs/sweep.md's other maps and tables; the default run is the one above):
``--start base|rest|steady`` (SweepSpec.start), ``--skip S`` (seconds left out of the
classification) and ``--duration D`` (seconds per run; ``--skip`` defaults to 60 % of it).
Every run also prints the map's figures (``map: {...}``, the line before the last): the
classes, the points above ``none`` without a period, the lowest set-point at and above
which a WOB column is all ``none`` (the boundary), the period and stick fraction of the
oscillating cells just below it, the cells around the pi operating point, the slowest
point's accepted and rejected steps (simulated again), and the swing index of the corner
point (highest set-point and WOB) in successive 30 s windows of its whole run.

Run: ``python bench/sweep.py [POINTS_PER_AXIS] [--start S] [--skip S] [--duration D]``.
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from drillscope.detect.metrics import classify_bit_speed
from drillscope.pipeline.sweeprun import run_sweep, write_sweep
from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate
from drillscope.sim.sweep import SweepSpec, point_scenario

_parser = argparse.ArgumentParser(description="Benchmark of a pi stick-slip map.")
_parser.add_argument("per_axis", nargs="?", type=int, default=20)
_parser.add_argument("--start", default="base", choices=("base", "rest", "steady"))
_parser.add_argument("--skip", type=float, default=None)
_parser.add_argument("--duration", type=float, default=None)
ARGS = _parser.parse_args()
PER_AXIS = ARGS.per_axis
DEFAULT = ARGS.start == "base" and ARGS.skip is None and ARGS.duration is None
JOBS = 2
GOAL_S = 60.0
WINDOW_S = 30.0  # the corner point's swing-index windows


def _spec() -> SweepSpec:
    base = load_preset("pi")
    if ARGS.duration is not None:
        base = base.with_(duration=ARGS.duration)
    return SweepSpec(base, {"setpoint": np.linspace(4.0, 30.0, PER_AXIS),
                            "wob": np.linspace(1.0e5, 4.0e5, PER_AXIS)},
                     skip=ARGS.skip, start=ARGS.start, name="pi-envelope")


def _span(values) -> list[float] | None:  # type: ignore[no-untyped-def]
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return [round(float(v.min()), 2), round(float(v.max()), 2)] if v.size else None


def _map_figures(spec: SweepSpec, result) -> dict[str, object]:  # type: ignore[no-untyped-def]
    """The map's figures that docs/sweep.md quotes (module docstring)."""
    sp, wob = spec.axes["setpoint"], spec.axes["wob"]
    sev = result.grid("severity").astype(str)
    period, stick = result.grid("period_s").astype(float), result.grid("stick_fraction").astype(float)
    table = result.table
    oscillating = (table["severity"] != "none") & (table["status"] == "ok")
    boundary, below = [], []
    for j in range(wob.size):
        i = sp.size
        while i > 0 and sev[i - 1, j] == "none":
            i -= 1
        boundary.append(None if i == sp.size else round(float(sp[i]), 2))
        if 0 < i and sev[i - 1, j] != "none":
            below.append((i - 1, j))
    low = [(i, j) for i in range(min(2, sp.size)) for j in range(wob.size) if wob[j] > 2.5e5 and sev[i, j] != "none"]
    op_sp, op_wob = spec.base.controller.setpoint, spec.base.string.wob
    ia, ja = int(np.searchsorted(sp, op_sp)), int(np.searchsorted(wob, op_wob))
    near = [(i, j) for i in (ia - 1, ia) for j in (ja - 1, ja) if 0 <= i < sp.size and 0 <= j < wob.size]
    slowest = int(table["steps"].to_numpy().argmax())
    tr = simulate(point_scenario(spec, slowest)).trajectory
    corner = simulate(point_scenario(spec, spec.size - 1)).trajectory
    ssi = []
    for a in np.arange(0.0, corner.t[-1] - 1e-9, WINDOW_S):
        keep = (corner.t >= a) & (corner.t < a + WINDOW_S)
        value = classify_bit_speed(corner.t[keep], corner.states[keep, 7])["ssi"]
        ssi.append(round(value, 2) if math.isfinite(value) else None)  # None: no positive mean speed
    return {
        "start": spec.start, "skip_s": spec.skip_s, "span_s": spec.base.duration - spec.skip_s,
        "severity_count": result.severity_count(),
        "no_period": int((oscillating & ~np.isfinite(table["period_s"].astype(float))).sum()),
        "natural_period_s": round(float(table["natural_period_s"].iloc[0]), 2),
        "wob_kn": [round(w / 1e3) for w in wob],
        "boundary_setpoint": boundary,
        "boundary_rpm": [None if b is None else round(b * 60 / (2 * math.pi)) for b in boundary],
        "below_boundary_period_s": _span([period[c] for c in below]),
        "below_boundary_stick_fraction": _span([stick[c] for c in below]),
        "lowest_2_setpoints_wob_above_250kn_period_s": _span([period[c] for c in low]),
        "corner_low_setpoint_high_wob_stick_fraction": round(float(stick[0, -1]), 2),
        "period_s_all_oscillating": _span(table["period_s"][oscillating]),
        "operating_point": [op_sp, op_wob],
        "operating_neighbours": [[round(float(sp[i]), 2), round(float(wob[j]) / 1e3), sev[i, j],
                                  None if not np.isfinite(period[i, j]) else round(float(period[i, j]), 2)]
                                 for i, j in near],
        "slowest_point": [round(float(table["setpoint"].iloc[slowest]), 2),
                          round(float(table["wob"].iloc[slowest]) / 1e3),
                          int(tr.steps), int(tr.rejected)],
        "corner_ssi_windows": {"window_s": WINDOW_S, "setpoint": float(sp[-1]), "wob_kn": round(wob[-1] / 1e3),
                               "ssi": ssi},
    }


def _serial(spec: SweepSpec) -> tuple[float, np.ndarray, object]:
    """The whole sweep in this process (jobs=1): total and per-point seconds (the points run
    one after another, each reported as it ends), and the result."""
    stamps = []
    t0 = time.perf_counter()
    result = run_sweep(spec, jobs=1, on_done=lambda outcome: stamps.append(time.perf_counter()))
    total = time.perf_counter() - t0
    return total, np.diff(np.concatenate([[t0], stamps])), result


def _classify_share(spec: SweepSpec, sample: int = 20) -> tuple[float, float]:
    """Mean simulation and classification time [s] of a few points spread over the grid."""
    sims, classes = [], []
    for i in np.linspace(0, spec.size - 1, sample).astype(int):
        a = time.perf_counter()
        tr = simulate(point_scenario(spec, int(i))).trajectory
        b = time.perf_counter()
        keep = tr.t >= spec.skip_s
        classify_bit_speed(tr.t[keep], tr.states[keep, 7], tr.states[keep, 4])
        classes.append(time.perf_counter() - b)
        sims.append(b - a)
    return float(np.mean(sims)), float(np.mean(classes))


def main() -> dict[str, object]:
    spec = _spec()
    cores = len(os.sched_getaffinity(0))
    # compile (or load) the kernels outside the timing
    run_sweep(SweepSpec(spec.base.with_(duration=2.0), {"setpoint": [11.6]}, skip=1.0, start=spec.start), jobs=1)
    load_before = os.getloadavg()

    t0 = time.perf_counter()
    result = run_sweep(spec, jobs=JOBS)
    wall = time.perf_counter() - t0
    load_mid = os.getloadavg()

    serial_s, each, serial = _serial(spec)
    sim_s, class_s = _classify_share(spec)
    load_after = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        a = time.perf_counter()
        write_sweep(result, Path(tmp) / "sweep")
        write_s = time.perf_counter() - a
    same = serial.table.equals(result.table)
    figures = _map_figures(spec, result)

    n = spec.size
    counts = result.severity_count()
    print(f"{n} points ({PER_AXIS} set-points 4-30 rad/s × {PER_AXIS} WOB 100-400 kN), {spec.base.duration:g} s "
          f"runs at {spec.base.output_rate:g} Hz, start {spec.start}, classified after {spec.skip_s:g} s; "
          f"{cores} cores")
    print(f"load average before {load_before[0]:.2f}, after the parallel run {load_mid[0]:.2f}, "
          f"at the end {load_after[0]:.2f}")
    print(f"jobs={JOBS}: {wall:.2f} s wall, {n / wall:.1f} points/s ({1e3 * wall / n:.1f} ms per point)")
    print(f"serial, one process: {serial_s:.2f} s, {n / serial_s:.1f} points/s; per point mean "
          f"{1e3 * each.mean():.1f} ms, median {1e3 * np.median(each):.1f} ms, max {1e3 * each.max():.0f} ms")
    print(f"per point (20 spread over the grid): simulation {1e3 * sim_s:.1f} ms, classification "
          f"{1e3 * class_s:.2f} ms")
    print(f"speed-up {serial_s / wall:.2f} on {JOBS} workers; writing CSV, JSON and map {write_s:.2f} s")
    print(f"classes: {counts}; tables of the parallel and serial runs identical: {same}")
    print(f"goal: {n} points in under {GOAL_S:g} s on {JOBS} cores: {'met' if wall < GOAL_S else 'MISSED'}")
    out = {
        "bench": "sweep",
        "baseline": f"the same {n} points serially in one process (jobs=1)",
        "ratio": round(serial_s / wall, 2),
        "points": n,
        "duration_s": spec.base.duration,
        "output_rate_hz": spec.base.output_rate,
        "jobs": JOBS,
        "cores": cores,
        "wall_s": round(wall, 2),
        "points_per_s": round(n / wall, 1),
        "serial_s": round(serial_s, 2),
        "per_point_ms": round(1e3 * each.mean(), 2),
        "per_point_median_ms": round(1e3 * float(np.median(each)), 2),
        "per_point_max_ms": round(1e3 * float(each.max()), 1),
        "simulate_ms": round(1e3 * sim_s, 2),
        "classify_ms": round(1e3 * class_s, 3),
        "write_s": round(write_s, 2),
        "identical": bool(same),
        "severity_count": counts,
        "load_before": round(load_before[0], 2),
        "load_after": round(load_after[0], 2),
        "goal_s": GOAL_S,
        "meets_goal": wall < GOAL_S,
    }
    if not DEFAULT:  # the default run's last line stays as it was
        out.update({"start": spec.start, "skip_s": spec.skip_s})
    print("map: " + json.dumps(figures))
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
