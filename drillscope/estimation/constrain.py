"""The bit cannot turn backwards: the estimates of a turning string constrained to a bit
that does not turn against it (docs/model.md, 13).

The Kalman smoother's estimate of each sample is a Gaussian over the state. While the bit
sticks, its true speed is zero, and the linear smoother, which cannot follow the stick's
kink, puts the mean below zero: it undershoots. The bit of a string the top drive turns
forwards is held by its friction, never turned backwards, so the estimate is the most
likely state with ``ω_b ≥ 0`` (``≤ 0`` for a string turning backwards): the mode of the
Gaussian truncated there, the estimate projection of a constrained Kalman filter (Simon,
*Kalman filtering with state constraints: a survey of linear and nonlinear algorithms*, IET
Control Theory Appl. 4 (2010) 1303-1318). Where the mean ``μ`` is below zero it is the bit
held, ``ω_b = 0``, and every other state ``x`` (the friction torque, the twist) is the
Gaussian's conditional mean given it, with ``C`` its covariance with the bit speed and
``σ²`` the bit speed's variance::

    x = μ_x + C/σ² (0 − μ)

so that during a stick the friction the estimate shows is the one consistent with the
wound string holding the bit still. The standard deviations are left as they are: the
±2σ band is the smoother's on both sides of a stick and covers the held bit. Where the top
drive is stopped (``|surface speed|`` at most
:data:`drillscope.estimation.estimator.STOP_SPEED`; the angle's rate over a second where
the speed is not logged, :func:`turning_speed`) nothing is constrained: the string unwinds
and the bit may turn back. The causal filter's estimate (``bit_speed_filtered``,
and the table of ``--causal``: the paper's filter) and its innovations are left as they are:
the model-fit test reads the model, not the constraint. Measured against the simulator's truth (docs/model.md, 13):
on the ``pi`` and ``lqg`` presets the bit-speed RMS falls from 0.618 to 0.581 and from
0.906 to 0.873 rad/s and the friction's while stuck from 858 to 836 and from 771 to
684 N·m; the mean of the truncated Gaussian (its MMSE) was tried too and lifts the held
bit above the stick speed (the stuck share of ``lqg`` from 9.0 to 2.5 % against a true
11.8 %).

The covariances ``C`` come from rows ``ω_b·s + x`` the smoother reports beside the states
(:func:`cross_rows`): ``C = (Var[ω_b s + x] − s² σ² − σ_x²) / (2 s)``, ``s`` chosen so that
both parts weigh alike at the steady state.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cross_rows", "constrain_bit", "turning_speed", "TURNING", "HELD", "BELOW_BAND", "ANGLE_SPAN"]

#: Codes of :func:`constrain_bit`'s per-sample result (0: the top drive stopped, not
#: constrained): the string turning (``TURNING``), and of those, the bit held at zero, its
#: mean below zero (``HELD``) or more than two standard deviations below (``BELOW_BAND``:
#: an undershoot the model's own band does not cover).
TURNING, HELD, BELOW_BAND = 1, 2, 3


def cross_rows(bit: np.ndarray, others: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``bit·s + other`` for each row of ``others`` and their factors ``s``.

    Parameters
    ----------
    bit : ndarray, shape (n,)
        The row selecting the bit speed.
    others : ndarray, shape (k, n)
        The rows constrained with it (friction torque, twist).
    P : ndarray, shape (n, n)
        A typical covariance (the steady state's), for the factors.
    """
    vb = float(bit @ P @ bit)
    vo = np.einsum("ai,ij,aj->a", others, P, others)
    scale = np.sqrt(np.where((vb > 0) & (vo > 0), vo / max(vb, 1e-300), 1.0))
    return others + scale[:, None] * bit[None, :], scale


#: The top drive's turning is read from its angle over this span [s] where the log has no
#: surface speed (a sample-to-sample difference of an encoder's angle is its noise: 1 mrad
#: at 1 kHz is 1.4 rad/s).
ANGLE_SPAN = 1.0


def turning_speed(t: np.ndarray, speed: np.ndarray | None, angle: np.ndarray | None) -> np.ndarray:
    """The top drive's speed [rad/s] whose sign :func:`constrain_bit` reads: the surface
    speed where it is logged, else the angle's mean rate over :data:`ANGLE_SPAN` about the
    sample (NaN where neither is known).

    Parameters
    ----------
    t : ndarray
        Time [s], increasing.
    speed, angle : ndarray or None
        The logged surface speed [rad/s] and the unwrapped surface angle [rad], NaN where
        missing (``None`` where the log has no such channel).
    """
    out = np.full(t.size, np.nan) if speed is None else np.asarray(speed, dtype=np.float64)
    if angle is None:
        return out
    ok = np.isfinite(angle)
    if ok.sum() < 2:
        return out
    lo, hi = np.maximum(t - ANGLE_SPAN / 2, t[ok][0]), np.minimum(t + ANGLE_SPAN / 2, t[ok][-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = (np.interp(hi, t[ok], angle[ok]) - np.interp(lo, t[ok], angle[ok])) / (hi - lo)
    return np.where(np.isfinite(out), out, rate)


def constrain_bit(mean: np.ndarray, var: np.ndarray, surface_speed: np.ndarray, stop_speed: float,
                  scale: np.ndarray, hold: bool = True) -> np.ndarray:
    """Constrain, in place, each sample's mean to a bit that does not turn backwards (the
    module notes; the variances are read, not changed).

    Parameters
    ----------
    mean, var : ndarray, shape (1 + 2k, N)
        Means and variances (not standard deviations) of the bit speed [rad/s], of ``k``
        other rows, and of their :func:`cross_rows` (in that order).
    surface_speed : ndarray, shape (N,)
        The top drive's speed [rad/s]: its sign, where beyond ``stop_speed``, is the way the
        bit cannot turn against (NaN: not constrained).
    stop_speed : float
        Surface speed [rad/s] at or below which the top drive counts as stopped.
    scale : ndarray, shape (k,)
        The factors of the cross rows.
    hold : bool
        Hold the bit (default); without it only the turning samples are coded (the causal
        filter's estimate, left as the paper's).

    Returns
    -------
    ndarray of int8, shape (N,)
        Per sample 0 (not constrained), :data:`TURNING`, :data:`HELD` (held: the mean was
        below zero) or :data:`BELOW_BAND` (more than 2σ below).
    """
    k = scale.size
    with np.errstate(invalid="ignore"):
        sign = np.where(surface_speed > stop_speed, 1.0, np.where(surface_speed < -stop_speed, -1.0, 0.0))
    mu, v = mean[0] * sign, var[0]
    with np.errstate(invalid="ignore"):
        idx = np.flatnonzero((sign != 0) & (v > 0) & (mu < 0.0))
    codes = (sign != 0).astype(np.int8)  # TURNING
    if not hold:
        return codes
    m, vv = mu[idx], v[idx]
    codes[idx] = np.where(m < -2.0 * np.sqrt(vv), BELOW_BAND, HELD)
    for j in range(k):  # the others conditioned on the bit held
        row, cross = 1 + j, 1 + k + j
        # the row's covariance with the signed bit speed sign·ω_b
        c = (var[cross, idx] - scale[j] ** 2 * vv - var[row, idx]) / (2.0 * scale[j]) * sign[idx]
        mean[row, idx] -= c / vv * m
    mean[0, idx] = 0.0
    return codes
