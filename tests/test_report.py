"""The post-well report (drillscope.report): content, escaping, embedding, ordering of several
logs, reading result folders, atomic writing, decimation of long logs, and a screenshot in
headless Chromium."""

from __future__ import annotations

import base64
import copy
import io
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_sentence

from drillscope.detect.windows import DetectorSettings
from drillscope.errors import FormatError
from drillscope.pipeline.analysis import analyze, summary
from drillscope.pipeline.folder import write_outputs
from drillscope.pipeline.summary import SCHEMA
from drillscope.report import COLOURS, Result, envelope, load_result, render_report, write_report
from drillscope.report import SCHEMA as REPORT_SCHEMA
from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("/usr/bin/chromium") or shutil.which("chromium")
SECTIONS = ("Severity over time", "Summary", "Time share per class", "Surface speed and torque",
            "Stick-slip period against the natural period", "Severity over depth", "Events", "Warnings",
            "Estimator settings", "Detector settings", "Processing history")
PNG = re.compile(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"')


@pytest.fixture(scope="module")
def analysed():
    """A two-minute pi run in 40 s windows (three windows: the wind-up from rest, then one
    stick-slip event)."""
    sim = simulate(load_preset("pi").with_(duration=120.0, output_rate=20.0))
    a = analyze(sim.log(), detector=DetectorSettings(window_s=40.0))
    return a, summary(a)


@pytest.fixture(scope="module")
def result(analysed) -> Result:
    a, doc = analysed
    return Result(doc, a.estimates.columns, "pi-run")


@pytest.fixture(scope="module")
def page(result) -> str:
    return render_report([result])


def _images(page: str) -> list[np.ndarray]:
    import matplotlib.image as mpimg

    return [mpimg.imread(io.BytesIO(base64.b64decode(data)), format="png") for data in PNG.findall(page)]


def test_every_section_and_the_headline_figures(result, page):
    doc = result.summary
    for heading in SECTIONS:
        assert heading in page, heading
    assert "Severity over time" in page[:page.index("Summary</h3>")]  # the timeline leads
    for label in ("source", "reader", "duration", "samples", "sample rate", "overall severity (median window)",
                  "SSI (median window)", "worst window", "period from bit speed", "period from surface torque",
                  "first natural period of the string", "stick fraction", "events", "warnings"):
        assert f"<td>{label}</td>" in page, label
    assert doc["overall"]["severity"] in ("severe", "critical")
    assert f'>{doc["overall"]["severity"]}</span>' in page
    assert f'{doc["natural_period_s"]:.4g} s' in page and f'{doc["period_s"]:.4g} s' in page
    assert "simulate: pi" in page and "RTS smoother" in page  # source and history
    assert "friction_q" in page and "thresholds.critical" in page  # estimator and detector settings
    assert "carry no depth" in page  # no depth_m: that figure left out, in one line


def test_events_are_listed(result, page):
    events = result.summary["events"]
    assert events, "the pi run should have a stick-slip event"
    table = page[page.index('<table class="events">'):]
    table = table[:table.index("</table>")]
    assert table.count("<tr>") == len(events) + 1  # header and one row per event
    assert f'>{events[0]["worst"]}</span>' in table and f'{events[0]["t_end"]:.6g}' in table


def test_strings_from_the_summary_are_escaped(result):
    doc = copy.deepcopy(result.summary)
    attack = '<script>alert("x")</script>'
    doc["warnings"] = [*doc["warnings"], f"3 cells {attack} repaired"]
    doc["source"]["path"] = f"rig{attack}.csv"
    doc["history"].append(f"<img src=x onerror=alert(1)> {attack}")
    doc["estimator"]["string"] = attack
    doc["events"][0]["worst"] = attack  # not a class: shown as text, neutral colour
    doc["windows"][0]["severity"] = attack
    page = render_report([Result(doc, result.estimates, f"name {attack} $x^2$")])
    assert "<script" not in page and "<img src=x" not in page
    assert "3 cells &lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt; repaired" in page
    assert "name &lt;script&gt;" in page


def test_self_contained_images_decodable_and_deterministic(result, page):
    images = _images(page)
    assert len(images) >= 4  # timeline, speed and torque, time share, period
    for image in images:
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 300
        rgb = (image[..., :3] * 255).round().astype(np.int64)
        assert np.unique(rgb[..., 0] * 65536 + rgb[..., 1] * 256 + rgb[..., 2]).size > 20  # drawn, not blank
    assert not re.search(r"https?://|src=\"//|<link|<script|@import|url\(", page, re.I)
    assert set(re.findall(r'src="([a-z]+):', page)) == {"data"}
    assert render_report([result]) == page  # the same input gives the same page


def test_depth_figure_when_windows_have_depth(result, page):
    doc = copy.deepcopy(result.summary)
    for i, w in enumerate(doc["windows"]):
        w["depth_m"] = 2500.0 + 3.0 * i if i else None  # one window without depth
    with_depth = render_report([Result(doc, result.estimates, "deep")])
    assert 'alt="severity over depth"' in with_depth and "carry no depth" not in with_depth
    assert len(PNG.findall(with_depth)) == len(PNG.findall(page)) + 1


def test_a_malformed_summary_still_renders():
    """Summaries on disk are untrusted: missing keys and values of the wrong type show as
    dashes or escaped text."""
    odd = {"schema": SCHEMA,
           "windows": [{"t_start": 0, "t_end": 10, "severity": "bogus", "ssi": "high"}, {"t_start": "x"}, 5],
           "events": [{"t_start": None, "worst": 3}, "e"],
           "overall": {"severity": "severe", "worst": None, "ssi": "NaN"},
           "warnings": "not a list", "severity_fraction": {"none": "a"},
           "estimator": {"a": [1, "b", None], "b": {"c": True}},
           "duration_s": -5, "source": {"start_time": 12}, "detector": {"thresholds": {"mild": "x"}}}
    cases = [({"schema": SCHEMA}, {"time_s": np.empty(0)}),
             (odd, {"time_s": np.arange(5.0), "bit_speed": np.arange(5.0)}),
             ({"schema": SCHEMA, "windows": [{"t_start": 0, "t_end": 10, "severity": "stopped"}], "duration_s": 10},
              {"time_s": np.array([0.0, 10.0]), "surface_speed": np.array([np.nan, np.nan])})]
    for doc, est in cases:
        page = render_report([Result(doc, est, "odd")])
        assert "Processing history" in page and "</html>" in page
    assert "NaN" in render_report([Result(d, e, str(i)) for i, (d, e) in enumerate(cases)])


def test_several_logs_ordered_by_start_time(result):
    starts = {"c": "2024-05-02T00:00:00Z", "u1": None, "a": "2024-05-01T12:00:00+02:00", "u2": None,
              "b": "2024-05-01T11:00:00Z", "bad": "yesterday"}
    results = []
    for name, start in starts.items():
        doc = copy.deepcopy(result.summary)
        doc["source"]["start_time"] = start
        results.append(Result(doc, result.estimates, f"log-{name}"))
    page = render_report(results)
    headings = re.findall(r"<h2>\d+\. (log-[a-z0-9]+)</h2>", page)
    # 12:00+02:00 is 10:00 UTC, before 11:00 UTC; undated (and unreadable) ones after, as given
    assert headings == ["log-a", "log-b", "log-c", "log-u1", "log-u2", "log-bad"]
    assert page.index("Severity of every window, all logs") < page.index("<h2>1. log-a</h2>")
    rows = re.findall(r'<td><a href="#log-\d+">(log-[a-z0-9]+)</a></td>', page)
    assert rows == headings  # the overview table, one row per log
    assert page.count('<section id="log-') == len(results)
    dated = render_report([r for r in results if r.name in ("log-c", "log-a", "log-b")])
    assert re.findall(r"<h2>\d+\. (log-[a-z])</h2>", dated) == ["log-a", "log-b", "log-c"]
    # events in each log's clock time: the one event starts after the 40 s wind-up window
    assert "start (UTC+02:00)" in dated and "2024-05-01 12:00:40" in dated


def test_load_result_reads_an_output_folder(analysed, tmp_path):
    a, doc = analysed
    for fmt in ("parquet", "csv"):
        out = tmp_path / f"run-{fmt}"
        write_outputs(a, out, fmt=fmt)
        loaded = load_result(out)
        assert loaded.name == out.name and loaded.summary == json.loads(json.dumps(doc))
        for name, column in a.estimates.columns.items():
            np.testing.assert_array_equal(loaded.estimates[name], column)
    page = render_report([loaded])
    assert "Processing history" in page and len(PNG.findall(page)) >= 4


def test_load_result_errors_are_one_sentence(analysed, tmp_path):
    a, _ = analysed
    missing = tmp_path / "nowhere"
    with pytest.raises(FormatError) as err:
        load_result(missing)
    assert_one_sentence(str(err.value), missing)
    file = tmp_path / "file.txt"
    file.write_text("x")
    with pytest.raises(FormatError) as err:
        load_result(file)
    assert_one_sentence(str(err.value), file)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FormatError, match="summary.json") as err:
        load_result(empty)
    assert_one_sentence(str(err.value), empty)
    out = tmp_path / "res"
    write_outputs(a, out)
    doc = json.loads((out / "summary.json").read_text())
    for text in (json.dumps({**doc, "schema": "drillscope.pipeline.validation/1"}), json.dumps([1, 2]), '{"schema": '):
        (out / "summary.json").write_text(text)
        with pytest.raises(FormatError) as err:
            load_result(out)
        assert_one_sentence(str(err.value), out / "summary.json")
    (out / "summary.json").write_text(json.dumps(doc))
    (out / "estimates.parquet").unlink()
    with pytest.raises(FormatError, match="estimates") as err:
        load_result(out)
    assert_one_sentence(str(err.value), out)
    (out / "estimates.csv").write_text("not,a\ntable")
    with pytest.raises(FormatError) as err:
        load_result(out)
    assert_one_sentence(str(err.value), out / "estimates.csv")


