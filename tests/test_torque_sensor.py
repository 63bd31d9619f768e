"""Where the torque is measured (issue 27 item 1): the geometry's ``[rig] torque_sensor``,
read, checked, followed by the estimator's chain and printed by ``drillscope string``.
The estimates against an independent distributed string with either sensor are in
tests/test_distributed.py."""

from __future__ import annotations

import json

import pytest

from drillscope.cli import main
from drillscope.errors import ParameterError
from drillscope.string.geometry import geometry_from_doc, reduce

DOC = {"rig": {"top_drive_inertia": 2900.0}, "mud": {"density": 1200.0}, "bit": {"diameter": 0.2159},
       "section": [{"name": "collars", "length": 230.0, "od": 0.1715, "id": 0.0714},
                   {"name": "drill pipe", "od": 0.127, "id": 0.1086}]}


def _geometry(sensor: str | None):  # type: ignore[no-untyped-def]
    rig = {**DOC["rig"], **({"torque_sensor": sensor} if sensor is not None else {})}
    return geometry_from_doc({**DOC, "rig": rig}, "g.toml")


def test_the_default_is_the_drive_s_own_torque() -> None:
    g = _geometry(None)
    assert g.torque_sensor == "top_drive"
    r = reduce(g, 2000.0)
    assert r.string == r.plant  # the chain the estimator takes is the simulator's
    assert r.string.Jr > 2900.0


def test_a_torque_sub_leaves_the_drive_out_of_the_estimator_s_chain() -> None:
    """``"string"``: ``Jr`` is the string's own top share and ``cr`` is zero in the
    estimator's chain; the plant, the natural periods and everything else are unchanged."""
    drive, sub = reduce(_geometry("top_drive"), 2000.0), reduce(_geometry("string"), 2000.0)
    assert sub.plant == drive.plant
    assert sub.string.Jr == pytest.approx(drive.string.Jr - 2900.0)
    assert 0.0 < sub.string.Jr < 0.1 * drive.string.Jr
    assert sub.string.cr == 0.0 and drive.string.cr > 0.0
    assert (sub.string.kp, sub.string.Jb, sub.string.cp) == (drive.string.kp, drive.string.Jb, drive.string.cp)
    assert list(sub.periods) == list(drive.periods)


@pytest.mark.parametrize("value", ["sub", "", 3, True])
def test_an_unknown_sensor_is_refused_in_one_sentence(value: object) -> None:
    with pytest.raises(ParameterError, match=r"g\.toml: \[rig\] torque_sensor = .* is unknown; write \"top_drive\""):
        geometry_from_doc({**DOC, "rig": {**DOC["rig"], "torque_sensor": value}}, "g.toml")


def test_the_unknown_key_message_names_the_sensor() -> None:
    with pytest.raises(ParameterError, match="use one of top_drive_inertia, top_drive_damping, torque_sensor"):
        geometry_from_doc({**DOC, "rig": {**DOC["rig"], "sensor": "string"}}, "g.toml")


def test_drillscope_string_prints_the_sensor(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "g.toml"
    path.write_text('[rig]\ntop_drive_inertia = 2900.0\ntorque_sensor = "string"\n[mud]\ndensity = 1200.0\n'
                    '[bit]\ndiameter = 0.2159\n[[section]]\nlength = 230.0\nod = 0.1715\nid = 0.0714\n'
                    '[[section]]\nod = 0.127\nid = 0.1086\n', encoding="utf-8")
    assert main(["string", str(path), "--depth", "2000"]) == 0
    assert "torque sensor: a torque sub at the top of the string" in capsys.readouterr().out
    assert main(["string", str(path), "--depth", "2000", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["torque_sensor"] == "string" and doc["depths"][0]["string"]["cr"] == 0.0


def test_a_sensor_in_a_lumped_file_is_sent_to_a_geometry_s_rig(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from drillscope.string.geometry import load_string_or_geometry

    path = tmp_path / "lumped.toml"
    path.write_text('torque_sensor = "string"\n[string]\nJr = 900.0\n', encoding="utf-8")
    with pytest.raises(ParameterError, match=r"'torque_sensor' stands outside any table; put it under a geometry's "
                                             r"\[rig\]"):
        load_string_or_geometry(path)
