"""Compiled Kalman filter and Rauch-Tung-Striebel smoother for sampled logs.

The model is ``x_k = A_c x_{k−1} + B_c u_{k−1} + w``, ``w ~ N(0, Q_c)``, where ``c`` is the
step class of sample ``k`` (drillscope.estimation.discretize.step_classes), and ``y_k = x_k[idx] + v``
with independent measurement noises (``R`` diagonal), so updates are sequential scalar
updates in Joseph form; a missing measurement (NaN) is skipped.

Speed: wherever the step is the median step and every measurement is present, the filter
covariance converges to the steady state of the discrete Riccati equation. Once a
posterior covariance agrees with it to :data:`STEADY_TOL` (relative to the standard
deviations), the filter switches to the steady gain and stops propagating covariances
until the next irregular sample; the smoother does the same with its steady gain and
covariance. Covariances are stored only for the samples that are not steady.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._numba import njit, njit_inline
from ..errors import ParameterError
from .discretize import Discrete

__all__ = ["KERNELS", "Steady", "steady_state", "FilterResult", "kalman_filter", "finish_filter", "segment_priors",
           "rts_smoother", "STEADY_TOL"]

#: Relative agreement with the steady-state covariance at which the loops switch to it.
STEADY_TOL = 1e-10


@dataclass(frozen=True)
class Steady:
    """Steady-state quantities of the filter and smoother at the median step.

    Attributes
    ----------
    Pp, Pf, Ps : ndarray, shape (n, n)
        Prior, posterior and smoothed covariances.
    K : ndarray, shape (n, m)
        Filter gain.
    G : ndarray, shape (n, n)
        Smoother gain ``Pf Aᵀ Pp⁻¹``.
    """

    Pp: np.ndarray
    Pf: np.ndarray
    Ps: np.ndarray
    K: np.ndarray
    G: np.ndarray


def _update_all(P: np.ndarray, idx: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Posterior covariance and gain after measuring every ``idx`` (Joseph form, batch)."""
    n = P.shape[0]
    C = np.eye(n)[idx]
    S = C @ P @ C.T + np.diag(R)
    K = np.linalg.solve(S, C @ P).T
    IKC = np.eye(n) - K @ C
    return IKC @ P @ IKC.T + K @ np.diag(R) @ K.T, K


def steady_state(Ad: np.ndarray, Qd: np.ndarray, idx: np.ndarray, R: np.ndarray) -> Steady:
    """Solve the steady-state filter and smoother at one step.

    The discrete algebraic Riccati equation gives the prior covariance; a few plain
    Riccati iterations then polish it to a fixed point of the recursion the loops run, so
    that the switch test of :data:`STEADY_TOL` can succeed. The smoothed covariance solves
    ``Ps = Pf + G (Ps − Pp) Gᵀ`` (a discrete Lyapunov equation), polished the same way.
    """
    from scipy.linalg import solve_discrete_are

    n = Ad.shape[0]
    C = np.eye(n)[idx]
    try:
        if not (np.isfinite(Ad).all() and np.isfinite(Qd).all()):
            raise ValueError("non-finite model")
        Pp = solve_discrete_are(Ad.T, C.T, Qd, np.diag(R))
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ParameterError("the estimator's steady state (the discrete Riccati equation) has no solution for this "
                             f"string at this log's sample step ({error}); check the string's stiffnesses and "
                             "inertias, or give the measured sensor noise with --speed-noise and "
                             "--torque-noise.") from None
    for _ in range(200):
        Pf, K = _update_all(0.5 * (Pp + Pp.T), idx, R)
        new = Ad @ Pf @ Ad.T + Qd
        done = _close(new, Pp, 1e-14)
        Pp = 0.5 * (new + new.T)
        if done:
            break
    Pf, K = _update_all(Pp, idx, R)
    G = np.linalg.solve(Pp, Ad @ Pf).T
    Ps = _stein(G, Pf - G @ Pp @ G.T)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(200):
            new = Pf + G @ (Ps - Pp) @ G.T
            done = _close(new, Ps, 1e-14)
            Ps = 0.5 * (new + new.T)
            if done or not np.isfinite(Ps).all():
                break
    if not (np.isfinite(Ps).all() and _close(Pf + G @ (Ps - Pp) @ G.T, Ps, 1e-6)):
        raise ParameterError("the estimator's smoother has no steady state for this string at this log's sample step "
                             "(its covariance diverges: the string model is ill-conditioned, such as a section far "
                             "lighter or stiffer than the rest); check the string's sections, stiffnesses and "
                             "inertias.")
    # C order whatever the solves returned (K is F-ordered unless one channel is measured):
    # the kernels are compiled once, for C-ordered arrays, not once per layout
    return Steady(*(np.ascontiguousarray(a) for a in (Pp, Pf, Ps, K, G)))


