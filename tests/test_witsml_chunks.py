"""The WITSML reader in pieces (drillscope_witsml.reader.witsml_chunks): a folder of chunk
files read one file at a time gives the whole read's samples, warnings and history; what it
cannot stream it says, and hostile files in the folder end in one sentence."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, assert_one_sentence
from test_witsml import T0, stamps, witsml_text

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io import qc
from drillscope.io.formats import check_plugin, plugins
from drillscope.sim.integrate import initial_state, integrate
from drillscope.sim.scenario import load_preset
from drillscope_witsml import WitsmlFormat

BAD = Path(__file__).parent / "data" / "bad_witsml"
VOLVE = Path(__file__).resolve().parents[2] / "shared" / "data" / "volve"
FILES, ROWS = 20, 3600  # twenty Volve-sized chunks at 1 s
OVERLAP = 7  # the file (in time order) that starts 5 s before the previous one ends
REPEAT = 12  # the file that starts at the previous one's last stamp
GAP = 16  # the file that starts a minute after the previous one ends
LACKING = 5  # the file without HKLD_AVG
OWN_NULL = 9  # the file whose nullValue is -9999


@lru_cache(maxsize=1)
def _hour() -> tuple[np.ndarray, np.ndarray, float, float]:
    """An hour of the simulator's stick-slip (preset pi) sampled at 1 s: surface speed
    [rad/s], surface torque [N·m], and the preset's noise levels."""
    sc = load_preset("pi")
    tr = integrate(sc.string, sc.controller, float(ROWS), 1.0, state0=initial_state())
    return tr.states[1:, 4], tr.aux[1:, 0], sc.noise.speed, sc.noise.torque


def _signals(t: np.ndarray, hook_load: bool = True) -> dict[str, tuple[str, np.ndarray]]:
    """The simulated hour at whole seconds ``t`` [s] (repeated), with fresh noise: surface
    speed [c/s] and torque [kN·m] as a Baker Hughes export has them, bit depth and (with
    ``hook_load``) hook load beside."""
    speed, torque, speed_noise, torque_noise = _hour()
    rng = np.random.default_rng(int(t[0]) + 26)
    k = t.astype(np.int64) % ROWS
    columns = {"SURF_RPM": ("c/s", np.round((speed[k] + rng.normal(0, speed_noise, t.size)) / (2 * np.pi), 6)),
               "TORQUE_AVG": ("kN.m", np.round((torque[k] + rng.normal(0, torque_noise, t.size)) / 1e3, 5)),
               "HKLD_AVG": ("kN", np.round(900 + 5 * rng.standard_normal(t.size), 3)),
               "BITDEP": ("m", np.round(3000 + t * 1e-3, 4))}
    if not hook_load:
        del columns["HKLD_AVG"]
    return columns


def write_folder(folder: Path, *, overlap: bool = True, files: int = FILES, rows: int = ROWS,
                 hook_load: bool = True) -> Path:
    """``files`` chunk files of ``rows`` rows at 1 s, with what an archive carries: an
    overlapping boundary (``overlap``), a repeated stamp at a boundary, a gap, empty cells,
    null values (the log's, and a file with its own nullValue), a file lacking a curve, and
    file names out of time order (``hook_load``: with a hook-load curve)."""
    folder.mkdir(parents=True)
    start = 0.0
    for k in range(1, files + 1):
        if k == OVERLAP and overlap:
            start -= 5.0
        elif k == REPEAT:
            start -= 1.0
        elif k == GAP:
            start += 60.0
        t = start + np.arange(rows, dtype=float)
        start = t[-1] + 1.0
        columns = _signals(t, hook_load)
        columns["SURF_RPM"][1][3::401] = np.nan  # empty cells
        null = -9999.0 if k == OWN_NULL else -999.25
        columns["TORQUE_AVG"][1][7::617] = null
        if k == LACKING:
            columns.pop("HKLD_AVG", None)
        name = {3: 4, 4: 3}.get(k, k)  # names out of time order: the reader sorts by index
        (folder / f"{name:05d}.xml").write_text(witsml_text(columns, stamps(t), null=null))
    return folder


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_folder(tmp_path_factory.mktemp("witsml") / "log")


