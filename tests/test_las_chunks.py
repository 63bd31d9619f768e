"""The LAS plugin in pieces: the chunked reader (drillscope_las.reader.las_chunks) gives the
whole-file reader's samples to the bit, and its warnings and counts after a full pass;
layouts it cannot stream are left to the whole-file reader (``None``); a hostile ~ASCII
section ends in one sentence; the estimates table is written as it comes, the bytes the
former whole-table writer wrote, without holding the table."""

from __future__ import annotations

import io
import json
import math
import os
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import lasio
import numpy as np
import pyarrow as pa
import pytest
from conftest import assert_cli_error, assert_one_sentence

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.estimation.estimator import STD_COLUMNS
from drillscope.io import CHUNK_ROWS, ChunkedLog, Log, qc
from drillscope.io.formats import capabilities, check_plugin, plugins, reader_for
from drillscope_las import LasFormat, blocks
from drillscope_las.reader import NULL, LasTableWriter, las_chunks, read_las, write_las

RPM = 2 * math.pi / 60
# Estimates of a chunk and of the whole log differ by rounding only (tests/test_longlog.py)
ESTIMATE_RTOL = 1e-6


def las_text(curves: list[tuple[str, str]], rows: list[str], well: str = "", version: str = "2.0",
             wrap: str = "NO", extra_version: str = "") -> str:
    """A LAS file: ``curves`` (mnemonic, unit), then ``rows`` as they are."""
    return (f"~Version\n VERS. {version} : CWLS LAS\n WRAP. {wrap} : one line per step\n{extra_version}"
            "~Well\n NULL. -999.25 : null\n WELL. Chunk Well : well\n SRVC. Pason : service company\n" + well
            + "~Curve\n" + "".join(f" {m}.{u} : curve\n" for m, u in curves) + "~ASCII\n"
            + "".join(r + "\n" for r in rows))


def _write(path: Path, text: str) -> Path:
    path.write_bytes(text.encode("latin-1"))
    return path


