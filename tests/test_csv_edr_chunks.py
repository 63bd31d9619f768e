"""EDR (Pason-style) exports read in pieces (issue 26): every date and time layout the whole
read takes (``YYYY/MM/DD`` + ``HH:MM:SS``, ``Date`` + ``Time``, ``Time`` before ``Date``, one
``Date Time`` column, stamps with an offset; naive or in a zone the time column names) gives,
piece by piece, the samples of the whole read to the bit, its start time, the reader's
warnings and its history; the stamps a whole read refuses are refused, in the same sentence;
and ``analyze --chunk`` gives the analysis of ``--chunk off``. Every export here is written by
the test itself, with tests/test_edr.py's writer."""

from __future__ import annotations

import math
from collections import Counter
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import assert_one_sentence
from test_edr import KFT_LBF, RPM, write_export

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io import qc
from drillscope.report.results import read_summary
from drillscope_csv import CsvFormat
from drillscope_csv.stamps import parse_stamps

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
#: Rows a piece holds, about: a 6,000-row export in six pieces or more.
ROWS = 1000
#: The time column's header in each layout of tests/test_edr.py's writer.
TIME_COLUMN = {"pason": 1, "date_time": 1, "time_first": 0, "one": 0, "iso_offset": 0}


def _export(path: Path, layout: str, start: datetime, zone: str | None = None, n: int = 6000,
            faults: bool = True) -> dict[str, np.ndarray]:
    """tests/test_edr.py's export of ``n`` 1 s rows from ``start`` (40 hook-load and gamma
    -999.25 nulls), the time column's unit naming ``zone``; with ``faults``, a repeated stamp
    (file line 2402 repeats line 2401) and a backward one (line 3602 repeats line 3001)."""
    ch = write_export(path, n, layout=layout, start=start, nulls=40)
    lines = path.read_text().splitlines()
    if zone is not None:
        head = lines[0].split(",")
        head[TIME_COLUMN[layout]] += f" ({zone})"
        lines[0] = ",".join(head)
    if faults:
        lines.insert(2401, lines[2400])
        lines.insert(3601, lines[3000])
    path.write_text("\n".join(lines) + "\n")
    return ch


def _same(path: Path, monkeypatch: pytest.MonkeyPatch, policy: str = "lenient",
          rows: int = ROWS) -> tuple[object, object, list]:
    """Read ``path`` whole and in pieces of ``rows`` rows and check that they agree: the
    start time known before the first piece; time and every channel bit for bit; the
    reader's warnings (the core's quality control, gaps, spikes and dead channels, checks the
    pieces later) and its history. Returns the whole log, the pieces and their chunks."""
    plugin = CsvFormat()
    whole = plugin.read(path, policy=policy)
    with monkeypatch.context() as patch:  # the reader's own warnings, before qc.finish adds the core's
        patch.setattr(qc, "finish", lambda log, ranges=None: log)
        bare = plugin.read(path, policy=policy)
    pieces = plugin.chunks(path, policy=policy, rows=rows)
    assert pieces is not None
    assert pieces.start_time == whole.start_time and pieces.start_time is not None  # before any piece
    parts = list(pieces)
    assert len(parts) >= 6
    time = np.concatenate([p.time for p in parts])
    assert time.dtype == whole.time.dtype and time.tobytes() == whole.time.tobytes()
    assert pieces.channels.keys() == whole.channels.keys()
    for role, channel in whole.channels.items():
        values = np.concatenate([p.values[role] for p in parts])
        assert values.tobytes() == channel.values.tobytes(), role
        assert (pieces.channels[role].unit, pieces.channels[role].source_unit) == (channel.unit, channel.source_unit)
    assert pieces.warnings == bare.warnings
    assert pieces.history == [whole.history[0] + f", in pieces of about {rows} rows"]
    return whole, pieces, parts


@pytest.mark.parametrize(("layout", "zone", "hours"), [
    ("pason", None, 0), ("pason", "America/Denver", 7), ("date_time", "UTC-06:00", 6), ("time_first", None, 0),
    ("one", None, 0), ("one", "CST", 6), ("iso_offset", None, 6)])
