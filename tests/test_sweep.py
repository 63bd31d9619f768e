"""Simulator sweeps: spec files and their errors, the stick-slip map against direct runs,
failed points, serial against parallel and Dask, atomic output."""

from __future__ import annotations

import json
import logging
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import assert_one_sentence

from drillscope.detect.metrics import classify_bit_speed
from drillscope.detect.windows import DetectorSettings, dominant_period, natural_period, severity_of, stick_speed
from drillscope.errors import FormatError, ScenarioError
from drillscope.pipeline import sweepmap, sweeprun
from drillscope.pipeline.sweepmap import map_figure
from drillscope.pipeline.sweeprun import run_sweep, write_sweep
from drillscope.sim.integrate import initial_state
from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate
from drillscope.sim.sweep import SweepSpec, load_sweep, point_scenario

#: the small map: 150 s runs from rest (as the pi preset), classified over the last 60 s
SETPOINTS = [5.0, 12.0, 30.0]  # rad/s
WOBS = [1.0e5, 4.0e5]  # N


@pytest.fixture(scope="module")
def small_spec() -> SweepSpec:
    return SweepSpec(load_preset("pi").with_(output_rate=20.0), {"setpoint": SETPOINTS, "wob": WOBS})


@pytest.fixture(scope="module")
def small_serial(small_spec):
    return run_sweep(small_spec, jobs=1)


def _write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# spec files


def test_spec_file_axes_defaults_and_units(tmp_path):
    path = _write(tmp_path, 'base = "pi"\n[sweep]\nsetpoint_rpm = [60, 110]\n'
                            'wob = {start = 1e5, stop = 3e5, num = 3}\n')
    spec = load_sweep(path)
    assert list(spec.axes) == ["setpoint", "wob"]  # the file's order: the map's x, then y
    np.testing.assert_allclose(spec.axes["setpoint"], [2 * np.pi, 110 * 2 * np.pi / 60])  # rpm -> rad/s
    np.testing.assert_array_equal(spec.axes["wob"], [1e5, 2e5, 3e5])
    assert spec.shape == (2, 3) and spec.size == 6
    assert spec.skip is None and spec.skip_s == pytest.approx(0.6 * 150.0)  # default: 60 % of the 150 s
    longer = spec.with_(base=spec.base.with_(duration=300.0))
    assert longer.skip_s == pytest.approx(180.0)  # follows the duration
    assert spec.start == "base" and spec.name == "sweep"
    # C order, last axis fastest
    assert spec.point(1) == {"setpoint": pytest.approx(2 * np.pi), "wob": 2e5}
    assert spec.point(5)["wob"] == 3e5 and spec.point(5)["setpoint"] == pytest.approx(11.519173)


def test_spec_file_options_and_base_file(tmp_path):
    _write(tmp_path, '[scenario]\nduration = 80.0\noutput_rate = 50.0\n[controller]\nkind = "pi"\nsetpoint = 9.0\n'
           '[initial]\nstart = "steady"\n', "base.toml")
    path = _write(tmp_path, 'base = "base.toml"\nname = "envelope"\nduration = 40.0\noutput_rate = 10.0\n'
                  'skip = 20.0\n[sweep]\nkp = [600.0, 800.0]\n')
    spec = load_sweep(path)
    assert spec.base.duration == 40.0 and spec.base.output_rate == 10.0 and spec.skip_s == 20.0
    assert spec.name == "envelope" and spec.start == "steady"  # the base file starts steady
    sc = point_scenario(spec, 1)
    assert sc.string.kp == 800.0 and sc.controller.setpoint == 9.0
    np.testing.assert_allclose(sc.state0[4:8], 9.0)  # wound up and turning at the set-point


def test_steady_start_follows_each_point_setpoint(tmp_path):
    spec = load_sweep(_write(tmp_path, 'base = "smooth"\n[sweep]\nsetpoint = [8.0, 20.0]\n'))
    assert spec.start == "steady"  # the smooth preset starts steady
    for i, v in enumerate([8.0, 20.0]):
        np.testing.assert_allclose(point_scenario(spec, i).state0[4:8], v)
    rest = spec.with_(start="rest")
    np.testing.assert_array_equal(point_scenario(rest, 1).state0, initial_state())
    pi = SweepSpec(load_preset("pi"), {"wob": [2e5]})
    assert point_scenario(pi, 0).state0 == load_preset("pi").state0  # "base" keeps it


