"""Hostile cells and faults: non-finite values, what listens, dying workers, output folders."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_cli_error
from drillscope.cli import main
from drillscope.formats import reader_for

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
    doc = json.loads((out / "summary.json").read_text())
    clean = tmp_path / "clean"
    assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "--out", str(clean), "--quiet", "--no-report",
                 "--viewer", "none"]) == 0
    ref = json.loads((clean / "summary.json").read_text())
    # three missing speed samples of 3000: the same class, the SSI within 5 % (was: every
    # estimate NaN and "critical" for 100 % of the time)
    assert doc["overall"]["severity"] == ref["overall"]["severity"]
    assert doc["overall"]["ssi"] == pytest.approx(ref["overall"]["ssi"], rel=0.05)
    assert "estimator: 3 samples without surface speed predicted through" in doc["warnings"]


def test_non_finite_values_in_mcap(tmp_path):
    from drillscope.log import Channel, Log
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
