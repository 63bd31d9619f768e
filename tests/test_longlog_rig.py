"""Rig states, depth from the block, stands and depth intervals on the chunked path
(drillscope.pipeline.longlog.rig) equal the whole-log analysis's, on the bundled PDC export."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import assert_same_document

from drillscope.cli import main
from drillscope.report.results import read_summary

PDC = Path(__file__).resolve().parents[1] / "sample_logs" / "pdc"
# the README's map, and the contractor's WITS0 codes appended as a 13th column
MAP = ["time=1:s", "block_height=2:ft", "flow_out=3:%", "hook_load=4:klbf", "surface_speed=5:rpm",
       "pump_strokes=6:1/min", "standpipe_pressure=8:psi", "surface_torque=9:ft.lbf", "rig_activity=13:-"]
# Figures that come from the estimates (SSI, periods, the windows' labels' shares) may differ
# by the chunks' estimates' rounding: 1e-11 to 2e-9 relative (docs/model.md, 14; measured here
# 8e-12 on the stands' SSI); 1e-6 relative as in tests/test_longlog.py. Values at rounding
# level (the normalised innovations of windows where the string stands still, ~1e-31)
# are compared absolutely at 1e-12. Everything taken from the rig channels alone (states,
# depths, thresholds, connections, times) must be equal exactly: the same functions run on
# the same samples.
REL, ABS = 1e-6, 1e-12


@pytest.fixture(scope="module")
def pdc_both(tmp_path_factory):
    data, codes = PDC / "SampleData1.csv", PDC / "RigStatesForSampleData1.txt"
    if not (data.is_file() and codes.is_file()):
        pytest.skip("the PDC sample is not beside the project")
    folder = tmp_path_factory.mktemp("pdc")
    path = folder / "pdc.csv"
    path.write_text("\n".join(f"{r},{c}" for r, c in zip(data.read_text().splitlines(), codes.read_text().split()))
                    + "\n")
    outs = {}
    for chunk in ("off", "3600"):  # 49 999 s at 1 Hz: 14 chunks of 3600 s
        out = folder / f"out-{chunk}"
        args = ["analyze", str(path), "--out", str(out), "--chunk", chunk, "--policy", "lenient", "--start-depth",
                "914.4", "--viewer", "none", "--no-report", "-q"]
        for m in MAP:
            args += ["--map", m]
        assert main(args) == 0
        outs[chunk] = out
    return outs["off"], outs["3600"]


def test_chunked_rig_states_equal_the_whole_log(pdc_both):
    whole, chunked = pdc_both
    a, b = (read_summary(f) for f in (whole, chunked))
    assert any(h.startswith("analysed in 14 chunks") for h in b["history"])
    assert b["rig_state"] == a["rig_state"]  # states, depths from the block, connections, agreement: exact
    assert a["rig_state"]["depth_source"] == "block" and a["rig_state"]["activity"] is not None
    assert a["depth_source"] == b["depth_source"] == "block"
    for key in ("by_state", "off_bottom", "stands", "intervals", "depth_step_m"):
        assert_same_document(a[key], b[key], REL, ABS, key)
    assert len(a["stands"]) == 16 and len(a["intervals"]) == 21
    assert len(a["windows"]) == len(b["windows"])
    for wa, wb in zip(a["windows"], b["windows"]):
        for key in ("rig_state", "drilling_share", "surface_speed_mean", "wob_mean", "depth_m"):
            assert wb[key] == wa[key], (key, wa["t_start"])
    assert_same_document(a["windows"], b["windows"], REL, ABS, "windows")


def test_chunked_rig_columns_and_tables_equal_the_whole_log(pdc_both):
    whole, chunked = pdc_both
    ta, tb = (pq.read_table(f / "estimates.parquet") for f in (whole, chunked))
    assert tb.column_names == ta.column_names and tb.num_rows == ta.num_rows
    assert {"rig_state", "bit_depth", "hole_depth"} <= set(ta.column_names)
    assert tb["rig_state"].to_pylist() == ta["rig_state"].to_pylist()
    for name in ("bit_depth", "hole_depth"):
        assert np.array_equal(tb[name].to_numpy(), ta[name].to_numpy(), equal_nan=True)
    for name in ("stands.csv", "intervals.csv"):
        ra, rb = (list(csv.DictReader((f / name).open())) for f in (whole, chunked))
        assert len(ra) == len(rb) > 0
        for x, y in zip(ra, rb):
            assert x.keys() == y.keys()
            for k in x:
                if x[k] != y[k]:
                    assert math.isclose(float(x[k]), float(y[k]), rel_tol=REL, abs_tol=ABS), (name, k, x[k], y[k])
