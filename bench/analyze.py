"""Benchmark: ``drillscope analyze`` end to end on a 24 h, 100 Hz log, CSV and MCAP.

The log is the pi preset run for 24 h at 100 Hz (8.64 million samples), written as a
vendor-style CSV and as MCAP (bench/_daylog.py). ``drillscope analyze`` runs as a user
runs it, in its own process (``python -m drillscope.cli analyze FILE --out DIR --quiet``):
read, units and quality control, sensor noise, filter and smoother, detection, and the
summary, parquet table, report and (no display: ``--viewer auto`` saves) rerun recording
written; once more on the CSV with ``--viewer none --no-report`` (the analysis alone). Its wall time is
measured around the process (Python start-up, imports and the numba cache load included) and its peak
resident memory from the operating system (``ru_maxrss`` of the child). Baselines, each in its own process:
plain ``pandas.read_csv`` of the CSV (default C engine; the pyarrow engine for
information), and the mcap library's ``iter_messages`` (undecoded) on the MCAP, timed on
the first 500 000 messages and scaled per message (the whole file takes about two minutes).

A second named baseline is a clever user's script (:data:`_LFILTER`, in its own process,
timed around it with its peak memory): ``pandas.read_csv`` of the CSV (C engine), units
converted, then drillscope's steady-state filter and smoother as two passes of
``scipy.signal.lfilter`` over the log, then ``DataFrame.to_parquet`` of time, surface speed
and torque, and the filtered and smoothed bit speed with its steady standard deviation.
The forward pass runs the steady filter ``x_f[k] = A_f·x_f[k−1] + K·y[k] + B_f·u[k−1]``
(``A_f = (I − K·C)·A``; ``y`` the surface speed, ``u`` the torque held over each step) one
mode of ``A_f`` at a time, each a first-order complex ``lfilter`` (transfer functions of
the whole ninth-order filter, from ``scipy.signal.ss2tf``, are too ill-conditioned for
``lfilter``'s direct form: they diverged); the backward pass, on the reversed log, runs the
steady RTS smoother ``x_s[k] = G·x_s[k+1] + (I − G·A)·x_f[k] − G·B·u[k]`` the same way,
mode by mode of ``G``, adding each mode's share of the smoothed bit speed. The model and
gains (``A``, ``B``, ``K``, ``G``: drillscope.estimation.discretize and .kalman.steady_state,
with the noise levels and weights of drillscope's run on the same file, from its
summary) are computed outside the script and handed to it; its bit speed is compared with
drillscope's on the whole log and past the filter's start-up and the smoother's end
(:data:`EDGE_S`), where a steady-state pair differs from drillscope's full covariance
recursions.

Run: ``python bench/analyze.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _daylog import make_day_logs

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0
RATE = 100.0
MCAP_MESSAGES = 500_000
#: The lfilter script's bit speed is compared with drillscope's from this long after the
#: log's start to as long before its end [s]: drillscope's filter propagates its covariance
#: until it reaches the steady state (its largest eigenvalue is 0.995 a step: a start-up
#: transient below 1e-12 within 59 s at 100 Hz), and its smoother starts from the last
#: filtered state; the steady pair does neither.
EDGE_S = 60.0

_LFILTER = r"""
import json, resource, sys, time
t0 = time.perf_counter()
import numpy as np
import pandas as pd
from scipy.signal import lfilter

path, model, out = sys.argv[1], sys.argv[2], sys.argv[3]
m = np.load(model)
A, B, K, G, c, idx, std = m["A"], m["B"], m["K"], m["G"], m["c"], int(m["idx"]), float(m["std"])
frame = pd.read_csv(path)
time_s = frame["TIME (s)"].to_numpy()
y = frame["TD_RPM (rpm)"].to_numpy() * (2 * np.pi / 60)
torque = frame["TQ (kft.lbf)"].to_numpy() * 1355.8179483314004
del frame
n = A.shape[0]
u = np.empty_like(torque)  # the torque held over each step: the mean of its two samples
u[:-1] = 0.5 * (torque[:-1] + torque[1:])
u[-1] = torque[-1]
u_prev = np.concatenate([[0.0], u[:-1]])
C = np.eye(n)[[idx]]
Af, Bf = (np.eye(n) - K @ C) @ A, (np.eye(n) - K @ C) @ B
# forward pass, x_f[k] = Af x_f[k-1] + K y[k] + Bf u[k-1], mode by mode (Af = V diag(lam) V^-1)
lam, V = np.linalg.eig(Af)
Vi = np.linalg.inv(V)
drive_y, drive_u = Vi @ K[:, 0], Vi @ Bf
modes = np.empty((n, y.size), complex)
for i in range(n):
    modes[i] = lfilter([1.0], [1.0, -lam[i]], drive_y[i] * y + drive_u[i] * u_prev)
