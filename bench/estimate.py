"""Benchmark: chain-model filter and RTS smoother over a 24 h, 100 Hz log (8.64 M samples).

The log is the pi preset run for 24 h at 100 Hz (speed and torque only, bench/_daylog.py),
built in memory. drillscope's ``estimate`` (sensor-noise measurement, discretisation, filter,
smoother, the whole table) runs in a fresh process that reports its time, the peak
resident memory (VmHWM) and, for context, the size of the log and of the table. The
baseline is filterpy's ``KalmanFilter`` predict/update loop plus ``rts_smoother`` on the
same discrete model and data, timed on a slice and scaled per sample (the whole log would
take over an hour). Both are single-threaded, so samples per second are per core. The
baseline computes drillscope's estimate: drillscope's weights, input (the torque held over
each step as the mean of its two samples), prior and discrete model, and filterpy's
``rts_smoother`` loop written out with the input term ``B·u`` in its prediction (filterpy's
own leaves it out, which put it up to 6 rad/s off), and the bit held at zero where the
smoothed mean undershoots it with the friction conditioned on the held bit from filterpy's
full covariance (drillscope.estimation.constrain); its bit speed and standard deviation
must agree with drillscope's estimate of the same samples within :data:`AGREE` rad/s, its
friction within :data:`AGREE` of the friction's range.

drillscope's figures are taken with numpy's transparent-huge-page advice off, as the
``drillscope`` command runs (drillscope.cli.main), and again with numpy's default: on a
kernel that defragments on madvise, the first touch of huge pages stalls on compaction,
while later calls in the same process reuse them. OpenBLAS runs single-threaded, as the
``drillscope`` command sets it (``OPENBLAS_NUM_THREADS=1`` unless the caller set it).

A last row times depth tracking: the same log with a bit depth drilled from 3000 m at
10 m/h, estimated with a string geometry rebuilt every 1 % of depth (30 m) against the
same geometry at one fixed depth (goal: at most 10 % slower).

Run: ``python bench/estimate.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HOURS = float(sys.argv[1]) if len(sys.argv) > 1 else 24.0
BASELINE_SAMPLES = 20_000
#: Agreement of the filterpy baseline's smoothed bit speed and standard deviation with
#: drillscope's [rad/s]. The two differ only in rounding: drillscope updates sequentially and
#: switches to the steady-state gain once the covariance agrees with it to 1e-10 relative
#: (measured: 8e-10 rad/s on a 58 rad/s swing, 3e-9 for the standard deviation); a missing
#: input term is off by rad/s.
AGREE = 1e-6

_CHILD = r"""
import json, sys, time
import numpy as np
from drillscope.estimation.estimator import estimate
from drillscope.io.log import Channel, Log

hours, kind, n_base = float(sys.argv[1]), sys.argv[2], int(sys.argv[3])
sys.path.insert(0, sys.argv[4])
from _daylog import day_surface
t, speed, torque = day_surface(hours)
n = t.size
channels = {"surface_speed": Channel(speed, "", "", ""), "surface_torque": Channel(torque, "", "", "")}
log = Log(time=t, channels=channels, source="pi, a day")
small = Log(time=log.time[:2000], channels={r: Channel(c.values[:2000], "", "", "") for r, c in channels.items()})
estimate(small)  # load the compiled kernels outside the timing

if kind == "depth":
    # the same log with a bit depth from 3000 m at 10 m/h: a geometry string rebuilt every
    # 1 % of depth (30 m), against the same geometry at one fixed depth
    from drillscope.estimation.estimator import estimate_along_depth
    from drillscope.string.geometry import Geometry, Section
    geometry = Geometry(sections=(Section("collars", 230.0, 0.1715, 0.0714),
                                  Section("drill pipe", None, 0.127, 0.1086)),
                        top_drive_inertia=2900.0, mud_density=1200.0, bit_diameter=0.2159)
    channels["bit_depth"] = Channel(3000.0 + t * 10.0 / 3600.0, "", "", "")
    tracked = Log(time=t, channels=channels, source="pi, a day, drilling")
    estimate_along_depth(Log(time=t[:2000],
                             channels={r: Channel(c.values[:2000], "", "", "") for r, c in channels.items()}),
                         geometry)
    fixed_s, depth_s = [], []
    for _ in range(2):
        t0 = time.perf_counter()
        estimate_along_depth(tracked, geometry, depth=3120.0)
        fixed_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        est = estimate_along_depth(tracked, geometry)
        depth_s.append(time.perf_counter() - t0)
    print(json.dumps({"n": n, "fixed_s": min(fixed_s), "depth_s": min(depth_s), "segments": len(est.segments)}))
