"""Integration of the high-fidelity model.

:func:`integrate` runs a compiled adaptive Dormand-Prince 5(4) integrator (the method of
``solve_ivp``'s RK45) with the error norm below, and cubic Hermite dense output onto the
output grid; the auxiliary outputs (torques, wall force) are evaluated at every output
instant. The default tolerance ``rtol = 1e-6`` was chosen by the convergence test in
``tests/test_integrate.py``: halving it changes the stick-slip period and peak bit speed far
less than their tolerances (docs/model.md gives the figures). The friction branch is chosen
by an explicit rule (drillscope.sim.friction), so the result does not depend on the step
through the branch choice; branch switches simply cost rejected steps.

Error norm: the RMS over states of ``e_i / (rtol * (scale_i + max(|y_i|, |y_new_i|)))`` with
``scale`` 1 rad, 1 rad/s, 0.01 m, 0.1 m/s for the plant and 1 (10 kN·m for the estimated
friction state) for the controller.

:func:`integrate_reference` integrates the same compiled right-hand side with
``scipy.integrate.solve_ivp``: the independent reference of the tests and the benchmark.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numba import njit
from ..errors import ScenarioError
from ..string.params import DrillString
from .controllers import N_CTL, Controller
from .friction import BAND_RULES
from .model import COUPLINGS, N_AUX, N_PAR, N_STATE, aux_outputs, derivatives, load_tuple, pack_string, rhs, store_tuple

__all__ = ["Trajectory", "integrate", "integrate_reference", "initial_state", "DEFAULT_RTOL"]

#: Default relative tolerance of the adaptive integrator.
DEFAULT_RTOL = 1e-6
#: Largest step [s]; keeps the controller and the wall contact resolved.
MAX_STEP = 0.05
#: Step budget of one integration; beyond it the parameters are too stiff to be useful.
_MAX_STEPS = 20_000_000
_SCALE = np.array([1.0] * 8 + [0.01, 0.01, 0.1, 0.1] + [1.0] * 6 + [1e4])


@dataclass(frozen=True)
class Trajectory:
    """States and outputs at the output instants.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    states : ndarray, shape (n, 19)
        State vector (layout in drillscope.sim.model).
    aux : ndarray, shape (n, 6)
        Motor torque, T_b, T_f, T_d [N·m], wall normal force and friction [N].
    steps, rejected : int
        Accepted and rejected integration steps (0 for the scipy reference).
    """

    t: np.ndarray
    states: np.ndarray
    aux: np.ndarray
    steps: int = 0
    rejected: int = 0


def initial_state(
    *,
    angles: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    speeds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    collar: tuple[float, float, float, float] = (0.03, 0.0, 0.0, 0.0),
) -> np.ndarray:
    """The initial state vector.

    Parameters
    ----------
    angles : φr, φp, φc, φb [rad]
    speeds : φ̇r, φ̇p, φ̇c, φ̇b [rad/s]
    collar : x, y [m], ẋ, ẏ [m/s]; the paper starts at x = 0.03 m, at rest.
    """
    s = np.zeros(N_STATE)
    s[0:4], s[4:8], s[8:12] = angles, speeds, collar
    return s


@njit
def _dopri5(s0, p_arr, c_arr, rule, coupling, dt, n_out, rtol, scale, hmax, n_active):  # type: ignore[no-untyped-def]
    n = s0.shape[0]
    if n != N_STATE or p_arr.shape[0] != N_PAR or c_arr.shape[0] != N_CTL:
        raise ValueError("state or packed parameter vector of the wrong length")
    # The step loop passes no arrays to the (inlined) model: parameters, controller and the
    # stage state go in as tuples and the derivatives come back as tuples. An array passed
    # to a function costs an atomic reference-count increment and decrement per call.
    p = load_tuple(p_arr, N_PAR)
    c = load_tuple(c_arr, N_CTL)
    states = np.empty((n_out, n))
    aux_out = np.empty((n_out, N_AUX))
    # only the first n_active entries move (the controller's ``moving_states``; PI and open
    # loop leave the LQG states at their initial values); the error norm still divides by n
    y = s0.copy()
    ynew = s0.copy()
    tmp = s0.copy()
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    k5, k6, k7 = np.empty(n), np.empty(n), np.empty(n)
    d, aux = derivatives(load_tuple(y, N_STATE), p, c, rule, coupling)
    store_tuple(k1, d)
    for j in range(N_STATE):
        states[0, j] = y[j]
    aux_out[0, 0], aux_out[0, 1], aux_out[0, 2], aux_out[0, 3], aux_out[0, 4], aux_out[0, 5] = aux
    t, h, i_out, n_acc, n_rej = 0.0, min(1e-3, hmax), 1, 0, 0
    t_end = (n_out - 1) * dt
    while i_out < n_out:
        h = min(h, t_end - t)
        if h < 1e-12 * max(1.0, t) or n_acc + n_rej >= _MAX_STEPS:
            return states[:i_out], aux_out[:i_out], n_acc, n_rej
        for j in range(n_active):
            tmp[j] = y[j] + h * (0.2 * k1[j])
        d, _ = derivatives(load_tuple(tmp, N_STATE), p, c, rule, coupling)
        store_tuple(k2, d)
        for j in range(n_active):
            tmp[j] = y[j] + h * (3 / 40 * k1[j] + 9 / 40 * k2[j])
        d, _ = derivatives(load_tuple(tmp, N_STATE), p, c, rule, coupling)
        store_tuple(k3, d)
        for j in range(n_active):
            tmp[j] = y[j] + h * (44 / 45 * k1[j] - 56 / 15 * k2[j] + 32 / 9 * k3[j])
        d, _ = derivatives(load_tuple(tmp, N_STATE), p, c, rule, coupling)
        store_tuple(k4, d)
        for j in range(n_active):
            tmp[j] = y[j] + h * (
                19372 / 6561 * k1[j] - 25360 / 2187 * k2[j] + 64448 / 6561 * k3[j] - 212 / 729 * k4[j]
            )
        d, _ = derivatives(load_tuple(tmp, N_STATE), p, c, rule, coupling)
        store_tuple(k5, d)
        for j in range(n_active):
            tmp[j] = y[j] + h * (
                9017 / 3168 * k1[j] - 355 / 33 * k2[j] + 46732 / 5247 * k3[j] + 49 / 176 * k4[j]
                - 5103 / 18656 * k5[j]
            )
        d, _ = derivatives(load_tuple(tmp, N_STATE), p, c, rule, coupling)
        store_tuple(k6, d)
        for j in range(n_active):
            ynew[j] = y[j] + h * (
                35 / 384 * k1[j] + 500 / 1113 * k3[j] + 125 / 192 * k4[j] - 2187 / 6784 * k5[j]
                + 11 / 84 * k6[j]
            )
        d, _ = derivatives(load_tuple(ynew, N_STATE), p, c, rule, coupling)
        store_tuple(k7, d)
        err = 0.0
        for j in range(n_active):
            e = h * (
                71 / 57600 * k1[j] - 71 / 16695 * k3[j] + 71 / 1920 * k4[j] - 17253 / 339200 * k5[j]
                + 22 / 525 * k6[j] - 1 / 40 * k7[j]
            )
            sc = rtol * (scale[j] + max(abs(y[j]), abs(ynew[j])))
            err += (e / sc) ** 2
        err = math.sqrt(err / n)
        if err <= 1.0:
            t_new = t + h
            while i_out < n_out and i_out * dt <= t_new + 1e-12:
                th = (i_out * dt - t) / h
                h00 = (1.0 + 2.0 * th) * (1.0 - th) ** 2
                h10 = th * (1.0 - th) ** 2
                h01 = th * th * (3.0 - 2.0 * th)
                h11 = th * th * (th - 1.0)
                for j in range(n_active):
                    tmp[j] = h00 * y[j] + h10 * h * k1[j] + h01 * ynew[j] + h11 * h * k7[j]
                for j in range(N_STATE):
                    states[i_out, j] = tmp[j]
                (aux_out[i_out, 0], aux_out[i_out, 1], aux_out[i_out, 2], aux_out[i_out, 3], aux_out[i_out, 4],
                 aux_out[i_out, 5]) = aux_outputs(load_tuple(tmp, N_STATE), p, c, rule)
                i_out += 1
            t = t_new
            for j in range(n_active):
                y[j] = ynew[j]
                k1[j] = k7[j]
            n_acc += 1
            h *= 5.0 if err < 1e-10 else min(5.0, max(0.2, 0.9 * err**-0.2))
        else:
            n_rej += 1
            h *= max(0.2, 0.9 * err**-0.2)
        h = min(h, hmax)
    return states, aux_out, n_acc, n_rej


def _codes(rule: str, coupling: str) -> tuple[int, int]:
    if rule not in BAND_RULES:
        raise ValueError(f"unknown friction rule {rule!r}; use one of {', '.join(BAND_RULES)}")
    if coupling not in COUPLINGS:
        raise ValueError(f"unknown coupling {coupling!r}; use one of {', '.join(COUPLINGS)}")
    return BAND_RULES.index(rule), COUPLINGS.index(coupling)


def integrate(
    string: DrillString,
    controller: Controller,
    duration: float,
    output_rate: float = 100.0,
    *,
    state0: np.ndarray | None = None,
    rtol: float = DEFAULT_RTOL,
    max_step: float = MAX_STEP,
    rule: str = "mean",
    coupling: str = "consistent",
) -> Trajectory:
    """Integrate the model and return states at ``output_rate``.

    Parameters
    ----------
    string : DrillString
        Plant parameters.
    controller : OpenLoop, PI or LQG
        Top-drive controller.
    duration : float
        Simulated time [s].
    output_rate : float
        Output sample rate [Hz].
    state0 : ndarray, optional
        Initial state (:func:`initial_state` by default).
    rtol : float
        Relative tolerance of the adaptive step (see the module docstring).
    max_step : float
        Largest integration step [s].
    rule, coupling : str
        Friction band rule and eccentric coupling (see drillscope.sim.friction, drillscope.sim.model).

    Raises
    ------
    ScenarioError
        When the step size collapses or the step budget runs out (parameters too stiff or
        unstable for the integrator).
    """
    rule_i, coupling_i = _codes(rule, coupling)
    dt = 1.0 / output_rate
    n_out = int(math.floor(duration * output_rate + 1e-9)) + 1
    s0 = initial_state() if state0 is None else np.asarray(state0, dtype=np.float64)
    states, aux, steps, rejected = _dopri5(
        s0, pack_string(string), controller.pack(string), rule_i, coupling_i, dt, n_out,
        rtol, _SCALE, max_step, controller.moving_states,
    )
    if states.shape[0] < n_out:
        t_stop = (states.shape[0] - 1) * dt
        raise ScenarioError(
            f"the integration stopped near t = {t_stop:.3f} s (step collapsed or over "
            f"{_MAX_STEPS} steps); the parameters make the model too stiff or unstable, check "
            "the string, controller and initial values."
        )
    return Trajectory(np.arange(n_out) * dt, states, aux, int(steps), int(rejected))


def integrate_reference(
    string: DrillString,
    controller: Controller,
    duration: float,
    output_rate: float = 100.0,
    *,
    state0: np.ndarray | None = None,
    method: str = "LSODA",
    rtol: float = 1e-8,
    atol: float = 1e-8,
    max_step: float = 0.01,
    max_evaluations: int = 5_000_000,
    rule: str = "mean",
    coupling: str = "consistent",
) -> Trajectory:
    """Integrate the same right-hand side with ``scipy.integrate.solve_ivp``.

    ``max_step`` defaults to 0.01 s: without a step limit LSODA's stiff mode can stall on
    the friction-branch switches (measured: more than 60 s for 150 s of the pi preset at
    several tolerances). More than ``max_evaluations`` right-hand-side calls raise
    ``RuntimeError`` instead of running on.
    """
    from scipy.integrate import solve_ivp

    rule_i, coupling_i = _codes(rule, coupling)
    p, c = pack_string(string), controller.pack(string)
    aux = np.empty(N_AUX)
    calls = [0]

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        calls[0] += 1
        if calls[0] > max_evaluations:
            raise RuntimeError(f"solve_ivp {method} needed more than {max_evaluations} evaluations")
        dy = np.empty(N_STATE)
        rhs(y, p, c, rule_i, coupling_i, dy, aux)
        return dy

    n_out = int(math.floor(duration * output_rate + 1e-9)) + 1
    t_eval = np.arange(n_out) / output_rate
    s0 = initial_state() if state0 is None else np.asarray(state0, dtype=np.float64)
    sol = solve_ivp(f, (0.0, t_eval[-1]), s0, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                    max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    states = sol.y.T.copy()
    aux_out = np.empty((n_out, N_AUX))
    dy = np.empty(N_STATE)
    for i in range(n_out):
        rhs(states[i], p, c, rule_i, coupling_i, dy, aux_out[i])
    return Trajectory(t_eval, states, aux_out)
