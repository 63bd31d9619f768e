"""Benchmark: 32 logs analyzed with ``--jobs 1``, ``--jobs 2`` and on a Dask cluster.

The logs are 32 consecutive half-hour pieces of the pi preset run without a break at
100 Hz (bench/_daylog.py; 180 000 samples each, drillscope's MCAP layout). Each run is
``drillscope analyze logs/*.mcap --out DIR --quiet`` in its own process, as a user runs it
(the default report, and the rerun recording saved), timed around the process. The
baseline is the same command with ``--jobs 1`` (one process, one log after the other);
the Dask run uses a ``distributed.LocalCluster`` of two single-threaded worker processes
started beforehand (its start-up is not timed, as a cluster that already exists), through
``--scheduler``.

Run: ``python bench/fleet.py [LOGS] [MINUTES] [OPTION...]``, the options passed on to
every ``drillscope analyze`` (e.g. ``--viewer none``: no recording). The last line is one
JSON object.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _daylog import day_surface

LOGS = int(sys.argv[1]) if len(sys.argv) > 1 else 32
MINUTES = float(sys.argv[2]) if len(sys.argv) > 2 else 30.0
RATE = 100.0
OPTIONS = sys.argv[3:]


def make_logs(folder: Path) -> list[Path]:
    from drillscope.io.formats import writer_for
    from drillscope.io.log import Channel, Log

    t, speed, torque = day_surface(LOGS * MINUTES / 60.0, RATE)
    n = int(MINUTES * 60 * RATE)
    paths = []
    for i in range(LOGS):
        part = slice(i * n, (i + 1) * n)
        log = Log(time=t[part] - t[part][0], channels={"surface_speed": Channel(speed[part], "rad/s", "", "rad/s"),
                                                        "surface_torque": Channel(torque[part], "N·m", "", "N·m")})
        path = folder / f"log{i:02d}.mcap"
        writer_for(path).write(log, path)
        paths.append(path)
    return paths


def timed(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "drillscope.cli", "analyze", *args, *OPTIONS, "--quiet"], check=True)
    return time.perf_counter() - t0


def main() -> dict[str, object]:
    from distributed import LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        paths = [str(p) for p in make_logs(folder)]
        timed([paths[0], "--out", str(folder / "warm")])  # numba cache loaded once before timing
        serial = timed([*paths, "--out", str(folder / "j1"), "--jobs", "1"])
        local = timed([*paths, "--out", str(folder / "j2"), "--jobs", "2"])
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                          dashboard_address=None) as cluster:
            dask = timed([*paths, "--out", str(folder / "dask"), "--scheduler", cluster.scheduler_address])
        same = all((folder / "j1" / Path(p).stem / "summary.json").read_bytes()
                   == (folder / d / Path(p).stem / "summary.json").read_bytes() for p in paths for d in ("j2", "dask"))
    samples = LOGS * MINUTES * 60 * RATE
    print(f"{LOGS} logs of {MINUTES:g} min at {RATE:g} Hz ({samples / 1e6:.2f} M samples), "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"--jobs 1: {serial:.2f} s   --jobs 2: {local:.2f} s (speed-up {serial / local:.2f})   "
          f"Dask, 2 workers: {dask:.2f} s ({dask / local:.2f} of the local pool)")
    print(f"throughput per core: {samples / serial / 1e6:.2f} M samples/s (--jobs 1), "
          f"{samples / local / 2e6:.2f} M samples/s (--jobs 2); summaries identical: {same}")
    result = {
        "bench": "fleet", "baseline": "drillscope analyze --jobs 1 (same logs, same run)",
        "ratio": round(serial / local, 3), "dask_over_local": round(dask / local, 3),
        "jobs1_s": round(serial, 2), "jobs2_s": round(local, 2), "dask_s": round(dask, 2),
        "logs": LOGS, "samples": int(samples), "options": OPTIONS, "identical": same, "goal_ratio": 1.7,
        "goal_dask_over_local": 1.2,
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
