"""Issue 24 ("Hostile input II"): the new readers and commands against crafted input. Every
file is made here, small; each test names the failure it holds (docs/reliability.md)."""

from __future__ import annotations

import errno
import os
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, assert_one_sentence
from test_witsml import stamps, witsml_text

from drillscope.cli import main
from drillscope.errors import DrillscopeError, FormatError, ParameterError
from drillscope.io import qc
from drillscope.io.mnemonics import parse_map_option
from drillscope_las.reader import read_las
from drillscope_witsml.reader import read_witsml

N = 120


def _channels(n: int = N) -> dict[str, tuple[str, np.ndarray]]:
    rng = np.random.default_rng(24)
    return {"SURF_RPM": ("rpm", 60 + rng.standard_normal(n)), "TORQUE_AVG": ("kN.m", 10 + rng.standard_normal(n)),
            "BPOS": ("m", np.linspace(10, 20, n))}


def _witsml(tmp_path: Path, name: str = "log.xml", version: str = "1.4.1.1", n: int = N, **kw) -> tuple[Path, str]:
    text = witsml_text(_channels(n), stamps(np.arange(n) * 1.0), version=version, **kw)
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path, text


def _refused(path: Path, fragment: str, policy: str = "strict") -> str:
    with pytest.raises(FormatError) as info:
        read_witsml(path, policy=policy) if path.suffix == ".xml" else read_las(path, policy=policy)
    message = str(info.value)
    assert fragment in message, message
    assert_one_sentence(message, path)
    return message


# --- 1. units parsed, never evaluated ---------------------------------------------------------

@pytest.mark.parametrize("unit, fragment", [
    ("9**9**9**9*m", "a power applies only to a unit name"),  # hung the reader for ever
    ("10**400*m", "a power applies only to a unit name"),     # OverflowError, exit 1
    ("m/0", "the number 0 is not a scale"),                   # ZeroDivisionError, exit 1
    ("0*ft", "the number 0 is not a scale"),                  # every value read as 0 m
    ("nan*ft", "is unknown or is not a length unit"),         # every value read as NaN
    ("Gm", "outside the 1e-06 to 10000 m"),                   # bit depth -2.2e10 m at the end
])
def test_hostile_units_in_a_witsml_curve(tmp_path, unit, fragment):
    path, text = _witsml(tmp_path)
    path.write_text(text.replace(",m</unitList>", f",{unit}</unitList>"), encoding="utf-8")
    message = _refused(path, fragment)
    assert "'BPOS'" in message and repr(unit) in message