#: a sweep file's text -> a fragment its one-sentence error must hold
BAD_SPECS = {
    'base = "pi"\n[sweep]\nspeed = [1.0, 2.0]\n': "[sweep] speed is not a sweep axis",
    'base = "pi"\n[sweep]\nwob = []\n': "[sweep] wob = [] has no values",
    'base = "pi"\n[sweep]\nwob = {start = 1e5, stop = 2e5, num = 0}\n': "num = 0 is impossible",
    'base = "pi"\n[sweep]\nwob = {start = 1e5, stop = 2e5, num = 2.5}\n': "num = 2.5 is impossible",
    'base = "pi"\n[sweep]\nwob = {start = 3e5, stop = 2e5, num = 4}\n': "stop = 200000 is not above start",
    'base = "pi"\n[sweep]\nwob = {start = 1e5, num = 4}\n': "has no stop",
    'base = "pi"\n[sweep]\nwob = {start = 1e5, stop = 2e5, num = 4, step = 1}\n': "has unknown key 'step'",
    'base = "pi"\n[sweep]\nwob = [3e5, 2e5]\n': "values must increase",
    'base = "pi"\n[sweep]\nwob = [1e5, "heavy"]\n': "holds 'heavy', which is not a finite number",
    'base = "pi"\n[sweep]\nwob = 2e5\n': "is not an axis",
    'base = "pi"\n[sweep]\nwob = [-1e5, 2e5]\n': "wob = -100000 is impossible",
    'base = "pi"\n[sweep]\nsetpoint = [0.0, 5.0]\n': "setpoint = 0 is impossible",
    'base = "pi"\n[sweep]\nsetpoint = [5.0]\nsetpoint_rpm = [50.0]\n': "both setpoint and setpoint_rpm",
    'base = "pi"\n[sweep]\nwob = [1e5]\nkp = [700.0]\ncb = [100.0]\nmu_w = [0.1]\n': "a sweep has at most 3",
    'base = "pi"\n[sweep]\nwob = [1e5]\nkp = [700.0]\ncb = {start = 10, stop = 200, num = 13}\n': "at most 12",
    'base = "pi"\n[sweep]\n': "[sweep] has no axis",
    'base = "drilling"\n[sweep]\nwob = [1e5]\n': "base = 'drilling' is neither a preset",
    'base = "missing.toml"\n[sweep]\nwob = [1e5]\n': "base = 'missing.toml' names no file",
    '[sweep]\nwob = [1e5]\n': "has no base scenario",
    'base = "pi"\nwob = [1e5]\n': "axis 'wob' stands outside [sweep]",
    'base = "pi"\nwindow = 3\n[sweep]\nwob = [1e5]\n': "unknown key 'window'",
    'base = "pi"\n[options]\nskip = 3\n': "unknown table [options]",
    'base = "pi"\nskip = 150.0\n[sweep]\nwob = [1e5]\n': "skip = 150 s leaves 0 s",
    'base = "pi"\nskip = -1.0\n[sweep]\nwob = [1e5]\n': "skip = -1.0 is impossible",
    'base = "pi"\nduration = 0\n[sweep]\nwob = [1e5]\n': "duration = 0 is impossible",
    'base = "pi"\nstart = "moving"\n[sweep]\nwob = [1e5]\n': "start = 'moving' is unknown",
    'base = "open.toml"\n[sweep]\nsetpoint = [5.0]\n': "needs a set-point",
    'base = "pi"\n[sweep\n': "not valid TOML",
}


@pytest.mark.parametrize("text", sorted(BAD_SPECS), ids=lambda t: BAD_SPECS[t])
def test_bad_spec_one_sentence(text, tmp_path):
    _write(tmp_path, '[scenario]\nduration = 10.0\n[controller]\nkind = "open"\ntorque = 1e4\n', "open.toml")
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    message = str(info.value)
    assert BAD_SPECS[text] in message, message
    assert_one_sentence(message, path)


def test_api_spec_is_validated():
    with pytest.raises(ScenarioError, match=r"^sweep: \[sweep\] rpm is not a sweep axis"):
        SweepSpec(load_preset("pi"), {"rpm": [100.0]})
    with pytest.raises(ScenarioError, match="values must increase"):
        SweepSpec(load_preset("pi"), {"wob": [2e5, 2e5]})
    with pytest.raises(ScenarioError, match="is not a flat list"):
        SweepSpec(load_preset("pi"), {"wob": [[1e5, 2e5]]})


# ---------------------------------------------------------------------------------------------
# the map


