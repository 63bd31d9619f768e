"""MCAP: drillscope's layout (round trip, bulk path, recovery) and other recordings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, preset_simulation

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io.formats import reader_for, writer_for
from drillscope.io.mnemonics import ColumnSpec, parse_map_option

RPM = 2 * np.pi / 60


@pytest.fixture(scope="module")
def pi_mcap(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "pi.mcap"
    writer_for(path).write(preset_simulation("pi").log(), path)
    return path


def test_round_trip_same_log(pi_mcap, tmp_path):
    expected = preset_simulation("pi").log()
    log = reader_for(pi_mcap).read(pi_mcap)
    assert log.reader == "mcap" and set(log.channels) == set(expected.channels)
    for role in expected.channels:
        assert np.array_equal(log[role], expected[role]), role
        assert log.channels[role].unit == expected.channels[role].unit
    assert np.abs(log.time - expected.time).max() < 1e-9  # nanosecond log times
    assert log.history[: len(expected.history)] == expected.history
    # the CSV written from the same simulation reads back to the same channels
    csv = tmp_path / "pi.csv"
    writer_for(csv).write(expected, csv)
    from_csv = reader_for(csv).read(csv)
    for role in expected.channels:
        assert np.array_equal(from_csv[role], log[role])


def test_cli_simulate_writes_mcap(tmp_path):
    out = tmp_path / "s.mcap"
    assert main(["simulate", "--preset", "smooth", "--duration", "3", "--out", str(out), "-q"]) == 0
    assert out.read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert len(reader_for(out).read(out)) == 301


def test_truncated_file_recovers_complete_chunks(pi_mcap, tmp_path):
    data = pi_mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    log = reader_for(cut).read(cut)
    assert 0.3 * 15001 < len(log) < 0.7 * 15001
    assert any("damaged after" in w and "is lost" in w for w in log.warnings)
    full = preset_simulation("pi").log()
    n = len(log)
    assert np.array_equal(log["surface_speed"], full["surface_speed"][:n])


def test_crc_broken_chunk_is_skipped_and_counted(pi_mcap, tmp_path):
    """A byte flipped inside one compressed chunk: that chunk, and only it, is skipped and
    counted; every other sample is read as written (the file's own chunk index says which
    samples the broken chunk held)."""
    from mcap.reader import make_reader

    data = bytearray(pi_mcap.read_bytes())
    where = len(data) // 3
    with pi_mcap.open("rb") as f:
        index = make_reader(f).get_summary().chunk_indexes
    hit = [c for c in index if c.chunk_start_offset <= where < c.chunk_start_offset + c.chunk_length]
    assert len(hit) == 1 and 0 < index.index(hit[0]) < len(index) - 1  # a chunk in the middle: not the first or last
    data[where] ^= 0xFF
    broken = tmp_path / "crc.mcap"
    broken.write_bytes(bytes(data))
    log = reader_for(broken).read(broken)
    assert f"mcap: 1 of {len(index)} chunks failed their CRC or decompression and were skipped" in log.warnings
    assert not any("damaged after" in w for w in log.warnings)  # the chunk's frame is intact: skipped, not truncated
    full = preset_simulation("pi").log()
    t_ns = np.round(full.time * 1e9).astype(np.int64)
    kept = (t_ns < hit[0].message_start_time) | (t_ns > hit[0].message_end_time)
    assert 0 < kept.sum() < len(full) and len(log) == kept.sum()
    np.testing.assert_array_equal(np.round(log.time * 1e9).astype(np.int64), t_ns[kept])  # to the nanosecond
    for role in ("surface_speed", "surface_torque"):
        np.testing.assert_array_equal(log[role], full[role][kept])


def _json_recording(path: Path, speed_rate=100.0, torque_rate=50.0, duration=10.0, gap=None):
    from mcap.writer import Writer

    schema = json.dumps({"type": "object", "properties": {"value": {"type": "number"}}}).encode()
    with open(path, "wb") as handle:
        w = Writer(handle)
        w.start()
        sid = w.register_schema("Scalar", "jsonschema", schema)
        speed = w.register_channel("/td/speed", "json", sid)
        torque = w.register_channel("/td/torque", "json", sid)
        for cid, rate, f in ((speed, speed_rate, lambda t: 100 + 10 * np.sin(t)),
                             (torque, torque_rate, lambda t: 30 + t)):
            for k in range(int(duration * rate) + 1):
                t = k / rate
                if gap and cid == torque and gap[0] < t < gap[1]:
                    continue
                w.add_message(cid, int(t * 1e9) + 1_700_000_000_000_000_000, json.dumps({"value": f(t)}).encode(),
                              int(t * 1e9))
        w.finish()


def test_json_topics_at_two_rates_aligned(tmp_path):
    path = tmp_path / "json.mcap"
    _json_recording(path, gap=(4.0, 6.0))
    spec = parse_map_option(["surface_speed=/td/speed.value:rpm", "surface_torque=/td/torque.value:kN.m"])
    log = reader_for(path).read(path, channel_map=spec)
    assert len(log) == 1001 and np.allclose(np.diff(log.time), 0.01)
    assert np.allclose(log["surface_speed"], (100 + 10 * np.sin(log.time)) * RPM)
    torque = log["surface_torque"]
    ok = np.isfinite(torque)
    assert np.allclose(torque[ok], (30 + log.time[ok]) * 1e3)  # linear interpolation is exact here
    # the 2 s torque gap is not bridged
    assert np.isnan(torque[(log.time > 4.1) & (log.time < 5.9)]).all()
    assert any("missing after alignment" in w for w in log.warnings)


def test_ros2_joint_state_and_float64_with_header_time(tmp_path):
    from mcap_ros2.writer import Writer

    path = tmp_path / "ros.mcap"
    with open(path, "wb") as handle:
        w = Writer(handle)
        joint = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        f64 = w.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        for k in range(200):
            t = k * 0.05
            stamp = {"sec": 1000 + int(t), "nanosec": int(round((t % 1) * 1e9))}
            w.write_message("/top_drive/joint_states", joint,
                            {"header": {"stamp": stamp, "frame_id": "td"}, "name": ["td"], "position": [t],
                             "velocity": [11.0 + 0.1 * k], "effort": [30e3 + k]}, log_time=int(5e9 + t * 1e9))
            w.write_message("/top_drive/torque", f64, {"data": 40.0 + k}, log_time=int(5e9 + t * 1e9))
        w.finish()
    spec = parse_map_option(["surface_speed=/top_drive/joint_states.velocity[0]:rad/s",
                             "surface_torque=/top_drive/torque.data:kN.m"])
    log = reader_for(path).read(path, channel_map=spec)  # log time
    assert len(log) == 200 and np.allclose(log.time[:3], [0, 0.05, 0.1])
    assert np.allclose(log["surface_speed"], 11.0 + 0.1 * np.arange(200))
    assert np.allclose(log["surface_torque"], (40.0 + np.arange(200)) * 1e3)
    with pytest.raises(FormatError, match="/top_drive/torque has no header.stamp"):
        reader_for(path).read(path, channel_map={**spec, "time": ColumnSpec("header")})
    spec = parse_map_option(["surface_speed=/top_drive/joint_states.velocity[0]:rad/s",
                             "surface_torque=/top_drive/joint_states.effort[0]:N.m", "time=header"])
    log = reader_for(path).read(path, channel_map=spec)
    assert np.allclose(log.time[:3], [0, 0.05, 0.1]) and np.allclose(log["surface_torque"], 30e3 + np.arange(200))
    assert "header stamps" in log.history[0]


def test_protobuf_messages(tmp_path):
    from google.protobuf.wrappers_pb2 import DoubleValue
    from mcap_protobuf.writer import Writer

    path = tmp_path / "pb.mcap"
    with open(path, "wb") as handle:
        w = Writer(handle)
        for k in range(100):
            t = int(k * 1e7)
            w.write_message("/speed", DoubleValue(value=100.0 + k), log_time=t, publish_time=t)
            w.write_message("/torque", DoubleValue(value=20.0), log_time=t, publish_time=t)
        w.finish()
    spec = parse_map_option(["surface_speed=/speed.value:rpm", "surface_torque=/torque.value:kN.m"])
    log = reader_for(path).read(path, channel_map=spec)
    assert np.allclose(log["surface_speed"], (100.0 + np.arange(100)) * RPM)


@pytest.mark.parametrize(
    "content, args, fragment",
    [
        (b"", [], "does not start with the MCAP magic bytes"),
        (b"\x89MCAP0\r\n" + bytes(range(256)) * 4, [], "neither drillscope's layout nor a readable topic list"),
        (b"not an mcap at all", [], "does not start with the MCAP magic bytes"),
    ],
)
def test_bad_mcap_files(tmp_path, capsys, content, args, fragment):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(FormatError, match=fragment):
        reader_for(path).read(path)
    assert main(["inspect", str(path), *args]) == 2
    assert_cli_error(capsys.readouterr().err, path)


def test_generic_recording_needs_a_map(tmp_path, capsys):
    path = tmp_path / "json.mcap"
    _json_recording(path, duration=1.0)
    with pytest.raises(FormatError, match=r"no channel for surface_speed; topics: /td/speed \(Scalar\), /td/torque"):
        reader_for(path).read(path, channel_map={"surface_torque": ColumnSpec("/td/torque.value", "kN.m")})
    with pytest.raises(FormatError, match="topic /nope .* is not in the file"):
        reader_for(path).read(path, channel_map=parse_map_option(["surface_speed=/nope.value",
                                                                  "surface_torque=/td/torque.value"]))
    assert main(["inspect", str(path)]) == 2
    assert "no channel for surface_speed; topics: /td/speed (Scalar)" in capsys.readouterr().err


JOINT_STATE = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


BAD = Path(__file__).parent / "data" / "bad_mcap"
#: broken MCAP file -> ("recovered", warning fragment) or ("error", message fragment)
CORPUS = {
    "truncated": ("recovered", "is lost"),
    "crc_broken": ("recovered", "failed their CRC or decompression"),
    "empty": ("error", "does not start with the MCAP magic bytes"),
    "not_mcap": ("error", "does not start with the MCAP magic bytes"),
    "magic_then_garbage": ("error", "neither drillscope's layout nor a readable topic list"),
}


def test_mcap_corpus_is_complete():
    assert {p.stem for p in BAD.glob("*.mcap")} == set(CORPUS)


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_mcap_corpus(name, capsys):
    path = BAD / f"{name}.mcap"
    outcome, fragment = CORPUS[name]
    if outcome == "recovered":
        log = reader_for(path).read(path)
        assert 0 < len(log) < 8000 and any(fragment in w for w in log.warnings)
        assert main(["inspect", str(path)]) == 0
        assert fragment in capsys.readouterr().out
    else:
        with pytest.raises(FormatError, match=fragment):
            reader_for(path).read(path)
        assert main(["inspect", str(path)]) == 2
        assert_cli_error(capsys.readouterr().err, path)
