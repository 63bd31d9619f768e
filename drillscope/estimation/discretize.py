"""Sampled-data form of a linear model: exact zero-order hold and the matching noise.

For a step ``h`` [s] with the input held over the step (zero-order hold),

* ``A_d = e^{A h}`` and ``B_d = ∫₀ʰ e^{A τ} dτ B``, from one matrix exponential of
  ``[[A, B], [0, 0]]·h``;
* a continuous white process noise of intensity ``Q_c`` (``E[w(t) w(s)ᵀ] = Q_c δ(t − s)``)
  becomes ``Q_d = ∫₀ʰ e^{A τ} Q_c e^{Aᵀ τ} dτ`` (Van Loan's method);
* white noise of standard deviation ``σ_u`` on each held input sample adds
  ``B_d σ_u² B_dᵀ`` (the error is held over the step, so it enters exactly like the input);
* a continuous measurement-noise intensity ``R_c`` becomes ``R_d = R_c / h`` (the variance
  of the average of the continuous noise over one sample), used for the paper's weights;
  sensor noise measured on the log is already a per-sample variance.

A step long against the model's fastest dynamics (``‖A‖₁·h`` above :data:`MAX_NORM_STEP`,
e.g. a short, stiff string sampled every second) is discretised at ``h / 2ʲ`` and doubled
``j`` times (``A_{2h} = A_h²``, ``B_{2h} = A_h B_h + B_h``, ``Q_{2h} = A_h Q_h A_hᵀ + Q_h``,
exact): Van Loan's exponential of ``−A·h`` would overflow.

Non-uniform sampling: each step is rounded to :data:`STEP_RESOLUTION` of the median step
and every distinct rounded step is discretised once. The timing error this leaves is at
most half that resolution (0.05 % of a step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._numba import njit
from ..io.strided import median_step

__all__ = ["KERNELS", "Discrete", "discretize", "step_classes", "STEP_RESOLUTION", "MAX_NORM_STEP"]

#: Steps are rounded to this fraction of the median step before discretisation.
STEP_RESOLUTION = 1e-3
#: Largest ``‖A‖₁·h`` discretised in one exponential; longer steps are doubled up to.
MAX_NORM_STEP = 8.0


@dataclass(frozen=True)
class Discrete:
    """Discrete matrices for a set of steps (index 0 is the median step).

    Attributes
    ----------
    steps : ndarray, shape (k,)
        Step lengths [s].
    Ad, Bd, Qd : ndarray, shapes (k, n, n), (k, n), (k, n, n)
    """

    steps: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Qd: np.ndarray


def discretize(A: np.ndarray, B: np.ndarray, Qc: np.ndarray, steps: np.ndarray, input_std: float = 0.0) -> Discrete:
    """Zero-order-hold matrices and process noise for each step in ``steps``.

    Parameters
    ----------
    A, B : ndarray, shapes (n, n), (n, 1)
        Continuous model.
    Qc : ndarray, shape (n, n)
        Continuous process-noise intensity.
    steps : array_like, shape (k,)
        Step lengths [s].
    input_std : float
        Standard deviation of the noise on each input sample [input unit].
    """
    from scipy.linalg import expm

    steps = np.atleast_1d(np.asarray(steps, dtype=np.float64))
    n = A.shape[0]
    norm = float(np.abs(A).sum(axis=0).max())
    doublings = np.maximum(0, np.ceil(np.log2(np.maximum(norm * steps, 1e-300) / MAX_NORM_STEP))).astype(int)
    sub = steps / 2.0 ** doublings
    # Van Loan: expm([[-A, Qc], [0, Aᵀ]]·h) = [[., F12], [0, F22]], Qd = F22ᵀ F12
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -A, Qc, A.T
    E_noise = expm(sub[:, None, None] * M[None])
    H = np.zeros((n + 1, n + 1))
    H[:n, :n], H[:n, n:] = A, B
    E_hold = expm(sub[:, None, None] * H[None])
    Ad = E_hold[:, :n, :n]
    Bd = E_hold[:, :n, n]
    Qd = np.einsum("kji,kjl->kil", E_noise[:, n:, n:], E_noise[:, :n, n:])
    for _ in range(int(doublings.max(initial=0))):
        more = doublings > 0
        a = Ad[more]
        Qd[more] = a @ Qd[more] @ np.swapaxes(a, 1, 2) + Qd[more]
        Bd[more] = np.einsum("kij,kj->ki", a, Bd[more]) + Bd[more]
        Ad[more] = a @ a
        doublings = doublings - more
    Qd = 0.5 * (Qd + np.swapaxes(Qd, 1, 2)) + input_std**2 * Bd[:, :, None] * Bd[:, None, :]
    return Discrete(steps, np.ascontiguousarray(Ad), np.ascontiguousarray(Bd), np.ascontiguousarray(Qd))


@njit
def _classify(t, quantum, nominal, restart_gap):  # type: ignore[no-untyped-def]
    """Per sample: -1 (restart), 0 (the median step) or -2 (another step), and the
    rounded length in ticks of each other step."""
    classes = np.empty(t.size, np.int32)
    ticks = np.zeros(t.size, np.int64)
    classes[0] = -1
    lo, hi = (nominal - 0.5) * quantum, (nominal + 0.5) * quantum
    for k in range(1, t.size):
        dt = t[k] - t[k - 1]
        if dt > restart_gap:
            classes[k] = -1
        elif lo <= dt < hi:
            classes[k] = 0
        else:
            classes[k] = -2
            ticks[k] = np.int64(np.rint(dt / quantum))
    return classes, ticks


def step_classes(t: np.ndarray, restart_gap: float,
                 median: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Classify the steps of a time axis for discretisation.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times [s], increasing.
    restart_gap : float
        Steps longer than this [s] restart the filter.
    median : float, optional
        The median step [s] (:func:`drillscope.io.strided.median_step` of ``t`` by default;
        a chunk of a log takes the whole log's).

    Returns
    -------
    classes : ndarray of int32, shape (N,)
        For sample ``k``, the index into ``steps`` of the step from ``k − 1`` to ``k``;
        ``-1`` where the filter (re)starts (sample 0 and after each long gap).
    steps : ndarray, shape (k,)
        The distinct rounded steps [s], the median step first.
    median : float
        The median step [s].
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    if t.size < 2:
        return np.full(t.size, -1, dtype=np.int32), np.array([1.0]), 1.0
    if median is None:
        median = median_step(t)
    quantum = median * STEP_RESOLUTION
    nominal = int(round(1.0 / STEP_RESOLUTION))
    classes, ticks = _classify(t, quantum, nominal, restart_gap)
    odd = np.flatnonzero(classes == -2)
    uniq, inverse = np.unique(ticks[odd], return_inverse=True)
    classes[odd] = inverse + 1
    steps = np.concatenate([[nominal * quantum], uniq * quantum])
    return classes, steps, median


#: The compiled kernels of this module an analysis calls from Python, in the order it first calls
#: them (drillscope.pipeline.analysis.preload_kernels loads their cached code early).
KERNELS = ("_classify",)
