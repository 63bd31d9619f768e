"""Benchmark: a 400-point stick-slip map (20 set-points × 20 WOB values, 150 s runs) on 2 cores.

The sweep is the ``pi`` preset (PI at 100 Hz output, started from rest) over set-points of
4 to 30 rad/s and weights on bit of 100 to 400 kN, classified over its last 60 s
(drillscope.sweep's default). It runs as ``drillscope simulate sweep`` runs it:
``run_sweep(spec, jobs=2)``, one pool task per point on a local forkserver pool, the pool's
start-up included in the wall time. The baseline, in the same run, is the same 400 points
one after another in this process (``jobs=1``), each point's end time-stamped, which also
gives the per-point cost and its spread (points where the collar whirls against the borehole wall
take up to a hundred times the steps of the others). Both tables must be identical. Writing
the results (CSV, JSON, the map) is timed apart.

Other work on the machine slows both runs: the load average before and after is printed.

Run: ``python bench/sweep.py [POINTS_PER_AXIS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from drillscope.scenario import load_preset
from drillscope.simulate import simulate
from drillscope.sweep import SweepSpec, classify_bit_speed, point_scenario, run_sweep, write_sweep

PER_AXIS = int(sys.argv[1]) if len(sys.argv) > 1 else 20
JOBS = 2
GOAL_S = 60.0


def _spec() -> SweepSpec:
    return SweepSpec(load_preset("pi"), {"setpoint": np.linspace(4.0, 30.0, PER_AXIS),
                                         "wob": np.linspace(1.0e5, 4.0e5, PER_AXIS)}, name="pi-envelope")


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
    run_sweep(SweepSpec(spec.base.with_(duration=2.0), {"setpoint": [11.6]}, skip=1.0), jobs=1)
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

    n = spec.size
    counts = result.severity_count()
    print(f"{n} points ({PER_AXIS} set-points 4-30 rad/s × {PER_AXIS} WOB 100-400 kN), {spec.base.duration:g} s "
          f"runs at {spec.base.output_rate:g} Hz from rest, classified after {spec.skip_s:g} s; {cores} cores")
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
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
