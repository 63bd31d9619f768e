"""The reduction against a distributed string: periods and bit speed (docs/model.md, 16).

The distributed reference is a lumped model of 400 elements (nodes on every section joint,
inertias half to each end), the same top drive, the same stiffness-proportional damping
``c = τ k`` per element as the reduction's and the same mud damping on the bit. Both models
are driven by the same motor torque and bit-rock torque, taken from the ``well`` preset's
simulation over one stand each (truth channels), and their bit speeds compared (RMS of the
difference as a share of the mean bit speed). The periods are those of the top-held string.

Run: ``python bench/reduction.py``. The last line is one JSON object.
"""

from __future__ import annotations

import json

import numpy as np
from scipy.signal import lsim

from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate
from drillscope.string.geometry import Geometry, chain_periods, reduce

ELEMENTS = 400


def _matrices(J: np.ndarray, k: np.ndarray, c: np.ndarray, cr: float, cm: float):  # type: ignore[no-untyped-def]
    """State-space of a free-top chain: nodes 0 (top drive) .. n (bit); inputs motor torque
    and bit-rock torque; output bit speed."""
    n = J.size
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for e in range(n - 1):
        K[e:e + 2, e:e + 2] += k[e] * np.array([[1.0, -1.0], [-1.0, 1.0]])
        C[e:e + 2, e:e + 2] += c[e] * np.array([[1.0, -1.0], [-1.0, 1.0]])
    C[0, 0] += cr
    C[-1, -1] += cm
    Minv = np.diag(1.0 / J)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    B = np.zeros((2 * n, 2))
    B[n, 0] = 1.0 / J[0]
    B[-1, 1] = -1.0 / J[-1]
    out = np.zeros((1, 2 * n))
    out[0, -1] = 1.0
    return A, B, out, np.zeros((1, 2))


def distributed(geometry: Geometry, depth: float, tau: float, cr: float, cm: float):  # type: ignore[no-untyped-def]
    lengths, rigidity, inertia = geometry.pieces(depth)
    parts = [max(4, round(ELEMENTS * length / depth)) for length in lengths]
    k = np.concatenate([np.full(p, g * p / length) for p, g, length in zip(parts, rigidity, lengths)])
    j = np.concatenate([np.full(p, mu * length / p) for p, mu, length in zip(parts, inertia, lengths)])
    J = np.zeros(k.size + 1)
    J[:-1] += j / 2
    J[1:] += j / 2
    J[0] += geometry.top_drive_inertia
    J[-1] += geometry.bit_inertia
    held = np.linalg.eigvals(np.linalg.solve(np.diag(J[1:]), (np.diag(np.r_[k[:-1] + k[1:], k[-1]])
                                                              - np.diag(k[1:], 1) - np.diag(k[1:], -1))))
    periods = np.sort(2 * np.pi / np.sqrt(held.real))[::-1][:2]
    return _matrices(J, k, tau * k, cr, cm), periods


def main() -> dict[str, object]:
    sc = load_preset("well")
    log = simulate(sc).log()
    t = log.time
    rows = []
    for a, b, drilling in sc.schedule.phases():
        if not drilling:
            continue
        m = (t >= a + 10.0) & (t < b)
        depth = float(np.mean(log["bit_depth"][m]))
        r = reduce(sc.geometry, depth)
        s = r.string
        tau = s.cp / s.kp
        u = np.column_stack([log["truth_motor_torque"][m], log["truth_bit_torque"][m]])
        tt = t[m] - t[m][0]
        chain = _matrices(np.array([s.Jr, s.Jp, s.Jc, s.Jb]), np.array([s.kp, s.kc, s.kb]),
                          np.array([s.cp, s.cc, s.cb]), s.cr, s.cm)
        (dist, periods) = distributed(sc.geometry, depth, tau, s.cr, s.cm)
        x0c = np.r_[np.zeros(4), np.full(4, log["truth_bit_speed"][m][0])]
        n = dist[0].shape[0] // 2
        x0d = np.r_[np.zeros(n), np.full(n, log["truth_bit_speed"][m][0])]
        _, yc, _ = lsim(chain, u, tt, X0=x0c)
        _, yd, _ = lsim(dist, u, tt, X0=x0d)
        # the rigid-body drift of an open-loop free string is common to both: remove each mean
        diff = (yc - yc.mean()) - (yd - yd.mean())
        rows.append({"depth_m": round(depth), "chain_periods_s": [round(float(p), 3) for p in chain_periods(s)[:2]],
                     "distributed_periods_s": [round(float(p), 3) for p in periods],
                     "bit_speed_rms_share": round(float(np.sqrt(np.mean(diff**2)) / np.mean(np.abs(yd))), 3)})
        print(rows[-1])
    result = {"bench": "reduction", "elements": ELEMENTS, "stands": rows}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
