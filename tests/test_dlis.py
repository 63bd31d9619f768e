"""The DLIS plugin on files made in the tests with dliswriter: a time frame, units, the
frame picked by name among several, depth frames, broken files."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_sentence
from corpus import check_broken

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io.formats import plugins, reader_for
from drillscope.io.mnemonics import parse_map_option

N = 400
RPM = 2 * math.pi / 60


def make_dlis(path: Path, frames: dict[str, tuple[str | None, dict[str, tuple[str, np.ndarray]]]]) -> Path:
    """A DLIS file of ``frames``: name -> (index type, channels name -> (unit, values)), the
    first channel the index."""
    from dliswriter import DLISFile

    df = DLISFile()
    lf = df.add_logical_file()
    lf.add_origin("ORIGIN", well_name="Test Well", company="Operator", producer_name="Baker Hughes")
    quiet = logging.getLogger("dliswriter")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # it warns for each unit outside RP66's list (rpm, kN.m)
    try:
        for frame, (index_type, channels) in frames.items():
            objects = [lf.add_channel(name, data=np.asarray(values, np.float64), units=unit)
                       for name, (unit, values) in channels.items()]
            lf.add_frame(frame, channels=tuple(objects), index_type=index_type)
        df.write(str(path), output_chunk_size=1 << 20)  # the default allocates a 4 GiB buffer
    finally:
        quiet.setLevel(level)
    return path


@pytest.fixture(scope="module")
def series() -> dict[str, tuple[str, np.ndarray]]:
    rng = np.random.default_rng(4)
    t = np.arange(N) * 10.0  # ms
    return {"TIME": ("ms", t), "TD_RPM": ("rpm", 120 + 5 * np.sin(t / 700) + rng.standard_normal(N)),
            "TQ": ("kN.m", 15 + rng.standard_normal(N)), "HKLD": ("kN", 900 + rng.standard_normal(N))}


@pytest.fixture(scope="module")
def files(tmp_path_factory, series) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("dlis")
    depth = {"DEPT": ("m", np.linspace(1000, 1100, 50)), "WOB": ("kN", np.linspace(50, 60, 50)),
             "TD_RPM": ("rpm", np.full(50, 100.0))}
    second = {"ETIM": ("s", np.arange(20) * 1.0), "TD_RPM": ("rpm", np.full(20, 60.0)), "TQ": ("N.m", np.full(20, 1e3))}
    out = {"one": make_dlis(folder / "one.dlis", {"60B": (None, series)}),
           "mixed": make_dlis(folder / "mixed.dlis", {"DEPTH": ("BOREHOLE-DEPTH", depth), "60B": (None, series)}),
           "two_time": make_dlis(folder / "two.dlis", {"60B": (None, series), "1S": (None, second)}),
           "depth": make_dlis(folder / "depth.dlis", {"DEPTH": ("BOREHOLE-DEPTH", depth)})}
    raw = out["one"].read_bytes()
    for name, data in {"truncated": raw[: len(raw) // 2], "garbage": bytes(range(256)) * 4, "empty": b""}.items():
        (folder / f"{name}.dlis").write_bytes(data)
        out[name] = folder / f"{name}.dlis"
    return out


def check_time_log(log, series) -> None:
    # ms -> s is one product with 1e-3 (not a division): within one rounding
    np.testing.assert_allclose(log.time, series["TIME"][1] / 1e3, rtol=1e-15, atol=0)
    # rtol 1e-12: one product of float64 with an exact unit factor
    np.testing.assert_allclose(log["surface_speed"], series["TD_RPM"][1] * RPM, rtol=1e-12)
    np.testing.assert_allclose(log["surface_torque"], series["TQ"][1] * 1e3, rtol=1e-12)
    np.testing.assert_allclose(log["hook_load"], series["HKLD"][1] * 1e3, rtol=1e-12)
    assert log.channels["surface_torque"].source_unit == "kN.m"


def test_one_time_frame(files, series):
    assert ("dlis" in plugins() and plugins()["dlis"].sniff(files["one"])
            and not plugins()["dlis"].sniff(files["garbage"]))
    log = reader_for(files["one"]).read(files["one"])
    check_time_log(log, series)
    assert log.metadata["well"] == "Test Well" and log.metadata["service_company"] == "Baker Hughes"
    assert log.metadata["frame"] == "60B"


def test_the_one_time_frame_among_several(files, series):
    log = reader_for(files["mixed"]).read(files["mixed"])
    check_time_log(log, series)


def test_frame_picked_by_name(files, series):
    path = files["two_time"]
    with pytest.raises(FormatError) as info:
        reader_for(path).read(path)
    assert "holds 2 frames (60B (index TIME" in str(info.value) and "pick one with --map time=FRAME" in str(info.value)
    assert_one_sentence(str(info.value), path)
    check_time_log(reader_for(path).read(path, channel_map=parse_map_option(["time=60B"])), series)
    log = reader_for(path).read(path, channel_map=parse_map_option(["time=ETIM"]))  # by the index channel
    assert log.metadata["frame"] == "1S" and len(log) == 20 and log["surface_torque"][0] == 1e3
    with pytest.raises(FormatError, match="names no frame or index channel; the frames are 60B"):
        reader_for(path).read(path, channel_map=parse_map_option(["time=NOPE"]))


def test_depth_frame(files, capsys):
    path = files["depth"]
    log = reader_for(path).read(path)
    assert log.metadata["index"] == "depth"
    np.testing.assert_allclose(log.time, np.linspace(1000, 1100, 50), rtol=1e-12)
    assert main(["inspect", str(path)]) == 0
    assert "indexed by depth" in capsys.readouterr().out


#: broken DLIS file -> a fragment of its one-sentence error (strict and lenient alike:
#: nothing in them can be repaired)
EXPECTED = {"truncated": "dlisio cannot read it", "garbage": "does not start with a DLIS storage unit label",
            "empty": "does not start with a DLIS storage unit label"}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_broken_dlis_one_sentence(files, name, capsys):
    check_broken(files[name], EXPECTED[name], capsys)