@pytest.fixture(scope="module")
def strict_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_folder(tmp_path_factory.mktemp("witsml") / "log", overlap=False)


def _pass(pieces) -> tuple[np.ndarray, dict[str, np.ndarray], list[int]]:
    """One whole pass: the time, each channel, and the chunk lengths."""
    parts = list(pieces)
    values = {r: np.concatenate([p.values[r] for p in parts]) for r in pieces.channels}
    return np.concatenate([p.time for p in parts]), values, [len(p.time) for p in parts]


def assert_same_log(whole, pieces, rows: int) -> None:
    """The pieces, joined, are the whole read bit for bit: samples, channels and their
    naming, start time, metadata, history; the reader's warnings are the whole read's first
    ones (the rest are the core's quality control, checked on the log as a whole)."""
    time, values, lengths = _pass(pieces)
    assert all(n == rows for n in lengths[:-1]) and 0 < lengths[-1] <= rows, lengths
    assert time.tobytes() == whole.time.tobytes()
    assert list(values) == list(whole.channels)
    for role, ch in whole.channels.items():
        assert values[role].tobytes() == ch.values.tobytes(), role
        mine = pieces.channels[role]
        assert (mine.unit, mine.source_name, mine.source_unit, mine.conversion) == \
            (ch.unit, ch.source_name, ch.source_unit, ch.conversion), role
    assert pieces.start_time == whole.start_time and pieces.metadata == whole.metadata
    assert pieces.source == whole.source and pieces.reader == whole.reader
    assert pieces.history == whole.history
    assert whole.warnings[: len(pieces.warnings)] == pieces.warnings
    core = whole.warnings[len(pieces.warnings):]
    assert all(re.search(r"spike|gap|dead channel|implausible|held at one value", w) for w in core), core


