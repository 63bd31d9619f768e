"""The detector on signals whose answer is known, and its settings file."""

from __future__ import annotations

import numpy as np
import pytest

from drillscope.detect.windows import (
    DetectorSettings,
    detect,
    dominant_period,
    load_detector_settings,
    natural_period,
    severity_of,
)
from drillscope.errors import ParameterError
from drillscope.string.params import PAPER_STRING


def test_severity_classes_and_thresholds():
    th = DetectorSettings().thresholds
    assert [severity_of(s, th) for s in (0.0, 0.19, 0.2, 0.49, 0.5, 0.99, 1.0, 1.49, 1.5, 9.0)] == [
        "none", "none", "mild", "mild", "moderate", "moderate", "severe", "severe", "critical", "critical"]


def test_settings_file(tmp_path):
    path = tmp_path / "det.toml"
    path.write_text("[severity]\nmild = 0.1\n[detector]\nwindow_s = 30\nstick_speed = 0.5\nevent_windows = 3\n")
    s = load_detector_settings(path)
    assert s.thresholds == (0.1, 0.5, 1.0, 1.5) and s.window_s == 30.0 and s.stick_speed == 0.5 and s.event_windows == 3
    for text, message in (("[severity]\nmild = 0.6\n", "must be positive and increasing"),
                          ("[severity]\nbad = 1\n", "unknown key 'bad'"),
                          ("[detector]\nwindow_s = -1\n", "detector.window_s = -1 is impossible"),
                          ("[detector]\nwindow_s = 'long'\n", "is not a number"),
                          ("[other]\n", "unknown table")):
        path.write_text(text)
        with pytest.raises(ParameterError, match=message) as info:
            load_detector_settings(path)
        assert str(info.value).startswith(str(path)) and str(info.value).endswith(".")


def test_dominant_period_of_a_stick_slip_like_signal():
    t = np.arange(0, 120, 0.01)
    x = np.maximum(0, 20 * np.sin(2 * np.pi * t / 16.3)) + np.random.default_rng(0).normal(0, 0.5, t.size)
    assert dominant_period(t, x) == pytest.approx(16.3, rel=0.005)
    assert dominant_period(t, np.random.default_rng(1).normal(0, 1, t.size)) is None  # noise: no period
    assert dominant_period(t[::100], x[::100]) == pytest.approx(16.3, rel=0.02)  # 1 Hz


def test_natural_period_of_the_paper_string():
    # top drive held, bit free: the three remaining inertias on kp, kc, kb
    assert natural_period(PAPER_STRING) == pytest.approx(13.63, abs=0.01)


def _signal(t):
    """Stick-slip (period 10 s) from 60 to 180 s, smooth elsewhere."""
    slip = (t >= 60) & (t < 180)
    bit = np.where(slip, np.maximum(0.0, 25 * np.sin(2 * np.pi * t / 10.0)), 11.6)
    return bit, np.full(t.size, 11.6), 30e3 + 5e3 * slip * np.sin(2 * np.pi * t / 10.0)


def test_windows_events_and_labels():
    t = np.linspace(0.0, 300.0, 3001)
    bit, surface, torque = _signal(t)
    surface[(t >= 240) & (t < 270)] = 0.0  # rotary stopped for 30 s
    det = detect(t, bit, surface, torque, natural_period_s=13.6, gaps=[(120.0, 126.0), (200.0, 201.0)],
                 settings=DetectorSettings(window_s=30.0))
    labels = [w["severity"] for w in det.windows]
    assert labels == ["none", "none", "critical", "critical", "gap", "critical", "none", "none", "stopped", "none"]
    assert det.windows[2]["period_s"] == pytest.approx(10.0, rel=0.01)
    assert det.windows[2]["torque_period_s"] == pytest.approx(10.0, rel=0.01)
    assert det.windows[2]["stick_fraction"] == pytest.approx(0.5, abs=0.02)
    # the 6 s gap (longer than the 5 s restart limit) makes its window a gap; the 1 s gap at
    # 200 s is predicted through and its window classified. The gap splits the episode: one
    # event of two windows; the single window after it is not one
    assert [(e["t_start"], e["t_end"], e["worst"]) for e in det.events] == [(60.0, 120.0, "critical")]
    assert det.severity_fraction["stopped"] == pytest.approx(0.1, abs=1e-3)
    assert sum(det.severity_fraction.values()) == pytest.approx(1.0)
    assert det.overall["worst"] == "critical" and det.period_s == pytest.approx(10.0, rel=0.01)


def test_default_window_is_three_periods():
    t = np.arange(0, 600, 0.1)
    bit = np.maximum(0.0, 25 * np.sin(2 * np.pi * t / 12.0))
    det = detect(t, bit, np.full(t.size, 11.6), np.full(t.size, 3e4), natural_period_s=13.6)
    # three periods as computed, not rounded (the parabola's peak is within 0.5 % of 12 s)
    assert det.window_s == pytest.approx(36.0, rel=0.005)
    smooth = detect(t, np.full(t.size, 11.6), np.full(t.size, 11.6), np.full(t.size, 3e4), natural_period_s=13.6)
    # nothing oscillates: three natural periods
    assert smooth.window_s == pytest.approx(3 * 13.6) and smooth.events == []
