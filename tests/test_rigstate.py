"""Rig states: thresholds and settings, logs without the channels, and the PDC rig export
against its contractor's WITS0 activity codes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_sentence

from drillscope.detect.rigstate import (
    STATES,
    RigStateSettings,
    agreement,
    classify_rig_states,
    connections,
    load_rig_state_settings,
)
from drillscope.detect.windows import load_detector_settings
from drillscope.errors import ParameterError
from drillscope.io.log import Channel, Log
from drillscope.io.mnemonics import parse_map_option
from drillscope.pipeline.run import ReadOptions, read_log

PDC = Path(__file__).resolve().parents[1] / "sample_logs" / "pdc"  # the bundled copy (sample_logs/pdc/README.md)
PDC_MAP = ["time=1:s", "block_height=2:ft", "flow_out=3:%", "hook_load=4:klbf", "surface_speed=5:rpm",
           "pump_strokes=6:1/min", "standpipe_pressure=8:psi", "surface_torque=9:ft.lbf", "rig_activity=13:-"]


def test_rig_state_table_in_the_detector_toml(tmp_path):
    path = tmp_path / "det.toml"
    path.write_text("[severity]\nmild = 0.3\nmoderate = 0.6\nsevere = 1.0\ncritical = 1.5\n"
                    "[rig_state]\nslips_fraction = 0.3\ntrip_speed = 0.05\n")
    assert load_detector_settings(path).thresholds[0] == 0.3  # the detector reads past the table
    s = load_rig_state_settings(path)
    assert (s.slips_fraction, s.trip_speed, s.on_bottom_m) == (0.3, 0.05, RigStateSettings().on_bottom_m)
    assert load_rig_state_settings(None) == RigStateSettings()
    for body, word in (("[rig_state]\nslip_fraction = 0.3\n", "unknown key"),
                       ("[rig_state]\ntrip_speed = -1\n", "impossible"),
                       ("[rig_state]\nslips_fraction = 1.5\n", "between 0 and 1"),
                       ("rig_state = 3\n", "must be a table")):
        path.write_text(body)
        with pytest.raises(ParameterError, match=word) as err:
            load_rig_state_settings(path)
        assert_one_sentence(str(err.value), path)


def _log(**channels: np.ndarray) -> Log:
    n = next(iter(channels.values())).size
    return Log(np.arange(n, dtype=float), {k: Channel(v, "-", k, "-") for k, v in channels.items()})


def test_without_hook_load_or_depth_every_sample_is_unknown():
    rs = classify_rig_states(_log(surface_speed=np.full(50, 10.0), surface_torque=np.full(50, 1e4)))
    assert not rs.available and set(rs.names()) == {"unknown"} and rs.depths is None


def test_states_from_hook_load_block_and_flow():
    # 100 s hanging and circulating on bottom, the block falling at 1 cm/s with rotation; then
    # 50 s in slips; then 50 s lifting the string at 0.5 m/s without rotation or pumps
    n1, n2, n3 = 100, 50, 50
    block = np.concatenate([20 - 0.01 * np.arange(n1), np.full(n2, 19.0), 19 + 0.5 * np.arange(1, n3 + 1)])
    hook = np.concatenate([np.full(n1, 400e3), np.full(n2, 150e3), np.full(n3, 420e3)])
    speed = np.concatenate([np.full(n1, 10.0), np.zeros(n2 + n3)])
    pumps = np.concatenate([np.full(n1, 1.5), np.zeros(n2 + n3)])
    rs = classify_rig_states(_log(block_height=block, hook_load=hook, surface_speed=speed, pump_strokes=pumps),
                             start_depth=1000.0)
    names = rs.names()
    assert set(names[5:n1 - 5]) == {"drilling"} and set(names[n1 + 5:n1 + n2 - 5]) == {"in_slips"}
    assert set(names[n1 + n2 + 5:]) == {"tripping_out"}
    # the bit went down with the block while hanging, held in slips, came up 25 m
    assert rs.depths.hole_depth[n1 + n2 - 1] == pytest.approx(1000.99, abs=1e-9)
    assert rs.depths.bit_depth[-1] == pytest.approx(1000.99 - 0.5 * n3, abs=1e-9)
    assert rs.thresholds["slips_hook_load"] == pytest.approx(150e3 + 0.2 * (420e3 - 150e3), rel=0.02)
    assert len(connections(rs.mask(("drilling",)), rs.mask(("in_slips",)))) == 0  # one drilling run only


def test_tripping_and_on_bottom_rules_follow_the_physics():
    """A bit on bottom that neither turns nor deepens the hole only circulates; a string
    pulled on the hook with pumps off trips (rotating or not), its pause at the top too."""
    a, b, c, d, e = 200, 300, 60, 100, 60  # [s] drill, circulate on bottom, slips, pull a stand, slips
    block = np.concatenate([20 - 0.01 * np.arange(a), np.full(b, 18.0), np.linspace(18, 19, c),
                            19 + 0.25 * np.arange(40), np.full(d - 40, 29.0), np.linspace(29, 30, e)])
    hook = np.concatenate([np.full(a + b, 400e3), np.full(c, 150e3), np.full(d, 400e3), np.full(e, 150e3)])
    speed = np.concatenate([np.full(a, 10.0), np.zeros(b + c), np.full(40, 3.0), np.zeros(d - 40 + e)])
    pumps = np.concatenate([np.full(a + b, 1.5), np.zeros(c + d + e)])
    rs = classify_rig_states(_log(block_height=block, hook_load=hook, surface_speed=speed, pump_strokes=pumps),
                             start_depth=1000.0)
    names = rs.names()
    assert set(names[5:a - 5]) == {"drilling"}
    # advance_s = 120 s: within 60 s of the last deepening the bit still counts as sliding
    assert set(names[a + 61:a + b - 5]) == {"circulating"}
    pull = names[a + b + c + 3:a + b + c + d - 3]
    assert set(pull) == {"tripping_out"}  # rotating at 3 rad/s, then still at the top: a stand pulled
    assert set(names[a + b + c + d + 3:]) == {"in_slips"}
    settings = RigStateSettings(trip_fraction=0.99)  # the stand's 10 m are 0.88 of the block's stroke
    names = classify_rig_states(_log(block_height=block, hook_load=hook, surface_speed=speed, pump_strokes=pumps),
                                settings, start_depth=1000.0).names()
    assert set(names[a + b + c + 3:a + b + c + 38]) == {"tripping_out"}  # moving, pumps off: not reaming
    assert set(names[a + b + c + 45:a + b + c + d - 3]) == {"static"}


def test_what_the_log_cannot_show_is_not_classified():
    """A log's own depths put the bit 3 km off bottom: a WOB reading there is no drilling; a
    hook load that barely moves (a string barely in the hole) shows no slips, and says so."""
    n = 400
    rng = np.random.default_rng(5)
    hook = 640e3 + 70e3 * (np.arange(n) % 100 < 50) + rng.normal(0, 2e3, n)  # block weight, +11 %
    channels = {"bit_depth": np.full(n, 30.0), "hole_depth": np.full(n, 3500.0), "hook_load": hook,
                "wob": np.full(n, 20e3), "surface_speed": np.full(n, 5.0), "pump_strokes": np.full(n, 1.5)}
    rs = classify_rig_states(_log(**channels))
    assert set(rs.names()) == {"rotating_off_bottom"}  # rotating and circulating, far off bottom
    assert not rs.hook_load and "cannot be told from the string on the hook" in rs.notes[0]
    assert "min_string_share = 0.2" in rs.notes[0]
    # the same hook load without depth channels: nothing can be tracked, every sample unknown
    del channels["bit_depth"], channels["hole_depth"]
    channels["block_height"] = np.linspace(20, 10, n)
    rs = classify_rig_states(_log(**channels))
    assert not rs.available and set(rs.names()) == {"unknown"} and "every sample is unknown" in rs.notes[0]


def test_volve_chunk_end_of_well_is_not_drilling():
    """The Volve WITSML chunk (not shipped: ../shared beside the project): end-of-well work
    with the bit above 4 m in a 3 510 m hole, hook load 641 to 712 kN (5th to 95th
    percentile), a WOB channel reading -58 to 68 kN (5th to 95th): measured on the code before, 1 635 of
    its 3 605 samples were `drilling` and 950 `in_slips`; now none of either, and a note."""
    path = Path(__file__).resolve().parents[2] / "shared" / "data" / "volve" / "F-4_GenTime_00022.xml"
    if not path.is_file():
        pytest.skip("the Volve chunk is not beside the project")
    log = read_log(path, ReadOptions(parse_map_option([]), "lenient"))
    rs = classify_rig_states(log)
    names = rs.names()
    assert len(names) == 3605 and not np.isin(names, ["drilling", "sliding", "in_slips"]).any()
    assert not rs.hook_load and len(rs.notes) == 1
    # the contractor's codes there are 14 and 114 (in slips, circulating, and rotating for
    # 114): what the surface shows is rotation and circulation off bottom
    code = log["rig_activity"]
    rotating = np.isin(code, [114, 117, 113])
    assert np.mean(np.isin(names[rotating], ["rotating_off_bottom", "reaming"])) > 0.9


@pytest.fixture(scope="module")
def pdc(tmp_path_factory):  # type: ignore[no-untyped-def]
    """The PDC export with its WITS0 codes appended as a 13th column, read as in the README."""
    data, codes = PDC / "SampleData1.csv", PDC / "RigStatesForSampleData1.txt"
    if not (data.is_file() and codes.is_file()):
        pytest.skip("the PDC sample is not beside the project")
    labels = codes.read_text().split()
    rows = data.read_text().splitlines()
    assert len(labels) == len(rows)  # one code per row
    path = tmp_path_factory.mktemp("pdc") / "pdc_with_codes.csv"
    path.write_text("\n".join(f"{r},{c}" for r, c in zip(rows, labels)) + "\n")
    log = read_log(path, ReadOptions(parse_map_option(PDC_MAP), "lenient"))
    return log, classify_rig_states(log, start_depth=914.4)


def test_pdc_states_against_the_contractors_codes(pdc):
    """A regression check at the figure the code measures today (82.4 %), not the
    requirement: that is :func:`test_pdc_states_meet_the_required_agreement`, beside it."""
    log, rs = pdc
    a = agreement(rs, log["rig_activity"])
    assert a["labelled"] == 42_653  # the 42 655 coded rows less the two repeated time stamps dropped
    # measured 82.4 %: drilling 93.5 %, connections 99.7 %, reaming 84.2 %, circulating
    # 87.6 %, tripping in 7.0 %, tripping out 26.9 %. The contractor's "tripping in" is mostly
    # drilling by every surface channel (3 663 of its 4 617 samples; two slides: the bit deeper
    # than it has ever been, weight on bit, the standpipe pressure per squared pump rate 1.52
    # and 1.25 times the off-bottom circulation's, as in the slides it codes drilling) and its
    # "tripping out" mostly the string still at the top of a stand with pumps on. The issue
    # asks for 90 %: not met (docs/model.md, section 15, has the confusion matrix). The
    # bounds: 0.5 % (about 200 samples) each side of the measured share, and each code's
    # share 1 % below its measured one, so that a rule change that moves a few hundred
    # samples shows here
    assert a["agreement"] == pytest.approx(0.824, abs=0.005)
    per = {int(c): v["agreement"] for c, v in a["per_code"].items()}
    assert per[2] > 0.925 and per[3] > 0.987 and per[4] > 0.832 and per[7] > 0.866 and per[9] > 0.259
    assert a["connections"] == a["connections_activity"] == 15


@pytest.mark.xfail(strict=True, reason="the rig states agree with the contractor's codes on 82.4 % of the samples; "
                   "the requirement is 90 % (docs/model.md, section 15): not met yet")
def test_pdc_states_meet_the_required_agreement(pdc):
    """The requirement: the rig states agree with the contractor's codes on at least 90 % of
    the labelled samples. Expected to fail until the classification meets it (strict: it
    says so when it does, and the regression check above is then raised to the new figure)."""
    log, rs = pdc
    assert agreement(rs, log["rig_activity"])["agreement"] >= 0.90


def test_pdc_bit_depth_tracks_the_block(pdc):
    """Against a driller's depth tracking written here independently: the bit follows the block
    while the string hangs, which it starts to once the hook load rises above 44 klbf and
    stops once it falls below 39 klbf (hand-picked around the 31 klbf empty hook, the 38-43
    klbf of a stand picked up in the elevator and the 45 klbf lightest string weight), and
    holds in the slips."""
    log, rs = pdc
    block, hook = log["block_height"], log["hook_load"] / 4448.2216152605
    ref = np.empty(len(log))
    bit, last, hanging = 914.4, np.nan, False
    for i in range(len(log)):
        if hook[i] >= 44:
            hanging = True
        elif hook[i] < 39:
            hanging = False
        if np.isfinite(block[i]):
            if hanging and np.isfinite(last):
                bit += last - block[i]
            last = block[i]
        ref[i] = bit
    # drillscope's band is 38.9 to 44.3 klbf (relative to the log's hook load); twice, at
    # 660 s and 8 100 s, the hook load stops between 44.0 and 44.3 klbf while the block moves:
    # measured 1.29 m apart at the end, the depths agree to that everywhere
    assert np.max(np.abs(rs.depths.bit_depth - ref)) < 1.35
    assert rs.thresholds["hanging_on"] / 4448.2216152605 == pytest.approx(44.3, abs=0.05)
    assert rs.depths.hole_depth[-1] == pytest.approx(1112.75, abs=0.1)  # measured: 3 651 ft
    assert "unknown" in set(rs.names()) and STATES.index("unknown") == len(STATES) - 1
