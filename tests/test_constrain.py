"""The bit cannot turn backwards (issue 27 item 3, drillscope.estimation.constrain): the
smoother's estimate held at zero where it undershoots, the friction and twist conditioned
on the held bit, against the Gaussian's own algebra and the simulator's truth."""

from __future__ import annotations

import numpy as np
import pytest

import drillscope.estimation.estimator as estimator
from drillscope.estimation.constrain import BELOW_BAND, HELD, TURNING, constrain_bit, cross_rows
from drillscope.estimation.estimator import estimate
from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate


def _gaussians(P: np.ndarray, means: np.ndarray):  # type: ignore[no-untyped-def]
    """Means and variances of [bit, friction, twist, cross rows] for states with covariance P."""
    bit, others = np.eye(3)[0], np.eye(3)[1:]
    cross, scale = cross_rows(bit, others, P)
    H = np.vstack([bit, others, cross])
    return H @ means, np.tile(np.einsum("ai,ij,aj->a", H, P, H)[:, None], (1, means.shape[1])), scale


def test_held_bit_and_the_others_conditioned_on_it() -> None:
    """A sample whose bit-speed mean is below zero is held at zero and the other rows move to
    the Gaussian's conditional mean given ω_b = 0 (computed here from the full covariance);
    a sample above zero, one of a stopped top drive and one of a string turning backwards
    (whose bit may not turn forwards) are treated as the rules say."""
    P = np.array([[0.5, 80.0, -0.02], [80.0, 4.0e4, -3.0], [-0.02, -3.0, 0.01]])
    x = np.array([[-0.8, 1.5, -0.8, 0.6], [2000.0, 2100.0, 2000.0, 1900.0], [0.30, 0.31, 0.30, 0.29]])
    mean, var, scale = _gaussians(P, x)
    before = var.copy()
    surface = np.array([10.0, 10.0, 0.2, -10.0])
    codes = constrain_bit(mean, var, surface, 0.5, scale)
    assert list(codes) == [HELD, TURNING, 0, HELD]  # −0.8 and (backwards) +0.6 within 2σ (σ 0.71)
    assert mean[0, 0] == 0.0
    for row in (1, 2):  # conditional mean of a Gaussian given the bit speed at zero
        assert mean[row, 0] == pytest.approx(x[row, 0] + P[row, 0] / P[0, 0] * (0.0 - x[0, 0]), rel=1e-9)
    assert np.array_equal(mean[:, 1:3], _gaussians(P, x)[0][:, 1:3])  # above zero, or stopped: as they were
    assert np.array_equal(var, before)  # the band is the smoother's
    # a string turning backwards: its bit cannot turn forwards (+0.6 held at zero)
    assert mean[0, 3] == 0.0
    assert mean[1, 3] == pytest.approx(x[1, 3] + P[1, 0] / P[0, 0] * (0.0 - x[0, 3]), rel=1e-9)


def test_an_undershoot_beyond_the_band_is_coded() -> None:
    P = np.diag([0.25, 1.0e4, 0.01])
    mean, var, scale = _gaussians(P, np.array([[-1.5], [1000.0], [0.2]]))
    assert constrain_bit(mean, var, np.array([8.0]), 0.5, scale)[0] == BELOW_BAND  # 3σ below zero
    assert mean[0, 0] == 0.0 and mean[1, 0] == pytest.approx(1000.0)  # uncorrelated: the friction stays


@pytest.fixture(scope="module", params=["pi", "lqg"])
def preset_run(request):  # type: ignore[no-untyped-def]
    scenario = load_preset(request.param)
    log = simulate(scenario).log()
    return request.param, scenario, log


def _figures(log, est):  # type: ignore[no-untyped-def]
    keep = log.time > 30.0  # past the start-up from rest (the validation's skip)
    truth, surface = log["truth_bit_speed"][keep], np.abs(log["truth_surface_speed"][keep])
    bit, std = est["bit_speed"][keep], est["bit_speed_std"][keep]
    stuck = np.abs(truth) < 0.1 * surface  # the detector's stick rule (stick_share 0.1)
    return {"stuck_true": float(np.mean(stuck)), "stuck_est": float(np.mean(bit < 0.1 * surface)),
            "below_band_stuck": float(np.mean(bit[stuck] < -2.0 * std[stuck])),
            "cover_stuck": float(np.mean(np.abs(bit[stuck] - truth[stuck]) <= 2.0 * std[stuck])),
            "rms": float(np.sqrt(np.mean((bit - truth) ** 2))),
            "friction_rms_stuck": float(np.sqrt(np.mean((est["friction_torque"][keep][stuck]
                                                         - log["truth_friction_torque"][keep][stuck]) ** 2)))}


