"""The rerun stream (drillscope.viewer): sinks, entities and values read back from the
``.rrd``, a loopback gRPC receiver, and the simulation's collar view.

A short simulated analysis (the pi preset for 40 s at 20 Hz) is logged; files are read
back with ``rerun.chunk.RrdReader``. The loopback test waits for rerun's own
``--test-receive`` receiver, which quits about 12 s after the last message.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest

rr = pytest.importorskip("rerun")

from conftest import free_port  # noqa: E402
from ports import refusing_port  # noqa: E402

from drillscope import viewer  # noqa: E402
from drillscope.errors import FormatError, ParameterError  # noqa: E402
from drillscope.io.log import Channel, Log  # noqa: E402
from drillscope.io.qc import find_gaps  # noqa: E402
from drillscope.pipeline.analysis import analyze, summary  # noqa: E402
from drillscope.report.results import read_summary  # noqa: E402
from drillscope.sim.scenario import load_preset  # noqa: E402
from drillscope.sim.simulate import simulate  # noqa: E402


@pytest.fixture(scope="module")
def short():  # type: ignore[no-untyped-def]
    """A 40 s, 20 Hz pi simulation, its log, analysis and summary (10 s windows: the default
    of three natural periods would make the whole log one wind-up window, unclassified)."""
    from drillscope.detect.windows import DetectorSettings

    sim = simulate(load_preset("pi").with_(duration=40.0, output_rate=20.0))
    log = sim.log()
    analysis = analyze(log, detector=DetectorSettings(window_s=10.0))
    return sim, log, analysis, summary(analysis)


@pytest.fixture
def headless(monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform == "darwin" or sys.platform.startswith("win"):  # a display is always assumed there
        monkeypatch.setattr(viewer.sinks, "has_display", lambda *args, **kwargs: False)


def _wait_listening(port: int, process: subprocess.Popen, timeout: float = 20.0) -> None:  # type: ignore[type-arg]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.05)
    raise AssertionError(f"nothing listens on port {port}")


def _save(path: Path, *parts, simulation=None) -> str:  # type: ignore[no-untyped-def]
    rec, sentence = viewer.open_stream("save", application_id="drillscope-test", recording_name="test",
                                       save_path=path)
    if parts:
        viewer.log_analysis(rec, *parts)
    if simulation is not None:
        viewer.log_simulation(rec, simulation)
    viewer.close_stream(rec, "save")
    return sentence


def _read(path: Path) -> tuple[dict[str, list[pa.RecordBatch]], dict[str, dict[str, list]]]:
    """Temporal record batches and static columns of every entity (paths without the
    leading slash)."""
    temporal: dict[str, list[pa.RecordBatch]] = {}
    static: dict[str, dict[str, list]] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        entity = chunk.entity_path.lstrip("/")
        if chunk.is_static:
            static.setdefault(entity, {}).update({n: batch.column(n).to_pylist() for n in batch.schema.names
                                                  if n != "rerun.controls.RowId"})
        else:
            temporal.setdefault(entity, []).append(batch)
    return temporal, static


def _rows(batches: list[pa.RecordBatch], column: str = "Scalars:scalars") -> tuple[np.ndarray, np.ndarray, pa.Array]:
    """Times [ns], values per row and the flattened values of one component, in time order."""
    times = [b.column("time").cast(pa.int64()).to_numpy() for b in batches]
    order = np.argsort([t[0] for t in times], kind="stable")
    batches = [batches[i] for i in order]
    times = np.concatenate([times[i] for i in order])
    lists = pa.concat_arrays([b.column(column) for b in batches])
    return times, pc.list_value_length(lists).to_numpy(zero_copy_only=False), lists.flatten()


def _values(batches: list[pa.RecordBatch], series: int) -> tuple[np.ndarray, np.ndarray]:
    times, lengths, flat = _rows(batches)
    assert np.all(lengths == series)
    return times, flat.to_numpy().reshape(-1, series)


# --------------------------------------------------------------------------- save

def test_a_log_analysed_in_chunks_is_recorded_chunk_by_chunk(tmp_path):  # type: ignore[no-untyped-def]
    """drillscope.pipeline.longlog sends each chunk's estimates as it goes, then the results: the
    recording holds every sample of the table once, in order."""

    import pyarrow.parquet as pq

    from drillscope.cli import main
    from drillscope.io.formats import writer_for
    from drillscope.sim.integrate import initial_state, integrate

    sc = load_preset("pi")
    run = integrate(sc.string, sc.controller, 400.0, 20.0, state0=initial_state())
    log = tmp_path / "run.mcap"
    writer_for(log).write(Log(time=run.t, channels={
        "surface_speed": Channel(run.states[:, 4] + 0.05 * np.sin(run.t * 7.0), "rad/s", "", "rad/s"),
        "surface_torque": Channel(run.aux[:, 0], "N·m", "", "N·m"),
        "truth_bit_speed": Channel(run.states[:, 7], "rad/s", "", "rad/s")}), log)
    out = tmp_path / "out"
    assert main(["analyze", str(log), "--out", str(out), "--chunk", "120", "--viewer", "save", "--quiet",
                 "--no-report"]) == 0
    doc = read_summary(out)
    assert any(h.startswith("analysed in 3 chunks") for h in doc["history"])
    temporal, _ = _read(out / "run.rrd")
    table = pq.read_table(out / "estimates.parquet")
    t, bit = _values(temporal["speed/bit"], 4)
    assert np.array_equal(t, np.round(table["time_s"].to_numpy() * 1e9).astype(np.int64))
    assert np.array_equal(bit[:, 0], table["bit_speed"].to_numpy())
    assert "severity/class" in temporal and "truth/speed/bit_speed" in temporal



def test_saved_recording_holds_the_estimates_exactly(short, tmp_path, headless):  # type: ignore[no-untyped-def]
    sim, log, analysis, doc = short
    path = tmp_path / "pi.rrd"
    sentence = _save(path, analysis, doc)
    assert sentence == f"the rerun recording is saved to {path}"
    temporal, static = _read(path)
    est = analysis.estimates
    expected_ns = np.round(est["time_s"] * 1e9).astype(np.int64)
    for entity in ("speed/surface", "speed/bit", "torque/surface", "torque/friction", "angle/surface",
                   "truth/speed/bit_speed", "truth/torque/bit_torque", "truth/torque/friction_torque",
                   "severity/class", "severity/ssi", "severity/thresholds"):
        assert entity in temporal, entity
    t, bit = _values(temporal["speed/bit"], 4)
    assert np.array_equal(t, expected_ns) and t[0] == 0 and t[-1] == 40_000_000_000
    assert np.array_equal(bit[:, 0], est["bit_speed"])
    assert np.array_equal(bit[:, 1], est["bit_speed"] - 2 * est["bit_speed_std"])
    assert np.array_equal(bit[:, 2], est["bit_speed"] + 2 * est["bit_speed_std"])
    assert np.array_equal(bit[:, 3], est["bit_speed_filtered"])
    t, friction = _values(temporal["torque/friction"], 3)
    assert np.array_equal(t, expected_ns)
    assert np.array_equal(friction[:, 0], est["friction_torque"])
    assert np.array_equal(friction[:, 1], est["friction_torque"] - 2 * est["friction_torque_std"])
    assert np.array_equal(friction[:, 2], est["friction_torque"] + 2 * est["friction_torque_std"])
    t, surface = _values(temporal["speed/surface"], 1)
    assert np.array_equal(t, expected_ns) and np.array_equal(surface[:, 0], log["surface_speed"])
    assert np.array_equal(_values(temporal["torque/surface"], 1)[1][:, 0], log["surface_torque"])
    assert np.array_equal(_values(temporal["truth/speed/bit_speed"], 1)[1][:, 0], log["truth_bit_speed"])
    # styling: static, once per entity
    assert static["speed/bit"]["SeriesLines:names"] == [["bit speed (estimate)", "bit speed −2σ", "bit speed +2σ",
                                                         "bit speed (causal filter)"]]
    assert static["speed/bit"]["SeriesLines:aggregation_policy"] == [[5]]  # MinMax: the swing stays visible
    # a state per window from its start, a reset at the end of the last one
    windows = doc["windows"]
    times, _, states = _rows(temporal["severity/class"], "StateChange:state")
    assert states.to_pylist() == [w["severity"] for w in windows] + [""]
    assert np.array_equal(times, np.round(np.array([w["t_start"] for w in windows] + [windows[-1]["t_end"]])
                                          * 1e9).astype(np.int64))
    assert static["severity/class"]["StateConfiguration:values"][0][:5] == ["none", "mild", "moderate", "severe",
                                                                            "critical"]
    _, lengths, ssi = _rows(temporal["severity/ssi"])  # no value for the unclassified (wind-up) windows
    first = next(w["ssi"] for w in windows if w["ssi"] is not None)
    assert lengths.max() == 1 and ssi.to_numpy()[0] == pytest.approx(first)
    assert static["__properties/drillscope"]["severity"] == [[doc["overall"]["severity"]]]
    # complete: a footer (LazyStore needs it), a blueprint, and rerun's own check passes
    reader = rr.chunk.RrdReader(path)
    assert reader.recordings() and reader.blueprints()
    assert len(reader.store()) > 0
    exe = viewer.viewer_executable()
    assert exe is not None
    done = subprocess.run([str(exe), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_missing_samples_and_gaps_are_breaks_in_the_lines(short, tmp_path, headless, monkeypatch):  # type: ignore[no-untyped-def]
    _, log, _, _ = short
    monkeypatch.setattr(viewer.entities, "CHUNK_ROWS", 100)  # a chunk of NaN only; the gap at a chunk's first row
    keep = np.ones(len(log), bool)
    keep[400:440] = False  # two seconds without samples
    time_s = log.time[keep]
    channels = {r: Channel(log[r][keep].copy(), c.unit, c.source_name, c.source_unit) for r, c in log.channels.items()}
    channels["surface_speed"].values[150:300] = np.nan
    holey = Log(time=time_s, channels=channels, source="holey", gaps=find_gaps(time_s))
    assert len(holey.gaps) == 1
    analysis = analyze(holey)
    path = tmp_path / "holey.rrd"
    _save(path, analysis, summary(analysis))
    temporal, _ = _read(path)
    gap_ns = round(0.5 * sum(holey.gaps[0]) * 1e9)
    t, lengths, flat = _rows(temporal["speed/surface"])
    assert t.size == time_s.size + 1 and np.all(np.diff(t) > 0)  # one break row in the gap, in time order
    assert list(np.flatnonzero(lengths == 0)) == [*range(150, 300), 400]
    assert t[400] == gap_ns
    assert np.array_equal(flat.to_numpy(), holey["surface_speed"][np.isfinite(holey["surface_speed"])])
    t, lengths, _ = _rows(temporal["speed/bit"])
    assert list(np.flatnonzero(lengths == 0)) == [400] and t[400] == gap_ns and np.all(lengths[lengths > 0] == 4)
    temporal_text = _rows(temporal["events/gaps"], "TextLog:text")[2].to_pylist()
    assert len(temporal_text) == 1 and temporal_text[0].startswith("gap: no samples from")


def test_series_rows_puts_breaks_at_nans_and_gaps():
    t = np.array([0, 10, 20, 30], dtype=np.int64)
    times, lengths, values = viewer.series_rows(t, [np.array([1.0, np.nan, 3.0, 4.0])], np.array([25]))
    assert list(times) == [0, 10, 20, 25, 30] and list(lengths) == [1, 0, 1, 0, 1] and list(values) == [1, 3, 4]
    times, lengths, values = viewer.series_rows(t, [np.arange(4.0), 10 + np.arange(4.0)])
    assert times is t and lengths is None and list(values) == [0, 10, 1, 11, 2, 12, 3, 13]
    _, lengths, values = viewer.series_rows(t, [np.array([np.nan, 1, 2, 3]), np.array([np.nan, 5, np.nan, 7])])
    assert list(lengths) == [0, 2, 2, 2] and np.isnan(values[3])  # a row keeps a NaN unless all are NaN


def test_plot_range_ignores_start_up_outliers():
    x = np.concatenate([np.full(10, -500.0), np.linspace(0.0, 40.0, 9990)])
    lo, hi = viewer.plot_range([x])
    assert -5.0 < lo < 0.0 and 40.0 < hi < 45.0
    assert viewer.plot_range([np.full(5, 3.0)]) is None and viewer.plot_range([np.array([np.nan])]) is None


# --------------------------------------------------------------------------- sinks

def test_auto_without_display_or_url_saves_and_says_why(short, tmp_path, headless):  # type: ignore[no-untyped-def]
    path = tmp_path / "auto.rrd"
    rec, sentence = viewer.open_stream("auto", application_id="drillscope-test", recording_name="auto",
                                       save_path=path)
    assert rec is not None and sentence == f"no display, so the rerun recording is saved to {path}"
    viewer.keep_serving(rec)  # not serving: returns at once
    viewer.close_stream(rec, "auto")
    assert rr.chunk.RrdReader(path).recordings()


def test_sink_choice():
    exe = Path("/opt/rerun")
    assert viewer.choose_sink("auto", url="rerun+http://h:1/proxy", display=True, executable=exe)[0] == "connect"
    assert viewer.choose_sink("auto", url=None, display=True, executable=exe) == \
        ("spawn", "a display is available, so ")
    assert viewer.choose_sink("auto", url=None, display=True, executable=None)[0] == "save"
    assert viewer.choose_sink("auto", url=None, display=False, executable=exe) == ("save", "no display, so ")
    assert viewer.choose_sink("serve", url=None, display=False, executable=None) == ("serve", "")
    assert viewer.has_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert not viewer.has_display({"DISPLAY": ""}, "linux") and viewer.has_display({}, "darwin")


def test_none_records_nothing(short):  # type: ignore[no-untyped-def]
    sim, _, analysis, doc = short
    rec, sentence = viewer.open_stream("none", application_id="x", recording_name="x", save_path=None)
    assert rec is None and "none" in sentence
    viewer.log_analysis(rec, analysis, doc)  # no-ops
    viewer.log_simulation(rec, sim)
    viewer.close_stream(rec, "none")


def test_spawn_without_display_is_refused(headless):  # type: ignore[no-untyped-def]
    with pytest.raises(ParameterError, match="no display.*--viewer save"):
        viewer.open_stream("spawn", application_id="x", recording_name="x", save_path=None)


@pytest.mark.parametrize("url", ["http://127.0.0.1:9876/proxy", "rerun+http://:9876/proxy",
                                 "rerun+http://127.0.0.1:99999/proxy", "rerun+http://127.0.0.1:9876/",
                                 "rerun+http://127.0.0.1:port/proxy", "127.0.0.1:9876"])
def test_malformed_url_is_refused(url):  # type: ignore[no-untyped-def]
    with pytest.raises(ParameterError, match=r"rerun URL .*; give one like rerun\+http://127\.0\.0\.1:9876/proxy\.$"):
        viewer.open_stream("connect", application_id="x", recording_name="x", save_path=None, url=url)


def test_url_parts():
    assert viewer.parse_url("rerun+http://10.0.0.2:9877/proxy") == ("10.0.0.2", 9877)
    assert viewer.parse_url("rerun+https://viewer.example.com/proxy") == ("viewer.example.com", 443)


def test_no_viewer_at_the_url_is_an_error_not_a_silent_loss(monkeypatch):
    """The URL is tried once, with a bounded timeout, and the refusal said in a sentence
    (the probe's work counted, not timed)."""
    attempts = []
    real = viewer.sinks.socket.create_connection

    def connect(address, timeout=None, *args, **kwargs):  # type: ignore[no-untyped-def]
        attempts.append((address, timeout))
        return real(address, timeout, *args, **kwargs)

    monkeypatch.setattr(viewer.sinks.socket, "create_connection", connect)
    with refusing_port() as port:
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        with pytest.raises(ParameterError, match=f"no rerun viewer answers at {re.escape(url)}.*--viewer save"):
            viewer.open_stream("connect", application_id="x", recording_name="x", save_path=None, url=url)
    assert len(attempts) == 1 and attempts[0][0] == ("127.0.0.1", port)
    assert attempts[0][1] is not None and 0 < attempts[0][1] <= 5.0  # never waits without bound


def test_bad_save_targets(tmp_path):  # type: ignore[no-untyped-def]
    with pytest.raises(ParameterError, match="no .rrd file was given"):
        viewer.open_stream("save", application_id="x", recording_name="x", save_path=None)
    with pytest.raises(FormatError, match="cannot write the rerun recording"):
        viewer.open_stream("save", application_id="x", recording_name="x", save_path=tmp_path / "no" / "x.rrd")
    with pytest.raises(ParameterError, match="--viewer 'window' is unknown"):
        viewer.open_stream("window", application_id="x", recording_name="x", save_path=None)


def test_rerun_switched_off_is_an_error(tmp_path, monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(ParameterError, match="switched off"):
        viewer.open_stream("save", application_id="x", recording_name="x", save_path=tmp_path / "x.rrd")


def test_stream_to_a_receiver_over_loopback(short):  # type: ignore[no-untyped-def]
    _, _, analysis, doc = short
    exe = viewer.viewer_executable()
    assert exe is not None
    port = free_port()
    receiver = subprocess.Popen([str(exe), "--test-receive", "--port", str(port)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env={**os.environ, "RERUN_APP_ONLY": "true"})
    try:
        _wait_listening(port, receiver)
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        rec, sentence = viewer.open_stream("auto", application_id="drillscope-test", recording_name="loopback",
                                           save_path=None, url=url)
        assert sentence.startswith(f"a viewer URL was given, so the rerun recording streams to the viewer at {url}")
        viewer.log_analysis(rec, analysis, doc)
        viewer.close_stream(rec, "auto")
        _, err = receiver.communicate(timeout=60)  # it quits about 12 s after the last message
    finally:
        if receiver.poll() is None:
            receiver.kill()
    assert receiver.returncode == 0, err
    received = re.search(r"successfully receiving (\d+) messages", err)
    assert received and int(received.group(1)) >= 20, err  # properties, styling, columns of every entity


def test_a_viewer_that_goes_away_is_reported(short, tmp_path):  # type: ignore[no-untyped-def]
    _, _, analysis, doc = short
    exe = viewer.viewer_executable()
    port = free_port()
    receiver = subprocess.Popen([str(exe), "--save", str(tmp_path / "got.rrd"), "--port", str(port)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_listening(port, receiver)
        rec, _ = viewer.open_stream("connect", application_id="drillscope-test", recording_name="gone",
                                    save_path=None, url=f"rerun+http://127.0.0.1:{port}/proxy")
        receiver.send_signal(signal.SIGINT)
        try:
            receiver.wait(timeout=20)
        except subprocess.TimeoutExpired:  # a loaded machine can keep rerun's shutdown busy: it goes all the same
            receiver.kill()
            receiver.wait(timeout=20)
        viewer.log_analysis(rec, analysis, doc)
        with pytest.raises(ParameterError, match="stopped receiving before the recording was complete"):
            viewer.close_stream(rec, "connect")
    finally:
        if receiver.poll() is None:
            receiver.kill()


def test_serve_gives_the_url_and_stops_on_close(short, monkeypatch):  # type: ignore[no-untyped-def]
    _, _, analysis, doc = short
    port = free_port()
    rec, sentence = viewer.open_stream("serve", application_id="drillscope-test", recording_name="served",
                                       save_path=None, url=f"rerun+http://127.0.0.1:{port}/proxy")
    assert f"rerun --connect rerun+http://127.0.0.1:{port}/proxy" in sentence
    viewer.log_analysis(rec, analysis, doc)
    clock = _FakeClock()
    with monkeypatch.context() as patch:  # keep_serving's clock: it waits out timeout_s, counted not timed
        patch.setattr(viewer.sinks, "time", clock)
        viewer.keep_serving(rec, timeout_s=1.3)
    assert clock.now >= 1.3 and clock.sleeps and max(clock.sleeps) <= 0.5  # in steps, to stay interruptible
    assert clock.now - clock.sleeps[-1] < 1.3  # and no longer than asked (the clock starts at 0)
    socket.create_connection(("127.0.0.1", port), timeout=2).close()  # served while open
    viewer.close_stream(rec, "serve")
    for _ in range(200):  # the server's socket closes as rerun shuts it down: polled, no fixed delay
        try:
            socket.create_connection(("127.0.0.1", port), timeout=2).close()
        except OSError:
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"port {port} still served after close_stream")


class _FakeClock:
    """``time.monotonic`` and ``time.sleep`` of a clock that moves only when slept on."""

    def __init__(self) -> None:
        self.now = 0.0
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


# --------------------------------------------------------------------------- simulation

def test_simulation_collar_inside_the_wall_circle(short, tmp_path, headless):  # type: ignore[no-untyped-def]
    sim, log, analysis, doc = short
    path = tmp_path / "sim.rrd"
    _save(path, analysis, doc, simulation=sim)  # the analysis of the same log, then the simulation
    temporal, static = _read(path)
    clearance = sim.scenario.string.Rh - sim.scenario.string.R
    wall = np.array(static["collar/wall"]["LineStrips2D:strips"][0][0])
    assert np.allclose(np.hypot(wall[:, 0], wall[:, 1]), clearance) and np.allclose(wall[0], wall[-1])
    states = sim.trajectory.states
    xy = states[:, 8:10].astype(np.float32)  # rerun's 2D positions are float32 (1e-8 m here)
    assert np.array_equal(np.array(static["collar/path"]["LineStrips2D:strips"][0][0], dtype=np.float32), xy)
    times, lengths, flat = _rows(temporal["collar/centre"], "Points2D:positions")
    assert np.all(lengths == 1) and np.array_equal(times, np.round(log.time * 1e9).astype(np.int64))
    centre = np.array(flat.to_pylist(), dtype=np.float32)
    assert np.array_equal(centre, xy)
    # the whirling collar reaches the wall circle (the wall is compliant: 1.4 mm deep here)
    assert clearance < np.hypot(*centre.T).max() < 1.03 * clearance
    # channels the analysis already sent are not sent twice
    assert sum(b.num_rows for b in temporal["truth/speed/bit_speed"]) == len(log)
    assert sum(b.num_rows for b in temporal["speed/surface"]) == len(log)
    assert static["__properties/simulation"]["scenario"] == [["pi"]]


def test_simulation_alone_has_its_channels_and_collar(short, tmp_path, headless):  # type: ignore[no-untyped-def]
    sim, log, _, _ = short
    path = tmp_path / "sim_only.rrd"
    _save(path, simulation=sim)
    temporal, static = _read(path)
    assert {"speed/surface", "torque/surface", "truth/speed/bit_speed", "truth/position/collar_x",
            "collar/centre"} <= set(temporal)
    assert "speed/bit" not in temporal and "collar/wall" in static
    assert np.array_equal(_values(temporal["truth/position/collar_y"], 1)[1][:, 0], log["truth_collar_y"])
