"""What would have avoided it (issue 29 items 2-5): per-stand advice from the string and the
simulator, checked against the simulator's truth on three wells of different strings (the
`well` preset, a deeper one on 5.5-inch pipe over 8-inch collars and a third on 5-inch pipe
over 6.75-inch collars), the bit's calibration, the honesty rule, and `drillscope advise DIR`
with hostile folders."""

from __future__ import annotations

import copy
import json
import math
import shutil
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from drillscope.cli import main
from drillscope.detect.windows import DetectorSettings
from drillscope.pipeline.advice import (
    ADVISED,
    UNKNOWN_STRING,
    StandString,
    advise,
    agrees,
    determined,
    median_se,
)
from drillscope.pipeline.advisefolder import read_estimates
from drillscope.pipeline.bitcal import calibrate, through_settings
from drillscope.pipeline.pool import run
from drillscope.pipeline.sweeprun import _run_point
from drillscope.report.results import read_summary
from drillscope.sim.controllers import tuned
from drillscope.sim.scenario import Scenario, load_preset, load_scenario
from drillscope.sim.sweep import SweepSpec
from drillscope.string.geometry import load_geometry, reduce
from drillscope.string.modes import natural_period

GEOMETRY = {
    "well": tomli_w.dumps(tomllib.loads((resources.files("drillscope.sim") / "presets" / "well.toml")
                                       .read_text("utf-8"))["geometry"]),  # the preset's own
    "deep": """[rig]
top_drive_inertia = 2900.0
[mud]
density = 1100.0
[bit]
diameter = 0.2445
[[section]]
name = "collars"
length = 180.0
od = 0.2032
id = 0.0714
[[section]]
name = "drill pipe"
od = 0.1397
id = 0.1186
""",
    "mid": """[rig]
top_drive_inertia = 2500.0
[mud]
density = 1200.0
[bit]
diameter = 0.2159
wob = 250000.0
[[section]]
name = "collars"
length = 200.0
od = 0.1714
id = 0.0714
[[section]]
name = "drill pipe"
od = 0.127
id = 0.1086
""",
}

#: Another string: 5.5-inch pipe over 180 m of 8-inch collars, drilled from 3,000 to 4,200 m
#: in three stands of 400 m (first natural periods 5.6 to 7.3 s against the `well`'s 2.4 to 5.1 s).
DEEP = """[scenario]
name = "deep"
output_rate = 50.0
seed = 7
[controller]
kind = "pi"
setpoint = 9.0
kp = 2.0e4
ki = 4.0e3
torque_limit = 1.0e5
[noise]
speed = 0.05236
torque = 500.0
angle = 0.001
hook_load = 2000.0
block_height = 0.02
pump_strokes = 0.02
[schedule]
start_depth = 3000.0
rop = 3.0
stand = 400.0
stands = 3
connection = 20.0
lift = 2.0
[initial]
collar = [0.0, 0.0, 0.0, 0.0]
"""


#: A third string: 5-inch pipe over 200 m of 6.75-inch collars at 250 kN, drilled from 2,000
#: to 4,000 m in five stands at 15 rad/s, whose stick-slip lies in the middle of ``severe`` (SSI about 1.2 to
#: 1.3: the other wells' lie within 0.07 of the 1.5 between severe and critical).
MID = DEEP.replace('name = "deep"', 'name = "mid"').replace("setpoint = 9.0", "setpoint = 15.0").replace(
    "start_depth = 3000.0", "start_depth = 2000.0").replace("stands = 3", "stands = 5")
SCENARIOS = {"deep": DEEP, "mid": MID}


def _scenario_geometry(text: str) -> str:
    """A geometry file's tables as a scenario's ``[geometry]`` tables."""
    return text.replace("[[section]]", "[[geometry.section]]").replace("[rig]", "[geometry.rig]").replace(
        "[mud]", "[geometry.mud]").replace("[bit]", "[geometry.bit]")


