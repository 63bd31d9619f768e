"""The LAS plugin: time- and depth-indexed files, vendor names, the writer's round trips
(a log, and analyze's estimates table) through lasio and drillscope, broken files."""

from __future__ import annotations

import math
from datetime import datetime, timezone
from pathlib import Path

import lasio
import numpy as np
import pyarrow.parquet as pq
import pytest
from corpus import check_broken

from drillscope.cli import main
from drillscope.io.formats import plugins, reader_for, writer_for
from drillscope.io.log import Channel, Log

BAD = Path(__file__).parent / "data" / "bad_las"
RPM = 2 * math.pi / 60


def las_text(curves: list[tuple[str, str]], rows: list[str], well: str = "") -> str:
    """A LAS 2.0 file: ``curves`` (mnemonic, unit), space-separated ``rows``."""
    return ("~Version\n VERS. 2.0 : CWLS LAS 2.0\n WRAP. NO : one line per step\n~Well\n NULL. -999.25 : null\n"
            " WELL. Test Well : well\n SRVC. Pason : service company\n" + well + "~Curve\n"
            + "".join(f" {m}.{u} : curve\n" for m, u in curves) + "~ASCII\n" + "".join(r + "\n" for r in rows))


@pytest.fixture(scope="module")
def sim_log() -> Log:
    """A short log with every kind of channel the writer meets: SI units with non-ASCII
    spellings (N·m, m³/s), a share [%], a code, a missing sample."""
    rng = np.random.default_rng(7)
    n = 300
    t = np.arange(n) * 0.01
    torque = 5e3 + 100 * rng.standard_normal(n)
    torque[17] = np.nan
    chans = {
        "surface_speed": Channel(10 + rng.standard_normal(n), "rad/s", "surface_speed", "rad/s"),
        "surface_torque": Channel(torque, "N·m", "surface_torque", "N·m"),
        "flow_in": Channel(np.full(n, 0.03) + 1e-4 * rng.standard_normal(n), "m³/s", "flow_in", "m³/s"),
        "flow_out": Channel(np.full(n, 40.0) + rng.standard_normal(n), "%", "flow_out", "%"),
        "rig_activity": Channel(np.full(n, 2.0), "-", "rig_activity", "-"),
        "truth_bit_speed": Channel(rng.standard_normal(n), "rad/s", "truth_bit_speed", "rad/s"),
    }
    return Log(t, chans, start_time=datetime(2024, 5, 1, 12, 0, tzinfo=timezone.utc), metadata={"well": "Sim 1"})


