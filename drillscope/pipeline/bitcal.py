"""A stand's bit calibrated through the estimator, and its logged point seen as the log saw it.

drillscope.sim.frictionfit maps the estimated bit torque's two levels onto the law with
constants measured once (the ``well`` preset's truth). But the levels a log gives are the
estimator's: the smoother rounds off the breakaway peak, by an amount that depends on the
string and the sampling (on the deeper test well the fixed constants put ``α1`` at 6.1
against the truth's 7.0, on the ``well`` preset at 6.4 to 6.6; docs/model.md 20). So the
first guess is refined by indirect inference, the estimator itself being part of the
measurement:

1. the stand is simulated at its logged point (its string, the logged controller, the
   fitted WOB scale) for ``α1`` at each of :data:`FACTORS` times the first guess, for
   :data:`PERIODS` first natural periods (at least :data:`MIN_DURATION_S`), with the log's
   sample step and sensor noise (seeded);
2. each simulated surface log is estimated as the analysis estimated the log (its model,
   smoother and noise levels; the summary's ``estimator`` entry), with the stand's string;
3. the static ratio ``T_stat/T_dyn`` of each estimate after :data:`SKIP_SHARE` of the run
   (drillscope.sim.frictionfit.torque_levels, in blocks of the stand's window length as the
   log's were) is a straight line in ``α1`` (least squares);
   the calibrated ``α1`` is where the line meets the log's ratio, held within
   :data:`drillscope.sim.frictionfit.ALPHA1_RANGE` times the law's and not below the least
   ``α1`` of the runs that stick-slip (only those are on the line: below the onset of the
   stick-slip, a cliff, the ratio is the smooth sliding's, 1.05, whatever ``α1``; the log
   stick-slips, so its bit lies past the onset), and the WOB scale is corrected by the log's
   dynamic level over the runs' there.

Measured on the three test wells (40 periods): the line's points lie within 0.01 of it, and
the calibrated ``α1`` is 6.78 to 7.01 against the truth's 7.0 (docs/model.md 20).

The same run at the calibrated law (:func:`through_run`) classifies the estimate, clipped at
zero (drillscope.detect.windows.clip_estimate), in windows of the stand's own length, their
median SSI being the prediction at the logged point *as the log's detector would see it*:
the log's own class is one of an estimate, whose SSI lies a few per cent above the bit's
where it sticks (docs/model.md 13), so that is what it is compared with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from ..detect.metrics import classify_bit_speed
from ..detect.windows import DetectorSettings, clip_estimate, severity_of
from ..io.noise import Noise
from ..sim.frictionfit import ALPHA1_RANGE, torque_levels
from ..sim.scenario import Scenario
from ..string.modes import natural_period
from ..string.params import DrillString

__all__ = ["Through", "ThroughTask", "through_settings", "through_run", "calibrate", "run_samples", "FACTORS",
           "PERIODS", "MIN_DURATION_S", "SKIP_SHARE", "SEED", "MAX_RUN_SAMPLES", "MIN_WINDOW_SAMPLES"]

#: ``α1`` of the calibration runs, factors on the first guess [-]: the first guess lies below
#: the truth where the smoother rounds the peak (the paper's law: 6.1 to 6.6 for 7.0), and above
#: it for a bit whose static excess is large (the independent well's exponential bit).
FACTORS = (0.6, 0.8, 1.0, 1.2, 1.4)
#: Simulated time of a calibration run, in first natural periods of the stand's string [-]
#: (at 20 periods the 99.5th percentile scattered by up to 0.1 about the line; at 40, 0.01).
PERIODS = 40.0
#: The shortest calibration run [s].
MIN_DURATION_S = 60.0
#: Share of a run left out of its statistics (the wind-up from rest) [-].
SKIP_SHARE = 0.25
#: Seed of the simulated sensor noise [-] (fixed: the calibration is reproducible).
SEED = 0
#: The most samples a calibration run may hold [-] (memory stays bounded: the smoother keeps a
#: covariance per sample; 40 periods of a 20 s string at 100 Hz are 80,000).
MAX_RUN_SAMPLES = 400_000
#: A window shorter than this many sample steps is not classified [-].
MIN_WINDOW_SAMPLES = 4


@dataclass(frozen=True)
class Through:
    """How a simulated stand is estimated and classified as the log was.

    Attributes
    ----------
    model : str
        The estimator's model (``chain`` or ``reduced``).
    smoother : bool
        Smoothed (RTS) or filtered estimates.
    noise : Noise
        Sensor-noise standard deviations, simulated and given to the estimator [SI].
    step : float
        The log's median sample step [s].
    angle : bool
        Whether the estimator measured the top-drive angle.
    settings : DetectorSettings
        The log's thresholds and stick share.
    """

    model: str
    smoother: bool
    noise: Noise
    step: float
    angle: bool
    settings: DetectorSettings


def through_settings(estimator: Mapping[str, Any], settings: DetectorSettings) -> Through | None:
    """The :class:`Through` of a summary's ``estimator`` entry; None where it lacks a usable
    model, step or noise level (then no stand is calibrated, and the advice says why)."""
    def number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if not isinstance(estimator, Mapping):
        return None
    noise, step, measured = estimator.get("noise"), estimator.get("median_step"), estimator.get("measured") or ()
    if not isinstance(noise, Mapping) or not isinstance(measured, (list, tuple)):
        return None
    levels = [noise.get(k) for k in ("speed", "torque", "angle")]
    if estimator.get("model") not in ("chain", "reduced") or not (number(step) and step > 0) or \
            not all(number(v) and v >= 0 for v in levels):
        return None
    return Through(model=str(estimator["model"]), smoother=bool(estimator.get("smoother", True)),
                   noise=Noise(*(float(v) for v in levels)), step=float(step),  # type: ignore[arg-type]
                   angle="surface_angle" in measured, settings=settings)


def _duration(string: DrillString) -> float:
    return max(MIN_DURATION_S, PERIODS * natural_period(string))


def run_samples(string: DrillString, how: Through) -> float:
    """The samples a calibration run of ``string`` at the log's step holds [-] (at most
    :data:`MAX_RUN_SAMPLES` for a run to be made)."""
    return _duration(string) / how.step


#: A :func:`through_run` task: simulated string, estimator's string, surface speed [rad/s],
#: initial state, :class:`Through`, window length [s] or None.
ThroughTask = tuple[DrillString, DrillString, float, tuple[float, ...], Through, float | None]


def through_run(task: ThroughTask) -> dict[str, Any]:
    """Simulate a stand at its logged point, estimate it as the log was, and take the
    estimate's levels and windowed class (a pool task; module level so that it pickles).

    ``task``: the simulated string (law and WOB), the estimator's string, the surface
    speed [rad/s], the initial state, the :class:`Through` and the stand's window length [s]
    (the static level's blocks and the classified windows; None: neither). Returns
    ``dynamic_torque``, ``static_torque`` [N·m] (None without fast sliding),
    ``static_ratio`` [-], ``ssi_estimated`` and ``severity_estimated`` (the median over the
    windows, None without windows) and ``ssi``, the simulated bit's over the same samples
    as one window.
    """
    from ..estimation.estimator import estimate
    from ..sim.controllers import tuned
    from ..sim.simulate import simulate

    string, plant, speed, state0, how, window = task
    duration = _duration(string)
    scenario = Scenario(name="calibration", duration=duration, output_rate=1.0 / how.step,
                        controller=tuned("pi", string, speed), string=string, noise=how.noise, seed=SEED,
                        state0=state0)
    log = simulate(scenario).log()
    if not how.angle:
        log = replace(log, channels={k: v for k, v in log.channels.items() if k != "surface_angle"})
    est = estimate(log, plant, how.model, smoother=how.smoother, noise=how.noise)
    t = np.asarray(log.time)
    keep = t >= SKIP_SHARE * duration
    if np.count_nonzero(keep) < 2:
        raise ValueError(f"a calibration run of {duration:.3g} s at a {how.step:.3g} s step holds too few samples")
    bit, surface = np.asarray(est["bit_speed"])[keep], np.asarray(est["surface_speed"])[keep]
    levels = torque_levels(bit, np.asarray(est["friction_torque"])[keep], float(np.nanmean(surface)), t[keep], window)
    out: dict[str, Any] = {"dynamic_torque": None, "static_torque": None, "static_ratio": None,
                           "ssi_estimated": None, "severity_estimated": None,
                           "ssi": classify_bit_speed(t[keep], np.asarray(log["truth_bit_speed"])[keep])["ssi"]}
    if levels is not None:
        out.update(dynamic_torque=levels[0], static_torque=levels[1], static_ratio=levels[1] / levels[0])
    if window is not None and window >= MIN_WINDOW_SAMPLES * how.step:
        clipped, _ = clip_estimate(bit, surface, how.settings)
        tk = t[keep]
        starts = np.arange(tk[0], tk[-1] - window + 1e-9, window)
        bounds = np.searchsorted(tk, np.stack([starts, starts + window]))
        ssi = [classify_bit_speed(tk[i:j], clipped[i:j], settings=how.settings)["ssi"]
               for i, j in bounds.T if j - i > 1]
        if ssi:
            median = float(np.median(ssi))
            out.update(ssi_estimated=median, severity_estimated=severity_of(median, how.settings.thresholds))
    return out


def calibrate(first: float, runs: Sequence[tuple[float, dict[str, Any] | None]], ratio: float, dynamic: float,
              base_alpha1: float) -> tuple[float, float, bool]:
    """The calibrated ``α1`` and the WOB scale's correction factor from the runs (module notes).

    Parameters
    ----------
    first : float
        The first guess of ``α1`` [-].
    runs : sequence of (float, dict or None)
        Each run's ``α1`` and :func:`through_run` result (None: it failed, or does not
        stick-slip as the stand does).
    ratio, dynamic : float
        The log's static ratio [-] and dynamic level [N·m].
    base_alpha1 : float
        The law's ``α1``, for :data:`~drillscope.sim.frictionfit.ALPHA1_RANGE`.

    Returns
    -------
    (float, float, bool)
        ``α1``, the factor on the WOB scale (the log's dynamic level over the runs' at that
        ``α1``, a straight line in it too), and whether the calibration held (False: fewer
        than two runs with levels, or a line that does not rise with ``α1``; then the first
        guess and 1).
    """
    points = [(a, r["static_ratio"], r["dynamic_torque"]) for a, r in runs
              if r is not None and r["static_ratio"] is not None]
    if len(points) < 2:
        return first, 1.0, False
    a, r, d = (np.array(v, dtype=float) for v in zip(*points))
    if not np.ptp(a) > 0:
        return first, 1.0, False
    slope, intercept = np.polyfit(a, r, 1)
    if not (math.isfinite(slope) and slope > 0):
        return first, 1.0, False
    lo, hi = ALPHA1_RANGE
    # not below the least α1 of the runs: they are those that stick-slip, and the log does
    alpha = max(min((ratio - intercept) / slope, hi * base_alpha1), lo * base_alpha1, float(a.min()))
    level = float(np.clip(np.polyval(np.polyfit(a, d, 1), alpha), d.min(), d.max()))  # within the runs'
    return float(alpha), (dynamic / level if level > 0 else 1.0), True
