"""Benchmark: reading decompression bombs against the same read of the good file.

The good file is the pi preset run for ``HOURS`` (default 1 h) at 100 Hz in drillscope's
MCAP layout (bench/_daylog.py; zstd chunks of 1 MiB). Each bomb is that file with one more
chunk after its first, crafted by tests/hostile_files.py: 10 GiB of zeros in a zstd frame
that states its content size (330 kB; python-zstandard's one-shot decompress trusted that
size), and 10 GiB in an lz4 frame (42 MB; lz4's one-shot decompress inflates without
limit), both declaring 1 MiB uncompressed as the good chunks do. Each file is read once in
a fresh process with the lenient policy (the bomb refused and counted, the rest of the
file read); the clock runs around ``reader_for(path).read(path)`` and the peak resident
memory is the child's ``VmHWM`` (Linux; ``ru_maxrss`` would carry the parent's over
``execve``). The good file's read is the baseline; the ratio is the bomb's time (and
memory) over it. The machine is shared: the load average is printed.

Run: ``python bench/hostile.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
RATE = 100.0
BOMB_BYTES = 10 << 30

_READ = """
import json, sys, time
def peak_mb():
    return next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM")) / 1024
from drillscope.io.formats import reader_for
import drillscope_mcap.scan  # imports and numba's cache load before the clock
path = sys.argv[1]
t0 = time.perf_counter()
log = reader_for(path).read(path, policy="lenient")
elapsed = time.perf_counter() - t0
print(json.dumps({"seconds": elapsed, "peak_mb": peak_mb(),
                  "samples": len(log), "refused": [w for w in log.warnings if "refused" in w]}))
"""


def _read(path: Path) -> dict:
    done = subprocess.run([sys.executable, "-c", _READ, str(path)], capture_output=True, text=True, timeout=3600)
    if done.returncode:
        raise SystemExit(f"reading {path} failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    import hostile_files as hf
    from _daylog import day_surface

    from drillscope.io.log import Channel, Log
    from drillscope_mcap.layout import write_layout

    t, speed, torque = day_surface(HOURS, RATE)
    log = Log(time=t, channels={"surface_speed": Channel(speed, "rad/s", "", "rad/s"),
                                "surface_torque": Channel(torque, "N·m", "", "N·m")})
    with tempfile.TemporaryDirectory() as tmp:
        good = Path(tmp) / "good.mcap"
        write_layout(log, good)
        data = good.read_bytes()
        files = {"good": good}
        for compression in ("zstd", "lz4"):
            path = Path(tmp) / f"{compression}_bomb.mcap"
            path.write_bytes(hf.bomb(data, compression, BOMB_BYTES, declared=1 << 20))
            files[f"{compression}_bomb"] = path
        sizes = {name: path.stat().st_size for name, path in files.items()}
        _read(good)  # numba's cache and the page cache warm for every read alike
        results = {name: {**_read(path), "file_mb": sizes[name] / 1e6} for name, path in files.items()}
    base = results.pop("good")
    for name, r in results.items():
        assert r["samples"] == base["samples"] and r["refused"], (name, r)
        r["time_ratio"] = r["seconds"] / base["seconds"]
        r["memory_ratio"] = r["peak_mb"] / base["peak_mb"]
        print(f"{name}: {r['file_mb']:.3g} MB claiming {BOMB_BYTES >> 30} GiB: {r['seconds']:.3f} s, peak "
              f"{r['peak_mb']:.0f} MB (good file: {base['seconds']:.3f} s, {base['peak_mb']:.0f} MB): ratio "
              f"{r['time_ratio']:.2f} in time, {r['memory_ratio']:.2f} in memory")
    print(f"load average {os.getloadavg()[0]:.2f}; {base['samples']} samples, good file {base['file_mb']:.1f} MB")
    print(json.dumps({"bench": "hostile", "hours": HOURS, "bomb_bytes": BOMB_BYTES,
                      "baseline": {k: base[k] for k in ("seconds", "peak_mb", "samples", "file_mb")},
                      "bombs": {k: {f: v[f] for f in ("seconds", "peak_mb", "file_mb", "time_ratio", "memory_ratio")}
                                for k, v in results.items()},
                      "ratio": max(v["time_ratio"] for v in results.values()),
                      "memory_ratio": max(v["memory_ratio"] for v in results.values())}))


if __name__ == "__main__":
    main()
