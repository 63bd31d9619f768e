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

A second part (issue 24) reads a real WITSML chunk (the Volve GenTime chunk,
../shared/data/volve; a generated log of 3,605 rows where it is absent) whose last stamp is
moved 11 days on, and to the year 2200 (a span of centuries with 3,605 samples; it passed
2 GB in 4 s before the span was bounded): each read ends in the reader's one-sentence
refusal, and its time and peak memory are set against the good chunk's read.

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
from drillscope.errors import DrillscopeError
from drillscope.io.formats import reader_for
import drillscope_mcap.scan  # imports and numba's cache load before the clock
path = sys.argv[1]
t0 = time.perf_counter()
try:
    log = reader_for(path).read(path, policy="lenient")
    samples, refused = len(log), [w for w in log.warnings if "refused" in w]
except DrillscopeError as exc:
    samples, refused = 0, [str(exc)]
elapsed = time.perf_counter() - t0
print(json.dumps({"seconds": elapsed, "peak_mb": peak_mb(), "samples": samples, "refused": refused}))
"""
VOLVE = HERE.parent.parent / "shared" / "data" / "volve" / "F-4_GenTime_00022.xml"


def _read(path: Path) -> dict:
    done = subprocess.run([sys.executable, "-c", _READ, str(path)], capture_output=True, text=True, timeout=3600)
    if done.returncode:
        raise SystemExit(f"reading {path} failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _span_files(folder: Path) -> dict[str, Path]:
    """The good WITSML chunk and its copies whose last stamp is 11 days on and in 2200."""
    import re

    if VOLVE.exists():
        text = VOLVE.read_text(encoding="utf-8")
    else:
        import numpy as np
        from test_witsml import stamps, witsml_text

        n = 3605
        t = np.arange(n) * 2.8
        text = witsml_text({"SURF_RPM": ("c/s", 0.3 + 0.01 * np.sin(t)), "TORQUE_AVG": ("kN.m", 10 + np.cos(t))},
                           stamps(t))
    last = list(re.finditer(r"<data>([^,<]*)", text))[-1]
    files = {"witsml_good": folder / "good.xml"}
    files["witsml_good"].write_text(text, encoding="utf-8")
    for name, stamp in (("witsml_jump_11_days", None), ("witsml_year_2200", "2200-10-07T08:11:35.000Z")):
        if stamp is None:
            from datetime import datetime, timedelta

            stamp = (datetime.fromisoformat(last.group(1).replace("Z", "+00:00")) + timedelta(days=11)).isoformat()
        files[name] = folder / f"{name}.xml"
        files[name].write_text(text[:last.start(1)] + stamp + text[last.end(1):], encoding="utf-8")
    return files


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
        span_files = _span_files(Path(tmp))
        span = {name: {**_read(path), "file_mb": path.stat().st_size / 1e6} for name, path in span_files.items()}
    span_base = span.pop("witsml_good")
    for name, r in span.items():
        assert r["samples"] == 0 and "the time jumps" in r["refused"][0], (name, r)
        r["time_ratio"] = r["seconds"] / span_base["seconds"]
        r["memory_ratio"] = r["peak_mb"] / span_base["peak_mb"]
        print(f"{name}: {r['file_mb']:.3g} MB, refused in {r['seconds']:.3f} s, peak {r['peak_mb']:.0f} MB (the good "
              f"chunk: {span_base['seconds']:.3f} s, {span_base['peak_mb']:.0f} MB, {span_base['samples']} samples): "
              f"{r['refused'][0]}")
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
                      "memory_ratio": max(v["memory_ratio"] for v in results.values()),
                      "span": {"baseline": {k: span_base[k] for k in ("seconds", "peak_mb", "samples", "file_mb")},
                               **{k: {f: v[f] for f in ("seconds", "peak_mb", "file_mb", "time_ratio", "memory_ratio")}
                                  for k, v in span.items()}}}))


if __name__ == "__main__":
    main()