def test_classify_bit_speed_on_known_signals():
    t = np.arange(0.0, 60.0, 0.01)
    steady = classify_bit_speed(t, np.full(t.size, 11.6))
    assert steady["severity"] == "none" and steady["ssi"] == 0.0 and steady["period_s"] is None
    assert steady["stick_fraction"] == 0.0
    # 12 s cycles: stuck (0 rad/s) for 3 s, then a 9 s half-sine slip to 30 rad/s
    phase = t % 12.0
    slip = np.where(phase < 3.0, 0.0, 30.0 * np.sin(np.pi * (phase - 3.0) / 9.0))
    c = classify_bit_speed(t, slip, np.full(t.size, 15.0))
    mean = slip.mean()
    assert c["ssi"] == pytest.approx(30.0 / (2 * mean))
    assert c["severity"] == severity_of(c["ssi"], DetectorSettings().thresholds) == "severe"  # 30 / (2 · 14.3)
    assert c["period_s"] == pytest.approx(12.0, rel=0.01)
    assert c["stick_fraction"] == pytest.approx(np.mean(slip < 1.5))  # a tenth of the 15 rad/s surface speed
    assert c["max_surface_ratio"] == pytest.approx(2.0)
    assert classify_bit_speed(t, np.zeros(t.size))["ssi"] == math.inf  # a bit that never turns


def test_small_map_matches_direct_runs(small_spec, small_serial):
    """Each point equals the pi preset simulated by hand at that set-point and WOB, classified
    over the same span with the detector's own functions."""
    table = small_serial.table
    assert len(table) == 6 and small_serial.failed == 0
    base = load_preset("pi").with_(output_rate=20.0)
    settings = DetectorSettings()
    for i, row in table.iterrows():
        sc = base.with_(controller=replace(base.controller, setpoint=row.setpoint),
                        string=base.string.updated(wob=row.wob))
        tr = simulate(sc).trajectory
        keep = tr.t >= 90.0
        x = tr.states[keep, 7]
        ssi = (x.max() - x.min()) / (2 * x.mean())
        assert row.ssi == pytest.approx(ssi, rel=1e-12)
        assert row.severity == severity_of(ssi, settings.thresholds)
        expected = dominant_period(tr.t[keep], x) if row.severity != "none" else None
        assert (math.isnan(row.period_s) and expected is None) or row.period_s == pytest.approx(expected)
        surface = tr.states[keep, 4].mean()  # stuck below a share of the mean surface speed (detect.stick_speed)
        assert row.stick_fraction == pytest.approx(np.mean(x < stick_speed(settings, surface)))
        assert row.natural_period_s == pytest.approx(natural_period(sc.string))
    sev = small_serial.grid("severity")  # [setpoint, wob]
    # low set-point: the bit sticks and slips at either WOB (the pi case is severe at 11.6 rad/s, 300 kN)
    assert _at_least("severe", sev[0, 0]) and _at_least("severe", sev[0, 1])
    assert small_serial.grid("stick_fraction")[0].min() > 0.2
    # 12 rad/s: smooth at 100 kN, stick-slip at 400 kN (the boundary rises with WOB)
    assert sev[1, 0] == "none" and _at_least("moderate", sev[1, 1])
    # 30 rad/s: no stick-slip at either WOB
    assert list(sev[2]) == ["none", "none"]
    periods = small_serial.grid("period_s")
    assert 13.6 < periods[1, 1] < 20.0  # longer than the first natural period, as in the pi case


def _at_least(level: str, severity: str) -> bool:
    from drillscope.detect.windows import SEVERITIES

    return SEVERITIES.index(severity) >= SEVERITIES.index(level)


def test_parallel_equals_serial(small_spec, small_serial):
    done = []
    parallel = run_sweep(small_spec, jobs=2, on_done=done.append)
    pd.testing.assert_frame_equal(parallel.table, small_serial.table)
    assert sorted(o.index for o in done) == list(range(6)) and parallel.workers == "2 local processes"