x_f = (V @ modes).real
del modes
bit_filtered = c @ x_f
# backward pass on the reversed log, x_s[k] = G x_s[k+1] + (I - G A) x_f[k] - G B u[k] (G = W diag(mu) W^-1)
mu, W = np.linalg.eig(G)
Wi = np.linalg.inv(W)
to_mode, from_u, out_c = Wi @ (np.eye(n) - G @ A), -(Wi @ G @ B), c @ W
reverse = slice(None, None, -1)
bit_smoothed = np.zeros(y.size)
for i in range(n):
    drive = to_mode[i] @ x_f + from_u[i] * u
    bit_smoothed += (out_c[i] * lfilter([1.0], [1.0, -mu[i]], drive[reverse])[reverse]).real
    del drive
pd.DataFrame({"time_s": time_s, "surface_speed": y, "surface_torque": torque, "bit_speed": bit_smoothed,
              "bit_speed_std": np.full(y.size, std), "bit_speed_filtered": bit_filtered}).to_parquet(out)
print(json.dumps({"seconds": time.perf_counter() - t0,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

_BASELINE = r"""
import json, sys, time
kind, path = sys.argv[1], sys.argv[2]
if kind.startswith("pandas"):
    import pandas as pd
    t0 = time.perf_counter()
    n = len(pd.read_csv(path, engine="pyarrow" if kind == "pandas-pyarrow" else "c"))
else:
    from mcap.reader import make_reader
    limit = int(sys.argv[3]); n = 0
    t0 = time.perf_counter()
    with open(path, "rb") as f:
        for _ in make_reader(f).iter_messages():
            n += 1
            if n >= limit:
                break
print(json.dumps({"n": n, "seconds": time.perf_counter() - t0}))
"""


_WRAP = r"""
import json, resource, subprocess, sys, time
t0 = time.perf_counter()
subprocess.run([sys.executable, "-m", "drillscope.cli", "analyze", *sys.argv[1:]], check=True)
seconds = time.perf_counter() - t0
print(json.dumps({"seconds": seconds, "peak_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""


def _analyze(path: Path, out: Path, *options: str) -> dict[str, float]:
    """Wall time and peak memory of one ``drillscope analyze`` process (measured by a small
    wrapper process, so that each run's peak is its own)."""
    done = subprocess.run([sys.executable, "-c", _WRAP, str(path), "--out", str(out), "--quiet", "--force", *options],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _baseline(kind: str, path: Path) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", _BASELINE, kind, str(path), str(MCAP_MESSAGES)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _lfilter_model(summary: dict, path: Path) -> None:
    """The model and steady gains of drillscope's run (its summary's noise levels and
    weights), for the lfilter script, as ``path`` (npz)."""
    import numpy as np

    from drillscope.estimation.discretize import discretize
    from drillscope.estimation.estimator import Noise, weights
    from drillscope.estimation.kalman import steady_state
    from drillscope.estimation.statespace import state_model
    from drillscope.string.params import PAPER_STRING

    est = summary["estimator"]
    sm = state_model(PAPER_STRING, est["model"])
    levels = Noise(est["noise"]["speed"], est["noise"]["torque"], est["noise"]["angle"])
    q, q_rate, R, input_std = weights(PAPER_STRING, est["model"], tuple(est["measured"]), levels, est["median_step"],
                                      est["friction_q"], est["friction_rate_q"])
    disc = discretize(sm.A, sm.B, sm.noise_intensity(q, q_rate), np.array([est["median_step"]]), input_std)
    idx = np.array([sm.states.index(r) for r in est["measured"]])
    steady = steady_state(disc.Ad[0], disc.Qd[0], idx, R)
    np.savez(path, A=disc.Ad[0], B=disc.Bd[0], K=steady.K, G=steady.G, c=sm.bit_speed, idx=int(idx[0]),
             std=est["steady_bit_speed_std"])


def _lfilter_run(csv: Path, model: Path, out: Path) -> dict[str, float]:
    done = subprocess.run([sys.executable, "-c", _LFILTER, str(csv), str(model), str(out)], capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _agreement(ours: Path, theirs: Path) -> tuple[float, float]:
    """Largest difference [rad/s] of the two tables' bit speeds, over the whole log and past
    :data:`EDGE_S` from either end."""
    import numpy as np
    import pyarrow.parquet as pq

    a = pq.read_table(ours, columns=["time_s", "bit_speed"])
    b = pq.read_table(theirs, columns=["bit_speed"])
    t = a.column("time_s").to_numpy()
    diff = np.abs(a.column("bit_speed").to_numpy() - b.column("bit_speed").to_numpy())
    inner = (t >= t[0] + EDGE_S) & (t <= t[-1] - EDGE_S)
    return float(np.nanmax(diff)), float(np.nanmax(diff[inner]))


def main() -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        csv, mcap, n = make_day_logs(folder, HOURS, RATE)
        print(f"{HOURS:g} h at {RATE:g} Hz: {n} samples; CSV {csv.stat().st_size / 1e6:.0f} MB, "
              f"MCAP {mcap.stat().st_size / 1e6:.0f} MB")
        # compile (or load) every kernel outside the timing, on 3 minutes of the same files
        (folder / "small").mkdir()
        for small in make_day_logs(folder / "small", 0.05, RATE)[:2]:
            _analyze(small, folder / "warm")
        csv_run = _analyze(csv, folder / "out-csv")
        mcap_run = _analyze(mcap, folder / "out-mcap")
        core_run = _analyze(csv, folder / "out-core", "--viewer", "none", "--no-report")
        core_summary = json.loads((folder / "out-core" / "summary.json").read_text())
        _lfilter_model(core_summary, folder / "model.npz")
        lfilter_run = _lfilter_run(csv, folder / "model.npz", folder / "lfilter.parquet")
        agree_all, agree_inner = _agreement(folder / "out-core" / "estimates.parquet", folder / "lfilter.parquet")
        pandas_c = _baseline("pandas-c", csv)
        pandas_pa = _baseline("pandas-pyarrow", csv)
        mcap_read = _baseline("mcap", mcap)
        summary = json.loads((folder / "out-csv" / "summary.json").read_text())
    mcap_scaled = mcap_read["seconds"] * n / mcap_read["n"]
    rows = [
        ("drillscope analyze day.csv (end to end)", csv_run["seconds"], f"{csv_run['peak_mb']:.0f} MB"),
        ("drillscope analyze day.mcap (end to end)", mcap_run["seconds"], f"{mcap_run['peak_mb']:.0f} MB"),
        ("drillscope analyze day.csv --viewer none --no-report", core_run["seconds"], f"{core_run['peak_mb']:.0f} MB"),
        ("two-pass lfilter script, read_csv to to_parquet (baseline)", lfilter_run["seconds"],
         f"{lfilter_run['peak_mb']:.0f} MB"),
        ("pandas.read_csv, C engine (baseline)", pandas_c["seconds"], ""),
        ("pandas.read_csv, pyarrow engine", pandas_pa["seconds"], ""),
        (f"mcap iter_messages (baseline, first {MCAP_MESSAGES}, scaled)", mcap_scaled, ""),
    ]
    print(f"{'run':60s} {'seconds':>9s} {'peak memory':>12s}")
    for name, seconds, peak in rows:
        print(f"{name:60s} {seconds:9.2f} {peak:>12s}")
    print(f"lfilter script against drillscope: {lfilter_run['seconds'] / core_run['seconds']:.2f} times the time of "
          f"the analysis alone ({lfilter_run['seconds'] / csv_run['seconds']:.2f} of the default run), "
          f"{lfilter_run['peak_mb'] / core_run['peak_mb']:.2f} times its peak memory; bit speeds within "
          f"{agree_inner:.2g} rad/s past {EDGE_S:g} s from either end ({agree_all:.2g} rad/s over the whole log)")
    print(f"result: {len(summary['windows'])} windows of {summary['detector']['window_s']:g} s, overall "
          f"{summary['overall']['severity']}, period {summary['period_s']:.2f} s")
    result = {
        "bench": "analyze",
        "baseline": "plain pandas.read_csv (C engine) of the same CSV; mcap iter_messages of the same MCAP",
        "ratio": round(csv_run["seconds"] / pandas_c["seconds"], 2),
        "csv_seconds": round(csv_run["seconds"], 2),
        "csv_peak_mb": round(csv_run["peak_mb"]),
        "pandas_c_seconds": round(pandas_c["seconds"], 2),
        "pandas_pyarrow_seconds": round(pandas_pa["seconds"], 2),
        "csv_core_seconds": round(core_run["seconds"], 2),
        "csv_core_peak_mb": round(core_run["peak_mb"]),
        "core_ratio": round(core_run["seconds"] / pandas_c["seconds"], 2),
        "mcap_seconds": round(mcap_run["seconds"], 2),
        "mcap_peak_mb": round(mcap_run["peak_mb"]),
        "mcap_read_seconds_scaled": round(mcap_scaled, 1),
        "mcap_ratio": round(mcap_run["seconds"] / mcap_scaled, 3),
        "lfilter_baseline": "pandas.read_csv, drillscope's steady filter and smoother as two scipy.signal.lfilter "
                            "passes, DataFrame.to_parquet",
        "lfilter_seconds": round(lfilter_run["seconds"], 2),
        "lfilter_peak_mb": round(lfilter_run["peak_mb"]),
        "lfilter_ratio": round(lfilter_run["seconds"] / core_run["seconds"], 2),
        "lfilter_ratio_default_outputs": round(lfilter_run["seconds"] / csv_run["seconds"], 2),
        "lfilter_memory_ratio": round(lfilter_run["peak_mb"] / core_run["peak_mb"], 2),
        "lfilter_bit_speed_max_diff": agree_all,
        "lfilter_bit_speed_max_diff_inner": agree_inner,
        "samples": n,
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
