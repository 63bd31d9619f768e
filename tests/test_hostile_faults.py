"""Hostile cells and faults: non-finite values, what listens, dying workers, output folders."""

from __future__ import annotations

import json
import os
import shutil
import socket
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error

from drillscope.cli import main
from drillscope.io.formats import reader_for
from drillscope.pipeline.summary import file_document
from drillscope.report.results import read_summary

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


# --------------------------------------------------------------------------- non-finite cells

@pytest.fixture(scope="module")
def inf_csv(tmp_path_factory):
    """stick_slip.csv (3000 rows at 20 Hz) with one ``inf``, one ``-inf`` and one ``1e400``
    in the speed column and one ``inf`` in the torque column."""
    lines = (SAMPLES / "stick_slip.csv").read_text().splitlines()
    for row, column, cell in ((100, 1, "inf"), (200, 1, "-inf"), (300, 1, "1e400"), (400, 2, "inf")):
        cells = lines[row].split(",")
        cells[column] = cell
        lines[row] = ",".join(cells)
    path = tmp_path_factory.mktemp("inf") / "inf.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("policy", ["strict", "lenient"])
def test_non_finite_cells_are_missing_and_counted(inf_csv, policy):
    log = reader_for(inf_csv).read(inf_csv, policy=policy)
    assert np.isnan(log["surface_speed"]).sum() == 3 and np.isnan(log["surface_torque"]).sum() == 1
    assert not np.isinf(log["surface_speed"]).any()
    assert "surface_speed: 3 non-finite cells (inf, -inf or beyond the float range) set missing" in log.warnings
    assert "surface_torque: 1 non-finite cells (inf, -inf or beyond the float range) set missing" in log.warnings


def test_non_finite_cells_read_in_pieces(inf_csv):
    from drillscope_csv.reader import csv_chunks

    pieces = csv_chunks(inf_csv, rows=500)
    speed = np.concatenate([c.values["surface_speed"] for c in pieces])
    assert np.isnan(speed).sum() == 3 and not np.isinf(speed).any()
    assert any(w.startswith("surface_speed: 3 non-finite cells") for w in pieces.warnings)


def test_non_finite_cell_does_not_spoil_the_analysis(inf_csv, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["analyze", str(inf_csv), "--out", str(out), "--quiet", "--no-report", "--viewer", "none"]) == 0
    doc = read_summary(out)
    clean = tmp_path / "clean"
    assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "--out", str(clean), "--quiet", "--no-report",
                 "--viewer", "none"]) == 0
    ref = read_summary(clean)
    # three missing speed samples of 3000: the same class, the SSI within 5 % (was: every
    # estimate NaN and "critical" for 100 % of the time)
    assert doc["overall"]["severity"] == ref["overall"]["severity"]
    assert doc["overall"]["ssi"] == pytest.approx(ref["overall"]["ssi"], rel=0.05)
    assert "estimator: 3 samples without surface speed predicted through" in doc["warnings"]


def test_non_finite_values_in_mcap(tmp_path):
    from drillscope.io.log import Channel, Log
    from drillscope_mcap.layout import write_layout

    t = np.arange(400) * 0.05
    speed = 11 + np.sin(t)
    speed[[10, 20]] = [np.inf, -np.inf]
    log = Log(time=t, channels={"surface_speed": Channel(speed, "rad/s", "s", "rad/s"),
                                "surface_torque": Channel(3e4 + np.cos(t), "N·m", "t", "N·m")})
    path = tmp_path / "inf.mcap"
    write_layout(log, path)
    back = reader_for(path).read(path)
    assert np.isnan(back["surface_speed"]).sum() == 2
    assert "surface_speed: 2 non-finite cells (inf, -inf or beyond the float range) set missing" in back.warnings
    from drillscope_mcap.layout import layout_chunks, read_metadata

    pieces = layout_chunks(path, read_metadata(path), rows=100)
    speed = np.concatenate([c.values["surface_speed"] for c in pieces])
    assert np.isnan(speed).sum() == 2
    assert any(w.startswith("surface_speed: 2 non-finite cells") for w in pieces.warnings)


# --------------------------------------------------------------------------- what listens

