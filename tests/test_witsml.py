"""The WITSML reader: the real Volve chunk, generated logs (1.4.1.1 and 1.3.1, time and
depth, chunk folders), vendor tables, hostile and broken files."""

from __future__ import annotations

import json
import math
import shutil
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, assert_one_sentence
from corpus import check_broken

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io.formats import plugins, reader_for
from drillscope_witsml.reader import read_witsml

BAD = Path(__file__).parent / "data" / "bad_witsml"
VOLVE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "volve" / "F-4_GenTime_00022.xml"
NS = {"1.4.1.1": "http://www.witsml.org/schemas/1series", "1.3.1": "http://www.witsml.org/schemas/131"}
T0 = datetime(2016, 10, 7, 5, 23, 24, tzinfo=timezone.utc)


def witsml_text(columns: dict[str, tuple[str, np.ndarray]], index: list[str], *, version: str = "1.4.1.1",
                index_type: str = "date time", index_name: str = "Time", index_unit: str = "unitless",
                name: str = "GenTime", null: float = -999.25) -> str:
    """A WITSML log of ``columns`` (mnemonic -> (unit, values)) at the ``index`` cells;
    NaN is written as an empty cell, values in their shortest exact form (repr)."""
    mnems = [index_name, *columns]
    units = [index_unit, *(u for u, _ in columns.values())]
    curves = "".join(
        f"<logCurveInfo uid='{m}'><mnemonic>{m}</mnemonic><unit>{u}</unit>"
        + (f"<columnIndex>{k + 1}</columnIndex>" if version == "1.3.1" else "") + "</logCurveInfo>"
        for k, (m, u) in reversed(list(enumerate(zip(mnems, units)))))  # 1.3.1: order by columnIndex only
    rows = "".join(
        "<data>" + ",".join([stamp] + ["" if math.isnan(v[i]) else repr(float(v[i])) for _, v in columns.values()])
        + "</data>" for i, stamp in enumerate(index))
    lists = "" if version == "1.3.1" else \
        f"<mnemonicList>{','.join(mnems)}</mnemonicList><unitList>{','.join(units)}</unitList>"
    return (f"<?xml version='1.0' encoding='UTF-8'?><logs xmlns='{NS[version]}' version='{version}'>"
            f"<log uidWell='w' uidWellbore='b' uid='l'><nameWell>Test Well</nameWell>"
            f"<nameWellbore>Test Well A</nameWellbore>"
            f"<name>{name}</name><serviceCompany>Baker Hughes</serviceCompany><indexType>{index_type}</indexType>"
            f"<indexCurve>{index_name}</indexCurve><nullValue>{null}</nullValue>{curves}"
            f"<logData>{lists}{rows}</logData></log></logs>\n")


def stamps(seconds: np.ndarray, zone: str = "Z") -> list[str]:
    """ISO 8601 stamps of ``seconds`` after :data:`T0`, in a zone ``Z`` or ``+hh:mm``."""
    shift = timedelta() if zone == "Z" else timedelta(hours=int(zone[:3]), minutes=int(zone[0] + zone[4:]))
    return [(T0 + shift + timedelta(seconds=float(s))).replace(tzinfo=None).isoformat(timespec="milliseconds") + zone
            for s in seconds]


@pytest.fixture(scope="module")
def channels() -> dict[str, tuple[str, np.ndarray]]:
    rng = np.random.default_rng(18)
    n = 200
    speed = 1.0 + 0.3 * np.sin(np.arange(n) / 7.0) + 0.01 * rng.standard_normal(n)
    torque = 12.0 + rng.standard_normal(n)
    torque[[5, 40]] = np.nan  # empty cells
    return {"SURF_RPM": ("c/s", speed), "TORQUE_AVG": ("kN.m", torque), "BITDEP": ("ft", np.linspace(1000, 1010, n)),
            "Depth": ("ft", np.full(n, 1500.0)), "HKLD_AVG": ("klbf", 200 + rng.standard_normal(n)),
            "WOB_AVG": ("klbf", 20 + rng.standard_normal(n)), "RigActivityCode": ("unitless", np.full(n, 101.0)),
            "FLOWIN": ("gpm", np.full(n, 600.0) + rng.standard_normal(n)),
            "SPPA": ("psi", 3000 + rng.standard_normal(n))}