def test_write_report_is_atomic(page, tmp_path, monkeypatch):
    target = tmp_path / "report.html"
    target.write_text("the old report")
    with pytest.raises(FormatError) as err:
        write_report(page, tmp_path / "missing" / "report.html")
    assert_one_sentence(str(err.value), tmp_path / "missing" / "report.html")
    assert not (tmp_path / "missing").exists()

    def fail(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("os.replace", fail)
    with pytest.raises(FormatError, match="No space left") as err:
        write_report(page, target)
    assert_one_sentence(str(err.value), target)
    assert target.read_text() == "the old report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]  # no temporary file left
    monkeypatch.undo()
    write_report(page, target)
    assert target.read_text(encoding="utf-8") == page
    with pytest.raises(FormatError):
        write_report(page, tmp_path)  # a folder
    assert REPORT_SCHEMA == SCHEMA


def test_envelope_keeps_extremes_and_gaps():
    t = np.arange(1_000_000) / 100.0
    y = np.sin(t)
    y[500_000] = 7.0  # a one-sample spike
    y[200_000:230_000] = np.nan  # a 300 s gap: 3 % of the axis, 30 columns of 1000
    x, v = envelope(t, y, 1000)
    assert x.size == v.size == 3000
    assert np.nanmax(v) == 7.0 and np.nanmin(v) == pytest.approx(-1.0, abs=1e-6)
    inside = (x > 2000.0 + 10.0) & (x < 2300.0 - 10.0)
    assert inside.sum() > 50 and np.isnan(v[inside]).all()
    assert np.isfinite(v[(x > 100) & (x < 1900)]).all()
    # a time gap (no rows at all) stays a gap too
    tg = np.concatenate([t[:300_000], t[400_000:] + 0.0])
    xg, vg = envelope(tg, np.cos(tg), 1000)
    assert np.isnan(vg[(xg > 3010) & (xg < 3990)]).all()
    short_t, short_y = envelope(t[:100], y[:100], 1000)
    np.testing.assert_array_equal(short_t, t[:100])


def test_a_day_at_100_hz_is_drawn_from_a_few_points_per_pixel(result, monkeypatch):
    """8.64 million samples (the estimates tiled to a day at 100 Hz, 1440 windows of 60 s):
    every line and band matplotlib is given holds at most three points per pixel column of
    its figure (the min/max envelope), however long the log, and the four long series are
    drawn (the work the render does is bounded, on any machine: no clock involved)."""
    from matplotlib.axes import Axes

    from drillscope.report import figures

    drawn: list[int] = []  # points of each line drawn
    bands: list[int] = []  # points of each filled band
    real_plot, real_fill = Axes.plot, Axes.fill_between

    def plot(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        lines = real_plot(self, *args, **kwargs)
        drawn.extend(len(line.get_xdata()) for line in lines)
        return lines

    def fill_between(self, x, *args, **kwargs):  # type: ignore[no-untyped-def]
        bands.append(len(x))
        return real_fill(self, x, *args, **kwargs)

    monkeypatch.setattr(Axes, "plot", plot)
    monkeypatch.setattr(Axes, "fill_between", fill_between)
    n = 24 * 3600 * 100
    t = np.arange(n) / 100.0
    phase = 2 * np.pi * t / 16.2
    bit = np.maximum(0.0, 11.0 + 14.0 * np.sin(phase))
    est = {"time_s": t, "surface_speed": 11.0 + 0.5 * np.sin(phase + 1.0),
           "surface_torque": 4e4 + 1.5e4 * np.sin(phase),
           "bit_speed": bit, "bit_speed_std": np.full(n, 0.8), "friction_torque": 3.5e4 + 5e3 * np.sin(phase - 1.0)}
    est["surface_speed"][4_000_000:4_030_000] = np.nan
    doc = copy.deepcopy(result.summary)
    template = doc["windows"][-1]
    doc["windows"] = [{**template, "t_start": 60.0 * i, "t_end": 60.0 * (i + 1),
                       "severity": ("severe", "moderate", "critical", "stopped")[i // 360]} for i in range(1440)]
    doc["duration_s"], doc["samples"] = float(t[-1]), n
    doc["source"]["start_time"] = "2024-05-01T06:00:00+00:00"
    page = render_report([Result(doc, est, "day")])
    assert len(page) < 2_000_000 and len(PNG.findall(page)) >= 4
    columns = figures._COLUMNS  # pixel columns of the full-width figures
    assert drawn and max(drawn) <= 3 * columns, f"a line of {max(drawn)} points for {columns} columns"
    assert bands and max(bands) <= columns
    assert sum(n > columns for n in drawn) >= 4  # surface and bit speed, surface and friction torque: all drawn
    assert sum(drawn) + sum(bands) < 100 * columns < n // 40  # the page drew a small share of the samples


def test_import_does_not_load_matplotlib():
    code = "import sys, drillscope.report; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.stdout.strip() == "False"


def test_chromium_renders_the_first_screen(result, page, tmp_path):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install -y chromium): the screenshot test needs it")
    import matplotlib.image as mpimg

    html = tmp_path / "report.html"
    write_report(page, html)
    png = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                    "--disable-background-networking", "--disable-component-update", "--disable-sync",
                    "--hide-scrollbars", f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={png}",
                    "--window-size=1280,2000", html.as_uri()], check=True, capture_output=True, timeout=180)
    shot = mpimg.imread(png)[..., :3]
    assert shot.shape[:2] == (2000, 1280)
    pixels = (shot.reshape(-1, 3) * 255).round().astype(np.int32)
    colours = np.unique(pixels[:, 0] * 65536 + pixels[:, 1] * 256 + pixels[:, 2])
    assert colours.size > 500, "the screenshot looks blank"
    assert (pixels.min(axis=1) < 200).mean() > 0.08  # text, bars and lines, not just background
    top = pixels[: 1000 * 1280]  # the first screen shows the timeline in the classes' colours
    for label in {w["severity"] for w in result.summary["windows"]}:
        rgb = np.array([int(COLOURS[label][i:i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(top - rgb).max(axis=1) <= 8).sum() > 3000, label
