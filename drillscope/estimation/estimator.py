"""Offline estimation of bit speed and bit-rock torque from surface signals.

One pipeline: pick the measured channels, build the estimator model
(drillscope.estimation.statespace), discretise it at the log's steps (drillscope.estimation.discretize), run the
Kalman filter and the Rauch-Tung-Striebel smoother (drillscope.estimation.kalman), and return a table
of estimates with standard deviations, in SI units.

Weights (docs/model.md, "Estimator"):

* ``chain`` (default): measurement variances are the sensor noise (measured on the log by
  drillscope.estimation.sensornoise unless given); the torque noise enters as input noise; the
  bit-rock torque is a random walk of intensity ``friction_q`` [N²·m²/s] plus a drift
  whose own random walk has intensity ``friction_rate_q`` [N²·m²/s³], by default
  ``(W·R)² / FRICTION_TIME`` and ``(W·R)² / FRICTION_RATE_TIME³`` with the weight on bit
  ``W`` and bit radius ``R``. The values were chosen on simulated logs with known truth
  (docs/model.md, 12).
* ``reduced``: the paper's continuous weights ``Q = 35`` on the disturbance and
  ``R = 1e-5`` on each measurement, ``R_d = R / h`` at the median step ``h``, no input
  noise (for reproducing the paper).

The torque held over each step is the mean of the two samples that bound it (the
trapezoid rule; at 1 Hz this halves the error of holding the first sample, docs/model.md).
Missing measurements are predicted through; a missing torque sample holds the previous
one; steps longer than ``restart_gap`` restart the filter. Each is counted in the result.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import FormatError, ParameterError
from ..io import strided
from ..io.log import Log
from ..io.noise import Noise
from ..io.qc import counted
from ..string.geometry import Geometry, reduce
from ..string.params import PAPER_STRING, DrillString
from .constrain import BELOW_BAND, HELD, TURNING, constrain_bit, cross_rows, turning_speed
from .discretize import discretize, step_classes
from .kalman import steady_state
from .sensornoise import sensor_noise
from .split import filter_and_smooth
from .statespace import MODELS, StateModel, state_model, unobservable_modes

__all__ = ["estimate", "restart_gap_for", "blind_runs", "RESTART_GAP", "estimate_along_depth", "depth_segments",
           "string_depth", "DepthSegment", "count_warnings", "weights", "measured_roles", "Estimates",
           "EstimatorSettings", "COLUMNS", "STD_COLUMNS", "FRICTION_TIME", "FRICTION_RATE_TIME", "scaled"]

#: Time scale [s] of the default friction random walk of the ``chain`` model.
FRICTION_TIME = 400.0
#: Time scale [s] of the default random walk of the friction's drift (``chain``):
#: ``q_rate = (W·R)² / FRICTION_RATE_TIME³``.
FRICTION_RATE_TIME = 7.5
#: The paper's Kalman weights (section 4): Q on the disturbance noise, R on each measurement.
PAPER_Q = 35.0
PAPER_R = 1e-5
#: Smallest sensor-noise level the chain model uses, per channel (SI): a measurement
#: taken as exact makes the covariances singular.
NOISE_FLOOR = {"surface_speed": 1e-3, "surface_torque": 1.0, "surface_angle": 1e-4}
#: Default restart limit [s] for gaps.
RESTART_GAP = 5.0

#: Columns of the estimates table and their SI units.
COLUMNS: dict[str, str] = {
    "time_s": "s",
    "surface_speed": "rad/s",
    "surface_torque": "N·m",
    "bit_speed": "rad/s",
    "bit_speed_std": "rad/s",
    "bit_speed_filtered": "rad/s",
    "friction_torque": "N·m",
    "friction_torque_std": "N·m",
    "twist": "rad",
    "twist_std": "rad",
}
#: The standard-deviation columns of :data:`COLUMNS`.
STD_COLUMNS = tuple(name for name in COLUMNS if name.endswith("_std"))


@dataclass(frozen=True)
class EstimatorSettings:
    """What the estimator was run with (the ``estimator`` entry of a summary).

    Attributes
    ----------
    model : str
        ``chain`` or ``reduced``.
    smoother : bool
        Whether the reported estimates are smoothed (RTS) or filtered.
    measured : tuple of str
        Measured channels; ``surface_torque`` is the input.
    noise : dict of str to float
        Sensor-noise standard deviations used (speed [rad/s], torque [N·m], angle [rad])
        and whether they were measured on the log.
    friction_q : float
        Friction random-walk intensity [N²·m²/s].
    friction_rate_q : float
        Intensity of the random walk of the friction's drift [N²·m²/s³] (0 for ``reduced``).
    measurement_var : tuple of float
        Discrete measurement variances, per measured channel.
    restart_gap : float
        Gaps longer than this restart the filter [s].
    median_step : float
        Median sample step [s].
    steady_bit_speed_std : float
        Bit-speed standard deviation of the reported estimate at its steady state (the
        median step, every measurement present) [rad/s].
    """

    model: str
    smoother: bool
    measured: tuple[str, ...]
    noise: dict[str, Any]
    friction_q: float
    friction_rate_q: float
    measurement_var: tuple[float, ...]
    restart_gap: float
    median_step: float
    steady_bit_speed_std: float

    def as_dict(self) -> dict[str, Any]:
        """Plain types, for JSON."""
        d = asdict(self)
        d["measured"] = list(self.measured)
        d["measurement_var"] = list(self.measurement_var)
        return d


@dataclass
class Estimates:
    """The estimates table and how it was made.

    Attributes
    ----------
    columns : dict of str to ndarray
        Keyed as :data:`COLUMNS`, all of one length.
    settings : EstimatorSettings
    counts : dict of str to int
        Samples predicted without a speed measurement, torque samples held, restarts,
        irregular steps, and samples whose covariance was propagated (not steady).
    warnings : list of str
        The counts above that are not zero, as sentences for the summary.
    blind : list of (float, float)
        Spans [s] (from the last measured sample before to the first after) of the runs
        of samples without any measurement that last longer than the restart gap: the
        estimates there are NaN and the filter restarts after each, as after a gap in
        the time axis.
    starts : ndarray of int64
        Samples where the filter (re)starts (the first sample, after gaps and blind runs).
    propagated : ndarray of int64
        Samples whose covariance was propagated (the filter not at its steady state).
    irregular : ndarray of int64
        Samples reached by a step other than the median one (and not a restart).
    segments : list of DepthSegment
        The stretches estimated with one string each, when the string came from a
        geometry (:func:`estimate_along_depth`); empty otherwise.
    innovations : ndarray, shape (len(settings.measured), N)
        The causal filter's normalised innovations (drillscope.estimation.kalman.FilterResult), NaN
        where a measurement is missing; drillscope.estimation.fit tests the model with them.
    constrained : ndarray of int8, shape (N,)
        Per sample, whether the bit speed was held at zero, as a bit that does not turn
        backwards (drillscope.estimation.constrain.constrain_bit: 0 the top drive stopped,
        ``TURNING`` not held, ``HELD`` held, its mean below zero, ``BELOW_BAND`` held,
        more than 2σ below).
    """

    columns: dict[str, np.ndarray]
    settings: EstimatorSettings
    counts: dict[str, int]
    warnings: list[str] = field(default_factory=list)
    blind: list[tuple[float, float]] = field(default_factory=list)
    starts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    propagated: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    irregular: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    segments: list["DepthSegment"] = field(default_factory=list)
    innovations: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    constrained: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))

    units = COLUMNS

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return int(self.columns["time_s"].size)

    def frame(self):  # type: ignore[no-untyped-def]
        """The table as a pandas DataFrame; ``frame.attrs["units"]`` holds the units."""
        import pandas as pd

        frame = pd.DataFrame(self.columns)
        frame.attrs["units"] = dict(COLUMNS)
        return frame


def scaled(est: Estimates, factor: float) -> Estimates:
    """``est`` with its standard deviations (:data:`STD_COLUMNS` and the settings'
    ``steady_bit_speed_std``) multiplied by ``factor`` [-] (drillscope.estimation.fit.applied_scale);
    ``est`` itself where the factor is 1."""
    if factor == 1.0:
        return est
    columns = {name: col * factor if name in STD_COLUMNS else col for name, col in est.columns.items()}
    settings = replace(est.settings, steady_bit_speed_std=est.settings.steady_bit_speed_std * factor)
    return replace(est, columns=columns, settings=settings)


def _hold(u: np.ndarray) -> tuple[np.ndarray, int]:
    """Replace NaN input samples by the previous finite one (the first finite one at the
    start); return the filled input and how many were filled."""
    bad = ~np.isfinite(u)
    n_bad = int(bad.sum())
    if not n_bad:
        return u, 0
    idx = np.where(bad, 0, np.arange(u.size))
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(~bad))
    filled = u[idx]
    filled[: first] = u[first]
    return filled, n_bad


def _unwrap(angle: np.ndarray, speed: np.ndarray | None, t: np.ndarray) -> np.ndarray:
    """Angle made continuous: each step between finite samples gets the multiple of 2π that
    brings it closest to the speed times the elapsed time (or to zero without a speed
    channel), so a wrapped angle channel is unwrapped even when the string turns more than
    half a revolution per sample, and across missing samples."""
    ok = np.flatnonzero(np.isfinite(angle))
    if ok.size < 2:
        return angle
    d = np.diff(angle[ok])
    if speed is None:
        expected = np.zeros_like(d)
    else:
        # the turn between two finite samples: mean logged speed over the samples between
        w = np.nan_to_num(speed)
        cum = np.concatenate([[0.0], np.cumsum(w[:-1] * np.diff(t))])
        expected = cum[ok[1:]] - cum[ok[:-1]]
    turns = np.rint((expected - d) / (2 * np.pi))
    if not turns.any():
        return angle
    out = angle.copy()
    out[ok] += np.concatenate([[0.0], np.cumsum(turns)]) * 2 * np.pi
    return out


def _initial_mean(sm: StateModel, string: DrillString, speed: float, torque: float, angle: float) -> np.ndarray:
    """Steady rigid rotation at the first measured speed, springs wound by the first torque."""
    x = np.zeros(sm.n)
    carried = torque - string.cr * speed if sm.name == "chain" else torque
    for i, k in enumerate(sm.stiffness):
        x[i] = carried / k
    for name in sm.states:
        if name.endswith("_speed"):
            x[sm.states.index(name)] = speed
    x[sm.states.index("friction")] = carried - (string.cm * speed if sm.name == "chain" else 0.0)
    if "surface_angle" in sm.states:
        x[sm.states.index("surface_angle")] = angle
    return x


def _initial_cov(sm: StateModel, string: DrillString, noise: Noise) -> np.ndarray:
    """A wide prior: twists of one 2·W·R torque, speeds of 10 rad/s, friction of 2·W·R, its
    drift of 2·W·R in 10 s."""
    torque = 2.0 * string.wob * string.R
    sd = np.zeros(sm.n)
    sd[: sm.stiffness.size] = torque / sm.stiffness
    for i, name in enumerate(sm.states):
        if name.endswith("_speed"):
            sd[i] = 10.0
    sd[sm.states.index("friction")] = torque
    if "friction_rate" in sm.states:
        sd[sm.states.index("friction_rate")] = torque / 10.0
    if "surface_angle" in sm.states:
        sd[sm.states.index("surface_angle")] = max(noise.angle, 1e-3) * 10
    return np.diag(sd**2)


def blind_runs(t: np.ndarray, measured: np.ndarray, limit: float) -> list[tuple[int, int]]:
    """Index ranges ``[a, b)`` of the runs of samples without a measurement whose span,
    from the last measured sample before to the first after (the log's ends where there is
    none), is longer than ``limit`` [s]."""
    edges = np.diff(np.concatenate([[1], measured.astype(np.int8), [1]]))
    starts, stops = np.flatnonzero(edges == -1), np.flatnonzero(edges == 1)
    before = t[np.maximum(starts - 1, 0)]
    after = t[np.minimum(stops, t.size - 1)]
    long = after - before > limit
    return [(int(a), int(b)) for a, b in zip(starts[long], stops[long])]


def _first_finite(x: np.ndarray, start: int, stop: int) -> float:
    seg = x[start:stop]
    ok = np.flatnonzero(np.isfinite(seg))
    return float(seg[ok[0]]) if ok.size else 0.0


def weights(string: DrillString, model: str, measured: tuple[str, ...], levels: Noise, median: float,
            friction_q: float | None = None,
            friction_rate_q: float | None = None) -> tuple[float, float, np.ndarray, float]:
    """The estimator's weights (module notes): friction random-walk intensity [N²·m²/s], its
    drift's [N²·m²/s³], the discrete measurement variances of the ``measured`` channels,
    and the input (torque) noise standard deviation [N·m]; ``levels`` are the sensor-noise
    levels and ``median`` the median step [s]."""
    if model == "chain":
        q = friction_q if friction_q is not None else (string.wob * string.R) ** 2 / FRICTION_TIME
        q_rate = (friction_rate_q if friction_rate_q is not None
                  else (string.wob * string.R) ** 2 / FRICTION_RATE_TIME**3)
        sd = {"surface_speed": levels.speed, "surface_angle": levels.angle}
        R = np.array([max(sd[r], NOISE_FLOOR[r]) ** 2 for r in measured])
        return q, q_rate, R, max(levels.torque, NOISE_FLOOR["surface_torque"])
    q = friction_q if friction_q is not None else PAPER_Q
    return q, 0.0, np.full(len(measured), PAPER_R / median), 0.0


def measured_roles(sm: StateModel, channels: Any) -> tuple[str, ...]:
    """The channels the estimator measures of those in ``channels`` (a log): speed, and the
    angle when the model has it; the angle alone without speed."""
    return tuple(r for r in sm.measured if r in channels) if "surface_speed" in channels else ("surface_angle",)


def estimate(
    log: Log,
    string: DrillString | None = None,
    model: str = "chain",
    *,
    smoother: bool = True,
    noise: Noise | None = None,
    friction_q: float | None = None,
    friction_rate_q: float | None = None,
    restart_gap: float | None = None,
    use_angle: bool = True,
    median_step: float | None = None,
) -> Estimates:
    """Estimate bit speed, bit-rock torque and twist from a log's surface channels.

    The steps, each a function of this module: check the log and the settings
    (:func:`_check_inputs`); build the estimator model and check that the measured channels
    observe it (:func:`_observable_model`); classify the log's steps and choose the restart
    gap (:func:`_time_base`); take the sensor-noise levels (:func:`_noise_levels`) and the
    weights (:func:`weights`); discretise and solve the steady state; read the input torque
    (:func:`_input`) and the measurements (:func:`_measurements`); find the restarts
    (:func:`_restarts`) and the prior at each (:func:`_prior`); run the Kalman filter and the
    RTS smoother; and assemble the table (:func:`_table`), the counts and the settings.

    Parameters
    ----------
    log : Log
        Needs ``surface_torque`` [N·m] and ``surface_speed`` [rad/s] or ``surface_angle``
        [rad].
    string : DrillString, optional
        Parameter set; the paper's appendix by default.
    model : str
        ``chain`` (default) or ``reduced`` (the paper's, with its weights).
    smoother : bool
        Report RTS-smoothed estimates (default) or the causal filter's.
    noise : Noise, optional
        Sensor-noise standard deviations; measured on the log where not given (a zero
        field is measured too).
    friction_q : float, optional
        Friction random-walk intensity [N²·m²/s]; see the module notes for the default.
    friction_rate_q : float, optional
        Intensity of the random walk of the friction's drift [N²·m²/s³] (``chain``).
    restart_gap : float, optional
        Gaps longer than this [s] restart the filter; shorter ones are predicted through.
        Default 5 s, or five median steps of a log sampled more slowly than every second.
    use_angle : bool
        Measure ``surface_angle`` when the log has it.
    median_step : float, optional
        The log's median step [s] (measured on ``log`` by default; a chunk of a long log
        takes the whole log's, so that it is discretised alike).

    Returns
    -------
    Estimates

    Raises
    ------
    FormatError
        A needed channel is missing.
    ParameterError
        An impossible setting.
    """
    string = string or PAPER_STRING
    where = log.source or "the log"
    has_speed, angle = _check_inputs(log, where, model, use_angle, restart_gap, friction_q, friction_rate_q)
    t = np.asarray(log.time, dtype=np.float64)
    sm, measured, idx = _observable_model(log, string, model, angle, has_speed, where)
    classes, steps, median, restart_gap = _time_base(t, median_step, restart_gap)
    given, levels = _noise_levels(log, noise, angle)
    q, q_rate, R, input_std = weights(string, model, measured, levels, median, friction_q, friction_rate_q)
    disc = discretize(sm.A, sm.B, sm.noise_intensity(q, q_rate), steps, input_std)
    try:
        steady = steady_state(disc.Ad[0], disc.Qd[0], idx, R)
    except ParameterError as exc:  # the log it was tried on, named
        raise ParameterError(f"{where}: {exc}") from None
    torque, n_held, u = _input(log)
    speed, y = _measurements(log, t, has_speed, angle)
    blind, starts = _restarts(t, y, classes, restart_gap)
    ref = speed if speed is not None else np.gradient(y[:, 0], t)
    X0, P0 = _prior(sm, string, levels, ref, torque, y, starts)
    # the bit speed, friction and twist, and the rows that give their covariances (estimation.constrain)
    cross, cross_scale = cross_rows(sm.bit_speed, np.stack([sm.friction, sm.twist]),
                                    steady.Ps if smoother else steady.Pf)
    H = np.vstack([sm.bit_speed, sm.friction, sm.twist, cross])

    # split over the cores where the filter's convergence proves it exact (drillscope.estimation.split)
    filtered, bit_filtered, _ = filter_and_smooth(y, u, classes, disc, idx, R, X0, P0, steady, H, smoother)
    propagated = np.flatnonzero(filtered.slot >= 0)
    mean, var = filtered.mean, filtered.var
    # the smoother's bit does not turn backwards (the causal filter's stays the paper's)
    turning = turning_speed(t, speed, y[:, -1] if angle else None)
    constrained = constrain_bit(mean, var, turning, STOP_SPEED, cross_scale, hold=smoother)
    columns = _table(t, ref, torque, mean, var, bit_filtered, blind)
    for a, b in blind:
        constrained[a:b] = 0

    n_blind = sum(b - a for a, b in blind)  # without any measurement: not predicted through
    irregular = np.flatnonzero(classes > 0)
    counts = {
        "speed_missing_predicted": int(np.count_nonzero(~np.isfinite(speed))) - n_blind if has_speed else 0,
        "torque_held": n_held,
        "restarts": int(starts.size - 1),
        "irregular_steps": int(irregular.size),
        "covariance_propagated": int(propagated.size),
        "samples_unestimated": n_blind,
        **table_counts(constrained, columns["bit_speed"], columns["bit_speed_std"]),
    }
    settings = EstimatorSettings(
        model=model,
        smoother=smoother,
        measured=measured,
        noise={"speed": levels.speed, "torque": levels.torque, "angle": levels.angle,
               "measured_on_log": [r for r, g in zip(("speed", "torque", "angle"),
                                                     (given.speed, given.torque, given.angle)) if g <= 0]},
        friction_q=float(q),
        friction_rate_q=float(q_rate),
        measurement_var=tuple(float(r) for r in R),
        restart_gap=float(restart_gap),
        median_step=median,
        steady_bit_speed_std=float(np.sqrt(sm.bit_speed @ (steady.Ps if smoother else steady.Pf) @ sm.bit_speed)),
    )
    spans = [(float(t[max(a - 1, 0)]), float(t[min(b, t.size - 1)])) for a, b in blind]
    return Estimates(columns, settings, counts, count_warnings(counts, len(blind), restart_gap), spans, starts,
                     propagated, irregular, innovations=filtered.normalized,
                     constrained=constrained)


def table_counts(constrained: np.ndarray, bit_speed: np.ndarray, bit_speed_std: np.ndarray) -> dict[str, int]:
    """The counts of the table's samples: of :attr:`Estimates.constrained`, the samples of a
    turning string, and of those the ones whose bit-speed estimate was held at zero (its
    mean below zero) and the ones that lay more than 2σ below zero; and the estimated
    samples whose standard deviation is lost (NaN: the smoother's variance came out
    negative, rounding in an ill-conditioned string model)."""
    return {"bit_speed_turning": int(np.count_nonzero(constrained >= TURNING)),
            "bit_speed_held": int(np.count_nonzero(constrained >= HELD)),
            "bit_speed_below_band": int(np.count_nonzero(constrained == BELOW_BAND)),
            "bit_speed_std_lost": int(np.count_nonzero(np.isfinite(bit_speed) & ~np.isfinite(bit_speed_std)))}


def _check_inputs(log: Log, where: str, model: str, use_angle: bool, restart_gap: float | None,
                  friction_q: float | None, friction_rate_q: float | None) -> tuple[bool, bool]:
    """Refuse a log or a setting the estimator cannot use; return whether the log has the
    surface speed and whether its surface angle is measured."""
    if model not in MODELS:
        raise ParameterError(f"unknown estimator model {model!r}; use one of {', '.join(MODELS)}.")
    if "surface_torque" not in log:
        raise FormatError(f"{where}: no surface_torque channel, the estimator's input; map the top-drive "
                          "torque with --map surface_torque=COLUMN:UNIT.")
    has_speed = "surface_speed" in log
    angle = use_angle and "surface_angle" in log
    if not has_speed and not angle:
        raise FormatError(f"{where}: no surface_speed channel (and no surface_angle): the bit is not observable "
                          "from torque alone; map the top-drive speed with --map surface_speed=COLUMN:UNIT.")
    if restart_gap is not None and not (np.isfinite(restart_gap) and restart_gap > 0):
        raise ParameterError(f"restart gap {restart_gap!r} s is impossible; give a positive number of seconds.")
    for name, value, unit in (("friction random-walk intensity", friction_q, "N²·m²/s"),
                              ("friction drift intensity", friction_rate_q, "N²·m²/s³")):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} {value!r} is impossible; give a positive number in {unit}.")
    if len(log) < 2:
        raise FormatError(f"{where}: {len(log)} sample; the estimator needs at least two.")
    for role in ("surface_torque", *(("surface_speed",) if has_speed else ()), *(("surface_angle",) if angle else ())):
        if not np.isfinite(log[role]).any():
            raise FormatError(f"{where}: the {role} channel has no valid sample; check its column or field and its "
                              "null value, or map another one.")
    return has_speed, angle


def _observable_model(log: Log, string: DrillString, model: str, angle: bool, has_speed: bool,
                      where: str) -> tuple[StateModel, tuple[str, ...], np.ndarray]:
    """The estimator model, its measured channels and their state indices; refuse a model
    that the measured channels do not observe."""
    sm = state_model(string, model, angle=angle)
    measured = measured_roles(sm, log)
    if modes := unobservable_modes(sm.A, np.stack([sm.row(r) for r in measured])):
        fix = ("check the string parameters (a near-zero stiffness or inertia hides modes)" if has_speed
               else "add the surface_speed channel")
        raise FormatError(f"{where}: the {model} model is not observable from {', '.join(measured)} "
                          f"({len(modes)} hidden modes); {fix}.")
    return sm, measured, np.array([sm.states.index(r) for r in measured], dtype=np.int64)


def restart_gap_for(median_step: float) -> float:
    """The estimator's restart limit [s] on samples every ``median_step`` [s]: a gap longer
    than this restarts the filter (and the detector labels the window ``gap``).
    :data:`RESTART_GAP`, and at least five steps of a slowly sampled log."""
    return max(RESTART_GAP, 5.0 * median_step) if math.isfinite(median_step) else RESTART_GAP


def _time_base(t: np.ndarray, median_step: float | None,
               restart_gap: float | None) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Step classes, the distinct steps [s], the median step [s] and the restart gap [s]
    (by default 5 s, and at least five steps of a slowly sampled log)."""
    if median_step is None:
        median_step = strided.median_step(t)
    if restart_gap is None:
        restart_gap = restart_gap_for(median_step)
    classes, steps, median = step_classes(t, restart_gap, median_step)
    if restart_gap <= 2.0 * median:
        raise ParameterError(f"restart gap {restart_gap:g} s is not longer than two sample steps "
                             f"({median:g} s each); give a longer one.")
    return classes, steps, median, restart_gap


def _noise_levels(log: Log, noise: Noise | None, angle: bool) -> tuple[Noise, Noise]:
    """The noise levels asked for and those used: each level not given (zero) is measured on
    the log (zero only for a constant channel: then the floor of :func:`weights`)."""
    given = noise or Noise()
    wanted = (given.speed, given.torque, given.angle if angle else 1.0)
    measured_noise = sensor_noise(log) if min(wanted) <= 0 else given
    levels = Noise(*(g if g > 0 else m for g, m in
                     zip((given.speed, given.torque, given.angle),
                         (measured_noise.speed, measured_noise.torque, measured_noise.angle))))
    return given, levels


def _input(log: Log) -> tuple[np.ndarray, int, np.ndarray]:
    """The logged torque with missing samples held, how many were held, and the input held
    over each step from k to k + 1 (the mean of the two samples that bound it)."""
    torque, n_held = _hold(np.asarray(log["surface_torque"], dtype=np.float64))
    u = np.empty_like(torque)
    np.add(torque[:-1], torque[1:], out=u[:-1])
    u[:-1] *= 0.5
    u[-1] = torque[-1]
    return torque, n_held, u


def _measurements(log: Log, t: np.ndarray, has_speed: bool,
                  angle: bool) -> tuple[np.ndarray | None, np.ndarray]:
    """The surface speed (None without it) and the measurement matrix, one column per
    measured channel (the angle unwrapped)."""
    speed = np.asarray(log["surface_speed"], dtype=np.float64) if has_speed else None
    cols = [speed] if speed is not None else []
    if angle:
        cols.append(_unwrap(np.asarray(log["surface_angle"], dtype=np.float64), speed, t))
    return speed, cols[0][:, None] if len(cols) == 1 else np.column_stack(cols)


def _restarts(t: np.ndarray, y: np.ndarray, classes: np.ndarray,
              restart_gap: float) -> tuple[list[tuple[int, int]], np.ndarray]:
    """The runs without any measurement longer than the restart gap (gaps too: the filter
    restarts after each, marked in ``classes`` in place) and every sample where the filter
    (re)starts."""
    blind = blind_runs(t, np.isfinite(y).any(axis=1), restart_gap)
    for _, b in blind:
        if b < t.size:
            classes[b] = -1
    return blind, np.flatnonzero(classes < 0)


def _prior(sm: StateModel, string: DrillString, levels: Noise, ref: np.ndarray, torque: np.ndarray,
           y: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The prior mean at each (re)start and the one prior covariance."""
    stops = np.append(starts[1:], ref.size)
    X0 = np.stack([_initial_mean(sm, string, _first_finite(ref, a, b), float(torque[a]),
                                 _first_finite(y[:, -1], a, b)) for a, b in zip(starts, stops)])
    return X0, _initial_cov(sm, string, levels)


def _table(t: np.ndarray, surface_speed: np.ndarray, torque: np.ndarray, mean: np.ndarray, var: np.ndarray,
           bit_filtered: np.ndarray, blind: list[tuple[int, int]]) -> dict[str, np.ndarray]:
    """The estimates table (:data:`COLUMNS`) from the estimated rows (bit speed, friction,
    twist) and their variances (turned into standard deviations in place); NaN over the runs
    without measurements."""
    with np.errstate(invalid="ignore"):  # a negative variance (rounding) is lost, counted (table_counts)
        np.sqrt(var, out=var)
    columns = {
        "time_s": t,
        "surface_speed": surface_speed,
        "surface_torque": torque,
        "bit_speed": mean[0], "bit_speed_std": var[0],
        "bit_speed_filtered": bit_filtered,
        "friction_torque": mean[1], "friction_torque_std": var[1],
        "twist": mean[2], "twist_std": var[2],
    }
    columns = {name: columns[name] for name in COLUMNS}
    for a, b in blind:
        for name in list(COLUMNS)[3:]:  # the estimates, not the logged channels
            columns[name][a:b] = np.nan
    return columns


def count_warnings(counts: dict[str, int], blind_runs: int, restart_gap: float) -> list[str]:
    """The estimator's warnings: its counts (:attr:`Estimates.counts`) that are not zero,
    as sentences; ``blind_runs`` is the number of runs without a measurement left
    unestimated."""
    warnings = []
    if counts["speed_missing_predicted"]:
        warnings.append(f"estimator: {counted(counts['speed_missing_predicted'], 'sample')} without surface speed "
                        "predicted "
                        "through")
    if counts["torque_held"]:
        warnings.append(f"estimator: {counted(counts['torque_held'], 'missing torque sample')} held at the previous "
                        "value")
    if blind_runs:
        warnings.append(f"estimator: {counted(counts['samples_unestimated'], 'sample')} in "
                        f"{counted(blind_runs, 'run')} without a "
                        f"measurement longer than {restart_gap:g} s left unestimated (NaN), as gaps")
    if counts["restarts"]:
        warnings.append(f"estimator: restarted after {counted(counts['restarts'], 'gap')} longer than "
                        f"{restart_gap:g} s")
    if counts.get("bit_speed_std_lost"):
        warnings.append(f"estimator: the smoother's variance came out negative on "
                        f"{counted(counts['bit_speed_std_lost'], 'sample')} (rounding in an ill-conditioned string "
                        "model: a section far lighter or stiffer than the rest); their ±2σ band is unknown (NaN)")
    below, turning = counts.get("bit_speed_below_band", 0), counts.get("bit_speed_turning", 0)
    if turning and below > UNDERSHOOT_SHARE * turning:
        warnings.append(f"estimator: the bit speed's estimate lay more than 2σ below zero on {below / turning:.1%} of "
                        "the turning samples before it was held at zero, as a bit that does not turn backwards "
                        "(docs/model.md, 13); an undershoot this large may mean that the string model does not fit "
                        "the log")
    return warnings


# ---------------------------------------------------------------------------------------------
# Depth tracking: a string geometry rebuilt as the bit depth changes (docs/model.md, 16)

#: The estimated columns of the table (the others are the logged channels).
_ESTIMATED = tuple(COLUMNS)[3:]
#: A new string is built when the bit depth has moved this fraction of the depth [-].
DEPTH_STEP = 0.01
#: Each depth segment is estimated with this much of its neighbours' samples on each side
#: [s]: the filter and the smoother forget where they started well within it. Measured on
#: the ``well`` preset at 100 Hz (one string, stretches of 10 s estimated apart against the
#: whole log): largest bit-speed difference 0.016 rad/s with 5 s, 6e-5 rad/s with 10 s,
#: 2e-9 rad/s with 20 s.
DEPTH_OVERLAP = 10.0
#: Surface speed below which the top drive counts as stopped [rad/s] (the detector's
#: rotating limit).
STOP_SPEED = 0.5
#: The estimator warns of its bit speed's undershoot when more than this share of the
#: turning samples lay more than 2σ below zero before it was held (drillscope.estimation.constrain) [-].
UNDERSHOOT_SHARE = 0.02
#: Depth segments are at least this long [s] (a trip does not rebuild the string every
#: second).
MIN_DEPTH_SEGMENT = DEPTH_OVERLAP


@dataclass(frozen=True)
class DepthSegment:
    """A stretch of the log estimated with one string.

    Attributes
    ----------
    start, stop : int
        Sample range ``[start, stop)``.
    t_start, t_end : float
        Times of its first and last sample [s].
    depth_m : float
        Bit depth the string was built for [m].
    natural_period_s : float
        First natural period of that string, top drive held [s].
    """

    start: int
    stop: int
    t_start: float
    t_end: float
    depth_m: float
    natural_period_s: float

    def as_dict(self) -> dict[str, float]:
        """Plain types, for JSON."""
        return {"t_start": self.t_start, "t_end": self.t_end, "depth_m": self.depth_m,
                "natural_period_s": self.natural_period_s}


def string_depth(log: Log, depth: float | None = None) -> tuple[np.ndarray, str]:
    """The bit depth [m] each sample's string is built for, and where it came from.

    ``depth`` (a fixed depth) wins; else the log's ``bit_depth``, else its ``hole_depth``
    (the string's length while the bit is on bottom). Missing samples take the previous
    depth (the first known one at the start).

    Raises
    ------
    ParameterError
        When there is no depth: neither ``depth`` nor a depth channel with a valid sample.
    """
    where = log.source or "the log"
    if depth is not None:
        if not (np.isfinite(depth) and depth > 0):
            raise ParameterError(f"--depth {depth!r} is impossible; give the bit depth as a positive number of metres.")
        return np.full(len(log), float(depth)), "fixed"
    for role in ("bit_depth", "hole_depth"):
        if role in log and np.isfinite(log[role]).any():
            held, _ = _hold(np.asarray(log[role], dtype=np.float64))
            return held, role
    raise ParameterError(f"{where}: a string geometry needs the bit depth, and the log has no bit_depth or hole_depth "
                         "channel with a valid sample; give the depth with --depth M or map the depth channel.")


def depth_segments(t: np.ndarray, depth: np.ndarray, step: float = DEPTH_STEP,
                   min_duration: float = MIN_DEPTH_SEGMENT) -> list[tuple[int, int, float]]:
    """Cut a log into stretches of nearly constant bit depth.

    A stretch ends where the depth leaves ``step`` (a fraction) of its value at the
    stretch's start, once the stretch lasts ``min_duration`` [s]; each stretch's string is
    built for the middle of the depths it spans (so it is within ``step / 2`` of every
    sample's, except on fast trips, where the minimum duration wins).

    Returns
    -------
    list of (start, stop, depth)
        Sample ranges ``[start, stop)`` and their depth [m].
    """
    out = []
    a, n = 0, t.size
    while a < n:
        ref = depth[a]
        off = _first_off(depth, a, step * ref)
        late = int(np.searchsorted(t, t[a] + min_duration))
        b = n if off < 0 else max(off, late)
        b = n if b >= n or t[-1] - t[min(b, n - 1)] < min_duration else b  # no short tail
        part = depth[a:b]
        out.append((a, b, 0.5 * float(part.min() + part.max())))
        a = b
    return out


def _first_off(depth: np.ndarray, a: int, tol: float) -> int:
    """The first sample from ``a`` whose depth is more than ``tol`` [m] from ``depth[a]``, or
    -1: looked for in blocks that double, so that cutting a long log costs about one pass
    over it, not one pass over the rest of the log per stretch."""
    ref, size = depth[a], 4096
    while a < depth.size:
        off = np.flatnonzero(np.abs(depth[a:a + size] - ref) > tol)
        if off.size:
            return a + int(off[0])
        a, size = a + size, 2 * size
    return -1


def _part(log: Log, a: int, b: int) -> Log:
    return Log(time=log.time[a:b], channels={r: replace(c, values=c.values[a:b]) for r, c in log.channels.items()},
               start_time=log.start_time, source=log.source, reader=log.reader)


def estimate_along_depth(log: Log, geometry: Geometry, model: str = "chain", *, depth: float | None = None,
                         depth_step: float = DEPTH_STEP, **options: Any) -> Estimates:
    """Estimate with a string built from ``geometry`` at the bit depth, rebuilt as it changes.

    The log is cut into stretches of nearly constant depth (:func:`depth_segments`), each
    estimated by :func:`estimate` with its own string (:func:`drillscope.string.geometry.reduce`)
    over the stretch and :data:`DEPTH_OVERLAP` seconds of its neighbours, keeping the
    stretch's own samples: the state (twists, speeds, friction) means the same in every
    string, and the filter carries it across each change by running through the overlap.
    The noise levels, median step and restart gap are the whole log's. Counts, restarts
    and runs without measurements are those of the whole log.

    Parameters
    ----------
    log : Log
        As for :func:`estimate`; ``bit_depth`` or ``hole_depth`` [m] give the depth.
    geometry : Geometry
        The string's geometry.
    depth : float, optional
        A fixed bit depth [m] for a log without a depth channel (it wins over the channel).
    depth_step : float
        Fraction of the depth the bit moves before the string is rebuilt [-].
    **options
        Keyword options of :func:`estimate` (``smoother``, ``noise``, ...).

    Returns
    -------
    Estimates
        With :attr:`Estimates.segments`, one :class:`DepthSegment` per string.
    """
    if not (np.isfinite(depth_step) and depth_step > 0):
        raise ParameterError(f"depth step {depth_step!r} is impossible; give a positive fraction of the depth.")
    where = log.source or "the log"
    check = {k: options.get(k) for k in ("restart_gap", "friction_q", "friction_rate_q")}
    has_speed, angle = _check_inputs(log, where, model, options.get("use_angle", True), **check)
    t = np.asarray(log.time, dtype=np.float64)
    bit_depth, _ = string_depth(log, depth)
    classes, _, median, restart_gap = _time_base(t, options.pop("median_step", None), options.pop("restart_gap", None))
    given, levels = _noise_levels(log, options.pop("noise", None), angle)
    pieces_at = stop_runs(t, log["surface_speed"] if has_speed else None, restart_gap)
    runs = [(a + lo, a + hi, d) for a, b in pieces_at
            for lo, hi, d in depth_segments(t[a:b], bit_depth[a:b], depth_step)]
    strings = [reduce(geometry, d) for _, _, d in runs]
    if len(runs) == 1:
        est = estimate(log, strings[0].string, model, noise=levels, median_step=median, restart_gap=restart_gap,
                       **options)
        est.segments = [DepthSegment(0, t.size, float(t[0]), float(t[-1]), runs[0][2],
                                     float(strings[0].periods[0]))]
        est.settings = replace(est.settings, noise={**est.settings.noise, "measured_on_log": _measured(given, angle)})
        est.counts["restarts_at_stops"] = 0
        return est
    # the estimates only: the logged channels (time, speed, torque) are the whole log's (_joined)
    columns = {name: np.empty(t.size) for name in _ESTIMATED}
    innovations: np.ndarray | None = None  # the stretches' own innovations, joined (drillscope.estimation.fit)
    constrained = np.zeros(t.size, np.int8)  # and where the bit speed was held at zero
    segments, settings, propagated, irregular = [], [], [], []
    bounds = np.array([a for a, _ in pieces_at] + [t.size])
    for (a, b, d), red in zip(runs, strings):
        k = int(np.searchsorted(bounds, a, side="right")) - 1  # the piece between stops holding it
        ea = max(int(bounds[k]), int(np.searchsorted(t, t[a] - DEPTH_OVERLAP)))
        eb = min(int(bounds[k + 1]), int(np.searchsorted(t, t[b - 1] + DEPTH_OVERLAP, side="right")))
        part = estimate(_part(log, ea, eb), red.string, model, noise=levels, median_step=median,
                        restart_gap=restart_gap, **options)
        for name in _ESTIMATED:  # the stretch's own samples, as each is done (one table in memory)
            columns[name][a:b] = part.columns[name][a - ea:b - ea]
        if innovations is None:  # the stretches cover the log: every sample is written
            innovations = np.empty((part.innovations.shape[0], t.size))
        innovations[:, a:b] = part.innovations[:, a - ea:b - ea]
        constrained[a:b] = part.constrained[a - ea:b - ea]
        for store, idx in ((propagated, part.propagated), (irregular, part.irregular)):
            store.append(idx[(idx >= a - ea) & (idx < b - ea)] + ea)
        settings.append(part.settings)
        segments.append(DepthSegment(a, b, float(t[a]), float(t[b - 1]), d, float(red.periods[0])))
        del part
    return _joined(log, t, classes, restart_gap, has_speed, angle, given, columns, settings,
                   np.concatenate(propagated).astype(np.int64), np.concatenate(irregular).astype(np.int64), segments,
                   bounds[1:-1], innovations, constrained)


def stop_runs(t: np.ndarray, speed: np.ndarray | None, restart_gap: float) -> list[tuple[int, int]]:
    """The log cut at its stops: sample ranges ``[a, b)`` that alternate between turning and
    stopped stretches, a stop being a run of surface speed below :data:`STOP_SPEED` longer
    than ``restart_gap`` [s] (a connection: the brake holds the top drive, a plant the chain
    model does not describe, so the estimate restarts after it and the smoother keeps the
    stretches apart)."""
    if speed is None:
        return [(0, t.size)]
    slow = np.abs(np.nan_to_num(speed, nan=np.inf)) < STOP_SPEED
    edges = np.diff(np.concatenate([[0], slow.astype(np.int8), [0]]))
    cuts = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        if t[b - 1] - t[a] > restart_gap:
            cuts += [int(a), int(b)]
    cuts = sorted(set([0, *cuts, t.size]))
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def _measured(given: Noise, angle: bool) -> list[str]:
    return [r for r, g in zip(("speed", "torque", "angle"), (given.speed, given.torque, given.angle)) if g <= 0]


def _joined(log: Log, t: np.ndarray, classes: np.ndarray, restart_gap: float, has_speed: bool, angle: bool,
            given: Noise, columns: dict[str, np.ndarray], settings: list[EstimatorSettings], propagated: np.ndarray,
            irregular: np.ndarray, segments: list[DepthSegment], stops: np.ndarray,
            innovations: np.ndarray | None = None, constrained: np.ndarray | None = None) -> Estimates:
    """One :class:`Estimates` from the stretches' table, settings and normalised innovations
    (each stretch's own samples), with the whole log's counts and the restarts at the edges
    of stops (``stops``, sample indices)."""
    torque, n_held, _ = _input(log)
    speed, y = _measurements(log, t, has_speed, angle)
    logged = {"time_s": t, "surface_speed": speed if speed is not None else np.gradient(y[:, 0], t),
              "surface_torque": torque}
    columns = {name: logged[name] if name in logged else columns[name] for name in COLUMNS}
    blind, starts = _restarts(t, y, classes, restart_gap)
    gap_restarts = int(starts.size - 1)
    starts = np.union1d(starts, stops).astype(np.int64)
    n_blind = sum(b - a for a, b in blind)
    counts = {
        "speed_missing_predicted": int(np.count_nonzero(~np.isfinite(speed))) - n_blind if has_speed else 0,
        "torque_held": n_held,
        "restarts": gap_restarts,
        "irregular_steps": int(irregular.size),
        "covariance_propagated": int(propagated.size),
        "samples_unestimated": n_blind,
        **table_counts(constrained if constrained is not None else np.zeros(0, np.int8), columns["bit_speed"],
                       columns["bit_speed_std"]),
        "restarts_at_stops": int(stops.size),
    }
    joined = replace(settings[0], noise={**settings[0].noise, "measured_on_log": _measured(given, angle)},
                     steady_bit_speed_std=max(s.steady_bit_speed_std for s in settings))
    spans = [(float(t[max(a - 1, 0)]), float(t[min(b, t.size - 1)])) for a, b in blind]
    warnings = count_warnings(counts, len(blind), restart_gap)
    if stops.size:
        warnings.append(f"estimator: restarted at both ends of {stops.size // 2} stops of the top drive longer than "
                        f"{restart_gap:g} s (connections)")
    return Estimates(columns, joined, counts, warnings, spans, starts, propagated, irregular, segments=segments,
                     innovations=innovations if innovations is not None else np.zeros((0, 0)),
                     constrained=constrained if constrained is not None else np.zeros(0, np.int8))