def _stein(G: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``X = G X Gᵀ + W`` by doubling (``X = Σ Gᵏ W Gᵏᵀ``); stable where the Kronecker
    solve of scipy's ``solve_discrete_lyapunov`` is ill-conditioned (covariances here span
    twenty orders of magnitude)."""
    X, A = W.copy(), G.copy()
    with np.errstate(over="ignore", invalid="ignore"):  # a divergent sum is refused (steady_state)
        for _ in range(64):
            step = A @ X @ A.T
            X = X + step
            A = A @ A
            if not np.isfinite(X).all() or _close(X + step, X, 1e-16):
                break
    return 0.5 * (X + X.T)


def _close(P: np.ndarray, Q: np.ndarray, tol: float) -> bool:
    root = np.sqrt(np.abs(np.diag(Q)))  # the square roots first: a covariance of 1e200 does not overflow
    return bool(np.all(np.abs(P - Q) <= tol * np.outer(root, root)))


@njit_inline
def _copy(dst, src):  # type: ignore[no-untyped-def]
    """``dst[:, :] = src`` (2-D, one shape) as a loop: numba compiles a slice assignment from
    an array with its shape-mismatch error, whose message formatting (str, join) took 9 s
    of CPU, a third of a first run's compile time (bench/startup.py --kernels)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit
def _near(P, S, tol):  # type: ignore[no-untyped-def]
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            if abs(P[i, j] - S[i, j]) > tol * np.sqrt(abs(S[i, i] * S[j, j])):
                return False
    return True


@njit
def _predict_cov(A, P, Q, out, tmp):  # type: ignore[no-untyped-def]
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += A[i, k] * P[k, j]
            tmp[i, j] = acc
    for i in range(n):
        for j in range(i, n):
            acc = Q[i, j]
            for k in range(n):
                acc += tmp[i, k] * A[j, k]
            out[i, j] = acc
            out[j, i] = acc


@njit
def _sparse_rows(H):  # type: ignore[no-untyped-def]
    """The nonzero columns and weights of each row of ``H`` (padded), and their counts."""
    nh, n = H.shape
    cols = np.zeros((nh, n), np.int64)
    weights = np.zeros((nh, n))
    counts = np.zeros(nh, np.int64)
    for a in range(nh):
        for i in range(n):
            if H[a, i] != 0.0:
                cols[a, counts[a]] = i
                weights[a, counts[a]] = H[a, i]
                counts[a] += 1
    return cols, weights, counts


@njit
def _quad(H, P, a):  # type: ignore[no-untyped-def]
    """``H[a] P H[a]ᵀ``."""
    n = P.shape[0]
    acc = 0.0
    for i in range(n):
        hi = H[a, i]
        if hi != 0.0:
            for j in range(n):
                acc += hi * P[i, j] * H[a, j]
    return acc


