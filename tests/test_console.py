"""What the command line prints: help text as written, and the console after a run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from drillscope.cli import main
from drillscope.report.results import read_summary


def _help(capsys, *command: str) -> str:  # type: ignore[no-untyped-def]
    assert main([*command, "--help"]) == 0
    return capsys.readouterr().out


def test_analyze_help_keeps_brackets_and_units(capsys):
    text = " ".join(_help(capsys, "analyze").split())  # unwrapped
    for kept in ("drillscope[dask]", "[severity]", "[rad/s]", "[N·m]", "([channels] table)", "[detector] options",
                 "Window length [s]"):
        assert kept in text, kept
    assert "--table-format" in text and "--reader" in text
    assert "--format" not in text.replace("--table-format", "")  # the old spelling works, hidden


def test_one_name_per_idea_and_sweep_names_itself(capsys):
    assert "--reader" in _help(capsys, "inspect") and "--format" not in _help(capsys, "inspect")
    sweep = _help(capsys, "simulate", "sweep")
    assert sweep.startswith("Usage: drillscope simulate sweep ") and "[sweep] axes" in " ".join(sweep.split())
    assert "\\[" not in sweep


@pytest.mark.parametrize("command", ["simulate", "design", "inspect", "validate", "report", "plugins", "presets"])
def test_no_markup_residue_in_help(capsys, command):
    text = _help(capsys, command)
    assert "<bool>" not in text and "\\[" not in text and "[/" not in text


SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
PDC_MAP = ["--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf"]


def _analyze(capsys, *args: str) -> str:  # type: ignore[no-untyped-def]
    assert main(["analyze", *args, "--viewer", "none", "--no-report"]) == 0
    return capsys.readouterr().out


def test_summary_lists_the_warnings_counts_right_and_does_not_wrap(tmp_path, capsys):
    out = _analyze(capsys, str(SAMPLES / "recorder_1hz.csv"), "--out", str(tmp_path / "r"))
    lines = out.splitlines()
    assert "  time: 1 row with a repeated time stamp dropped (first kept)" in lines
    assert "  surface_speed: 3 null values (-999.25) set missing" in lines
    doc = read_summary(tmp_path / "r")
    count, length = len(doc["windows"]), doc["detector"]["window_s"]
    assert count > 1 and any(f"{count} windows of {length:.4g} s" in line for line in lines)  # plural, not "3 of 50 s"
    assert f"wrote {tmp_path / 'r'}/: estimates.parquet, summary.json, windows.csv" in lines  # one line, piped


def test_many_warnings_are_cut_with_how_many_more(tmp_path, capsys):
    out = _analyze(capsys, str(SAMPLES / "pdc" / "SampleData1.csv"), *PDC_MAP, "--out", str(tmp_path / "p"))
    doc = read_summary(tmp_path / "p")
    rest = [w for w in doc["warnings"] if w not in doc["consequences"]]  # the consequences are shown in full
    assert doc["consequences"] and len(rest) > 5
    assert f"  and {len(rest) - 5} more warnings (summary.json lists them all)" in out.splitlines()
    assert sum(line.startswith("  ") and line.strip() in rest for line in out.splitlines()) == 5
    lines = out.splitlines()
    assert all(sentence in lines for sentence in doc["consequences"])  # each on a line of its own, first


def test_inspect_names_the_unmeasured_runs_analyze_calls_gaps(capsys):
    assert main(["inspect", str(SAMPLES / "pdc" / "SampleData1.csv"), *PDC_MAP]) == 0
    out = capsys.readouterr().out
    assert "gaps in time (steps over 3 median steps): 0" in out
    assert "runs without a speed measurement over 5 s (analyze's gap windows): 2, 1458 samples (3% of the log)" in out


def test_file_names_are_printed_literally_not_as_markup(tmp_path, capsys):
    """A name with rich markup ("[/bold]", a closing tag with nothing open, was an internal
    error) or an escape sequence (which would recolour the terminal) prints as it is named,
    the escape written out."""
    folder = tmp_path / "["
    folder.mkdir()
    marked = folder / "bold]x.csv"  # the path ends in "[/bold]x.csv"
    shutil.copy(SAMPLES / "no_stick_slip.csv", marked)
    out = _analyze(capsys, str(marked), "--out", str(tmp_path / "a"))
    assert out.startswith(f"{marked}: 3001 samples, 150 s") and "[/bold]x.csv" in out
    escaped = tmp_path / "red\x1b[31m.csv"
    shutil.copy(SAMPLES / "no_stick_slip.csv", escaped)
    out = _analyze(capsys, str(escaped), "--out", str(tmp_path / "b"))
    assert "\x1b" not in out and "red\\x1b[31m.csv: 3001 samples" in out
    assert main(["inspect", str(escaped)]) == 0
    assert "\x1b" not in capsys.readouterr().out


def test_fleet_table_keeps_whole_log_names(tmp_path, capsys):
    long = tmp_path / "logs" / ("a_long_log_name_that_a_narrow_table_would_cut_" + "x" * 40 + ".mcap")
    long.parent.mkdir()
    shutil.copy(SAMPLES / "no_stick_slip.mcap", long)
    shutil.copy(SAMPLES / "mild_oscillation.csv", long.parent / "short.csv")
    out = _analyze(capsys, str(long.parent / "*"), "--out", str(tmp_path / "f"), "-j", "1")
    assert long.name in out and "2 logs, 0 failed" in out