def without_core_qc(monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole read as the reader makes it: qc.finish (gaps, spikes, dead channels, the
    limits of any rig) left out, so its warnings are the reader's alone."""
    monkeypatch.setattr(qc, "finish", lambda log, ranges=None: log)


def test_registered_with_chunks():
    plugin = plugins()["witsml"]
    check_plugin(plugin)
    assert callable(plugin.chunks)


@pytest.mark.parametrize("rows", [ROWS, 1000, 10 ** 6])
def test_folder_in_pieces_equals_the_whole_read(folder, rows):
    plugin = WitsmlFormat()
    whole = plugin.read(folder, policy="lenient")
    pieces = plugin.chunks(folder, policy="lenient", rows=rows)
    assert pieces.warnings == [] and pieces.history == []  # filled by a whole pass
    assert_same_log(whole, pieces, rows)
    assert len(whole) == FILES * ROWS - 5 - 1  # the overlap and the repeated stamp dropped
    expect = [f"{folder / '00007.xml'}: overlaps {folder / '00006.xml'} by 5 rows (dropped)",
              f"{folder / '00016.xml'}: starts 61 after the end of {folder / '00015.xml'} (a gap between chunks)",
              f"{folder / '00005.xml'}: no curve for hook_load; {ROWS} rows left missing there",
              "time: 4 rows with a backward time step dropped (first at data row 21601)",
              "time: 2 rows with a repeated time stamp dropped (first kept)"]
    assert [w for w in expect if w not in pieces.warnings] == []
    assert pieces.start_time == T0
    history = pieces.history[0]
    assert history.startswith(f"read by witsml {plugin.version}: {len(whole)} of {FILES * ROWS} rows, policy lenient")
    assert "20 pieces" in history
    again = _pass(pieces)  # a second pass: the same pieces, the same counts
    assert again[0].tobytes() == whole.time.tobytes() and pieces.history == whole.history


def test_warnings_equal_the_readers_part_of_the_whole_read(folder, strict_folder, monkeypatch):
    """With the core's quality control left out of the whole read, the warnings are equal
    as lists: the same sentences, counts and order (overlap, gap, missing curve, dropped
    stamps, empty cells, both null values)."""
    without_core_qc(monkeypatch)
    plugin = WitsmlFormat()
    for path, policy in ((folder, "lenient"), (strict_folder, "strict")):
        whole = plugin.read(path, policy=policy)
        pieces = plugin.chunks(path, policy=policy, rows=ROWS)
        time, values, _ = _pass(pieces)
        assert pieces.warnings == whole.warnings and len(whole.warnings) >= 5, (pieces.warnings, whole.warnings)
        assert time.tobytes() == whole.time.tobytes()
        assert all(values[r].tobytes() == whole[r].tobytes() for r in whole.channels)
    torque = [w for w in pieces.warnings if w.startswith("surface_torque")]
    # the file with its own nullValue: its nulls are empty cells of the log, the others null values
    assert torque == ["surface_torque: 6 empty cells left missing",
                      f"surface_torque: {6 * (FILES - 1)} null values (-999.25) set missing"], torque


def test_strict_overlap_refused_alike(folder):
    plugin = WitsmlFormat()
    with pytest.raises(FormatError) as whole:
        plugin.read(folder)
    pieces = plugin.chunks(folder)  # the heads agree; the overlap shows when the file is read
    with pytest.raises(FormatError) as chunked:
        _pass(pieces)
    assert str(chunked.value) == str(whole.value)
    assert_one_sentence(str(chunked.value), folder / "00007.xml")
    assert "overlaps" in str(chunked.value) and "(5 rows at or before its last index)" in str(chunked.value)


def _analyze(path: Path, out: Path, chunk: str) -> tuple[dict, list[dict]]:
    """The summary and the windows' table of ``drillscope analyze PATH --chunk CHUNK``."""
    assert main(["analyze", str(path), "--chunk", chunk, "--viewer", "none", "--no-report", "-q",
                 "-o", str(out)]) == 0
    with open(out / "windows.csv", newline="") as handle:
        return json.loads((out / "summary.json").read_text()), list(csv.DictReader(handle))


def _close(a, b, rel: float = 1e-8) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=rel, abs_tol=rel)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, rel) for x, y in zip(a, b))
    return a == b


@pytest.mark.parametrize("shape", ["file", "folder"])
def test_analyze_in_chunks_gives_the_whole_summary(tmp_path, shape):
    """``drillscope analyze PATH --chunk 3600`` and ``--chunk off``: the same overall figures,
    warnings and window severities (the estimates differ by rounding only,
    drillscope.pipeline.longlog). Without a hook load: the chunked analysis leaves out the
    notes of a rig-state classification it cannot make, where the whole one gives them (the
    core's difference, not the reader's)."""
    if shape == "file":  # the folder's rows as one file of 72,000 rows
        path = tmp_path / "one.xml"
        t = np.arange(FILES * ROWS, dtype=float)
        path.write_text(witsml_text(_signals(t, hook_load=False), stamps(t)))
    else:
        path = write_folder(tmp_path / "log", overlap=False, hook_load=False)
    whole, whole_windows = _analyze(path, tmp_path / "whole", "off")
    chunked, chunked_windows = _analyze(path, tmp_path / "chunked", "3600")
    assert not any(h.startswith("analysed in ") for h in whole["history"])
    assert whole["overall"]["severity"] in ("moderate", "severe", "critical"), whole["overall"]  # stick-slip seen
    for key in ("samples", "duration_s", "overall", "severity_fraction", "gaps", "warnings"):
        assert _close(whole[key], chunked[key]), (key, whole[key], chunked[key])
    assert len(whole_windows) > 1000
    assert [w["severity"] for w in whole_windows] == [w["severity"] for w in chunked_windows]
    assert all(x["ssi"] == y["ssi"] or _close(float(x["ssi"]), float(y["ssi"]))
               for x, y in zip(whole_windows, chunked_windows))
    assert [h for h in chunked["history"] if not h.startswith("analysed in ")] == whole["history"]
    assert any(h.startswith("analysed in ") and "chunks" in h for h in chunked["history"]), chunked["history"]


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("policy", ["strict", "lenient"])
def test_a_file_whose_curve_changes_unit_is_named(strict_folder, tmp_path, policy):
    """A chunk whose torque is in N.m where the others' is in kN.m: one sentence naming it,
    before anything is read, as the whole read says it."""
    path = _copy(strict_folder, tmp_path / "log")
    odd = path / "00011.xml"
    odd.write_text(odd.read_text().replace("<unit>kN.m</unit>", "<unit>N.m</unit>").replace(",kN.m,", ",N.m,"))
    plugin = WitsmlFormat()
    with pytest.raises(FormatError) as whole:
        plugin.read(path, policy=policy)
    with pytest.raises(FormatError) as chunked:
        plugin.chunks(path, policy=policy)
    assert str(chunked.value) == str(whole.value)
    assert_one_sentence(str(chunked.value), odd)
    assert "TORQUE_AVG is in N.m, in an earlier chunk in kN.m" in str(chunked.value)