elif kind == "drillscope":
    t0 = time.perf_counter()
    est = estimate(log)
    seconds = time.perf_counter() - t0
    peak = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")][0] / 1024
    table_mb = sum(v.nbytes for v in est.columns.values()) / 2**20
    log_mb = (log.time.nbytes + sum(c.values.nbytes for c in channels.values())) / 2**20
    propagated = est.counts["covariance_propagated"]
    del est
    again = []
    for _ in range(2):
        t0 = time.perf_counter()
        estimate(log)
        again.append(time.perf_counter() - t0)
    again = min(again)
    print(json.dumps({"n": n, "seconds": seconds, "again_s": again, "peak_mb": peak, "log_mb": log_mb,
                      "table_mb": table_mb, "propagated": propagated}))
else:
    # drillscope's discrete model, weights, input and prior on the first n_base samples,
    # through filterpy's predict/update loop and its RTS smoother's loop, given the input
    # term B·u that filterpy's rts_smoother leaves out; drillscope's estimate of the same
    # samples is the answer both must give
    from filterpy.kalman import KalmanFilter
    from drillscope.estimation import estimator as E
    from drillscope.estimation.discretize import discretize
    from drillscope.string.params import PAPER_STRING as s
    from drillscope.estimation.statespace import state_model
    part = Log(time=t[:n_base], channels={r: Channel(c.values[:n_base], "", "", "") for r, c in channels.items()})
    ref = estimate(part)
    st = ref.settings
    levels = E.Noise(st.noise["speed"], st.noise["torque"], st.noise["angle"])
    sm = state_model(s, "chain")
    q, q_rate, R, input_std = E.weights(s, "chain", st.measured, levels, st.median_step, st.friction_q,
                                        st.friction_rate_q)
    d = discretize(sm.A, sm.B, sm.noise_intensity(q, q_rate), np.array([st.median_step]), input_std)
    y, torque = speed[:n_base], torque[:n_base]
    u = np.append(0.5 * (torque[:-1] + torque[1:]), torque[-1])  # held over each step, as E._input holds it
    kf = KalmanFilter(dim_x=sm.n, dim_z=1, dim_u=1)
    kf.F, kf.B, kf.Q, kf.H = d.Ad[0], d.Bd[0][:, None], d.Qd[0], sm.C
    kf.R = np.array([[R[0]]])
    kf.x = E._initial_mean(sm, s, y[0], torque[0], 0.0)[:, None]
    kf.P = E._initial_cov(sm, s, levels)
    t0 = time.perf_counter()
    xs, Ps = np.zeros((n_base, sm.n, 1)), np.zeros((n_base, sm.n, sm.n))
    for k in range(n_base):
        if k:
            kf.predict(u=np.array([[u[k - 1]]]))
        kf.update(np.array([[y[k]]]))
        xs[k], Ps[k] = kf.x, kf.P
    # filterpy's rts_smoother, line for line, with the prediction F·x + B·u
    F, Q, Bd = kf.F, kf.Q, kf.B
    x, P, Pp = xs.copy(), Ps.copy(), Ps.copy()
    for k in range(n_base - 2, -1, -1):
        Pp[k] = np.dot(np.dot(F, P[k]), F.T) + Q
        K = np.dot(np.dot(P[k], F.T), np.linalg.inv(Pp[k]))
        x[k] += np.dot(K, x[k + 1] - (np.dot(F, x[k]) + Bd * u[k]))
        P[k] += np.dot(np.dot(K, P[k + 1] - Pp[k]), K.T)
    seconds = time.perf_counter() - t0
    bit, friction = x[:, :, 0] @ sm.bit_speed, x[:, :, 0] @ sm.friction
    std = np.sqrt(np.einsum("i,kij,j->k", sm.bit_speed, P, sm.bit_speed))
    # a bit that does not turn backwards (drillscope.estimation.constrain), from the full covariance
    held = (y > E.STOP_SPEED) & (bit < 0)
    friction = np.where(held, friction - np.einsum("i,kij,j->k", sm.friction, P, sm.bit_speed) / std**2 * bit,
                        friction)
    bit = np.where(held, 0.0, bit)
    print(json.dumps({"n": n_base, "seconds": seconds,
                      "bit_speed_max_diff": float(np.max(np.abs(bit - ref["bit_speed"]))),
                      "bit_speed_std_max_diff": float(np.max(np.abs(std - ref["bit_speed_std"]))),
                      "friction_max_diff": float(np.max(np.abs(friction - ref["friction_torque"]))),
                      "friction_range": float(np.ptp(ref["friction_torque"])), "held": int(held.sum()),
                      "bit_speed_range": float(np.ptp(ref["bit_speed"]))}))
