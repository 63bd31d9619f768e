"""tests/digest_outputs.py, the tool that proves a refactor changes no result: it refuses an
output that names a folder of the machine (its digest would differ from folder to folder)
and names every output that differs or is missing. ``.ci/run`` runs the tool itself twice on
the same code in two folders and requires identical digests."""

from __future__ import annotations

import json

import digest_outputs as tool
import pytest


def test_an_output_holding_the_work_folder_is_refused(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    clean = work / "summary.json"
    clean.write_text(json.dumps({"source": {"path": "stick_slip.mcap"}, "history": ["read ... chunks of x.mcap"]}))
    tool.check_no_absolute_paths(clean, [work, tool.ROOT])  # file names only: accepted
    for text in (f"chunks of {work / 'stick_slip.mcap'}", f'"path": "{tool.ROOT}/sample_logs/x.csv"'):
        leaky = work / "report.html"
        leaky.write_text(f"<p>{text}</p>")
        with pytest.raises(tool.AbsolutePathError, match="report.html holds the absolute path"):
            tool.check_no_absolute_paths(leaky, [work, tool.ROOT])
    binary = work / "x.rrd"
    binary.write_bytes(b"\x00\x01" + str(work).encode() + b"/x.mcap\xff")
    with pytest.raises(tool.AbsolutePathError):
        tool.check_no_absolute_paths(binary, [work])


def test_compare_names_what_differs_and_what_is_missing():
    ref = {"a/whole/summary.json": "1", "a/whole/report.html": "2", "b/whole/summary.json": "3"}
    found = {"a/whole/summary.json": "1", "a/whole/report.html": "X", "c/whole/summary.json": "4"}
    assert tool.compare(found, ref) == ["a/whole/report.html", "b/whole/summary.json", "c/whole/summary.json"]
    assert tool.compare(ref, dict(ref)) == []


def test_every_sample_log_the_rig_export_and_the_well_are_digested_whole_and_chunked(tmp_path, monkeypatch):
    """What the tool analyses (the commands, not run here: the CI runs them)."""
    calls = []
    monkeypatch.setattr(tool, "_cli", lambda cwd, *args: calls.append(args))
    runs = tool._runs(tmp_path, 0.0, None)
    names = [name for name, *_ in runs]
    samples = sorted(p.name for p in tool.SAMPLES.iterdir() if p.suffix in (".csv", ".mcap"))
    assert len(samples) >= 9 and names == sorted(samples, key=lambda n: (n.endswith(".mcap"), n)) + ["rig", "well"]
    assert calls == [("simulate", "--preset", "well", "--out", "well.csv", "--viewer", "none", "--quiet")]
    rig = dict((name, (log, extra, chunk)) for name, log, extra, chunk in runs)["rig"]
    assert rig[0] == tmp_path / "SampleData1.csv" and rig[0].read_bytes() == tool.RIG.read_bytes()
    assert rig[1] == tool.RIG_MAP and rig[2] == "3600"
    assert all(log.parent == tmp_path for _, log, _, _ in runs)  # analysed by file name from the work folder
