"""Long logs analysed in chunks (drillscope.pipeline.longlog) give the whole-log analysis.

The chunked path must reproduce, on the same file: the quality-control warnings and
counts, the estimator's counts, every window's label and figures, the events, and the
estimates table. Its only intended difference is one line of history.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import assert_cli_error

from drillscope.cli import main
from drillscope.io.log import Channel, Log
from drillscope.io.strided import Strided, stride_for
from drillscope.pipeline import run as fleet
from drillscope.report import envelope
from drillscope.report.results import THIN_BINS, read_summary, thin_rows
from drillscope.sim.integrate import initial_state, integrate
from drillscope.sim.scenario import load_preset

# Estimates of a chunk and of the whole log may differ by the start of the chunk's filter
# (wide prior, one overlap of 50 filter time constants before the chunk: e^-50 of the start
# error) and by the smoother's end (the same after the chunk), i.e. rounding only. Measured
# at 1e-11 to 2e-9 relative (also on the real 1 Hz rig log); 1e-6 is the bound.
ESTIMATE_RTOL = 1e-6
# Window figures come from the same samples in both paths; only the estimates' rounding
# reaches them (SSI, means): 1e-8 relative leaves room for that and nothing else.
FIGURE_RTOL = 1e-8


def _run(rate: float, seconds: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sc = load_preset("pi")
    tr = integrate(sc.string, sc.controller, seconds, rate, state0=initial_state())
    rng = np.random.default_rng(seed)
    n = tr.t.size
    return (tr.t, tr.states[:, 4] + rng.normal(0.0, sc.noise.speed, n),
            tr.aux[:, 0] + rng.normal(0.0, sc.noise.torque, n))


@pytest.fixture(scope="module")
def damaged_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """40 minutes at 50 Hz with what field logs carry: a 30 s gap, a 20 s run with no
    measurement at all, null sentinels, empty cells, spikes, a 2 s gap (predicted through),
    a depth channel, and a stop of the rotary."""
    t, speed, torque = _run(50.0, 2400.0, 3)
    rng = np.random.default_rng(4)
    speed[1500 * 50: 1560 * 50] = 0.0  # the rotary stopped for a minute
    keep = ~(((t > 700) & (t < 730)) | ((t > 1900) & (t < 1902)))  # a gap, and a short one
    rpm = speed * 60 / (2 * np.pi)
    cells_speed = np.array([f"{v:.6f}" for v in rpm], dtype=object)
    cells_torque = np.array([f"{v / 1355.8179483314004:.6f}" for v in torque], dtype=object)
    blind = (t > 1200) & (t < 1220)
    cells_speed[blind] = "-999.25"
    cells_torque[blind] = "-999.25"
    for k in rng.choice(t.size, 40, replace=False):
        cells_speed[k] = ""
    for k in rng.choice(t.size, 25, replace=False):
        cells_torque[k] = "-999.25"
    for k in rng.choice(t.size, 12, replace=False):
        cells_speed[k] = f"{rpm[k] + 400:.6f}"  # spikes
    depth = 3000.0 + t * 0.004
    path = tmp_path_factory.mktemp("long") / "well.csv"
    lines = ["TIME (s),TD_RPM (rpm),TQ (kft.lbf),DBTM (m)"]
    lines += [f"{a:.2f},{b},{c},{d:.3f}" for a, b, c, d, k in zip(t, cells_speed, cells_torque, depth, keep) if k]
    path.write_text("\n".join(lines) + "\n")
    return path


def _close(a: object, b: object, rtol: float) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=rtol, abs_tol=rtol)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rtol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, rtol) for x, y in zip(a, b))
    return a == b


def _both(path: Path, tmp: Path, chunk: str, *extra: str) -> tuple[dict, dict, Path, Path]:
    whole, chunked = tmp / "whole", tmp / "chunked"
    base = ["analyze", str(path), "--viewer", "none", "--quiet", *extra]
    assert main([*base, "--out", str(whole), "--chunk", "off"]) == 0
    assert main([*base, "--out", str(chunked), "--chunk", chunk]) == 0
    return (read_summary(whole), read_summary(chunked),
            whole, chunked)


def _assert_same_analysis(a: dict, b: dict, whole: Path, chunked: Path,
                          files: tuple[str, ...] | list[str] = ("estimates.parquet", "report.html", "summary.json",
                                                                "windows.csv")
                          ) -> None:
    # the history says the log was read in pieces and analysed in chunks; nothing else differs
    plain = [h.split(", in pieces of")[0] for h in b["history"] if not h.startswith("analysed in ")]
    assert plain == a["history"] and len(plain) == len(b["history"]) - 1, b["history"]
    for key in a:
        if key not in ("history", "windows"):
            assert _close(a[key], b[key], FIGURE_RTOL), (key, a[key], b[key])
    assert [w["severity"] for w in a["windows"]] == [w["severity"] for w in b["windows"]]
    assert _close(a["windows"], b["windows"], FIGURE_RTOL)
    ta, tb = pq.read_table(whole / "estimates.parquet"), pq.read_table(chunked / "estimates.parquet")
    assert ta.column_names == tb.column_names and ta.num_rows == tb.num_rows
    for name in ta.column_names:
        x, y = ta[name].to_numpy(), tb[name].to_numpy()
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        scale = np.maximum(np.abs(x), 1e-3 * np.nanmax(np.abs(x)))
        assert np.nanmax(np.abs(x - y) / scale) <= ESTIMATE_RTOL, name
    assert sorted(p.name for p in chunked.iterdir() if p.name != ".drillscope-manifest.json") == sorted(files)


def test_chunked_csv_equals_the_whole_log(damaged_csv: Path, tmp_path: Path) -> None:
    a, b, whole, chunked = _both(damaged_csv, tmp_path, "240")
    _assert_same_analysis(a, b, whole, chunked)
    assert "analysed in 10 chunks of up to 240 s" in b["history"][-3]
    # what the log carries reached both summaries alike
    warnings = " ".join(b["warnings"])
    for fragment in ("null values (-999.25) set missing", "empty cells left missing", "spikes flagged",
                     "gaps longer than", "without a measurement longer than", "restarted after"):
        assert fragment in warnings, fragment
    labels = {w["severity"] for w in b["windows"]}
    assert {"gap", "stopped"} <= labels and b["depth_source"] == "bit_depth"
    # the estimate read as zero below zero, counted over the chunks as over the whole log
    # (compared above with the rest of the detector's table; here: there is something to count)
    assert b["detector"]["clipped"]["samples"] > 0 and b["detector"]["clipped"]["bit_speed_min"] < 0


def test_chunked_mcap_equals_the_whole_log(tmp_path: Path) -> None:
    """drillscope's MCAP layout, surface and truth messages in MCAP chunks that end apart."""
    from drillscope_mcap.layout import write_layout

    t, speed, torque = _run(100.0, 900.0, 5)
    log = Log(time=t, channels={"surface_speed": Channel(speed, "rad/s", "", "rad/s"),
                                "surface_torque": Channel(torque, "N·m", "", "N·m"),
                                "truth_bit_speed": Channel(speed * 0.9, "rad/s", "", "rad/s")})
    path = tmp_path / "run.mcap"
    write_layout(log, path, chunk_size=50_000)
    a, b, whole, chunked = _both(path, tmp_path, "120")
    _assert_same_analysis(a, b, whole, chunked)