def test_pieces_equal_the_whole_read(tmp_path, monkeypatch, layout, zone, hours):
    """Across midnight and a new year, with -999.25 nulls, a repeated and a backward stamp
    (lenient): once with the day change inside a piece, once with a piece that begins at
    00:00:00 after a piece that ends at 23:59:59."""
    path = tmp_path / "edr.csv"
    ch = _export(path, layout, datetime(2021, 12, 31, 23, 0, 0), zone)
    whole, pieces, parts = _same(path, monkeypatch)
    assert whole.start_time == datetime(2021, 12, 31, 23, 0, 0, tzinfo=timezone.utc) + timedelta(hours=hours)
    np.testing.assert_array_equal(whole.time, np.arange(6000.0))
    assert "time: 1 row with a backward time step dropped (first at line 3602)" in pieces.warnings
    assert "time: 1 row with a repeated time stamp dropped (first kept)" in pieces.warnings
    assert f"hook_load: {len(ch['null_rows'])} null values (-999.25) set missing" in pieces.warnings
    assert any("read as UTC" in w for w in pieces.warnings) == (zone is None and layout != "iso_offset")
    starts = [float(p.time[0]) for p in parts]
    assert 3600.0 not in starts  # midnight falls inside a piece
    # the same rows from a start that puts midnight on the first row of a piece
    boundary = min(starts[1:], key=lambda s: abs(s - 3600.0))
    _export(path, layout, datetime(2022, 1, 1) - timedelta(seconds=boundary), zone)
    whole, pieces, parts = _same(path, monkeypatch)
    k = [float(p.time[0]) for p in parts].index(boundary)
    assert parts[k - 1].time[-1] == boundary - 1.0
    assert whole.start_time + timedelta(seconds=boundary) == datetime(2022, 1, 1, tzinfo=timezone.utc) + timedelta(
        hours=hours)


def test_a_strict_read_in_pieces(tmp_path, monkeypatch):
    path = tmp_path / "edr.csv"
    _export(path, "pason", datetime(2021, 3, 4, 22, 0, 0), faults=False)
    _same(path, monkeypatch, policy="strict")
    _export(path, "pason", datetime(2021, 3, 4, 22, 0, 0))  # a backward stamp, in the fourth piece
    with pytest.raises(FormatError) as whole:
        CsvFormat().read(path)
    pieces = CsvFormat().chunks(path, rows=ROWS)
    with pytest.raises(FormatError) as piecewise:
        list(pieces)
    assert str(piecewise.value) == str(whole.value) and "line 3602: time goes back" in str(whole.value)


def _minutes(path: Path, start: datetime, form: str, header: str, n: int = 3000) -> None:
    """A small EDR-style export at 1 min: ``n`` rows from ``start``, the date written ``form``."""
    rows = [f"{header},Time,Top Drive RPM (RPM),Convertible Torque (kft_lb),Hook Load (klbs)"]
    for k in range(n):
        s = start + timedelta(minutes=k)
        rows.append(f"{s.strftime(form)},{s:%H:%M:%S},{120 + 40 * math.sin(k / 3):.3f},{14 + 2 * math.cos(k / 3):.3f},"
                    + ("-999.25" if k % 97 == 5 else f"{230 + k % 7}"))
    path.write_text("\n".join(rows) + "\n")


@pytest.mark.parametrize(("form", "header", "start", "month_first"), [
    ("%d/%m/%Y", "Date", datetime(2021, 3, 11, 12, 0), False),  # 11/03, 12/03 read both ways; 13/03 day first only
    ("%m/%d/%Y", "Date", datetime(2021, 3, 10, 0, 0), True),  # every date reads both ways: month first, said
    ("%d/%m/%Y", "DD/MM/YYYY", datetime(2021, 3, 10, 0, 0), False),  # ... or as the header names it
    ("%Y%m%d", "YYYYMMDD", datetime(2021, 3, 11, 12, 0), False),  # a date column of numbers
])
def test_the_date_order_is_the_whole_files(tmp_path, monkeypatch, form, header, start, month_first):
    """The first pieces hold only dates that read month first and day first; where a later
    date settles the order, it is settled for every piece, as for the whole file."""
    path = tmp_path / "edr.csv"
    _minutes(path, start, form, header)
    whole, pieces, parts = _same(path, monkeypatch, rows=200)
    assert whole.start_time == start.replace(tzinfo=timezone.utc)
    np.testing.assert_array_equal(whole.time, np.arange(3000.0) * 60)
    assert any("read month first" in w for w in pieces.warnings) == month_first
    assert "hook_load: 31 null values (-999.25) set missing" in pieces.warnings


