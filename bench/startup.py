"""Start-up cost of the command line: ``python bench/startup.py [--kernels]``.

Measures the CPU time (user + system, of the child process) of

* ``python -c pass`` (the baseline: the interpreter alone),
* ``drillscope --help`` (imports are deferred to the commands, so this is typer and click),
* the Quick start command ``drillscope analyze sample_logs/stick_slip.mcap`` with an empty
  numba cache (``XDG_CACHE_HOME`` a fresh folder: every kernel compiles, "cold"), then again
  with the cache it left ("warm"), and then ``sample_logs/recorder_1hz.csv`` (another
  reader, rate and set of channels) on the same cache: only the CSV reader's own kernel
  may compile there, no kernel already cached compiles again.

It then times, with a warm cache, ``analyze`` of ``sample_logs/stick_slip.csv`` (3 min at
20 Hz: the start-up and the one-off costs of the first read are most of it) and of a 1 h,
100 Hz vendor CSV (bench/_daylog.py; rpm and kft.lbf), without report or recording, and
lists which of pandas, pint, dask, scipy.stats, scipy.optimize and drillscope.sim such an
analysis imported. ``--against TREE`` runs the same analyses with the drillscope of another
source tree (an earlier commit, e.g. ``git worktree add /tmp/before HEAD~3``), alternating
with this one so that both see the same load, and prints this one's wall time over it.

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


#: Packages whose import the analysis of a CSV log avoids (issue 19).
HEAVY = ("pandas", "pint", "dask", "scipy.stats", "scipy.optimize", "drillscope.sim")

_RUN_TREE = """
import sys
tree = sys.argv.pop(1)
if tree:
    sys.path[:0] = [tree, tree + "/plugins"]
from drillscope.cli import main
code = main(sys.argv[1:])
heavy = %r
print("HEAVY", " ".join(h for h in heavy if any(m == h or m.startswith(h + ".") for m in sys.modules)))
sys.exit(code)
""" % (HEAVY,)


def _tree_command(tree: str, log: Path, out: Path) -> list[str]:
    """``drillscope analyze`` of ``log`` (no report, no recording) with the drillscope of the
    source tree ``tree`` ("" for the installed one)."""
    return [sys.executable, "-c", _RUN_TREE, tree, "analyze", str(log), "--out", str(out), "--viewer", "none",
            "--no-report", "--force", "--quiet"]


def _csv_runs(work: Path, trees: list[str], repeat: int) -> dict[str, dict[str, object]]:
    """CPU and wall time [s] (medians) of the warm CSV analyses for each tree, alternating."""
    sys.path.insert(0, str(ROOT / "bench"))
    from _daylog import day_surface, write_vendor_csv

    hour = work / "hour.csv"
    write_vendor_csv(hour, *day_surface(1.0, 100.0))
    logs = {"stick_slip.csv": SAMPLES / "stick_slip.csv", "hour_100hz.csv": hour}
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(work / "cache-csv")
    runs: dict[str, dict[str, list[tuple[float, float]]]] = {t: {name: [] for name in logs} for t in trees}
    heavy: dict[str, str] = {}
    for tree in trees:  # warm each tree's cache (each has its own: its sources differ)
        _cpu(_tree_command(tree, logs["stick_slip.csv"], work / "warm"), env=env)
    for _ in range(repeat):
        for name, log in logs.items():
            for tree in trees:
                cpu, wall, text = _cpu(_tree_command(tree, log, work / "csv-out"), env=env)
                runs[tree][name].append((cpu, wall))
                heavy[tree] = next((line[6:] for line in text.splitlines() if line.startswith("HEAVY")), "?")
    def medians(rs: list[tuple[float, float]]) -> dict[str, float]:
        return {"cpu_s": round(statistics.median(r[0] for r in rs), 3),
                "wall_s": round(statistics.median(r[1] for r in rs), 3)}

    return {tree: {"heavy": heavy[tree].split(), **{name: medians(rs) for name, rs in by_log.items()}}
            for tree, by_log in runs.items()}


def main() -> dict[str, object]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of the fast commands (median)")
    parser.add_argument("--cold-repeat", type=int, default=1, help="cold analyses (each with a fresh cache)")
    parser.add_argument("--kernels", action="store_true", help="list the compile time of every kernel")
    parser.add_argument("--against", default="", help="a source tree of drillscope to time the CSV analyses against")
    parser.add_argument("--csv-repeat", type=int, default=3, help="runs of each CSV analysis (median)")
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
        trees = ["", str(Path(args.against).resolve())] if args.against else [""]
        csv = _csv_runs(work, trees, args.csv_repeat)
    load_after = os.getloadavg()
    cold_cpu, cold_wall = statistics.median(c[0] for c in colds), statistics.median(c[1] for c in colds)
    warm_cpu, warm_wall = statistics.median(c[0] for c in warms), statistics.median(c[1] for c in warms)
    second_cpu, second_wall = statistics.median(c[0] for c in seconds), statistics.median(c[1] for c in seconds)
    print(f"python -c pass (baseline)            {baseline_cpu:6.2f} s CPU {baseline_wall:6.2f} s wall")
    print(f"drillscope --help                    {help_cpu:6.2f} s CPU {help_wall:6.2f} s wall")
    print(f"analyze stick_slip.mcap, cold cache  {cold_cpu:6.2f} s CPU {cold_wall:6.2f} s wall")
    print(f"analyze stick_slip.mcap, warm cache  {warm_cpu:6.2f} s CPU {warm_wall:6.2f} s wall")
    print(f"analyze recorder_1hz.csv after it    {second_cpu:6.2f} s CPU {second_wall:6.2f} s wall")
    for tree in trees:
        label = "this tree" if not tree else f"against {tree}"
        for name in ("stick_slip.csv", "hour_100hz.csv"):
            r = csv[tree][name]
            print(f"analyze {name:15s} warm, {label:22s} {r['cpu_s']:6.2f} s CPU {r['wall_s']:6.2f} s wall")
        print(f"  imported of {', '.join(HEAVY)}: {', '.join(csv[tree]['heavy']) or 'none'}")
    against = {}
    if args.against:
        old_tree = trees[1]
        against = {"against": old_tree, **{f"wall_ratio_{name.split('.')[0]}": round(csv[""][name]["wall_s"]
                                                                                    / csv[old_tree][name]["wall_s"], 3)
                                            for name in ("stick_slip.csv", "hour_100hz.csv")}}
        for key, value in against.items():
            if key.startswith("wall_ratio"):
                print(f"{key}: {value} (this tree's wall time over the other's, same run)")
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
        "csv": csv,
        **against,
        "load_1min": [round(load_before[0], 2), round(load_after[0], 2)],
        "cores": os.cpu_count(),
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
