"""The string from its geometry: reading, units, errors and the reduction to the chain."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from drillscope import load_string
from drillscope.cli import main
from drillscope.errors import ParameterError
from drillscope.string.geometry import (
    Geometry,
    Section,
    chain_periods,
    continuum_periods,
    load_geometry,
    load_string_or_geometry,
    reduce,
)
from drillscope.string.params import PAPER_STRING, DrillString

WELL = """
[rig]
top_drive_inertia = 2900.0
[mud]
density = 1200.0
[bit]
diameter = 0.2159
[[section]]
name = "BHA"
length = 230.0
od = 0.1715
id = 0.0714
[[section]]
name = "drill pipe"
od = 0.127
id = 0.1086
"""


@pytest.fixture()
def well(tmp_path: Path) -> Path:
    path = tmp_path / "well.toml"
    path.write_text(WELL)
    return path


def _uniform(length_ratio: float) -> tuple[Geometry, float]:
    """A uniform 5-inch pipe (no mud) with a rigid tip of ``length_ratio`` times its inertia
    per metre of pipe, and its wave speed [m/s]."""
    pipe = Section("pipe", None, 0.127, 0.1086)
    geo = Geometry(sections=(pipe,), top_drive_inertia=2900.0, mud_density=0.0, bit_diameter=0.2159,
                   bit_inertia=length_ratio)
    return geo, math.sqrt(pipe.shear_modulus / pipe.density)


@pytest.mark.parametrize("length", [500.0, 1000.0, 2000.0, 4000.0, 6000.0])
@pytest.mark.parametrize("tip_ratio", [0.2, 1.0, 5.0])
def test_first_period_matches_the_closed_form(length: float, tip_ratio: float) -> None:
    """Uniform pipe, top clamped, rigid tip J_B: β tan β = J_pipe / J_B, β = ωL/c."""
    geo, c = _uniform(0.0)
    pipe = geo.sections[0]
    j_pipe = pipe.inertia_per_length(0.0) * length
    geo = Geometry(sections=geo.sections, top_drive_inertia=2900.0, mud_density=0.0, bit_diameter=0.2159,
                   bit_inertia=tip_ratio * j_pipe)
    beta = brentq(lambda b: b * math.tan(b) - 1.0 / tip_ratio, 1e-9, math.pi / 2 - 1e-12)
    closed = 2 * math.pi * length / (beta * c)
    r = reduce(geo, length)
    # the bound; the chain is fitted to the transfer-matrix continuum, which agrees
    # with the closed form to rounding (1e-9 here), so any miss is the reduction's
    assert chain_periods(r.string)[0] == pytest.approx(closed, rel=0.02)
    assert r.continuum_periods[0] == pytest.approx(closed, rel=1e-9)
    assert r.quarter_wave == pytest.approx(4 * length / c, rel=1e-12)


def test_free_pipe_modes_are_the_quarter_wave_series() -> None:
    """Without a tip the continuum's periods are 4L/c and 4L/(3c)."""
    geo, c = _uniform(0.0)
    lengths, rigidity, inertia = geo.pieces(3000.0)
    periods = continuum_periods(lengths, rigidity, inertia, 0.0)
    assert periods == pytest.approx([4 * 3000 / c, 4 * 3000 / (3 * c)], rel=1e-9)


def _many_segments(geo: Geometry, depth: float, n: int = 400) -> np.ndarray:
    """Natural periods [s] of an ``n``-element lumped-mass model (the distributed reference)."""
    lengths, rigidity, inertia = geo.pieces(depth)
    parts = [max(4, round(n * length / depth)) for length in lengths]  # nodes on every section joint
    k = np.concatenate([np.full(p, g * p / length) for p, g, length in zip(parts, rigidity, lengths)])
    j = np.concatenate([np.full(p, mu * length / p) for p, mu, length in zip(parts, inertia, lengths)])
    n = len(k)
    mass = np.zeros(n + 1)
    mass[:-1] += j / 2
    mass[1:] += j / 2
    mass[-1] += geo.bit_inertia
    K = np.zeros((n + 1, n + 1))
    for e in range(n):
        K[e:e + 2, e:e + 2] += k[e] * np.array([[1.0, -1.0], [-1.0, 1.0]])
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(np.diag(mass[1:]), K[1:, 1:])).real)
    return 2 * np.pi / np.sqrt(w2[:2])


def test_two_sections_agree_with_a_many_segment_model(well: Path) -> None:
    geo = load_geometry(well)
    for depth in (1000.0, 3000.0):
        reference = _many_segments(geo, depth)
        r = reduce(geo, depth)
        # about 400 lumped-mass elements, nodes on the joint, converge as 1/n²: within 1e-4
        assert r.continuum_periods == pytest.approx(reference, rel=1e-4)
        assert r.periods[0] == pytest.approx(reference[0], rel=1e-4)


