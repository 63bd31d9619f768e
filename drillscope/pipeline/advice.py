"""What would have avoided it: per-stand advice from the string and the simulator (issue 29).

For each stand (``summary.json`` ``stands[]``) whose ``--states`` windows stick-slip
``moderate`` or worse (the median SSI of its classified windows whose middle lies in it),
the simulator predicts the severity at the stand's logged operating point and around it,
and the smallest change that brings the prediction to ``mild`` or ``none`` is advised.

**The stand's string.** A geometry's chain at the stand's middle bit depth
(``reduce(geometry, depth).plant``, :data:`STRING_SOURCES` ``geometry``), or the string
identified from the log where ``identify`` determined its period (``identify``). Without
either there is no advice, and ``reason`` says so.

**The stand's bit.** The friction law's levels fitted from the stand's estimated bit-rock
torque and bit speed over its ``--states`` samples (drillscope.sim.frictionfit): the
*dynamic level* (the median torque where the bit turns faster than the mean surface speed)
sets the simulated weight on bit as a factor ``wob_scale`` on the logged one, and the
*static level* (the 99.5th percentile, window by window, the torque held before the bit
breaks free) the Stribeck factor ``α1`` of ``f₊``; every other constant is the paper's.
That first guess is then calibrated through the estimator (drillscope.pipeline.bitcal: the
stand simulated at its logged point for five ``α1``, each simulated log estimated as the log
was, the ``α1`` whose estimate shows the log's static level), in a first round of runs; a
stand whose prediction at the logged point then disagrees with the log is calibrated again
with a slower decay of the law (:data:`DECAYS`).

**The prediction at the logged point** is the run at the calibrated bit, estimated and
classified in the stand's windows as the log was (bitcal.through_run), so that like is
compared with like; the grid and the damping controllers run with the design bit, ``α1``
:data:`BIT_MARGIN` above the calibrated one.

**The grid.** Each run starts the string at rest, its collar centred
(:data:`CENTRED_REST`), with the logged controller, the
stiff speed PI (``tuned("pi", string, setpoint)``), or with each damping controller
(:data:`drillscope.sim.controllers.DAMPING`); runs last :data:`DURATION_PERIODS` first natural
periods (at least :data:`MIN_DURATION_S`) at :data:`OUTPUT_RATE` Hz and relative tolerance
:data:`RTOL`, and each is classified as a sweep classifies a point
(drillscope.pipeline.sweeprun: the simulated bit speed after :data:`SKIP_SHARE` of the run, as
one detector window with the log's thresholds). The PI runs cover the grid of surface speeds
:data:`RPM_FACTORS` × WOB :data:`WOB_FACTORS` times the logged ones (the logged point is the
grid's cell of factors 1, 1); the damping controllers run at the logged point. The grid is
searched in two rounds, speed first along a line: the speeds at the logged WOB and the
damping controllers first, then, for the stands no speed advised, the speeds at the other
WOBs (the cells not simulated are ``null`` in the map: on the ``well`` preset this halves the
runs). Every run of every stand in a round (the calibration, the speed line, the other
WOBs) is one task on the project's pool or a Dask
cluster (drillscope.pipeline.pool.run, as ``run_sweep``).

**The advice** is the smallest change whose prediction is ``mild`` or ``none`` (its SSI at most
:data:`MARGIN` of the ``moderate`` threshold), one whose next slower grid speed is calm too
preferred (:func:`_past_onset`): speed first
(at the logged WOB, the speed nearest the logged one), then WOB (the WOB nearest the
logged one, then the nearest speed), then a controller (the damping controller with the
lowest predicted SSI at the logged point).

**Without a logged WOB** (no WOB channel, nor one seen from the hook load) the simulated
weight is the one the bit's torque shows, ``T_dyn/(1.004·R)`` (``wob_source`` ``torque``
instead of ``logged``; on the test wells' first stands within 0.1 % of the truth's), and
only the speed and the controllers are advised: a change of a weight that was not logged
cannot be given in newtons.

**Honesty.** No advice numbers where the string is not known, where the stand has too few
fast-sliding samples to fit its bit, or where the predicted class at
the logged point does not agree with the observed one (the same class, or the neighbouring
class where the observed SSI lies within :data:`AGREE_SHARE` or :data:`AGREE_SE` standard
errors of its median of the threshold between them: there the observed class is uncertain,
the window SSI being within the validation's 15 % of the truth where the bit sticks,
docs/model.md 13, and a stand holding a few windows);
``reason`` gives the sentence why.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from ..detect.rigstate import STATES
from ..detect.stands import table_csv
from ..detect.windows import SEVERITIES, DetectorSettings, severity_of
from ..sim.frictionfit import fit_friction
from ..sim.integrate import initial_state
from ..sim.scenario import Scenario
from ..sim.sweep import SweepSpec
from ..string.geometry import Geometry, reduce
from ..string.modes import natural_period
from ..string.params import DrillString
from .bitcal import FACTORS, MAX_RUN_SAMPLES, Through, calibrate, run_samples, through_run, through_settings
from .pool import default_jobs, run
from .sweeprun import _run_point

if TYPE_CHECKING:
    from ..sim.controllers import Controller
    from .analysis import Analysis

__all__ = ["AdvicePlan", "StandString", "advise", "advice_csv", "ADVICE_FIELDS", "STRING_SOURCES", "RPM_FACTORS",
           "WOB_FACTORS", "DURATION_PERIODS", "MIN_DURATION_S", "OUTPUT_RATE", "RTOL", "SKIP_SHARE", "AGREE_SHARE",
           "ADVISED", "ADVISE_FROM", "agrees", "determined", "median_se", "AGREE_SE",
           "detector_settings", "analysis_string", "analysis_columns",
           "UNKNOWN_STRING", "MARGIN", "BIT_MARGIN", "DECAYS"]

#: Where a stand's string comes from.
STRING_SOURCES = ("geometry", "identify")
#: The surface speeds of the grid, factors on the logged one [-]: none below it, since a slower
#: top drive deepens the stick-slip of a velocity-weakening bit (on the ``well`` preset's
#: stands, 0.75 times the speed was worse than the logged one at every WOB of the grid).
RPM_FACTORS = (1.0, 1.25, 1.5, 2.0)
#: The weights on bit of the grid, factors on the logged one [-].
WOB_FACTORS = (0.5, 0.75, 1.0)
#: Simulated time of a run, in first natural periods of the stand's string [-]: a stick-slip
#: that dies out from rest takes up to 20 (on the deeper test well at twice the speed, SSI
#: 0.21 over periods 5 to 10 and 0.02 over 10 to 20), and one that grows from a calm start
#: as long, so a run of 10 could advise either way by its transient.
DURATION_PERIODS = 20.0
#: The shortest run [s].
MIN_DURATION_S = 60.0
#: Output rate of a run [Hz].
OUTPUT_RATE = 20.0
#: Relative tolerance of a run's integration [-].
RTOL = 1e-5
#: Share of a run left out of its classification (the wind-up from rest) [-].
SKIP_SHARE = 0.5
#: A predicted class agrees with the observed one when equal, or neighbouring where the
#: observed SSI lies within this share of the threshold between them [-] (there the observed
#: class itself is uncertain: the window SSI is within 15 % of the truth where the bit sticks,
#: docs/model.md 13).
AGREE_SHARE = 0.1
#: ... or within this many standard errors of the observed median SSI [-] (a stand of a few
#: windows: on the test wells 4 to 9 windows per stand, their SSI scattered by 0.03 to 0.15).
AGREE_SE = 2.0
#: The classes advice aims for.
ADVISED = ("none", "mild")
#: An advised point's predicted SSI is at most this share of the ``moderate`` threshold [-]:
#: at the ``well`` preset's logged points the prediction fell 10 to 28 % below the observed SSI
#: (1.12 to 1.36 against 1.49 to 1.55), so a point predicted just under the threshold may not be.
MARGIN = 0.8
#: The grid and the damping controllers run with the bit's ``α1`` this share above the
#: calibrated one [-]: the stick-slip's boundary is a cliff in it (on the deeper test well at
#: twice the speed and 0.75 of the WOB, SSI 0.04 at ``α1`` 6.88 and 1.05 at 7.0), and the
#: calibration's error on the test wells was -3.1 to +0.1 %, so advice is designed against a
#: bit somewhat sharper than the one fitted.
BIT_MARGIN = 0.05
#: The decays of the bit's law tried, factors on the string's ``α2`` [-], in order: a stand the
#: paper's decay does not reproduce (its prediction at the logged point disagreeing with the
#: log) is calibrated again with a slower one (``α1`` by the square root, the Stribeck peak
#: kept). On the independent distributed-string well, whose bit is exponential with a 60 %
#: static excess, the paper's decay had no ``α1`` between no stick-slip and a violent one
#: (static ratio 1.06 up to ``α1`` 10, 2.81 at 14, the log's 1.51), a third of it 1.61 at 5.
DECAYS = (1.0, 0.5, 1.0 / 3.0)
#: The observed class from which a stand is advised.
ADVISE_FROM = "moderate"


@dataclass(frozen=True)
class AdvicePlan:
    """How the stands are simulated (module notes for the defaults)."""

    rpm_factors: tuple[float, ...] = RPM_FACTORS
    wob_factors: tuple[float, ...] = WOB_FACTORS
    duration_periods: float = DURATION_PERIODS
    min_duration_s: float = MIN_DURATION_S
    output_rate: float = OUTPUT_RATE
    rtol: float = RTOL
    skip_share: float = SKIP_SHARE
    controllers: tuple[str, ...] | None = None  # None: drillscope.sim.controllers.DAMPING

    def duration(self, string: DrillString) -> float:
        """Simulated time of a run on ``string`` [s]."""
        return max(self.min_duration_s, self.duration_periods * natural_period(string))

    def damping(self) -> tuple[str, ...]:
        """The damping controllers run at the logged point."""
        if self.controllers is not None:
            return self.controllers
        from ..sim.controllers import DAMPING

        return tuple(DAMPING)


@dataclass(frozen=True)
class StandString:
    """The string advice simulates: a geometry (rebuilt at each stand's depth) or one lumped
    string, with where it came from (:data:`STRING_SOURCES`); ``string`` None with
    ``reason`` the sentence why it is not known."""

    string: Geometry | DrillString | None
    source: str | None
    reason: str | None = None

    def at(self, depth: float) -> DrillString:
        """The simulator's plant at bit depth ``depth`` [m]."""
        assert self.string is not None
        if isinstance(self.string, Geometry):
            return reduce(self.string, depth).plant
        return self.string


def _tuned(kind: str, string: DrillString, setpoint: float) -> "Controller":
    from ..sim.controllers import tuned

    return tuned(kind, string, setpoint)


# --------------------------------------------------------------------------------------------
# one stand


#: The windows in order of their middles, and those middles [s] (:func:`_by_middle`).
Windows = tuple[Sequence[Mapping[str, Any]], np.ndarray]


def _by_middle(windows: Sequence[Mapping[str, Any]]) -> Windows:
    """The windows sorted by their middles once, so that each stand finds its own by bisection
    (linear in the log's windows, not their product with the stands)."""
    middles = np.array([0.5 * (w["t_start"] + w["t_end"]) for w in windows], dtype=float)
    order = np.argsort(middles, kind="stable")
    return [windows[i] for i in order], middles[order]


def _observed(stand: Mapping[str, Any], windows: Windows, states: Sequence[str],
              thresholds: tuple[float, float, float, float]
              ) -> tuple[str | None, float | None, float | None, float | None]:
    """The class and median SSI of the stand's classified ``states`` windows in the verdict
    (middle in its span, no ``reason``: a window whose class the log withholds, its string at
    the wrong depth or its model not fitting, shows nothing), the median's standard error [-]
    and the windows' median length [s]."""
    ordered, middles = windows
    lo, hi = np.searchsorted(middles, [stand["t_start"], stand["t_end"]], side="left")
    used = [w for w in ordered[lo:hi]
            if w.get("rig_state") in states and w.get("severity") in SEVERITIES and w.get("ssi") is not None
            and w.get("reason") is None]
    if not used:
        return None, None, None, None
    ssi = np.array([w["ssi"] for w in used], dtype=float)
    median = float(np.median(ssi))
    return (severity_of(median, thresholds), median, median_se(ssi),
            float(np.median([w["t_end"] - w["t_start"] for w in used])))


def median_se(values: np.ndarray) -> float:
    """The standard error of a sample's median, ``√(π/2)·s/√n`` [its unit] (``s`` the
    sample standard deviation; infinite for fewer than two values)."""
    n = values.size
    return float(math.sqrt(math.pi / 2) * np.std(values, ddof=1) / math.sqrt(n)) if n > 1 else math.inf


def agrees(predicted: str, observed: str, ssi_observed: float, thresholds: Sequence[float], se: float = 0.0) -> bool:
    """Whether a predicted class agrees with the observed one (module notes, :data:`AGREE_SHARE`):
    equal, or neighbouring with the observed SSI within :data:`AGREE_SHARE` of the threshold
    between them or within :data:`AGREE_SE` standard errors ``se`` of its median
    (``thresholds``: the lower bounds of ``mild`` to ``critical``)."""
    p, o = SEVERITIES.index(predicted), SEVERITIES.index(observed)
    if p == o:
        return True
    if abs(p - o) != 1:
        return False
    bound = thresholds[max(p, o) - 1]
    spread = AGREE_SE * se if math.isfinite(se) else 0.0  # one window: no spread known, none granted
    return abs(ssi_observed - bound) <= max(AGREE_SHARE * bound, spread)


def determined(ssi_observed: float, se: float, thresholds: Sequence[float]) -> bool:
    """Whether an observed class is determined: its median SSI more than :data:`AGREE_SE`
    standard errors from every threshold."""
    return all(abs(ssi_observed - b) > AGREE_SE * se for b in thresholds)


def _samples(columns: Mapping[str, np.ndarray], t0: float, t1: float, states: Sequence[str]) -> np.ndarray:
    """The indices of the estimates' samples in ``[t0, t1)`` whose rig state is one of ``states``."""
    t = columns["time_s"]
    lo, hi = np.searchsorted(t, [t0, t1])
    return lo + np.flatnonzero(np.isin(columns["rig_state"][lo:hi], list(states)))


#: Where every run starts: at rest with the collar centred. The paper's rest puts the collar
#: 0.03 m off centre, for its 0.1 m clearance; a geometry's string has about 22 mm and no
#: unbalance, so that start sets the collar whirling on the wall, whose friction damps the
#: stick-slip the stand showed (its peak bit speed 27 to 29.5 rad/s against the wells'
#: 31.4 to 32.6; docs/model.md 20), where a drilled stand restarts centred and stays so.
CENTRED_REST = tuple(float(v) for v in initial_state(collar=(0.0, 0.0, 0.0, 0.0)))


@dataclass
class _Stand:
    """One stand being advised: its logged point, its string and its runs so far."""

    row: dict[str, Any]
    advice: dict[str, Any]
    observed_ssi: float
    observed_se: float = math.inf  # the median's standard error [-]
    window: float | None = None  # the stand's median window length [s]
    string: DrillString | None = None
    plant: DrillString | None = None  # the estimator's string at the stand
    design: DrillString | None = None  # the string with the design bit, for the grid
    first: DrillString | None = None  # the string with the first guess of the bit (frictionfit)
    decay: int = 0  # the index in DECAYS of the law's decay being calibrated
    levels: tuple[float, float] = (math.nan, math.nan)  # the log's static ratio [-] and dynamic level [N·m]
    calibration: dict[int, dict[str, Any] | None] = field(default_factory=dict)
    logged: dict[str, Any] | None = None  # the logged point seen through the estimator (bitcal.through_run)
    duration: float = 0.0
    speed: float = 0.0  # the logged surface speed [rad/s]
    rpm_axis: np.ndarray | None = None  # [rad/s]
    wob_axis: np.ndarray | None = None  # the simulated WOB [N]
    cells: dict[tuple[int, int], dict[str, Any] | None] = field(default_factory=dict)
    controllers: dict[str, dict[str, Any] | None] = field(default_factory=dict)
    done: bool = True

    def spec(self, kind: str, axes: dict[str, Any], plan: AdvicePlan) -> SweepSpec:
        """The runs of ``kind`` over ``axes`` (from rest, classified after :data:`SKIP_SHARE`),
        with the design bit (:data:`BIT_MARGIN`)."""
        assert self.design is not None
        name = f"stand {self.row['stand']}"
        base = Scenario(name=f"{name} {kind}", duration=self.duration, output_rate=plan.output_rate,
                        controller=_tuned(kind, self.design, self.speed),
                        string=self.design, rtol=plan.rtol, state0=CENTRED_REST)
        return SweepSpec(base=base, axes=axes, skip=plan.skip_share * self.duration, start="base",
                         name=f"advice {name}", source=name)


def _empty(rpm: float | None, wob: float | None, observed: str | None) -> dict[str, Any]:
    return {"rpm_logged": rpm, "wob_logged_n": wob, "ssi_predicted_logged": None, "class_predicted_logged": None,
            "class_observed": observed, "ssi_observed": None, "ssi_observed_se": None,
            "rpm_advised": None, "wob_advised_n": None, "ssi_predicted_advised": None,
            "class_predicted_advised": None, "controller": None, "ssi_predicted_controller": {}, "map": None,
            "friction": None, "string_source": None, "wob_source": None, "reason": None}


def _prepare(row: dict[str, Any], columns: Mapping[str, np.ndarray], windows: Windows,
             states: Sequence[str], settings: DetectorSettings, string: StandString,
             plan: AdvicePlan, how: Through | None) -> _Stand | None:
    """The stand's logged point, fitted bit and simulations; None for a stand that does not
    stick-slip ``moderate`` or worse."""
    observed, ssi_observed, se, window = _observed(row, windows, states, settings.thresholds)
    if observed is None or SEVERITIES.index(observed) < SEVERITIES.index(ADVISE_FROM):
        return None
    speed, wob = row.get("surface_speed_mean"), row.get("wob_mean")
    rpm = speed * 30 / math.pi if speed is not None and math.isfinite(speed) else None
    wob = wob if wob is not None and math.isfinite(wob) and wob > 0 else None
    advice = _empty(rpm, wob, observed)
    advice.update(ssi_observed=ssi_observed, ssi_observed_se=se if se is not None and math.isfinite(se) else None)
    stand = _Stand(row, advice, float(ssi_observed), float(se), window)  # type: ignore[arg-type]
    if string.string is None:
        advice["reason"] = string.reason
        return stand
    if how is None:
        advice["reason"] = ("The summary does not say how the log was estimated (its estimator's model, sample step "
                            "and noise levels), so the stand's bit cannot be calibrated through it.")
        return stand
    if rpm is None or not speed > 0:
        advice["reason"] = "The stand has no rotary drilling with a surface speed, so its operating point is unknown."
        return stand
    advice["wob_source"] = "logged" if wob is not None else "torque"
    depth = 0.5 * (row["depth_start_m"] + row["depth_end_m"]) if row.get("depth_start_m") is not None else None
    if isinstance(string.string, Geometry) and (depth is None or not math.isfinite(depth)):
        advice["reason"] = "The stand has no bit depth, so the geometry's string at it is unknown."
        return stand
    plant = string.at(depth if depth is not None else 0.0)
    idx = _samples(columns, row["t_start"], row["t_end"], states)
    # without a logged WOB the simulated one is the weight the bit's torque shows (a WOB scale on 1 N)
    fit = fit_friction(columns["bit_speed"][idx], columns["friction_torque"][idx], speed, wob or 1.0, plant.R,
                       plant.friction, columns["time_s"][idx], window)
    if fit is None:
        advice["reason"] = ("The stand's estimate has too few samples of the bit sliding faster than the top drive "
                            "to fit its friction, so the simulator has no bit to predict with.")
        return stand
    sim_string = replace(plant, friction=fit.friction, wob=fit.wob_scale * (wob or 1.0))
    assert how is not None
    samples = run_samples(sim_string, how)
    if not samples <= MAX_RUN_SAMPLES:
        advice["reason"] = (f"The log's sample step ({how.step:.3g} s) would give the stand's calibration runs "
                            f"{samples:.3g} samples each, more than {MAX_RUN_SAMPLES:,}; "
                            "resample the log to a coarser step to advise it.")
        return stand
    advice.update(friction=fit.as_dict(), string_source=string.source)
    stand.string, stand.first, stand.plant, stand.speed, stand.done = sim_string, sim_string, plant, speed, False
    stand.levels = (fit.static_torque / fit.dynamic_torque, fit.dynamic_torque)
    return stand


def _decayed(stand: _Stand) -> DrillString:
    """The first guess with the law's decay ``α2`` at :data:`DECAYS` ``[stand.decay]`` times
    the string's and ``α1`` by its square root (the Stribeck peak ``α1/(2√α2)`` kept)."""
    assert stand.first is not None
    law, k = stand.first.friction, DECAYS[stand.decay]
    return replace(stand.first, friction=replace(law, alpha1=law.alpha1 * math.sqrt(k), alpha2=law.alpha2 * k))


def _calibrated(stand: _Stand, plan: AdvicePlan) -> None:
    """After the calibration runs: the stand's law at the calibrated ``α1`` and WOB scale
    (drillscope.pipeline.bitcal.calibrate) for its decay, its duration and grid axes."""
    assert stand.first is not None and stand.plant is not None
    f = stand.advice["friction"]
    start = _decayed(stand)
    first = start.friction.alpha1
    runs = [(first * FACTORS[k], v) for k, v in sorted(stand.calibration.items())]
    # only the runs that stick-slip as the stand does lie on its line: below the cliff of the
    # stick-slip's onset the static ratio is the smooth sliding's (1.05), whatever α1
    sticking = [(a, v if v is not None and v["severity_estimated"] not in ADVISED else None) for a, v in runs]
    alpha, factor, held = calibrate(first, sticking, *stand.levels, stand.plant.friction.alpha1)
    stand.string = replace(start, friction=replace(start.friction, alpha1=alpha), wob=start.wob * factor)
    logged = stand.advice["wob_logged_n"]
    scale = stand.first.wob / logged if logged else None
    f.update(alpha1_first=stand.first.friction.alpha1, wob_scale_first=scale, alpha1=alpha,
             wob_scale=None if scale is None else scale * factor, wob_simulated_n=stand.string.wob,
             alpha2=start.friction.alpha2, calibrated=held,
             calibration=[*f.get("calibration", []), *({"alpha1": a, "alpha2": start.friction.alpha2,
                                                         "static_ratio": None if v is None else v["static_ratio"]}
                                                        for a, v in runs)])
    stand.design = replace(stand.string, friction=replace(stand.string.friction, alpha1=alpha * (1 + BIT_MARGIN)))
    f["alpha1_design"] = stand.design.friction.alpha1
    stand.duration = plan.duration(stand.string)
    stand.rpm_axis = stand.speed * np.array(plan.rpm_factors)
    stand.wob_axis = stand.string.wob * np.array(plan.wob_factors)


#: A pool job: ``("point", (spec, index, settings))`` for drillscope.pipeline.sweeprun's
#: ``_run_point``, or ``("through", task)`` for drillscope.pipeline.bitcal.through_run.
Job = tuple[str, Any]
#: Where a job's result goes: ``("cell", (i, j))``, ``("controller", kind)``,
#: ``("calibration", k)`` or ``("logged", None)``.
Slot = tuple[str, Any]
#: The attribute of a stand each kind of slot fills.
_SLOTS = {"cell": "cells", "controller": "controllers", "calibration": "calibration"}


def _job(job: Job) -> dict[str, Any]:
    """Run one pool job (module level so that it pickles)."""
    kind, task = job
    return through_run(task) if kind == "through" else _run_point(task)


def _through(stand: _Stand, string: DrillString, how: Through, window: float | None) -> Job:
    return "through", (string, stand.plant, stand.speed, CENTRED_REST, how, window)


def _calibration(stand: _Stand, plan: AdvicePlan, how: Through) -> list[tuple[Job, Slot]]:
    """The logged point at each calibration ``α1`` for the stand's decay (drillscope.pipeline.bitcal)."""
    start = _decayed(stand)
    law = start.friction
    return [(_through(stand, replace(start, friction=replace(law, alpha1=law.alpha1 * f)), how, stand.window),
             ("calibration", k)) for k, f in enumerate(FACTORS)]


def _logged(stand: _Stand, plan: AdvicePlan, how: Through) -> list[tuple[Job, Slot]]:
    """The logged point at the calibrated bit, through the estimator."""
    assert stand.string is not None
    return [(_through(stand, stand.string, how, stand.window), ("logged", None))]


def _speed_line(stand: _Stand, plan: AdvicePlan, how: Through) -> list[tuple[Job, Slot]]:
    """The speeds at the logged WOB with the PI, and each damping controller at the logged point."""
    j0 = plan.wob_factors.index(1.0)
    line = stand.spec("pi", {"setpoint": stand.rpm_axis, "wob": [stand.wob_axis[j0]]}, plan)  # type: ignore[index]
    out: list[tuple[Job, Slot]] = [(("point", (line, i, how.settings)), ("cell", (i, j0))) for i in range(line.size)]
    for kind in plan.damping():
        spec = stand.spec(kind, {"wob": [stand.wob_axis[j0]]}, plan)  # type: ignore[index]
        out.append((("point", (spec, 0, how.settings)), ("controller", kind)))
    return out


def _other_weights(stand: _Stand, plan: AdvicePlan, how: Through) -> list[tuple[Job, Slot]]:
    """For a stand no speed advised: the speeds at the other WOBs."""
    j0 = plan.wob_factors.index(1.0)
    others = [j for j in range(len(plan.wob_factors)) if j != j0]
    grid = stand.spec("pi", {"setpoint": stand.rpm_axis, "wob": stand.wob_axis[others]}, plan)  # type: ignore[index]
    n = len(others)
    return [(("point", (grid, k, how.settings)), ("cell", (k // n, others[k % n]))) for k in range(grid.size)]


def _fine(result: dict[str, Any] | None, limit: float) -> bool:
    """A run predicted ``mild`` or ``none`` with its SSI at most ``limit``."""
    ssi = _ssi(result)
    return result is not None and result["severity"] in ADVISED and ssi is not None and ssi <= limit


def _agreement(stand: _Stand, thresholds: Sequence[float]) -> bool:
    """The prediction at the logged point, seen through the estimator as the log was
    (drillscope.pipeline.bitcal), against the observed class (honesty); where it does not
    agree, ``reason`` says why and the stand is ``done``."""
    a = stand.advice
    logged = stand.logged
    predicted = None if logged is None else logged["severity_estimated"]
    if logged is None or predicted is None:
        a.update(ssi_predicted_logged=None, class_predicted_logged=None,
                 reason="The simulation of the logged point failed or gave no window to classify, so there is "
                        "nothing to compare the log with.")
        stand.done = True
        return False
    a["ssi_predicted_logged"], a["class_predicted_logged"] = logged["ssi_estimated"], predicted
    if not agrees(predicted, a["class_observed"], stand.observed_ssi, thresholds, stand.observed_se):
        a["reason"] = (f"The simulator predicts {predicted} (SSI {logged['ssi_estimated']:.2f}, as the log's "
                       f"estimate would show it) at the logged point where the log shows {a['class_observed']} "
                       f"(SSI {stand.observed_ssi:.2f}) with every decay of the bit's law tried, so its string and "
                       "bit do not reproduce this stand and it gives no advice.")
        stand.done = True
        return False
    a["reason"], stand.done = None, False
    return True


def _past_onset(stand: _Stand, i: int, j: int, limit: float) -> bool:
    """Whether the next slower speed of the grid at the same WOB is predicted calm too: the
    advised point then lies a grid step past the onset of the stick-slip the model predicts,
    which is where a bit unlike the model's moves it most (on the independent distributed-
    string well the first calm speed of the grid, 1.25 times the logged, left one stand of
    four at SSI 1.07 in that model; the next, 1.5 times, none)."""
    return i > 0 and _fine(stand.cells.get((i - 1, j)), limit)


def _judge(stand: _Stand, plan: AdvicePlan, thresholds: Sequence[float]) -> None:
    """After the speed line: a speed that brings the prediction to mild or none; ``done``
    unless the other WOBs are to be simulated."""
    a = stand.advice
    j0 = plan.wob_factors.index(1.0)
    stand.done = True
    a["ssi_predicted_controller"] = {k: _ssi(v) for k, v in stand.controllers.items()}
    limit = MARGIN * thresholds[SEVERITIES.index("moderate") - 1]
    speeds = sorted((not _past_onset(stand, i, j, limit), abs(plan.rpm_factors[i] - 1.0), -plan.rpm_factors[i], i)
                    for (i, j), v in stand.cells.items() if j == j0 and _fine(v, limit))
    if speeds:
        _advise_cell(stand, plan, speeds[0][3], j0)
        return
    stand.done = False


def _finish(stand: _Stand, plan: AdvicePlan, thresholds: Sequence[float]) -> None:
    """After the second round: the WOB nearest the logged one (then the speed nearest) that
    brings the prediction to mild or none, else the calmest damping controller, else why not."""
    a = stand.advice
    limit = MARGIN * thresholds[SEVERITIES.index("moderate") - 1]
    weights = sorted((not _past_onset(stand, i, j, limit), abs(plan.wob_factors[j] - 1.0),
                      abs(plan.rpm_factors[i] - 1.0), i, j)
                     for (i, j), v in stand.cells.items() if _fine(v, limit))
    if weights:
        _advise_cell(stand, plan, weights[0][3], weights[0][4])
        return
    calm = sorted((_ssi(v), k) for k, v in stand.controllers.items() if _fine(v, limit))
    if calm:
        kind = calm[0][1]
        a.update(rpm_advised=a["rpm_logged"], wob_advised_n=a["wob_logged_n"], controller=kind,
                 ssi_predicted_advised=_ssi(stand.controllers[kind]),
                 class_predicted_advised=_class(stand.controllers[kind]))
        return
    rpm = [a["rpm_logged"] * f for f in plan.rpm_factors]
    if a["wob_logged_n"] is None:
        weights_tried = ", no WOB change (none was logged to change)"
    else:
        wob = [a["wob_logged_n"] * f for f in plan.wob_factors]
        weights_tried = f", a WOB from {min(wob) / 1e3:.0f} to {max(wob) / 1e3:.0f} kN"
    a["reason"] = (f"Neither a surface speed from {min(rpm):.0f} to {max(rpm):.0f} rpm{weights_tried} nor a damping "
                   f"controller ({', '.join(stand.controllers)}) brings the predicted severity to mild or none.")


def _advise_cell(stand: _Stand, plan: AdvicePlan, i: int, j: int) -> None:
    a, v = stand.advice, stand.cells[i, j]
    wob = a["wob_logged_n"]
    a.update(rpm_advised=a["rpm_logged"] * plan.rpm_factors[i],
             wob_advised_n=None if wob is None else wob * plan.wob_factors[j],
             ssi_predicted_advised=_ssi(v), class_predicted_advised=_class(v))


def _map(stand: _Stand, plan: AdvicePlan) -> dict[str, Any]:
    """The ``map`` entry: every cell simulated (``null`` where it was not, or failed); its WOB
    axis the logged WOB's factors, or without one the weight the bit's torque shows
    (``wob_source`` ``torque``, only its logged row simulated)."""
    a = stand.advice
    nr, nw = len(plan.rpm_factors), len(plan.wob_factors)
    assert stand.string is not None
    at = a["wob_logged_n"] if a["wob_logged_n"] is not None else stand.string.wob
    return {"rpm": [a["rpm_logged"] * f for f in plan.rpm_factors],
            "wob_n": [at * f for f in plan.wob_factors], "wob_at_logged_n": at, "wob_source": a["wob_source"],
            "ssi": [[_ssi(stand.cells.get((i, j))) for i in range(nr)] for j in range(nw)],
            "class": [[_class(stand.cells.get((i, j))) for i in range(nr)] for j in range(nw)]}


def _round(stands: Sequence[_Stand], make: Callable[[_Stand, AdvicePlan, Through], list[tuple[Job, Slot]]],
           plan: AdvicePlan, how: Through, jobs: int | None, scheduler: str | None,
           on_done: Callable[[Any], None] | None) -> tuple[int, int]:
    """One round of runs of every stand on the pool; return the runs and the failed ones."""
    slots: list[tuple[_Stand, Slot]] = []
    tasks: list[Job] = []
    for stand in stands:
        for job, slot in make(stand, plan, how):
            tasks.append(job)
            slots.append((stand, slot))
    if not tasks:
        return 0, 0
    outcomes = run(_job, tasks, jobs=jobs, scheduler=scheduler, preload=("drillscope.pipeline.advice",),
                   on_done=on_done)
    for (stand, (where, key)), o in zip(slots, outcomes):
        value = o.value if o.ok else None
        if where == "logged":
            stand.logged = value
        else:
            getattr(stand, _SLOTS[where])[key] = value
    return len(tasks), sum(not o.ok for o in outcomes)


def _ssi(result: dict[str, Any] | None) -> float | None:
    if result is None or result.get("ssi") is None or not math.isfinite(result["ssi"]):
        return None
    return float(result["ssi"])


def _class(result: dict[str, Any] | None) -> str | None:
    return None if result is None else result.get("severity")


# --------------------------------------------------------------------------------------------
# every stand


def detector_settings(detector: Mapping[str, Any]) -> DetectorSettings:
    """The class thresholds and stick share of a summary's ``detector`` entry (its
    ``thresholds`` keyed by class, ``mild`` to ``critical``), for classifying the runs alike."""
    default = DetectorSettings()
    given = detector.get("thresholds")
    thresholds = tuple(float(given[k]) for k in SEVERITIES[1:]) if isinstance(given, Mapping) else default.thresholds
    share = detector.get("stick_share")
    return DetectorSettings(thresholds=thresholds,  # type: ignore[arg-type]
                            stick_share=float(share) if isinstance(share, (int, float)) else default.stick_share)


def advise(doc: dict[str, Any], columns: Mapping[str, np.ndarray], string: StandString, *,
           plan: AdvicePlan | None = None, jobs: int | None = None, scheduler: str | None = None,
           on_done: Callable[[Any], None] | None = None) -> dict[str, Any]:
    """Advice for every stick-slip stand of a summary.

    Parameters
    ----------
    doc : dict
        The ``drillscope.summary/2`` document with its ``windows`` (as
        :func:`drillscope.report.results.read_summary` gives it).
    columns : mapping of str to ndarray
        The estimates table's ``time_s`` [s], ``surface_speed``, ``bit_speed`` [rad/s],
        ``friction_torque`` [N·m] and ``rig_state`` (state names).
    string : StandString
        The string (module notes), or why it is not known.
    plan : AdvicePlan, optional
        Grid and runs (default: the module's).
    jobs, scheduler
        Local worker processes, or a Dask scheduler's address (drillscope.pipeline.pool.run).
    on_done : callable, optional
        Called with each run's outcome as it completes.

    Returns
    -------
    dict
        ``stands``: per stand its ``advice`` entry (None for a stand that does not stick-slip
        moderate or worse), in the order of ``doc["stands"]``; ``advice``: the summary block.
    """
    plan = plan or AdvicePlan()
    t_start = time.perf_counter()
    detector = doc.get("detector", {})
    settings = detector_settings(detector)
    states = tuple((doc.get("by_state") or {}).get("states") or ("drilling", "sliding"))
    how = through_settings(doc.get("estimator") or {}, settings)
    windows = _by_middle(doc.get("windows", []))
    prepared = [_prepare(dict(row), columns, windows, states, settings, string, plan, how)
                for row in doc.get("stands", [])]
    live = [stand for stand in prepared if stand is not None and not stand.done]
    counts = [0, 0]

    def rounds(stands: list[_Stand], make: Callable[[_Stand, AdvicePlan, Through], list[tuple[Job, Slot]]]) -> None:
        if stands:
            assert how is not None
            n, bad = _round(stands, make, plan, how, jobs, scheduler, on_done)
            counts[0], counts[1] = counts[0] + n, counts[1] + bad

    pending = list(live)
    for decay in range(len(DECAYS)):  # the law's decays in turn, for the stands not yet reproduced
        for stand in pending:
            stand.decay, stand.calibration = decay, {}
        rounds(pending, _calibration)
        for stand in pending:
            _calibrated(stand, plan)
        rounds(pending, _logged)
        # a slower decay for the stands whose prediction disagrees or whose run failed (not for
        # those whose run gave no window: their windows are too short or long for any law)
        pending = [stand for stand in pending if not _agreement(stand, settings.thresholds)
                   and decay + 1 < len(DECAYS)
                   and (stand.logged is None or stand.logged["severity_estimated"] is not None)]
        for stand in pending:
            stand.done = False
    agreed = [stand for stand in live if not stand.done]
    rounds(agreed, _speed_line)
    for stand in agreed:
        _judge(stand, plan, settings.thresholds)
    more = [stand for stand in agreed if not stand.done]
    rounds([stand for stand in more if stand.advice["wob_logged_n"] is not None], _other_weights)
    for stand in more:
        _finish(stand, plan, settings.thresholds)
    runs, failed = counts
    for stand in live:
        stand.advice["map"] = _map(stand, plan)
    entries = [None if stand is None else stand.advice for stand in prepared]
    n = jobs or default_jobs()
    block = {
        "stands_considered": sum(e is not None for e in entries),
        "stands_advised": sum(e is not None and e["reason"] is None for e in entries),
        "without_advice": [{"stand": row["stand"], "reason": e["reason"]}
                           for row, e in zip(doc.get("stands", []), entries) if e is not None and e["reason"]],
        "string_source": string.source, "string_reason": string.reason,
        "grid": {"rpm_factors": list(plan.rpm_factors), "wob_factors": list(plan.wob_factors),
                 "duration_periods": plan.duration_periods, "min_duration_s": plan.min_duration_s,
                 "output_rate_hz": plan.output_rate, "rtol": plan.rtol, "skip_share": plan.skip_share,
                 "start": "rest, collar centred"},
        "controllers": ["pi", *plan.damping()],
        "runs": runs, "failed_runs": failed,
        "seconds": time.perf_counter() - t_start,
        "workers": scheduler or ("serial" if n == 1 or runs <= 1 else f"{n} local processes"),
    }
    return {"stands": entries, "advice": block}


#: The columns of ``advice.csv`` (one row per stand advised or considered).
ADVICE_FIELDS = ("stand", "depth_start_m", "depth_end_m", "rpm_logged", "wob_logged_n", "ssi_predicted_logged",
                 "class_predicted_logged", "class_observed", "ssi_observed", "ssi_observed_se", "rpm_advised",
                 "wob_advised_n", "ssi_predicted_advised", "class_predicted_advised", "controller", "string_source",
                 "wob_source", "reason")


def advice_csv(stands: Sequence[Mapping[str, Any]]) -> str:
    """``advice.csv``: one row per stand with an ``advice`` entry, the columns
    :data:`ADVICE_FIELDS` plus ``ssi_predicted_<controller>`` (a header even without rows)."""
    kinds = sorted({k for s in stands if s.get("advice") for k in s["advice"]["ssi_predicted_controller"]})
    rows = [{"stand": s["stand"], "depth_start_m": s.get("depth_start_m"), "depth_end_m": s.get("depth_end_m"),
             **{k: v for k, v in s["advice"].items() if k in ADVICE_FIELDS},
             **{f"ssi_predicted_{k}": v for k, v in s["advice"]["ssi_predicted_controller"].items()}}
            for s in stands if s.get("advice")]
    return table_csv(rows, [*ADVICE_FIELDS, *(f"ssi_predicted_{k}" for k in kinds)])


#: Why a lumped string that was not identified gives no advice.
UNKNOWN_STRING = ("The string is a lumped one that the log did not identify with its period determined, so the "
                  "string at this stand's depth is not known; analyze with --string GEOMETRY, or --identify.")


def analysis_string(analysis: "Analysis") -> StandString:
    """The string of an analysis for advice: the identified one where identification
    determined its period, else a geometry, else none (with the reason)."""
    ident = analysis.identification
    if ident is not None and ident.identifiable and ident.determination.get("period", {}).get("determined") is True:
        return StandString(ident.string, "identify")
    string = analysis.settings.string if analysis.settings is not None else None
    if isinstance(string, Geometry):
        return StandString(string, "geometry")
    return StandString(None, None, UNKNOWN_STRING)


def analysis_columns(analysis: "Analysis") -> dict[str, np.ndarray]:
    """The estimates' columns advice reads, with each sample's rig-state name."""
    columns = dict(analysis.estimates.columns)
    rig = analysis.rig
    names = np.array(STATES, dtype=object)
    columns["rig_state"] = names[rig.codes] if rig is not None and rig.available else \
        np.full(len(analysis.log), "unknown", dtype=object)
    return columns
