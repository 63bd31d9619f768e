"""What the command line prints: help text as written, and the console after a run."""

from __future__ import annotations

import pytest

from drillscope.cli import main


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