def _analysed(tmp: Path, name: str, capsys: pytest.CaptureFixture[str] | None = None) -> dict:
    """Simulate the well (``drillscope simulate``), analyze it with its geometry and
    ``--states drilling``, and advise it (``drillscope advise``)."""
    geometry = tmp / f"{name}_geometry.toml"
    geometry.write_text(GEOMETRY[name])
    log = tmp / f"{name}.csv"
    if name == "well":
        args = ["simulate", "--preset", "well"]
        scenario = load_preset("well")
    else:
        (tmp / f"{name}.toml").write_text(SCENARIOS[name] + _scenario_geometry(GEOMETRY[name]))
        args = ["simulate", str(tmp / f"{name}.toml")]
        scenario = load_scenario(tmp / f"{name}.toml")
    assert main([*args, "--out", str(log), "--viewer", "none", "--quiet"]) == 0
    out = tmp / f"{name}_out"
    assert main(["analyze", str(log), "--string", str(geometry), "--states", "drilling", "--out", str(out),
                 "--no-report", "--viewer", "none", "--quiet"]) == 0
    clean = tmp / f"{name}_clean"
    shutil.copytree(out, clean)  # the analysis before advice, for the honesty tests
    assert main(["advise", str(out), "--string", str(geometry), "--jobs", "2", "--quiet"]) == 0
    return {"scenario": scenario, "out": out, "clean": clean, "geometry": geometry, "doc": read_summary(out)}