def _spoil(path: Path, layout: str, row: int, cell: str) -> int:
    """Put ``cell`` in data row ``row``'s date (``pason``) or stamp (``one``); its file line."""
    lines = path.read_text().splitlines()
    cells = lines[row + 1].split(",")
    cells[0] = cell
    lines[row + 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    return row + 2


@pytest.mark.parametrize("layout", ["pason", "one"])
def test_stamps_refused_or_dropped_as_the_whole_read_does(tmp_path, monkeypatch, layout):
    """A date past 2262 and a stamp that does not read, in a late piece: dropped and counted
    (lenient), or refused in the whole read's sentence (strict); the same in the first row,
    where the pieces refuse before the first piece."""
    path = tmp_path / "edr.csv"
    write_export(path, 6000, layout=layout)
    far = "2300/03/05" + ("" if layout == "pason" else " 00:10:00")
    line = _spoil(path, layout, 4600, far)
    _spoil(path, layout, 5000, "not a date")
    whole, pieces, _ = _same(path, monkeypatch)
    assert len(whole) == 5998 and "time: 2 unreadable time stamps dropped" in pieces.warnings
    assert f"time: 1 {'date' if layout == 'pason' else 'stamp'} outside 1677-09-21 to 2262-04-11 (beyond what " \
           "drillscope's time base holds) read as missing" in pieces.warnings
    with pytest.raises(FormatError) as refused:
        CsvFormat().read(path)
    message = str(refused.value)
    label = f"column {TIME_COLUMN[layout] + 1} "
    assert f"line {line}, {label}" in message and "1677-09-21 to 2262-04-11" in message
    assert_one_sentence(message, path)
    pieces = CsvFormat().chunks(path, rows=ROWS)
    with pytest.raises(FormatError) as piecewise:
        list(pieces)
    assert str(piecewise.value) == message
    # in the first row: refused before any piece (strict), the second row first (lenient)
    write_export(path, 6000, layout=layout)
    _spoil(path, layout, 0, "not a date")
    with pytest.raises(FormatError) as refused:
        CsvFormat().read(path)
    with pytest.raises(FormatError) as piecewise:
        CsvFormat().chunks(path, rows=ROWS)
    assert str(piecewise.value) == str(refused.value) and f"line 2, {label}" in str(refused.value)
    whole, _, _ = _same(path, monkeypatch)
    assert whole.start_time == datetime(2021, 3, 4, 22, 0, 1, tzinfo=timezone.utc)


def test_broken_rows_named_by_line(tmp_path):
    path = tmp_path / "edr.csv"
    write_export(path, 6000)
    lines = path.read_text().splitlines()
    lines[4500] = lines[4500].rsplit(",", 1)[0]  # a field short
    cells = lines[5200].split(",")
    cells[7] = "n/a?"  # the torque
    lines[5200] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError) as short:
        list(CsvFormat().chunks(path, rows=ROWS))
    assert "line 4501 has 32 fields but the header has 33" in str(short.value)
    assert_one_sentence(str(short.value), path)
    lines[4500] = lines[4501]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError) as text:
        list(CsvFormat().chunks(path, rows=ROWS))
    assert "line 5201, column 8 'Convertible Torque': 'n/a?' is not a number" in str(text.value)
    assert_one_sentence(str(text.value), path)


