"""Top-drive controllers closed around the high-fidelity model.

Three controllers, each a thin object that packs itself into the vector the compiled
integrator reads:

* :class:`OpenLoop`: constant motor torque (energy checks, free run-down).
* :class:`PI`: the paper's reference case, PI on top-drive speed.
* :class:`LQG`: the paper's Fig. 5 loop: the Kalman estimator of eq (27), driven by the
  surface measurements ``(φr, φ̇r)`` and the applied torque only, feeding control law (30)
  with the LQR gains of eq (31).

Motor torque is clamped to ``[0, torque_limit]``. With ``anti_windup`` (default) the
integrators stop while the clamp is active and the error would drive further into it
(conditional integration).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from .._numba import njit, njit_inline
from ..string.params import DrillString
from ..string.reduced import reduced_model

if TYPE_CHECKING:
    from ..string.design import Design
    from ..string.reduced import ReducedModel

__all__ = ["OpenLoop", "PI", "LQG", "Controller", "KINDS"]

KINDS = ("open", "pi", "lqg")

# packed controller vector
_KIND, _SETPOINT, _KP, _KI, _LIMIT, _TORQUE, _AW = range(7)
_K0 = 7  # four LQR gains
_L0 = 11  # 5x2 Kalman gain, row-major
_A0 = 21  # 5x5 A0, row-major
_B0 = 46  # 5 B0
N_CTL = 51


@dataclass(frozen=True)
class OpenLoop:
    """Constant motor torque ``torque`` [N·m] (clamped to ``[0, torque_limit]``)."""

    torque: float = 0.0
    torque_limit: float = 1e5
    #: State entries the integrator moves: the plant and the (unused) integral.
    moving_states = 13

    def pack(self, string: DrillString) -> np.ndarray:
        v = np.zeros(N_CTL)
        v[_KIND], v[_TORQUE], v[_LIMIT] = 0, self.torque, self.torque_limit
        return v


@dataclass(frozen=True)
class PI:
    """PI control of top-drive speed.

    ``T = kp·(v_ref - φ̇r) + ki·∫(v_ref - φ̇r)dt`` clamped to ``[0, torque_limit]``.

    Attributes
    ----------
    setpoint : float
        Reference speed v_ref [rad/s].
    kp : float
        Proportional gain [N·m·s/rad].
    ki : float
        Integral gain [N·m/rad].
    torque_limit : float
        Motor torque limit [N·m].
    anti_windup : bool
        Conditional integration while clamped.
    """

    setpoint: float = 11.6
    kp: float = 1e4
    ki: float = 2e3
    torque_limit: float = 1e5
    anti_windup: bool = True
    #: State entries the integrator moves: the plant and the speed-error integral.
    moving_states = 13

    def pack(self, string: DrillString) -> np.ndarray:
        v = np.zeros(N_CTL)
        v[_KIND], v[_SETPOINT], v[_KP], v[_KI] = 1, self.setpoint, self.kp, self.ki
        v[_LIMIT], v[_AW] = self.torque_limit, float(self.anti_windup)
        return v


@dataclass(frozen=True)
class LQG:
    """LQR law (30) on Kalman estimates (27), both designed on the reduced model.

    Attributes
    ----------
    setpoint : float
        Reference speed v_ref [rad/s].
    Qc, Rc, Qn, Rn
        Design weights, see :func:`drillscope.string.design.design`; defaults are the paper's.
    torque_limit : float
        Motor torque limit [N·m].
    anti_windup : bool
        Conditional integration of both integral terms of (30) while clamped.
    """

    setpoint: float = 11.6
    Qc: tuple[float, ...] = (200.0, 200.0, 300.0, 300.0)
    Rc: float = 0.01
    Qn: float = 35.0
    Rn: tuple[float, float] = (1e-5, 1e-5)
    torque_limit: float = 1e5
    anti_windup: bool = True
    design_string: DrillString | None = field(default=None, compare=False)
    #: State entries the integrator moves: the plant, both integrals and the estimate.
    moving_states = 19

    def design(self, string: DrillString) -> "tuple[ReducedModel, Design]":
        """The reduced model and its LQG design for the plant ``string`` (cached)."""
        return _lqg_design(self.design_string or string, self.Qc, self.Rc, self.Qn, self.Rn)

    def pack(self, string: DrillString) -> np.ndarray:
        model, d = self.design(string)
        v = np.zeros(N_CTL)
        v[_KIND], v[_SETPOINT], v[_LIMIT] = 2, self.setpoint, self.torque_limit
        v[_AW] = float(self.anti_windup)
        v[_K0:_L0] = d.K
        v[_L0:_A0] = d.L.ravel()
        v[_A0:_B0] = model.A0.ravel()
        v[_B0:N_CTL] = model.B0.ravel()
        return v


Controller = OpenLoop | PI | LQG


@lru_cache(maxsize=32)
def _lqg_design(string: DrillString, Qc: tuple[float, ...], Rc: float, Qn: float,
                Rn: tuple[float, float]) -> "tuple[ReducedModel, Design]":
    from ..string.design import design

    model = reduced_model(string)
    return model, design(model, Qc, Rc, Qn, Rn)


@njit_inline
def _clamp(u, limit):  # type: ignore[no-untyped-def]
    return min(max(u, 0.0), limit)


@njit_inline
def _hold(u, limit, err, aw):  # type: ignore[no-untyped-def]
    """True when conditional integration stops the integrator."""
    return aw > 0.5 and ((u > limit and err > 0.0) or (u < 0.0 and err < 0.0))


@njit_inline
def _estimator_row(i, c, s, torque, inn0, inn1):  # type: ignore[no-untyped-def]
    """Row ``i`` of the estimator (27): the derivative of ``s[14 + i]``."""
    acc = c[_B0 + i] * torque
    for j in range(5):
        acc += c[_A0 + 5 * i + j] * s[14 + j]
    acc += c[_L0 + 2 * i] * inn0 + c[_L0 + 2 * i + 1] * inn1
    return acc


@njit
def _lqg(s, c):  # type: ignore[no-untyped-def]
    """:func:`control` for the LQG loop. A called function, not inlined: its indexing of
    the controller tuple at run time would otherwise be compiled into every stage of the
    integrator (first compile 35 s instead of 14 s)."""
    limit = c[_LIMIT]
    ref = c[_SETPOINT]
    err_r = ref - s[4]
    # LQG: control law (30) on the measured surface and estimated bit states
    err_b = ref - s[17]
    u = c[_K0] * s[12] + c[_K0 + 1] * s[13] + c[_K0 + 2] * err_r + c[_K0 + 3] * err_b
    d12, d13 = 0.0, 0.0
    if not _hold(u, limit, c[_K0] * err_r + c[_K0 + 1] * err_b, c[_AW]):
        d12, d13 = err_r, err_b
    torque = _clamp(u, limit)
    # estimator (27): y = [φr, φ̇r] measured at the surface
    inn0 = s[0] - s[14]
    inn1 = s[4] - s[16]
    return torque, (
        d12, d13,
        _estimator_row(0, c, s, torque, inn0, inn1),
        _estimator_row(1, c, s, torque, inn0, inn1),
        _estimator_row(2, c, s, torque, inn0, inn1),
        _estimator_row(3, c, s, torque, inn0, inn1),
        _estimator_row(4, c, s, torque, inn0, inn1),
    )


@njit_inline
def control(s, c):  # type: ignore[no-untyped-def]
    """Motor torque [N·m] and the derivatives of the controller states ``s[12:19]``.

    Controller states: ``s[12]`` surface integral, ``s[13]`` bit integral (LQG),
    ``s[14:19]`` the estimate of ``[φr, φb, φ̇r, φ̇b, x_dm]`` (LQG). ``s`` and ``c`` may be
    arrays or tuples; the derivatives come back as a tuple of seven, so that the compiled
    integrator passes no arrays (and takes no reference counts) in its step loop.
    """
    kind = int(c[_KIND])
    limit = c[_LIMIT]
    if kind == 0:
        return _clamp(c[_TORQUE], limit), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ref = c[_SETPOINT]
    err_r = ref - s[4]
    if kind == 1:
        u = c[_KP] * err_r + c[_KI] * s[12]
        d12 = 0.0
        if not _hold(u, limit, err_r, c[_AW]):
            d12 = err_r
        return _clamp(u, limit), (d12, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return _lqg(s, c)


@njit_inline
def controller(s, c, ds):  # type: ignore[no-untyped-def]
    """Motor torque [N·m]; writes the controller-state derivatives into ``ds[12:19]``
    (:func:`control` with an array for the derivatives)."""
    torque, (ds[12], ds[13], ds[14], ds[15], ds[16], ds[17], ds[18]) = control(s, c)
    return torque