def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp{,6}) listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            address, hexport = local.rsplit(":", 1)
            if state == "0A" and int(hexport, 16) == port:
                found.append(address)
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux's /proc/net/tcp")
@pytest.mark.parametrize("bind, expected", [(None, "0100007F"), ("0.0.0.0", "00000000")])
def test_serve_listens_on_loopback_unless_told(bind, expected):
    from drillscope import viewer

    port = _free_port()
    rec, sentence = viewer.open_stream("serve", application_id="drillscope-test", recording_name="served",
                                       save_path=None, url=f"rerun+http://127.0.0.1:{port}/proxy", bind=bind)
    try:
        assert _listening(port) == [expected]  # 127.0.0.1, or every interface when asked
        shown = "127.0.0.1" if bind is None else bind
        assert f"served on {shown}:{port} (" in sentence
        assert f"rerun --connect rerun+http://127.0.0.1:{port}/proxy" in sentence
    finally:
        viewer.close_stream(rec, "serve")


def test_bind_is_checked_before_the_work(capsys):
    log = str(SAMPLES / "stick_slip.csv")
    assert main(["analyze", log, "--viewer", "serve", "--bind", "not-an-address"]) == 2
    assert "--bind 'not-an-address' is not an IP address" in capsys.readouterr().err
    assert main(["analyze", log, "--viewer", "none", "--bind", "127.0.0.1"]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err)
    assert "applies to --viewer serve only" in err
    assert main(["analyze", log, "--viewer", "serve", "--bind", "192.0.2.1"]) == 2  # TEST-NET: not this machine
    assert "cannot serve rerun on 192.0.2.1" in capsys.readouterr().err


# --------------------------------------------------------------------------- dying workers

def die_on_two(x: int) -> int:
    """Kill the worker process for item 2 (as a segfault or the OOM killer would), wait a
    little for the others, so that they are running when the pool breaks."""
    import signal
    import time

    if x == 2:
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.4)
    return x * x


def test_a_dying_worker_takes_only_its_own_task():
    from drillscope.pipeline import pool

    seen = []
    outcomes = pool.run(die_on_two, list(range(6)), jobs=2, preload=("drillscope.pipeline.pool",), on_done=seen.append)
    assert [o.value for o in outcomes] == [0, 1, None, 9, 16, 25]
    assert outcomes[2].internal and "the worker process died (killed by SIGKILL)" in outcomes[2].error
    assert sorted(o.index for o in seen) == list(range(6))  # each task reported once: none re-run after it finished


def _folder_state(folder: Path) -> dict[str, tuple[bytes, int, int]]:
    """Each file of ``folder`` (the manifest too) with its bytes, inode and modification time,
    and the folder's own inode and modification time under ``"."``."""
    state = {p.name: (p.read_bytes(), p.stat().st_ino, p.stat().st_mtime_ns) for p in folder.iterdir()}
    state["."] = (b"", folder.stat().st_ino, folder.stat().st_mtime_ns)
    return state


def test_a_job_run_again_takes_the_folder_its_run_finished(tmp_path):
    # Dask runs a task again when the worker holding its result dies: the job must find the
    # folder it finished and return its summary (it failed on "output folder already exists")
    from dataclasses import replace

    from drillscope.errors import FormatError
    from drillscope.pipeline.fleet import run_token
    from drillscope.pipeline.outputs import MANIFEST
    from drillscope.pipeline.run import AnalyzeJob, AnalyzeOptions, analyze_file

    out = tmp_path / "res"
    job = AnalyzeJob(LOG.absolute(), out, options=AnalyzeOptions(report=False, viewer="none"), source=str(LOG),
                     run=run_token())
    first = analyze_file(job)
    assert json.loads((out / MANIFEST).read_text())["run"] == job.run
    before = _folder_state(out)
    text = (out / "summary.json").read_text(encoding="utf-8")
    for again in (job, replace(job, options=replace(job.options, force=True))):  # never re-analysed or replaced
        second = analyze_file(again)
        assert second == {"summary": json.loads(text), "notes": []}
        assert json.dumps(second["summary"], indent=1, ensure_ascii=False) + "\n" == text
        assert json.dumps(file_document(first["summary"]), indent=1, ensure_ascii=False) + "\n" == text
        assert _folder_state(out) == before  # byte for byte, the same files, not rewritten
    for other in (replace(job, run=run_token()), replace(job, run="")):  # another run, or none: refused as before
        with pytest.raises(FormatError, match="the output folder already exists; pass --force to replace it"):
            analyze_file(other)
        assert _folder_state(out) == before
    # a folder of this run that is not whole (a listed file cut short) is not taken as its result
    estimates = out / "estimates.parquet"
    estimates.write_bytes(estimates.read_bytes()[:-1])
    with pytest.raises(FormatError, match="the output folder already exists"):
        analyze_file(job)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]  # nothing left beside it