def test_hostile_unit_in_a_geometry_is_one_sentence(tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text('[rig]\ntop_drive_inertia = 500.0\n[mud]\ndensity = 1200.0\n[bit]\ndiameter = "8.5 in"\n'
                    '[[section]]\nname = "collars"\nlength = "230 m/0"\nod = "6.5 in"\nid = "2.8 in"\n'
                    '[[section]]\nname = "pipe"\nod = "5 in"\nid = "4.276 in"\n')
    assert main(["string", str(path), "--depth", "2000"]) == 2  # ZeroDivisionError, exit 1
    err = capsys.readouterr().err
    assert_cli_error(err, path)
    assert "230 m/0" in err


def test_hostile_unit_in_a_map_option_is_one_sentence(tmp_path, capsys):
    path, _ = _witsml(tmp_path)
    code = main(["inspect", str(path), "--map", "surface_speed=SURF_RPM:rpm", "--map", "surface_torque=TORQUE_AVG:kN.m",
                 "--map", "block_height=BPOS:ft/0"])
    err = capsys.readouterr().err
    assert code == 2 and "ft/0" in err
    assert_cli_error(err, path)


# --- 2. bounds on what a file claims ----------------------------------------------------------

def test_a_century_span_with_few_samples_is_refused_in_bounded_memory(tmp_path):
    """The last stamp moved to the year 2200: it passed 2 GB in 4 s (141 M windows). Now the
    reader refuses it before anything is sized by the span, in a few MB."""
    path, text = _witsml(tmp_path, n=3600)
    last = stamps(np.array([3599.0]))[0]
    path.write_text(text.replace(last, "2200-10-07T08:11:35.000Z"), encoding="utf-8")
    tracemalloc.start()
    try:
        message = _refused(path, "the time jumps 184 years after sample 3599")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert "more than 20 times" in message
    assert peak < 64e6, peak  # the samples' few arrays, never the span's


def test_a_long_jump_is_refused_and_a_gap_within_the_bound_is_read(tmp_path):
    """An 11-day jump after 2 minutes of data cost 485 MB; a jump within the bound is a gap."""
    path, text = _witsml(tmp_path)
    last = stamps(np.array([N - 1.0]))[0]
    path.write_text(text.replace(last, stamps(np.array([11 * 86400.0]))[0]), encoding="utf-8")
    _refused(path, "the time jumps 11 days")
    path.write_text(text.replace(last, stamps(np.array([N + 1000.0]))[0]), encoding="utf-8")
    log = read_witsml(path)
    assert len(log) == N and len(log.gaps) == 1


def test_span_bound_is_the_documented_ratio():
    t = np.arange(1000.0)
    qc.check_span(np.r_[t, t[-1] + qc.MAX_SPAN_RATIO * 1000 - 1000], "x")  # at the bound: read
    with pytest.raises(FormatError, match="more than 20 times"):
        qc.check_span(np.r_[t, t[-1] + qc.MAX_SPAN_RATIO * 1000 + 10], "x")


@pytest.mark.parametrize("stamp", ["2300-01-01T00:00:00.000Z", "1600-01-01T00:00:00.000Z"])
def test_a_stamp_the_reader_cannot_hold_is_a_sentence_not_a_wrap(tmp_path, stamp):
    """A stamp past 2262 wrapped in datetime64[ns] and was reported as 'time goes back'."""
    path, text = _witsml(tmp_path)
    path.write_text(text.replace(stamps(np.array([N - 1.0]))[0], stamp), encoding="utf-8")
    _refused(path, f"data row {N}: the time stamp")
    log = read_witsml(path, policy="lenient")
    assert len(log) == N - 1
    assert any("1 time stamp outside 1677-09-21T00:12:44Z to 2262-04-11T23:47:16Z set missing" in w
               for w in log.warnings), log.warnings


def test_a_las_stamp_the_reader_cannot_hold_is_a_sentence(tmp_path):
    rows = "".join(f"2024-05-01T12:00:{s:02d}Z {60 + s % 3} {10 + s % 2}\n" for s in range(50))
    rows = rows.replace("2024-05-01T12:00:49Z", "2300-05-01T12:00:49Z")
    path = tmp_path / "t.las"
    path.write_text(_LAS_HEAD.replace("TIME.s ", "TIME. ") + rows)
    _refused(path, "data row 50, TIME: the time stamp")
    assert len(read_las(path, policy="lenient")) == 49


def test_windows_are_bounded_before_they_are_made():
    from drillscope.detect.windows import window_edges

    tracemalloc.start()
    try:
        with pytest.raises(ParameterError, match="more than the 2097152"):
            window_edges(0.0, 175 * 365.25 * 86400, 3.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1e6
    assert window_edges(0.0, 100.0, 30.0).tolist() == [0.0, 30.0, 60.0, 100.0]


def test_a_geometry_of_too_many_sections_is_refused_before_the_work():
    from drillscope.string.geometry import MAX_SECTIONS, geometry_from_doc

    section = {"length": "9 m", "od": "5 in", "id": "4.276 in"}
    doc = {"rig": {"top_drive_inertia": 500.0}, "mud": {"density": 1200.0}, "bit": {"diameter": "8.5 in"},
           "section": [section] * (MAX_SECTIONS + 1)}
    with pytest.raises(ParameterError, match="lists 1001 sections, more than the 1000"):
        geometry_from_doc(doc, "big.toml")


def test_a_huge_string_file_is_refused_unparsed(tmp_path):
    from drillscope.string.geometry import load_string_or_geometry

    path = tmp_path / "big.toml"
    path.write_text("# padding\n" * 200_000)
    with pytest.raises(ParameterError, match="larger than the 1 MiB"):
        load_string_or_geometry(path)


@pytest.mark.parametrize("depth, fragment", [("1e300", "deeper than the 20000 m"), ("1e12", "deeper than the 20000 m"),
                                             ("nan", "is impossible")])
def test_string_depths_are_bounded(tmp_path, capsys, depth, fragment):
    """--depth 1e300 looped for ever (the residual NaN), 1e12 was accepted."""
    path = tmp_path / "g.toml"
    path.write_text('[rig]\ntop_drive_inertia = 500.0\n[mud]\ndensity = 1200.0\n[bit]\ndiameter = "8.5 in"\n'
                    '[[section]]\nname = "collars"\nlength = "230 m"\nod = "6.5 in"\nid = "2.8 in"\n'
                    '[[section]]\nname = "pipe"\nod = "5 in"\nid = "4.276 in"\n')
    assert main(["string", str(path), "--depth", depth]) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_continuum_search_is_bounded():
    from drillscope.string.geometry import continuum_periods

    with pytest.raises(ParameterError, match="no finite natural period"):
        continuum_periods(np.array([np.nan]), np.array([1e6]), np.array([1.0]), 1.0)
    with pytest.raises(ParameterError, match="found 0 in"):  # a residual that never changes sign
        import drillscope.string.geometry as g

        real = g._end_residual
        g._end_residual = lambda omega, *a: np.ones(np.size(omega))
        try:
            continuum_periods(np.array([1000.0]), np.array([1e6]), np.array([1.0]), 1.0)
        finally:
            g._end_residual = real


def test_depth_samples_beyond_any_well_are_missing_and_counted(tmp_path):
    path = tmp_path / "deep.xml"
    ch = _channels()
    ch["BITDEP"] = ("m", np.where(np.arange(N) % 40 == 0, 3e4, 1500.0))
    path.write_text(witsml_text(ch, stamps(np.arange(N) * 1.0)), encoding="utf-8")
    log = read_witsml(path)
    assert np.isnan(log["bit_depth"]).sum() == 3
    assert any("bit_depth: 3 values beyond 20000 m" in w for w in log.warnings), log.warnings


@pytest.mark.parametrize("value, fragment", [(10**21, "out of range"), (100_000, "more than the 10000")])
def test_detector_integers_are_bounded(tmp_path, value, fragment):
    from drillscope.detect.windows import load_detector_settings

    path = tmp_path / "d.toml"
    path.write_text(f"[detector]\nevent_windows = {value}\n")  # 10**21 was a TypeError, exit 1
    with pytest.raises(ParameterError, match=fragment):
        load_detector_settings(path)


# --- 3. columns never shift silently ----------------------------------------------------------

@pytest.mark.parametrize("index, fragment", [("2.0", "columnIndex '2.0', not a positive whole number"),
                                             ("²", "columnIndex '²'"), ("0", "columnIndex '0'"),
                                             ("-1", "columnIndex '-1'"), ("3", "not 1 to 4 each once (found 3)")])
def test_column_index_must_be_the_columns_order(tmp_path, index, fragment):
    """columnIndex 2.0 sorted last and swapped speed and torque without a word; ² crashed."""
    path, text = _witsml(tmp_path, version="1.3.1")
    assert "<columnIndex>2</columnIndex>" in text
    path.write_text(text.replace("<columnIndex>2</columnIndex>", f"<columnIndex>{index}</columnIndex>"),
                    encoding="utf-8")
    _refused(path, fragment)
    _refused(path, fragment, policy="lenient")


def test_column_index_read_in_order(tmp_path):
    path, _ = _witsml(tmp_path, version="1.3.1")
    log = read_witsml(path)
    np.testing.assert_allclose(log["surface_speed"] * 60 / (2 * np.pi), _channels()["SURF_RPM"][1])


_LAS_HEAD = ("~Version\nVERS. 2.0 :\nWRAP. NO :\n~Well\nNULL. -999.25 :\n~Curve\nTIME.s : time\nRPM.rpm : speed\n"
             "TQ.kN.m : torque\n~ASCII\n")


def test_las_with_more_data_columns_than_curves(tmp_path):
    """lasio's UNKNOWN curve shifted every name by one, exit 0."""
    path = tmp_path / "more.las"
    path.write_text(_LAS_HEAD + "".join(f"{s} {s * 7} {60 + s % 3} {10 + s % 2}\n" for s in range(50)))
    _refused(path, "the ~ASCII rows have 4 columns for the 3 curves of ~Curve")
    log = read_las(path, policy="lenient")
    assert log.channels["surface_speed"].source_name == "RPM"
    assert any("read by position, the last 1 column (not defined) ignored" in w for w in log.warnings)


def test_las_with_fewer_data_columns_than_curves(tmp_path):
    path = tmp_path / "fewer.las"
    path.write_text(_LAS_HEAD.replace("~ASCII", "HKL.klbf : hook load\n~ASCII")
                    + "".join(f"{s} {60 + s % 3} {10 + s % 2}\n" for s in range(50)))
    _refused(path, "(no data for HKL)")
    log = read_las(path, policy="lenient")
    assert any("1 curve without a column left missing" in w for w in log.warnings)


def test_a_quote_in_a_witsml_row_is_a_cell_character(tmp_path):
    """A stray quote opened a quoted cell that swallowed 2,169 of 3,605 rows, reported as
    '1 data row skipped'."""
    path, text = _witsml(tmp_path)
    row = f"<data>{stamps(np.array([5.0]))[0]},"
    path.write_text(text.replace(row, row + '"', 1), encoding="utf-8")
    _refused(path, "data row 6, SURF_RPM")
    log = read_witsml(path, policy="lenient")
    assert len(log) == N and np.isnan(log["surface_speed"]).sum() == 1
    assert any("SURF_RPM: 1 non-numeric cell set missing" in w for w in log.warnings), log.warnings


@pytest.mark.parametrize("row, fragment", [("", "data row 3 is empty"), ("1,2\n3,4", "data row 3 holds a line break")])
def test_every_dropped_witsml_row_is_counted(tmp_path, row, fragment):
    path, text = _witsml(tmp_path)
    rows = text.split("<data>")
    path.write_text("<data>".join(rows[:3] + [row + "</data>" + rows[3].split("</data>", 1)[1]] + rows[4:]),
                    encoding="utf-8")
    _refused(path, fragment)
    log = read_witsml(path, policy="lenient")
    assert len(log) == N - 1
    assert any("1 data rows with the wrong number of cells skipped" in w for w in log.warnings), log.warnings


# --- 4. the WITSML reader's crashes are sentences ---------------------------------------------

def test_unknown_declared_encoding(tmp_path):
    path, text = _witsml(tmp_path)
    path.write_text(text.replace("encoding='UTF-8'", "encoding='x-drillscope-9'"), encoding="utf-8")
    _refused(path, "the XML cannot be decoded (unknown encoding")  # LookupError


@pytest.mark.parametrize("wrap, fragment", [(("<x>", "</x>"), "lies inside <x>"),
                                            (("<data>", "</data>"), "lies inside another <data>")])
def test_data_not_directly_in_logdata(tmp_path, wrap, fragment):
    path, text = _witsml(tmp_path)
    path.write_text(text.replace("<data>", wrap[0] + "<data>", 1).replace("</data>", "</data>" + wrap[1], 1),
                    encoding="utf-8")
    _refused(path, fragment)  # ValueError in logdata.remove


def test_map_column_numbers_are_ascii_digits():
    assert parse_map_option(["surface_speed=²:rpm"])["surface_speed"].column == "²"  # a name, never int('²')
    assert parse_map_option(["surface_speed=3:rpm"])["surface_speed"].column == 3


# --- 5. exclusive outputs ---------------------------------------------------------------------

def test_write_file_never_replaces_what_another_run_wrote(tmp_path):
    from drillscope.pipeline.outputs import write_file

    out = tmp_path / "same.toml"

    def racing(path: Path) -> None:  # the other run finishes while this one writes
        path.write_text("mine")
        out.write_text("theirs")

    with pytest.raises(FormatError, match="was written by another run while this one worked") as info:
        write_file(out, racing)
    assert_one_sentence(str(info.value), out)
    assert out.read_text() == "theirs" and sorted(os.listdir(tmp_path)) == ["same.toml"]
    with pytest.raises(FormatError, match="already exists; pass --force"):
        write_file(out, lambda path: path.write_text("mine"))
    write_file(out, lambda path: path.write_text("mine"), force=True)
    assert out.read_text() == "mine" and sorted(os.listdir(tmp_path)) == ["same.toml"]


def test_simulate_refuses_a_file_written_meanwhile_and_read_only_places(tmp_path, capsys, monkeypatch):
    import drillscope.pipeline.outputs as outputs

    out = tmp_path / "sim.csv"
    real_link = os.link

    def other_run_first(src, dst):  # two simulate --out sim.csv at once: the other renames first
        Path(dst).write_text("the other run's log\n")
        return real_link(src, dst)

    monkeypatch.setattr(outputs.os, "link", other_run_first)
    args = ["simulate", "--preset", "pi", "--duration", "5", "--out", str(out), "--viewer", "none", "--quiet"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, out)
    assert "was written by another run" in err and out.read_text() == "the other run's log\n"
    out.unlink()

    def read_only(src, dst):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dst))

    monkeypatch.setattr(outputs.os, "link", read_only)
    assert main(args) == 2  # OSError, exit 1
    err = capsys.readouterr().err
    assert_cli_error(err, out)
    assert "Read-only file system" in err and sorted(os.listdir(tmp_path)) == []


def test_errors_are_drillscope_errors():
    assert issubclass(FormatError, DrillscopeError) and issubclass(ParameterError, DrillscopeError)


def test_an_edr_date_past_2262_is_refused_or_dropped_never_wrapped(tmp_path):
    """pandas 3 parses the date at microseconds; a conversion to nanoseconds would wrap 2300 to 1715."""
    from drillscope.errors import FormatError
    from drillscope.pipeline.api import read_log

    path = tmp_path / "far.csv"
    rows = ["2300/01/01,00:00:00,100,10"] + [f"2024/01/01,00:00:0{i},100,10" for i in range(1, 6)]
    path.write_text("YYYY/MM/DD,HH:MM:SS,Top Drive Rotary (RPM),Top Drive Torque (kN_m)\n" + "\n".join(rows) + "\n")
    with pytest.raises(FormatError, match="1677-09-21 to 2262-04-11"):
        read_log(path)
    log = read_log(path, policy="lenient")
    assert len(log) == 5 and log.start_time.year == 2024
    assert any("1 date outside 1677-09-21 to 2262-04-11" in w for w in log.warnings)
