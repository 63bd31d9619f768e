"""Vendor activity codes against drillscope's rig states (issue 26, item 2): the Baker
Hughes ``RigActivityCode`` (base activity + 10 circulating + 100 rotating, as the Volve
WITSML's curve description gives it) and WITS0, each through its table; the code list
chosen by the vendor table that named the channels; WITS0 figures as before."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from drillscope.detect.rigstate import (
    ACTIVITY_CLASSES,
    ACTIVITY_TABLES,
    STATE_WITS,
    STATES,
    WITS_CODES,
    RigStates,
    RigStateSettings,
    activity_scheme,
    agreement,
    classify_rig_states,
    connections,
)
from drillscope.io.log import Channel, Log
from drillscope.io.mnemonics import vendor_tables

VOLVE = Path(__file__).resolve().parents[2] / "shared" / "data" / "volve" / "F-4_GenTime_00022.xml"


def _states(names: list[str], scheme: str = "wits0") -> RigStates:
    codes = np.array([STATES.index(n) for n in names], dtype=np.uint8)
    return RigStates(codes, None, None, {}, RigStateSettings(), True, 2, activity_scheme=scheme)


def _reference_agreement(states: RigStates, activity: np.ndarray) -> dict[str, Any]:
    """drillscope.detect.rigstate.agreement as it was before issue 26 (WITS0 codes only)."""
    mapped = np.array([STATE_WITS.get(name, -1) for name in STATES])[states.codes]
    with np.errstate(invalid="ignore"):
        code = np.where(np.isfinite(activity), activity, -1).astype(np.int64)
    labelled = np.isin(code, list(WITS_CODES))
    per_code = {}
    for c, meaning in WITS_CODES.items():
        m = code == c
        if m.any():
            per_code[str(c)] = {"meaning": meaning, "samples": int(m.sum()),
                                "agreement": float(np.mean(mapped[m] == c))}
    n = int(labelled.sum())
    return {"labelled": n, "agreement": float(np.mean(mapped[labelled] == code[labelled])) if n else None,
            "per_code": per_code, "connections": len(states.connections()),
            "connections_activity": len(connections(code == 2, code == 3, states.min_drilling_samples))}


@pytest.mark.parametrize(("code", "cls"), [
    (1, "drilling"), (11, "drilling"), (101, "drilling"), (111, "drilling"),  # sliding or rotary, pumps on or off
    (2, "reaming"), (112, "reaming"),
    (3, "static"), (13, "circulating"), (103, "reaming"), (113, "reaming"),  # off bottom
    (4, "in_slips"), (14, "in_slips"), (114, "in_slips"), (5, "in_slips"), (8, "in_slips"),
    (6, "tripping_in"), (16, "tripping_in"), (7, "tripping_out"), (107, "tripping_out"), (117, "reaming"),
    (0, None), (10, None), (9, None), (119, None),  # no monitor, shut in: nothing to compare
])
def test_baker_hughes_code_classes(code, cls):
    meaning, got = ACTIVITY_TABLES["baker_hughes"][code]
    assert got == cls and meaning
    assert ("circulating" in meaning) == (code // 10 % 10 == 1) and ("rotating" in meaning) == (code >= 100)
    assert cls is None or cls in ACTIVITY_CLASSES


def test_every_class_has_states_and_every_table_maps_to_classes():
    assert all(set(states) <= set(STATES) for states in ACTIVITY_CLASSES.values())
    for table in ACTIVITY_TABLES.values():
        assert {cls for _, cls in table.values()} - {None} <= set(ACTIVITY_CLASSES)


def test_baker_hughes_codes_agree_where_the_states_do():
    names = ["drilling"] * 50 + ["in_slips"] * 20 + ["drilling"] * 50 + ["circulating"] * 10 + ["tripping_out"] * 10
    bh = [101] * 50 + [114] * 20 + [111] * 50 + [13] * 10 + [7] * 10
    a = agreement(_states(names, "baker_hughes"), np.array(bh, float))
    assert a["codes"] == "Baker Hughes RigActivityCode"
    assert a["labelled"] == 140 and a["agreement"] == 1.0
    assert a["per_code"]["114"] == {"meaning": "in slips, circulating, rotating", "class": "in_slips", "samples": 20,
                                    "agreement": 1.0}
    assert a["connections"] == a["connections_activity"] == 1
    # half the slips called drilling: the in-slips code agrees on half
    names[50:60] = ["drilling"] * 10
    a = agreement(_states(names, "baker_hughes"), np.array(bh, float))
    assert a["per_code"]["114"]["agreement"] == 0.5 and a["agreement"] == pytest.approx(130 / 140)
    # no monitor (0) and missing samples are left out
    codes = np.array(bh, float)
    codes[:10], codes[10:20] = 0, np.nan
    assert agreement(_states(names, "baker_hughes"), codes)["labelled"] == 120


def test_wits0_figures_as_before():
    rng = np.random.default_rng(4)
    names = list(rng.choice(STATES, 2000))
    codes = rng.choice([0, 2, 3, 4, 7, 8, 9, 12, np.nan], 2000)
    new = agreement(_states(names), codes)
    old = _reference_agreement(_states(names), codes)
    assert new["codes"] == "WITS0 activity code"
    for key in ("labelled", "agreement", "connections", "connections_activity"):
        assert new[key] == old[key]
    assert {c: {k: v for k, v in e.items() if k != "class"} for c, e in new["per_code"].items()} == old["per_code"]


def _log(metadata: dict[str, str], codes: np.ndarray) -> Log:
    n = codes.size
    t = np.arange(n, dtype=float)
    channels = {"hook_load": Channel(np.where(np.arange(n) % 100 < 10, 2e5, 1e6), "N", "HKLD", "N"),
                "rig_activity": Channel(codes, "-", "ACT", "-")}
    return Log(t, channels, metadata=metadata)


def test_code_list_chosen_by_the_vendor_table_else_by_the_codes():
    tables = {t.name: t.activity_codes for t in vendor_tables()}
    assert tables["Baker Hughes (Volve WITSML)"] == "baker_hughes" and tables["Pason EDR"] == "wits0"
    assert activity_scheme(_log({"mnemonic_table": "Baker Hughes (Volve WITSML)"}, np.full(500, 4.0))) == "baker_hughes"
    assert activity_scheme(_log({"mnemonic_table": "Pason EDR"}, np.full(500, 114.0))) == "wits0"
    assert activity_scheme(_log({}, np.full(500, 114.0))) == "baker_hughes"  # a rotating part: not WITS0
    assert activity_scheme(_log({}, np.full(500, 2.0))) == "wits0"
    rig = classify_rig_states(_log({"mnemonic_table": "Baker Hughes (Volve WITSML)"}, np.full(500, 4.0)))
    assert rig.activity_scheme == "baker_hughes"


@pytest.mark.skipif(not VOLVE.is_file(), reason="the Volve WITSML sample is not beside the project")
def test_volve_activity_codes_compared():
    """Before issue 26 the Volve log's codes (14, 114, ...) were compared on 0 samples."""
    from drillscope.io.formats import reader_for

    log = reader_for(VOLVE).read(VOLVE)
    rig = classify_rig_states(log)
    a = agreement(rig, log["rig_activity"])
    assert rig.activity_scheme == "baker_hughes" and a["codes"] == "Baker Hughes RigActivityCode"
    assert a["labelled"] >= 3600 and {"14", "114"} <= set(a["per_code"])
    assert _reference_agreement(rig, log["rig_activity"])["labelled"] == 0