def _elapsed_rows(n: int, seed: int, damaged: bool) -> list[str]:
    """Elapsed seconds from 12.5 s (an offset to remove), 10 Hz: rotary speed [rpm] in 17
    digits, torque [kft.lbf] in 6, weight on bit [klbf]; the NULL value, other null
    sentinels and ``nan`` cells; with ``damaged`` also what policy lenient repairs (a
    repeated and a backward stamp, a row without time, text cells, an infinite cell)."""
    rng = np.random.default_rng(seed)
    t = 12.5 + np.arange(n) * 0.1
    rpm = 120 + 15 * np.sin(t / 7) + rng.standard_normal(n)
    tq = 8 + rng.standard_normal(n)
    wob = 20 + rng.standard_normal(n)
    cells = [[f"{a:.17g}", f"{b:.17g}", f"{c:.6f}", f"{d:.3f}"] for a, b, c, d in zip(t, rpm, tq, wob)]
    for k in rng.choice(n, n // 40, replace=False):
        cells[k][1] = "-999.25"
    for k in rng.choice(n, n // 60, replace=False):
        cells[k][2] = "-999.25"
    for k in rng.choice(n, n // 90, replace=False):
        cells[k][3] = "-9999"
    for k in rng.choice(n, 7, replace=False):
        cells[k][2] = "nan"
    if damaged:
        cells[n // 3][0] = cells[n // 3 - 1][0]  # repeated
        cells[n // 2][0] = "1.0"  # backward
        cells[2 * n // 3][0] = "-999.25"  # no time
        cells[n - 5][1] = "n/a"  # text
        cells[n - 3][2] = "x"
        cells[n // 4][3] = "inf"
    return [" ".join(row) for row in cells]


def _gather(chunked: ChunkedLog) -> tuple[np.ndarray, dict[str, np.ndarray], int]:
    pieces = list(chunked)
    if chunked.keep_beyond:  # a channel beyond any rig's limit throughout: the first pass was provisional
        pieces = list(chunked)
    time = np.concatenate([p.time for p in pieces])
    values = {role: np.concatenate([p.values[role] for p in pieces]) for role in chunked.channels}
    return time, values, len(pieces)


def _bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, np.float64).view(np.int64)


def assert_same_as_whole(path: Path, policy: str = "strict", rows: int = CHUNK_ROWS) -> tuple[Log, ChunkedLog, int]:
    """The pieces of ``path`` carry the whole-file reader's samples (the same bits), channel
    descriptions, start time and metadata; their warnings, with what drillscope.io.qc.finish
    adds for the whole log (the core's part on the chunked path), are the whole read's, and
    their history is its history read in pieces. Twice: a ChunkedLog opens as often as asked."""
    whole = reader_for(path).read(path, policy=policy)
    chunked = reader_for(path).chunks(path, policy=policy, rows=rows)
    assert chunked is not None
    for _ in range(2):
        time, values, n_pieces = _gather(chunked)
        assert np.array_equal(_bits(time), _bits(whole.time))
        assert set(values) == set(whole.channels)
        for role, ch in whole.channels.items():
            assert np.array_equal(_bits(values[role]), _bits(ch.values)), role
    for role, ch in whole.channels.items():
        got = chunked.channels[role]
        assert (got.unit, got.source_name, got.source_unit, got.conversion) == (
            ch.unit, ch.source_name, ch.source_unit, ch.conversion), role
    assert chunked.start_time == whole.start_time and chunked.metadata == whole.metadata
    assert chunked.source == whole.source and chunked.reader == whole.reader == "las"
    assert [h.split(", in pieces of about ")[0] for h in chunked.history] == whole.history
    assert chunked.history[0].endswith(f", in pieces of about {rows} rows")
    finished = Log(time, {role: replace(ch, values=values[role]) for role, ch in chunked.channels.items()},
                   start_time=chunked.start_time, source=chunked.source, warnings=list(chunked.warnings))
    assert qc.finish(finished).warnings == whole.warnings
    return whole, chunked, n_pieces


# --------------------------------------------------------------------------- the same samples


def test_the_plugin_declares_chunks() -> None:
    plugin = plugins()["las"]
    assert isinstance(plugin, LasFormat)
    check_plugin(plugin)
    assert capabilities(plugin) == ("read", "chunks", "write", "write_table")


@pytest.mark.parametrize("rows", [64, 5000, CHUNK_ROWS])
@pytest.mark.parametrize("policy", ["strict", "lenient"])
def test_chunked_equals_whole_elapsed_seconds(tmp_path: Path, policy: str, rows: int) -> None:
    """Elapsed seconds with nulls, an absolute DATE in ~Well and a time offset; under policy
    lenient also the repairs, some of them in later pieces than the first."""
    curves = [("ETIM", "s"), ("TD_RPM", "rpm"), ("TQ", "kft.lbf"), ("WOB", "klbf")]
    path = _write(tmp_path / "elapsed.las", las_text(curves, _elapsed_rows(20_000, 1, policy == "lenient"),
                                                     well=" DATE. 2024-05-01T12:00:00+02:00 : start\n"))
    whole, chunked, n_pieces = assert_same_as_whole(path, policy, rows)
    assert n_pieces > 1 if rows < 20_000 else n_pieces == 1
    assert whole.start_time.isoformat() == "2024-05-01T10:00:12.500000+00:00"
    warnings = " ".join(chunked.warnings)
    for role, count, what in (("surface_speed", 500, "null values (-999.25) set missing"),
                              ("surface_torque", 7, "empty cells left missing"),
                              ("wob", 222, "null values (-9999) set missing")):
        # (lenient drops a few rows, and their nulls are not counted)
        assert f"{role}: {count if policy == 'strict' else ''}" in warnings and f" {what}" in warnings, role
    if policy == "lenient":
        for fragment in ("TD_RPM: 1 non-numeric cell set missing (first at data row 19996)",
                         "time: 1 row with a backward time step dropped (first at data row 10001)",
                         "time: 1 row with a repeated time stamp dropped", "time: 1 row without a time stamp",
                         "wob: 1 non-finite cell"):
            assert fragment in warnings, (fragment, chunked.warnings)
    assert "time offset 12.5 s removed" in chunked.history[0]


def _iso_rows(n: int, seed: int, damaged: bool, clock: bool = False) -> list[str]:
    """Date-time stamps at 5 Hz in a zone (+02:00) with fractions of a second, across midnight;
    nulls; with ``clock`` a DATE curve and a clock time instead; with ``damaged`` an
    unreadable stamp, a repeated one and a text cell."""
    rng = np.random.default_rng(seed)
    start = np.datetime64("2024-05-01T23:40:00")
    stamps = start + (np.arange(n) * 200).astype("timedelta64[ms]")
    rpm = 90 + rng.standard_normal(n)
    tq = 12 + rng.standard_normal(n)
    rows = []
    for k in range(n):
        text = str(stamps[k])
        date, clock_time = text.split("T")
        a = f"{rpm[k]:.17g}" if k % 53 else "-999.25"
        b = f"{tq[k]:.5f}" if k % 71 else "-999.25"
        rows.append(f"{clock_time} {date} {a} {b}" if clock else f"{text}+02:00 {a} {b}")
    if damaged:
        rows[1] = rows[1].replace("2024-05-01", "2024-04-30")  # a day back: the earliest stamp, dropped
        rows[n // 2] = "noon 90 12" if not clock else "noon 2024-05-02 90 12"
        rows[n // 3] = rows[n // 3 - 1]
        rows[n - 2] = rows[n - 2].rsplit(" ", 1)[0] + " x"
    return rows


@pytest.mark.parametrize("rows", [64, 3000])
@pytest.mark.parametrize("policy", ["strict", "lenient"])
def test_chunked_equals_whole_iso_date_time(tmp_path: Path, policy: str, rows: int) -> None:
    rows_text = _iso_rows(8000, 2, policy == "lenient")
    path = _write(tmp_path / "iso.las", las_text([("TIME", ""), ("RPM", "rpm"), ("TQ", "kN.m")], rows_text))
    whole, chunked, n_pieces = assert_same_as_whole(path, policy, rows)
    assert n_pieces > 1
    assert whole.start_time.isoformat() == "2024-05-01T21:40:00+00:00"
    assert "surface_speed: 151 null values (-999.25) set missing" in chunked.warnings
    if policy == "lenient":
        assert "time: 1 row without a time stamp dropped" in chunked.warnings
        assert "TQ: 1 non-numeric cell set missing (first at data row 7999)" in chunked.warnings


def test_chunked_equals_whole_date_and_clock_time(tmp_path: Path) -> None:
    """A DATE curve beside a clock-time index (the two joined), lenient repairs."""
    path = _write(tmp_path / "clock.las", las_text([("TIME", ""), ("DATE", ""), ("RPM", "rpm"), ("TQ", "kN.m")],
                                                   _iso_rows(3000, 3, True, clock=True)))
    whole, _, n_pieces = assert_same_as_whole(path, "lenient", 500)
    assert n_pieces > 1 and whole.start_time.isoformat() == "2024-05-01T23:40:00+00:00"


def _rows(n: int, fmt: Callable[[int], str]) -> list[str]:
    return [fmt(k) for k in range(n)]


#: Cells of a number column that holds text: numbers lasio writes back as text (a spelling
#: float() reads but pandas does not), text, and null words.
ODD_RPM = {250: "1_00", 251: "n/a", 252: "NULL", 253: "nan", 254: "0099.50"}
#: Layouts lasio reads that the block reader must read alike: name -> (LAS text, policy).
ODD = {
    "comments and control characters": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")], [
        "# a comment line", *_rows(300, lambda k: f"{k * 0.5} {100 + k % 7} {10 + k % 3}" if k % 50 else
                                   f"\x1a{k * 0.5} {100 + k % 7} {10 + k % 3}"), "#last"]), "strict"),
    "CRLF line ends": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                _rows(400, lambda k: f"{k} {100 + k % 9} {10 + k % 4}")).replace("\n", "\r\n"),
                       "strict"),
    "CR line ends": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                              _rows(400, lambda k: f"{k} {100 + k % 9} {10 + k % 4}")).replace("\n", "\r"), "strict"),
    "rows across lines": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                   _rows(400, lambda k: f"{k} {100 + k % 9}\n{10 + k % 4}" if k % 3 else
                                         f"{k} {100 + k % 9} {10 + k % 4}")), "strict"),
    "text cells, quotes, spellings": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m"), ("CODE", "")],
                                               _rows(400, lambda k: f"{k} {ODD_RPM.get(k, 100 + k % 9)} "
                                                     f"{'x' if k == 390 else '+1.5E1'} "
                                                     f"{chr(34) + 'on bottom' + chr(34) if k % 2 else 7}")),
                                      "lenient"),
    "more columns than curves": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                          _rows(300, lambda k: f"{k} {100 + k % 9} {10 + k % 4} 5")), "lenient"),
    "fewer columns than curves": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m"), ("WOB", "klbf")],
                                           _rows(300, lambda k: f"{k} {100 + k % 9} {10 + k % 4}")), "lenient"),
    "NUL bytes and a null index": (las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                            _rows(300, lambda k: f"{k} {100 + k % 9} {10 + k % 4}" if k % 97 else
                                                  f"-999.25 {100 + k % 9}\x00 \x00")), "lenient"),
    "minutes, null values of every kind": (las_text([("ETIM", "min"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                                    _rows(300, lambda k: f"{k / 60:.6f} {100 + k % 9} "
                                                          f"{(-999.25, -9999, 1e30, 'NULL', 'inf')[k % 5]}")),
                                           "lenient"),
}


@pytest.mark.parametrize("name", sorted(ODD))
def test_chunked_equals_whole_odd_layouts(name: str, tmp_path: Path) -> None:
    text, policy = ODD[name]
    path = _write(tmp_path / "odd.las", text)
    assert_same_as_whole(path, policy, rows=64)


def test_chunked_equals_whole_written_log(tmp_path: Path, sim_log: Log) -> None:
    """drillscope's own LAS (write_las: SI units, 17 digits, a NaN as the NULL value)."""
    path = tmp_path / "sim.las"
    write_las(sim_log, path)
    whole, _, _ = assert_same_as_whole(path, rows=100)
    np.testing.assert_array_equal(whole["surface_torque"], sim_log["surface_torque"])


@pytest.fixture(scope="module")
def sim_log() -> Log:
    from drillscope.io.log import Channel

    rng = np.random.default_rng(7)
    n = 500
    torque = 5e3 + 100 * rng.standard_normal(n)
    torque[17] = np.nan
    return Log(np.arange(n) * 0.01, {"surface_speed": Channel(10 + rng.standard_normal(n), "rad/s", "", "rad/s"),
                                     "surface_torque": Channel(torque, "N·m", "", "N·m")})


# --------------------------------------------------------------------------- analyze --chunk


@pytest.fixture(scope="module")
def rig_las(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """10 minutes at 20 Hz of a simulated stick-slip run as a Pason-style LAS: elapsed
    seconds, rpm and kft.lbf, 17 digits, nulls (a blind run of 15 s and scattered ones)."""
    from drillscope.sim.integrate import initial_state, integrate
    from drillscope.sim.scenario import load_preset

    sc = load_preset("pi")
    tr = integrate(sc.string, sc.controller, 600.0, 20.0, state0=initial_state())
    rng = np.random.default_rng(11)
    n = tr.t.size
    rpm = (tr.states[:, 4] + rng.normal(0.0, sc.noise.speed, n)) / RPM
    kftlbf = (tr.aux[:, 0] + rng.normal(0.0, sc.noise.torque, n)) / 1355.8179483314004
    rows = [f"{t:.17g} {a:.17g} {b:.17g}" for t, a, b in zip(tr.t, rpm, kftlbf)]
    for k in [*range(4000, 4300), *rng.choice(3000, 30, replace=False)]:
        rows[k] = rows[k].split(" ")[0] + " -999.25 -999.25"
    path = tmp_path_factory.mktemp("rig") / "rig.las"
    return _write(path, las_text([("TIME", "s"), ("Top_Drive_RPM", "rpm"), ("Top_Drive_Torque", "kft.lbf")], rows))


def _windows(out: Path, doc: dict[str, Any]) -> list[dict[str, Any]]:
    """The summary's windows: in the document, or in the table it names."""
    if "windows" in doc:
        return list(doc["windows"])
    import csv

    with open(out / doc["windows_table"]["path"], newline="") as handle:
        return list(csv.DictReader(handle))


def test_analyze_chunked_las_equals_whole(rig_las: Path, tmp_path: Path) -> None:
    """drillscope analyze FILE.las --chunk 120 gives the summary figures of --chunk off, and
    its estimates table, written in pieces as LAS, the whole run's table."""
    docs, tables = [], []
    for chunk in ("off", "120"):
        out = tmp_path / chunk
        assert main(["analyze", str(rig_las), "--out", str(out), "--chunk", chunk, "--format", "las", "--viewer",
                     "none", "--no-report", "--quiet"]) == 0
        docs.append(json.loads((out / "summary.json").read_text()))
        tables.append(lasio.read(str(out / "estimates.las"), mnemonic_case="preserve"))
        names = {p.name for p in out.iterdir()}
        assert {"estimates.las", "summary.json"} <= names and not [n for n in names if n.endswith((".tmp", ".rows"))]
    whole, chunked = docs
    assert any(h.startswith("analysed in 5 chunks") for h in chunked["history"]), chunked["history"]
    assert [h.split(", in pieces of")[0] for h in chunked["history"] if not h.startswith("analysed in ")] == \
        whole["history"]
    # the chunked table was written before the model fit was known, and a plugin's table is not read back
    # to widen its bands (drillscope.pipeline.tables.rescale_table): said so, and the only difference
    scale = whole["model_fit"]["applied_scale"]
    note = (f"The estimates table (las, a plugin's format, cannot be read back) keeps the model's ±2σ bands; scale "
            f"them by {scale:.3g} (model_fit.applied_scale), or analyze the log whole (--chunk off).")
    assert [w for w in chunked["warnings"] if w != note] == whole["warnings"]
    assert (note in chunked["warnings"]) == (scale != 1.0)
    assert "surface_speed: 330 null values (-999.25) set missing" in whole["warnings"]
    assert chunked["overall"].keys() == whole["overall"].keys()
    for key, value in whole["overall"].items():
        if isinstance(value, float):
            assert chunked["overall"][key] == pytest.approx(value, rel=1e-8, abs=1e-12), key
        else:
            assert chunked["overall"][key] == value, key
    windows = [_windows(tmp_path / chunk, doc) for chunk, doc in (("off", whole), ("120", chunked))]
    assert [w["severity"] for w in windows[1]] == [w["severity"] for w in windows[0]]
    assert len(windows[0]) >= 4 and len({w["severity"] for w in windows[0]}) >= 2
    for a_window, b_window in zip(*windows):
        for key in ("t_start", "t_end", "ssi", "stick_fraction"):
            x, y = float(a_window[key] or "nan"), float(b_window[key] or "nan")
            assert x == pytest.approx(y, rel=1e-8, abs=1e-12, nan_ok=True), key
    a, b = tables
    assert [c.mnemonic for c in a.curves] == [c.mnemonic for c in b.curves] and a.data.shape == b.data.shape
    for curve in a.curves:
        x, y = a[curve.mnemonic], b[curve.mnemonic] * (scale if curve.mnemonic in STD_COLUMNS else 1.0)
        assert np.array_equal(np.isnan(x), np.isnan(y)), curve.mnemonic
        size = np.maximum(np.abs(x), 1e-3 * np.nanmax(np.abs(x)))
        assert np.nanmax(np.abs(x - y) / size) <= ESTIMATE_RTOL, curve.mnemonic


# --------------------------------------------------------------------------- read whole


#: Layouts left to the whole-file reader: name -> LAS text (each one lasio reads).
WHOLE_ONLY = {
    "depth-indexed": las_text([("DEPT", "ft"), ("RPM", "rpm"), ("WOB", "klbf")],
                              _rows(200, lambda k: f"{1000 + k * 0.5} {100 + k % 7} {20 + k % 3}")),
    "wrapped": las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                        _rows(200, lambda k: f"{k}\n {100 + k % 7} {10 + k % 3}"), wrap="YES"),
    "LAS 3.0": las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                        _rows(200, lambda k: f"{k} {100 + k % 7} {10 + k % 3}"), version="3.0"),
    "comma-delimited": las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                _rows(200, lambda k: f"{k},{100 + k % 7},{10 + k % 3}"),
                                extra_version=" DLM. COMMA : delimiter\n"),
}


