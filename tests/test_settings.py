"""One validated settings object (drillscope.pipeline.settings): Python refuses what the
command line refuses, with the same sentence, and a settings file gives the same settings."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import assert_cli_error

import drillscope
from drillscope.cli import main
from drillscope.detect.windows import DetectorSettings
from drillscope.errors import ParameterError
from drillscope.io.noise import Noise
from drillscope.pipeline.settings import Settings, load_settings

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
LOG = SAMPLES / "stick_slip.csv"

# (command-line options, the same through Python, a word the sentence must hold)
REFUSED = [
    (["--states", "drilling,dancing"], {"states": ("drilling", "dancing")}, "dancing is not a rig state"),
    (["--states", ","], {"states": ()}, "names none"),
    (["--depth-step", "-1"], {"depth_step": -1.0}, "--depth-step = -1 is impossible"),
    (["--depth-step", "inf"], {"depth_step": float("inf")}, "--depth-step = inf is impossible"),
    (["--start-depth", "-500"], {"start_depth": -500.0}, "--start-depth = -500 is impossible"),
    (["--start-depth", "1e300"], {"start_depth": 1e300}, "--start-depth = 1e+300 is impossible"),
    (["--speed-noise", "-1"], {"noise": Noise(-1.0, 0.0, 0.0)}, "--speed-noise = -1 is impossible"),
    (["--torque-noise", "nan"], {"noise": Noise(0.0, float("nan"), 0.0)}, "--torque-noise = nan is impossible"),
    (["--window", "0"], {"detector": DetectorSettings(window_s=0.0)}, "--window = 0 is impossible"),
    (["--model", "quantum"], {"model": "quantum"}, "--model 'quantum' is unknown"),
    (["--depth", "1000"], {"depth": 1000.0}, "--depth 1000 applies to a string geometry"),
]


@pytest.mark.parametrize("options, python, words", REFUSED, ids=[" ".join(r[0]) for r in REFUSED])
def test_python_refuses_what_the_command_line_refuses_with_the_same_sentence(tmp_path, capsys, options, python,
                                                                             words):
    out = tmp_path / "out"
    assert main(["analyze", str(LOG), "--out", str(out), "--viewer", "none", "-q", *options]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err)
    assert words in err
    assert not out.exists()  # refused before any work
    with pytest.raises(ParameterError) as caught:
        drillscope.analyze(LOG, **python)
    assert str(caught.value) in err  # the same sentence
    with pytest.raises(ParameterError):
        Settings(**python)


def test_settings_are_frozen_and_checked_again_on_replace():
    s = Settings()
    with pytest.raises(AttributeError):
        s.model = "reduced"  # type: ignore[misc]
    assert s.replace(model="reduced").model == "reduced"
    with pytest.raises(ParameterError, match="--depth-step"):
        s.replace(depth_step=0.0)


def test_a_settings_file_gives_what_the_options_give(tmp_path):
    (tmp_path / "settings.toml").write_text('[analysis]\nmodel = "reduced"\ncausal = true\nwindow = 30\n'
                                            'states = "drilling"\ndepth_step = 5\nspeed_noise = 0.01\n')
    from_file = load_settings(tmp_path / "settings.toml")
    from_options = Settings.from_options(model="reduced", causal=True, window=30.0, states="drilling", depth_step=5.0,
                                         speed_noise=0.01)
    assert from_file == from_options
    assert from_file.smoother is False and from_file.detector.window_s == 30.0 and from_file.states == ("drilling",)


@pytest.mark.parametrize("text, words", [
    ('[analysis]\nmodle = "chain"\n', "unknown key 'modle'"),
    ('[analyses]\nmodel = "chain"\n', "one [analysis] table"),
    ('[analysis]\nwindow = "long"\n', "analysis.window = 'long' is not a number"),
    ('[analysis]\nstart_depth = -5\n', "--start-depth = -5 is impossible"),
    ('[analysis]\nspeed_noise = -1\n', "analysis.speed_noise = -1 is impossible"),
])
def test_a_bad_settings_file_is_one_sentence(tmp_path, capsys, text, words):
    path = tmp_path / "settings.toml"
    path.write_text(text)
    with pytest.raises(ParameterError, match=None) as caught:
        load_settings(path)
    assert words in str(caught.value)
    assert main(["analyze", str(LOG), "--settings", str(path), "--out", str(tmp_path / "o"), "-q"]) == 2
    assert words in capsys.readouterr().err


def test_options_on_the_command_line_win_over_the_settings_file(tmp_path):
    (tmp_path / "settings.toml").write_text('[analysis]\nwindow = 30\ndepth_step = 5\n')
    s = Settings.from_options(window=20.0, base=load_settings(tmp_path / "settings.toml"))
    assert s.detector.window_s == 20.0 and s.depth_step == 5.0


def test_the_public_api_reads_and_analyzes(tmp_path):
    log = drillscope.read_log(LOG)
    assert len(log) == 3001 and "surface_torque" in log
    result = drillscope.analyze(log, drillscope.Settings(detector=DetectorSettings(window_s=30.0)))
    doc = drillscope.summary(result)
    assert doc["detector"]["window_s"] == 30.0
    assert doc["overall"]["severity"] in ("severe", "critical")  # the sample is stick-slip throughout
    # from a path, with keywords, the same as from the log with the settings
    again = drillscope.summary(drillscope.analyze(LOG, detector=DetectorSettings(window_s=30.0)))
    assert again["windows"] == doc["windows"]


def test_analyze_help_groups_its_options_by_stage(capsys):
    assert main(["analyze", "--help"]) == 0
    out = capsys.readouterr().out
    headings = [line[:-1] for line in out.splitlines() if line.endswith(":") and not line.startswith(" ")]
    assert headings == ["Arguments", "Input", "String and estimator", "Detection", "Rig and depth", "Outputs",
                        "Viewer", "Scale", "Options"]
    block = out[out.index("Detection:"):out.index("Rig and depth:")]
    assert "--window" in block and "--detector" in block and "--states" not in block
