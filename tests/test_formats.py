"""Format plugins: entry-point discovery, broken plugins, atomic writes."""

from __future__ import annotations

import os
from importlib.metadata import EntryPoint

import numpy as np
import pytest

from drillscope.errors import FormatError
from drillscope.io.formats import ENTRY_POINT_GROUP, load_plugins, plugins, reader_for, writer_for
from drillscope.io.log import Channel, Log
from drillscope.tomlio import atomic_write_bytes


def test_csv_plugin_registered_by_entry_point():
    found = plugins()
    assert "csv" in found and ".csv" in found["csv"].suffixes


def test_plugins_command_lists_versions(capsys):
    from drillscope.cli import main

    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("csv") and "0.1.0" in out
    csv_line = next(line for line in out.splitlines() if line.startswith("csv"))
    assert "read, chunks, write" in csv_line  # what the plugin declares (drillscope.io.formats.capabilities)
    dlis_line = next(line for line in out.splitlines() if line.startswith("dlis"))
    assert "write" not in dlis_line


def test_a_plugin_that_does_not_take_the_keywords_is_refused_when_it_loads():
    import warnings

    from drillscope.io.formats import load_plugins

    class Old:
        name, version, suffixes = "old", "1", (".old",)

        def sniff(self, path):
            return False

        def read(self, path):  # no channel_map, no policy: the core passes both
            raise AssertionError

    class Chunky(Old):
        name = "chunky"

        def read(self, path, *, channel_map=None, policy="strict"):
            raise AssertionError

        chunks = "not a method"

    class Good(Chunky):
        name = "good"

        def chunks(self, path, *, channel_map=None, policy="strict"):
            return None

    class EntryPoint:
        def __init__(self, obj):
            self.obj, self.name, self.value = obj, obj.name, f"tests:{obj.__name__}"

        def load(self):
            return self.obj

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        found = load_plugins([EntryPoint(Old), EntryPoint(Chunky), EntryPoint(Good)])
    assert list(found) == ["good"]
    messages = [str(w.message) for w in caught]
    assert any("'old'" in m and "channel_map and policy" in m for m in messages)
    assert any("'chunky'" in m and "its chunks is not a method" in m for m in messages)


def test_third_party_plugin_through_hand_built_entry_point():
    ep = EntryPoint(name="csv", value="drillscope_csv:CsvFormat", group=ENTRY_POINT_GROUP)
    assert set(load_plugins([ep])) == {"csv"}


def test_broken_plugin_warns_and_the_rest_work():
    eps = [
        EntryPoint(name="broken", value="no_such_module_xyz:Reader", group=ENTRY_POINT_GROUP),
        EntryPoint(name="notaplugin", value="os:path", group=ENTRY_POINT_GROUP),
        EntryPoint(name="csv", value="drillscope_csv:CsvFormat", group=ENTRY_POINT_GROUP),
    ]
    with pytest.warns(UserWarning, match="failed to load") as record:
        found = load_plugins(eps)
    assert set(found) == {"csv"} and len(record) == 2


def test_unknown_format_names_installed(tmp_path):
    with pytest.raises(FormatError, match=r"installed: csv \(\.csv\)"):
        writer_for(tmp_path / "x.csv", "parquet")
    garbage = tmp_path / "x.bin"
    garbage.write_bytes(b"\x00\x01")
    with pytest.raises(FormatError, match="no installed reader recognises"):
        reader_for(garbage)


def test_csv_round_trip_exact_layout(tmp_path):
    t = np.arange(5) * 0.1
    log = Log(time=t, channels={
        "surface_speed": Channel(np.array([1.0, 2, 3, 4, 5]), "rad/s", "x", "rad/s"),
        "surface_torque": Channel(np.array([1e4, 2e4, 3e4, 4e4, 5.5e4]), "N·m", "y", "N·m"),
    })
    path = tmp_path / "a.csv"
    writer_for(path).write(log, path)
    assert path.read_text().splitlines()[0] == "time [s],surface_speed [rad/s],surface_torque [N·m]"
    back = reader_for(path).read(path)
    assert np.array_equal(back.time, t) and np.array_equal(back["surface_speed"], log["surface_speed"])
    assert back.channels["surface_torque"].conversion == "none"


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "out.csv"
    path.write_bytes(b"old contents")

    def boom(fd: int) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        atomic_write_bytes(path, b"new contents that never land")
    assert path.read_bytes() == b"old contents"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]
