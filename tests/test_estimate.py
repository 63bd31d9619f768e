"""Estimation accuracy against simulator ground truth (fixed seeds: the presets' own).

Regimes: a sample is in a *stick* phase when the true bit speed is below 1 rad/s (the bit
is held, or creeping through the pre-sliding range of the friction law, NOTES 4) and in a
*slip* phase otherwise. Every error is measured from 30 s on, after the start-up
transient of the simulation (the string winds up from rest) and of the filter's wide prior.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import preset_simulation

from drillscope.detect.metrics import crossing_period, swing_index
from drillscope.errors import FormatError, ParameterError
from drillscope.estimation.estimator import COLUMNS, estimate
from drillscope.estimation.sensornoise import sensor_noise
from drillscope.io.log import Channel, Log
from drillscope.io.noise import Noise
from drillscope.string.params import PAPER_STRING

STICK = 1.0  # rad/s


def _surface_only(log: Log, step: int = 1) -> Log:
    """Speed and torque only (no angle), every ``step``-th sample, truth kept for scoring."""
    keep = ("surface_speed", "surface_torque", "truth_bit_speed", "truth_bit_torque")
    return Log(time=log.time[::step], source=log.source,
               channels={r: Channel(log[r][::step], "", "", "") for r in keep})


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


class Scored:
    def __init__(self, log: Log, **kw):  # type: ignore[no-untyped-def]
        self.log, self.est = log, estimate(log, **kw)
        self.m = log.time >= 30.0
        self.true = log["truth_bit_speed"]
        self.slip = self.m & (self.true >= STICK)
        self.stick = self.m & (self.true < STICK)

    def rms(self, column: str = "bit_speed", where: str = "m") -> float:
        sel = getattr(self, where)
        return _rms(self.est[column][sel], self.true[sel])


@pytest.fixture(scope="module")
def pi_log() -> Log:
    return _surface_only(preset_simulation("pi").log())


@pytest.fixture(scope="module")
def pi_chain(pi_log) -> Scored:  # type: ignore[no-untyped-def]
    return Scored(pi_log)


def test_chain_smoother_on_pi(pi_chain):  # type: ignore[no-untyped-def]
    # issue bounds: slip <= 1.0, overall <= 1.5 rad/s against a bit swinging 0 to 27 rad/s;
    # measured 0.68 and 0.66 rad/s
    assert pi_chain.rms(where="slip") <= 1.0
    assert pi_chain.rms() <= 1.5
    # stick phases: the smoother must not invent motion while the bit is held (measured 0.64)
    assert pi_chain.rms(where="stick") <= 1.0
    # the causal chain filter is far noisier (it differentiates through the string): the
    # smoother must beat it by a wide margin (measured 6.4 rad/s against 0.66)
    assert pi_chain.rms("bit_speed_filtered") > 3 * pi_chain.rms()


def test_estimated_ssi_within_15_percent_per_window(pi_chain):  # type: ignore[no-untyped-def]
    # windows of three stick-slip periods (16.4 s) from 30 s on; issue bound 15 %
    t, true, est = pi_chain.log.time, pi_chain.true, pi_chain.est["bit_speed"]
    for start in (30.0, 55.0, 80.0, 100.0):
        w = (t >= start) & (t < start + 49.2)
        true_ssi, est_ssi = swing_index(true[w]), swing_index(est[w])
        assert true_ssi > 1.0  # severe stick-slip: the test is about a real signal
        assert abs(est_ssi / true_ssi - 1) <= 0.15, (start, est_ssi, true_ssi)


def test_friction_torque_tracks_the_bit_torque(pi_chain):  # type: ignore[no-untyped-def]
    # the bit-rock torque swings 30 to 48 kN·m in a cycle, with breakaway spikes the random
    # walk cannot follow within a sample; 2.5 kN·m RMS is about 7 % of its mean (measured 0.94)
    m = pi_chain.m
    assert _rms(pi_chain.est["friction_torque"][m], pi_chain.log["truth_bit_torque"][m]) <= 2.5e3


def test_band_covers_the_truth_in_slip_phases(pi_chain):  # type: ignore[no-untyped-def]
    # consistency: the ±2σ band of a consistent smoother holds the truth about 95 % of the
    # time; the issue asks for at least 90 % in slip phases (measured 90.9 %)
    s = pi_chain.slip
    inside = np.abs(pi_chain.est["bit_speed"][s] - pi_chain.true[s]) <= 2 * pi_chain.est["bit_speed_std"][s]
    assert inside.mean() >= 0.90


def test_parameters_20_percent_off(pi_log):  # type: ignore[no-untyped-def]
    s = PAPER_STRING
    wrong = s.updated(kp=1.2 * s.kp, Jp=1.2 * s.Jp, cp=1.2 * s.cp)
    # issue bound 2.5 rad/s overall with kp, Jp, cp 20 % off (measured 1.11)
    assert Scored(pi_log, string=wrong).rms() <= 2.5


def test_lower_sample_rates(pi_log, pi_chain):  # type: ignore[no-untyped-def]
    # the same log decimated to 10 Hz and 1 Hz (point samples, as a recorder takes them)
    at10 = Scored(_surface_only(pi_log, 10)).rms()
    at1 = Scored(_surface_only(pi_log, 100)).rms()
    print(f"bit-speed RMS error: 100 Hz {pi_chain.rms():.3f}, 10 Hz {at10:.3f}, 1 Hz {at1:.3f} rad/s")
    # issue bound: 10 Hz within 1.5 times the 100 Hz figure (measured 0.927 against 0.664
    # rad/s, 1.40 times; without the friction drift state it was 1.53, docs/model.md 12)
    assert at10 <= 1.5 * pi_chain.rms()
    # 1 Hz samples a 16 s cycle 16 times and measures the torque noise about twice too high
    # (sensornoise); it must still see the stick-slip: error under a tenth of the 27 rad/s
    # swing (measured 1.80)
    assert at1 <= 2.7


def test_reduced_paper_filter_reproduces_fig_11(pi_log):  # type: ignore[no-untyped-def]
    smooth = Scored(pi_log, model="reduced")
    causal = Scored(pi_log, model="reduced", smoother=False)
    t, f = pi_log.time, causal.est["bit_speed"]
    assert np.array_equal(f, smooth.est["bit_speed_filtered"])
    # the paper's estimator poles are slow (-0.2 ± 0.83j and slower, NOTES): its start-up
    # transient from the wide prior lasts about 25 s more than the plant's; judge it from 60 s
    late = t >= 60.0
    true = pi_log["truth_bit_speed"]
    # the stick-slip is detected: the estimate swings as widely and at the same period
    assert swing_index(f[late]) > 1.0
    assert crossing_period(t[late], f[late]) == pytest.approx(crossing_period(t[late], true[late]), rel=0.05)
    # peak bit speed within 30 % of the true peak (issue bound)
    assert abs(f[late].max() / true[late].max() - 1) <= 0.30
    # it undershoots below zero in stick phases, as the paper notes for Fig. 11
    assert f[late].min() < 0
    # and the smoother beats the filter
    assert smooth.rms() < causal.rms()


def test_lqg_after_100_s():
    sim = preset_simulation("lqg")
    log = _surface_only(sim.log())
    est = estimate(log, string=sim.scenario.string)
    t, err, std = log.time, np.abs(est["bit_speed"] - log["truth_bit_speed"]), est["bit_speed_std"]
    m = t >= 100.0
    # issue bound: within ±1 rad/s of the truth from 100 s on (measured: largest error 0.90
    # rad/s), up to the last 2 s of the log
    assert err[m & (t <= t[-1] - 2.0)].max() <= 1.0
    # in those last 2 s the smoother runs out of future data and becomes the causal filter
    # (errors up to 5.4 rad/s, the friction drift extrapolated): its band widens to match
    end = t > t[-1] - 2.0
    assert np.all(err[end] <= 2.0 * std[end])


def test_angle_channel_is_used_and_unwrapped():
    log = preset_simulation("pi").log()
    plain = estimate(log, use_angle=False)
    with_angle = estimate(log)
    assert with_angle.settings.measured == ("surface_speed", "surface_angle")
    wrapped = Log(time=log.time, source=log.source, channels=dict(log.channels))
    wrapped.channels["surface_angle"] = Channel(np.mod(log["surface_angle"], 2 * np.pi), "rad", "", "rad")
    again = estimate(wrapped)
    assert np.allclose(again["bit_speed"], with_angle["bit_speed"], rtol=0, atol=1e-6)
    m = log.time >= 30
    true = log["truth_bit_speed"][m]
    # the 1 mrad angle is a finer speed sensor than the speed channel: no worse than without it
    assert _rms(with_angle["bit_speed"][m], true) <= _rms(plain["bit_speed"][m], true) * 1.02


def test_table_columns_units_and_frame(pi_chain):  # type: ignore[no-untyped-def]
    est = pi_chain.est
    assert list(est.columns) == list(COLUMNS)
    assert len(est) == len(pi_chain.log)
    assert all(np.all(np.isfinite(v)) for v in est.columns.values())
    assert np.all(est["bit_speed_std"] > 0) and np.all(est["friction_torque_std"] > 0)
    frame = est.frame()
    assert frame.attrs["units"]["friction_torque"] == "N·m" and frame.shape == (len(est), len(COLUMNS))
    assert est.settings.model == "chain" and est.settings.smoother
    assert est.settings.as_dict()["measured"] == ["surface_speed"]


def test_sensor_noise_measured_on_the_log(pi_log):  # type: ignore[no-untyped-def]
    # the preset's noise is 0.05236 rad/s and 500 N·m; the second-difference estimate at
    # 100 Hz is within 5 % (the signal adds well under 1 %, the rest is sampling spread)
    noise = sensor_noise(pi_log)
    assert noise.speed == pytest.approx(0.05236, rel=0.05)
    assert noise.torque == pytest.approx(500.0, rel=0.05)
    given = estimate(pi_log, noise=Noise(speed=0.05236, torque=500.0))
    assert given.settings.noise["measured_on_log"] == ["angle"]


def test_missing_samples_and_gaps_are_counted(pi_log):  # type: ignore[no-untyped-def]
    speed, torque = pi_log["surface_speed"].copy(), pi_log["surface_torque"].copy()
    speed[5000:5010] = np.nan
    torque[6000:6003] = np.nan
    t = pi_log.time.copy()
    t[9000:] += 10.0  # a 10 s gap: longer than the 5 s restart limit
    t[12000:] += 3.0  # a 3 s gap: predicted through
    log = Log(time=t, source="holes", channels={"surface_speed": Channel(speed, "", "", ""),
                                                "surface_torque": Channel(torque, "", "", "")})
    est = estimate(log)
    assert est.counts["speed_missing_predicted"] == 10
    assert est.counts["torque_held"] == 3
    assert est.counts["restarts"] == 1
    assert est.counts["irregular_steps"] == 1
    assert len(est.warnings) == 3
    # estimates everywhere; the measured columns keep their holes (NaN), as logged
    assert all(np.all(np.isfinite(v)) for k, v in est.columns.items() if k != "surface_speed")
    assert np.isnan(est["surface_speed"][5000:5010]).all()
    # the band widens where the filter predicts through the 3 s gap without measurements
    std = est["bit_speed_std"]
    assert std[11999] > 1.2 * std[11500] and std[12000] > 1.05 * std[12500]  # measured 1.34, 1.08


def test_missing_channels_and_bad_settings(pi_log):  # type: ignore[no-untyped-def]
    only_torque = Log(time=pi_log.time, source="t.csv",
                      channels={"surface_torque": Channel(pi_log["surface_torque"], "", "", "")})
    with pytest.raises(FormatError, match=r"^t\.csv: no surface_speed channel.*--map surface_speed="):
        estimate(only_torque)
    only_speed = Log(time=pi_log.time, source="s.csv",
                     channels={"surface_speed": Channel(pi_log["surface_speed"], "", "", "")})
    with pytest.raises(FormatError, match=r"^s\.csv: no surface_torque channel"):
        estimate(only_speed)
    with pytest.raises(ParameterError, match="unknown estimator model 'kalman'"):
        estimate(pi_log, model="kalman")
    with pytest.raises(ParameterError, match="restart gap 0.01 s is not longer than two sample steps"):
        estimate(pi_log, restart_gap=0.01)
    with pytest.raises(ParameterError, match="friction random-walk intensity"):
        estimate(pi_log, friction_q=-1.0)


def test_angle_only_log_is_observable(pi_log):  # type: ignore[no-untyped-def]
    log = preset_simulation("pi").log()
    angle_only = Log(time=log.time, source="a",
                     channels={r: log.channels[r] for r in ("surface_angle", "surface_torque")})
    est = estimate(angle_only)
    assert est.settings.measured == ("surface_angle",)
    m = log.time >= 30
    assert _rms(est["bit_speed"][m], log["truth_bit_speed"][m]) <= 1.5