def test_every_log_failing_exits_2_with_each_reason(tmp_path, capsys):
    bad = [tmp_path / "bad.csv", tmp_path / "bad2.csv"]
    bad[0].write_text("TIME,RPM\nx,y\n")
    bad[1].write_bytes(b"")
    out = tmp_path / "newdir"
    assert main(["analyze", *map(str, bad), "--out", str(out), "--jobs", "1", "--viewer", "none", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("drillscope: error: ") for line in err)
    assert str(bad[0]) in err[0] and str(bad[1]) in err[1]
    fleet = json.loads((out / "fleet.json").read_text())
    assert fleet["logs_failed"] == 2 and all(e["error"] for e in fleet["logs"])


# --------------------------------------------------------------------------- output folders

def _analyze(log: Path, out: Path, *extra: str) -> int:
    return main(["analyze", str(log), "--out", str(out), "--viewer", "none", "--no-report", "-q", *extra])


LOG = SAMPLES / "no_stick_slip.csv"


def test_force_removes_only_what_drillscope_wrote(tmp_path, capsys):
    from drillscope.pipeline.outputs import MANIFEST

    out = tmp_path / "res"
    assert _analyze(LOG, out) == 0
    manifest = json.loads((out / MANIFEST).read_text())
    assert set(manifest["files"]) == {"summary.json", "windows.csv", "estimates.parquet"}
    assert _analyze(LOG, out, "--force") == 0  # a result drillscope wrote: replaced
    for name in ("report.html", "summary.json", "x.rrd"):  # a user's folder with a result's name
        user = out / name
        if user.exists():
            user.unlink()
        user.mkdir()
        (user / "keep.txt").write_text("mine")
        assert _analyze(LOG, out, "--force") == 2
        assert "which is not a drillscope result drillscope wrote" in capsys.readouterr().err
        assert (user / "keep.txt").read_text() == "mine"
        shutil.rmtree(user)
    (out / "notes.txt").write_text("mine")
    assert _analyze(LOG, out, "--force") == 2 and (out / "notes.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]  # nothing left beside it


def test_exclusive_claim_one_run_wins(tmp_path):
    from drillscope.errors import FormatError
    from drillscope.pipeline.outputs import atomic_folder

    out = tmp_path / "res"
    with atomic_folder(out) as first:
        (first / "summary.json").write_text("{}")
        with pytest.raises(FormatError, match="already exists .another drillscope run may be writing it"):
            with atomic_folder(out):
                pass
    assert (out / "summary.json").read_text() == "{}"
    with pytest.raises(FormatError, match="already exists"):  # finished: still not replaced without --force
        with atomic_folder(out):
            pass
    assert sorted(p.name for p in out.iterdir()) == [".drillscope-manifest.json", "summary.json"]


def test_two_concurrent_runs_into_one_folder(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "res"
    script = ("import sys; from drillscope.cli import main; "
              f"sys.exit(main(['analyze', {str(LOG)!r}, '--out', {str(out)!r}, '--viewer', 'none', '-q']))")
    runs = [subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True) for _ in range(2)]
    codes = sorted(r.wait(timeout=300) for r in runs)
    errors = [r.stderr.read() for r in runs]
    assert codes == [0, 2], errors  # one wins, the other is told so
    assert any("already exists" in e for e in errors)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_stale_temporary_folders_of_dead_runs_are_removed(tmp_path):
    import subprocess
    import sys

    from drillscope.pipeline.outputs import OWNER

    out = tmp_path / "res"
    # a run killed while it wrote: its claim and its temporary folder, owned by a dead process
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    owner = json.dumps({"pid": int(dead.stdout), "host": socket.gethostname()})
    out.mkdir()
    (out / OWNER).write_text(owner)
    leak = tmp_path / ".res.abc123"
    leak.mkdir()
    (leak / OWNER).write_text(owner)
    (leak / "estimates.parquet").write_bytes(bytes(1000))
    alive = tmp_path / ".res.alive"  # a run still writing: left alone
    alive.mkdir()
    (alive / OWNER).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))
    assert _analyze(LOG, out) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [".res.alive", "res"]