def test_dask_cluster_equals_serial():
    distributed = pytest.importorskip("distributed")
    spec = SweepSpec(load_preset("pi").with_(duration=40.0, output_rate=10.0), {"setpoint": [5.0, 30.0], "wob": [2e5]},
                     skip=10.0)
    serial = run_sweep(spec, jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                                  dashboard_address=None) as cluster:
        remote = run_sweep(spec, scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(remote.table, serial.table)
    assert remote.workers == cluster.scheduler_address


def test_failed_point_is_reported_and_counted(tmp_path):
    # Rh = 0.1 m is inside the collar (R = 0.1143 m): that point is impossible, the other runs
    spec = SweepSpec(load_preset("pi").with_(duration=20.0, output_rate=10.0), {"Rh": [0.1, 0.2143]}, skip=5.0)
    result = run_sweep(spec, jobs=1)
    bad, good = result.table.iloc[0], result.table.iloc[1]
    assert result.failed == 1 and result.severity_count()["failed"] == 1
    assert bad.status == "failed" and pd.isna(bad.severity) and math.isnan(bad.ssi) and bad.steps == -1
    assert "point 0 (Rh=0.1)" in bad.error and "not larger than the collar radius" in bad.error
    assert good.status == "ok" and good.error == "" and good.severity in sweepmap.SEVERITY_COLOURS
    doc = result.summary()
    assert doc["failed"] == 1 and doc["rows"][0]["ssi"] is None and doc["rows"][0]["status"] == "failed"
    write_sweep(result, tmp_path / "out")  # the map draws the failed cell
    assert (tmp_path / "out" / "map.png").stat().st_size > 0


def test_simulation_error_is_a_failed_point(monkeypatch):
    import drillscope.sim.simulate

    real = drillscope.sim.simulate.simulate

    def flaky(scenario):
        if scenario.controller.setpoint > 20:
            raise RuntimeError("solver exploded")
        return real(scenario)

    monkeypatch.setattr(drillscope.sim.simulate, "simulate", flaky)
    spec = SweepSpec(load_preset("pi").with_(duration=20.0, output_rate=10.0), {"setpoint": [10.0, 25.0]}, skip=5.0)
    result = run_sweep(spec, jobs=1)
    assert list(result.table.status) == ["ok", "failed"] and result.failed == 1
    assert result.table.error[1].startswith("internal error: RuntimeError: solver exploded")


# ---------------------------------------------------------------------------------------------
# output


def test_write_sweep_files(small_serial, tmp_path):
    out = write_sweep(small_serial, tmp_path / "map")
    assert sorted(p.name for p in out.iterdir()) == sorted([".drillscope-manifest.json", *sweeprun.SWEEP_FILES])
    back = pd.read_csv(out / "sweep.csv", keep_default_na=False, na_values=[""])
    np.testing.assert_allclose(back.ssi, small_serial.table.ssi)
    assert list(back.severity) == list(small_serial.table.severity)
    doc = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert doc["schema"] == "drillscope.sim.sweep/1" and doc["points"] == 6 and doc["failed"] == 0
    assert [a["name"] for a in doc["axes"]] == ["setpoint", "wob"] and doc["axes"][1]["unit"] == "N"
    assert doc["natural_period_s"] == pytest.approx(13.63, abs=0.01) and len(doc["rows"]) == 6
    assert doc["units"]["period_s"] == "s" and doc["skip_s"] == 90.0
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_write_sweep_is_atomic(small_serial, tmp_path, monkeypatch):
    out = tmp_path / "map"
    write_sweep(small_serial, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(FormatError, match="already exists; pass --force"):
        write_sweep(small_serial, out)

    def broken(result):
        raise RuntimeError("disk full")

    monkeypatch.setattr(sweeprun, "map_figure", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        write_sweep(small_serial, out, force=True)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the old results, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map"]  # no temporary folder left
    with pytest.raises(RuntimeError):
        write_sweep(small_serial, tmp_path / "new")
    assert not (tmp_path / "new").exists()
    monkeypatch.undo()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(FormatError, match="holds 'notes.txt', which is not a sweep result"):
        write_sweep(small_serial, out, force=True)
    (out / "notes.txt").unlink()
    write_sweep(small_serial, out, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map"]


def test_map_panels_for_a_third_axis_and_a_single_axis():
    base = load_preset("pi").with_(duration=20.0, output_rate=10.0)
    three = run_sweep(SweepSpec(base, {"setpoint": [6.0, 20.0], "wob": [2e5, 3e5], "kp": [600.0, 700.0, 800.0]},
                                skip=5.0), jobs=1)
    assert three.grid("ssi").shape == (2, 2, 3)
    fig = map_figure(three)
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_title().startswith("kp = ")]
    assert [ax.get_title() for ax in panels] == [f"kp = {v:g} N·m/rad" for v in (600, 700, 800)]
    assert "one panel per drill-pipe torsional stiffness kp" in fig.get_suptitle()
    assert [len(ax.lines) for ax in panels] == [0, 2, 0]  # the base (kp = 700) ringed in its panel only
    one = run_sweep(SweepSpec(base, {"wob": [2e5, 3e5]}, skip=5.0), jobs=1)
    assert one.grid("severity").shape == (2,)
    map_figure(one).savefig(Path("/dev/null"), format="png")

