"""The compiled filter and smoother against filterpy, and their building blocks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from drillscope.estimation.discretize import STEP_RESOLUTION, discretize, step_classes
from drillscope.estimation.kalman import kalman_filter, rts_smoother, steady_state
from drillscope.estimation.statespace import state_model
from drillscope.string.params import PAPER_STRING


def test_zoh_matches_the_integral_definition():
    sm = state_model(PAPER_STRING, "chain")
    h = 0.01
    d = discretize(sm.A, sm.B, np.outer(sm.G, sm.G) * 3.0, np.array([h]), input_std=7.0)
    assert np.allclose(d.Ad[0], expm(sm.A * h), rtol=1e-12, atol=1e-14)
    # B_d and Q_d by a fine midpoint-rule quadrature of their integrals
    taus = (np.arange(4000) + 0.5) * h / 4000
    Bq = sum(expm(sm.A * t) @ sm.B[:, 0] for t in taus) * h / 4000
    Qq = sum(expm(sm.A * t) @ (3.0 * np.outer(sm.G, sm.G)) @ expm(sm.A * t).T for t in taus) * h / 4000
    assert np.allclose(d.Bd[0], Bq, rtol=1e-6, atol=1e-14)
    assert np.allclose(d.Qd[0] - 49.0 * np.outer(d.Bd[0], d.Bd[0]), Qq, rtol=1e-6, atol=1e-10)


def test_step_classes_round_jitter_and_mark_restarts():
    t = np.array([0.0, 1.0, 2.0, 3.0004, 4.0, 5.002, 6.0, 7.5, 8.5, 22.0, 23.0])
    classes, steps, median = step_classes(t, restart_gap=5.0)
    assert median == 1.0 and steps[0] == 1.0
    assert classes[0] == -1 and classes[9] == -1  # the start, and after the 13.5 s gap
    # 1.0004 s and 0.9996 s round to the median step (resolution 1e-3 of it)
    assert list(classes[[1, 2, 3, 4, 8, 10]]) == [0, 0, 0, 0, 0, 0]
    assert STEP_RESOLUTION == 1e-3
    assert [steps[classes[k]] for k in (5, 6, 7)] == pytest.approx([1.002, 0.998, 1.5], abs=1e-12)


def _problem(n_samples=9000, seed=3):
    """A chain-model problem with a missing sample, jitter and a predicted-through gap."""
    rng = np.random.default_rng(seed)
    sm = state_model(PAPER_STRING, "chain")
    t = np.arange(n_samples) * 0.01
    t[4000:] += 0.0037  # one odd step, once the filter is steady
    t[6000:] += 0.05  # a short gap, predicted through
    classes, steps, _ = step_classes(t, restart_gap=1.0)
    disc = discretize(sm.A, sm.B, sm.noise_intensity(1e7, 3e6), steps, input_std=500.0)
    u = 30e3 + 2e3 * np.sin(t) + rng.normal(0, 500, t.size)
    y = (11.6 + 0.5 * np.sin(0.4 * t) + rng.normal(0, 0.05, t.size))[:, None]
    y[[700, 701, 4500], 0] = np.nan
    idx = np.array([sm.states.index("surface_speed")])
    R = np.array([0.05**2])
    x0 = np.zeros(sm.n)
    x0[3:7] = 11.6
    x0[7] = 30e3
    P0 = np.diag([1.0, 1.0, 1.0, 4.0, 4.0, 4.0, 4.0, 1e8, 1e6])
    return sm, t, classes, disc, u, y, idx, R, x0, P0


def _filterpy_reference(sm, classes, disc, u, y, R, x0, P0):
    """filterpy's KalmanFilter loop and rts_smoother on the same model and data.

    filterpy's rts_smoother has no input term, so both run on ``z = x − d`` where
    ``d_k = A d_{k−1} + B u_{k−1}`` (``d_0 = 0``) is the noise-free response to the input;
    the input then drops out exactly and ``d`` is added back.
    """
    from filterpy.kalman import KalmanFilter

    N, n = y.shape[0], sm.n
    C = np.zeros((1, n))
    C[0, sm.states.index("surface_speed")] = 1.0
    d = np.zeros((N, n))
    for k in range(1, N):
        c = classes[k]
        d[k] = disc.Ad[c] @ d[k - 1] + disc.Bd[c] * u[k - 1]
    kf = KalmanFilter(dim_x=n, dim_z=1)
    kf.x, kf.P, kf.H, kf.R = x0[:, None].copy(), P0.copy(), C, np.diag(R)
    xs, Ps, Fs, Qs = np.zeros((N, n, 1)), np.zeros((N, n, n)), np.zeros((N, n, n)), np.zeros((N, n, n))
    for k in range(N):
        if k:
            c = classes[k]
            kf.F, kf.Q = disc.Ad[c], disc.Qd[c]
            kf.predict()
        Fs[k], Qs[k] = (disc.Ad[classes[k]], disc.Qd[classes[k]]) if k else (np.eye(n), np.zeros((n, n)))
        z = y[k, 0] - d[k, sm.states.index("surface_speed")]
        kf.update(None if np.isnan(z) else np.array([[z]]))
        xs[k], Ps[k] = kf.x, kf.P
    x_filt = xs[:, :, 0] + d
    P_filt = Ps.copy()
    x_s, P_s, _, _ = kf.rts_smoother(xs, Ps, Fs, Qs)
    return x_filt, P_filt, x_s[:, :, 0] + d, P_s


def _max_rel(a, b):
    """Largest difference relative to each quantity's largest magnitude."""
    scale = np.maximum(np.abs(b).max(axis=0), 1e-300)
    return float((np.abs(a - b) / scale).max())