def _claim(out: Path, **owner) -> None:
    """A claim of ``out`` left by a run whose owner file says ``owner``, and its temporary
    folder beside it holding a partly written table (as a run killed mid-write leaves them)."""
    from drillscope.pipeline.outputs import OWNER

    data = json.dumps({"pid": 4_000_000, "host": "worker-7.cluster", "claimed": 1.7e9, "run": None, **owner})
    out.mkdir()
    (out / OWNER).write_text(data)
    tmp = out.parent / f".{out.name}.k1ll3d"
    tmp.mkdir()
    (tmp / OWNER).write_text(data)
    (tmp / "estimates.parquet").write_bytes(bytes(1000))


def test_claim_of_a_dead_dask_worker_is_taken_over_by_its_run(tmp_path):
    """A Dask worker on another host that died while writing left its claim: the same job
    run again (the same run token) takes it over and says so; a job of another run is
    refused with who holds the claim (it was refused as 'already exists', for good)."""
    from dataclasses import replace

    from drillscope.errors import FormatError
    from drillscope.pipeline.fleet import run_token
    from drillscope.pipeline.run import AnalyzeJob, AnalyzeOptions, analyze_file

    out = tmp_path / "res"
    job = AnalyzeJob(LOG.absolute(), out, options=AnalyzeOptions(report=False, viewer="none"), source=str(LOG),
                     run=run_token())
    _claim(out, run=job.run, claimed=__import__("time").time())
    with pytest.raises(FormatError, match="claimed by process 4000000 on host worker-7.cluster since .* UTC, a "
                                          "drillscope run that may still be writing it"):
        analyze_file(replace(job, run=run_token()))
    result = analyze_file(job)
    assert any("the output folder's claim was left by an earlier attempt of this run (process 4000000 on host "
               "worker-7.cluster" in n and n.endswith("taken over.") for n in result["notes"]), result["notes"]
    assert (out / "summary.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]  # the dead attempt's temporary folder removed


@pytest.mark.parametrize("idle_h, taken", [(2.0, True), (0.1, False)])
def test_claim_from_another_host_is_stale_after_the_lease(tmp_path, capsys, idle_h, taken):
    """A claim made on another host (its process cannot be checked from here) is taken over
    once nothing of its run was written for the lease (LEASE_S, 1 h); a fresher one is left
    and the run refused, naming the holder."""
    import time

    from drillscope.pipeline.outputs import LEASE_S

    assert LEASE_S == 3600.0
    out = tmp_path / "res"
    then = time.time() - idle_h * 3600
    _claim(out, claimed=then)
    for p in (out / ".drillscope-owner", tmp_path / ".res.k1ll3d" / ".drillscope-owner",
              tmp_path / ".res.k1ll3d" / "estimates.parquet"):
        os.utime(p, (then, then))
    code = main(["analyze", str(LOG), "--out", str(out), "--viewer", "none", "--no-report"])
    err = capsys.readouterr().err
    if taken:
        assert code == 0
        assert "which wrote nothing for 2.0 h (the lease for another host's claim is 1 h); taken over." in err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["res"] and (out / "summary.json").is_file()
    else:
        assert code == 2
        assert_cli_error(err, out)
        assert "claimed by process 4000000 on host worker-7.cluster" in err
        assert sorted(p.name for p in out.iterdir()) == [".drillscope-owner"]


def test_claim_whose_process_id_was_reused_is_stale(tmp_path, capsys):
    """A claim of this host whose process id now belongs to another process (a different
    start time, Linux) is stale: taken over, said so."""
    from drillscope.pipeline.outputs import _proc_start

    started = _proc_start(os.getppid())
    if started is None:
        pytest.skip("process start times need Linux's /proc")
    out = tmp_path / "res"
    _claim(out, pid=os.getppid(), host=socket.gethostname(), proc_start=started + 1)
    assert main(["analyze", str(LOG), "--out", str(out), "--viewer", "none", "--no-report"]) == 0
    assert "its process id now belongs to another process); taken over." in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_force_takes_over_a_live_claim(tmp_path):
    """A claim of a live process (here this test's parent) is left without --force and taken
    over with it."""
    from drillscope.pipeline.outputs import _proc_start

    out = tmp_path / "res"
    _claim(out, pid=os.getppid(), host=socket.gethostname(), proc_start=_proc_start(os.getppid()))
    assert _analyze(LOG, out) == 2
    assert _analyze(LOG, out, "--force") == 0
    assert (out / "summary.json").is_file()


@pytest.mark.parametrize("case", ["dangling", "proc", "dots", "dot", "file_parent"])
def test_output_location_faults_are_one_sentence(tmp_path, monkeypatch, capsys, case):
    monkeypatch.chdir(tmp_path)
    log = tmp_path / "log.csv"
    shutil.copy(LOG, log)
    args = ["analyze", str(log), "--viewer", "none", "-q"]
    if case == "dangling":
        (tmp_path / "link").symlink_to(tmp_path / "nowhere")
        args += ["--out", "link"]
        where = "is a symbolic link"
    elif case == "proc":
        args += ["--out", "/proc/x"]
        where = "failed"
    elif case in ("dots", "dot"):
        name = tmp_path / ("...csv" if case == "dots" else "..csv")
        shutil.copy(LOG, name)
        args[1] = str(name)
        where = "gives no usable output folder name"
    else:
        (tmp_path / "afile").write_text("x")
        args += ["--out", "afile/res"]
        where = "is a file, not a folder"
    assert main(args) == 2
    err = capsys.readouterr().err
    assert_cli_error(err)
    assert where in err
    assert not (tmp_path / "drillscope-out").exists()


@pytest.fixture(params=["kernel", "injected"])
def read_only_place(request, tmp_path, monkeypatch):
    """A folder that cannot be written, and the cause the message must give. ``kernel``:
    as root (CI) a read-only tmpfs mounted there when ``mount`` works (EROFS from the
    kernel itself; skipped where it does not), as another user a folder without write
    permission (EACCES). ``injected``: every directory creation under it fails with EROFS
    (injected where the output location is made: ``os.mkdir`` and ``tempfile.mkdtemp``),
    so the read-only case runs everywhere."""
    import errno
    import subprocess
    import tempfile

    place = tmp_path / "locked"
    place.mkdir()
    kernel = request.param == "kernel"
    if kernel and os.geteuid() != 0:
        place.chmod(0o555)
        yield place, "Permission denied"
        place.chmod(0o755)
        return
    mounted = kernel and shutil.which("mount") is not None and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(place)], capture_output=True).returncode == 0
    if kernel and not mounted:
        pytest.skip("mount -t tmpfs is not permitted here (the injected case covers it)")
    if not mounted:
        real_mkdir, real_mkdtemp = os.mkdir, tempfile.mkdtemp

        def under(p) -> bool:
            return p is not None and Path(os.path.abspath(p)).is_relative_to(place)

        def mkdir(p, *args, **kwargs):
            if under(p):
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(p))
            return real_mkdir(p, *args, **kwargs)

        def mkdtemp(suffix=None, prefix=None, dir=None):
            if under(dir):
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dir))
            return real_mkdtemp(suffix, prefix, dir)

        monkeypatch.setattr(os, "mkdir", mkdir)
        monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    try:
        yield place, os.strerror(errno.EROFS)
    finally:
        if mounted:
            subprocess.run(["umount", str(place)], check=False)


