"""Every number on README.md is a figure that tools/readme_figures.py can measure again (or a
name it lists as one): a figure added without its command fails here. Cheap: no command runs
(``python tools/readme_figures.py --measure`` runs them)."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import load_tool

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


figures = load_tool("readme_figures")


def test_every_number_on_the_readme_is_a_listed_figure():
    assert figures.check(README) == []


def test_each_figure_names_its_passage_once_and_a_command():
    for figure in figures.FIGURES:
        said = figures.stated(figure, README)
        assert said and all(said), figure.name
        assert figure.command.strip(), figure.name


def test_a_new_unmeasured_number_fails():
    problems = figures.check(README + "\nThe report renders in 0.8 s.\n")
    assert len(problems) == 1 and "'0.8'" in problems[0] and "no figure" in problems[0]


def test_a_figure_whose_passage_is_gone_fails():
    figure = figures.FIGURES[0]
    text = README.replace("the bit stuck", "the bit held")
    assert any(f"figure {figure.name!r}" in p for p in figures.check(text))


def test_the_measurements_are_read_as_the_readme_writes_them():
    summary = {"duration_s": 150.0, "sample_rate_hz": 20.0, "period_s": 16.1251, "natural_period_s": 13.6321,
               "overall": {"ssi": 1.2038, "stick_fraction": 0.3052}}
    assert figures._quickstart("sample_logs/x: 3001 samples\n" + json.dumps(summary)) == \
        ["150", "20", "1.20", "16.13", "13.63", "31"]
    bench = 'analyze ... 30.1 s CPU\n{"bench": "startup", "analyze_cold_cpu_s": 30.14, "analyze_warm_cpu_s": 3.52, ' \
            '"cores": 2, "load_1min": [6.35, 8.26]}'
    assert figures._startup(bench) == ["30.1", "3.5", "2", "8.3"]
    assert figures._within("30.1", "29.6–31.7") and not figures._within("33.0", "29.6–31.7")
