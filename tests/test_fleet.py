"""Many logs: the task pool (serial, local processes, Dask), failures that do not stop the
rest, and the fleet summary."""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import pytest
from conftest import assert_one_sentence, free_port
from ports import refusing_port

from drillscope.cli import main
from drillscope.errors import FormatError, ParameterError
from drillscope.pipeline import pool
from drillscope.report.results import read_summary
from drillscope.viewer import sinks as viewer_sinks

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def square_or_fail(x: int) -> int:
    if x == 3:
        raise FormatError("log3.csv: line 7 is broken; fix it.")
    if x == 4:
        raise ZeroDivisionError("boom")
    return x * x


@pytest.mark.parametrize("jobs", [1, 2])
def test_pool_keeps_order_and_isolates_failures(jobs):
    seen = []
    outcomes = pool.run(square_or_fail, [0, 1, 2, 3, 4, 5], jobs=jobs, preload=("drillscope.pipeline.pool",),
                        on_done=seen.append)
    assert [o.index for o in outcomes] == list(range(6)) and len(seen) == 6
    assert [o.value for o in outcomes] == [0, 1, 4, None, None, 25]
    assert outcomes[3].error == "log3.csv: line 7 is broken; fix it." and not outcomes[3].internal
    assert outcomes[4].internal and outcomes[4].error.startswith("internal error: ZeroDivisionError: boom")


def test_pool_rejects_impossible_jobs_and_unreachable_scheduler(monkeypatch):
    with pytest.raises(ParameterError, match="--jobs = 0"):
        pool.run(square_or_fail, [1], jobs=0)
    with refusing_port() as port, pytest.raises(ParameterError, match="cannot be reached"):
        pool.run(square_or_fail, [1, 2], scheduler=f"tcp://127.0.0.1:{port}")
    monkeypatch.setenv(pool.SCHEDULER_ENV, " tcp://h:1 ")
    assert pool.scheduler_address(None) == "tcp://h:1" and pool.scheduler_address("tcp://x:2") == "tcp://x:2"


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> list[Path]:
    """Four small logs (two formats, two regimes) and one broken one."""
    folder = tmp_path_factory.mktemp("logs")
    names = ["stick_slip.csv", "no_stick_slip.mcap", "mild_oscillation.csv", "lqg_suppressed.mcap"]
    for name in names:
        shutil.copy(SAMPLES / name, folder / name)
    (folder / "broken.csv").write_text("TIME,RPM,TQ\n0,abc\n")
    return [folder / n for n in names]


def _summaries(out: Path, names: list[str]) -> dict[str, bytes]:
    return {n: (out / Path(n).stem / "summary.json").read_bytes() for n in names}


def test_fleet_local_pool_equals_serial_and_a_broken_log_is_reported(logs, tmp_path, capsys):
    paths = [str(p) for p in logs]
    common = ["--viewer", "none", "--no-report", "-q"]
    assert main(["analyze", *paths, "--out", str(tmp_path / "serial"), "--jobs", "1", *common]) == 0
    assert main(["analyze", *paths, "--out", str(tmp_path / "pool"), "--jobs", "2", *common]) == 0
    names = [p.name for p in logs]
    assert _summaries(tmp_path / "serial", names) == _summaries(tmp_path / "pool", names)
    fleet = json.loads((tmp_path / "pool" / "fleet.json").read_text())
    assert fleet["schema"] == "drillscope.pipeline.fleet/1" and fleet["logs_total"] == 4 and fleet["logs_failed"] == 0
    by_name = {Path(e["path"]).name: e for e in fleet["logs"]}
    assert by_name["stick_slip.csv"]["worst"] in ("severe", "critical") and by_name["stick_slip.csv"]["worst_events"]
    assert by_name["no_stick_slip.mcap"]["severity"] == "none" and by_name["no_stick_slip.mcap"]["events"] == 0
    assert sum(by_name["stick_slip.csv"]["severity_fraction"].values()) == pytest.approx(1.0)

    # a broken log among good ones, given as a quoted glob: reported, exit 2, the rest written
    capsys.readouterr()
    pattern = str(logs[0].parent / "*.csv")
    assert main(["analyze", pattern, "--out", str(tmp_path / "mixed"), "--jobs", "2", *common]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "broken.csv" in err[0]
    assert_one_sentence(err[0].removeprefix("drillscope: error: "), logs[0].parent / "broken.csv")
    fleet = json.loads((tmp_path / "mixed" / "fleet.json").read_text())
    assert [(Path(e["path"]).name, e["ok"]) for e in fleet["logs"]] == [
        ("broken.csv", False), ("mild_oscillation.csv", True), ("stick_slip.csv", True)]
    assert sorted(p.name for p in (tmp_path / "mixed").iterdir()) == ["fleet.json", "mild_oscillation", "stick_slip"]


def test_fleet_on_a_dask_cluster_equals_the_local_pool(logs, tmp_path):
    distributed = pytest.importorskip("distributed")
    paths = [str(p) for p in logs]
    common = ["--viewer", "none", "--no-report", "-q"]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                                  dashboard_address=None) as cluster:
        assert main(["analyze", *paths, "--out", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address,
                     *common]) == 0
    assert main(["analyze", *paths, "--out", str(tmp_path / "local"), "--jobs", "2", *common]) == 0
    names = [p.name for p in logs]
    assert _summaries(tmp_path / "dask", names) == _summaries(tmp_path / "local", names)