SI = {"SURF_RPM": 2 * math.pi, "TORQUE_AVG": 1e3, "BITDEP": 0.3048, "Depth": 0.3048, "HKLD_AVG": 4448.2216152605,
      "WOB_AVG": 4448.2216152605, "RigActivityCode": 1.0, "FLOWIN": 3.785411784e-3 / 60, "SPPA": 6894.757293168}
ROLE = {"SURF_RPM": "surface_speed", "TORQUE_AVG": "surface_torque", "BITDEP": "bit_depth", "Depth": "hole_depth",
        "HKLD_AVG": "hook_load", "WOB_AVG": "wob", "RigActivityCode": "rig_activity", "FLOWIN": "flow_in",
        "SPPA": "standpipe_pressure"}


def assert_equal_channels(log, channels, rows=slice(None)) -> None:
    for mnem, (unit, values) in channels.items():
        ch = log.channels[ROLE[mnem]]
        assert (ch.source_name, ch.source_unit) == (mnem, unit)
        # the factors are products of exact constants: 1e-12 relative covers their rounding
        np.testing.assert_allclose(ch.values, values[rows] * SI[mnem], rtol=1e-12, equal_nan=True)


def test_registered_and_sniffed(tmp_path, channels):
    assert "witsml" in plugins()
    path = tmp_path / "log.xml"
    path.write_text(witsml_text(channels, stamps(np.arange(200) * 2.0)))
    other = tmp_path / "other.xml"
    other.write_text("<?xml version='1.0'?><config><a>1</a></config>\n")
    plugin = plugins()["witsml"]
    assert plugin.sniff(path) and plugin.sniff(tmp_path) and not plugin.sniff(other)
    assert reader_for(path).name == "witsml"
    with pytest.raises(FormatError, match="the XML root is <config>, not a WITSML 1.x <logs>"):
        reader_for(other).read(other)


@pytest.mark.parametrize("version", ["1.4.1.1", "1.3.1"])
def test_generated_log_read_back_equal(tmp_path, channels, version):
    """The generator's log read back: every value, unit conversion and the start time (the
    stamps are written in +02:00, so the zone must be honoured)."""
    t = np.cumsum(np.r_[0.0, np.where(np.arange(199) % 3 == 0, 3.0, 2.0)])  # irregular 2-3 s steps, as Volve
    path = tmp_path / "log.xml"
    path.write_text(witsml_text(channels, stamps(t, "+02:00"), version=version))
    log = reader_for(path).read(path)
    assert log.start_time == T0
    np.testing.assert_array_equal(log.time, t)  # whole milliseconds: exact
    assert_equal_channels(log, channels)
    assert log.metadata["well"] == "Test Well" and log.metadata["wellbore"] == "Test Well A"
    assert log.metadata["log"] == "GenTime" and log.metadata["service_company"] == "Baker Hughes"
    assert log.metadata["witsml_version"] == version
    assert log.metadata["mnemonic_table"] == "Baker Hughes (Volve WITSML)"
    assert "surface_torque: 2 empty cells left missing" in log.warnings
    assert "by Baker Hughes" in log.history[0]


def test_chunk_folder_reads_as_one_log(tmp_path, channels):
    t = np.arange(200) * 2.0
    cuts = [0, 70, 150, 200]
    folder = tmp_path / "log"
    folder.mkdir()
    for k, (a, b) in enumerate(zip(cuts, cuts[1:])):
        part = {m: (u, v[a:b]) for m, (u, v) in channels.items()}
        # file names out of index order: the reader sorts by index, not by name
        (folder / f"{3 - k:05d}.xml").write_text(witsml_text(part, stamps(t[a:b])))
    log = reader_for(folder).read(folder)
    np.testing.assert_array_equal(log.time, t)
    assert_equal_channels(log, channels)
    assert "3 pieces" in log.history[0]
    whole = read_witsml(sorted(folder.glob("*.xml")))  # several files given as a list
    np.testing.assert_array_equal(whole["surface_speed"], log["surface_speed"])


def test_chunk_overlap_and_gap(tmp_path, channels):
    t = np.arange(200) * 2.0
    folder = tmp_path / "log"
    folder.mkdir()
    for name, (a, b) in {"00001.xml": (0, 80), "00002.xml": (75, 120), "00003.xml": (150, 200)}.items():
        part = {m: (u, v[a:b]) for m, (u, v) in channels.items()}
        (folder / name).write_text(witsml_text(part, stamps(t[a:b])))
    with pytest.raises(FormatError) as info:
        reader_for(folder).read(folder)
    assert "00002.xml: overlaps" in str(info.value) and "(5 rows at or before its last index)" in str(info.value)
    assert_one_sentence(str(info.value), folder / "00002.xml")
    log = reader_for(folder).read(folder, policy="lenient")
    np.testing.assert_array_equal(log.time, np.r_[t[:120], t[150:]])
    assert any("00002.xml: overlaps" in w and "by 5 rows (dropped)" in w for w in log.warnings)
    assert any("00003.xml: starts 62 after the end of" in w for w in log.warnings)
    assert log.gaps == [(238.0, 300.0)]


