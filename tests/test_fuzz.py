"""Fuzz: random and mutated files never raise anything but drillscope's own errors."""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drillscope.errors import DrillscopeError
from drillscope.io.formats import reader_for
from drillscope.sim.scenario import load_scenario
from drillscope.string.params import load_string

GOOD_CSV = (b"TIME,RPM,TQ (kN.m),HKLD (klbf)\n"
            + b"".join(f"{i * 0.5},{100 + i % 7},{30 + i % 5}.5,{200 + i}\n".encode() for i in range(40)))
GOOD_TOML = b'[scenario]\nduration = 1.0\n[controller]\nkind = "pi"\nsetpoint = 11.6\n[string]\nwob = 2e5\n'

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def _mutate(data: bytes, edits: list[tuple[int, int, bytes]]) -> bytes:
    out = bytearray(data)
    for pos, cut, insert in edits:
        pos = pos % (len(out) + 1)
        out[pos:pos + cut] = insert
    return bytes(out)


edit_lists = st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 8), st.binary(max_size=6)), max_size=8)
text_edits = st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 8),
                                st.sampled_from([b",", b";", b"\n", b"", b"-999.25", b"x", b"(", b"[rpm]", b"\t",
                                                 b"2024-05-01T00:00:00Z", b"nan", b"1e400", b'"', b" "])), max_size=8)


def _read(data: bytes, name: str, policy: str = "strict") -> None:
    """Read ``data`` as file ``name``: a drillscope error, or a log that starts at t = 0."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(data)
        try:
            log = reader_for(path).read(path, policy=policy)
        except DrillscopeError:
            return
        assert len(log) >= 1 and log.time[0] == 0.0


def _read_csv(data: bytes, policy: str) -> None:
    _read(data, "f.csv", policy)


@SETTINGS
@given(st.binary(max_size=400), st.sampled_from(["strict", "lenient"]))
def test_random_bytes_csv(data, policy):
    _read_csv(data, policy)


@SETTINGS
@given(edit_lists, st.sampled_from(["strict", "lenient"]))
def test_mutated_csv_bytes(edits, policy):
    _read_csv(_mutate(GOOD_CSV, edits), policy)


@SETTINGS
@given(text_edits, st.sampled_from(["strict", "lenient"]))
def test_mutated_csv_tokens(edits, policy):
    _read_csv(_mutate(GOOD_CSV, edits), policy)


@SETTINGS
@given(edit_lists)
def test_mutated_toml(edits):
    data = _mutate(GOOD_TOML, edits)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_bytes(data)
        for load in (load_scenario, load_string):
            try:
                load(path)
            except DrillscopeError:
                pass


def _small_mcap() -> bytes:
    import numpy as np

    from drillscope.io.formats import writer_for
    from drillscope.io.log import Channel, Log

    t = np.arange(200) * 0.01
    log = Log(time=t, channels={"surface_speed": Channel(np.sin(t) + 11, "rad/s", "s", "rad/s"),
                                "surface_torque": Channel(np.cos(t) * 1e4, "N·m", "t", "N·m"),
                                "truth_bit_speed": Channel(np.sin(2 * t), "rad/s", "b", "rad/s")})
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.mcap"
        writer_for(path).write(log, path)
        return path.read_bytes()


GOOD_MCAP = _small_mcap()


@SETTINGS
@given(edit_lists)
def test_mutated_mcap(edits):
    _read(_mutate(GOOD_MCAP, edits), "f.mcap")


@SETTINGS
@given(st.integers(0, len(GOOD_MCAP)))
def test_truncated_mcap(cut):
    _read(GOOD_MCAP[:cut], "f.mcap")