def test_read_only_location_is_one_sentence(read_only_place, capsys):
    """A read-only place (as root: a read-only file system, which root cannot write either)
    is one sentence naming the folder and the cause, exit 2, before any work."""
    place, cause = read_only_place
    out = place / "res"
    assert _analyze(LOG, out) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, out)
    assert f"failed ({cause}" in err
    assert not out.exists()


def test_disk_full_while_writing_estimates_is_one_sentence(tmp_path, monkeypatch, capsys):
    import errno

    from drillscope.pipeline import tables

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tables, "write_table", full)  # on the background thread (tables.start_table)
    out = tmp_path / "res"
    assert _analyze(LOG, out) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, out)
    assert "writing the results failed (No space left on device)" in err
    assert list(tmp_path.iterdir()) == []  # no claim, no temporary folder left


def test_mount_point_with_force_is_refused(tmp_path, monkeypatch, capsys):
    out = tmp_path / "mnt"
    out.mkdir()
    real = os.path.ismount
    monkeypatch.setattr(os.path, "ismount", lambda p: str(p) == str(out) or real(p))
    assert _analyze(LOG, out, "--force") == 2
    assert "is a mount point" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mnt"]


# --------------------------------------------------------------------------- long lines, slow logs

@pytest.mark.parametrize("chunked", [False, True])
def test_header_line_of_100000_columns(tmp_path, chunked):
    n = 100_000  # a 1.9 MB header line (was: "no data rows after the header (line 1)")
    header = ["TIME", "RPM", "TQ (kN.m)"] + [f"extra_channel_{i}" for i in range(n - 3)]
    rows = [",".join([f"{k * 0.1:g}", f"{100 + k % 7}", f"{30 + k % 5}.5"] + ["1"] * (n - 3)) for k in range(6)]
    path = tmp_path / "wide.csv"
    path.write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")
    if chunked:
        from drillscope_csv.reader import csv_chunks

        pieces = csv_chunks(path, rows=2)
        speed = np.concatenate([c.values["surface_speed"] for c in pieces])
    else:
        speed = reader_for(path).read(path)["surface_speed"]
    assert speed.size == 6 and speed[1] == pytest.approx(101 * 2 * np.pi / 60)