@njit
def _forward_steady(k, y, u, classes, AT, B, idx, K, hcols, hw, hn, x, xp, hf, nu):  # type: ignore[no-untyped-def]
    """Steady-gain filter steps from sample ``k`` while the step is the median one and
    every measurement is present; returns the first sample it did not process. The
    variances of these samples are the steady ones and are not written.

    ``AT`` is transposed so the inner loop runs over independent outputs (it vectorises; a
    dot-product loop would wait on each addition); the output rows are sparse
    (:func:`_sparse_rows`)."""
    N, m = y.shape
    n = x.shape[0]
    nh = hn.shape[0]
    while k < N and classes[k] == 0:
        for r in range(m):
            if np.isnan(y[k, r]):
                return k
        uk = u[k - 1]
        for i in range(n):
            xp[i] = B[i] * uk
        for j in range(n):
            xj = x[j]
            for i in range(n):
                xp[i] += AT[j, i] * xj
        for i in range(n):
            x[i] = xp[i]
        for r in range(m):
            v = y[k, r] - xp[idx[r]]
            nu[r, k] = v
            for i in range(n):
                x[i] += K[r, i] * v
        for a in range(nh):
            acc = 0.0
            for q in range(hn[a]):
                acc += hw[a, q] * x[hcols[a, q]]
            hf[a, k] = acc
        k += 1
    return k


