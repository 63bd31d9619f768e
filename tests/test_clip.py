"""An estimated bit speed is read as zero below zero by detection (docs/model.md, 13);
a measured one is read as it is; the samples so read are counted and reach the summary."""

from __future__ import annotations

import numpy as np
import pytest

from drillscope.detect.windows import (
    CLIP_WARN_SHARE,
    Clipped,
    DetectorSettings,
    clip_estimate,
    detect,
    with_rotating_speed,
)


def _stick_slip(undershoot: float, seconds: float = 600.0, rate: float = 10.0) -> tuple[np.ndarray, ...]:
    """A bit that sticks 3 s of every 10 s and slips to 2.5 times the surface speed, and a
    smoother's estimate of it that dips ``undershoot`` [rad/s] below zero in each stick."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    phase = np.mod(t, 10.0)
    slip = np.clip((phase - 3.0) / 7.0, 0.0, 1.0)
    true = np.where(phase < 3.0, 0.0, 10.0 * 2.5 * np.sin(np.pi * slip) ** 2 * 10.0 / 9.0)
    dip = -undershoot * np.sin(np.pi * np.clip(phase / 3.0, 0.0, 1.0)) * (phase < 3.0)
    surface = np.full(t.size, 10.0)
    torque = 2e4 + 1e3 * np.sin(2 * np.pi * t / 10.0)
    return t, true, true + dip, surface, torque


def test_counts_and_values() -> None:
    settings = DetectorSettings(stick_speed=None, stick_share=0.1, rotating_speed=1.0)
    bit = np.array([5.0, -0.5, -2.0, np.nan, -3.0, 0.0, 7.0])
    surface = np.array([10.0, 10.0, 10.0, 10.0, 0.5, 10.0, np.nan])
    out, counts = clip_estimate(bit, surface, settings)
    assert np.array_equal(out, [5.0, 0.0, 0.0, np.nan, 0.0, 0.0, 7.0], equal_nan=True)
    assert bit[2] == -2.0  # the caller's estimate is not changed in place
    # three below zero, the lowest -3; rotating: a known bit speed and surface > 1 rad/s
    # (not the NaN bit, not the 0.5 rad/s surface, not the NaN surface); below minus the
    # stick speed (0.1 * 10 = 1 rad/s): only -2
    assert counts.as_dict() == {"samples": 3, "bit_speed_min": -3.0, "rotating_samples": 4, "below_stick": 1}
    same, none = clip_estimate(np.array([1.0, 2.0]), np.array([10.0, 10.0]), settings)
    assert none.samples == 0 and none.minimum is None and np.array_equal(same, [1.0, 2.0])


def test_counts_add_over_parts() -> None:
    a, b = Clipped(3, -2.0, 10, 1), Clipped(0, None, 5, 0)
    assert a.add(b) == Clipped(3, -2.0, 15, 1) == b.add(a)
    assert Clipped(1, -0.5, 4, 0).add(Clipped(2, -4.0, 6, 2)) == Clipped(3, -4.0, 10, 2)


def test_warning_above_its_share() -> None:
    at = Clipped(50, -3.0, 1000, int(CLIP_WARN_SHARE * 1000))
    assert at.note() is None  # 5 % is not more than 5 %
    above = Clipped(80, -3.0, 1000, 60)
    assert "6 % of the settled rotating samples (the lowest estimate -3 rad/s)" in above.note()
    assert Clipped().note() is None  # nothing rotating: nothing to say


def test_estimate_read_as_zero_measured_as_it_is() -> None:
    t, true, estimate, surface, torque = _stick_slip(undershoot=3.0)
    settings = with_rotating_speed(DetectorSettings(window_s=30.0), surface)
    kw = dict(natural_period_s=10.0, settings=settings)
    as_estimate = detect(t, estimate, surface, torque, estimated=True, **kw)
    as_measured = detect(t, estimate, surface, torque, **kw)
    clipped_first = detect(t, np.maximum(estimate, 0.0), surface, torque, **kw)
    truth = detect(t, true, surface, torque, **kw)
    assert as_measured.clipped is None and as_estimate.clipped is not None
    assert as_estimate.clipped.samples == np.count_nonzero(estimate < 0)
    ssi = lambda det: np.array([w["ssi"] for w in det.windows if w["ssi"] is not None])  # noqa: E731
    # the same windows as the clipped series; the dips widen max - min by 3 rad/s when read as they are
    assert np.array_equal(ssi(as_estimate), ssi(clipped_first))
    assert np.allclose(ssi(as_estimate), ssi(truth), rtol=1e-9)  # the truth never goes below zero
    assert np.all(ssi(as_measured) > ssi(as_estimate) + 0.1)
    # 3 rad/s below zero is below minus the stick speed (0.1 of 10 rad/s) for most of each stick
    assert any("below minus the stick speed" in n for n in as_estimate.notes)
    assert not any("below minus the stick speed" in n for n in as_measured.notes)


def test_small_undershoot_counted_without_a_warning() -> None:
    t, _, estimate, surface, torque = _stick_slip(undershoot=0.5)
    det = detect(t, estimate, surface, torque, natural_period_s=10.0, estimated=True,
                 settings=DetectorSettings(window_s=30.0))
    assert det.clipped.samples > 0 and det.clipped.below_stick == 0
    assert det.clipped.minimum == pytest.approx(-0.5, abs=1e-3)
    assert not any("below minus the stick speed" in n for n in det.notes)


def test_only_settled_samples_count_towards_the_warning() -> None:
    # the filter's restart (unsettled) dips far below zero: read as zero and counted in
    # ``samples``, but not as the model's undershoot
    t, _, estimate, surface, torque = _stick_slip(undershoot=0.5)
    std = np.full(t.size, 0.5)
    estimate[:300], std[:300] = -20.0, 10.0
    det = detect(t, estimate, surface, torque, natural_period_s=10.0, estimated=True, bit_speed_std=std,
                 steady_std=0.5, settings=DetectorSettings(window_s=30.0))
    assert det.clipped.minimum == -20.0 and det.clipped.samples >= 300
    assert det.clipped.below_stick == 0 and det.clipped.rotating == t.size - 300
    assert not any("below minus the stick speed" in n for n in det.notes)


def test_a_negative_stick_speed_still_gives_a_sentence() -> None:
    settings = DetectorSettings(stick_speed=-1.0, rotating_speed=1.0)  # the API does not check it; TOML does
    _, counts = clip_estimate(np.full(100, 0.5), np.full(100, 10.0), settings)
    assert counts.minimum is None and "100 % of the settled rotating samples" in counts.note()