def test_slow_log_names_the_file_and_the_setting(tmp_path, capsys):
    """A 0.1 Hz log is analysed (its windows unresolved, issue 16); a window it cannot hold
    (5 s: less than two samples) is refused in one sentence naming the file and the setting."""
    path = tmp_path / "slow.csv"
    path.write_text("TIME,RPM,TQ (kN.m)\n" + "".join(f"{10 * k},{100 + k % 7},{30 + k % 5}.5\n" for k in range(400)))
    assert main(["analyze", str(path), "--out", str(tmp_path / "ok"), "--viewer", "none", "--no-report", "-q"]) == 0
    assert main(["analyze", str(path), "--out", str(tmp_path / "res"), "--viewer", "none", "-q", "--window", "5"]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, path)
    assert "--window, or window_s in the --detector file" in err and "(20 s)" in err


# --------------------------------------------------------------------------- plausibility

@pytest.fixture(scope="module")
def stick_slip():
    import pandas as pd

    frame = pd.read_csv(SAMPLES / "stick_slip.csv")
    return (frame["time [s]"].to_numpy(), frame["surface_speed [rad/s]"].to_numpy(),
            frame["surface_torque [N·m]"].to_numpy())


def _csv(path: Path, t, speed, torque, speed_unit="rad/s", torque_unit="N·m") -> Path:
    body = "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), speed.tolist(), torque.tolist()))
    path.write_text(f"time [s],surface_speed [{speed_unit}],surface_torque [{torque_unit}]\n" + body)
    return path


def _implausible(path: Path) -> list[str]:
    return [w for w in reader_for(path).read(path).warnings if "implausible" in w or "straight lines" in w]


def test_plausible_logs_raise_no_warning():
    for path in sorted(SAMPLES.glob("*.csv")) + sorted(SAMPLES.glob("*.mcap")):
        assert _implausible(path) == [], path


def test_speed_in_rpm_labelled_rad_per_s(stick_slip, tmp_path):
    t, speed, torque = stick_slip
    (found,) = _implausible(_csv(tmp_path / "rpm.csv", t, speed * 60 / (2 * np.pi), torque))
    assert found.startswith("surface_speed: implausible (median 108.4 rad/s, 1035 rpm, while rotating")
    assert "likely in rpm labelled rad/s (as rpm: 11.3 rad/s)" in found


def test_torque_in_newton_metres_labelled_kilo(stick_slip, tmp_path):
    t, speed, torque = stick_slip
    (found,) = _implausible(_csv(tmp_path / "knm.csv", t, speed, torque, torque_unit="kN·m"))
    assert "median 4.167e+07 N·m while rotating" in found and "likely in N·m labelled kN·m" in found
    (found,) = _implausible(_csv(tmp_path / "small.csv", t, speed, torque / 1e4))  # kN·m / 10 labelled N·m
    assert "likely in kN·m labelled N·m" in found


