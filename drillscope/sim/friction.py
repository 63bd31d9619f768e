"""Hysteretic bit-rock friction, eqs (10)-(15), with an explicit branch rule.

Eq (10) picks the friction branch by the sign of ``φ̇b·φ̈b``, but ``φ̈b`` itself depends on
the friction torque: an algebraic loop. drillscope resolves it explicitly at the current
speed ``a = |φ̇b|``, with ``s = sgn(φ̇b)`` and the driving torque ``T_d`` of eq (7)
(``D = s·T_d`` is its part along the motion):

* ``D > T+ = W·R·f+(a)``: the bit accelerates on the upper branch, ``T_b = s·T+``;
* ``D < T- = W·R·f-(a, 0)``: it decelerates on the lower branch, ``T_b = s·T-``;
* otherwise (``T- <= D <= T+``) neither branch is self-consistent and the **band rule**
  decides (:data:`BAND_RULES`): ``mean`` (default, ``T_b = s(T+ + T-)/2``, which
  reproduces Fig. 7), ``lower`` (``T_b = s·T-``) or ``sliding`` (``φ̈b = 0``, a Filippov
  sliding mode).

The ``τ·φ̈b`` term of eq (14) is resolved by fixed-point iteration (contraction factor
below 0.1 with the paper's constants). The stick rule (15) holds the bit
(``T_b = T_d``, ``φ̈b = 0``) when ``|φ̇b| < Dv`` and the selected branch friction is at
least ``|T_d|``. At ``φ̇b = 0`` the direction is that of ``T_d``.
"""

from __future__ import annotations

import math

from .._numba import njit, njit_inline

__all__ = ["f_plus", "f_minus", "bit_torque", "BAND_RULES"]

#: Names of the band rules, in the order of their integer codes.
BAND_RULES = ("mean", "lower", "sliding")

# Friction constants in the packed parameter vector (drillscope.sim.model.pack_string).
_A1, _A2, _F0, _F2, _F, _DF, _NU, _TAU, _DV = range(22, 31)
_FIXED_POINT_ITERATIONS = 3


@njit_inline
def f_plus(a, fr):  # type: ignore[no-untyped-def]
    """Upper (accelerating) branch ``f+`` of eq (11) at speed ``a`` [rad/s]; dimensionless."""
    return math.tanh(a) + fr[_A1] * a / (1.0 + fr[_A2] * a * a)


@njit
def f_minus(a, acc, fr):  # type: ignore[no-untyped-def]
    """Lower (decelerating) branch ``f-`` of eqs (12)-(14).

    ``a`` is the speed [rad/s] and ``acc`` the acceleration along the motion [rad/s²].
    """
    f1 = fr[_F] + fr[_DF] / (1.0 + abs(a) / fr[_NU])
    u = (a - fr[_TAU] * acc) / fr[_NU]
    g = 1.0 / (1.0 + u * u)
    return fr[_F0] - (f1 - fr[_F2]) / fr[_F2] * g


@njit_inline
def bit_torque(w, Td, WR, Jb, fr, rule):  # type: ignore[no-untyped-def]
    """Bit-rock torque ``T_b`` and branch friction ``T_f`` [N·m].

    Parameters
    ----------
    w : float
        Bit speed φ̇b [rad/s].
    Td : float
        Non-friction torque on the bit, ``kb(φc-φb) + cb(φ̇c-φ̇b) - cm·φ̇b`` [N·m].
    WR : float
        Weight on bit times collar radius [N·m].
    Jb : float
        Bit inertia [kg·m²].
    fr : ndarray
        Packed parameters (:func:`drillscope.sim.model.pack_string`).
    rule : int
        Index into :data:`BAND_RULES`.

    Returns
    -------
    (T_b, T_f) : tuple of float
    """
    if w > 0.0:
        s = 1.0
    elif w < 0.0:
        s = -1.0
    elif Td > 0.0:
        s = 1.0
    elif Td < 0.0:
        s = -1.0
    else:
        return 0.0, 0.0
    a = abs(w)
    D = s * Td
    t_plus = WR * f_plus(a, fr)
    # eq (12) as t_minus(acc) = WR·(f0 - k1·g(acc)); only g depends on the acceleration
    inv_nu = 1.0 / fr[_NU]
    k1 = (fr[_F] + fr[_DF] / (1.0 + a * inv_nu) - fr[_F2]) / fr[_F2]
    u0 = a * inv_nu
    t_minus0 = WR * (fr[_F0] - k1 / (1.0 + u0 * u0))
    if D > t_plus:
        mag = t_plus
    elif rule == 2 and D >= t_minus0:
        mag = D
    else:
        # lower branch (or the mean with it in the band): resolve the τ·φ̈b term of eq (14)
        upper = 0.0 if (D < t_minus0 or rule == 1) else 1.0
        c_acc = fr[_TAU] * inv_nu / Jb
        mag = t_minus0
        for _ in range(_FIXED_POINT_ITERATIONS):
            u = u0 - c_acc * (D - mag)
            t_minus = WR * (fr[_F0] - k1 / (1.0 + u * u))
            mag = t_minus + upper * 0.5 * (t_plus - t_minus)
    t_f = s * mag
    if a < fr[_DV] and mag >= abs(Td):
        return Td, t_f
    return t_f, t_f
