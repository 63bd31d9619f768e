"""Scenarios and presets: loading, validation, and what each preset must show."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, assert_one_sentence, preset_simulation

from drillscope.cli import main
from drillscope.detect.metrics import swing_index
from drillscope.errors import ScenarioError
from drillscope.sim.controllers import LQG, PI
from drillscope.sim.scenario import load_preset, load_scenario, preset_names, steady_state

BAD = Path(__file__).parent / "data" / "bad_scenarios"

#: broken scenario file -> a fragment its one-sentence error must hold
EXPECTED = {
    "negative_duration": "[scenario] duration = -10 is impossible",
    "missing_duration": "has no duration",
    "unknown_controller": "kind = 'pid' is unknown",
    "key_of_other_controller": "Qc does not apply to a 'pi' controller",
    "collar_outside_hole": "beyond the clearance",
    "short_vector": "speeds must be a list of 4 finite numbers",
    "negative_noise": "[noise] speed = -0.1 is impossible",
    "zero_bit_inertia": "Jb = 0 is impossible",
    "unknown_friction_rule": "rule = 'upper' is unknown",
    "unknown_table": "unknown table [solvers]",
    "duration_not_number": "duration = 'long' is not a finite number",
    "negative_seed": "seed = -1 must be a whole number",
    "broken_toml": "not valid TOML",
    "empty": "has no duration",
    "binary_garbage": "is not UTF-8 text",
    "steady_without_setpoint": "'steady' needs a set-point",
}


def test_corpus_is_complete():
    assert {p.stem for p in BAD.glob("*.toml")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_scenario_one_sentence(name):
    path = BAD / f"{name}.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert EXPECTED[name] in message
    assert_one_sentence(message, path)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_scenario_cli_exit_2(name, tmp_path, capsys):
    out = tmp_path / "out.csv"
    assert main(["simulate", str(BAD / f"{name}.toml"), "--out", str(out)]) == 2
    assert_cli_error(capsys.readouterr().err, BAD / f"{name}.toml")
    assert not out.exists()


def test_presets_present():
    assert {"pi", "lqg", "smooth", "mild"} <= set(preset_names())
    pi, lqg = load_preset("pi"), load_preset("lqg")
    assert isinstance(pi.controller, PI) and isinstance(lqg.controller, LQG)
    assert pi.noise.speed == pytest.approx(0.5 * 2 * np.pi / 60, rel=1e-4)  # 0.5 rpm, 4 digits
    assert pi.noise.torque == 500.0


def test_full_scenario_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        '[scenario]\nname = "x"\nduration = 20.0\noutput_rate = 50.0\nseed = 7\n'
        '[controller]\nkind = "lqg"\nsetpoint = 10.0\nQc = [100, 100, 300, 300]\n'
        "[string]\nwob = 2e5\n[friction]\nnu = 0.5\n"
        '[initial]\ncollar = [0.01, 0.0, 0.0, 0.0]\n[noise]\nspeed = 0.1\n'
        '[solver]\nrtol = 1e-7\nrule = "lower"\ncoupling = "paper"\n'
    )
    sc = load_scenario(path)
    assert sc.name == "x" and sc.duration == 20.0 and sc.output_rate == 50.0 and sc.seed == 7
    assert sc.controller.setpoint == 10.0 and sc.controller.Qc == (100.0, 100.0, 300.0, 300.0)
    assert sc.string.wob == 2e5 and sc.string.friction.nu == 0.5
    assert sc.state0[8] == 0.01 and sc.noise.speed == 0.1
    assert (sc.rtol, sc.rule, sc.coupling) == (1e-7, "lower", "paper")


def test_steady_start_is_an_equilibrium():
    sc = load_preset("smooth")
    sim = preset_simulation("smooth")
    wb = sim.trajectory.states[:, 7]
    assert np.abs(wb - 11.6).max() < 0.05  # no start-up transient
    s = steady_state(sc.string, 11.6)
    assert s[0] > s[1] > s[2] > s[3]  # wound up along the string


def test_smooth_preset_has_no_stick_slip():
    wb = preset_simulation("smooth").trajectory.states[:, 7]
    assert swing_index(wb) < 0.05 and wb.min() > 10.0


def test_mild_preset_oscillates_without_sticking():
    """Every 25 s window has a swing index in the 'mild' band [0.2, 0.5); the bit never
    sticks (measured 0.32 to 0.41, bit above 16 rad/s)."""
    sim = preset_simulation("mild")
    t, wb = sim.trajectory.t, sim.trajectory.states[:, 7]
    for start in range(0, 150, 25):
        window = wb[(t >= start) & (t < start + 25)]
        assert 0.2 <= swing_index(window) < 0.5
    assert wb.min() > 5.0
