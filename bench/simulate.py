"""Benchmark: 150 s of the ``pi`` preset, compiled integrator against scipy's solve_ivp.

Both integrate the same compiled right-hand side (scipy calls it through Python once per
evaluation). Accuracy of each run is its error in stick-slip period and peak bit speed
against a very tight compiled run (rtol 1e-10). The headline ratio is against LSODA at
rtol = atol = 1e-8 with a 0.01 s step limit, the tight reference of
tests/test_integrate.py (without the limit, or at looser tolerances, LSODA stalls on the
friction switches); scipy's explicit DOP853 and RK45 are timed too.

First-call compile time is measured in fresh processes: with an empty numba cache, then
again with the cache the first process wrote.

Run: ``python bench/simulate.py``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from drillscope.detect.metrics import crossing_period
from drillscope.sim.integrate import integrate, integrate_reference
from drillscope.sim.scenario import load_preset

DURATION = 150.0


def _metrics(tr):
    m = tr.t >= 30.0
    return crossing_period(tr.t[m], tr.states[m, 7]), float(tr.states[m, 7].max())


def _best(func, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - t0)
    return min(times), out


def _first_call(cache: str) -> dict[str, float]:
    code = (
        "import time; t0 = time.perf_counter();"
        "from drillscope.sim.scenario import load_preset; from drillscope.sim.integrate import integrate;"
        "sc = load_preset('pi'); t1 = time.perf_counter();"
        "integrate(sc.string, sc.controller, 1.0); t2 = time.perf_counter();"
        "print(t1 - t0, t2 - t1)"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    imp, call = map(float, out.stdout.split())
    return {"import_s": imp, "first_call_s": call}


def main() -> dict[str, object]:
    sc = load_preset("pi")
    with tempfile.TemporaryDirectory() as cache:
        cold = _first_call(cache)
        warm = _first_call(cache)
    integrate(sc.string, sc.controller, 1.0)  # compile (or load) in this process

    truth = _metrics(integrate(sc.string, sc.controller, DURATION, rtol=1e-10))

    def err(tr):
        period, peak = _metrics(tr)
        return {"period_err_pct": 100 * (period / truth[0] - 1), "peak_err_pct": 100 * (peak / truth[1] - 1)}

    compiled_s, tr = _best(lambda: integrate(sc.string, sc.controller, DURATION), 7)
    rows = [{"run": f"drillscope dopri5 rtol={sc.rtol:g}", "seconds": compiled_s, **err(tr), "steps": tr.steps}]
    baselines = {}
    for method, rtol in (("LSODA", 1e-8), ("DOP853", 1e-8), ("RK45", 1e-6)):
        seconds, ref = _best(
            lambda: integrate_reference(sc.string, sc.controller, DURATION, method=method, rtol=rtol, atol=rtol,
                                        max_step=0.01 if method == "LSODA" else np.inf), 3
        )
        baselines[method] = seconds
        rows.append({"run": f"solve_ivp {method} rtol=atol={rtol:g}", "seconds": seconds, **err(ref)})

    print(f"150 s of the pi preset; reference period {truth[0]:.4f} s, peak bit speed {truth[1]:.4f} rad/s")
    print(f"{'run':36s} {'seconds':>9s} {'period err %':>13s} {'peak err %':>11s} {'ratio':>7s}")
    for row in rows:
        ratio = row["seconds"] / compiled_s
        print(f"{row['run']:36s} {row['seconds']:9.4f} {row['period_err_pct']:13.4f} "
              f"{row['peak_err_pct']:11.4f} {ratio:7.1f}")
    print(f"compile, empty cache: import {cold['import_s']:.2f} s, first call {cold['first_call_s']:.2f} s")
    print(f"compile, warm cache (new process): import {warm['import_s']:.2f} s, "
          f"first call {warm['first_call_s']:.3f} s")
    result = {
        "bench": "simulate",
        "baseline": "scipy solve_ivp LSODA rtol=atol=1e-8 max_step=0.01, same compiled right-hand side",
        "ratio": round(baselines["LSODA"] / compiled_s, 1),
        "ratio_dop853_1e-8": round(baselines["DOP853"] / compiled_s, 1),
        "ratio_rk45_1e-6": round(baselines["RK45"] / compiled_s, 1),
        "compiled_s": round(compiled_s, 5),
        "baseline_s": round(baselines["LSODA"], 4),
        "compiled_period_err_pct": round(rows[0]["period_err_pct"], 4),
        "compiled_peak_err_pct": round(rows[0]["peak_err_pct"], 4),
        "baseline_period_err_pct": round(rows[1]["period_err_pct"], 4),
        "baseline_peak_err_pct": round(rows[1]["peak_err_pct"], 4),
        "compile_cold_s": round(cold["first_call_s"], 2),
        "first_call_cached_s": round(warm["first_call_s"], 3),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