@pytest.fixture(scope="module")
def wells(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("advice")
    return {name: _analysed(tmp, name) for name in ("well", "deep", "mid")}


def _truth_task(case: dict, stand: dict) -> tuple[SweepSpec, int, DetectorSettings]:
    """The stand re-simulated at its advised point with the simulator's truth: the scenario's
    geometry at the stand's middle depth, its own friction law and true WOB times the advised
    change, the advised speed and controller, from the scenario's own start (at rest, the collar
    centred as the wells start) at the default tolerance for 20 first
    natural periods (at least 60 s), classified over the second half as a sweep point."""
    sc, a = case["scenario"], stand["advice"]
    depth = 0.5 * (stand["depth_start_m"] + stand["depth_end_m"])
    wob = sc.string.wob * (a["wob_advised_n"] / a["wob_logged_n"] if a["wob_logged_n"] else 1.0)  # unknown: kept
    plant = replace(reduce(sc.geometry, depth).plant, friction=sc.string.friction, wob=wob)
    speed = a["rpm_advised"] * math.pi / 30
    duration = max(60.0, 20 * natural_period(plant))
    base = Scenario(name="truth", duration=duration, output_rate=20.0,
                    controller=tuned(a["controller"] or "pi", plant, speed), string=plant, state0=sc.state0)
    return SweepSpec(base=base, axes={"wob": [wob]}, skip=duration / 2, start="base"), 0, DetectorSettings()


def _advised(case: dict) -> list[dict]:
    return [s for s in case["doc"]["stands"] if s.get("advice") and s["advice"]["reason"] is None]


def test_advice_schema(wells: dict) -> None:
    """Every stick-slip stand carries the advice keys the report reads, exactly; the map is
    one row of SSI and class per WOB over the speeds; advice.csv has a row per such stand."""
    keys = {"rpm_logged", "wob_logged_n", "ssi_predicted_logged", "class_predicted_logged", "class_observed",
            "ssi_observed", "ssi_observed_se", "wob_source",
            "rpm_advised", "wob_advised_n", "ssi_predicted_advised", "class_predicted_advised", "controller",
            "ssi_predicted_controller", "map", "friction", "string_source", "reason"}
    for case in wells.values():
        doc = case["doc"]
        considered = [s for s in doc["stands"] if s.get("advice")]
        assert considered and doc["advice"]["stands_considered"] == len(considered)
        for s in considered:
            a = s["advice"]
            assert set(a) == keys
            if a["map"] is not None:
                assert len(a["map"]["ssi"]) == len(a["map"]["wob_n"]) == len(a["map"]["class"])
                assert all(len(row) == len(a["map"]["rpm"]) for row in a["map"]["ssi"])
        rows = (case["out"] / "advice.csv").read_text().splitlines()
        assert len(rows) == 1 + len(considered)


def _calm_after_advice(case: dict) -> list[bool]:
    """Per advised stand, whether the truth re-simulated at the advised point drills mild or none."""
    advised = _advised(case)
    assert len(advised) >= 2, case["doc"]["advice"]["without_advice"]
    outcomes = run(_run_point, [_truth_task(case, s) for s in advised], jobs=2,
                   preload=("drillscope.pipeline.sweeprun",))
    assert all(o.ok for o in outcomes), [o.error for o in outcomes]
    return [o.value["severity"] in ADVISED for o in outcomes]  # type: ignore[index]


def test_advice_removes_the_stick_slip_on_the_well_preset(wells: dict) -> None:
    """Re-simulated with the truth at the advised point (started as the well starts: at rest,
    the collar centred), at least 90 % of the advised stands drill mild or none (measured: 4 of
    4, SSI 0.004 to 0.009 at 200 rpm and 0.5 or 0.75 of the WOB, and 0.021 with SoftTorque at
    the first stand, whose WOB is not logged: no off-bottom hook load before it)."""
    assert np.mean(_calm_after_advice(wells["well"])) >= 0.9


@pytest.mark.parametrize("name", ["deep", "mid"])
def test_advice_removes_the_stick_slip_on_other_strings(wells: dict, name: str) -> None:
    """The same on the deeper well on 5.5-inch pipe and on the third string (measured: 3 of 3,
    twice the speed and half the WOB, SSI 0.012 and 0.013, and Z-Torque at the first stand,
    0.036; 5 of 5 at twice the speed, SSI 0.001 to 0.004). Without the bit calibrated through the estimator the deeper
    well's advice, 0.75 of the WOB, drilled at SSI 1.05, and with it but without the design
    bit's margin one stand's still did (docs/model.md 20)."""
    assert np.mean(_calm_after_advice(wells[name])) >= 0.9


def test_calibrated_bit_matches_the_truth(wells: dict) -> None:
    """The bit calibrated through the estimator (drillscope.pipeline.bitcal) recovers the
    simulator's Stribeck factor within 5 % at every stand of the three wells (measured 6.78
    to 7.01 against 7.0, the paper's decay kept; the first guess from the fixed levels was 6.1 to 6.6, up to 13 % low
    where the smoother rounds the breakaway peak more on a longer string), with every
    calibration run giving its levels."""
    for case in wells.values():
        truth = case["scenario"].string.friction.alpha1
        fits = [s["advice"]["friction"] for s in case["doc"]["stands"] if s.get("advice") and s["advice"]["friction"]]
        assert fits
        for f in fits:
            assert f["calibrated"] and all(c["static_ratio"] is not None for c in f["calibration"])
            assert abs(f["alpha1"] - truth) <= 0.05 * truth, (f["alpha1_first"], f["alpha1"])
            assert f["alpha2"] == case["scenario"].string.friction.alpha2  # the paper's decay reproduces them


def test_prediction_agrees_with_the_observed_class(wells: dict) -> None:
    """The honesty rule's agreement holds at every stand with a prediction (the predicted
    class equal, or neighbouring with the observed SSI within 10 % or two standard errors of
    the threshold between)."""
    for case in wells.values():
        doc = case["doc"]
        thresholds = tuple(doc["detector"]["thresholds"].values())
        predicted = [s["advice"] for s in doc["stands"] if s.get("advice") and s["advice"]["class_predicted_logged"]]
        assert predicted and all(agrees(a["class_predicted_logged"], a["class_observed"], a["ssi_observed"],
                                        thresholds, a["ssi_observed_se"] or math.inf) for a in predicted)


def _predictions(wells: dict) -> list[dict]:
    return [s["advice"] for case in wells.values() for s in case["doc"]["stands"]
            if s.get("advice") and s["advice"]["class_predicted_logged"]]


def test_predicted_class_matches_the_observed_class(wells: dict) -> None:
    """The issue's figure, on the stands whose observed class the log determines (its median
    SSI more than two standard errors from every threshold): the predicted class at the
    logged point equals the observed one for at least 90 % of them, the three wells together
    (measured: 5 of 5, the third string's). The other wells' stands lie within 0.09 of the 1.5
    between severe and critical with standard errors of 0.02 to 0.08 (4 to 9 windows a
    stand), so their observed class is not determined: the simulator's truth itself, seen
    through the estimator, falls on the other side at one of them (docs/model.md 20); there
    the figure is 6 of 7 (1.45 predicted for 1.51 observed), all agreeing by the honesty rule,
    11 of 12 over every stand (15 of 16 with the independent well's four,
    tests/test_advice_distributed.py)."""
    thresholds = DetectorSettings().thresholds
    clear = [a for a in _predictions(wells)
             if determined(a["ssi_observed"], a["ssi_observed_se"] or math.inf, thresholds)]
    assert len(clear) >= 4
    assert np.mean([a["class_predicted_logged"] == a["class_observed"] for a in clear]) >= 0.9


def test_agrees_closed_form() -> None:
    thresholds = (0.2, 0.5, 1.0, 1.5)
    assert agrees("severe", "severe", 1.2, thresholds)
    assert agrees("severe", "critical", 1.55, thresholds)  # 3 % above 1.5: within 10 %
    assert not agrees("severe", "critical", 1.7, thresholds)  # 13 % above
    assert not agrees("moderate", "critical", 1.51, thresholds)  # two classes apart
    assert not agrees("none", "mild", 0.3, thresholds)  # 50 % above 0.2
    assert agrees("severe", "critical", 1.7, thresholds, se=0.1)  # 0.2 above 1.5: two standard errors
    assert not agrees("severe", "critical", 1.7, thresholds, se=0.09)
    assert determined(1.25, 0.1, thresholds) and not determined(1.45, 0.1, thresholds)
    assert not determined(1.25, math.inf, thresholds)  # one window: nothing determined
    assert not agrees("severe", "critical", 5.0, thresholds, se=math.inf)  # ... and no spread granted


def test_median_se_closed_form() -> None:
    values = np.array([1.0, 2.0, 3.0, 4.0])
    assert median_se(values) == pytest.approx(math.sqrt(math.pi / 2) * np.std(values, ddof=1) / 2)
    assert median_se(np.array([1.0])) == math.inf


def test_no_advice_without_a_known_string(wells: dict) -> None:
    """A string that is not known (a lumped one, not identified): every stick-slip stand says
    why, with no prediction and no advice numbers, and nothing is simulated."""
    case = wells["well"]
    doc = read_summary(case["clean"])
    result = advise(doc, read_estimates(case["clean"]), StandString(None, None, UNKNOWN_STRING))
    entries = [e for e in result["stands"] if e is not None]
    assert entries and result["advice"]["runs"] == 0
    for e in entries:
        assert e["reason"] == UNKNOWN_STRING
        assert e["rpm_advised"] is None and e["ssi_predicted_logged"] is None and e["map"] is None


def test_no_advice_where_the_prediction_disagrees(wells: dict) -> None:
    """The log made to show moderate stick-slip of SSI 0.7 in stand 2 (the simulator predicts
    severe, 1.50): that stand gets no advice numbers and the sentence why; the others keep theirs."""
    case = wells["well"]
    doc = read_summary(case["clean"])
    stand = next(s for s in doc["stands"] if s["stand"] == 2)
    doc = copy.deepcopy(doc)
    for w in doc["windows"]:
        if stand["t_start"] <= 0.5 * (w["t_start"] + w["t_end"]) < stand["t_end"] and w["ssi"] is not None:
            w["ssi"], w["severity"] = 0.7, "moderate"
    string = StandString(load_geometry(case["geometry"]), "geometry")
    result = advise(doc, read_estimates(case["clean"]), string, jobs=2)
    entry = result["stands"][doc["stands"].index(stand)]
    assert entry["class_observed"] == "moderate" and entry["class_predicted_logged"] in ("severe", "critical")
    assert entry["rpm_advised"] is None and entry["wob_advised_n"] is None and entry["controller"] is None
    assert entry["reason"].startswith("The simulator predicts") and "moderate (SSI 0.70)" in entry["reason"]
    assert sum(e is not None and e["reason"] is None for e in result["stands"]) == 3  # stands 1, 3 and 4


def test_advise_refused_over_advice_without_force(wells: dict, capsys: pytest.CaptureFixture[str]) -> None:
    case = wells["deep"]
    before = (case["out"] / "summary.json").read_bytes()
    assert main(["advise", str(case["out"]), "--string", str(case["geometry"])]) == 2
    err = capsys.readouterr().err
    assert "holds advice already; pass --force" in err and len(err.strip().splitlines()) == 1
    assert (case["out"] / "summary.json").read_bytes() == before  # untouched


def _one_sentence(capsys: pytest.CaptureFixture[str], args: list[str], expected: str) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert expected in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_advise_hostile_folders(wells: dict, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A missing folder, a folder without summary.json, a corrupt one, a summary without
    stands and one whose geometry cannot be found: one sentence each, exit 2."""
    _one_sentence(capsys, ["advise", str(tmp_path / "nowhere")], "no such folder")
    empty = tmp_path / "empty"
    empty.mkdir()
    _one_sentence(capsys, ["advise", str(empty)], "holds no summary.json")
    corrupt = tmp_path / "corrupt"
    shutil.copytree(wells["deep"]["clean"], corrupt)
    (corrupt / "summary.json").write_text('{"schema": "drillscope.summary/2", "stands": [')
    _one_sentence(capsys, ["advise", str(corrupt)], "not valid JSON")
    standless = tmp_path / "standless"
    shutil.copytree(wells["deep"]["clean"], standless)
    doc = json.loads((standless / "summary.json").read_text())
    doc["stands"] = []
    (standless / "summary.json").write_text(json.dumps(doc))
    _one_sentence(capsys, ["advise", str(standless)], "has no stands")
    # the geometry the analysis names is not where it was (a path relative to another folder)
    moved = tmp_path / "moved"
    shutil.copytree(wells["deep"]["clean"], moved)
    doc = json.loads((moved / "summary.json").read_text())
    doc["estimator"]["string"] = "elsewhere/deep_geometry.toml"
    (moved / "summary.json").write_text(json.dumps(doc))
    _one_sentence(capsys, ["advise", str(moved)], "give the string's geometry with --string")
    assert "advice" not in json.loads((moved / "summary.json").read_text())  # nothing written


def test_analyze_advise_in_the_same_run(wells: dict, tmp_path: Path) -> None:
    """``analyze --advise`` writes the same advice as ``advise DIR`` afterwards (the
    simulations are deterministic), with advice.csv, in one folder written whole."""
    case = wells["deep"]
    out = tmp_path / "together"
    assert main(["analyze", str(case["out"].parent / "deep.csv"), "--string", str(case["geometry"]), "--states",
                 "drilling", "--advise", "--jobs", "2", "--out", str(out), "--no-report", "--viewer", "none",
                 "--quiet"]) == 0
    doc = read_summary(out)
    assert (out / "advice.csv").read_text() == (case["out"] / "advice.csv").read_text()
    assert [s["advice"] for s in doc["stands"]] == [s["advice"] for s in case["doc"]["stands"]]


def test_calibrate_closed_form() -> None:
    """The calibration's line: runs whose static ratio rises as 0.1 per unit of ``α1`` put the
    log's ratio at its ``α1``, and the WOB factor at the log's dynamic level over the runs'
    there; runs without levels or a line that falls leave the first guess."""
    runs = [(a, {"static_ratio": 0.6 + 0.1 * a, "dynamic_torque": 1000.0 + 10 * a}) for a in (6.0, 7.0, 8.0)]
    alpha, factor, held = calibrate(6.5, runs, 1.3, 1070.0 * 1.02, 7.0)
    assert held and alpha == pytest.approx(7.0) and factor == pytest.approx(1.02)
    assert calibrate(6.5, [(6.0, None), runs[1]], 1.3, 1000.0, 7.0) == (6.5, 1.0, False)
    falling = [(a, {"static_ratio": 2.0 - 0.1 * a, "dynamic_torque": 1000.0}) for a in (6.0, 7.0)]
    assert calibrate(6.5, falling, 1.3, 1000.0, 7.0) == (6.5, 1.0, False)
    assert calibrate(6.5, runs, 9.0, 1000.0, 7.0)[0] == pytest.approx(4.0 * 7.0)  # held within ALPHA1_RANGE
    assert calibrate(6.5, runs, 1.1, 1000.0, 7.0)[0] == pytest.approx(6.0)  # not below the least sticking run
    same = [(0.0, runs[0][1]), (0.0, runs[1][1])]
    assert calibrate(0.0, same, 1.3, 1000.0, 0.0) == (0.0, 1.0, False)  # one α1 only: no line


def test_through_settings_need_the_estimator() -> None:
    """A summary's estimator entry without a model, a positive step or finite noise levels
    gives no calibration settings (the advice then says why)."""
    good = {"model": "chain", "smoother": True, "median_step": 0.01, "measured": ["surface_speed"],
            "noise": {"speed": 0.05, "torque": 500.0, "angle": 0.001}}
    how = through_settings(good, DetectorSettings())
    assert how is not None and not how.angle and how.step == 0.01
    for bad in ({**good, "model": None}, {**good, "median_step": 0.0}, {**good, "median_step": "x"},
                {**good, "median_step": True}, {**good, "noise": [0.1, 500.0, 0.0]}, {**good, "measured": 5},
                {**good, "noise": {"speed": math.nan, "torque": 1.0, "angle": 0.0}}, {}, [], "chain"):
        assert through_settings(bad, DetectorSettings()) is None  # type: ignore[arg-type]


def test_advice_with_an_identified_string(wells: dict, tmp_path: Path) -> None:
    """A lumped string is advised with only where the log's identification determined its
    period: then every stand is simulated with that one string (``string_source``
    ``identify``); with the period undetermined the folder's string is refused in one sentence."""
    from drillscope.errors import ParameterError
    from drillscope.pipeline.advisefolder import folder_string
    from drillscope.string.params import dump_string

    case = wells["well"]
    lumped = tmp_path / "identified.toml"
    dump_string(reduce(load_geometry(case["geometry"]), 2250.0).plant, lumped)  # the string at stand 3's depth
    doc = read_summary(case["clean"])
    doc["identify"] = {"identifiable": True, "determination": {"period": {"determined": True}}}
    string = folder_string(doc, lumped)
    assert string.source == "identify"
    result = advise(doc, read_estimates(case["clean"]), string, jobs=2)
    entries = [e for e in result["stands"] if e is not None and e["class_predicted_logged"]]
    assert entries and all(e["string_source"] == "identify" for e in entries)
    assert result["advice"]["string_source"] == "identify"
    doc["identify"]["determination"]["period"]["determined"] = False
    with pytest.raises(ParameterError, match="did not determine its period"):
        folder_string(doc, lumped)


def test_crafted_summaries_stay_bounded(wells: dict) -> None:
    """A summary whose estimator claims a nanosecond step, or whose stand's windows are a
    nanosecond long, is advised without a run that memory cannot hold: each stand says why
    (the calibration's sample count refused; no window to classify at the logged point)."""
    case = wells["well"]
    doc = read_summary(case["clean"])
    columns = read_estimates(case["clean"])
    string = StandString(load_geometry(case["geometry"]), "geometry")
    fine = copy.deepcopy(doc)
    fine["estimator"]["median_step"] = 1e-9
    result = advise(fine, columns, string, jobs=1)
    entries = [e for e in result["stands"] if e is not None]
    assert entries and result["advice"]["runs"] == 0
    assert all("resample the log to a coarser step" in e["reason"] for e in entries)
    short = copy.deepcopy(doc)
    for w in short["windows"]:
        w["t_end"] = w["t_start"] + 1e-9
    result = advise(short, columns, string, jobs=2)
    entries = [e for e in result["stands"] if e is not None]
    assert entries and all("no window to classify" in e["reason"] and e["rpm_advised"] is None for e in entries)
    assert result["advice"]["runs"] == len(entries) * 6  # five calibration runs and the logged point: no retries


def test_no_advice_from_withheld_windows(wells: dict) -> None:
    """Windows whose class the log withholds (a ``reason``: the string at the wrong depth,
    the model not fitting) show nothing, so no stand is considered from them and nothing is
    simulated (on the real PDC export, whose classes the paper's string withholds, 7 stands
    were considered from such windows before)."""
    case = wells["well"]
    doc = copy.deepcopy(read_summary(case["clean"]))
    assert advise(doc, read_estimates(case["clean"]), StandString(None, None, UNKNOWN_STRING))[
        "advice"]["stands_considered"] >= 3  # in the verdict: considered (no string: nothing run)
    for w in doc["windows"]:
        w["reason"] = "string_depth"
    result = advise(doc, read_estimates(case["clean"]), StandString(load_geometry(case["geometry"]), "geometry"))
    assert result["advice"]["stands_considered"] == 0 and result["advice"]["runs"] == 0
    assert all(e is None for e in result["stands"])
