"""Validation of the analysis against simulator ground truth.

For a scenario: simulate it, keep only what a rig logs (surface speed and torque, at the
scenario's rate), drop the first ``skip_s`` seconds (the string winding up from rest),
analyze, and compare with the true bit speed over the same windows:

* bit-speed RMS error of the causal filter and of the smoother [rad/s], over the samples
  the detector uses (it leaves out the estimator's start-up, drillscope.detect);
* the largest SSI error of a classified window: relative where the bit sticks and slips
  (true SSI of 0.5 and more), absolute below (a swing of a few hundredths has no meaningful
  relative error);
* the period error, median estimated period against the median true one, where the truth
  oscillates;
* class agreement over the windows whose true SSI is more than ``margin`` (10 %) away
  from every threshold (the others are a coin toss for any estimator).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .analysis import analyze
from .detect import SEVERITIES, UNSETTLED_STD, dominant_period, severity_of
from .log import Channel, Log
from .params import DrillString
from .scenario import Scenario
from .simulate import simulate

__all__ = ["Tolerances", "validate_scenario"]


@dataclass(frozen=True)
class Tolerances:
    """Pass limits of :func:`validate_scenario`.

    Attributes
    ----------
    smoother_rms : float
        Bit-speed RMS error of the smoother as a share of the true bit-speed range, not
        below 1.5 rad/s; 0.055 and 1.5 rad/s are the estimation issue's bound for the ``pi``
        case (1.5 rad/s on a 0-27 rad/s swing). Logs sampled below 10 Hz get twice that:
        the estimation issue only asks for their errors to be reported (1 Hz sees a 16 s
        cycle 16 times), and twice still fails a broken estimator.
    ssi : float
        Largest relative SSI error of a window whose true SSI is 0.5 or more; 0.15 as the
        estimation issue's.
    ssi_abs : float
        Largest absolute SSI error of the other windows: half the ``mild`` threshold, so
        that estimation noise alone cannot move a quiet window into the next class.
    period : float
        Relative period error; 3 % as the detection issue's.
    agreement : float
        Share of eligible windows whose class must agree (all of them).
    margin : float
        Windows whose true SSI is within this relative distance of a threshold are not
        eligible for the class agreement.
    stage_rms_share : float
        With a depth schedule: bit-speed RMS error of each stand as a share of its mean
        bit speed (the depth-tracking issue's 10 %).
    stage_period : float
        With a depth schedule: relative period error in each part of each stand (5 %).
    """

    smoother_rms: float = 0.055
    ssi: float = 0.15
    ssi_abs: float = 0.1
    period: float = 0.03
    agreement: float = 1.0
    margin: float = 0.10
    stage_rms_share: float = 0.10
    stage_period: float = 0.05


def _surface_log(sim_log: Log, t0: float) -> Log:
    keep = sim_log.time >= t0
    channels = {r: Channel(sim_log[r][keep], sim_log.channels[r].unit, "simulated sensor", sim_log.channels[r].unit)
                for r in ("surface_speed", "surface_torque", "bit_depth", "hole_depth") if r in sim_log}
    return Log(time=sim_log.time[keep] - sim_log.time[keep][0], channels=channels, source=sim_log.source,
               reader="simulator", history=list(sim_log.history))


def validate_scenario(scenario: Scenario, *, skip_s: float = 30.0, tolerances: Tolerances | None = None,
                      sim_log: Log | None = None, string: DrillString | None = None) -> dict[str, Any]:
    """Simulate, analyze and compare; the figures, their limits and whether each passed.

    ``sim_log`` is the scenario's simulated log when it is at hand (else it is simulated);
    ``string`` analyses it with another string than the scenario's (to show what a wrong
    string costs)."""
    tol = tolerances or Tolerances()
    sim_log = sim_log if sim_log is not None else simulate(scenario).log()
    log = _surface_log(sim_log, skip_s)
    true = sim_log["truth_bit_speed"][sim_log.time >= skip_s]
    result = analyze(log, string or scenario.geometry or scenario.string, string_source=f"scenario {scenario.name}")
    est, det = result.estimates, result.detection
    t = log.time
    settled = est["bit_speed_std"] <= UNSETTLED_STD * est.settings.steady_bit_speed_std
    rms = {k: float(np.sqrt(np.mean((est[k][settled] - true[settled]) ** 2))) for k in ("bit_speed_filtered", "bit_speed")}
    rms_limit = max(1.5, tol.smoother_rms * float(true[settled].max() - true[settled].min()))
    if scenario.output_rate < 10.0:
        rms_limit *= 2.0
    rel_errors, abs_errors, eligible, agree, true_periods, est_periods = [], [], 0, 0, [], []
    thresholds = np.asarray(det.settings.thresholds)
    for w in det.windows:
        if w["severity"] not in SEVERITIES:
            continue
        m = settled & (t >= w["t_start"]) & ((t < w["t_end"]) if w is not det.windows[-1] else True)
        seg = true[m]
        true_ssi = float((seg.max() - seg.min()) / (2 * seg.mean()))
        if true_ssi >= 0.5:
            rel_errors.append(abs(w["ssi"] / true_ssi - 1))
        else:
            abs_errors.append(abs(w["ssi"] - true_ssi))
        if np.all(np.abs(true_ssi / thresholds - 1) > tol.margin):
            eligible += 1
            agree += severity_of(true_ssi, det.settings.thresholds) == w["severity"]
        if severity_of(true_ssi, det.settings.thresholds) != "none":
            true_periods.append(dominant_period(t[m], seg))
            est_periods.append(w["period_s"])
    tp = [p for p in true_periods if p is not None]
    ep = [p for p in est_periods if p is not None]
    period_true = float(np.median(tp)) if tp else None
    period_est = float(np.median(ep)) if ep else None
    # no estimated period where the truth has one is a miss; JSON has no infinity, so 1 (100 %)
    period_err = abs(period_est / period_true - 1) if period_true and period_est else (None if not period_true else 1.0)
    figures = {
        "filter_rms": rms["bit_speed_filtered"],
        "smoother_rms": rms["bit_speed"],
        "smoother_rms_limit": rms_limit,
        "ssi_error": max(rel_errors) if rel_errors else None,
        "ssi_abs_error": max(abs_errors) if abs_errors else None,
        "period_s": period_est,
        "true_period_s": period_true,
        "period_error": period_err,
        "windows": len(det.windows),
        "eligible_windows": eligible,
        "class_agreement": agree / eligible if eligible else None,
        "overall_severity": det.overall["severity"],
    }
    passed = {
        "smoother_rms": figures["smoother_rms"] <= rms_limit,
        "ssi_error": figures["ssi_error"] is None or figures["ssi_error"] <= tol.ssi,
        "ssi_abs_error": figures["ssi_abs_error"] is None or figures["ssi_abs_error"] <= tol.ssi_abs,
        "period_error": period_err is None or period_err <= tol.period,
        "class_agreement": figures["class_agreement"] is None or figures["class_agreement"] >= tol.agreement,
    }
    if scenario.schedule is not None:
        classified = np.zeros(t.size, bool)
        for w in det.windows:
            if w["severity"] in SEVERITIES:
                classified[np.searchsorted(t, w["t_start"]):np.searchsorted(t, w["t_end"])] = True
        figures["stages"] = stage_figures(scenario, t + skip_s, true, est["bit_speed"], settled & classified)
        figures["stage_rms_share"] = max(st["rms_share"] for st in figures["stages"])
        figures["stage_period_error"] = max(st["period_error"] for st in figures["stages"])
        passed["stage_rms_share"] = figures["stage_rms_share"] <= tol.stage_rms_share
        passed["stage_period_error"] = figures["stage_period_error"] <= tol.stage_period
    return {"scenario": scenario.name, "rate_hz": scenario.output_rate, **figures, "passed": passed,
            "ok": all(passed.values()), "tolerances": asdict(tol)}


def stage_figures(scenario: Scenario, t: np.ndarray, true: np.ndarray, estimate: np.ndarray,
                  settled: np.ndarray) -> list[dict[str, Any]]:
    """Per stand of a depth schedule (its drilling time, over the ``settled`` samples: those
    of the classified windows, so not the connections' stopped windows): the mean depth
    [m], the mean true bit speed [rad/s], the smoother's bit-speed RMS error [rad/s] and its
    share of the mean, and the estimated and true stick-slip periods [s] of the stand (each
    stand cut in :data:`STAGE_PARTS` parts, whose periods are compared one by one; the
    largest error is reported)."""
    assert scenario.schedule is not None
    out = []
    hole, _ = scenario.schedule.depths(t)
    for a, b, drilling in scenario.schedule.phases():
        m = settled & (t >= a) & (t < b)
        if not drilling or m.sum() < 10:
            continue
        errors, periods = [], []
        for lo, hi in zip(*[np.linspace(a, b, STAGE_PARTS + 1)[i:i + STAGE_PARTS] for i in (0, 1)]):
            part = m & (t >= lo) & (t < hi)
            p_true, p_est = dominant_period(t[part], true[part]), dominant_period(t[part], estimate[part])
            if p_true is not None:
                periods.append(p_true)
                errors.append(1.0 if p_est is None else abs(p_est / p_true - 1))
        rms = float(np.sqrt(np.mean((estimate[m] - true[m]) ** 2)))
        mean = float(np.mean(true[m]))
        out.append({"t_start": a, "t_end": b, "depth_m": float(np.mean(hole[m])), "mean_bit_speed": mean,
                    "rms": rms, "rms_share": rms / abs(mean), "periods_s": periods,
                    "period_error": max(errors) if errors else 1.0})
    return out


#: Parts of a stand whose periods :func:`stage_figures` compares.
STAGE_PARTS = 4