def test_chunks_inside_a_long_gap(tmp_path: Path) -> None:
    """The rig off for 12 minutes: whole chunks with no sample at all, and one chunk that
    ends in the gap."""
    t, speed, torque = _run(20.0, 1800.0, 8)
    keep = (t < 500) | (t > 1220)
    rows = ["time [s],surface_speed [rad/s],surface_torque [N·m]"]
    rows += [f"{a:.2f},{b:.5f},{c:.3f}" for a, b, c in zip(t[keep], speed[keep], torque[keep])]
    path = tmp_path / "off.csv"
    path.write_text("\n".join(rows) + "\n")
    a, b, whole, chunked = _both(path, tmp_path, "120")
    _assert_same_analysis(a, b, whole, chunked)
    assert b["gaps"] == [[499.95, 1220.05]]


def _edge_case(name: str, t: np.ndarray, speed: np.ndarray, torque: np.ndarray) -> dict[str, np.ndarray]:
    """Columns of one of the logs that broke an earlier version of the chunked path."""
    angle = np.mod(np.concatenate([[0.0], np.cumsum(speed[:-1] * np.diff(t))]), 2 * np.pi)
    cols = {"time [s]": t, "surface_speed [rad/s]": speed.copy(), "surface_torque [N·m]": torque.copy()}
    if name == "burst_at_the_end":  # the last chunk's samples start inside one 3 s block of a window
        keep = (t <= 200.5) | (t >= 575)
        return {k: v[keep] for k, v in cols.items()}
    if name == "lone_sample_at_the_end":  # one sample after a gap longer than the overlap
        keep = (t <= 210) | (t == t[-1])
        return {k: v[keep] for k, v in cols.items()}
    if name == "torque_dropout":  # longer than the overlap, across a chunk boundary: held from before
        cols["surface_torque [N·m]"][(t > 200) & (t < 400)] = np.nan
    elif name == "two_runs_without_measurement":  # they share the one measured sample between them
        cols["surface_speed [rad/s]"][((t > 100) & (t < 110)) | ((t > 110) & (t < 120))] = np.nan
    elif name == "angle_only_turning_backwards":
        return {"time [s]": t, "surface_angle [rad]": np.mod(-angle, 2 * np.pi), "surface_torque [N·m]": -torque}
    elif name == "angle_dropout":  # longer than the overlap, across a chunk boundary
        cols["surface_angle [rad]"] = np.where((t > 200) & (t < 450), np.nan, angle)
    return cols