def test_reduction_keeps_static_stiffness_and_inertia_order(well: Path) -> None:
    geo = load_geometry(well)
    r = reduce(geo, 2000.0)
    s = r.string
    flex = sum(sec.length / sec.rigidity for sec in geo.sections[:-1]) + 1770.0 / geo.sections[-1].rigidity
    # springs in series carry the string's static twist exactly
    assert 1 / (1 / s.kp + 1 / s.kc + 1 / s.kb) == pytest.approx(1 / flex, rel=1e-12)
    assert s.Jr > geo.top_drive_inertia and min(s.Jp, s.Jc, s.Jb) > 0
    assert 0.8 < r.inertia_scale < 1.3
    assert s.R == pytest.approx(0.1715 / 2) and s.Rh == pytest.approx(0.2159 / 2)
    # the first period grows with depth (3 s near 1,200 m to 7 s near 3,600 m for 5-inch pipe)
    periods = [reduce(geo, d).periods[0] for d in (1200.0, 2400.0, 3600.0)]
    assert periods[0] < periods[1] < periods[2]
    assert 2.0 < periods[0] < 4.0 and 5.5 < periods[2] < 8.0


def test_bit_share_brings_the_second_period_near(well: Path) -> None:
    """The bit element's share of the compliance is chosen for the second period: for the
    5-inch string over 230 m of collars the chain's second period is 3.2 to 8.1 % long from
    1,000 to 6,000 m (measured; bound 9 %), where the equal split left it 9.5 to 41 % long
    (41 % at 1,200 m), and the share grows with depth as the pipe outweighs the collars."""
    geo = load_geometry(well)
    shares = []
    for depth in (1000.0, 1200.0, 2000.0, 3600.0, 6000.0):
        r = reduce(geo, depth)
        assert r.periods[0] == pytest.approx(r.continuum_periods[0], rel=1e-9)
        assert 1.0 < r.periods[1] / r.continuum_periods[1] < 1.09
        shares.append(r.bit_share)
    assert shares == sorted(shares) and 0.05 < shares[0] < shares[-1] < 1 / 3


def test_imperial_units_through_the_unit_layer(tmp_path: Path) -> None:
    text = (WELL.replace("density = 1200.0", 'density = "10.0 ppg"').replace("od = 0.127", 'od = "5 in"')
            .replace("length = 230.0", 'length = "754.6 ft"'))
    path = tmp_path / "imperial.toml"
    path.write_text(text)
    geo = load_geometry(path)
    assert geo.mud_density == pytest.approx(1198.26, rel=1e-4)  # 10 lbm/US gal
    assert geo.sections[1].od == pytest.approx(0.127, rel=1e-12)
    assert geo.sections[0].length == pytest.approx(230.0, rel=1e-4)


@pytest.mark.parametrize("change, words", [
    (("top_drive_inertia = 2900.0", "top_drive_inertia = -1.0"), "top_drive_inertia = -1 is impossible"),
    (("density = 1200.0", 'density = "10 furlongs"'), "not a unit of the mud density"),
    (("od = 0.1715", 'od = "big"'), "not a number with a unit"),
    (("id = 0.0714", "id = 0.2"), "is not smaller than"),
    (("length = 230.0\n", ""), "only the top (last) section may omit its length"),
    (("diameter = 0.2159", "diameter = 0.15"), "hole must be wider"),
    (("[mud]\ndensity = 1200.0\n", ""), "has no [mud] table"),
    (("od = 0.127", "od = 0.127\nwall = 3"), "unknown key 'wall'"),
    (("[rig]", "[string]\nkp = 3.0\n[rig]"), "one or the other"),
    (("[rig]", "[casing]\n[rig]"), "unknown table or key 'casing'"),
])
def test_bad_geometry_is_one_sentence(tmp_path: Path, change: tuple[str, str], words: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(WELL.replace(*change, 1))
    with pytest.raises(ParameterError) as err:
        load_geometry(path)
    message = str(err.value)
    assert words in message and str(path) in message and message.count("\n") == 0


def test_depth_above_the_bha_is_an_error(well: Path) -> None:
    with pytest.raises(ParameterError, match="not below the 230 m"):
        reduce(load_geometry(well), 200.0)


def test_string_file_holds_one_form_or_the_other(well: Path, tmp_path: Path) -> None:
    assert isinstance(load_string_or_geometry(well), Geometry)
    lumped = tmp_path / "lumped.toml"
    lumped.write_text("[string]\nkp = 650.0\n")
    got = load_string_or_geometry(lumped)
    assert isinstance(got, DrillString) and got.kp == 650.0
    assert load_string(lumped).kp == 650.0 and load_string(None) is PAPER_STRING
    with pytest.raises(ParameterError, match="gives a string only at a bit depth"):
        load_string(well)


def test_string_command_prints_each_depth(well: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["string", str(well), "--depth", "1000,2000,3000", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = doc["depths"]
    assert [r["depth_m"] for r in rows] == [1000.0, 2000.0, 3000.0]
    assert all(len(r["natural_periods_s"]) == 2 and r["quarter_wave_s"] > 0 for r in rows)
    assert rows[0]["natural_periods_s"][0] < rows[2]["natural_periods_s"][0]
    assert main(["string", str(well), "--depth", "1000"]) == 0
    assert "4L/c" in capsys.readouterr().out
    assert main(["string", str(well), "--depth", "10"]) == 2
    assert "not below the 230 m" in capsys.readouterr().err
