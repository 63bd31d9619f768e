"""Windows that follow the string (issue 27, item 2): along a geometry's bit depth each stage
gets windows of three of its own stick-slip periods, its own provisional windows and its own
period search (drillscope.detect.windows.plan_stages), on the whole log and in chunks alike.

The log is the independent 180-element distributed string of tests/distributed_string.py,
drilled at 1,200, 1,400 and 3,600 m: stick-slip periods of 2.8, 3.1 and 6.7 s, so the
whole log's median natural period (3.1 s) sized every window at 8.6 s before, and at
3,600 m no window held two cycles (the deep stage's period was found in 1 of 10 windows).
"""

from __future__ import annotations

from typing import Any

import distributed_string as ds
import numpy as np
import pytest
from conftest import assert_same_document

from drillscope.detect.windows import (
    STAGE_RATIO,
    DetectorSettings,
    NaturalPeriods,
    detect,
    plan_stages,
    provisional_edges,
)
from drillscope.io.formats import reader_for
from drillscope.pipeline import steps
from drillscope.pipeline.analysis import analyze
from drillscope.pipeline.run import AnalyzeJob, AnalyzeOptions, analyze_file
from drillscope.pipeline.settings import Settings
from drillscope.report.results import read_summary
from drillscope.string.geometry import load_geometry

#: Bit depths of the drilling stages [m]: the first two within STAGE_RATIO of each other in
#: natural period (one stage), the third 2.2 times longer in period.
STAGES = (1200.0, 1400.0, 3600.0)


@pytest.fixture(scope="module")
def field(tmp_path_factory):  # type: ignore[no-untyped-def]
    """The distributed string drilled at :data:`STAGES` (406 s at 100 Hz, two connections),
    read back from its rig CSV, with its geometry file and the true bit speed."""
    folder = tmp_path_factory.mktemp("depth_windows")
    csv, geometry = folder / "staged_well.csv", folder / "string.toml"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ds, "STAGES", STAGES)
        csv.write_text(ds.field_csv(ds.simulate(seed=27)), encoding="utf-8")
        phases = [p for p in ds.schedule() if p.kind == "drill"]
        holds = [p for p in ds.schedule() if p.kind == "hold"]
    geometry.write_text(ds.geometry_toml(), encoding="utf-8")
    log = reader_for(csv).read(csv)
    true = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=5) * 2 * np.pi / 60  # rpm -> rad/s
    return {"log": log, "true": true, "geometry": load_geometry(geometry), "csv": csv, "geometry_path": geometry,
            "phases": phases, "holds": holds}


def _true_period(t: np.ndarray, true: np.ndarray, t0: float, t1: float) -> float:
    """The true stick-slip period [s] of a drilling stage: the median time between the bit's
    breakaways (the true bit speed leaving an exact zero), from 10 s into the stage on (the
    first cycles after the set-down are the wind-up's). A breakaway less than 1 s after the
    last one counted is the same cycle's: at 1,200 m the bit sticks again for a quarter of a
    second just after breaking free."""
    m = (t >= t0 + 10.0) & (t < t1)
    stuck = true[m] == 0.0
    kept: list[float] = []
    for x in t[m][1:][stuck[:-1] & ~stuck[1:]]:
        if not kept or x - kept[-1] >= 1.0:
            kept.append(float(x))
    return float(np.median(np.diff(kept)))


def _stage_windows(det: Any, t0: float, t1: float) -> list[dict[str, Any]]:
    """The stick-slip windows lying wholly in the drilling stage ``[t0, t1)`` [s]."""
    return [w for w in det.windows if w["t_start"] >= t0 and w["t_end"] <= t1 + 1e-9
            and w["severity"] in ("mild", "moderate", "severe", "critical")]


def _stages(field: dict[str, Any], result: Any) -> list[dict[str, Any]]:
    t = field["log"].time
    out = []
    for p in field["phases"]:
        windows = _stage_windows(result.detection, p.t0, p.t1)
        periods = [w["period_s"] for w in windows if w["period_s"] is not None]
        out.append({"depth": p.depth0, "true": _true_period(t, field["true"], p.t0, p.t1), "windows": windows,
                    "periods": periods})
    return out


@pytest.fixture(scope="module")
def staged(field):  # type: ignore[no-untyped-def]
    return analyze(field["log"], field["geometry"], use_downhole=False, string_source="test")


def test_the_staged_log_sticks_and_slips_with_periods_apart(field) -> None:  # type: ignore[no-untyped-def]
    """The log exercises what the test claims: the bit sticks in every stage, and the deep
    stage's true period is more than twice the shallow ones' (2.9, 3.2 and 6.8 s)."""
    t, true = field["log"].time, field["true"]
    periods = [_true_period(t, true, p.t0, p.t1) for p in field["phases"]]
    for p in field["phases"]:
        m = (t >= p.t0) & (t < p.t1)
        assert np.mean(true[m] == 0.0) > 0.1
    assert 2.0 < periods[2] / periods[0] < 2.6, periods


