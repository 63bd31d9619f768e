"""The estimator follows the bit depth: the `well` preset (simulated truth), depth segments,
stops, and the command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillscope.cli import main
from drillscope.errors import ParameterError
from drillscope.estimation.estimator import depth_segments, estimate, estimate_along_depth, stop_runs
from drillscope.estimation.fit import fit_statistics
from drillscope.pipeline.analysis import analyze, summary
from drillscope.pipeline.validation import Tolerances, _surface_log, validate_scenario
from drillscope.report.results import read_summary
from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate
from drillscope.string.geometry import reduce
from drillscope.string.params import PAPER_STRING


@pytest.fixture(scope="module")
def well():  # type: ignore[no-untyped-def]
    scenario = load_preset("well")
    return scenario, simulate(scenario).log()


@pytest.fixture(scope="module")
def tracked(well):  # type: ignore[no-untyped-def]
    scenario, log = well
    return validate_scenario(scenario, sim_log=log)


def test_well_preset_drills_from_1000_to_3000_m(well) -> None:  # type: ignore[no-untyped-def]
    scenario, log = well
    assert log["hole_depth"][0] == pytest.approx(1000.0) and log["hole_depth"][-1] == pytest.approx(3000.0, rel=1e-6)
    assert np.all(np.diff(log["hole_depth"]) >= -1e-9)  # the hole never gets shallower
    lifted = log["hole_depth"] - log["bit_depth"]
    assert set(np.round(np.unique(lifted), 6)) == {0.0, 2.0}  # on bottom, or 2 m off at connections
    # rotation stops at the connections: the top drive is held
    for a, b, drilling in scenario.schedule.phases():
        if not drilling:
            inside = (log.time > a + 0.5) & (log.time < b)
            assert np.abs(log["truth_surface_speed"][inside]).max() < 1e-3


def test_well_must_show(tracked) -> None:  # type: ignore[no-untyped-def]
    """The issue's bounds on the `well` preset: every eligible window's class right, the
    period of each quarter stand within 5 %, the bit-speed RMS error of each stand at most
    10 % of its mean bit speed (measured 5.7 to 6.4 %, periods within 0.22 %)."""
    r = tracked
    assert r["ok"], r["passed"]
    assert r["class_agreement"] == 1.0 and r["eligible_windows"] >= 8
    assert len(r["stages"]) == 4
    for stage in r["stages"]:
        assert stage["rms_share"] <= 0.10
        assert stage["period_error"] <= 0.05
        assert len(stage["periods_s"]) >= 3
    periods = [np.median(s["periods_s"]) for s in r["stages"]]
    assert periods == sorted(periods)  # the period grows with depth (4.0 to 7.6 s)


def test_well_every_window_class_without_margin(well) -> None:  # type: ignore[no-untyped-def]
    """The issue asks for every window's class, not only those 10 % from a threshold: with
    no margin all 31 classified windows of the `well` preset get the true class (measured;
    the SSI within 2.8 %). With the equal-compliance reduction 2 of 29 did not (true 1.47
    and 1.49 called 1.50 and 1.51)."""
    scenario, log = well
    r = validate_scenario(scenario, sim_log=log, tolerances=Tolerances(margin=0.0))
    assert r["eligible_windows"] >= 25
    assert r["class_agreement"] == 1.0


def test_depth_tracking_joins_the_innovations(well, tracked) -> None:  # type: ignore[no-untyped-def]
    """Each stretch's own normalised innovations are joined into one row per measured
    channel, so the model-fit check runs on geometry strings (it was missing: no
    innovations). On the `well` preset (57 stretches, six restarts at stops) the fit is
    consistent: coverage 94.6 % (a normal variable's 95.4 %; the fit's own bounds are
    90-99 %), lag-one autocorrelation 0.08."""
    scenario, sim_log = well
    log = _surface_log(sim_log, 30.0)
    est = estimate_along_depth(log, scenario.geometry)
    assert len(est.segments) > 10
    assert est.innovations.shape == (len(est.settings.measured), len(log))
    assert np.isfinite(est.innovations).all()  # every sample measured: every innovation present
    fit = fit_statistics(est.innovations, est.settings.measured)
    assert fit["consistent"] and 0.93 <= fit["coverage"]["surface_speed"] <= 0.97
    assert tracked["model_fit_consistent"] is True  # the analysis reports the fit


def test_paper_string_misses_on_the_well(well, tracked) -> None:  # type: ignore[no-untyped-def]
    """The same log with the paper's string: the bit speed is far off (measured: stand RMS
    errors of 63, 44, 31 and 25 rad/s, 2.5 to 6.1 times the mean bit speed, against 0.6 to
    0.67 rad/s with the geometry) and 60 % of the eligible windows get the wrong class."""
    scenario, log = well
    paper = validate_scenario(scenario, sim_log=log, string=PAPER_STRING)
    assert not paper["ok"]
    worst_geometry = tracked["stage_rms_share"]
    assert paper["stage_rms_share"] > 5 * worst_geometry
    assert min(s["rms_share"] for s in paper["stages"]) > 0.5
    assert paper["class_agreement"] < 0.8


def test_windows_carry_depth_and_natural_period(well) -> None:  # type: ignore[no-untyped-def]
    scenario, sim_log = well
    log = _surface_log(sim_log, 30.0)
    doc = summary(analyze(log, scenario.geometry))
    windows = doc["windows"]
    assert all(w["depth_m"] is not None and w["natural_period_s"] > 0 for w in windows)
    # each window's natural period is its string's: rising with depth, 2.6 s to 5.5 s
    deep = [w for w in windows if w["depth_m"] > 2900]
    shallow = [w for w in windows if w["depth_m"] < 1200]
    assert deep and shallow and min(w["natural_period_s"] for w in deep) > max(w["natural_period_s"] for w in shallow)
    for w in windows:
        assert w["natural_period_s"] == pytest.approx(reduce(scenario.geometry, w["depth_m"]).periods[0], rel=0.03)
    segments = doc["estimator"]["depth_segments"]
    assert len(segments) > 20
    assert doc["estimator"]["counts"]["restarts_at_stops"] == 6  # both ends of three connections
    # no connection is called stick-slip
    for a, b, drilling in scenario.schedule.phases():
        if not drilling:
            over = [w for w in windows if w["t_start"] < b - 30.0 and w["t_end"] > a - 30.0]
            assert over and all(w["severity"] == "stopped" for w in over)


def test_constant_depth_is_the_fixed_string(well) -> None:  # type: ignore[no-untyped-def]
    scenario, sim_log = well
    log = _surface_log(sim_log, 30.0)
    keep = log.time < 100.0  # the first stand only: no stop
    part = type(log)(time=log.time[keep], channels={r: type(c)(c.values[keep], c.unit, c.source_name, c.source_unit)
                                                     for r, c in log.channels.items()
                                                     if r in ("surface_speed", "surface_torque")})
    fixed = estimate(part, reduce(scenario.geometry, 1500.0).string)
    tracked = estimate_along_depth(part, scenario.geometry, depth=1500.0)
    assert len(tracked.segments) == 1 and tracked.segments[0].depth_m == 1500.0
    # the same path with the same noise levels: equal to rounding
    np.testing.assert_allclose(tracked["bit_speed"], fixed["bit_speed"], rtol=0, atol=1e-9)
    assert tracked.counts == {**fixed.counts, "restarts_at_stops": 0}


def test_depth_segments_step_and_minimum() -> None:
    t = np.arange(0.0, 100.0, 0.1)
    depth = 1000.0 + t  # 10 m/s
    runs = depth_segments(t, depth, step=0.01, min_duration=0.5)
    # a new string each time the bit moved 1 % of the depth (10 m at first: about 1 s)
    assert runs[0][0] == 0 and runs[-1][1] == t.size
    assert all(b == c for (_, b, _), (c, _, _) in zip(runs[:-1], runs[1:]))
    for a, b, d in runs[:-1]:
        assert depth[b - 1] - depth[a] <= 0.01 * depth[a] + 1e-9
        assert d == pytest.approx(0.5 * (depth[a] + depth[b - 1]))
    # the minimum duration wins on a fast trip
    assert all(t[b - 1] - t[a] >= 9.9 for a, b, _ in depth_segments(t, depth, step=0.01, min_duration=10.0)[:-1])
    assert depth_segments(t, np.full(t.size, 2000.0)) == [(0, t.size, 2000.0)]


def test_stop_runs_cut_at_long_stops() -> None:
    t = np.arange(0.0, 60.0, 0.1)
    speed = np.full(t.size, 10.0)
    speed[(t >= 20) & (t < 30)] = 0.0  # a 10 s stop
    speed[(t >= 40) & (t < 42)] = 0.0  # 2 s: shorter than the restart gap
    runs = stop_runs(t, speed, 5.0)
    assert [(t[a], t[b - 1]) for a, b in runs] == [(0.0, pytest.approx(19.9)), (20.0, pytest.approx(29.9)),
                                                   (30.0, pytest.approx(59.9))]
    assert stop_runs(t, None, 5.0) == [(0, t.size)]


def test_geometry_needs_a_depth(well, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    scenario, sim_log = well
    log = _surface_log(sim_log, 30.0)
    del log.channels["bit_depth"], log.channels["hole_depth"]
    with pytest.raises(ParameterError, match="needs the bit depth") as err:
        analyze(log, scenario.geometry)
    assert "--depth M" in str(err.value)
    with pytest.raises(ParameterError, match="applies to a string geometry"):
        analyze(log, PAPER_STRING, depth=1000.0)


def test_cli_analyze_with_geometry_and_depth(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    geometry = tmp_path / "geometry.toml"
    geometry.write_text(Path(__file__).resolve().parent.joinpath("test_geometry.py").read_text()
                        .split('WELL = """')[1].split('"""')[0])
    out = tmp_path / "sim"
    out.mkdir()
    assert main(["simulate", "--preset", "pi", "--duration", "60", "--out", str(out / "pi.csv"), "--viewer", "none",
                 "--quiet"]) == 0, capsys.readouterr().err
    capsys.readouterr()
    logs = sorted(out.glob("pi*.csv"))
    assert logs
    res = tmp_path / "res"
    code = main(["analyze", str(logs[0]), "--string", str(geometry), "--depth", "2000", "--out", str(res),
                 "--no-report", "--viewer", "none", "--quiet"])
    assert code == 0, capsys.readouterr().err
    doc = read_summary(res)
    assert {w["depth_m"] for w in doc["windows"]} == {2000.0}
    natural = doc["windows"][0]["natural_period_s"]
    assert natural == pytest.approx(4.06, abs=0.05) and natural == doc["natural_period_s"]
    assert main(["analyze", str(logs[0]), "--depth", "2000", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "applies to a string geometry" in capsys.readouterr().err
    assert main(["analyze", str(logs[0]), "--string", str(geometry), "--depth", "100", "--out", str(tmp_path / "y"),
                 "--quiet"]) == 2
    assert "not below the 230 m" in capsys.readouterr().err
