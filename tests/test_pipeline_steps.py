"""One analysis, run whole or in chunks: both paths run the same step functions.

drillscope.pipeline.analysis.analyze (the whole log) and drillscope.pipeline.longlog (in
chunks) call the shared steps through drillscope.pipeline.steps and end in one summary
builder (drillscope.pipeline.summary.summary_document). A step changed in one place must
change both results; these tests change a step and look at both.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from drillscope.cli import main
from drillscope.pipeline import steps, summary
from drillscope.report.results import read_summary

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
LOG = SAMPLES / "stick_slip.csv"


def _both(tmp_path: Path, tag: str) -> tuple[dict, dict]:
    """The summaries of the sample log analysed whole and in chunks of 120 s."""
    docs = []
    for chunk in ("off", "120"):
        out = tmp_path / f"{tag}-{chunk}"
        assert main(["analyze", str(LOG), "--out", str(out), "--viewer", "none", "--no-report", "-q",
                     "--chunk", chunk]) == 0
        docs.append(read_summary(out))
    return docs[0], docs[1]


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict]:
    return _both(tmp_path_factory.mktemp("plain"), "plain")


def test_the_chunked_path_ran_in_chunks(plain):
    whole, chunked = plain
    assert not any("analysed in" in h for h in whole["history"])
    assert any(h.startswith("analysed in ") and "(drillscope.pipeline.longlog)" in h for h in chunked["history"])


def test_a_changed_fit_step_changes_both_results(tmp_path, monkeypatch):
    real = steps.fit_with_windows

    def marked(*args, **kwargs):  # type: ignore[no-untyped-def]
        return {**real(*args, **kwargs), "marked_by_the_test": True}

    monkeypatch.setattr(steps, "fit_with_windows", marked)
    whole, chunked = _both(tmp_path, "fit")
    assert whole["model_fit"]["marked_by_the_test"] is True
    assert chunked["model_fit"]["marked_by_the_test"] is True


def test_a_changed_orientation_step_changes_both_results(tmp_path, monkeypatch, plain):
    """Every sign flipped by the step: both paths then read the string as turning backwards
    (the bit speed read as zero below zero, so no window keeps its stick-slip class)."""
    plain_whole, plain_chunked = plain
    monkeypatch.setattr(steps, "oriented", lambda backwards, *signals: tuple(-x for x in signals))
    whole, chunked = _both(tmp_path, "flipped")
    for plain, flipped in ((plain_whole, whole), (plain_chunked, chunked)):
        assert plain["overall"]["severity"] not in (None, "none")
        assert [w["severity"] for w in flipped["windows"]] != [w["severity"] for w in plain["windows"]]
    assert [w["severity"] for w in whole["windows"]] == [w["severity"] for w in chunked["windows"]]


def test_one_summary_builder_for_both_paths(tmp_path, monkeypatch):
    real = summary.summary_document
    calls = []

    def counted(**kwargs):  # type: ignore[no-untyped-def]
        calls.append(kwargs["samples"])
        return real(**kwargs)

    monkeypatch.setattr(summary, "summary_document", counted)
    # the two paths import the builder by name: patch it where they look it up
    from drillscope.pipeline import analysis, longlog

    monkeypatch.setattr(analysis, "summary_document", counted)
    monkeypatch.setattr(longlog, "summary_document", counted)
    whole, chunked = _both(tmp_path, "summary")
    assert calls == [whole["samples"], chunked["samples"]]


@pytest.mark.parametrize("step", ["natural_period_of", "fit_scales", "label_windows", "bit_diameter"])
def test_both_paths_call_the_shared_steps_through_the_module(step):
    """The steps are looked up on drillscope.pipeline.steps at run time, never bound to a
    name of their own in either path (a bound name would escape a change to the step)."""
    import drillscope.pipeline.analysis as analysis
    import drillscope.pipeline.longlog as longlog

    for module in (analysis, longlog):
        source = Path(module.__file__).read_text()
        assert f"steps.{step}(" in source, (module.__name__, step)
        assert not hasattr(module, step), (module.__name__, step)