def test_filter_and_smoother_match_filterpy():
    pytest.importorskip("filterpy")
    sm, t, classes, disc, u, y, idx, R, x0, P0 = _problem()
    steady = steady_state(disc.Ad[0], disc.Qd[0], idx, R)
    H = np.eye(sm.n)  # every state, so every mean and variance is compared
    res = kalman_filter(y, u, classes, disc, idx, R, x0[None], P0, steady, H)
    assert 0 < res.covariance.shape[0] < len(t)  # both the steady and the propagated paths ran
    x_f, v_f = res.mean.T.copy(), res.var.T.copy()
    x_s, v_s = (a.T for a in rts_smoother(res, classes, disc, steady, H))
    ref_xf, ref_Pf, ref_xs, ref_Ps = _filterpy_reference(sm, classes, disc, u, y, R, x0, P0)
    diag = np.arange(sm.n)
    # the bound: max relative difference below 1e-6 (rounding differences of two
    # implementations of the same recursion, plus the steady switch at STEADY_TOL = 1e-10)
    assert _max_rel(x_f, ref_xf) < 1e-6
    assert _max_rel(v_f, ref_Pf[:, diag, diag]) < 1e-6
    assert _max_rel(x_s, ref_xs) < 1e-6
    assert _max_rel(v_s, ref_Ps[:, diag, diag]) < 1e-6


def test_restart_smooths_segments_apart():
    sm, t, classes, disc, u, y, idx, R, x0, P0 = _problem()
    steady = steady_state(disc.Ad[0], disc.Qd[0], idx, R)
    H = np.eye(sm.n)
    split = classes.copy()
    split[5000] = -1  # a restart at sample 5000
    whole = kalman_filter(y, u, split, disc, idx, R, np.stack([x0, x0]), P0, steady, H)
    mean, var = (a.copy() for a in rts_smoother(whole, split, disc, steady, H))
    for a, b in ((0, 5000), (5000, t.size)):
        cls = classes[a:b].copy()
        cls[0] = -1
        part = kalman_filter(y[a:b], u[a:b], cls, disc, idx, R, x0[None], P0, steady, H)
        pm, pv = rts_smoother(part, cls, disc, steady, H)
        assert np.allclose(mean[:, a:b], pm, rtol=1e-12, atol=1e-9)
        assert np.allclose(var[:, a:b], pv, rtol=1e-12, atol=1e-15)


def test_steady_state_is_a_fixed_point():
    sm, _, _, disc, _, _, idx, R, _, _ = _problem()
    s = steady_state(disc.Ad[0], disc.Qd[0], idx, R)
    A, Q = disc.Ad[0], disc.Qd[0]
    assert np.allclose(A @ s.Pf @ A.T + Q, s.Pp, rtol=1e-12)
    assert np.allclose(s.Pf + s.G @ (s.Ps - s.Pp) @ s.G.T, s.Ps, rtol=1e-10)
    assert np.all(np.diag(s.Ps) <= np.diag(s.Pf) * (1 + 1e-12))  # smoothing never loses information