def test_stuck_share_and_no_estimate_below_the_band_while_stuck(preset_run, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The issue's must-show on two presets whose bit sticks (fixed seeds): the estimate's
    stuck share within 5 points of the truth's (measured 35.8 against 36.1 % on ``pi``, 9.0
    against 11.8 % on ``lqg``), no estimate below −2σ of zero while the truth is stuck
    (unconstrained: 6.2 % of ``lqg``'s stuck samples), the ±2σ band covering the held bit on
    at least 95 % of the stuck samples (measured 99.7, 97.5 %), and bit speed and friction
    while stuck no farther from the truth than the unconstrained smoother's (measured RMS
    0.618 → 0.581 and 0.906 → 0.873 rad/s, friction 858 → 836 and 771 → 684 N·m)."""
    name, scenario, log = preset_run
    est = estimate(log, scenario.string)
    f = _figures(log, est)
    assert f["stuck_true"] > 0.05, name  # the truth sticks: the test exercises the constraint
    assert abs(f["stuck_est"] - f["stuck_true"]) <= 0.05, (name, f)
    assert f["below_band_stuck"] == 0.0, (name, f)
    assert f["cover_stuck"] >= 0.95, (name, f)
    assert est.counts["bit_speed_held"] > 0 and est.counts["bit_speed_turning"] > 0.9 * len(log)
    monkeypatch.setattr(estimator, "constrain_bit", lambda mean, var, *a, **k: np.ones(mean.shape[1], np.int8))
    free = _figures(log, estimate(log, scenario.string))
    assert f["rms"] <= free["rms"] and f["friction_rms_stuck"] <= free["friction_rms_stuck"], (name, f, free)
    assert free["stuck_est"] <= f["stuck_est"] + 1e-12  # holding the bit at zero adds no stuck samples


def test_the_causal_filter_is_the_paper_s(preset_run) -> None:  # type: ignore[no-untyped-def]
    """``--causal`` reports the paper's unconstrained filter (its undershoot below zero kept)."""
    _, scenario, log = preset_run
    causal = estimate(log, scenario.string, smoother=False)
    assert np.array_equal(causal["bit_speed"], causal["bit_speed_filtered"], equal_nan=True)
    assert causal.counts["bit_speed_held"] == 0


def test_a_large_undershoot_is_warned(monkeypatch) -> None:
    """More than 2 % of the turning samples held from beyond 2σ below zero: the estimator's
    warning says the model may not fit (the count is what the table no longer shows)."""
    counts = {"speed_missing_predicted": 0, "torque_held": 0, "restarts": 0, "samples_unestimated": 0,
              "bit_speed_turning": 1000, "bit_speed_held": 300, "bit_speed_below_band": 21}
    [warning] = estimator.count_warnings(counts, 0, 5.0)
    assert "2.1% of the turning samples" in warning and "may mean that the string model does not fit" in warning
    assert not estimator.count_warnings({**counts, "bit_speed_below_band": 20}, 0, 5.0)


def test_a_lost_standard_deviation_is_counted_and_warned() -> None:
    """A negative smoother variance (rounding) leaves the sample's standard deviation NaN:
    counted (``bit_speed_std_lost``) and said in one sentence, not a numpy warning."""
    counts = estimator.table_counts(np.array([1, 2, 0], np.int8), np.array([1.0, 0.0, np.nan]),
                                    np.array([np.nan, 0.3, np.nan]))
    assert counts == {"bit_speed_turning": 2, "bit_speed_held": 1, "bit_speed_below_band": 0, "bit_speed_std_lost": 1}
    base = {"speed_missing_predicted": 0, "torque_held": 0, "restarts": 0, "samples_unestimated": 0}
    [warning] = estimator.count_warnings({**base, **counts}, 0, 5.0)
    assert warning.startswith("estimator: the smoother's variance came out negative on 1 sample")