def test_a_file_without_the_torque_is_named(strict_folder, tmp_path, capsys):
    path = _copy(strict_folder, tmp_path / "log")
    odd = path / "00014.xml"
    odd.write_text(re.sub(r"TORQUE_AVG", "TORQUE_XYZ", odd.read_text()))
    with pytest.raises(FormatError) as chunked:
        WitsmlFormat().chunks(path)
    assert_one_sentence(str(chunked.value), odd)
    assert "no channel for surface_torque; found Time, SURF_RPM, TORQUE_XYZ" in str(chunked.value)
    assert main(["analyze", str(path), "--chunk", "3600", "--viewer", "none", "-q", "-o", str(tmp_path / "o")]) == 2
    assert_cli_error(capsys.readouterr().err, odd)


def test_a_file_whose_rows_do_not_start_with_its_earliest(strict_folder, tmp_path):
    """The order of the files comes from their first rows: a file whose first indexed row
    is not its least is refused by name (the whole read, under lenient, drops its rows)."""
    path = _copy(strict_folder, tmp_path / "log")
    odd = path / "00010.xml"
    rows = re.findall(r"<data>.*?</data>", odd.read_text())
    odd.write_text(odd.read_text().replace(rows[0] + rows[1], rows[1] + rows[0]))
    whole = WitsmlFormat().read(path, policy="lenient")
    assert "time: 1 row with a backward time step dropped (first at data row 32402)" in whole.warnings
    for policy in ("lenient", "strict"):
        pieces = WitsmlFormat().chunks(path, policy=policy)
        with pytest.raises(FormatError) as info:
            _pass(pieces)
        assert_one_sentence(str(info.value), odd)
        assert "its first indexed row is not its earliest" in str(info.value) and "--chunk off" in str(info.value)


def test_a_file_with_two_logs_is_refused(strict_folder, tmp_path):
    path = _copy(strict_folder, tmp_path / "log")
    odd = path / "00002.xml"
    text = odd.read_text()
    one = text[text.index("<log "): text.index("</log>") + len("</log>")]
    odd.write_text(text.replace(one, one + one.replace("<data>2016", "<data>2017")))
    with pytest.raises(FormatError) as info:
        _pass(WitsmlFormat().chunks(path))
    assert_one_sentence(str(info.value), odd)
    assert "more than one <log>" in str(info.value) and "--chunk off" in str(info.value)


def test_depth_log_is_not_streamed(tmp_path):
    columns = _signals(np.arange(200.0))
    path = tmp_path / "depth.xml"
    path.write_text(witsml_text(columns, [repr(float(d)) for d in np.linspace(1000.0, 1199.0, 200)],
                                index_type="measured depth", index_name="DEPT", index_unit="m"))
    assert WitsmlFormat().chunks(path) is None
    assert WitsmlFormat().read(path).metadata["index"] == "depth"