@njit
def _forward(y, u, classes, Ad, Bd, Qd, idx, R, X0, P0, K_ss, Pp_ss, Pf_ss, H, tol, hf, vf, nu, z):  # type: ignore[no-untyped-def]
    """Filter into ``hf``, ``vf`` (nh, N), ``nu`` (m, N, zeros) and ``z`` (m, N, NaN: the
    normalised sequential innovations of the samples whose covariance is propagated),
    allocated by numpy (which asks for transparent huge pages: far fewer page faults on
    first touch). Segment ``j`` starts at mean ``X0[j]`` and covariance ``P0[j]`` (a piece of
    a split log starts at the steady one, drillscope.estimation.split)."""
    N, m = y.shape
    n = X0.shape[1]
    nh = H.shape[0]
    slot = np.full(N, -1, np.int64)
    cap = max(16, N // 64)
    p_store = np.empty((cap, n, n))
    d_store = np.empty((cap, n))
    n_store = 0
    A0, B0 = Ad[0], Bd[0]
    AT0, KT = np.ascontiguousarray(A0.T), np.ascontiguousarray(K_ss.T)
    hcols, hw, hn = _sparse_rows(H)
    x = np.empty(n)
    xp = np.empty(n)
    P = np.empty((n, n))
    tmp = np.empty((n, n))
    kv = np.empty(n)
    steady = False  # the current posterior covariance is Pf_ss
    seg = 0
    k = np.int64(0)  # not the literal 0: one compile of _forward_steady, not two
    while k < N:
        if steady:
            k = _forward_steady(k, y, u, classes, AT0, B0, idx, KT, hcols, hw, hn, x, xp, hf, nu)
            if k == N:
                break
        c = classes[k]
        if c < 0:  # (re)start
            for i in range(n):
                xp[i] = X0[seg, i]
                for j in range(n):
                    P[i, j] = P0[seg, i, j]
            seg += 1
            steady = False
        elif c == 0:
            uk = u[k - 1]
            for i in range(n):
                acc = B0[i] * uk
                for j in range(n):
                    acc += A0[i, j] * x[j]
                xp[i] = acc
        else:
            uk = u[k - 1]
            for i in range(n):
                acc = Bd[c, i] * uk
                for j in range(n):
                    acc += Ad[c, i, j] * x[j]
                xp[i] = acc
        if c >= 0 and not (steady and c == 0):
            if steady:
                _copy(P, Pf_ss)
            _predict_cov(Ad[c], P, Qd[c], P, tmp)  # reads P into tmp before writing it
            steady = False
        complete = True
        for r in range(m):
            v = y[k, r] - xp[idx[r]]
            if np.isnan(v):
                complete = False
            else:
                nu[r, k] = v
        for i in range(n):
            x[i] = xp[i]
        if steady and complete:  # prior covariance is Pp_ss: steady gain
            for i in range(n):
                acc = 0.0
                for r in range(m):
                    acc += K_ss[i, r] * nu[r, k]
                x[i] += acc
        else:
            if steady:  # prior is Pp_ss, materialise it
                _copy(P, Pp_ss)
                steady = False
            for r in range(m):
                if np.isnan(y[k, r]):
                    continue
                q = idx[r]
                s = P[q, q] + R[r]
                innov = y[k, r] - x[q]
                z[r, k] = innov / np.sqrt(s)
                for i in range(n):
                    kv[i] = P[i, q] / s
                    x[i] += kv[i] * innov
                for i in range(n):  # Joseph form for a unit measurement row, symmetric
                    for j in range(i, n):
                        tmp[i, j] = P[i, j] - kv[i] * P[q, j] - P[i, q] * kv[j] + s * kv[i] * kv[j]
                for i in range(n):
                    for j in range(i, n):
                        P[i, j] = tmp[i, j]
                        P[j, i] = tmp[i, j]
            if complete and c == 0 and _near(P, Pf_ss, tol):
                steady = True
            else:
                if n_store == cap:
                    cap *= 2
                    grown_p, grown_d = np.empty((cap, n, n)), np.empty((cap, n))
                    for s_ in range(n_store):
                        _copy(grown_p[s_], p_store[s_])
                    _copy(grown_d[:n_store], d_store[:n_store])
                    p_store, d_store = grown_p, grown_d
                _copy(p_store[n_store], P)
                for i in range(n):
                    d_store[n_store, i] = x[i] - xp[i]
                slot[k] = n_store
                n_store += 1
        for a in range(nh):
            acc = 0.0
            for i in range(n):
                acc += H[a, i] * x[i]
            hf[a, k] = acc
            if not steady:
                vf[a, k] = _quad(H, P, a)
        k += 1
    return slot, p_store[:n_store], d_store[:n_store]


@njit
def _backward_steady(k, hf, vf, nu, classes, slot, K, GT, hcols, hw, hn, vs_ss, lam, e):  # type: ignore[no-untyped-def]
    """Steady smoother steps downwards from sample ``k`` while both it and the next sample
    ran at the filter's steady state; returns the first sample it did not process.
    ``GT`` is the transposed gain (see :func:`_forward_steady`)."""
    nh = hf.shape[0]
    n = lam.shape[0]
    m = nu.shape[0]
    while k >= 0 and classes[k + 1] == 0 and slot[k] < 0 and slot[k + 1] < 0:
        for i in range(n):
            e[i] = lam[i]
        for r in range(m):
            v = nu[r, k + 1]
            for i in range(n):
                e[i] += K[i, r] * v
        for i in range(n):
            lam[i] = 0.0
        for j in range(n):
            ej = e[j]
            for i in range(n):
                lam[i] += GT[j, i] * ej
        for a in range(nh):
            acc = hf[a, k]
            for q in range(hn[a]):
                acc += hw[a, q] * lam[hcols[a, q]]
            hf[a, k] = acc
            vf[a, k] = vs_ss[a]
        k -= 1
    return k


@njit
def _backward(hf, vf, nu, classes, Ad, Qd, slot, p_store, d_store, K_ss, Pf_ss, Pp_ss, G_ss, Ps_ss, H, tol):  # type: ignore[no-untyped-def]
    """Smooth in place: ``hf`` and ``vf`` become the smoothed means and variances.

    Works on the correction ``λ_k = xs_k − xf_k = G_k (λ_{k+1} + δ_{k+1})``, where
    ``δ_{k+1} = xf_{k+1} − xp_{k+1}`` is the filter's update at ``k + 1`` (``K ν`` where
    steady), so the filtered states themselves are never stored.
    """
    nh = hf.shape[0]
    N = classes.shape[0]  # the samples smoothed: all of ``hf``'s, or its first (a split piece, estimation.split)
    n = Pf_ss.shape[0]
    m = nu.shape[0]
    vs_ss = np.empty(nh)
    for a in range(nh):
        vs_ss[a] = _quad(H, Ps_ss, a)
    lam = np.zeros(n)
    e = np.empty(n)
    GT_ss = np.ascontiguousarray(G_ss.T)
    hcols, hw, hn = _sparse_rows(H)
    Ps = np.empty((n, n))
    Pp = np.empty((n, n))
    G = np.empty((n, n))
    tmp = np.empty((n, n))
    tmp2 = np.empty((n, n))
    M, W, Z = np.empty((n, n)), np.empty((n, n)), np.zeros((n, n))
    ps_steady = False
    k = N - 1
    while k >= 0:
        if ps_steady and k < N - 1:
            k = _backward_steady(k, hf, vf, nu, classes, slot, K_ss, GT_ss, hcols, hw, hn, vs_ss, lam, e)
            if k < 0:
                break
        if k == N - 1 or classes[k + 1] < 0:  # last sample of a segment
            lam[:] = 0.0
            ps_steady = False
            _copy(Ps, p_store[slot[k]] if slot[k] >= 0 else Pf_ss)
        else:
            c = classes[k + 1]
            if slot[k + 1] >= 0:
                for i in range(n):
                    e[i] = lam[i] + d_store[slot[k + 1], i]
            else:
                for i in range(n):
                    acc = lam[i]
                    for r in range(m):
                        acc += K_ss[i, r] * nu[r, k + 1]
                    e[i] = acc
            gain_ss = slot[k] < 0 and c == 0
            Pf = p_store[slot[k]] if slot[k] >= 0 else Pf_ss
            if gain_ss:
                _copy(G, G_ss)
                _copy(Pp, Pp_ss)
            else:
                _predict_cov(Ad[c], Pf, Qd[c], Pp, tmp)
                for i in range(n):  # Gᵀ = Pp⁻¹ (Ad Pf)
                    for j in range(n):
                        acc = 0.0
                        for q in range(n):
                            acc += Ad[c, i, q] * Pf[q, j]
                        tmp[i, j] = acc
                _copy(G, np.linalg.solve(Pp, tmp).T)
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc += G[i, j] * e[j]
                lam[i] = acc
            if not (gain_ss and ps_steady):
                if ps_steady:
                    _copy(Ps, Ps_ss)
                    ps_steady = False
                # Ps_k = Pf_k + G (Ps_{k+1} − Pp) Gᵀ in Joseph form, a sum of covariances (stays
                # positive where the plain form loses it on ill-conditioned logs):
                # (I − G A) Pf (I − G A)ᵀ + G (Q + Ps_{k+1}) Gᵀ
                for i in range(n):
                    for j in range(n):
                        acc = 1.0 if i == j else 0.0
                        for q in range(n):
                            acc -= G[i, q] * Ad[c, q, j]
                        M[i, j] = acc
                        W[i, j] = Qd[c, i, j] + Ps[i, j]
                _predict_cov(G, W, Z, tmp2, tmp)
                _predict_cov(M, Pf, tmp2, Ps, tmp)
                if gain_ss and _near(Ps, Ps_ss, tol):
                    ps_steady = True
        for a in range(nh):
            acc = hf[a, k]
            for i in range(n):
                acc += H[a, i] * lam[i]
            hf[a, k] = acc
            vf[a, k] = vs_ss[a] if ps_steady else _quad(H, Ps, a)
        k -= 1


@dataclass(frozen=True)
class FilterResult:
    """Filtered means and variances, and what the smoother needs.

    Attributes
    ----------
    mean, var : ndarray, shape (nh, N)
        Filtered means and variances of the rows of ``H``.
    innovation : ndarray, shape (m, N)
        Measurement minus predicted measurement (0 where missing).
    normalized : ndarray, shape (m, N)
        The sequential innovations, each over its standard deviation (NaN where missing):
        independent standard normal variables where the model is right (the Cholesky
        factor of the innovation covariance whitens ``innovation``).
    slot : ndarray of int64, shape (N,)
        Index into the stores for samples whose covariance was propagated, ``-1`` where the
        filter ran at its steady state.
    covariance, update : ndarray, shapes (k, n, n), (k, n)
        Posterior covariance and the update ``xf − xp`` of those samples.
    """

    mean: np.ndarray
    var: np.ndarray
    innovation: np.ndarray
    normalized: np.ndarray
    slot: np.ndarray
    covariance: np.ndarray
    update: np.ndarray


def kalman_filter(y: np.ndarray, u: np.ndarray, classes: np.ndarray, disc: Discrete, idx: np.ndarray,
                  R: np.ndarray, X0: np.ndarray, P0: np.ndarray, steady: Steady, H: np.ndarray,
                  variances: bool = True) -> FilterResult:
    """Run the filter over a whole log.

    Parameters
    ----------
    y : ndarray, shape (N, m)
        Measurements, NaN where missing.
    u : ndarray, shape (N,)
        Input held from each sample to the next (finite).
    classes : ndarray of int32, shape (N,)
        Step class of each sample, ``-1`` at (re)starts (drillscope.estimation.discretize.step_classes).
    disc : Discrete
        Discrete matrices per step class.
    idx : ndarray of int64, shape (m,)
        State measured by each column of ``y``.
    R : ndarray, shape (m,)
        Measurement-noise variances.
    X0 : ndarray, shape (segments, n)
        Initial mean of each segment.
    P0 : ndarray, shape (n, n)
        Initial covariance of every segment.
    steady : Steady
        Steady state at the median step (class 0).
    H : ndarray, shape (nh, n)
        Rows whose means and variances are returned per sample.
    variances : bool
        Fill ``var`` at the steady samples too; without it (enough for the smoother, which
        writes its own) ``var`` is only defined where ``slot >= 0``.
    """
    H = np.ascontiguousarray(H, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    mean, var, innovation = (np.empty((H.shape[0], y.shape[0])), np.empty((H.shape[0], y.shape[0])),
                             np.zeros(y.shape[::-1]))
    normalized = np.full(y.shape[::-1], np.nan)
    idx = np.asarray(idx, dtype=np.int64)
    out = _forward(y, np.ascontiguousarray(u, dtype=np.float64), classes, disc.Ad, disc.Bd, disc.Qd,
                   idx, np.asarray(R, dtype=np.float64), X0, segment_priors(P0, X0.shape[0]), steady.K, steady.Pp,
                   steady.Pf, H, STEADY_TOL, mean, var, innovation, normalized)
    result = FilterResult(mean, var, innovation, normalized, *out)
    finish_filter(result, idx, R, steady, H, variances)
    return result


def segment_priors(P0: np.ndarray, segments: int) -> np.ndarray:
    """``P0`` for each of ``segments`` (the filter kernel's layout, shape (segments, n, n))."""
    return np.repeat(np.asarray(P0, dtype=np.float64)[None], segments, axis=0)  # a writeable copy: one kernel type


def finish_filter(result: FilterResult, idx: np.ndarray, R: np.ndarray, steady: Steady, H: np.ndarray,
                  variances: bool) -> None:
    """Fill in, in place, what the filter kernel leaves to numpy at the steady samples
    (``slot < 0``): their normalised innovations and, with ``variances``, their variances."""
    # the steady samples' innovations (prior covariance Pp): whitened by the Cholesky factor
    # of their covariance, which is what the sequential updates do
    at_steady = result.slot < 0
    S = steady.Pp[np.ix_(idx, idx)] + np.diag(R)
    result.normalized[:, at_steady] = np.linalg.solve(np.linalg.cholesky(S), result.innovation[:, at_steady])
    if variances:
        steady_var = np.einsum("ai,ij,aj->a", H, steady.Pf, H)
        result.var[:, at_steady] = steady_var[:, None]


def rts_smoother(result: FilterResult, classes: np.ndarray, disc: Discrete, steady: Steady,
                 H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rauch-Tung-Striebel smoothing of a :func:`kalman_filter` result.

    Returns the smoothed means and variances of the rows of ``H``, shapes (nh, N), written
    over ``result.mean`` and ``result.var`` (copy them first to keep the filtered ones).
    Segments separated by restarts are smoothed apart.
    """
    _backward(result.mean, result.var, result.innovation, classes, disc.Ad, disc.Qd, result.slot,
              result.covariance, result.update, steady.K, steady.Pf, steady.Pp, steady.G, steady.Ps,
              np.ascontiguousarray(H, dtype=np.float64), STEADY_TOL)
    return result.mean, result.var


#: The compiled kernels of this module an analysis calls from Python, in the order it first calls
#: them (drillscope.pipeline.analysis.preload_kernels loads their cached code early).
KERNELS = ("_forward", "_backward")