def test_log_interpolated_from_a_slower_one(stick_slip, tmp_path):
    t, speed, torque = stick_slip
    fine = np.arange(0.0, 20.0, 0.001)  # 20 s of the 20 Hz log, linearly interpolated to 1 kHz
    path = _csv(tmp_path / "interp.csv", fine, np.interp(fine, t, speed), np.interp(fine, t, torque))
    (found,) = _implausible(path)
    assert "% of the moving samples lie on straight lines" in found
    assert "the knots lie 50 samples apart, so the source was about 20 Hz" in found


def _hostile_unit_logs(stick_slip, folder: Path) -> dict[str, Path]:
    """The three silent mistakes of issue 14 (item 12) as CSV files of the sample log three
    times over (450 s: several chunks of 120 s)."""
    t, speed, torque = stick_slip
    step = t[1] - t[0]
    t = np.concatenate([t + k * (t[-1] + step) for k in range(3)])
    speed, torque = np.tile(speed, 3), np.tile(torque, 3)
    fine = np.arange(0.0, t[-1], 0.005)  # linearly interpolated from 20 Hz to 200 Hz
    return {"rpm": _csv(folder / "rpm.csv", t, speed * 60 / (2 * np.pi), torque),
            "knm": _csv(folder / "knm.csv", t, speed, torque, torque_unit="kN·m"),
            "interp": _csv(folder / "interp.csv", fine, np.interp(fine, t, speed), np.interp(fine, t, torque))}


def test_plausibility_read_in_pieces_equals_whole(stick_slip, tmp_path):
    """drillscope.io.plausibility.Plausibility fed the pieces of a chunked read gives the
    warnings, to the digit, that the whole read gives, once a first pass has settled which
    channels are beyond their limit throughout (pieces of 700 rows: the interpolated
    log's knots and the strided medians cross piece boundaries)."""
    from drillscope.io.plausibility import Plausibility
    from drillscope_csv.reader import csv_chunks

    for name, path in _hostile_unit_logs(stick_slip, tmp_path).items():
        whole = _implausible(path)
        pieces = csv_chunks(path, rows=700)
        for _ in pieces:  # a first pass settles which channels are beyond their limit throughout
            pass          # (drillscope.io.chunks.ChunkedLog.keep_beyond), as the chunked analysis does
        acc = Plausibility(pieces.channels)
        for piece in pieces:
            acc.add(piece.time, piece.values)
        assert len(whole) == 1 and acc.warnings() == whole, name


def test_plausibility_on_the_chunked_path(stick_slip, tmp_path):
    """analyze --chunk gives the same plausibility warnings as the whole log's analysis
    (it gave none: docs/reliability.md's former limit), and the same counts."""
    for name, path in _hostile_unit_logs(stick_slip, tmp_path).items():
        docs = []
        for chunk in ("off", "120"):
            out = tmp_path / f"{name}-{chunk}"
            assert main(["analyze", str(path), "--out", str(out), "--chunk", chunk, "--viewer", "none", "--no-report",
                         "-q"]) == 0
            docs.append(read_summary(out))
        whole, chunked = ([w for w in d["warnings"] if "implausible" in w or "straight lines" in w] for d in docs)
        assert len(whole) == 1 and chunked == whole, name
        assert docs[1]["warnings"] == docs[0]["warnings"], name  # every other warning too
        assert docs[1]["estimator"]["counts"] == docs[0]["estimator"]["counts"], name
        assert any(h.startswith("analysed in 3 chunks") for h in docs[1]["history"]), docs[1]["history"]


# --------------------------------------------------------------------------- markup in names

def test_opening_markup_in_names_prints_literally(tmp_path, capsys):
    """A name with an opening rich tag ('[bold red]b.csv' printed as 'b.csv', issue 14 item
    10) shows as it is named, in the summary line and in an error sentence."""
    good = tmp_path / "[bold red]b.csv"
    shutil.copy(LOG, good)
    assert main(["analyze", str(good), "--out", str(tmp_path / "a"), "--viewer", "none", "--no-report"]) == 0
    assert f"{good}: 3001 samples" in capsys.readouterr().out
    bad = tmp_path / "[bold red]bad.csv"
    bad.write_text("TIME,RPM\nx,y\n")
    assert main(["analyze", str(bad), "--out", str(tmp_path / "b"), "--viewer", "none", "--no-report"]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, bad)