@pytest.mark.parametrize("name", ["burst_at_the_end", "lone_sample_at_the_end", "torque_dropout",
                                  "two_runs_without_measurement", "angle_only_turning_backwards", "angle_dropout"])
def test_edge_cases_equal_the_whole_log(name: str, tmp_path: Path) -> None:
    t, speed, torque = _run(50.0, 600.0, 9)
    cols = _edge_case(name, t, speed, torque)
    if "surface_speed [rad/s]" in cols:
        path = tmp_path / f"{name}.csv"
        np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="",
                   fmt="%.10g")
    else:  # the CSV reader wants a speed column; drillscope's MCAP layout takes the angle alone
        from drillscope.io.formats import writer_for

        path = tmp_path / f"{name}.mcap"
        writer_for(path).write(Log(time=cols.pop("time [s]"), channels={
            k.split()[0]: Channel(v, k.split()[1][1:-1], "", k.split()[1][1:-1]) for k, v in cols.items()}), path)
    a, b, whole, chunked = _both(path, tmp_path, "120", "--no-report")
    _assert_same_analysis(a, b, whole, chunked, files=["estimates.parquet", "summary.json", "windows.csv"])
    if name == "two_runs_without_measurement":
        assert any("in 2 runs without a measurement" in w for w in b["warnings"])


def test_reader_pieces_equal_the_whole_read(tmp_path: Path) -> None:
    """Backward and repeated time stamps (lenient), sentinels and empty cells: the pieces
    join to the whole read, with the same warnings."""
    from drillscope_csv import CsvFormat

    rows = ["time [s],surface_speed [rad/s],surface_torque [N·m]"]
    for k in range(3000):
        speed = "" if k % 97 == 0 else "-999.25" if k % 89 == 0 else f"{10 + np.sin(k / 30):.5f}"
        rows.append(f"{k * 0.1 if k % 500 != 7 else (k - 3) * 0.1:.1f},{speed},{20000 + k}")
    rows.insert(1200, rows[1200])  # a repeated stamp
    path = tmp_path / "odd.csv"
    path.write_text("\n".join(rows) + "\n")
    plugin = CsvFormat()
    whole = plugin.read(path, policy="lenient")
    pieces = plugin.chunks(path, policy="lenient", rows=700)
    parts = list(pieces)
    assert len(parts) > 3
    assert np.array_equal(np.concatenate([p.time for p in parts]), whole.time)
    for role in whole.channels:
        assert np.array_equal(np.concatenate([p.values[role] for p in parts]), whole[role], equal_nan=True)
    qc_warnings = [w for w in whole.warnings if w not in pieces.warnings]
    assert all("spike" in w or "gap" in w for w in qc_warnings), qc_warnings  # the core's, not the reader's
    assert any("backward" in w for w in pieces.warnings) and any("repeated" in w for w in pieces.warnings)


@pytest.mark.parametrize("sizes", [[1], [5, 0, 7, 300], [1000, 1, 1], [64] * 40])
def test_strided_keeps_the_whole_logs_items(sizes: list[int]) -> None:
    items = np.arange(sum(sizes) * 37, dtype=float)
    kept = Strided(100)
    start = 0
    for size in (s * 37 for s in sizes):
        kept.add(size, lambda p, s=start: items[s + p])
        start += size
    assert np.array_equal(kept.values(), items[::stride_for(items.size, 100)])


