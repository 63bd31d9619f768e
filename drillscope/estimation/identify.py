"""The string learned from the log: maximum likelihood over the Kalman filter's innovations.

Where the string's parameters are unknown (no geometry, or a geometry that does not fit the
log: drillscope.estimation.fit), a few physical parameters of the ``chain`` estimator model
are chosen to make the log most likely. For parameters ``θ`` the steady-state Kalman filter
(drillscope.estimation.kalman, every (re)start from the steady prior covariance) predicts
each surface-speed sample from the torque before it; its innovations ``ν_k`` are independent
normal with covariance ``S`` where the model is right, and the negative log-likelihood is::

    NLL(θ) = ½ Σ_k (log det S + ν_kᵀ S⁻¹ ν_k)

over the samples after a burn-in of :data:`BURN_IN_PERIODS` natural periods of the start
string at each (re)start (the same samples for every ``θ``, so that the objective is
smooth).

Parameters (all positive, estimated as logarithms within :data:`BOUNDS`, relative to the
start string, docs/model.md section 17); :data:`FREE` are identified by default, the others
held at the start (set free, they run to their bounds on stick-slip logs: the likelihood
rewards a string that hides the bit-rock torque's jumps, which the estimator's random-walk
friction does not describe, from the surface):

* ``period``: factor ``p`` on every natural period (springs kp, kc, kb by ``1/p``,
  inertias Jp, Jc, Jb by ``p``);
* ``impedance``: factor ``m`` on the string's impedance ``sqrt(k·J)`` (springs and
  inertias both by ``m``, the dampers cp, cc, cb too, which keeps the damping ratios);
* ``top_drive_inertia``: factor on ``Jr``;
* ``bit_inertia``: a further factor on ``Jb``;
* ``damping``: a further factor on ``cp, cc, cb`` (the damping ratio);
* ``speed_noise``: the surface-speed sensor noise [rad/s];
* ``torque_noise``: the surface-torque noise [N·m] (input noise of the filter);
* ``friction_noise``: factor on the intensities of the bit-rock torque's random walk and
  of its drift (the estimator's default weights, both ``∝ (W·R)²``: written as a factor
  ``sqrt(f)`` on the weight on bit);
* ``pipe_length``: factor ``L`` on the drill pipe's length (kp by ``1/L``, Jp by ``L``, cp
  kept: a deeper or shallower string of the same pipe, the collars unchanged);
* ``friction_drift``: a further factor on the intensity of the bit-rock torque's drift
  alone (not written to the string: the estimator keeps its default ratio).

Start: the given string (a geometry reduced at the bit depth) or the paper's, its weight on
bit set so that ``W·R`` is the median surface torque of the turning samples (the bit-rock
torque's scale sets the default friction weights and the prior).

Search (:func:`_global_search`): candidate first natural periods from the peaks of the
surface torque's and speed's spectra (each peak over :data:`SEED_RATIOS`: stick-slip
oscillates at one to one and a half natural periods) and :data:`SCAN_POINTS` periods over
the bounds, each reached by the period factor (or the pipe's length, when free) and ranked
by the NLL at the start's noise levels; the bounded quasi-Newton method L-BFGS-B of
scipy.optimize from the :data:`STARTS` best distinct candidates and the best spectral
seed; the most likely fit wins. Every candidate is evaluated on the same samples (the
decimation and the burn-in follow the start, not the candidate), so the NLLs compare.

Determination: the first natural period's standard error from its profile likelihood
(:func:`_profile`: the other free parameters refitted at :data:`PROFILE_STEPS` offsets of
the log-period, the curvature of the total NLL's rise), the others' from the inverse of the
NLL's Hessian (central differences) at the optimum, over the directions it bends along
(:func:`_covariance`); the period refitted with each of :data:`STRUCTURES` free in turn
(:func:`_structure`), whose spread beyond :data:`STRUCTURE_STD` says that the estimator's
model, not the log, sets the period. :attr:`Identification.determination` holds per
parameter its value, standard error, method and whether it is determined;
:attr:`Identification.notes` a sentence for each one that is not (and for the impedance,
held). ``identifiable`` keeps its meaning (the statistical criteria, module constants).

Logs are cut to their turning stretches (the top drive held by the brake at a connection
is a plant the model does not describe), each put on a regular grid of at most
:data:`STEP_PERIODS` of the start's first natural period (the speed interpolated, the
torque averaged over the decimation and interpolated; an irregular log is resampled at its
median step), and at most :data:`MAX_SAMPLES` samples of the stretches of largest torque
variance are used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import FormatError, ParameterError
from ..io.log import Log
from ..io.noise import Noise
from ..io.strided import median_step
from ..string.geometry import chain_periods
from ..string.params import PAPER_STRING, DrillString
from .discretize import discretize, step_classes
from .estimator import STOP_SPEED, _hold, _initial_mean, stop_runs, weights
from .kalman import kalman_filter, steady_state
from .sensornoise import noise_std
from .statespace import state_model

__all__ = ["Identification", "identify", "PARAMETERS", "FREE", "PERIOD_RATIO", "BOUNDS", "MAX_SAMPLES", "STEP_PERIODS",
           "BURN_IN_PERIODS",
           "MIN_PERIODS", "IDENTIFIABLE_STD", "apply_parameters", "STRUCTURES", "STRUCTURE_STD", "SEED_RATIOS",
           "STARTS", "PROFILE_STEPS", "DETERMINED_STD"]

#: The identified parameters, in order (module notes).
PARAMETERS = ("period", "impedance", "top_drive_inertia", "bit_inertia", "damping", "speed_noise",
              "torque_noise", "friction_noise", "pipe_length", "friction_drift")
#: The parameters identified by default; the others are held at the start (module notes:
#: set free, they run to their bounds on stick-slip logs).
FREE = ("period", "speed_noise", "torque_noise", "friction_noise")
#: Alternative model structures the first natural period is refitted under, each a parameter
#: set free besides :data:`FREE` (module notes): the period found must not depend on them
#: for the log to determine it.
STRUCTURES = ("pipe_length", "friction_drift")
#: Half the spread, on its logarithm, of the first natural period over :data:`STRUCTURES`
#: above which the log does not determine it [-].
STRUCTURE_STD = 0.05
#: Bounds of each parameter as a factor on its start value [-], either way: a string's
#: first natural period and impedance known to a factor of 20; the top drive's inertia (the rig's, from
#: its data sheet) to 2; the bit's share of the lower string's inertia and the damping
#: ratio to 3; the noise levels to 1000.
BOUNDS = {"period": 20.0, "impedance": 20.0, "top_drive_inertia": 2.0, "bit_inertia": 3.0,
          "damping": 3.0, "speed_noise": 1000.0, "torque_noise": 1000.0, "friction_noise": 1000.0,
          "pipe_length": 10.0, "friction_drift": 1.0e4}
#: Samples the likelihood is evaluated on, at most.
MAX_SAMPLES = 6000
#: Decimated step at most this share of the start's first natural period [-].
STEP_PERIODS = 1.0 / 200.0
#: Innovations left out after each (re)start, in natural periods of the start [-].
BURN_IN_PERIODS = 1.0
#: Least turning span, in natural periods of the start, that identification needs [-].
MIN_PERIODS = 5.0
#: Largest standard error of the log-period (and log-impedance, when free) for an
#: identified string [-]: 0.1, the first natural period known to 10 % at one sigma.
IDENTIFIABLE_STD = 0.1
#: The speed or the torque must vary by this many times its noise level [-] for a log to
#: show the string (a standard deviation of 3 noise levels: the string moves the signals).
OSCILLATION = 3.0
#: Points of the coarse scan of the period factor over its bounds before the optimiser.
SCAN_POINTS = 13
#: Curvature of the NLL, as a share of the largest, below which a direction counts as flat [-].
FLAT = 1e-6
#: Ratios of the surface torque's (or speed's) spectral peak period to a candidate first
#: natural period [-]: stick-slip oscillates at one to one and a half natural periods.
SEED_RATIOS = (1.0, 1.2, 1.5)
#: Distinct candidate periods the local fit starts from (besides the best spectral seed).
STARTS = 2
#: Candidate periods closer than this on their logarithm are one start [-].
DISTINCT = 0.1
#: Offsets of the log-period at which the profile likelihood is evaluated [-].
PROFILE_STEPS = (-0.1, -0.04, 0.04, 0.1)
#: Iterations of each refit under another structure.
STRUCTURE_ITERATIONS = 40
#: Iterations of each profile point's refit.
PROFILE_ITERATIONS = 20
#: Largest standard error of the log-factor of a free parameter other than the period for
#: it to count as determined [-] (a factor 1.65 at one sigma).
DETERMINED_STD = 0.5
#: Parameters held at the start by default whose not being determined is said in a note.
HELD_NOTED = ("impedance",)
#: Relative change of the NLL at which the optimiser stops.
_FTOL = 1e-9


@dataclass(frozen=True)
class Identification:
    """The identified string and the fit's figures.

    Attributes
    ----------
    string : DrillString
        The identified string (the start string where not identifiable).
    start : DrillString
        The string the search started from.
    noise : Noise
        Identified sensor-noise levels per sample of the log (speed [rad/s], torque [N·m]:
        the decimated log's torque noise times the square root of the decimation).
    friction_q, friction_rate_q : float
        Identified intensities of the bit-rock torque's random walk [N²·m²/s] and of its
        drift [N²·m²/s³].
    parameters : dict of str to float
        Each of :data:`PARAMETERS`: the factor on the start (or the level, for the noises).
    log_std : dict of str to float
        Standard error of each parameter's logarithm [-] (inverse Hessian; NaN where the
        Hessian is singular).
    natural_period_s, natural_period_std_s, start_natural_period_s : float
        First natural period of the identified string, its standard error, and the start's [s].
    torque_period_s : float or None
        Period of the surface torque's oscillation [s] (given by the caller).
    nll, start_nll : float
        Negative log-likelihood per sample at the optimum and at the start [-].
    samples, decimation : int
        Samples in the likelihood and the decimation factor.
    step_s : float
        Step of the decimated log [s].
    span_s : float
        Turning time the likelihood covers [s].
    converged : bool
        Whether the optimiser met its tolerance.
    identifiable : bool
        Whether the data pin the string down (converged, stiffness and inertias within
        :data:`IDENTIFIABLE_STD`, no parameter on a bound).
    reasons : list of str
        Why not, as sentences (empty when identifiable).
    evaluations : int
        Likelihood evaluations.
    natural_period_hessian_std_s : float
        The first natural period's standard error by the inverse Hessian (delta method) [s];
        ``natural_period_std_s`` is the profile likelihood's where it rises on both sides.
    determination : dict of str to dict
        Per parameter: ``value``, ``log_std`` (None where held or flat), ``method``
        ("profile likelihood", "inverse Hessian", "held at the start"), ``determined``; the
        period's also ``hessian_std_s`` and ``structure`` (its refits under
        :data:`STRUCTURES` and their ``log_spread``).
    notes : list of str
        A sentence for each parameter the log does not determine (empty when all are).
    profile : list of dict
        The period's profile likelihood: ``natural_period_s`` and ``rise`` of the total NLL.
    search : dict
        The global search: the spectral seed periods, the starts and every local fit.
    """

    string: DrillString
    start: DrillString
    noise: Noise
    friction_q: float
    friction_rate_q: float
    parameters: dict[str, float]
    log_std: dict[str, float]
    natural_period_s: float
    natural_period_std_s: float
    start_natural_period_s: float
    torque_period_s: float | None
    nll: float
    start_nll: float
    samples: int
    decimation: int
    step_s: float
    span_s: float
    converged: bool
    identifiable: bool
    reasons: list[str] = field(default_factory=list)
    evaluations: int = 0
    natural_period_hessian_std_s: float = float("nan")
    determination: dict[str, dict[str, Any]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    profile: list[dict[str, float]] = field(default_factory=list)
    search: dict[str, Any] = field(default_factory=dict)

    def period_check(self) -> dict[str, Any]:
        """The identified first natural period against the surface torque's oscillation:
        ``ratio`` (torque period over natural period [-]) and ``agrees`` (``None`` without a
        torque period): stick-slip oscillates at or somewhat above the first natural period,
        so a ratio from :data:`PERIOD_RATIO` is consistent."""
        if self.torque_period_s is None:
            return {"torque_period_s": None, "ratio": None, "agrees": None}
        ratio = self.torque_period_s / self.natural_period_s
        return {"torque_period_s": self.torque_period_s, "ratio": ratio,
                "agrees": bool(PERIOD_RATIO[0] <= ratio <= PERIOD_RATIO[1])}

    def as_dict(self) -> dict[str, Any]:
        """Plain types, for JSON (the ``identify`` entry of a summary)."""
        def num(x: float) -> float | None:
            return float(x) if x is not None and math.isfinite(x) else None

        return {
            "identifiable": self.identifiable, "converged": self.converged, "reasons": list(self.reasons),
            "natural_period_s": num(self.natural_period_s), "natural_period_std_s": num(self.natural_period_std_s),
            "start_natural_period_s": num(self.start_natural_period_s),
            "period_check": {k: (num(v) if isinstance(v, float) else v) for k, v in self.period_check().items()},
            "parameters": {k: num(v) for k, v in self.parameters.items()},
            "log_std": {k: num(v) for k, v in self.log_std.items()},
            "noise": {"speed": self.noise.speed, "torque": self.noise.torque},
            "friction_q": self.friction_q, "friction_rate_q": self.friction_rate_q,
            "nll_per_sample": num(self.nll), "start_nll_per_sample": num(self.start_nll),
            "samples": self.samples, "decimation": self.decimation, "step_s": self.step_s, "span_s": self.span_s,
            "evaluations": self.evaluations,
            "natural_period_hessian_std_s": num(self.natural_period_hessian_std_s),
            "determination": {k: {kk: (num(vv) if isinstance(vv, float) else vv) for kk, vv in v.items()}
                              for k, v in self.determination.items()},
            "notes": list(self.notes),
            "profile": [{k: num(v) for k, v in row.items()} for row in self.profile],
            "search": self.search,
        }


#: Ratio of the torque's oscillation period to the first natural period that agrees with a
#: stick-slip oscillation of the string [-]: from 0.8 (a slip phase of about one natural
#: period, the period estimate's spread) to 4 (long stick phases at low speed).
PERIOD_RATIO = (0.8, 4.0)


def apply_parameters(start: DrillString, factors: dict[str, float]) -> DrillString:
    """The start string with the physical factors of ``factors`` applied (missing ones are 1):
    ``period`` ``p`` and ``impedance`` ``m`` give the factors ``m / p`` on the springs kp,
    kc, kb and ``m · p`` on the inertias Jp, Jc, Jb (every natural period of the string
    scales by ``p``, its impedance ``sqrt(k·J)`` by ``m``); ``bit_inertia`` is a further
    factor on Jb, ``top_drive_inertia`` one on Jr; the dampers cp, cc, cb scale by ``m``
    (which keeps every mode's damping ratio) and by ``damping``."""
    f = {name: float(factors.get(name, 1.0)) for name in (*PARAMETERS[:5], "pipe_length")}
    k, j = f["impedance"] / f["period"], f["impedance"] * f["period"]
    c = f["damping"] * math.sqrt(k * j)
    length = f["pipe_length"]  # a longer pipe: its spring softer, its inertia larger, its damper kept
    return replace(start, kp=start.kp * k / length, kc=start.kc * k, kb=start.kb * k,
                   Jp=start.Jp * j * length, Jc=start.Jc * j, Jb=start.Jb * j * f["bit_inertia"],
                   Jr=start.Jr * f["top_drive_inertia"], cp=start.cp * c, cc=start.cc * c, cb=start.cb * c)


@dataclass(frozen=True)
class _Data:
    """The decimated turning samples the likelihood is evaluated on."""

    y: np.ndarray  # (N, 1) surface speed
    u: np.ndarray  # (N,) torque held over each step
    torque: np.ndarray  # (N,) torque samples (for the prior)
    classes: np.ndarray  # step classes, -1 at each (re)start
    steps: np.ndarray
    starts: np.ndarray
    counted: np.ndarray  # bool (N,): samples after the burn-in
    step: float
    decimation: int
    span: float


def _turning_pieces(t: np.ndarray, speed: np.ndarray, restart_gap: float) -> list[tuple[int, int]]:
    """Sample ranges where the top drive turns (the log cut at its stops and gaps)."""
    out = []
    for a, b in stop_runs(t, speed, restart_gap):
        s = speed[a:b]
        if np.isfinite(s).any() and np.nanmedian(np.abs(s)) >= STOP_SPEED:
            gaps = np.flatnonzero(np.diff(t[a:b]) > restart_gap) + 1
            edges = [0, *gaps.tolist(), b - a]
            out += [(a + lo, a + hi) for lo, hi in zip(edges[:-1], edges[1:]) if hi - lo > 2]
    return out


def _resampled(t: np.ndarray, speed: np.ndarray, torque: np.ndarray, factor: int,
               step: float) -> tuple[np.ndarray, ...]:
    """The piece on a regular grid of ``step`` [s] from its first sample: the speed
    interpolated (sampled, where the log is regular and ``step`` a multiple of its step),
    the torque averaged over ``factor`` samples centred on each (an anti-alias filter on the
    input) and interpolated; NaN where a speed sample is missing on both sides."""
    held, _ = _hold(torque)
    if factor > 1:
        held = np.convolve(held, np.ones(factor) / factor, mode="same")
    grid = t[0] + step * np.arange(int(math.floor((t[-1] - t[0]) / step + 1e-9)) + 1)
    ok = np.isfinite(speed)
    sd = np.interp(grid, t[ok], speed[ok]) if ok.sum() >= 2 else np.full(grid.size, np.nan)
    # a grid point whose neighbouring samples are both missing stays missing
    k = np.clip(np.searchsorted(t, grid), 1, t.size - 1)
    near = ok[k] | ok[k - 1] | (np.abs(t[np.minimum(k, t.size - 1)] - grid) < 1e-9 * step)
    sd[~near] = np.nan
    return grid, sd, np.interp(grid, t, held)


def _prepare(log: Log, start_period: float, where: str, max_samples: int) -> _Data:
    """Cut, decimate and window the log for the likelihood (module notes)."""
    t = np.asarray(log.time, dtype=np.float64)
    speed = np.asarray(log["surface_speed"], dtype=np.float64)
    torque = np.asarray(log["surface_torque"], dtype=np.float64)
    h = median_step(t)
    restart_gap = max(5.0, 5.0 * h)
    factor = max(1, int(math.floor(STEP_PERIODS * start_period / h)))
    step = h * factor
    pieces = []
    for a, b in _turning_pieces(t, speed, restart_gap):
        td, sd, qd = _resampled(t[a:b], speed[a:b], torque[a:b], factor, step)
        if td.size > 2:
            pieces.append((td, sd, qd))
    span = float(sum(p[0][-1] - p[0][0] for p in pieces))
    need = MIN_PERIODS * start_period
    if span < need:
        raise FormatError(f"{where}: the top drive turns for {span:.4g} s, too short to identify the string "
                          f"(at least {MIN_PERIODS:g} natural periods, {need:.4g} s, are needed); give a longer log "
                          "or the string with --string.")
    # keep the most oscillating stretches, max_samples in all (the pieces of largest torque variance)
    if sum(p[0].size for p in pieces) > max_samples:
        order = sorted(range(len(pieces)), key=lambda i: -float(np.nanvar(pieces[i][2])))
        kept, budget = [], max_samples
        for i in order:
            if budget < 3:
                break
            n = min(budget, pieces[i][0].size)
            kept.append((i, n))
            budget -= n
        pieces = [tuple(x[:n] for x in pieces[i]) for i, n in sorted(kept)]
        span = float(sum(p[0][-1] - p[0][0] for p in pieces))
    ts = [p[0] for p in pieces]
    offsets = np.cumsum([0] + [p.size for p in ts])
    tt = np.concatenate(ts)
    classes, steps, _ = step_classes(tt, restart_gap, step)
    starts = offsets[:-1]
    classes[starts] = -1
    y = np.concatenate([p[1] for p in pieces])
    q, _ = _hold(np.concatenate([p[2] for p in pieces]))
    u = np.empty_like(q)
    u[:-1] = 0.5 * (q[:-1] + q[1:])
    u[-1] = q[-1]
    u[offsets[1:] - 1] = q[offsets[1:] - 1]
    counted = np.isfinite(y)
    for a, b in zip(offsets[:-1], offsets[1:]):
        burn = tt[a:b] < tt[a] + BURN_IN_PERIODS * start_period
        counted[a:b] &= ~burn
    if counted.sum() < 50:
        raise FormatError(f"{where}: only {int(counted.sum())} turning samples after the filter's start-up, too few "
                          "to identify the string; give a longer log or the string with --string.")
    return _Data(y[:, None], u, q, classes, steps, starts.astype(np.int64), counted, step, factor, span)


class _Objective:
    """The NLL per counted sample as a function of the log-parameters."""

    def __init__(self, data: _Data, start: DrillString, noise0: Noise, free: tuple[str, ...]) -> None:
        self.data, self.start, self.noise0, self.free = data, start, noise0, free
        self.evaluations = 0
        self.n = int(data.counted.sum())

    def values(self, theta: np.ndarray) -> dict[str, float]:
        """The factors of :data:`PARAMETERS` from the free log-parameters ``theta``."""
        factors = dict.fromkeys(PARAMETERS, 1.0)
        factors.update(zip(self.free, np.exp(theta)))
        return factors

    def parts(self, theta: np.ndarray) -> tuple[DrillString, Noise, float, float]:
        f = self.values(theta)
        # both friction intensities scale with (W·R)²: the factor on them is a factor √f on W
        string = replace(apply_parameters(self.start, f), wob=self.start.wob * math.sqrt(f["friction_noise"]))
        noise = Noise(self.noise0.speed * f["speed_noise"], self.noise0.torque * f["torque_noise"])
        q, qr, _, _ = weights(string, "chain", ("surface_speed",), noise, self.data.step)
        return string, noise, q, qr * f["friction_drift"]

    def __call__(self, theta: np.ndarray) -> float:
        self.evaluations += 1
        d = self.data
        string, noise, q, qr = self.parts(theta)
        sm = state_model(string, "chain")
        idx = np.array([sm.states.index("surface_speed")], dtype=np.int64)
        _, _, R, input_std = weights(string, "chain", ("surface_speed",), noise, d.step, q, qr)
        try:
            disc = discretize(sm.A, sm.B, sm.noise_intensity(q, qr), d.steps, input_std)
            steady = steady_state(disc.Ad[0], disc.Qd[0], idx, R)
        except (ParameterError, np.linalg.LinAlgError, ValueError):
            return 1e6
        X0 = np.stack([_initial_mean(sm, string, float(np.nan_to_num(d.y[a, 0])), float(d.torque[a]), 0.0)
                       for a in d.starts])
        res = kalman_filter(d.y, d.u, d.classes, disc, idx, R, X0, steady.Pp, steady, sm.bit_speed[None, :],
                            variances=False)
        z = res.normalized[0]
        use = d.counted & (res.slot < 0) & np.isfinite(z)
        n = int(use.sum())
        if n < 0.5 * self.n:
            return 1e6
        S = float(steady.Pp[idx[0], idx[0]] + R[0])
        if not (S > 0 and np.isfinite(S)):
            return 1e6
        value = 0.5 * (float(z[use] @ z[use]) / n + math.log(S))
        return value if math.isfinite(value) else 1e6


def _hessian(f: Any, x: np.ndarray, h: float = 1e-2) -> np.ndarray:
    """Central-difference Hessian of ``f`` at ``x`` (step ``h`` on each log-parameter)."""
    n = x.size
    H = np.zeros((n, n))
    f0 = f(x)
    E = np.eye(n) * h
    for i in range(n):
        fp, fm = f(x + E[i]), f(x - E[i])
        H[i, i] = (fp - 2 * f0 + fm) / h**2
        for j in range(i + 1, n):
            H[i, j] = H[j, i] = (f(x + E[i] + E[j]) - f(x + E[i] - E[j]) - f(x - E[i] + E[j])
                                 + f(x - E[i] - E[j])) / (4 * h**2)
    return H


def _covariance(H: np.ndarray) -> np.ndarray:
    """The inverse of the NLL's Hessian ``H`` over the directions the likelihood bends
    along: directions flatter than :data:`FLAT` of the steepest (a noise level the log
    does not feel) are held at the optimum, not inverted; NaN where the Hessian bends
    down along a direction that is not flat (the optimum is not a minimum)."""
    if not np.isfinite(H).all():
        return np.full(H.shape, np.nan)
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    top = float(np.abs(w).max(initial=0.0))
    if top <= 0 or (w < -FLAT * top).any():
        return np.full(H.shape, np.nan)
    keep = w > FLAT * top
    return (V[:, keep] / w[keep]) @ V[:, keep].T


def _first_period(string: DrillString) -> float:
    return float(chain_periods(string)[0])


def _spectral_periods(x: np.ndarray, step: float, shortest: float, longest: float) -> list[float]:
    """The periods [s] of the two highest peaks of ``x``'s power spectrum (Welch, the
    signal detrended) between ``shortest`` and ``longest``; empty where there is none."""
    from scipy.signal import welch

    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size < 16:
        return []
    n = int(min(x.size, 2 ** math.ceil(math.log2(max(16.0, 4.0 * longest / step)))))
    f, pxx = welch(x - x.mean(), fs=1.0 / step, nperseg=n, detrend="linear")
    band = (f > 0) & (f >= 1.0 / longest) & (f <= 1.0 / shortest)
    if band.sum() < 3:
        return []
    fb, pb = f[band], pxx[band]
    peaks = [i for i in range(1, fb.size - 1) if pb[i] >= pb[i - 1] and pb[i] >= pb[i + 1]]
    peaks = sorted(peaks, key=lambda i: -pb[i])[:2]
    return [float(1.0 / fb[i]) for i in peaks]


def _pipe_for_period(start: DrillString, period: float, bound: float) -> float | None:
    """The ``pipe_length`` factor within ``bound`` either way that gives ``start`` the first
    natural period ``period`` [s] (the other factors 1), or None where none does."""
    from scipy.optimize import brentq

    def gap(lg: float) -> float:
        return math.log(_first_period(apply_parameters(start, {"pipe_length": math.exp(lg)})) / period)

    lo, hi = -math.log(bound), math.log(bound)
    if gap(lo) * gap(hi) > 0:
        return None
    return math.exp(brentq(gap, lo, hi, xtol=1e-6))


def _theta_for(free: tuple[str, ...], zero: np.ndarray, **logs: float) -> np.ndarray | None:
    """``zero`` with the log-factors ``logs`` set (None where one of them is not free)."""
    theta = zero.copy()
    for name, value in logs.items():
        if name not in free:
            return None
        theta[free.index(name)] = value
    return theta


def _global_search(obj: _Objective, data: _Data, start: DrillString, start_period: float, free: tuple[str, ...],
                   bounds: list[tuple[float, float]], zero: np.ndarray,
                   start_nll: float) -> tuple[np.ndarray, float, Any, dict[str, Any]]:
    """The most likely log-parameters: candidate first natural periods (the peaks of the
    surface torque's and speed's spectra, the stick-slip period being one to one and a half
    natural periods, and :data:`SCAN_POINTS` periods over the bounds), each reached either by
    the period factor or by the pipe's length (when free), ranked by the NLL at the start's
    noise levels; the local fit (L-BFGS-B) from the :data:`STARTS` best distinct ones and
    from the best spectral seed; the most likely fit wins (all on the same samples)."""
    from scipy.optimize import minimize

    clip = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    lo_t, hi_t = start_period / BOUNDS["period"], start_period * BOUNDS["period"]
    seeds = {}
    for role, x in (("torque", data.torque), ("speed", data.y[:, 0])):
        seeds[role] = _spectral_periods(x, data.step, max(8 * data.step, lo_t * SEED_RATIOS[0]),
                                        min(0.5 * data.span, hi_t * SEED_RATIOS[-1]))
    candidates: list[tuple[float, str]] = []
    for t in sorted({float(t / r) for ts in seeds.values() for t in ts for r in SEED_RATIOS}):
        if all(abs(math.log(t / c)) > 0.01 for c, _ in candidates):  # torque and speed often peak alike
            candidates.append((t, "spectrum"))
    if "period" in free or "pipe_length" in free:
        candidates += [(float(t), "scan") for t in start_period * np.geomspace(1 / BOUNDS["period"],
                                                                               BOUNDS["period"], SCAN_POINTS)]
    trials = []  # (nll at the start's noise, first natural period, how it was reached, theta)
    for period, origin in candidates:
        ways = []
        if "period" in free:
            ways.append(("period", _theta_for(free, zero, period=math.log(period / start_period))))
        if "pipe_length" in free:
            length = _pipe_for_period(start, period, BOUNDS["pipe_length"])
            if length is not None:
                ways.append(("pipe_length", _theta_for(free, zero, pipe_length=math.log(length))))
        for way, theta in ways:
            if theta is None or (theta < clip[0]).any() or (theta > clip[1]).any():
                continue
            trials.append((obj(theta), period, f"{origin}/{way}", theta))
    trials.sort(key=lambda x: x[0])
    starts: list[tuple[float, float, str, np.ndarray]] = []
    for trial in trials:
        if len(starts) >= STARTS:
            break
        if all(abs(math.log(trial[1] / s[1])) > DISTINCT or trial[2].split("/")[1] != s[2].split("/")[1]
               for s in starts):
            starts.append(trial)
    spectral = [t for t in trials if t[2].startswith("spectrum")]
    if spectral and all(abs(math.log(spectral[0][1] / s[1])) > DISTINCT for s in starts):
        starts.append(spectral[0])
    if not starts:
        starts = [(start_nll, start_period, "start", zero.copy())]
    fits = []
    for value, period, origin, theta0 in starts:
        result = minimize(obj, theta0, method="L-BFGS-B", bounds=bounds,
                          options={"ftol": _FTOL, "maxiter": 200, "eps": 1e-4})
        fits.append((float(result.fun), result, period, origin))
    fits.sort(key=lambda x: x[0])
    nll, result = fits[0][0], fits[0][1]
    search = {"seed_periods_s": {k: [float(x) for x in v] for k, v in seeds.items()},
              "starts": [{"natural_period_s": float(p), "origin": o, "start_nll": float(v)}
                         for v, p, o, _ in starts],
              "fits": [{"natural_period_s": _first_period(obj.parts(np.asarray(r.x))[0]), "nll": float(f),
                        "converged": bool(r.success), "origin": o} for f, r, _, o in fits],
              "moved_by_profile": False}
    return np.asarray(result.x), nll, result, search


def _profile(obj: _Objective, theta: np.ndarray, nll: float, free: tuple[str, ...], bounds: list[tuple[float, float]]
             ) -> tuple[list[dict[str, float]], float, tuple[np.ndarray, float] | None]:
    """The profile likelihood of the first natural period around the fit ``theta``: at each
    offset of :data:`PROFILE_STEPS` on its logarithm the other free parameters are refitted
    (the period factor set to give that period); the rows (period [s], rise of the total
    NLL), the log-period's standard error from the profile's curvature (NaN where the
    profile does not rise on both sides), and a more likely point if one turned up."""
    from scipy.optimize import minimize

    if "period" not in free:
        return [], float("nan"), None
    i = free.index("period")
    rest = [k for k in range(len(free)) if k != i]
    lo, hi = bounds[i]

    def full(log_period: float, r: np.ndarray) -> np.ndarray | None:
        x = theta.copy()
        x[rest] = r
        x[i] = 0.0  # every natural period scales with the period factor: the one that gives log_period
        x[i] = log_period - math.log(_first_period(obj.parts(x)[0]))
        return x if lo <= x[i] <= hi else None

    target0 = math.log(_first_period(obj.parts(theta)[0]))
    rows, better = [{"natural_period_s": math.exp(target0), "rise": 0.0}], None
    offsets, rises = [0.0], [0.0]
    for d in PROFILE_STEPS:
        target = target0 + d

        def f(r: np.ndarray, target: float = target) -> float:
            x = full(target, r)
            return 1e6 if x is None else obj(x)

        r0 = theta[rest]
        if full(target, r0) is None:
            continue
        res = minimize(f, r0, method="L-BFGS-B", bounds=[bounds[k] for k in rest],
                       options={"ftol": 1e-7, "maxiter": PROFILE_ITERATIONS, "eps": 1e-4})
        rise = (float(res.fun) - nll) * obj.n
        rows.append({"natural_period_s": math.exp(target), "rise": rise})
        offsets.append(d)
        rises.append(rise)
        if float(res.fun) < nll - 1e-9 and (better is None or float(res.fun) < better[1]):
            better = (full(target, np.asarray(res.x)), float(res.fun))
    rows.sort(key=lambda r: r["natural_period_s"])
    o, r = np.array(offsets), np.array(rises)
    if (o < 0).any() and (o > 0).any() and min(r[o < 0].max(), r[o > 0].max()) > 0:
        a = float(np.sum(r * o**2) / np.sum(o**4))  # rise ≈ a·d² (least squares through the fit)
        std = 1.0 / math.sqrt(2.0 * a) if a > 0 else float("nan")
    else:
        std = float("nan")
    return rows, std, better


def _structure(data: _Data, start: DrillString, noise0: Noise, free: tuple[str, ...], theta: np.ndarray,
               nll: float, period: float) -> dict[str, Any]:
    """The fit refitted (local, from ``theta``) with each of :data:`STRUCTURES` free in turn:
    the first natural period and the NLL of each, and half the spread of the log-periods
    (the identified one included)."""
    from scipy.optimize import minimize

    refits = []
    for extra in STRUCTURES:
        if extra in free:
            continue
        more = tuple(p for p in PARAMETERS if p in free or p == extra)
        obj = _Objective(data, start, noise0, more)
        x0 = np.zeros(len(more))
        for k, p in enumerate(free):
            x0[more.index(p)] = theta[k]
        bounds = [(-math.log(BOUNDS[p]), math.log(BOUNDS[p])) for p in more]
        res = minimize(obj, x0, method="L-BFGS-B", bounds=bounds,
                       options={"ftol": 1e-7, "maxiter": STRUCTURE_ITERATIONS, "eps": 1e-4})
        x = np.asarray(res.x)
        refits.append({"free": extra, "natural_period_s": _first_period(obj.parts(x)[0]), "nll": float(res.fun),
                       "factor": float(math.exp(x[more.index(extra)]))})
    logs = [math.log(period)] + [math.log(r["natural_period_s"]) for r in refits]
    return {"refits": refits, "log_spread": 0.5 * (max(logs) - min(logs))}


_NAMES = {"period": "first natural period", "pipe_length": "pipe's length (the split of the string between pipe "
          "and collars at the period found)", "speed_noise": "speed noise", "torque_noise": "torque noise",
          "friction_noise": "bit-rock torque's random-walk intensity",
          "friction_drift": "intensity of the bit-rock torque's drift", "impedance": "impedance",
          "top_drive_inertia": "top drive's inertia", "bit_inertia": "bit's inertia", "damping": "damping ratio"}


def _determination(free: tuple[str, ...], values: dict[str, float], log_std: dict[str, float], period: float,
                   period_log_std: float, profile_log_std: float,
                   hessian_std: float) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """What the log determines: per parameter its value, the standard error of its
    logarithm, how that was found and whether it is determined; a sentence for each one
    that is not, and for each one held at the start."""
    out, notes = {}, []
    for p in PARAMETERS:
        if p == "period" and p in free:
            std = period_log_std
            method = "profile likelihood" if math.isfinite(profile_log_std) else "inverse Hessian"
            value, limit = period, IDENTIFIABLE_STD
        elif p in free:
            std, method, value, limit = log_std[p], "inverse Hessian", values[p], DETERMINED_STD
        else:
            out[p] = {"value": values[p], "log_std": None, "method": "held at the start", "determined": False}
            if p in HELD_NOTED:
                notes.append(f"the {_NAMES[p]} is held at the start's (factor {values[p]:.3g}): the surface "
                             "likelihood does not determine it (it keeps improving towards its bound), so the "
                             "bit speed depends on it being right")
            continue
        determined = bool(math.isfinite(std) and std <= limit)
        entry = {"value": float(value), "log_std": float(std) if math.isfinite(std) else None, "method": method,
                 "determined": determined}
        if p == "period":
            entry["hessian_std_s"] = float(hessian_std) if math.isfinite(hessian_std) else None
        out[p] = entry
        if not determined:
            how = (f"its standard error of the log-factor is {std:.2g}, above {limit:g}" if math.isfinite(std)
                   else "the likelihood is flat along it")
            notes.append(f"the log does not determine the {_NAMES[p]} ({how}); the value found is one of many "
                         "about as likely")
    return out, notes


def identify(log: Log, start: DrillString | None = None, *, torque_period_s: float | None = None,
             max_samples: int = MAX_SAMPLES, scale_start: bool | None = None,
             free: tuple[str, ...] = FREE) -> Identification:
    """Identify the string's first natural period and the noise levels from a log.

    Parameters
    ----------
    log : Log
        Needs ``surface_speed`` [rad/s] and ``surface_torque`` [N·m].
    start : DrillString, optional
        The string to start from (a geometry reduced at the bit depth); the paper's by
        default, scaled to the log (module notes).
    torque_period_s : float, optional
        Period of the surface torque's oscillation [s] (drillscope.detect.windows.dominant_period
        of it; the detector's stage, which this one may not import), for the check of the
        identified first natural period.
    max_samples : int
        Samples the likelihood is evaluated on, at most.
    scale_start : bool, optional
        Scale the start's weight on bit to the log's torque (default: only when ``start``
        is not given).
    free : tuple of str
        The parameters of :data:`PARAMETERS` to identify; the others keep their start value.

    Returns
    -------
    Identification

    Raises
    ------
    FormatError
        A log without surface speed or torque, too short to identify a string from, or
        whose speed and torque do not move beyond their noise.
    ParameterError
        An unknown parameter in ``free``.
    """
    where = log.source or "the log"
    unknown = [p for p in free if p not in PARAMETERS]
    if unknown or not free:
        raise ParameterError(f"cannot identify {unknown[0] if unknown else 'nothing'!r}; free parameters are "
                             f"{', '.join(PARAMETERS)}.")
    free = tuple(p for p in PARAMETERS if p in free)
    for role in ("surface_speed", "surface_torque"):
        if role not in log or not np.isfinite(log[role]).any():
            raise FormatError(f"{where}: no {role} channel with a valid sample, which identification needs; map it "
                              f"with --map {role}=COLUMN:UNIT.")
    if len(log) < 10:
        raise FormatError(f"{where}: {len(log)} samples, too few to identify the string; give a longer log.")
    scale_start = start is None if scale_start is None else scale_start
    start = start or PAPER_STRING
    speed = np.asarray(log["surface_speed"], dtype=np.float64)
    torque = np.asarray(log["surface_torque"], dtype=np.float64)
    turning = np.abs(np.nan_to_num(speed)) >= STOP_SPEED
    if scale_start:
        level = float(np.nanmedian(np.abs(torque[turning]))) if turning.any() else 0.0
        if level > 0 and np.isfinite(level):
            start = replace(start, wob=level / start.R)
    start_period = _first_period(start)
    data = _prepare(log, start_period, where, max_samples)
    on = turning if turning.any() else np.ones_like(turning)
    # the noise levels at the start: measured on the log, the torque's averaged over the decimation
    noise0 = Noise(max(noise_std(speed[on]), 1e-3), max(noise_std(torque[on]) / math.sqrt(data.decimation), 1.0))
    if not (np.nanstd(data.y) > OSCILLATION * noise0.speed or np.nanstd(data.torque) > OSCILLATION * noise0.torque):
        raise FormatError(f"{where}: the surface speed and torque do not move beyond their noise while the top drive "
                          "turns (no oscillation), so the string cannot be identified from this log; give it with "
                          "--string.")
    obj = _Objective(data, start, noise0, free)
    zero = np.zeros(len(free))
    start_nll = obj(zero)
    bounds = [(-math.log(BOUNDS[p]), math.log(BOUNDS[p])) for p in free]
    theta, nll, result, search = _global_search(obj, data, start, start_period, free, bounds, zero, start_nll)
    H = _hessian(obj, theta) * obj.n  # the NLL per sample times the samples: the total NLL's Hessian
    cov = _covariance(H)
    diag = np.diag(cov)
    std = np.sqrt(np.where(diag > 0, diag, np.nan))
    string, noise, q, qr = obj.parts(theta)
    period = _first_period(string)
    grad = np.zeros(theta.size)  # the log-period's gradient, for its standard error (delta method)
    for i in range(theta.size):
        e = np.zeros(theta.size)
        e[i] = 1e-4
        grad[i] = (math.log(_first_period(obj.parts(theta + e)[0]))
                   - math.log(_first_period(obj.parts(theta - e)[0]))) / 2e-4
    var = float(grad @ cov @ grad) if np.isfinite(cov).all() else float("nan")
    hessian_std = period * math.sqrt(var) if var >= 0 else float("nan")
    # the profile likelihood of the first natural period: the other parameters refitted at each
    profile, profile_log_std, better = _profile(obj, theta, nll, free, bounds)
    if better is not None and better[1] < nll:  # the profile found a more likely string: take it
        theta, nll = better
        string, noise, q, qr = obj.parts(theta)
        period = _first_period(string)
        search["moved_by_profile"] = True
    period_log_std = profile_log_std if math.isfinite(profile_log_std) else (
        hessian_std / period if math.isfinite(hessian_std) else float("nan"))
    period_std = period * period_log_std if math.isfinite(period_log_std) else float("nan")
    noise = Noise(noise.speed, noise.torque * math.sqrt(data.decimation))  # per sample of the log, not its averages
    factors = obj.values(theta)
    values = {**factors, "stiffness": factors["impedance"] / factors["period"],
              "string_inertia": factors["impedance"] * factors["period"], "speed_noise": noise.speed,
              "torque_noise": noise.torque}
    log_std = {p: (float(s) if p in free else 0.0) for p, s in zip(free, std)}
    log_std = {p: log_std.get(p, 0.0) for p in PARAMETERS}
    reasons = []
    converged = bool(result.success) and nll < 1e5
    if not converged:
        reasons.append(f"the optimiser did not converge ({result.message})")
    on_bound = [p for p, x, (lo, hi) in zip(free, theta, bounds) if p in ("period", "impedance")
                and min(x - lo, hi - x) < 1e-3]
    if on_bound:
        reasons.append(f"the {' and '.join(on_bound)} reached the bound of a factor {BOUNDS[on_bound[0]]:g} on the "
                       "start")
    # the first natural period is what must be pinned down (with the pipe's length free, the
    # period factor alone trades against it: the period's own standard error is judged)
    loose = [p for p in ("period", "impedance") if p in free and not (
        (period_log_std if p == "period" else log_std[p]) <= IDENTIFIABLE_STD)]
    if loose:
        reasons.append(f"the log does not pin down the {' and '.join(loose)} (standard error of the log-factor "
                       f"above {IDENTIFIABLE_STD:g})")
    if nll >= start_nll - 1e-12 and any(abs(x) > 1e-9 for x in theta):
        reasons.append("the optimiser found nothing more likely than the start")
    structure = _structure(data, start, noise0, free, theta, nll, period)
    determination, notes = _determination(free, values, log_std, period, period_log_std, profile_log_std,
                                          hessian_std)
    determination["period"]["structure"] = structure
    if "period" in free and structure["log_spread"] > STRUCTURE_STD:
        alt = ", ".join(f"{r['natural_period_s']:.4g} s with the {_NAMES[r['free']].split(' (')[0]} free"
                        for r in structure["refits"])
        notes.insert(0, f"the first natural period depends on the estimator's model more than on the log: "
                        f"{period:.4g} s as identified, {alt} (a spread of ±{100 * structure['log_spread']:.0f} %, "
                        f"beyond ±{100 * STRUCTURE_STD:.0f} %), so the log does not determine it to that precision")
        determination["period"]["determined"] = False
    return Identification(
        string=string, start=start, noise=noise, friction_q=q, friction_rate_q=qr, parameters=values,
        log_std=log_std, natural_period_s=period, natural_period_std_s=period_std,
        start_natural_period_s=start_period, torque_period_s=torque_period_s, nll=nll,
        start_nll=float(start_nll), samples=obj.n, decimation=data.decimation, step_s=data.step, span_s=data.span,
        converged=converged, identifiable=not reasons, reasons=reasons, evaluations=obj.evaluations,
        natural_period_hessian_std_s=hessian_std, determination=determination, notes=notes,
        profile=profile, search=search)
