"""Scale-free detection (issue 16): the same stick-slip at 1 kHz, 100 Hz, 1 Hz and 0.2 Hz,
and the same log scaled in time by 10, classified from the known bit speed.

The log is the bundled ``stick_slip`` sample (the simulator's ``pi`` preset at 20 Hz, with
the true bit speed); 1 kHz and 100 Hz are its channels interpolated linearly (the truth is
still the truth at every sample), 1 Hz and 0.2 Hz every 20th and 100th sample.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillscope.detect.windows import (
    LABELS,
    DetectorSettings,
    detect,
    natural_period,
    period_lags,
    weighted_median,
    windup_mask,
)
from drillscope.io.formats import reader_for
from drillscope.string.params import PAPER_STRING

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "stick_slip.csv"
NATURAL = natural_period(PAPER_STRING)


@pytest.fixture(scope="module")
def sample():
    log = reader_for(SAMPLE).read(SAMPLE)
    return log.time, log["truth_bit_speed"], log["surface_speed"], log["surface_torque"]


def _at(sample, rate):
    t, *channels = sample
    if rate <= 20:
        k = int(round(20 / rate))
        return t[::k], *(x[::k] for x in channels)
    tt = np.arange(t[0], t[-1], 1.0 / rate)
    return tt, *(np.interp(tt, t, x) for x in channels)


@pytest.fixture(scope="module")
def by_rate(sample):
    return {rate: detect(*_at(sample, rate), natural_period_s=NATURAL) for rate in (1000.0, 100.0, 20.0, 1.0, 0.2)}


@pytest.mark.parametrize("rate", [1000.0, 100.0, 1.0])
def test_same_classes_periods_and_stick_at_every_rate(by_rate, rate):
    ref, det = by_rate[20.0], by_rate[rate]
    # the start from rest is the wind-up, then sustained stick-slip (severe: SSI 1.17)
    assert ([w["severity"] for w in det.windows] == [w["severity"] for w in ref.windows]
            == ["windup", "severe", "severe"])
    # periods within 0.5 % of the native rate's (1 Hz samples a 16 s cycle 16 times; the
    # parabola refines the lag to a small fraction of a step)
    assert det.period_s == pytest.approx(ref.period_s, rel=0.005)
    # stick fraction within 0.02: at 1 Hz a stuck sample stands for a whole second
    assert det.overall["stick_fraction"] == pytest.approx(ref.overall["stick_fraction"], abs=0.02)
    assert det.window_s == pytest.approx(3 * NATURAL) and det.notes == []


def test_slow_log_is_unresolved_with_surface_indices(by_rate):
    det = by_rate[0.2]  # 5 s steps: 2.7 samples per 13.6 s natural period
    assert {w["severity"] for w in det.windows} == {"unresolved"} and det.overall["severity"] is None
    assert all(w["torque_index"] is not None and w["rpm_index"] is not None and w["ssi"] is None for w in det.windows)
    assert "cannot resolve the string's first natural period" in det.notes[0]
    assert det.window_s >= 12 * 5.0  # at least twelve samples a window


def test_time_scaled_by_ten(sample):
    t, bit, surface, torque = sample
    one = detect(t, bit, surface, torque, natural_period_s=NATURAL)
    ten = detect(10 * t, bit / 10, surface / 10, torque, natural_period_s=10 * NATURAL)
    assert [w["severity"] for w in ten.windows] == [w["severity"] for w in one.windows]
    # the same samples, only the axes scaled: equal to rounding
    assert ten.window_s == pytest.approx(10 * one.window_s, rel=1e-9)
    assert ten.period_s == pytest.approx(10 * one.period_s, rel=1e-6)
    for a, b in zip(one.windows, ten.windows):
        for key in ("ssi", "stick_fraction"):
            assert (a[key] is None and b[key] is None) or a[key] == pytest.approx(b[key], rel=1e-9)


def test_period_search_bounds_follow_the_sampling_and_the_string():
    assert period_lags(0.001, 0.3) == (pytest.approx(0.075), pytest.approx(3.6))  # a quarter to twelve natural periods
    assert period_lags(1.0, 13.6) == (4.0, pytest.approx(163.2))  # four samples at 1 Hz
    t = np.arange(0.0, 6.0, 0.001)  # 1 kHz, a 0.37 s oscillation: below the old 1.5 s floor
    x = np.maximum(0.0, np.sin(2 * np.pi * t / 0.37)) + np.random.default_rng(3).normal(0, 0.05, t.size)
    from drillscope.detect.windows import dominant_period

    assert dominant_period(t, x, period_lags(0.001, 0.3)) == pytest.approx(0.37, rel=0.005)


def test_windup_ends_when_the_bit_breaks_free_and_restarts_after_a_stop():
    surface = np.array([0.0, 10, 10, 10, 10, 0, 10, 10, 10])
    bit = np.array([0.0, 0, 1, 6, 9, 0, 0, 7, 9])
    stopped = surface == 0
    windup, free = windup_mask(bit, surface, stopped)
    assert windup.tolist() == [False, True, True, False, False, False, True, False, False] and free
    # carried across pieces of one log: a piece that starts free stays free until a stop
    windup, free = windup_mask(bit[2:], surface[2:], stopped[2:], free=True)
    assert windup.tolist() == [False, False, False, False, True, False, False]


def test_an_unsettled_estimate_does_not_end_the_windup():
    # after a stop the filter restarts: its unsettled estimate (3 rad/s) against the top
    # drive's ramp (2 rad/s) is not the bit breaking free; the settled 9 rad/s is
    surface = np.array([0.0, 2, 6, 10, 10, 10, 10])
    bit = np.array([0.0, 3, 3, 0.5, 0.5, 9, 9])
    stopped = surface == 0
    settled = np.array([True, False, False, True, True, True, True])
    assert windup_mask(bit, surface, stopped)[0].tolist() == [False] * 7  # read as it is: free at once
    windup, free = windup_mask(bit, surface, stopped, settled=settled)
    assert windup.tolist() == [False, True, True, True, True, False, False] and free


def test_no_oscillation_no_period_and_weighted_median():
    t = np.arange(0.0, 300.0, 0.1)
    ripple = 11.6 + 0.3 * np.sin(2 * np.pi * t / 7.0)  # SSI 0.03: class none, no period
    det = detect(t, ripple, np.full(t.size, 11.6), np.full(t.size, 3e4), natural_period_s=NATURAL,
                 settings=DetectorSettings(window_s=50.0))
    assert {w["severity"] for w in det.windows} == {"none"} and all(w["period_s"] is None for w in det.windows)
    # two windows: the lower weighted median is a window's value, not their mean
    assert weighted_median([0.4, 1.2], [30.0, 30.0]) == 0.4
    assert weighted_median([0.4, 1.2, 2.0], [10.0, 50.0, 10.0]) == 1.2
    assert {"windup", "unresolved"} <= set(LABELS)


def test_stick_threshold_is_relative_to_the_surface_speed():
    t = np.arange(0.0, 120.0, 0.05)
    bit = np.maximum(0.0, 2.5 * np.sin(2 * np.pi * t / 4.0))  # a slow rig at 1.16 rad/s (11 rpm)
    det = detect(t, bit, np.full(t.size, 1.16), np.full(t.size, 300.0), natural_period_s=1.36,
                 settings=DetectorSettings(window_s=40.0))
    # stuck below 0.116 rad/s: half the cycle plus the sine's ends below it (asin(0.116/2.5)/π)
    expected = 0.5 + np.arcsin(0.116 / 2.5) / np.pi
    assert det.overall["stick_fraction"] == pytest.approx(expected, abs=0.01)


def _lab_rig(sample, with_torque: bool):
    """The sample scaled into a laboratory rig: time over λ (a 0.37 s stick-slip period),
    speeds times λ, torques times λ² (inertias kept, stiffnesses times λ², dampings times
    λ: the same motion, faster), resampled to 1 kHz; the true bit speed as a measured
    ``downhole_speed``."""
    from drillscope.io.log import Channel, Log

    t, bit, surface, torque = sample
    lam = 16.15 / 0.37  # the sample's stick-slip period (16.15 s at 20 Hz, above) to the rig's
    tt = np.arange(0.0, t[-1] / lam, 0.001)
    channels = {"surface_speed": Channel(lam * np.interp(tt, t / lam, surface), "rad/s", "RPM", "rad/s"),
                "downhole_speed": Channel(lam * np.interp(tt, t / lam, bit), "rad/s", "ENC", "rad/s")}
    if with_torque:
        channels["surface_torque"] = Channel(lam**2 * np.interp(tt, t / lam, torque), "N·m", "TQ", "N·m")
    s = PAPER_STRING
    string = s.updated(kp=s.kp * lam**2, kc=s.kc * lam**2, kb=s.kb * lam**2, cr=s.cr * lam, cp=s.cp * lam,
                       cc=s.cc * lam, cb=s.cb * lam, cm=s.cm * lam)
    return Log(time=tt, channels=channels, source="lab.csv"), string, lam


@pytest.mark.parametrize("with_torque", [False, True])
def test_measured_bit_speed_of_a_lab_rig_at_1khz(sample, by_rate, with_torque):
    from drillscope.pipeline.analysis import analyze, summary

    log, string, lam = _lab_rig(sample, with_torque)
    result = analyze(log, string)
    det, ref = result.detection, by_rate[20.0]
    assert result.bit_speed_source == "downhole_speed"
    assert [w["severity"] for w in det.windows] == [w["severity"] for w in ref.windows]
    # 0.37 s within 1 %, the stick fraction within 0.02 of the 20 Hz truth's (33 %)
    assert det.period_s == pytest.approx(0.37, rel=0.01)
    assert det.overall["stick_fraction"] == pytest.approx(ref.overall["stick_fraction"], abs=0.02)
    doc = summary(result)
    if with_torque:  # the surface channels allow an estimate: compared with the measured speed
        assert doc["measured_comparison"]["samples"] > 0.9 * len(log) and doc["measured_comparison"]["rms"] is not None
    else:  # no torque: no estimate, the measured speed classified as it is
        assert "measured_comparison" not in doc and doc["warnings"][0].startswith("no estimate")
