"""Drill-string parameters: defaults, TOML round trip, one-sentence errors."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import pytest
from conftest import assert_cli_error, assert_one_sentence

from drillscope.errors import ParameterError
from drillscope.string.params import PAPER_STRING, dump_string, load_string, string_from_tables

DATA = Path(__file__).parent / "data" / "bad_strings"


def test_paper_appendix_in_si():
    s = PAPER_STRING
    assert (s.Jr, s.Jp, s.Jc, s.Jb) == (930.0, 2122.0, 549.0, 370.0)
    assert (s.kp, s.kc, s.kb) == (700.0, 1080.0, 907.0)
    assert s.wob * s.R == pytest.approx(34290.0)  # NOTES 7: WOB·R = 34.3 kN·m
    assert s.clearance == pytest.approx(0.1)  # c0 = Rh - R, section 4
    assert s.friction.alpha1 == 7.0 and s.friction.tau == 0.002


def test_subset_overrides_rest_default(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[string]\nkp = 650\nwob = 2.5e5\n[friction]\nnu = 0.5\n")
    s = load_string(path)
    assert s.kp == 650.0 and s.wob == 2.5e5 and s.friction.nu == 0.5
    assert s.kc == PAPER_STRING.kc and s.friction.f2 == PAPER_STRING.friction.f2


def test_round_trip(tmp_path):
    s = PAPER_STRING.updated(kb=800.0, mu_w=0.1)
    dump_string(s, tmp_path / "out.toml")
    assert asdict(load_string(tmp_path / "out.toml")) == asdict(s)


def test_none_is_paper():
    assert load_string(None) is PAPER_STRING


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[string]\nJr = -5.0\n", "Jr = -5 is impossible"),
        ("[string]\nRh = 0.1\n", "Rh = 0.1 m is not larger than the collar radius"),
        ("[string]\nJx = 5.0\n", "unknown key 'Jx'"),
        ('[string]\nkp = "stiff"\n', "kp = 'stiff' is not a number"),
        ("[string]\nkp = true\n", "kp = True is not a number"),
        ("[string]\nkp = nan\n", "kp = nan is not finite"),
        ("[friction]\nnu = 0\n", "nu = 0 is impossible"),
        ("[strings]\nkp = 1\n", "unknown table [strings]"),
        ("[string\nkp = 1\n", "not valid TOML"),
    ],
)
def test_bad_values_one_sentence(tmp_path, text, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        load_string(path)
    message = str(info.value)
    assert fragment in message
    assert_one_sentence(message, path)


def test_missing_file():
    with pytest.raises(ParameterError, match="no such file"):
        load_string("/nonexistent/string.toml")


def test_error_is_value_error():
    with pytest.raises(ValueError):
        string_from_tables({"m": 0.0}, {})


@pytest.mark.parametrize("path", sorted(DATA.glob("*.toml")), ids=lambda p: p.stem)
def test_bad_string_corpus_cli(path, capsys):
    """Each broken file of the corpus: exit 2, one line naming the file, no traceback."""
    from drillscope.cli import main

    assert main(["design", "--string", str(path)]) == 2
    assert_cli_error(capsys.readouterr().err, path)
