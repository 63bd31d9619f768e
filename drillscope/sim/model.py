"""The high-fidelity drill-string model, eqs (2)-(16), as a compiled right-hand side.

State vector (19 entries; the first 12 are the plant, the rest belong to the controller)::

    0 φr   1 φp   2 φc   3 φb      angles [rad]
    4 φ̇r   5 φ̇p   6 φ̇c   7 φ̇b      speeds [rad/s]
    8 x    9 y   10 ẋ   11 ẏ       collar centre position [m] and velocity [m/s]
    12..18 controller states (see drillscope.sim.controllers.controller)

Decisions where the paper is silent or inconsistent (see docs/model.md):

* the lateral equations (5)-(6) are integrated in Cartesian form (they divide by r, and r
  passes through zero);
* the bit's driving torque is the non-friction part of eq (7), not eq (16);
* the eccentric-mass terms of eq (4) are the ones that make (4)-(6) one Lagrangian system
  (``coupling="consistent"``, default); the printed form is kept as ``coupling="paper"``;
* the wall friction opposes the slip velocity (dissipative), and the wall cannot pull
  (``F_r <= 0``);
* the friction-branch rule is explicit (drillscope.sim.friction).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import njit_inline
from ..string.params import DrillString
from .controllers import control
from .friction import bit_torque

# isort: off
from numba.core import cgutils, types  # noqa: E402  (after ._numba, which sets numba's cache folder)
from numba.extending import intrinsic  # noqa: E402
# isort: on

__all__ = ["pack_string", "rhs", "derivatives", "outputs", "aux_outputs", "energy", "N_STATE", "N_AUX", "AUX_NAMES",
           "COUPLINGS"]

N_STATE = 19
#: Auxiliary outputs of :func:`rhs`, in order.
AUX_NAMES = ("motor_torque", "bit_torque", "friction_torque", "driving_torque", "wall_force", "wall_friction")
N_AUX = len(AUX_NAMES)
COUPLINGS = ("consistent", "paper")

(_JR, _JP, _JC, _JB, _KP, _KC, _KB, _CR, _CP, _CC, _CB, _CM, _M, _K, _C, _KW, _CW, _R, _C0,
 _E0, _WR, _MUW) = range(22)
N_PAR = 31  # then the nine friction constants, indices 22..30 (drillscope.sim.friction)


@intrinsic
def load_tuple(typingctx, arr, length):  # type: ignore[no-untyped-def]
    """``arr[:length]`` as a tuple (``length`` a constant; no bounds check).

    Plain loads in place: unlike passing the array to a function, this takes no atomic
    reference count, and unlike a loop it needs no indexing of the tuple at run time.
    """
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and isinstance(length, types.IntegerLiteral)):
        return None
    count = length.literal_value
    sig = types.UniTuple(arr.dtype, count)(arr, length)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        values = [
            builder.load(cgutils.get_item_pointer(context, builder, aryty, ary, [context.get_constant(types.intp, i)]))
            for i in range(count)
        ]
        return context.make_tuple(builder, signature.return_type, values)

    return sig, codegen


@intrinsic
def store_tuple(typingctx, arr, values):  # type: ignore[no-untyped-def]
    """``arr[:len(values)] = values`` with plain stores (no bounds check); see :func:`load_tuple`."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and isinstance(values, types.UniTuple)
            and values.dtype == arr.dtype):
        return None
    sig = types.none(arr, values)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        for i in range(signature.args[1].count):
            ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [context.get_constant(types.intp, i)])
            builder.store(builder.extract_value(args[1], i), ptr)
        return context.get_dummy_value()

    return sig, codegen


def pack_string(string: DrillString) -> np.ndarray:
    """Pack a parameter set into the flat vector the compiled model reads."""
    s, f = string, string.friction
    return np.array(
        [s.Jr, s.Jp, s.Jc, s.Jb, s.kp, s.kc, s.kb, s.cr, s.cp, s.cc, s.cb, s.cm, s.m, s.k,
         s.c, s.kw, s.cw, s.R, s.clearance, s.e0, s.wob * s.R, s.mu_w,
         f.alpha1, f.alpha2, f.f0, f.f2, f.f, f.delta_f, f.nu, f.tau, f.Dv],
        dtype=np.float64,
    )


@njit_inline
def _wall(p, x, y, vx, vy, wc):  # type: ignore[no-untyped-def]
    """Collar-wall geometry and contact: e_r, ṙ, r·θ̇, slip velocity v, F_r, F_θ."""
    r = math.sqrt(x * x + y * y)
    if r > 0.0:
        erx, ery = x / r, y / r
    else:
        erx, ery = 1.0, 0.0
    rdot = vx * erx + vy * ery
    rthdot = vy * erx - vx * ery  # r·θ̇
    v = rthdot + p[_R] * wc  # slip velocity of the contact point
    f_r = 0.0
    if r >= p[_C0]:
        f_r = min(-p[_KW] * (r - p[_C0]) - p[_CW] * rdot, 0.0)
    f_th = 0.0
    if v > 0.0:
        f_th = p[_MUW] * f_r
    elif v < 0.0:
        f_th = -p[_MUW] * f_r
    return erx, ery, rdot, rthdot, v, f_r, f_th


@njit_inline
def aux_outputs(s, p, c, rule):  # type: ignore[no-untyped-def]
    """The auxiliary outputs of :func:`derivatives` alone (same formulas, no accelerations)."""
    torque, _dc = control(s, c)
    t_drive = p[_KB] * (s[2] - s[3]) + p[_CB] * (s[6] - s[7]) - p[_CM] * s[7]
    _erx, _ery, _rdot, _rthdot, _v, f_r, f_th = _wall(p, s[8], s[9], s[10], s[11], s[6])
    t_b, t_f = bit_torque(s[7], t_drive, p[_WR], p[_JB], p, rule)
    return torque, t_b, t_f, t_drive, f_r, f_th


