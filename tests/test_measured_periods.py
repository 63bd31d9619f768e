"""A measured bit speed's periods do not follow the string (issue 25, item 3; docs/model.md, 18).

A laboratory rig logs its bit speed at 1 kHz: stick-slip of period 0.37 s, the bit stuck a
fifth of each cycle. Analysed with the default (the paper's) string, whose first natural
period is 13.6 s, the period search used to start at a quarter of that (3.4 s) and found
nothing below it. The log is built here with its truth: cycles of 0.37 s with a 3 % jitter
(seeded), each stuck for its first fifth and then a half-sine slip whose peak is π/1.6 ≈ 2
times the surface speed (so that the bit's mean speed is the surface speed), a PI-held top
drive with a 3 % ripple at the period, surface torque from the twist, and sensor noise on
every channel.
"""

from __future__ import annotations

import numpy as np
import pytest

from drillscope.detect import windows
from drillscope.detect.windows import PERIOD_MIN_SAMPLES, DetectorSettings, detect, period_lags, provisional_periods
from drillscope.io.log import Channel, Log
from drillscope.report.results import read_summary
from drillscope.string.params import PAPER_STRING

PERIOD = 0.37  # the rig's mean stick-slip period [s]
STUCK = 0.2  # share of each cycle with the bit stuck [-]
SURFACE = 6.0  # mean surface speed [rad/s] (57 rpm)
RATE = 1000.0  # samples per second [Hz]
NATURAL = windows.natural_period(PAPER_STRING)  # 13.6 s: the default string's