def test_every_stage_has_windows_of_its_own_period(field, staged) -> None:  # type: ignore[no-untyped-def]
    """Every drilling stage with stick-slip: at least three stick-slip windows, each holding
    at least two of the stage's true periods (measured: 3.0, 2.7 and 3.0), a period found in
    nine tenths of them (measured: all; before stages none of the 11 at 3,600 m), and the
    stage's median found period within 3 % of its true one (measured −1.6, −1.6 and −0.6 %).
    The 3 %: the estimated period against the truth's on this string was within 2.6 % in
    the worst quarter stand (docs/model.md, 16); the truth here is the median time between
    breakaways, whose cycles alternate by ±7 % at 1,200 m (the bit re-sticks just after
    breaking free), and a stage's true period drifts by about 1 % as the bit drills its 44 m."""
    for stage in _stages(field, staged):
        windows, true = stage["windows"], stage["true"]
        assert len(windows) >= 3, stage["depth"]
        for w in windows:
            assert w["t_end"] - w["t_start"] >= 2.0 * true, (stage["depth"], w, true)
        assert len(stage["periods"]) >= 0.9 * len(windows), (stage["depth"], len(stage["periods"]), len(windows))
        assert np.median(stage["periods"]) == pytest.approx(true, rel=0.03), (stage["depth"], stage["periods"])


def test_the_stages_follow_the_string(field, staged) -> None:  # type: ignore[no-untyped-def]
    """Two stages (1,200 and 1,400 m lie within STAGE_RATIO in natural period), cut in the
    middle of the connection's stop, each with its own natural period and a window length
    of three of its provisional periods; the detection reports each stage's period."""
    det = staged.detection
    assert len(det.stages) == 2
    shallow, deep = det.stages
    hold = field["holds"][1]  # the top drive held while the string is run from 1,444 to 3,600 m
    assert hold.t0 < shallow["t_end"] == deep["t_start"] < hold.t1
    assert deep["natural_period_s"] > 2.0 * shallow["natural_period_s"]
    for stage in det.stages:
        assert stage["window_s"] == pytest.approx(3.0 * stage["provisional_period_s"])
        assert stage["period_s"] is not None
    assert det.window_s in (shallow["window_s"], deep["window_s"])


