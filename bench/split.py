"""Benchmark: the filter and smoother split over two threads against the serial run, a day at 100 Hz.

The log is the pi preset run for 24 h at 100 Hz (speed and torque, bench/_daylog.py),
built in memory. In one fresh process, with numpy's huge-page advice off as the
``drillscope`` command runs, ``drillscope.estimate`` (the whole table) is called with
``DRILLSCOPE_THREADS=1`` (**baseline**: serial) and ``=2`` (split, drillscope.estimation.split),
alternately, three times each; the filter-and-smoother stage is timed inside each call.
The ratio is the stage's best serial wall time over its best split wall time (its CPU time
is printed too: on a loaded machine the second thread waits for a core); the stitched bit speed
is compared with the serial one (the tests bound it by 1e-9 rad/s). Minor page faults per
call come from ``getrusage``.

Run: ``python bench/split.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0

_CHILD = r"""
import json, os, resource, sys, time
import numpy as np
sys.path.insert(0, sys.argv[2])
from _daylog import day_surface
import drillscope.estimation.estimator as E
from drillscope.estimation import split
from drillscope.io.log import Channel, Log

t, speed, torque = day_surface(float(sys.argv[1]))
channels = {"surface_speed": Channel(speed, "", "", ""), "surface_torque": Channel(torque, "", "", "")}
log = Log(time=t, channels=channels, source="pi, a day")
stage = []
real = split.filter_and_smooth

def cpu():
    use = resource.getrusage(resource.RUSAGE_SELF)
    return use.ru_utime + use.ru_stime

def timed(*args, **kwargs):
    t0, c0 = time.perf_counter(), cpu()
    out = real(*args, **kwargs)
    stage.append((time.perf_counter() - t0, out[2], cpu() - c0))
    return out

E.filter_and_smooth = timed
E.estimate(Log(time=t[:2000], channels={r: Channel(c.values[:2000], "", "", "") for r, c in channels.items()}))
runs = {1: [], 2: []}
bits = {}
for threads in (1, 2, 1, 2, 1, 2):
    os.environ[split.THREADS_ENV] = str(threads)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t0 = time.perf_counter()
    est = E.estimate(log)
    whole = time.perf_counter() - t0
    runs[threads].append({"estimate_s": whole, "stage_s": stage[-1][0], "pieces": stage[-1][1],
                          "stage_cpu_s": stage[-1][2],
                          "minor_faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults})
    bits[threads] = est["bit_speed"]
    del est
print(json.dumps({"n": int(t.size), "runs": runs, "max_diff": float(np.nanmax(np.abs(bits[1] - bits[2])))}))
"""


def main() -> dict[str, object]:
    env = dict(os.environ, NUMPY_MADVISE_HUGEPAGE="0")
    out = subprocess.run([sys.executable, "-c", _CHILD, str(HOURS), str(Path(__file__).resolve().parent)],
                         capture_output=True, text=True, check=True, env=env)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    best = {k: min(r["stage_s"] for r in v) for k, v in got["runs"].items()}
    whole = {k: min(r["estimate_s"] for r in v) for k, v in got["runs"].items()}
    print(f"{HOURS:g} h at 100 Hz: {got['n']} samples; split into {got['runs']['2'][0]['pieces']} pieces")
    for k in ("1", "2"):
        for r in got["runs"][k]:
            print(f"  threads {k}: filter + smoother {r['stage_s']:6.3f} s ({r['stage_cpu_s']:6.3f} s CPU), "
                  f"estimate {r['estimate_s']:6.3f} s, "
                  f"{r['minor_faults']} minor page faults")
    print(f"largest difference of the stitched bit speed from the serial one: {got['max_diff']:.3g} rad/s")
    result = {
        "bench": "split",
        "baseline": "the same estimate with DRILLSCOPE_THREADS=1 (filter and smoother serial), same process",
        "ratio": round(best["1"] / best["2"], 3),
        "estimate_ratio": round(whole["1"] / whole["2"], 3),
        "samples": got["n"],
        "stage_serial_s": round(best["1"], 3),
        "stage_split_s": round(best["2"], 3),
        "stage_cpu_serial_s": round(min(r["stage_cpu_s"] for r in got["runs"]["1"]), 3),
        "stage_cpu_split_s": round(min(r["stage_cpu_s"] for r in got["runs"]["2"]), 3),
        "estimate_serial_s": round(whole["1"], 3),
        "estimate_split_s": round(whole["2"], 3),
        "max_diff_rad_s": got["max_diff"],
        "minor_faults_per_call": {k: min(r["minor_faults"] for r in v) for k, v in got["runs"].items()},
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