def _truncated(path: Path, at: float) -> None:
    """Cut a file at a share of its length (``at`` < 1) or after ``at`` bytes."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * at) if at < 1 else int(at)])


#: a hostile or broken file put in the folder -> where it shows (chunks(): the heads; pass:
#: the file read whole) and a fragment of its one sentence
HOSTILE = {
    "truncated_in_its_rows": ("pass", "not well-formed XML"),
    "truncated_in_its_header": ("chunks", "not well-formed XML"),
    "billion_laughs": ("chunks", "the XML declares a DTD"),
    "external_entity": ("chunks", "the XML declares a DTD"),
    "not_witsml": ("chunks", "the XML root is <html>"),
    "huge_column_index": ("chunks", "columnIndex '99999999999999'"),
    "stamp_beyond_2262": ("pass", "2262-04-11"),
    "huge_row": ("pass", "does not have the 5 cells of the mnemonicList"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_file_in_the_folder(strict_folder, tmp_path, name, capsys):
    path = _copy(strict_folder, tmp_path / "log")
    odd = path / "00013.xml"
    if name.startswith("truncated"):
        _truncated(odd, 0.6 if name.endswith("rows") else 300)
    elif name in ("billion_laughs", "external_entity", "not_witsml"):
        shutil.copy(BAD / f"{name}.xml", odd)
    elif name == "huge_column_index":
        t = np.arange(10.0)
        odd.write_text(witsml_text(_signals(t), stamps(t), version="1.3.1").replace(
            "<columnIndex>2</columnIndex>", "<columnIndex>99999999999999</columnIndex>"))
    elif name == "stamp_beyond_2262":
        text = odd.read_text()
        rows = re.findall(r"<data>.*?</data>", text)
        odd.write_text(text.replace(rows[100], re.sub(r"<data>[^,]*", "<data>2300-01-01T00:00:00.000Z", rows[100])))
    else:  # a row of a million cells: refused, never taken as columns
        text = odd.read_text()
        rows = re.findall(r"<data>.*?</data>", text)
        odd.write_text(text.replace(rows[50], rows[50][:-7] + ",1" * 10 ** 6 + "</data>"))
    where, fragment = HOSTILE[name]
    plugin = WitsmlFormat()
    with pytest.raises(FormatError) as whole:
        plugin.read(path)
    if where == "chunks":
        with pytest.raises(FormatError) as info:
            plugin.chunks(path)
    else:
        pieces = plugin.chunks(path)
        with pytest.raises(FormatError) as info:
            _pass(pieces)
    message = str(info.value)
    assert message == str(whole.value)
    assert_one_sentence(message, odd)
    assert fragment in message, message
    assert main(["analyze", str(odd.parent), "--chunk", "3600", "--viewer", "none", "-q",
                 "-o", str(tmp_path / "o")]) == 2
    assert_cli_error(capsys.readouterr().err, odd)


@pytest.mark.skipif(not VOLVE.is_dir(), reason="../shared/data/volve is absent: the real WITSML chunk cannot be tested")
def test_real_volve_chunk_in_pieces_equals_the_whole_read(tmp_path):
    """The Volve GenTime chunk, as a file, as a folder, and cut into three chunk files of the
    same header (the way the archive cuts a log): in pieces, the whole read bit for bit."""
    volve = VOLVE / "F-4_GenTime_00022.xml"
    plugin = WitsmlFormat()
    text = volve.read_text()
    head, tail = text[: text.index("<data>")], text[text.rindex("</data>") + len("</data>"):]
    rows = re.findall(r"<data>.*?</data>", text)
    cut = tmp_path / "cut"
    cut.mkdir()
    for k, (a, b) in enumerate(((0, 1000), (1000, 2600), (2600, len(rows)))):
        (cut / f"{k + 22:05d}.xml").write_text(head + "".join(rows[a:b]) + tail)
    single = _copy(VOLVE, tmp_path / "folder")
    for path in (volve, single, cut):
        whole = plugin.read(path)
        pieces = plugin.chunks(path, rows=500)
        assert_same_log(whole, pieces, 500)
        assert len(whole) == 3605
    assert plugin.read(cut).time.tobytes() == plugin.read(volve).time.tobytes()
    assert "3 pieces" in plugin.read(cut).history[0]