def _lab_rig(stretch: float = 1.0, duration: float = 60.0, seed: int = 25) -> tuple[Log, dict[str, float]]:
    """The laboratory rig's log (module notes) of ``duration`` [s] at :data:`RATE`, its times
    multiplied by ``stretch`` (speeds divided by it: the same angles, slower), and its truth:
    ``period`` (the mean cycle [s]), ``stuck`` (share of time stuck) and ``below_stick``
    (share of time below the detector's stick speed, a tenth of the surface speed)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration * RATE))
    t = np.arange(n) / RATE
    cycles = PERIOD * (1 + 0.03 * rng.standard_normal(int(duration / PERIOD) + 10))
    ends = np.cumsum(cycles)
    k = np.searchsorted(ends, t, side="right")
    u = (t - np.concatenate([[0.0], ends])[k]) / cycles[k]  # phase in the cycle, 0 to 1
    peak = SURFACE * np.pi / (2 * (1 - STUCK))  # the half-sine slip's mean over the cycle is SURFACE
    bit = np.where(u < STUCK, 0.0, peak * np.sin(np.pi * (u - STUCK) / (1 - STUCK)))
    surface = SURFACE * (1 + 0.03 * np.sin(2 * np.pi * u)) + 0.01 * SURFACE * rng.standard_normal(n)
    twist = np.cumsum(surface - bit) / RATE
    twist -= np.polyval(np.polyfit(t, twist, 1), t)
    torque = 20.0 + 40.0 * twist + 0.2 * rng.standard_normal(n)  # [N·m]: 40 N·m/rad of twist
    measured = bit + 0.02 * SURFACE * rng.standard_normal(n)  # the encoder's noise
    channels = {"surface_speed": Channel(surface / stretch, "rad/s", "RPM", "rad/s"),
                "surface_torque": Channel(torque, "N·m", "TQ", "N·m"),
                "downhole_speed": Channel(measured / stretch, "rad/s", "ENC", "rad/s")}
    truth = {"period": stretch * float(np.mean(cycles[:k[-1]])), "stuck": float(np.mean(bit == 0.0)),
             "below_stick": float(np.mean(bit < 0.1 * SURFACE))}
    return Log(time=t * stretch, channels=channels, source="lab.csv"), truth


@pytest.fixture(scope="module")
def lab():  # type: ignore[no-untyped-def]
    return _lab_rig()


@pytest.fixture(scope="module")
def analysed(lab):  # type: ignore[no-untyped-def]
    from drillscope import analyze

    log, truth = lab
    return analyze(log), truth  # the default string: the paper's, 13.6 s


@pytest.fixture(scope="module")
def stretched():  # type: ignore[no-untyped-def]
    from drillscope import analyze

    log, truth = _lab_rig(stretch=10.0)
    return analyze(log), truth


def _check(result, truth) -> None:  # type: ignore[no-untyped-def]
    det = result.detection
    assert result.bit_speed_source == "downhole_speed"
    # the period within 5 % (the issue's bound; the windows' median is 1.1 % short of the mean
    # cycle here, the biased autocorrelation of a 3-cycle window leaning to shorter lags)
    assert det.period_s == pytest.approx(truth["period"], rel=0.05)
    assert det.overall["period_s"] == pytest.approx(truth["period"], rel=0.05)
    # the stick fraction within 5 points of the truth, both of the time stuck (20 %) and of
    # the time below the stick speed (22.6 %: the slip's ends below a tenth of the surface speed)
    assert det.overall["stick_fraction"] == pytest.approx(truth["stuck"], abs=0.05)
    assert det.overall["stick_fraction"] == pytest.approx(truth["below_stick"], abs=0.05)
    # windows of three periods found (the provisional window's period, within 5 %)
    assert det.window_s == pytest.approx(3 * truth["period"], rel=0.05)
    classified = [w for w in det.windows if w["severity"] in ("moderate", "severe", "critical")]
    assert len(classified) >= 0.9 * len(det.windows)  # SSI ≈ 1: moderate or severe, the noise decides
    periods = np.array([w["period_s"] for w in classified if w["period_s"] is not None])
    assert periods.size >= 0.9 * len(classified) and np.median(periods) == pytest.approx(truth["period"], rel=0.05)
    assert det.events and det.events[0]["period_s"] == pytest.approx(truth["period"], rel=0.05)
    assert det.notes == [] or all("natural period" not in n for n in det.notes)


def test_lab_rig_at_1khz_with_the_paper_string(analysed):  # type: ignore[no-untyped-def]
    result, truth = analysed
    assert truth["period"] == pytest.approx(PERIOD, rel=0.01) and truth["stuck"] == pytest.approx(STUCK, abs=0.01)
    _check(result, truth)
    assert result.detection.natural_period_s == pytest.approx(NATURAL)  # the string is still reported
    assert len(result.detection.windows) > 40  # 60 s of 1.1 s windows, not one of 40.9 s


def test_lab_rig_stretched_ten_times(analysed, stretched):  # type: ignore[no-untyped-def]
    result, truth = stretched
    _check(result, truth)
    # ten times the 1 kHz log's period (within 1 %: the same samples, so the same lags in steps)
    assert result.detection.period_s == pytest.approx(10 * analysed[0].detection.period_s, rel=0.01)
    assert result.detection.window_s == pytest.approx(10 * analysed[0].detection.window_s, rel=0.01)


def test_the_string_bound_search_misses_the_lab_period(lab):  # type: ignore[no-untyped-def]
    """What the issue saw: the same log searched within the string's lags finds no 0.37 s
    period (the tests above can fail)."""
    log, truth = lab
    bit, surface, torque = log["downhole_speed"], log["surface_speed"], log["surface_torque"]
    old = detect(log.time, bit, surface, torque, natural_period_s=NATURAL)
    assert old.period_s is None or abs(old.period_s / truth["period"] - 1) > 0.5
    new = detect(log.time, bit, surface, torque, natural_period_s=NATURAL, measured=True)
    assert new.period_s == pytest.approx(truth["period"], rel=0.05)
    none = detect(log.time, bit, surface, torque, natural_period_s=None)  # no string at all: the same search
    assert none.period_s == new.period_s and none.window_s == new.window_s


def test_period_lags_of_a_measured_speed():  # type: ignore[no-untyped-def]
    assert period_lags(0.001, NATURAL) == (pytest.approx(0.25 * NATURAL), pytest.approx(12 * NATURAL))  # unchanged
    assert period_lags(0.001, NATURAL, measured=True) == (PERIOD_MIN_SAMPLES * 0.001, np.inf)
    assert period_lags(0.001, None) == (PERIOD_MIN_SAMPLES * 0.001, np.inf)


def test_unbounded_search_reaches_a_third_of_the_provisional_window():  # type: ignore[no-untyped-def]
    """A provisional window of 12 s holds a 3.5 s period (a third is 4 s) but not a 4.5 s
    one (three cycles at least), whatever the string."""
    t = np.arange(0.0, 12.0, 0.01)
    usable = np.ones(t.size, bool)
    edges = windows.provisional_edges(0.0, float(t[-1]), 1.0)  # a 1 s string: 8.8 s windows, so one of 12 s
    assert edges.size == 2
    lags = period_lags(0.01, 1.0, measured=True)
    found = [provisional_periods(t, 1.0 + 0.9 * np.sin(2 * np.pi * t / p), usable, edges, DetectorSettings(), lags)[0]
             for p in (3.5, 4.5)]
    assert found[0] == pytest.approx(3.5, rel=0.02) and found[1] is None


def test_chunked_path_gives_the_whole_log_periods(tmp_path):  # type: ignore[no-untyped-def]
    from drillscope.cli import main

    log, truth = _lab_rig(duration=250.0, seed=7)  # two 120 s provisional windows, two chunks
    path = tmp_path / "lab.csv"
    columns = np.column_stack([log.time, log["surface_speed"], log["surface_torque"], log["downhole_speed"]])
    np.savetxt(path, columns, fmt="%.6f", delimiter=",", header="TIME (s),RPM,TQ,ENC", comments="")
    maps = ["--map", "surface_speed=RPM:rad/s", "--map", "surface_torque=TQ:N.m", "--map", "downhole_speed=ENC:rad/s"]
    docs = {}
    for how in ("off", "120"):
        out = tmp_path / how
        assert main(["analyze", str(path), *maps, "--out", str(out), "--chunk", how, "--viewer", "none", "--quiet",
                     "--no-report"]) == 0
        docs[how] = read_summary(out)
    whole, chunked = docs["off"], docs["120"]
    assert any(h.startswith("analysed in 2 chunks") for h in chunked["history"])
    assert whole["detector"]["bit_speed_source"] == chunked["detector"]["bit_speed_source"] == "downhole_speed"
    assert whole["period_s"] == pytest.approx(truth["period"], rel=0.05)
    # the same measured samples, the same provisional windows: the same figures (to rounding)
    assert chunked["detector"]["window_s"] == pytest.approx(whole["detector"]["window_s"], rel=1e-9)
    assert chunked["period_s"] == pytest.approx(whole["period_s"], rel=1e-9)
    assert [w["period_s"] for w in chunked["windows"]] == pytest.approx([w["period_s"] for w in whole["windows"]],
                                                                       rel=1e-9)


def test_report_names_a_measured_speed_measured(analysed):  # type: ignore[no-untyped-def]
    from drillscope import summary
    from drillscope.pipeline.analysis import unestimated
    from drillscope.report.page import bit_speed_label, render_report
    from drillscope.report.results import Result

    result, _ = analysed
    doc = summary(result)
    assert doc["detector"]["bit_speed_source"] == "downhole_speed"
    classified, line, _ = bit_speed_label(doc)
    assert classified == "measured (downhole_speed)" and "measured downhole speed is classified" in line
    html = render_report([Result(doc, result.estimates.columns, "lab")])
    assert "measured (downhole_speed)" in html and "the measured downhole speed is the one classified" in html
    # a log without torque is not estimated: the table's bit speed is the measured one
    doc["estimator"]["model"] = unestimated(result.log).settings.model
    assert bit_speed_label(doc)[1:] == ("bit speed (measured)", "the measured bit speed")
    doc["detector"]["bit_speed_source"] = "estimate"
    assert bit_speed_label(doc)[:2] == ("estimated", "bit speed (estimated)")