def test_registered_sniffed_and_writer(tmp_path):
    assert "las" in plugins()
    path = tmp_path / "a.las"
    path.write_text(las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")], ["0 100 10", "1 100 11"]))
    csv = tmp_path / "a.csv"
    csv.write_text("TIME,RPM\n0,1\n")
    assert plugins()["las"].sniff(path) and not plugins()["las"].sniff(csv)
    assert writer_for(tmp_path / "b.las").name == "las"
    renamed = tmp_path / "noext"
    renamed.write_bytes(path.read_bytes())
    assert reader_for(renamed).name == "las"  # by content, without a suffix


def test_log_round_trip_lasio_and_drillscope(tmp_path, sim_log):
    """A log written as LAS reads back equal through lasio and through drillscope: 17
    significant digits give back every float64 exactly; NaN goes out as the NULL value."""
    path = tmp_path / "log.las"
    writer_for(path).write(sim_log, path)
    las = lasio.read(str(path), mnemonic_case="preserve")
    np.testing.assert_array_equal(las["TIME"], sim_log.time)
    for role, ch in sim_log.channels.items():
        np.testing.assert_array_equal(las[role], ch.values)  # lasio's NULL policy: -999.25 -> NaN
    assert las.well["DATE"].value == "2024-05-01T12:00:00Z" and las.well["WELL"].value == "Sim 1"
    back = reader_for(path).read(path)
    assert back.start_time == sim_log.start_time
    np.testing.assert_array_equal(back.time, sim_log.time)
    for role, ch in sim_log.channels.items():
        assert back.channels[role].unit == ch.unit, role
        np.testing.assert_array_equal(back[role], ch.values)
    assert "surface_torque: 1 null value (-999.25) set missing" in back.warnings


def test_vendor_names_date_time_index(tmp_path):
    """Pason EDR names and a DATE + clock-time index in a zone: the table is named, the
    time is absolute, units converted."""
    rows = [f"2024-05-01 12:00:{s:02d}+02:00 {100 + s} {10 + s} 1500.5 0.0" for s in range(0, 10, 2)]
    curves = [("TIME", ""), ("Top_Drive_RPM", "rpm"), ("Top_Drive_Torque", "kft.lbf"), ("Bit_Depth", "ft"),
              ("Rig_Activity", "")]
    path = tmp_path / "pason.las"
    path.write_text(las_text(curves, [r.replace(" 12:", "T12:", 1) for r in rows]))
    log = reader_for(path).read(path)
    assert log.start_time == datetime(2024, 5, 1, 10, 0, tzinfo=timezone.utc)
    np.testing.assert_array_equal(log.time, [0, 2, 4, 6, 8])
    np.testing.assert_allclose(log["surface_speed"], (100 + log.time) * RPM, rtol=1e-12)
    np.testing.assert_allclose(log["surface_torque"], (10 + log.time) * 1355.8179483314004, rtol=1e-12)
    np.testing.assert_allclose(log["bit_depth"], 1500.5 * 0.3048, rtol=1e-12)
    assert log.metadata["mnemonic_table"] == "Pason EDR" and log.metadata["service_company"] == "Pason"
    clock = tmp_path / "clock.las"
    clock.write_text(las_text([("TIME", ""), ("DATE", ""), ("RPM", "rpm"), ("TQ", "N.m")],
                              ["12:00:00 2024-05-01 100 1", "12:00:01 2024-05-01 100 2"]))
    log = reader_for(clock).read(clock)
    assert log.start_time == datetime(2024, 5, 1, 12, 0, tzinfo=timezone.utc) and list(log.time) == [0.0, 1.0]


def test_depth_log(tmp_path, capsys):
    path = tmp_path / "depth.las"
    path.write_text(las_text([("DEPT", "ft"), ("RPM", "rpm"), ("WOB", "klbf")], ["1000 100 20", "1001 110 21"]))
    log = reader_for(path).read(path)
    assert log.metadata["index"] == "depth"
    np.testing.assert_allclose(log.time, [304.8, 1001 * 0.3048], rtol=1e-12)
    assert "surface_torque" not in log  # a depth log needs no torque to be inspected
    assert main(["inspect", str(path)]) == 0
    assert "indexed by depth" in capsys.readouterr().out
    assert main(["analyze", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "the log is indexed by depth, not time" in capsys.readouterr().err


def test_estimates_table_as_las(tmp_path, sim_log):
    """analyze --format las: the estimates read back by lasio equal the parquet table of
    the same analysis."""
    log = tmp_path / "sim.las"
    writer_for(log).write(sim_log, log)
    for fmt in ("las", "parquet"):
        assert main(["analyze", str(log), "--out", str(tmp_path / fmt), "--format", fmt, "--no-report"]) == 0
    table = pq.read_table(tmp_path / "parquet" / "estimates.parquet")
    las = lasio.read(str(tmp_path / "las" / "estimates.las"), mnemonic_case="preserve")
    assert [c.mnemonic for c in las.curves] == table.column_names
    assert las.curves["surface_torque"].unit == "N.m"
    for name in table.column_names:
        np.testing.assert_array_equal(las[name], table.column(name).to_numpy())
    # a second run refuses the folder it wrote without --force
    assert main(["analyze", str(log), "--out", str(tmp_path / "las"), "--format", "las", "--no-report"]) == 2


#: broken LAS file -> a fragment of its one-sentence error (strict policy)
EXPECTED = {
    "empty": "does not start with a ~Version section",
    "not_las": "does not start with a ~Version section",
    "no_data": "the file has no data rows",
    "non_numeric_cell": "data row 2, TQ: 'x' is not a number",
    "time_goes_back": "data row 3: time goes back",
    "missing_torque": "no channel for surface_torque; found TIME, RPM",
    "unknown_unit": "unit 'furlongs' is unknown",
    "bad_index_unit": "the index curve 'TIME' in 'kg' is neither a time nor a depth",
    "bad_timestamp": "data row 2, TIME: 'noon' is not a time stamp",
    "broken_header": "lasio cannot read it",
}
LENIENT = {
    "non_numeric_cell": (3, "TQ: 1 non-numeric cell set missing (first at data row 2)"),
    "time_goes_back": (2, "time: 1 row with a backward time step dropped (first at data row 3)"),
    "bad_timestamp": (2, "time: 1 row without a time stamp dropped"),
}


def test_corpus_is_complete():
    assert {p.stem for p in BAD.glob("*.las")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_broken_las_one_sentence(name, capsys):
    check_broken(BAD / f"{name}.las", EXPECTED[name], capsys, LENIENT.get(name))
