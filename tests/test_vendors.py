"""Vendor mnemonic tables: the table that names most channels wins, its ambiguities are
resolved as docs/formats.md says, and the CSV reader reports the table it used."""

from __future__ import annotations

import json

import pytest

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io.mnemonics import _vendor_table, match_columns, match_role, vendor_tables

VOLVE_NAMES = ["Time", "TORQUE_MAX", "TORQUE_MIN", "TORQUE_AVG", "HKLD_MAX", "HKLD_AVG", "WOB_MIN", "WOB_AVG",
               "BIT_RPM_AVG", "MOTOR_RPM", "SURF_RPM", "Depth", "BITDEP", "FLOWOUTPC", "FLOWOUT", "RigActivityCode"]


def test_tables_load():
    assert {t.key for t in vendor_tables()} == {"baker_hughes", "pason", "pdc"}


def test_volve_names_resolved_without_stealing():
    columns, table = match_columns(VOLVE_NAMES)
    assert table == "Baker Hughes (Volve WITSML)"
    named = {role: VOLVE_NAMES[j] for role, j in columns.items()}
    assert named == {"surface_torque": "TORQUE_AVG", "hook_load": "HKLD_AVG", "wob": "WOB_AVG",
                     "surface_speed": "SURF_RPM", "hole_depth": "Depth", "bit_depth": "BITDEP",
                     "flow_out": "FLOWOUT", "rig_activity": "RigActivityCode", "time": "Time"}
    assert "downhole_speed" not in columns  # BIT_RPM_AVG is surface RPM plus a computed motor speed


def test_generic_aliases_still_serve_the_csv_reader():
    assert match_role("DEPTH") == "hole_depth" and match_role("TD_RPM") == "surface_speed"
    columns, table = match_columns(["TIME", "RPM", "TQ", "DEPTH"])
    assert table is None and columns == {"time": 0, "surface_speed": 1, "surface_torque": 2, "hole_depth": 3}


def test_explicit_columns_kept():
    columns, _ = match_columns(VOLVE_NAMES, {"surface_torque": 1})
    assert columns["surface_torque"] == 1 and "surface_torque" in columns


def test_bad_table_refused():
    with pytest.raises(FormatError, match="unknown role 'spin'"):
        _vendor_table("x", {"name": "X", "roles": {"spin": ["A"]}}, "x.toml")
    with pytest.raises(FormatError, match="must be a list of channel names"):
        _vendor_table("x", {"name": "X", "roles": {"wob": "WOB"}}, "x.toml")


def test_pason_csv_export_inspected_without_map(tmp_path, capsys):
    path = tmp_path / "pason.csv"
    path.write_text("YYYY/MM/DD HH:MM:SS,Top Drive RPM,Top Drive Torque,Hook Load,Weight on Bit,Bit Depth,Hole Depth,"
                    "Block Height,Standpipe Pressure,Flow In,Total SPM\n"
                    "time,rpm,kft.lbf,klbf,klbf,ft,ft,ft,psi,gpm,spm\n"
                    + "".join(f"2024-05-01T12:00:{s:02d}Z,120,{10 + s % 3},250,25,9000,9010,40,3000,600,120\n"
                              for s in range(30)))
    assert main(["inspect", str(path), "--map", "time=1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["metadata"]["mnemonic_table"] == "Pason EDR"
    roles = {ch["role"]: ch["source_name"] for ch in doc["channels"]}
    assert roles == {"surface_speed": "Top Drive RPM", "surface_torque": "Top Drive Torque", "hook_load": "Hook Load",
                     "wob": "Weight on Bit", "bit_depth": "Bit Depth", "hole_depth": "Hole Depth",
                     "block_height": "Block Height", "standpipe_pressure": "Standpipe Pressure", "flow_in": "Flow In",
                     "pump_strokes": "Total SPM"}
    assert main(["inspect", str(path), "--map", "time=1"]) == 0
    assert "mnemonic table: Pason EDR" in capsys.readouterr().out
