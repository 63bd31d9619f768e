"""The per-window rows beside summary.json (issue 26): exact round trip, hostile tables refused
in one sentence, and a result folder read back as the analysis made it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import assert_one_sentence

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.report.results import load_result, read_summary
from drillscope.report.windowtable import WINDOWS_TABLE, read_windows, windows_csv

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"

ROWS = [
    {"t_start": 0.0, "t_end": 40.904626353324126, "severity": "windup", "reason": "windup", "ssi": None,
     "period_s": None,
     "model_fit": {"nis": 1.0000000000000002, "coverage": {"surface_speed": 0.95}, "consistent": True},
     "rig_state": "drilling"},
    {"t_start": 40.904626353324126, "t_end": 81.8, "severity": "severe", "reason": None, "ssi": 1.2345678901234567,
     "period_s": 16.13, "model_fit": {"nis": 0.1 + 0.2, "coverage": {"surface_speed": None}, "consistent": False},
     "rig_state": "reaming, off bottom"},  # a comma inside a cell
]


def test_windows_round_trip_exactly(tmp_path):
    path = tmp_path / WINDOWS_TABLE
    path.write_text(windows_csv(ROWS), encoding="utf-8")
    assert path.read_text().splitlines()[0].startswith("t_start,t_end,severity,reason,ssi,period_s,model_fit.nis,")
    assert read_windows(path, rows=2) == ROWS  # floats to the bit, None, booleans, nested entries, text


@pytest.mark.parametrize("text, where", [
    ("", "line 1"),
    ("a,b\n1,2\n", "line 1"),
    ("t_start,t_end\n0.0,1.0\n1.0\n", "line 3"),
    ("t_start,t_end\n0.0,1.0\n", "1 rows where summary.json says 5"),
    ("t_start,model_fit,model_fit.nis\n0.0,1.0,2.0\n", "a column and a dotted one"),
    ("t_start,t_end,a.b,a\n0.0,1.0,2.0,3.0\n", "a column and a dotted one"),  # either order
    ("t_start,t_end,ssi,ssi\n0.0,1.0,2.0,3.0\n", "names a column twice"),
    ("t_start,t_end\nabc,1.0\n", "line 2: t_start and t_end must be finite"),
    ("t_start,t_end\nnan,1.0\n", "line 2: t_start and t_end must be finite"),
])
def test_a_crafted_windows_table_is_refused_in_one_sentence(tmp_path, text, where):
    path = tmp_path / WINDOWS_TABLE
    path.write_text(text, encoding="utf-8")
    with pytest.raises(FormatError) as err:
        read_windows(path, rows=5 if "says 5" in where else None)
    assert where in str(err.value)
    assert_one_sentence(str(err.value), path)


def test_a_result_folder_reads_back_with_its_windows_and_a_missing_table_is_named(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "-o", str(out), "--viewer", "none", "-q"]) == 0
    written = json.loads((out / "summary.json").read_text())
    doc = read_summary(out)
    assert len(doc["windows"]) == written["windows_table"]["rows"] > 1 and "windows_table" not in doc
    assert load_result(out).summary["windows"] == doc["windows"]
    assert main(["report", str(out), "-o", str(tmp_path / "r.html"), "-q"]) == 0  # a report from the folder
    (out / WINDOWS_TABLE).unlink()
    assert main(["report", str(out), "-o", str(tmp_path / "r2.html"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "windows.csv: missing beside summary.json; rerun drillscope analyze" in err and "Traceback" not in err


def test_a_windows_table_that_is_no_regular_file_or_a_bad_count_is_refused(tmp_path, capsys):
    """A FIFO (which would block the read for ever), a link to a device (which would never
    end) and a summary whose windows_table is not an object with a whole row count: one
    sentence each, exit 2, at once."""
    import os

    out = tmp_path / "o"
    assert main(["analyze", str(SAMPLES / "no_stick_slip.csv"), "-o", str(out), "--viewer", "none", "-q"]) == 0
    table = out / WINDOWS_TABLE
    table.unlink()
    os.mkfifo(table)
    assert main(["report", str(out), "-o", str(tmp_path / "r.html"), "-q"]) == 2
    assert "windows.csv: is not a regular file" in capsys.readouterr().err
    table.unlink()
    table.symlink_to("/dev/zero")
    assert main(["report", str(out), "-o", str(tmp_path / "r.html"), "-q"]) == 2
    assert "windows.csv: is not a regular file" in capsys.readouterr().err
    table.unlink()
    table.write_text(windows_csv(ROWS), encoding="utf-8")
    doc = json.loads((out / "summary.json").read_text())
    for bad in (None, "windows.csv", {"path": "windows.csv", "rows": 2.0}, {"rows": -1}, {"rows": True}):
        (out / "summary.json").write_text(json.dumps({**doc, "windows_table": bad}))
        with pytest.raises(FormatError, match="windows_table must be an object with a whole number of rows") as err:
            read_summary(out)
        assert_one_sentence(str(err.value), out / "summary.json")