def test_glob_without_match_and_viewer_limits(tmp_path, capsys, logs):
    assert main(["analyze", str(tmp_path / "*.nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "no file matches" in capsys.readouterr().err
    assert main(["analyze", *map(str, logs[:2]), "--out", str(tmp_path / "o"), "--viewer", "spawn"]) == 2
    assert "takes one log" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_relative_paths_pattern_layout_defaults_and_fleet_json_guard(logs, tmp_path, monkeypatch, capsys):
    # relative paths (resolved before the workers see them), a pattern matching one file
    # still gives the fleet layout, and the default viewer (auto, no display) saves each
    # recording beside its report in the worker
    monkeypatch.chdir(logs[0].parent)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "fleet"
    assert main(["analyze", "stick_*.csv", "no_stick_slip.mcap", "--out", str(out), "--jobs", "2", "-q"]) == 0
    assert sorted(p.name for p in (out / "stick_slip").iterdir()) == [
        ".drillscope-manifest.json", "estimates.parquet", "report.html", "stick_slip.rrd", "summary.json",
        "windows.csv"]
    doc = read_summary(out / "stick_slip")
    assert doc["source"]["path"] == "stick_slip.csv"  # as given
    assert main(["analyze", "mild_*.csv", "--out", str(tmp_path / "one"), "--viewer", "none", "-q"]) == 0
    assert sorted(p.name for p in (tmp_path / "one").iterdir()) == ["fleet.json", "mild_oscillation"]
    # a second fleet into the same folder must not overwrite fleet.json silently
    assert main(["analyze", "lqg_suppressed.mcap", "broken.csv", "--out", str(out), "-q"]) == 2
    assert "fleet.json: already exists" in capsys.readouterr().err
    assert json.loads((out / "fleet.json").read_text())["logs_total"] == 2


@pytest.mark.parametrize("address", ["nonsense", "http://localhost:8786", "tcp://host:port"])
def test_malformed_scheduler_is_bad_input(logs, tmp_path, capsys, address):
    assert main(["analyze", *map(str, logs[:2]), "--out", str(tmp_path / "o"), "--scheduler", address]) == 2
    assert "is malformed; give one like tcp://host:8786" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_auto_viewer_falls_back_to_saving_when_the_display_fails(logs, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":97")  # a display is announced, so auto spawns the viewer
    # a viewer that fails on that display before it listens, as rerun's does when it is
    # quick (under load the real one can listen first and fail after: not this test's case)
    fake = tmp_path / "rerun"
    fake.write_text("#!/bin/sh\necho 'Error: Failed to open display :97' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setattr(viewer_sinks, "viewer_executable", lambda: fake)
    # and a port nothing listens on: a viewer another program has open on rerun's default
    # port 9876 would otherwise be reused and the fallback never tried
    port = free_port()
    monkeypatch.setattr(viewer_sinks, "DEFAULT_PORT", port)
    monkeypatch.setattr(viewer_sinks, "DEFAULT_URL", f"rerun+http://127.0.0.1:{port}/proxy")
    out = tmp_path / "o"
    assert main(["analyze", str(logs[0]), "--out", str(out), "--no-report"]) == 0
    assert "so the rerun recording is saved to" in capsys.readouterr().out
    assert (out / "stick_slip.rrd").stat().st_size > 0


def test_dask_runs_a_finished_log_again_after_its_worker_dies_and_it_is_not_failed(tmp_path):
    # the only copy of a finished task's result is lost with its worker (killed before the
    # client fetched it), so the scheduler runs the task again on another worker; that run
    # finds the folder its own run finished and returns its summary, touching nothing
    import os
    import signal

    distributed = pytest.importorskip("distributed")
    from drillscope.pipeline.fleet import run_token
    from drillscope.pipeline.run import AnalyzeJob, AnalyzeOptions, analyze_file

    log = SAMPLES / "no_stick_slip.csv"
    out = tmp_path / "res"
    job = AnalyzeJob(log, out, options=AnalyzeOptions(report=False, viewer="none"), source=str(log), run=run_token())
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, silence_logs=logging.CRITICAL,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client:
        future = client.submit(pool._call, analyze_file, job, pure=False)
        assert future.exception(timeout=120) is None  # finished, its result not fetched
        first = client.who_has(future)[future.key]
        assert len(first) == 1
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        inode = out.stat().st_ino
        pid = client.run(os.getpid, workers=list(first))[first[0]]
        os.kill(pid, signal.SIGKILL)
        value, error, internal = future.result(timeout=120)
        again = client.who_has(future)[future.key]
    assert again and first[0] not in again  # computed again, elsewhere: the first result died with its worker
    assert error is None and not internal, error
    assert value == {"summary": json.loads(before["summary.json"]), "notes": []}
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before and out.stat().st_ino == inode


def estimator_threads(_: int) -> str:
    import os

    from drillscope.estimation.split import THREADS_ENV

    return os.environ.get(THREADS_ENV, "")


def test_workers_share_the_cores_among_their_threads(monkeypatch):
    """Each of ``--jobs`` local workers gives the estimator's split the cores over the
    workers (no oversubscription; drillscope.estimation.split), unless the user set it."""
    from drillscope.estimation.split import THREADS_ENV

    monkeypatch.delenv(THREADS_ENV, raising=False)
    outcomes = pool.run(estimator_threads, [0, 1, 2], jobs=2, preload=("drillscope.pipeline.pool",))
    assert {o.value for o in outcomes} == {str(max(1, pool.default_jobs() // 2))}
    monkeypatch.setenv(THREADS_ENV, "3")  # (the forkserver keeps the environment it started with: checked here)
    pool.share_cores(2)
    assert estimator_threads(0) == "3"