@pytest.mark.parametrize("name", sorted(WHOLE_ONLY))
def test_layouts_read_whole(name: str, tmp_path: Path) -> None:
    path = _write(tmp_path / "whole.las", WHOLE_ONLY[name])
    assert las_chunks(path) is None
    if name != "comma-delimited":  # lasio counts its columns at white space
        log = reader_for(path).read(path)
        assert len(log) == 200


def test_a_header_longer_than_the_cap_is_read_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(blocks, "MAX_HEADER", 1 << 16)
    other = "".join(f" P{k}. {k} : parameter\n" for k in range(6000))
    path = _write(tmp_path / "long.las", las_text([("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                                  ["0 100 10", "1 101 11"], well=other))
    assert path.stat().st_size > 1 << 17 and las_chunks(path) is None


# --------------------------------------------------------------------------- hostile ~ASCII


def _hostile(tmp_path: Path, rows: list[str], curves: list[tuple[str, str]] | None = None) -> Path:
    return _write(tmp_path / "hostile.las", las_text(curves or [("TIME", "s"), ("RPM", "rpm"), ("TQ", "kN.m")],
                                                     rows))


def _chunk_error(path: Path, policy: str = "strict", rows: int = 64) -> str:
    with pytest.raises(FormatError) as info:
        pieces = las_chunks(path, policy=policy, rows=rows)
        assert pieces is not None
        for _ in pieces:
            pass
    assert_one_sentence(str(info.value), path)
    return str(info.value)


def test_a_truncated_ascii_section_is_one_sentence(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The file cut in its last row: both readers refuse it in the same sentence (lasio's
    own error was a traceback's first line), and analyze prints one line."""
    good = _rows(5000, lambda k: f"{k * 0.1:.1f} {100 + k % 7} {10 + k % 3}")
    path = _hostile(tmp_path, good + ["500.0 101"])
    message = _chunk_error(path)
    assert message == (f"{path}: the ~ASCII section holds 15002 values, not a whole number of rows of 3 columns (the "
                       "last row has 2); complete or delete the row cut short, or check that ~Curve defines one curve "
                       "per data column.")
    with pytest.raises(FormatError) as info:
        read_las(path)
    assert str(info.value) == message
    assert main(["analyze", str(path), "--out", str(tmp_path / "out"), "--chunk", "120", "--viewer", "none"]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, path)
    assert "not a whole number of rows" in err and not (tmp_path / "out").exists()


def test_crafted_ascii_sections_are_one_sentence(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    good = _rows(3000, lambda k: f"{k * 0.1:.1f} {100 + k % 7} {10 + k % 3}")
    # a section after the data (an ~Other, a second ~A): lasio ends the data there and reads on as
    # header, so the file is left to the whole read, which reads it as lasio does
    for after in (["~Other", "see you"], ["~A", "300.0 100 10"]):
        path = _hostile(tmp_path, good + after)
        assert las_chunks(path) is None
        reader_for(path).read(path, policy="lenient")  # as lasio reads it (its last ~A), without an error
    # a line without an end, longer than the reader takes
    monkeypatch.setattr(blocks, "MAX_LINE", 1 << 20)
    endless = _hostile(tmp_path, good)
    endless.write_bytes(endless.read_bytes() + b"1 " * 600_000)  # no line end
    message = _chunk_error(endless)
    assert "the ~ASCII line after data row 3000 is longer than 1 MiB" in message
    # far more columns than curves: refused before lasio makes a curve of each (its time grows as their cube)
    wide = _hostile(tmp_path, ["1 " * 500] * 3)
    message = _chunk_error(wide, "lenient")
    assert "the ~ASCII rows have 500 columns for the 3 curves of ~Curve" in message
    with pytest.raises(FormatError) as info:
        read_las(wide, policy="lenient")
    assert str(info.value) == message


#: Damage deep in the file: the chunked reader names the row the whole-file reader names.
DEEP = {
    "bad cell": (2500, "2500.0 101 ten", "data row 2501, TQ: 'ten' is not a number"),
    "time back": (2500, "12.0 101 10", "data row 2501: time goes back"),
}


@pytest.mark.parametrize("name", sorted(DEEP))
def test_damage_in_a_later_piece_names_its_row(name: str, tmp_path: Path) -> None:
    row, line, fragment = DEEP[name]
    rows = _rows(3000, lambda k: f"{k * 0.1:.1f} {100 + k % 7} {10 + k % 3}")
    rows[row] = line
    path = _hostile(tmp_path, rows)
    message = _chunk_error(path)
    assert fragment in message
    with pytest.raises(FormatError) as info:
        read_las(path)
    assert str(info.value) == message


def test_stamps_deep_in_the_file(tmp_path: Path) -> None:
    """An unreadable stamp in a later piece (strict) names its row; an index without one
    usable stamp (lenient) is refused in the whole reader's sentence."""
    rows = _iso_rows(3000, 4, False)
    rows[2800] = "later 90 12"
    path = _hostile(tmp_path, rows, [("TIME", ""), ("RPM", "rpm"), ("TQ", "kN.m")])
    assert "data row 2801, TIME: 'later' is not a time stamp" in _chunk_error(path)
    none = _hostile(tmp_path, [f"noon{k} 90 12" for k in range(300)], [("TIME", ""), ("RPM", "rpm"), ("TQ", "kN.m")])
    with pytest.raises(FormatError) as info:
        read_las(none, policy="lenient")
    assert _chunk_error(none, "lenient") == str(info.value)
    assert "data row 1, TIME: 'noon0' is not a time stamp" in str(info.value)


BAD = Path(__file__).parent / "data" / "bad_las"


@pytest.mark.parametrize("name", sorted(p.stem for p in BAD.glob("*.las")))
@pytest.mark.parametrize("policy", ["strict", "lenient"])
def test_broken_corpus_reads_alike_in_pieces(name: str, policy: str) -> None:
    """tests/data/bad_las: what the whole-file reader refuses, the chunked reader refuses in
    the same sentence; what it repairs (lenient), the pieces repair alike."""
    path = BAD / f"{name}.las"
    try:
        reader_for(path).read(path, policy=policy)
    except FormatError as exc:
        assert _chunk_error(path, policy) == str(exc)
        return
    assert_same_as_whole(path, policy, rows=2)


# --------------------------------------------------------------------------- the table writer


def reference_las_bytes(curves: list[tuple[str, np.ndarray, str, str]], well: dict[str, str]) -> bytes:
    """drillscope_las.reader._las_bytes as it was before the streaming writer (the whole
    table through lasio), kept here as the reference."""
    import unicodedata

    def ascii_(text: str) -> str:
        return unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")

    las = lasio.LASFile()
    for key, value in well.items():
        if key in las.well:
            las.well[key].value = value
        else:
            las.well.append(lasio.HeaderItem(key, value=value))
    las.well["NULL"].value = -999.25
    for mnemonic, values, unit, descr in curves:
        las.append_curve(mnemonic, np.asarray(values, np.float64),
                         unit={"N·m": "N.m", "m³/s": "m3/s"}.get(unit, ascii_(unit)), descr=ascii_(descr))
    buffer = io.StringIO()
    las.write(buffer, version=2.0, fmt="%.17g")
    return buffer.getvalue().encode("ascii")


def reference_table_bytes(pieces: list[Any], schema: Any) -> bytes:
    """The former LasTableWriter: the pieces held until close, then written whole."""
    units = json.loads((schema.metadata or {}).get(b"units", b"{}"))
    table = pa.concat_tables(pieces) if pieces else schema.empty_table()
    return reference_las_bytes([(name, table.column(name).to_numpy(zero_copy_only=False), units.get(name, ""),
                                 "drillscope estimate") for name in schema.names], {})


def _pieces(sizes: list[int], seed: int, schema: Any) -> list[Any]:
    rng = np.random.default_rng(seed)
    out, t0 = [], 100.0
    for n in sizes:
        cols = {name: rng.standard_normal(n) * 10.0 ** rng.integers(-25, 25, n) for name in schema.names}
        cols["time_s"] = t0 + np.arange(n) * 0.02
        t0 += n * 0.02
        for name in schema.names[1:4]:
            if n:
                cols[name][rng.integers(0, n, max(1, n // 8))] = np.nan
        if n > 3:
            cols[schema.names[-1]][:4] = [np.inf, -np.inf, -0.0, NULL]
        out.append(pa.Table.from_arrays([pa.array(cols[name]) for name in schema.names], schema=schema))
    return out


def _schema() -> Any:
    from drillscope.pipeline.tables import table_schema

    return table_schema()


@pytest.mark.parametrize("sizes", [[], [0], [1], [2], [1, 1], [3], [1, 0, 2, 5], [700, 1, 0, 1300, 64]])
def test_table_writer_writes_the_former_bytes(sizes: list[int], tmp_path: Path) -> None:
    schema = _schema()
    pieces = _pieces(sizes, len(sizes), schema)
    path = tmp_path / "estimates.las"
    writer = plugins()["las"].write_table(path, schema)
    for piece in pieces:
        writer.write_table(piece)
    writer.close()
    assert path.read_bytes() == reference_table_bytes(pieces, schema)
    assert os.listdir(tmp_path) == ["estimates.las"]
    if sum(sizes) > 1:  # and it reads back, with lasio and with drillscope
        las = lasio.read(str(path), mnemonic_case="preserve")
        table = pa.concat_tables(pieces)
        assert [c.mnemonic for c in las.curves] == schema.names and las.curves["surface_torque"].unit == "N.m"
        for name in schema.names:
            expected = table.column(name).to_numpy()
            np.testing.assert_array_equal(las[name], np.where(expected == NULL, np.nan, expected))
        back = read_las(path, policy="lenient")
        np.testing.assert_array_equal(back.time, table.column("time_s").to_numpy() - 100.0)


def test_table_writer_holds_one_piece(tmp_path: Path) -> None:
    """50 pieces of 20 000 rows: each is on disk when write_table returns, the writer keeps
    no table (pyarrow's memory is back where it was), and the file reads back."""
    units = {"time_s": "s", "surface_speed": "rad/s", "surface_torque": "N·m"}
    schema = pa.schema([(name, pa.float64()) for name in units], metadata={"units": json.dumps(units)})
    path = tmp_path / "big.las"
    writer = LasTableWriter(path, schema)
    rng = np.random.default_rng(5)
    baseline = pa.total_allocated_bytes()
    written = 0
    for k in range(50):
        n = 20_000
        piece = pa.table({"time_s": (k * n + np.arange(n)) * 0.01, "surface_speed": 10 + rng.standard_normal(n),
                          "surface_torque": 2e4 + 1e3 * rng.standard_normal(n)}, schema=schema)
        writer.write_table(piece)
        del piece
        size = os.fstat(writer._data.fileno()).st_size  # on disk as they come, not held
        assert written + n * (3 * 20 + 1) <= size <= written + n * (3 * 26 + 1)  # 3 values of 20 to 26 characters
        written = size
        assert pa.total_allocated_bytes() - baseline < 1 << 16
    assert not [name for name, value in vars(writer).items() if isinstance(value, (list, tuple)) and value
                and isinstance(value[0], (pa.Table, pa.RecordBatch))]
    assert writer.rows == 1_000_000 and len(writer._first) == 2
    writer.close()
    assert os.listdir(tmp_path) == ["big.las"] and path.stat().st_size > written
    found = blocks.data_start(path)  # the header alone (lasio scans a whole file for its sections)
    assert found is not None
    header = lasio.read(found[0], ignore_data=True)
    assert (header.well["STRT"].value, header.well["STOP"].value, header.well["STEP"].value) == (0.0, 9999.99, 0.01)
    chunked = las_chunks(path, rows=400_000)
    assert chunked is not None
    time, values, n_pieces = _gather(chunked)
    assert n_pieces >= 2 and time.size == 1_000_000
    np.testing.assert_array_equal(time, np.arange(1_000_000) * 0.01)


def test_table_writer_leaves_nothing_behind(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A failed piece, a close without rows and a failed close leave no temporary file."""
    schema = _schema()
    (piece,) = _pieces([50], 9, schema)
    # a piece that cannot be written (text in a number column): nothing on disk, close writes what came before
    path = tmp_path / "a.las"
    writer = LasTableWriter(path, schema)
    writer.write_table(piece)
    bad = piece.set_column(1, pa.field(schema.names[1], pa.string()), pa.array(["x"] * 50))
    with pytest.raises(ValueError):
        writer.write_table(bad)
    writer.close()
    assert path.read_bytes() == reference_table_bytes([piece], schema)
    assert os.listdir(tmp_path) == ["a.las"]
    # a close without rows: the header alone, as before
    empty = tmp_path / "empty"
    empty.mkdir()
    writer = LasTableWriter(empty / "e.las", schema)
    writer.close()
    writer.close()  # again: nothing more
    assert (empty / "e.las").read_bytes() == reference_table_bytes([], schema)
    assert os.listdir(empty) == ["e.las"]
    # a close that fails: the former file stays whole, and no temporary file is left
    folder = tmp_path / "failed"
    folder.mkdir()
    (folder / "f.las").write_bytes(b"former")
    writer = LasTableWriter(folder / "f.las", schema)
    writer.write_table(piece)

    def refuse(*args: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError):
        writer.close()
    assert os.listdir(folder) == ["f.las"] and (folder / "f.las").read_bytes() == b"former"