@njit_inline
def outputs(s, p, c, rule, scratch, aux):  # type: ignore[no-untyped-def]
    """The auxiliary outputs of :func:`rhs` alone, written into ``aux`` (``scratch`` is unused)."""
    aux[0], aux[1], aux[2], aux[3], aux[4], aux[5] = aux_outputs(s, p, c, rule)


@njit_inline
def derivatives(s, p, c, rule, coupling):  # type: ignore[no-untyped-def]
    """Time derivative of the state ``s`` and the auxiliary outputs, as two tuples.

    The form the compiled integrator calls: ``s``, ``p`` and ``c`` may be tuples (or
    arrays), and nothing is written, so its step loop passes no arrays and takes no
    reference counts. :func:`rhs` is the same with output arrays.

    Returns
    -------
    ds : tuple of 19 float
        Derivative of the state.
    aux : tuple of 6 float
        Motor torque, T_b, T_f, T_d [N·m], wall normal force, wall friction [N].
    """
    torque, dc = control(s, c)
    wr, wp, wc, wb = s[4], s[5], s[6], s[7]
    x, y, vx, vy = s[8], s[9], s[10], s[11]
    t_pipe = p[_KP] * (s[0] - s[1]) + p[_CP] * (wr - wp)
    t_coll = p[_KC] * (s[1] - s[2]) + p[_CC] * (wp - wc)
    t_bit = p[_KB] * (s[2] - s[3]) + p[_CB] * (wc - wb)
    t_drive = t_bit - p[_CM] * wb

    erx, ery, rdot, rthdot, v, f_r, f_th = _wall(p, x, y, vx, vy, wc)
    cv = p[_C] * abs(v)
    fx = f_r * erx - f_th * ery - p[_K] * x - cv * vx
    fy = f_r * ery + f_th * erx - p[_K] * y - cv * vy

    cphi, sphi = math.cos(s[2]), math.sin(s[2])
    e0 = p[_E0]
    if coupling == 0:
        t_ecc = p[_R] * f_th - e0 * (cphi * fy - sphi * fx)
    else:
        d = s[2] - math.atan2(y, x)
        sd, cd = math.sin(d), math.cos(d)
        t_ecc = f_r * e0 * sd + f_th * (p[_R] - e0 * cd) - cv * e0 * (rdot * sd + rthdot * cd)
    acc_c = (t_coll - t_bit + t_ecc) / p[_JC]

    t_b, t_f = bit_torque(wb, t_drive, p[_WR], p[_JB], p, rule)

    ds = (
        wr, wp, wc, wb,
        (torque - p[_CR] * wr - t_pipe) / p[_JR],
        (t_pipe - t_coll) / p[_JP],
        acc_c,
        (t_drive - t_b) / p[_JB],
        vx, vy,
        fx / p[_M] + e0 * (wc * wc * cphi + acc_c * sphi),
        fy / p[_M] + e0 * (wc * wc * sphi - acc_c * cphi),
        dc[0], dc[1], dc[2], dc[3], dc[4], dc[5], dc[6],
    )
    return ds, (torque, t_b, t_f, t_drive, f_r, f_th)


@njit_inline
def rhs(s, p, c, rule, coupling, ds, aux):  # type: ignore[no-untyped-def]
    """Time derivative of the state ``s``, written into ``ds``; outputs into ``aux``.

    Parameters
    ----------
    s : ndarray, shape (19,)
        State.
    p : ndarray
        Packed parameters (:func:`pack_string`).
    c : ndarray
        Packed controller (drillscope.sim.controllers).
    rule : int
        Friction band rule (drillscope.sim.friction.BAND_RULES).
    coupling : int
        Index into :data:`COUPLINGS`.
    ds : ndarray, shape (19,)
        Output derivative.
    aux : ndarray, shape (6,)
        Output: motor torque, T_b, T_f, T_d [N·m], wall normal force, wall friction [N].
    """
    d, a = derivatives(s, p, c, rule, coupling)
    store_tuple(ds, d)
    store_tuple(aux, a)


def energy(states: np.ndarray, string: DrillString) -> np.ndarray:
    """Total mechanical energy [J] of plant states, shape (n, >=12) or (>=12,).

    Kinetic (torsional, and the collar's translation at its mass centre), torsional
    springs, bending spring and wall spring. With no motor torque and no WOB it never
    rises (the model is dissipative).
    """
    q = np.atleast_2d(states)
    s = string
    wr, wp, wc, wb = q[:, 4], q[:, 5], q[:, 6], q[:, 7]
    vgx = q[:, 10] - s.e0 * wc * np.sin(q[:, 2])
    vgy = q[:, 11] + s.e0 * wc * np.cos(q[:, 2])
    r = np.hypot(q[:, 8], q[:, 9])
    kinetic = 0.5 * (s.Jr * wr**2 + s.Jp * wp**2 + s.Jc * wc**2 + s.Jb * wb**2) + 0.5 * s.m * (
        vgx**2 + vgy**2
    )
    springs = 0.5 * (
        s.kp * (q[:, 0] - q[:, 1]) ** 2 + s.kc * (q[:, 1] - q[:, 2]) ** 2 + s.kb * (q[:, 2] - q[:, 3]) ** 2
    )
    lateral = 0.5 * s.k * r**2 + 0.5 * s.kw * np.maximum(r - s.clearance, 0.0) ** 2
    out = kinetic + springs + lateral
    return out if states.ndim == 2 else out[0]
