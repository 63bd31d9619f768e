"""A scenario cannot declare a torque sub (found in review): the simulator logs the top
drive's own torque, so a ``[geometry.rig] torque_sensor = "string"`` scenario made a log
identical to the drive's, which its own geometry then read as a sub's (measured on the
``well`` preset cut to two stands, 20 Hz: bit-speed RMS 9.3 rad/s against 0.74). The key is
refused in a scenario, in one sentence."""

from __future__ import annotations

from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from drillscope.cli import main
from drillscope.errors import ScenarioError
from drillscope.sim.scenario import scenario_from_dict

PRESET = Path(__file__).resolve().parents[1] / "drillscope" / "sim" / "presets" / "well.toml"


def _doc(sensor: str) -> dict:  # type: ignore[type-arg]
    doc = tomllib.loads(PRESET.read_text())
    doc["geometry"]["rig"]["torque_sensor"] = sensor
    return doc


def test_a_torque_sub_scenario_is_refused() -> None:
    with pytest.raises(ScenarioError, match=r"torque_sensor = 'string': the simulator logs the top drive's own "
                                            r"torque, not a torque sub's; remove torque_sensor"):
        scenario_from_dict(_doc("string"), "well.toml")
    assert scenario_from_dict(_doc("top_drive"), "well.toml").geometry.torque_sensor == "top_drive"


def test_the_cli_says_it_in_one_sentence(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import tomli_w

    path = tmp_path / "sub.toml"
    path.write_bytes(tomli_w.dumps(_doc("string")).encode())
    assert main(["simulate", str(path), "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "remove torque_sensor from the scenario" in err and "Traceback" not in err
