"""Start-up cost of the command line: ``python bench/startup.py [--kernels]``.

Measures the CPU time (user + system, of the child process) of

* ``python -c pass`` (the baseline: the interpreter alone),
* ``drillscope --help`` (imports are deferred to the commands, so this is typer and click),
* the Quick start command ``drillscope analyze sample_logs/stick_slip.mcap`` with an empty
  numba cache (``XDG_CACHE_HOME`` a fresh folder: every kernel compiles, "cold"), then again
  with the cache it left ("warm"), and then ``sample_logs/recorder_1hz.csv`` (another
  reader, rate and set of channels) on the same cache: only the CSV reader's own kernel
  may compile there, no kernel already cached compiles again.

``--kernels`` also lists, for a cold analysis in a child process, the compile time of
every kernel numba compiled (numba's ``numba:compile`` events; a kernel's time includes the
kernels it calls that compiled with it). Each figure is the median of ``--repeat`` runs
(cold runs once by default: each takes about half a minute of CPU). The last line is one
JSON object with ``bench``, ``baseline`` and ``ratio`` (``--help`` over ``python -c pass``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
EXE = Path(sys.executable).with_name("drillscope")

_KERNELS = """
import sys, time
from numba.core import event
from drillscope.cli import main
spans = {}
class Listener(event.Listener):
    def on_start(self, ev):
        spans[id(ev.data["dispatcher"]), str(ev.data["args"])] = time.process_time()
    def on_end(self, ev):
        d = ev.data["dispatcher"]
        start = spans.pop((id(d), str(ev.data["args"])))
        print(f"KERNEL {time.process_time() - start:.3f} {d.py_func.__module__}.{d.py_func.__qualname__}")
event.register("numba:compile", Listener())
sys.exit(main(sys.argv[1:]))
"""


def _cpu(command: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> tuple[float, float, str]:
    """CPU [s] (user + system) and wall time [s] of a child process, and its output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"bench/startup.py: {' '.join(command)} failed ({done.returncode}): {done.stderr.strip()}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), wall, done.stdout


def _median(command: list[str], repeat: int, **kwargs) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    runs = [_cpu(command, **kwargs)[:2] for _ in range(repeat)]
    return statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)


def _analyze(log: Path, out: Path) -> list[str]:
    return ["analyze", str(log), "--out", str(out), "--viewer", "save", "--force", "--quiet"]


def main() -> dict[str, object]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of the fast commands (median)")
    parser.add_argument("--cold-repeat", type=int, default=1, help="cold analyses (each with a fresh cache)")
    parser.add_argument("--kernels", action="store_true", help="list the compile time of every kernel")
    args = parser.parse_args()
    load_before = os.getloadavg()
    baseline_cpu, baseline_wall = _median([sys.executable, "-c", "pass"], args.repeat)
    help_cpu, help_wall = _median([str(EXE), "--help"], args.repeat)
    with tempfile.TemporaryDirectory(prefix="drillscope-startup-") as tmp:
        work = Path(tmp)
        colds, warms, seconds = [], [], []
        for i in range(args.cold_repeat):
            env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
            env["XDG_CACHE_HOME"] = str(work / f"cache{i}")
            out = work / "out"
            colds.append(_cpu([str(EXE), *_analyze(SAMPLES / "stick_slip.mcap", out)], env=env)[:2])
            warms.append(_cpu([str(EXE), *_analyze(SAMPLES / "stick_slip.mcap", out)], env=env)[:2])
            seconds.append(_cpu([str(EXE), *_analyze(SAMPLES / "recorder_1hz.csv", work / "out2")], env=env)[:2])
        kernels: list[tuple[float, str]] = []
        if args.kernels:
            env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
            env["XDG_CACHE_HOME"] = str(work / "cache-kernels")
            text = _cpu([sys.executable, "-c", _KERNELS, *_analyze(SAMPLES / "stick_slip.mcap", work / "out3")],
                        env=env)[2]
            kernels = sorted(((float(line.split()[1]), line.split()[2]) for line in text.splitlines()
                              if line.startswith("KERNEL ")), reverse=True)
    load_after = os.getloadavg()
    cold_cpu, cold_wall = statistics.median(c[0] for c in colds), statistics.median(c[1] for c in colds)
    warm_cpu, warm_wall = statistics.median(c[0] for c in warms), statistics.median(c[1] for c in warms)
    second_cpu, second_wall = statistics.median(c[0] for c in seconds), statistics.median(c[1] for c in seconds)
    print(f"python -c pass (baseline)            {baseline_cpu:6.2f} s CPU {baseline_wall:6.2f} s wall")
    print(f"drillscope --help                    {help_cpu:6.2f} s CPU {help_wall:6.2f} s wall")
    print(f"analyze stick_slip.mcap, cold cache  {cold_cpu:6.2f} s CPU {cold_wall:6.2f} s wall")
    print(f"analyze stick_slip.mcap, warm cache  {warm_cpu:6.2f} s CPU {warm_wall:6.2f} s wall")
    print(f"analyze recorder_1hz.csv after it    {second_cpu:6.2f} s CPU {second_wall:6.2f} s wall")
    ours = {name: s for s, name in kernels if name.startswith("drillscope")}
    within: dict[str, float] = {}  # numba's own code compiled inside the kernels (overloads: one name, many)
    for s, name in kernels:
        if not name.startswith("drillscope"):
            within[name] = within.get(name, 0.0) + s
    if kernels:
        print("compile time per kernel (cold; a kernel's time includes what compiles within it):")
        for name, seconds_ in ours.items():
            print(f"  {seconds_:6.2f} s  {name}")
        print("of which numba's library code (1 s or more, summed over its specialisations):")
        for name, seconds_ in sorted(within.items(), key=lambda kv: -kv[1]):
            if seconds_ >= 1.0:
                print(f"  {seconds_:6.2f} s  {name}")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} cores")
    out = {
        "bench": "startup",
        "baseline": "python -c pass (CPU time of the interpreter alone)",
        "ratio": round(help_cpu / baseline_cpu, 1),
        "baseline_cpu_s": round(baseline_cpu, 3),
        "help_cpu_s": round(help_cpu, 3),
        "analyze_cold_cpu_s": round(cold_cpu, 2),
        "analyze_cold_wall_s": round(cold_wall, 2),
        "analyze_warm_cpu_s": round(warm_cpu, 2),
        "analyze_warm_wall_s": round(warm_wall, 2),
        "recorder_after_cpu_s": round(second_cpu, 2),
        "goal_cold_cpu_s": 30.0,
        "goal_help_cpu_s": 0.3,
        "kernels": {name: round(s, 2) for name, s in ours.items()},
        "numba_within": {name: round(s, 2) for name, s in within.items() if s >= 1.0},
        "load_1min": [round(load_before[0], 2), round(load_after[0], 2)],
        "cores": os.cpu_count(),
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