def test_thinned_table_draws_the_same_envelope() -> None:
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0.0, 5000.0, 1_000_000))
    columns = {"time_s": t, "bit_speed": rng.normal(10, 3, t.size), "bit_speed_std": rng.uniform(0, 1, t.size),
               "surface_speed": rng.normal(12, 1, t.size)}
    columns["surface_speed"][rng.choice(t.size, 50, replace=False)] = np.nan
    rows = thin_rows(t, columns, (0.0, 5000.0))
    # at most ten rows of 55 per bin: a bin's first, the lowest and highest of four series, a NaN
    assert rows.size < t.size / 4
    for name in ("bit_speed", "surface_speed"):
        full = envelope(t, columns[name], THIN_BINS // 10, (0.0, 5000.0))
        thin = envelope(t[rows], columns[name][rows], THIN_BINS // 10, (0.0, 5000.0))
        assert all(np.array_equal(x, y, equal_nan=True) for x, y in zip(full, thin)), name


def test_auto_chunks_a_large_file(damaged_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fleet, "AUTO_CHUNK_BYTES", 1000)
    monkeypatch.setattr(fleet, "AUTO_CHUNK_S", 600.0)
    assert main(["analyze", str(damaged_csv), "--out", str(tmp_path / "o"), "--viewer", "none", "--quiet",
                 "--no-report"]) == 0
    doc = read_summary(tmp_path / "o")
    assert any(h.startswith("analysed in 4 chunks of up to 600 s") for h in doc["history"])


@pytest.mark.parametrize("chunk", ["60", "lots", "-5"])
def test_impossible_chunk_length(damaged_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 chunk: str) -> None:
    assert main(["analyze", str(damaged_csv), "--out", str(tmp_path / "o"), "--chunk", chunk]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err)
    assert "--chunk" in err and not (tmp_path / "o").exists()


def test_a_layout_that_cannot_be_streamed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Decimal commas are parsed by the whole-file reader only (time stamps, EDR date and time
    columns included, stream: tests/test_csv_edr_chunks.py)."""
    path = tmp_path / "stamps.csv"
    rows = ["TIME;TD_RPM (rpm);TQ (N·m)"] + [f"{k},5;100,5;20000,25" for k in range(600)]
    path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "o"
    assert main(["analyze", str(path), "--out", str(out), "--chunk", "600", "--viewer", "none"]) == 2
    err = capsys.readouterr().err
    assert_cli_error(err, path)
    assert "--chunk off" in err and not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["stamps.csv"]


def test_chunks_without_any_measurement(tmp_path: Path) -> None:
    """500 s without speed or torque: whole chunks and their overlaps hold no measurement.
    Their estimates reach back and ahead to measured samples, as the whole log's do, and the
    run is left unestimated in both."""
    t, speed, torque = _run(20.0, 1200.0, 6)
    rows = ["time [s],surface_speed [rad/s],surface_torque [N·m]"]
    rows += [f"{a:.2f},{'' if 300 < a < 800 else f'{b:.5f}'},{'' if 300 < a < 800 else f'{c:.3f}'}"
             for a, b, c in zip(t, speed, torque)]
    path = tmp_path / "dark.csv"
    path.write_text("\n".join(rows) + "\n")
    a, b, whole, chunked = _both(path, tmp_path, "120")
    _assert_same_analysis(a, b, whole, chunked)
    assert b["estimator"]["counts"]["samples_unestimated"] == 9999


def test_a_stamp_decades_off_is_refused_in_chunks_as_whole(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """One stamp 40 years after an hour at 1 s: the chunked path refuses it in the whole
    read's sentence (drillscope.io.qc.span_check), before anything is sized by the span."""
    rows = ["TIME,TD_RPM (rpm),TQ (N·m)"] + [f"{k},100,20000" for k in range(3600)] + [f"{40 * 365 * 86400},100,20000"]
    path = tmp_path / "jump.csv"
    path.write_text("\n".join(rows) + "\n")
    errors = []
    for chunk in ("off", "600"):
        assert main(["analyze", str(path), "--out", str(tmp_path / chunk), "--chunk", chunk, "--viewer", "none"]) == 2
        err = capsys.readouterr().err
        assert_cli_error(err, path)
        errors.append(err)
    assert errors[0] == errors[1] and "the time jumps" in errors[0] and "after sample 3600" in errors[0]


def test_a_line_longer_than_any_row_is_refused_in_pieces(tmp_path: Path) -> None:
    """A file without line ends past its header (65 MiB on one line): text_blocks refuses it
    in one sentence instead of copying an ever longer carry block after block."""
    from conftest import assert_one_sentence

    from drillscope.errors import FormatError
    from drillscope.io.chunks import MAX_LINE, text_blocks

    path = tmp_path / "one.csv"
    with open(path, "wb") as handle:
        handle.write(b"time [s],surface_speed [rad/s]\n")
        handle.write(b"1," * ((MAX_LINE >> 1) + 1024))
    with pytest.raises(FormatError, match="longer than 64 MiB") as err:
        for _ in text_blocks(path, 1, 1 << 20):
            pass
    assert_one_sentence(str(err.value), path)
