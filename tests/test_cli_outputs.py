"""The command line around the new outputs: simulate with a saved recording, the
multi-log report, sweeps, and viewer sinks checked before any work."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import rerun as rr
from ports import refusing_port

from drillscope.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


@pytest.fixture
def headless(monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


def _entities(path: Path) -> set[str]:
    return {chunk.entity_path.lstrip("/") for chunk in rr.chunk.RrdReader(path).stream()}


def test_simulate_saves_the_recording_beside_the_log(tmp_path, headless, capsys):
    out = tmp_path / "pi.csv"
    assert main(["simulate", "--preset", "pi", "--duration", "20", "--rate", "20", "--out", str(out)]) == 0
    assert f"so the rerun recording is saved to {tmp_path / 'pi.rrd'}" in capsys.readouterr().out
    entities = _entities(tmp_path / "pi.rrd")
    assert {"collar/path", "collar/wall", "speed/surface"} <= entities and any(e.startswith("truth/") for e in entities)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pi.csv", "pi.rrd"]  # no temporary file left
    assert (tmp_path / "pi.rrd").stat().st_mode & 0o077 == (tmp_path / "pi.csv").stat().st_mode & 0o077
    # the recording is an output too: not replaced without --force
    assert main(["simulate", "--preset", "pi", "--duration", "20", "--out", str(tmp_path / "other.csv")]) == 0
    shutil.copy(tmp_path / "pi.rrd", tmp_path / "third.rrd")
    assert main(["simulate", "--preset", "pi", "--duration", "20", "--out", str(tmp_path / "third.csv")]) == 2
    assert "third.rrd: already exists" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--viewer", "connect", "--url", "rerun+http://127.0.0.1:{refused}/proxy"], "no rerun viewer answers"),
    (["--url", "http://127.0.0.1:9876"], "must start with rerun+http://"),
    (["--viewer", "spawn"], "no display"),
    (["--viewer", "sometimes"], "--viewer 'sometimes' is unknown"),
])
def test_viewer_sinks_are_checked_before_any_work(tmp_path, headless, capsys, args, message):
    with refusing_port() as port:  # a URL nothing answers at, held by the test (no port assumed free)
        args = [a.format(refused=port) for a in args]
        assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "--out", str(tmp_path / "o"), *args]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / "o").exists()
        assert main(["simulate", "--preset", "pi", "--out", str(tmp_path / "s.csv"), *args]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / "s.csv").exists()


def test_report_command_combines_folders_in_start_time_order(tmp_path, headless, capsys):
    fleet = tmp_path / "out"
    for name in ("stick_slip.mcap", "no_stick_slip.mcap"):
        assert main(["analyze", str(SAMPLES / name), "--out", str(fleet / Path(name).stem), "--viewer", "none",
                     "--no-report", "-q"]) == 0
    for stem, start in (("stick_slip", "2024-05-02T08:00:00+00:00"), ("no_stick_slip", "2024-05-01T08:00:00+00:00")):
        path = fleet / stem / "summary.json"
        doc = json.loads(path.read_text())
        doc["source"]["start_time"] = start
        path.write_text(json.dumps(doc))
    (fleet / "notes").mkdir()
    report = tmp_path / "well.html"
    assert main(["report", str(fleet), str(fleet / "stick_slip"), "--out", str(report)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {report}: 2 logs" in out and f"left out {fleet / 'notes'}" in out
    html = report.read_text()
    assert html.index("no_stick_slip") < html.index(">stick_slip")  # the earlier log first
    assert main(["report", str(fleet), "--out", str(report)]) == 2  # exists, no --force
    assert "already exists" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing"), "--out", str(tmp_path / "r2.html")]) == 2
    assert not (tmp_path / "r2.html").exists()


def test_simulate_sweep_command(tmp_path, capsys):
    spec = tmp_path / "grid.toml"
    spec.write_text('base = "pi"\nduration = 60.0\noutput_rate = 20.0\n[sweep]\nsetpoint_rpm = [60, 200]\n'
                    "wob = [1.0e5, 3.0e5]\n")
    out = tmp_path / "map"
    assert main(["simulate", "sweep", str(spec), "--out", str(out), "--jobs", "1"]) == 0
    assert "4 points in" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == [".drillscope-manifest.json", "map.png", "sweep.csv", "sweep.json"]
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["points"] == 4 and doc["failed"] == 0
    by_point = {(r["setpoint"], r["wob"]): r["severity"] for r in doc["rows"]}
    slow, fast = min(s for s, _ in by_point), max(s for s, _ in by_point)
    assert by_point[(fast, 1.0e5)] == "none" and by_point[(slow, 3.0e5)] in ("severe", "critical")
    assert main(["simulate", "sweep", str(spec), "--out", str(out)]) == 2  # exists
    spec.write_text('base = "pi"\nduration = 1e9\n[sweep]\nwob = [1.0e5, 2.0e5]\n')
    assert main(["simulate", "sweep", str(spec), "--out", str(tmp_path / "big")]) == 2
    assert "samples per point" in capsys.readouterr().err and not (tmp_path / "big").exists()