def test_chunks_of_different_logs_refused(tmp_path, channels):
    folder = tmp_path / "log"
    folder.mkdir()
    (folder / "a.xml").write_text(witsml_text(channels, stamps(np.arange(200.0))))
    (folder / "b.xml").write_text(witsml_text(channels, stamps(np.arange(200.0) + 400), name="DepthLog"))
    with pytest.raises(FormatError, match="holds log 'DepthLog' of wellbore 'Test Well A', but .* holds 'GenTime'"):
        reader_for(folder).read(folder)


def test_depth_log_inspected_not_analyzed(tmp_path, channels, capsys):
    depth = [repr(float(d)) for d in np.linspace(1000.0, 1199.0, 200)]
    path = tmp_path / "depth.xml"
    part = {m: channels[m] for m in ("SURF_RPM", "TORQUE_AVG", "WOB_AVG")}
    path.write_text(witsml_text(part, depth, index_type="measured depth", index_name="DEPT", index_unit="ft"))
    log = reader_for(path).read(path)
    assert log.metadata["index"] == "depth" and log.start_time is None
    np.testing.assert_allclose(log.time, np.linspace(1000.0, 1199.0, 200) * 0.3048, rtol=1e-12)
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "indexed by depth (no time: analyze needs a time log), 200 samples from 304.8 m to 365.455 m" in out
    assert main(["analyze", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, path)
    assert "the log is indexed by depth, not time; analyze needs a time-indexed log" in err


def test_explicit_map_overrides_table(tmp_path, channels, capsys):
    """``--map surface_torque=WOB_AVG:kN.m`` takes the torque from WOB_AVG in kN·m, where the
    vendor table alone takes TORQUE_AVG: the map is obeyed, not just accepted."""
    from drillscope.io.mnemonics import parse_map_option

    path = tmp_path / "log.xml"
    path.write_text(witsml_text(channels, stamps(np.arange(200.0))))
    assert main(["inspect", str(path), "--json"]) == 0
    unmapped = {c["role"]: c for c in json.loads(capsys.readouterr().out)["channels"]}
    assert unmapped["surface_torque"]["source_name"] == "TORQUE_AVG"  # the table's choice, overridden below
    assert main(["inspect", str(path), "--map", "surface_torque=WOB_AVG:kN.m", "--json"]) == 0
    mapped = {c["role"]: c for c in json.loads(capsys.readouterr().out)["channels"]}
    torque = mapped["surface_torque"]
    assert (torque["source_name"], torque["source_unit"], torque["unit"]) == ("WOB_AVG", "kN.m", "N·m")
    assert torque["valid"] == 200  # WOB_AVG has no empty cell; TORQUE_AVG has two
    log = reader_for(path).read(path, channel_map=parse_map_option(["surface_torque=WOB_AVG:kN.m"]))
    ch = log.channels["surface_torque"]
    assert (ch.source_name, ch.source_unit) == ("WOB_AVG", "kN.m")
    np.testing.assert_allclose(ch.values, channels["WOB_AVG"][1] * 1e3, rtol=1e-12)  # kN·m, not klbf
    np.testing.assert_allclose(log.channels["surface_speed"].values, channels["SURF_RPM"][1] * SI["SURF_RPM"],
                               rtol=1e-12)  # the roles not mapped still come from the table


@pytest.mark.skipif(not VOLVE.exists(), reason="../shared/data/volve is absent: the real WITSML chunk cannot be tested")
def test_real_volve_chunk_without_map(capsys):
    """The Baker Hughes GenTime chunk of well 15/9-F-4 (README beside it): 3,605 rows from
    2016-10-07T05:23:24Z, every channel the analysis needs found by the vendor table, SURF_RPM
    converted from c/s and the activity code read as a plain channel."""
    log = reader_for(VOLVE).read(VOLVE)
    assert len(log) == 3605 and log.start_time == T0
    assert log.time[-1] == (datetime(2016, 10, 7, 8, 11, 35, tzinfo=timezone.utc) - T0).total_seconds()
    expect = {"surface_speed": ("SURF_RPM", "c/s", "rad/s"), "surface_torque": ("TORQUE_AVG", "N.m", "N·m"),
              "bit_depth": ("BITDEP", "m", "m"), "hole_depth": ("Depth", "m", "m"), "hook_load": ("HKLD_AVG", "N", "N"),
              "wob": ("WOB_AVG", "N", "N"), "block_height": ("BLOCKCOMP", "m", "m"), "rop": ("ROP_AVG", "m/s", "m/s"),
              "flow_in": ("FLOWIN", "m3/s", "m³/s"), "flow_out": ("FLOWOUT", "m3/s", "m³/s"),
              "rig_activity": ("RigActivityCode", "unitless", "-")}
    for role, (name, unit, si) in expect.items():
        ch = log.channels[role]
        assert (ch.source_name, ch.source_unit, ch.unit) == (name, unit, si), role
    assert "downhole_speed" not in log  # BIT_RPM_AVG is surface RPM plus a computed motor speed
    # README: RPM up to 0.42 c/s, hole at 3,510 m, mostly activity codes 114 and 14
    assert np.nanmax(log["surface_speed"]) == pytest.approx(0.42 * 2 * math.pi, abs=0.01 * 2 * math.pi)
    assert np.nanmax(log["hole_depth"]) == 3510.0
    codes, counts = np.unique(log["rig_activity"], return_counts=True)
    assert set(codes[np.argsort(counts)[-2:]]) == {14.0, 114.0}
    assert log.metadata["well"] == "NO 15/9-F-4" and log.metadata["service_company"] == "Baker Hughes"
    assert main(["inspect", str(VOLVE), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["samples"] == 3605 and doc["start_time"] == "2016-10-07T05:23:24+00:00"
    assert doc["metadata"]["mnemonic_table"] == "Baker Hughes (Volve WITSML)"


@pytest.mark.skipif(not VOLVE.exists(), reason="../shared/data/volve is absent")
def test_real_volve_chunk_in_a_folder(tmp_path):
    """Another chunk of the same archive read beside it: the folder reads as one log."""
    folder = tmp_path / "1"
    folder.mkdir()
    shutil.copy(VOLVE, folder / "00022.xml")
    log = reader_for(folder).read(folder)
    assert len(log) == 3605


#: broken or hostile WITSML file -> a fragment of its one-sentence error (strict policy)
EXPECTED = {
    "not_witsml": "the XML root is <html>, not a WITSML 1.x <logs>",
    "witsml20": "this is a WITSML 2.0 log, which drillscope does not read",
    "billion_laughs": "the XML declares a DTD, which WITSML never needs and drillscope refuses",
    "billion_laughs_utf16": "the XML declares a DTD",
    "external_entity": "the XML declares a DTD",
    "truncated": "not well-formed XML",
    "no_log": "the <logs> element holds no <log>",
    "empty_data": "the log holds no data rows",
    "unknown_index": "indexType 'other' is not read",
    "missing_index_curve": "the index curve 'TIME_X' is not among the columns",
    "non_numeric_cell": "data row 2, TORQUE_AVG: 'x' is not a number",
    "ragged_row": "data row 2 does not have the 4 cells of the mnemonicList (it has 3)",
    "bad_time": "data row 2: 'noon' is not an ISO 8601 time",
    "time_goes_back": "data row 3: time goes back",
    "missing_torque": "no channel for surface_torque; found Time, SURF_RPM, HKLD_AVG",
    "unknown_unit": "unit 'furlongs' is unknown",
    "unit_list_mismatch": "the unitList has 3 units for 4 mnemonics",
}
#: what policy lenient makes of the files it can repair: rows kept, and a warning
LENIENT = {
    "non_numeric_cell": (3, "TORQUE_AVG: 1 non-numeric cell set missing"),
    "ragged_row": (2, "1 data rows with the wrong number of cells skipped"),
    "bad_time": (2, "time: 1 row without a time stamp dropped"),
    "time_goes_back": (2, "time: 1 row with a backward time step dropped (first at data row 3)"),
}


def test_corpus_is_complete():
    assert {p.stem for p in BAD.glob("*.xml")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_broken_witsml_one_sentence(name, capsys):
    check_broken(BAD / f"{name}.xml", EXPECTED[name], capsys, LENIENT.get(name))
