"""Benchmark: stick-slip detection (``drillscope.detect.windows.detect``) of a day at 100 Hz.

The log is the pi preset run for 24 h at 100 Hz (bench/_daylog.py), estimated once with
the default chain model and smoother (untimed); ``detect`` then runs on it as
``drillscope analyze`` calls it (bit speed and its standard deviation, the estimator's gaps
and steady-state figures). The baseline, in the same process and the same minutes, is the
detector as it was before issue 19: the same ``detect`` with the per-window numpy code of
``classify_windows``, ``provisional_periods`` and ``windup_mask`` (tests/detect_reference.py, kept verbatim:
``dominant_period`` window by window, ``np.add.reduceat`` statistics, block medians by
masks over all blocks). The two take turns, three runs each (the machine is shared); the
best of each counts, and every run's window table must be identical to the baseline's.

Run: ``python bench/detect.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from _daylog import day_surface

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0
RATE = 100.0
RUNS = 3
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


@contextmanager
def _old_detector():  # type: ignore[no-untyped-def]
    """``detect`` with the per-window code it had before issue 19."""
    import detect_reference as ref

    from drillscope.detect import windows

    names = ("classify_windows", "provisional_periods", "windup_mask")
    saved = [getattr(windows, name) for name in names]
    for name in names:
        setattr(windows, name, getattr(ref, name))
    try:
        yield
    finally:
        for name, function in zip(names, saved):
            setattr(windows, name, function)


def main() -> dict[str, object]:
    from drillscope.detect.windows import (
        DetectorSettings,
        detect,
        natural_period,
        with_rotating_speed,
    )
    from drillscope.estimation.estimator import estimate
    from drillscope.io.log import Channel, Log
    from drillscope.io.qc import finish
    from drillscope.string.params import PAPER_STRING

    t, speed, torque = day_surface(HOURS, RATE)
    log = finish(Log(time=t, source=f"pi, {HOURS:g} h", reader="bench",
                     channels={"surface_speed": Channel(speed, "rad/s", "", "rad/s"),
                               "surface_torque": Channel(torque, "N·m", "", "N·m")}))
    est = estimate(log)
    natural = natural_period(PAPER_STRING)
    settings = with_rotating_speed(DetectorSettings(), est["surface_speed"])

    def run(n: int | None = None):  # type: ignore[no-untyped-def]
        cut = slice(None, n)
        return detect(log.time[cut], est["bit_speed"][cut], est["surface_speed"][cut], est["surface_torque"][cut],
                      natural_period_s=natural, gaps=sorted([*log.gaps, *est.blind]),
                      bit_speed_std=est["bit_speed_std"][cut], steady_std=est.settings.steady_bit_speed_std,
                      restart_gap=est.settings.restart_gap, settings=settings, estimated=True)

    run(60_000)  # load the compiled kernels outside the timing
    load_before = os.getloadavg()
    new_s, old_s = [], []
    reference = None
    for _ in range(RUNS):
        with _old_detector():
            t0 = time.perf_counter()
            old = run()
            old_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        new = run()
        new_s.append(time.perf_counter() - t0)
        reference = reference or old.windows
        assert new.windows == reference == old.windows, "the batched detector's windows differ from the baseline's"
        assert new.window_s == old.window_s and new.period_s == old.period_s
    load_after = os.getloadavg()
    n = log.time.size
    oscillating = sum(w["period_s"] is not None for w in new.windows)
    print(f"{HOURS:g} h at {RATE:g} Hz: {n} samples; {len(new.windows)} windows of {new.window_s:.2f} s "
          f"({oscillating} with a bit-speed period), overall {new.overall['severity']}, period {new.period_s:.3f} s")
    print(f"{'run':62s} {'best s':>8s}  runs")
    print(f"{'detect, batched and compiled (drillscope.detect.kernels)':62s} {min(new_s):8.3f}  "
          + ", ".join(f"{s:.3f}" for s in new_s))
    print(f"{'detect, per-window numpy code of before issue 19 (baseline)':62s} {min(old_s):8.3f}  "
          + ", ".join(f"{s:.3f}" for s in old_s))
    print(f"window tables identical in all {RUNS} pairs; ratio (baseline / batched) {min(old_s) / min(new_s):.1f}")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} cores")
    result = {
        "bench": "detect",
        "baseline": "detect with the per-window numpy classify_windows, provisional_periods and windup_mask of "
                    "before issue 19 (tests/detect_reference.py), same log, same process",
        "ratio": round(min(old_s) / min(new_s), 1),
        "seconds": round(min(new_s), 3),
        "baseline_seconds": round(min(old_s), 3),
        "runs_s": [round(s, 3) for s in new_s],
        "baseline_runs_s": [round(s, 3) for s in old_s],
        "samples": n,
        "windows": len(new.windows),
        "identical": True,
        "load_1min": [round(load_before[0], 2), round(load_after[0], 2)],
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