def test_times_of_day_read_as_pandas_reads_each_cell():
    """``HH:MM:SS`` with a fraction of 0 to 9 digits, read by an explicit format, gives what
    pandas gives for each cell on its own; other spellings as before."""
    rng = np.random.default_rng(26)
    seconds = rng.integers(0, 86400, 3000)
    digits = rng.integers(0, 10, 3000)
    cells = [f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}" + (f".{rng.integers(0, 10 ** d):0{d}d}" if d else "")
             for s, d in zip(seconds, digits)]
    cells += ["23:59:59.999999999", "00:00:00", "7:05:09", "24:00:00", "25:30:00", "13:75:00", "13:05", "1:05:09 PM"]

    def one(cell: str) -> int:
        try:
            return pd.to_timedelta(cell).value
        except ValueError:
            return (pd.Timestamp("1970-01-01 " + cell) - pd.Timestamp("1970-01-01")).value

    stamps = parse_stamps(cells, ["2021/03/04"] * len(cells), zone="UTC")
    midnight = pd.Timestamp("2021-03-04").value
    np.testing.assert_array_equal(stamps.ns - midnight, [one(c) for c in cells])


def _oscillating_export(path: Path) -> None:
    """tests/test_edr.py's export for two hours at 1 s, its speed and torque the bundled
    simulated logs' (sample_logs: severe stick-slip, then a mild oscillation, then none, each
    a 100 s stretch repeated for 40 minutes), its depths doubled to where the paper's string
    can be the string (about 3,050 m)."""
    ch = write_export(path, 7200)
    k = np.arange(7200.0)
    speed, torque = np.zeros(k.size), np.zeros(k.size)
    for part, name in enumerate(("stick_slip.csv", "mild_oscillation.csv", "no_stick_slip.csv")):
        ref = pd.read_csv(SAMPLES / name, usecols=["time [s]", "surface_speed [rad/s]", "surface_torque [N·m]"])
        here = k // 2400 == part
        source = 50.0 + np.mod(k[here], 100.0)
        speed[here] = np.interp(source, ref["time [s]"], ref["surface_speed [rad/s]"]) / RPM
        torque[here] = np.interp(source, ref["time [s]"], ref["surface_torque [N·m]"]) / KFT_LBF
    turning = ch["rpm"] > 0  # still in the connection
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    frame["Top Drive RPM (RPM)"] = [f"{x:.2f}" for x in np.where(turning, speed, 0.0)]
    frame["Convertible Torque (kft_lb)"] = [f"{x:.3f}" for x in np.where(turning, torque, 0.0)]
    for column in ("Hole Depth (feet)", "Bit Depth (feet)"):
        frame[column] = [f"{2 * float(x):.2f}" for x in frame[column]]
    frame.to_csv(path, index=False)


def _close(a: object, b: object) -> bool:
    """Equal, floats within 1e-8 relative (tests/test_longlog.py's FIGURE_RTOL: the
    estimates' rounding, the only difference a chunked analysis may show)."""
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-8, abs_tol=1e-8)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    return a == b


def test_analyze_in_chunks_equals_the_whole_log(tmp_path):
    path = tmp_path / "edr.csv"
    _oscillating_export(path)
    docs = []
    for chunk in ("off", "600"):
        out = tmp_path / chunk
        assert main(["analyze", str(path), "--chunk", chunk, "--viewer", "none", "--no-report", "-q", "-o",
                     str(out)]) == 0
        docs.append(read_summary(out))
    whole, chunked = docs
    assert any(h.startswith("analysed in 12 chunks") for h in chunked["history"]), chunked["history"]
    assert chunked["source"]["start_time"] == whole["source"]["start_time"] == "2021-03-04T22:00:00+00:00"
    assert whole["overall"]["severity"] == "severe"
    assert _close(chunked["overall"], whole["overall"]), (chunked["overall"], whole["overall"])
    severities = [w["severity"] for w in whole["windows"]]
    assert {"severe", "mild", "unresolved"} <= set(Counter(severities))
    assert [w["severity"] for w in chunked["windows"]] == severities
    assert chunked["warnings"] == whole["warnings"]
