"""``drillscope validate LOG --truth ROLE``: the simulated validation's figures against a
measured bit speed (issue 16)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from drillscope.cli import main
from drillscope.report.results import read_summary

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "stick_slip.csv"


def test_validate_against_a_measured_channel(tmp_path, capsys):
    out = tmp_path / "val.json"
    assert main(["validate", str(SAMPLE), "--truth", "truth_bit_speed", "--out", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    (r,) = doc["logs"]
    assert r["truth"] == "truth_bit_speed" and r["rate_hz"] == pytest.approx(20.0) and doc["ok"]
    # the figures of the simulated validation, and the smoother's ±2σ coverage (93.9 % here, 90.6 %
    # before the bands were calibrated by the innovations, drillscope.estimation.fit.band_scale)
    for key in ("filter_rms", "smoother_rms", "coverage", "class_agreement", "period_agreement", "period_error"):
        assert r[key] is not None, key
    assert 0.85 <= r["coverage"] <= 0.99 and r["smoother_rms"] <= r["smoother_rms_limit"]
    assert r["filter_rms"] > r["smoother_rms"]  # the causal filter lags the stick-slip


def test_validate_without_the_truth_channel_is_one_sentence(tmp_path, capsys):
    code = main(["validate", str(SAMPLE), "--truth", "downhole_speed", "--out", str(tmp_path / "v.json")])
    err = capsys.readouterr().err
    assert code == 2 and "no downhole_speed channel to validate against" in err and "Traceback" not in err


def test_a_log_with_measured_bit_speed_and_no_torque_is_analysed(tmp_path):
    # a lab rig's file: surface speed and an encoder at the bit, no torque sensor
    t = [k * 0.001 for k in range(3000)]
    import math

    rows = ["time [s],rpm [rad/s],bit encoder [rad/s]"]
    rows += [f"{x:.3f},{10.0 + 0.1 * math.sin(x):.4f},{max(0.0, 10 + 15 * math.sin(2 * math.pi * x / 0.37)):.4f}"
             for x in t]
    path = tmp_path / "lab.csv"
    path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    assert main(["analyze", str(path), "--map", "surface_speed=rpm", "--map", "downhole_speed=bit encoder",
                 "--viewer", "none", "--quiet", "--no-report", "--out", str(out)]) == 0
    doc = read_summary(out)
    assert doc["detector"]["bit_speed_source"] == "downhole_speed"
    assert any(w.startswith("no estimate: the log has no surface_torque") for w in doc["warnings"])
    # the bit swings from 0 to 25 rad/s about a mean near 11: SSI above 1 (severe or worse)
    assert doc["overall"]["worst"] in ("severe", "critical")


def test_a_string_turning_backwards_validates_as_forwards(tmp_path):
    """The same simulated log with every channel negated: the truth is read turning
    forwards, as the detector reads the estimate, and every figure passes as on the original."""
    from dataclasses import replace

    from drillscope.io.formats import reader_for
    from drillscope.pipeline.validation import validate_log

    path = tmp_path / "pi.csv"
    assert main(["simulate", "--preset", "pi", "--out", str(path), "--viewer", "none", "--quiet"]) == 0
    fwd = reader_for(path).read(path)
    back = replace(fwd, channels={r: replace(c, values=-c.values) for r, c in fwd.channels.items()})
    a, b = validate_log(fwd, "truth_bit_speed"), validate_log(back, "truth_bit_speed")
    assert all(a["passed"].values()) and all(b["passed"].values()), (a["passed"], b["passed"])
    assert b["ssi_error"] == pytest.approx(a["ssi_error"], rel=1e-6) and b["class_agreement"] == a["class_agreement"]