"""


def _run(kind: str, hugepage_advice: bool = False) -> dict[str, float]:
    env = dict(os.environ, NUMPY_MADVISE_HUGEPAGE="1" if hugepage_advice else "0")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the drillscope command sets it (drillscope.cli.main)
    out = subprocess.run([sys.executable, "-c", _CHILD, str(HOURS), kind, str(BASELINE_SAMPLES),
                          str(Path(__file__).resolve().parent)],
                         capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> dict[str, object]:
    ours = _run("drillscope")  # numpy's huge-page advice off, as the drillscope command sets it
    advised = _run("drillscope", hugepage_advice=True)  # numpy's default
    base = _run("filterpy")
    depth = _run("depth")
    rate = ours["n"] / ours["seconds"]
    rate_again = ours["n"] / ours["again_s"]
    base_rate = base["n"] / base["seconds"]
    assert base["bit_speed_max_diff"] < AGREE and base["bit_speed_std_max_diff"] < AGREE, \
        f"the filterpy baseline does not compute drillscope's estimate: {base}"
    assert base["friction_max_diff"] < AGREE * base["friction_range"], \
        f"the filterpy baseline's friction, held bit and all, is not drillscope's: {base}"
    print(f"{HOURS:g} h at 100 Hz: {ours['n']} samples (log {ours['log_mb']:.0f} MB, estimates table "
          f"{ours['table_mb']:.0f} MB); covariance propagated on {ours['propagated']} samples, steady elsewhere")
    print(f"{'run':52s} {'seconds':>9s} {'samples/s':>12s}")
    print(f"{'drillscope estimate, chain filter + RTS smoother':52s} {ours['seconds']:9.2f} {rate:12.3g}")
    print(f"{'  the same, best of two more calls in the process':52s} {ours['again_s']:9.2f} {rate_again:12.3g}")
    print(f"{'  numpy default (huge-page advice on), first call':52s} {advised['seconds']:9.2f} "
          f"{advised['n'] / advised['seconds']:12.3g}")
    print(f"{'  numpy default, best of two more calls':52s} {advised['again_s']:9.2f} "
          f"{advised['n'] / advised['again_s']:12.3g}")
    print(f"{'filterpy KalmanFilter loop + rts_smoother with B·u':52s} {base['seconds']:9.2f} {base_rate:12.3g}"
          f"   (first {base['n']} samples)")
    print(f"filterpy baseline against drillscope's estimate of the same {base['n']} samples: bit speed within "
          f"{base['bit_speed_max_diff']:.1e} rad/s (swing {base['bit_speed_range']:.1f} rad/s), its standard "
          f"deviation within {base['bit_speed_std_max_diff']:.1e} rad/s, friction torque within "
          f"{base['friction_max_diff']:.1e} N·m ({base['held']} samples with the bit held at zero, the friction "
          "conditioned on it from the full covariance)")
    print(f"peak memory (VmHWM) of the drillscope process after the first call: {ours['peak_mb']:.0f} MB")
    print(f"{'geometry string at one depth (estimate_along_depth)':52s} {depth['fixed_s']:9.2f} "
          f"{depth['n'] / depth['fixed_s']:12.3g}")
    print(f"{'  rebuilt every 30 m of depth (' + str(depth['segments']) + ' strings)':52s} {depth['depth_s']:9.2f} "
          f"{depth['n'] / depth['depth_s']:12.3g}   ({depth['depth_s'] / depth['fixed_s'] - 1:+.1%}, goal +10 %)")
    result = {
        "bench": "estimate",
        "baseline": "filterpy KalmanFilter predict/update loop + its rts_smoother loop with the input term B*u, "
                    "same model, input, prior and data, same estimate, per sample",
        "ratio": round(rate / base_rate, 1),
        "samples": ours["n"],
        "seconds": round(ours["seconds"], 3),
        "samples_per_s_per_core": round(rate),
        "samples_per_s_later_calls": round(rate_again),
        "samples_per_s_numpy_default_first_call": round(advised["n"] / advised["seconds"]),
        "samples_per_s_numpy_default_later_calls": round(advised["n"] / advised["again_s"]),
        "filterpy_samples_per_s": round(base_rate),
        "filterpy_bit_speed_max_diff": base["bit_speed_max_diff"],
        "filterpy_bit_speed_std_max_diff": base["bit_speed_std_max_diff"],
        "peak_mb": round(ours["peak_mb"]),
        "log_mb": round(ours["log_mb"]),
        "table_mb": round(ours["table_mb"]),
        "depth_fixed_s": round(depth["fixed_s"], 3),
        "depth_tracked_s": round(depth["depth_s"], 3),
        "depth_segments": depth["segments"],
        "depth_slowdown": round(depth["depth_s"] / depth["fixed_s"] - 1, 3),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