def test_one_period_for_the_whole_log_misses_the_deep_stage(field, staged, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """What the stages fix (the test can fail): with the whole log's median natural period
    (the detection before stages) the windows are 8.6 s long everywhere and at 3,600 m hold
    fewer than two cycles, so most find no period there."""
    monkeypatch.setattr(steps, "natural_periods_of", lambda string, segments, stops=None:
                        steps.segments_natural_period(segments))
    before = analyze(field["log"], field["geometry"], use_downhole=False, string_source="test")
    assert not before.detection.stages
    deep = _stages(field, before)[2]
    assert all(w["t_end"] - w["t_start"] < 2.0 * deep["true"] for w in deep["windows"])
    assert len(deep["periods"]) < 0.5 * len(deep["windows"])
    assert len(_stages(field, staged)[2]["periods"]) > len(deep["periods"])


def test_the_chunked_path_detects_the_stages_alike(field, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The chunked path calls the same stage rule: the same windows (each stage's own
    length), periods and figures as the whole log (to the chunks' rounding, as
    tests/test_longlog_depth.py)."""
    outs = {}
    for chunk in (0.0, 120.0):
        out = tmp_path / f"out-{chunk:g}"
        options = AnalyzeOptions(Settings(string=field["geometry"], string_source="test", use_downhole=False),
                                 chunk=chunk, report=False, viewer="none")
        analyze_file(AnalyzeJob(field["csv"], out, options=options, source=str(field["csv"])))
        outs[chunk] = out
    a, b = (read_summary(outs[c]) for c in (0.0, 120.0))
    assert any(h.startswith("analysed in") and "chunks" in h for h in b["history"]), b["history"]
    lengths = {round(w["t_end"] - w["t_start"], 6) for w in a["windows"]}
    assert len(lengths) > 2  # the stages' own lengths (and their last windows' remainders)
    # the windows and the detector (the estimator's own figures are tests/test_longlog_depth.py's)
    keys = ("t_start", "t_end", "natural_period_s", "severity", "period_s", "torque_period_s")
    assert_same_document([{k: w[k] for k in keys} for w in a["windows"]],
                         [{k: w[k] for k in keys} for w in b["windows"]], 1e-6, 1e-12, "windows")
    assert_same_document(a["detector"], b["detector"], 1e-6, 1e-12, "detector")
    # summary.json lists the stages, each with its own window length and period
    stages = a["detector"]["stages"]
    assert len(stages) == 2 and stages[0]["window_s"] < stages[1]["window_s"]
    assert all(st["period_s"] is not None and st["windows"] >= 3 for st in stages)
    # the whole log (with the estimator's figures) read alike in chunks: the bit held at zero as well
    assert b["estimator"]["counts"] == a["estimator"]["counts"]
    assert a["estimator"]["counts"]["bit_speed_held"] > 0


def _pieces(periods: list[float], span: float = 100.0) -> NaturalPeriods:
    starts = np.arange(len(periods)) * span
    return NaturalPeriods(starts, np.array(periods, float), float(np.median(periods)))


def test_a_constant_natural_period_is_one_stage() -> None:
    """A lumped string (a constant natural period, or none) makes one stage whose provisional
    windows are the detection's before stages; so does a geometry whose natural period stays
    within STAGE_RATIO (it takes the log's median)."""
    for natural in (13.6, None):
        stages = plan_stages(0.0, 1000.0, natural)
        assert not stages.staged and stages.natural == (natural,)
        assert np.array_equal(stages.provisional, provisional_edges(0.0, 1000.0, natural))
    curve = _pieces([4.0, 4.2, 4.4])
    stages = plan_stages(0.0, 300.0, curve)
    assert not stages.staged and stages.natural == (curve.median,)


def test_stages_are_cut_at_the_stop_with_the_largest_step() -> None:
    """Pieces of 3, 3.3, 5 and 5.4 s: two stages, cut in the middle of the stop between the
    second and third pieces (not at the piece boundary), each within STAGE_RATIO; a stop
    where the period does not step is not cut."""
    curve = _pieces([3.0, 3.3, 5.0, 5.4])
    stops = np.array([[80.0, 100.0], [190.0, 210.0]])  # the second piece's start, the third's
    stages = plan_stages(0.0, 400.0, NaturalPeriods(curve.starts, curve.periods, curve.median, stops))
    assert stages.staged and stages.edges.tolist() == [0.0, 200.0, 400.0]
    assert stages.natural == (3.0, 5.0)  # the lower time-weighted medians
    without = plan_stages(0.0, 400.0, curve)
    assert without.edges.tolist() == [0.0, 200.0, 400.0]  # the largest step between pieces
    for k in range(2):
        inside = stages.provisional[:-1][stages.owner == k]
        assert np.all((inside >= stages.edges[k]) & (inside < stages.edges[k + 1]))


def test_a_short_stage_joins_the_neighbour_nearer_in_period() -> None:
    """A 15 s piece at a depth between (a connection's) is shorter than two windows of its
    own: it joins the neighbour nearer in natural period, and no stage spans more than
    STAGE_RATIO otherwise."""
    starts = np.array([0.0, 100.0, 115.0])
    curve = NaturalPeriods(starts, np.array([2.8, 4.9, 6.4]), 4.9)
    stages = plan_stages(0.0, 250.0, curve)
    assert stages.edges.tolist() == [0.0, 100.0, 250.0]
    assert stages.natural == (2.8, 6.4)
    assert 6.4 / 4.9 < STAGE_RATIO < 4.9 / 2.8


def test_detect_with_one_piece_is_the_constant_natural_period() -> None:
    """A geometry followed along the depth whose string does not change detects exactly as
    the constant natural period (the lumped path)."""
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 300.0, 0.05)
    bit = 10.0 + 9.0 * np.sin(2 * np.pi * t / 5.0) + rng.normal(0.0, 0.2, t.size)
    surface = np.full(t.size, 10.0)
    torque = 8e3 + 2e3 * np.sin(2 * np.pi * t / 5.0 + 1.0)
    settings = DetectorSettings()
    a = detect(t, bit, surface, torque, natural_period_s=4.5, settings=settings)
    b = detect(t, bit, surface, torque, natural_period_s=NaturalPeriods(np.array([0.0]), np.array([4.5]), 4.5),
               settings=settings)
    assert a.windows == b.windows and a.window_s == b.window_s and not b.stages


def test_a_month_of_depth_segments_plans_at_once() -> None:
    """3,000 depth segments (a month drilled from 1,000 m, the period growing 2.5 to 9 s)
    with 500 connections: planned in well under a second (measured 0.02 s), the stages in
    order, each stage's cut at a connection in the stop's middle, each of its provisional
    windows inside it."""
    import time

    rng = np.random.default_rng(27)
    starts = np.concatenate([[0.0], np.cumsum(rng.uniform(30.0, 2000.0, 2999))])
    periods = 2.5 * np.exp(np.cumsum(rng.uniform(0.0, 0.00085, 3000)))
    stops = np.column_stack([starts[5::6], starts[5::6] + 600.0])  # each sixth segment starts a connection
    clock = time.perf_counter()
    stages = plan_stages(0.0, starts[-1] + 1000.0, NaturalPeriods(starts, periods, float(np.median(periods)), stops))
    assert time.perf_counter() - clock < 2.0
    assert stages.staged and np.all(np.diff(stages.edges) > 0)
    middles = set(np.round(stops.mean(axis=1), 6))
    assert all(round(float(e), 6) in middles for e in stages.edges[1:-1])
    assert np.all(np.diff(stages.owner) >= 0)
    for k in range(len(stages.natural)):
        inside = stages.provisional[:-1][stages.owner == k]
        assert np.all((inside >= stages.edges[k]) & (inside < stages.edges[k + 1]))
