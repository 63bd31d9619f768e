"""The CSV reader on field-style exports: mnemonics, units, time stamps, QC, broken files."""

from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, assert_one_sentence

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io.formats import reader_for
from drillscope.io.mnemonics import ColumnSpec, load_channel_map, parse_map_option

BAD = Path(__file__).parent / "data" / "bad_csv"
PDC = Path(__file__).resolve().parents[1] / "sample_logs" / "pdc" / "SampleData1.csv"  # the real rig export, bundled
RPM = 2 * math.pi / 60
FTLBF = 1.3558179483314004


def read(path, **options):
    return reader_for(path).read(path, **options)


def write(tmp_path, text, name="log.csv", encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


@pytest.mark.parametrize(
    "speed_header, factor",
    [("RPM", RPM), ("TD_RPM", RPM), ("SRPM", RPM), ("Top Drive RPM (rpm)", RPM), ("Rotary Speed [rev/min]", RPM),
     ("surface_speed [rad/s]", 1.0), ("RPM (c/s)", 2 * math.pi), ("RPM [deg/s]", math.pi / 180)],
)
@pytest.mark.parametrize(
    "torque_header, tfactor",
    [("TQ (kN.m)", 1e3), ("TQA [ft.lbf]", FTLBF), ("STOR (kft.lbf)", 1e3 * FTLBF), ("TORQUE (kft.lbf)", 1e3 * FTLBF),
     ("Surface Torque [kN·m]", 1e3), ("TQ [kgf·m]", 9.80665), ("TQ [N.m]", 1.0)],
)
def test_header_styles(tmp_path, speed_header, factor, torque_header, tfactor):
    path = write(tmp_path, f"TIME,{speed_header},{torque_header}\n0,100,10\n1,110,12\n2,120,14\n")
    log = read(path)
    assert np.allclose(log["surface_speed"], np.array([100, 110, 120]) * factor)
    assert np.allclose(log["surface_torque"], np.array([10, 12, 14]) * tfactor)
    assert log.channels["surface_speed"].source_unit and log.channels["surface_speed"].unit == "rad/s"


@pytest.mark.parametrize(
    "unit, si, factor",
    [("kN", "N", 1e3), ("lbf", "N", 4.4482216152605), ("klbf", "N", 4448.2216152605), ("tonne-force", "N", 9806.65),
     ("ft", "m", 0.3048), ("m", "m", 1.0)],
)
def test_force_and_length_units(tmp_path, unit, si, factor):
    role_header = "HKLD" if si == "N" else "DBTM"
    path = write(tmp_path, f"TIME,RPM,TQ (kN.m),{role_header} ({unit})\n0,100,10,2\n1,100,10,3\n")
    log = read(path)
    role = "hook_load" if si == "N" else "bit_depth"
    assert np.allclose(log[role], np.array([2.0, 3.0]) * factor, rtol=1e-12)


def test_iso_timestamps_give_start_time(tmp_path):
    path = write(tmp_path, "Time,RPM,TQ (kN.m)\n2024-05-01T12:00:00Z,100,10\n2024-05-01T12:00:01.5Z,100,10\n")
    log = read(path)
    assert log.start_time == datetime(2024, 5, 1, 12, 0, tzinfo=timezone.utc)
    assert np.allclose(log.time, [0.0, 1.5])


def test_separate_date_and_time_columns(tmp_path):
    path = write(tmp_path, "DATE,TIME,RPM,TQ (kN.m)\n2024-05-01,23:59:59,100,10\n2024-05-02,00:00:01,100,10\n")
    log = read(path)
    assert log.start_time == datetime(2024, 5, 1, 23, 59, 59, tzinfo=timezone.utc)
    assert np.allclose(log.time, [0.0, 2.0])


def test_semicolons_decimal_commas_and_unit_row(tmp_path):
    path = write(tmp_path, "TIME;RPM;TQ\ns;rpm;kN.m\n0,0;100,5;10,25\n0,5;101,5;11,5\n")
    log = read(path)
    assert np.allclose(log.time, [0.0, 0.5])
    assert np.allclose(log["surface_speed"], np.array([100.5, 101.5]) * RPM)
    assert np.allclose(log["surface_torque"], [10250.0, 11500.0])


def test_tabs_and_elapsed_minutes(tmp_path):
    path = write(tmp_path, "ELAPSED (min)\tSRPM\tSTOR (kN.m)\n0\t100\t10\n0.5\t100\t10\n")
    assert np.allclose(read(path).time, [0.0, 30.0])


def test_headerless_file_through_map_option_and_toml(tmp_path):
    path = write(tmp_path, "0.5,1,120,30\n1.5,1,121,31\n2.5,1,122,32\n")
    spec = parse_map_option(["time=1:s", "surface_speed=3:rpm", "surface_torque=4:kN.m"])
    log = read(path, channel_map=spec)
    assert np.allclose(log.time, [0, 1, 2]) and np.allclose(log["surface_torque"], [3e4, 3.1e4, 3.2e4])
    assert "time offset 0.5 s removed" in log.history[0]
    toml = tmp_path / "map.toml"
    toml.write_text('[channels]\ntime = { column = 1 }\nsurface_speed = { column = 3, unit = "rpm" }\n'
                    'surface_torque = { column = 4, unit = "psi", scale = 1.0 }\n')
    with pytest.raises(FormatError, match="unit 'psi' is unknown or is not a torque unit"):
        read(path, channel_map=load_channel_map(toml))
    toml.write_text('[channels]\ntime = { column = 1 }\nsurface_speed = { column = 3, unit = "rpm" }\n'
                    'surface_torque = { column = 4, unit = "N.m", scale = 41.5 }\n')  # psi-scaled torque
    assert np.allclose(read(path, channel_map=load_channel_map(toml))["surface_torque"], [1245.0, 1286.5, 1328.0])


def test_map_by_header_name_overrides_aliases(tmp_path):
    path = write(tmp_path, "TIME,RPM,MYSPEED,TQ (kN.m)\n0,1,100,10\n1,1,101,10\n")
    log = read(path, channel_map={"surface_speed": ColumnSpec("MYSPEED", "rpm")})
    assert np.allclose(log["surface_speed"], np.array([100, 101]) * RPM)


def test_nulls_duplicates_gaps_counted(tmp_path):
    rows = ["TIME,RPM,TQ (kN.m)"] + [f"{i},{-999.25 if i in (3, 4) else 100},{'' if i == 5 else 10}" for i in range(20)]
    rows.insert(8, "6,100,10")  # a repeated time stamp
    rows += [f"{i},100,10" for i in range(40, 50)]  # a 21 s gap
    log = read(write(tmp_path, "\n".join(rows) + "\n"))
    text = " | ".join(log.warnings)
    assert "surface_speed: 2 null values (-999.25) set missing" in text
    assert "surface_torque: 1 empty cell left missing" in text
    assert "time: 1 row with a repeated time stamp dropped" in text
    assert log.gaps == [(19.0, 40.0)] and "1 gap longer than" in text
    assert len(log) == 30 and np.isnan(log["surface_speed"]).sum() == 2


def test_backward_time_strict_and_lenient():
    path = BAD / "time_goes_back.csv"
    with pytest.raises(FormatError, match="line 4: time goes back"):
        read(path)
    log = read(path, policy="lenient")
    assert len(log) == 2
    assert any("1 row with a backward time step dropped (first at line 4)" in w for w in log.warnings)


def test_non_numeric_lenient():
    log = read(BAD / "non_numeric_cell.csv", policy="lenient")
    assert any("1 non-numeric cell set missing (first at line 3)" in w for w in log.warnings)


def test_rotating_segments_and_dead_channel(tmp_path):
    rows = ["TIME,RPM,TQ (kN.m),HKLD (kN)"] + [f"{i},{100 if 10 <= i < 40 else 0},10,{i}" for i in range(60)]
    log = read(write(tmp_path, "\n".join(rows) + "\n"))
    assert log.rotating == [(10.0, 39.0)]
    assert "surface_torque: dead channel (constant at 10000)" in log.warnings  # SI: 10 kN·m


#: broken CSV file -> a fragment of its one-sentence error (strict policy)
EXPECTED = {
    "empty": "the file is empty",
    "header_only": "there are no data rows after the header",
    "binary_garbage": "is a NUL: this is a binary file",
    "non_numeric_cell": "line 3, column 3 'TQ': 'x' is not a number",
    "time_goes_back": "line 4: time goes back",
    "missing_torque": "no column for surface_torque; found 1: 'TIME', 2: 'RPM', 3: 'HKLD'",
    "unknown_unit": "unit 'furlongs' is unknown",
    "torque_without_unit": "column 3 'TQ' (surface_torque) has no unit",
    "headerless_unmapped": "no column for time; found 3 unnamed columns (no header)",
    "ragged_row": "the table cannot be parsed",
    "latin1_header": "line 1 is not UTF-8 text",
    "bad_timestamp": "'noon' is not a time stamp",
}


def test_corpus_is_complete():
    assert {p.stem for p in BAD.glob("*.csv")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_broken_csv_one_sentence(name, capsys):
    path = BAD / f"{name}.csv"
    with pytest.raises(FormatError) as info:
        read(path)
    message = str(info.value)
    assert EXPECTED[name] in message
    assert_one_sentence(message, path)
    assert main(["inspect", str(path)]) == 2
    assert_cli_error(capsys.readouterr().err, path)


def test_latin1_lenient():
    log = read(BAD / "latin1_header.csv", policy="lenient")
    assert len(log) == 2


def test_real_pdc_rig_log(capsys):
    """The real 1 Hz rig export (headerless) through an explicit channel map: its 1,458 null
    rows and its repeated time stamps are counted, its rotating segments found."""
    args = ["inspect", str(PDC), "--map", "time=1:s", "--map", "surface_speed=5:rpm",
            "--map", "surface_torque=9:ft.lbf", "--map", "hook_load=4:klbf", "--map", "bit_depth=2:ft", "--json"]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["samples"] == 50000 - 2  # two repeated time stamps (README: two non-positive steps)
    assert "time: 2 rows with a repeated time stamp dropped (first kept)" in doc["warnings"]
    for role in ("surface_speed", "surface_torque", "hook_load", "bit_depth"):
        assert f"{role}: 1458 null values (-999.25) set missing" in doc["warnings"]
    assert doc["median_step_s"] == pytest.approx(1.0) and doc["max_step_s"] == pytest.approx(2.0)
    assert doc["jitter_s"] > 0.1  # README: steps jitter between 0 and 2 s
    # README: long rotating segments of 17 to 26 minutes
    assert max(b - a for a, b in doc["rotating"]) > 17 * 60
    channels = {c["role"]: c for c in doc["channels"]}
    assert channels["surface_speed"]["source_unit"] == "rpm" and channels["surface_torque"]["unit"] == "N·m"
