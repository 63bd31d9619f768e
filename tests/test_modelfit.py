"""The model-fit check (drillscope.estimation.fit) on innovations whose answer is known, on the
sample logs (the model they were simulated with fits) and on the real rig export with the
paper's string (it does not)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from drillscope.pipeline.analysis import analyze, summary
from drillscope.cli import main
from drillscope.io.formats import reader_for
from drillscope.estimation.fit import FitSums, fit_statistics, model_fit, std_scale

ROOT = Path(__file__).resolve().parents[1]
PDC = ROOT / "sample_logs" / "pdc" / "SampleData1.csv"  # the bundled copy (sample_logs/pdc/README.md)


def test_white_unit_innovations_are_consistent_and_misfits_are_not():
    rng = np.random.default_rng(5)
    z = rng.normal(size=(2, 20000))
    good = fit_statistics(z, ("surface_speed", "surface_angle"))
    # 40 000 standard normal values: NIS 1 ± 0.01, coverage 95.4 % ± 0.2 %
    assert good["consistent"] and good["nis"] == pytest.approx(1.0, abs=0.03)
    assert all(c == pytest.approx(0.9545, abs=0.005) for c in good["coverage"].values())
    assert fit_statistics(3 * z, ("a", "b"))["consistent"] is False  # noise levels three times too low
    wide = fit_statistics(0.3 * z, ("a", "b"))  # noise levels too high: everything inside ±2σ
    assert wide["consistent"] and wide["conservative"] and not good["conservative"]
    ar = np.empty(20000)  # coloured innovations: the model misses a dynamic
    ar[0] = 0.0
    e = rng.normal(size=ar.size) * np.sqrt(1 - 0.9**2)
    for k in range(1, ar.size):
        ar[k] = 0.9 * ar[k - 1] + e[k]
    coloured = fit_statistics(ar[None], ("a",))
    # unit variance, so the coverage is right; only the whiteness (0.9 ± 0.01) tells
    assert coloured["whiteness"]["a"] == pytest.approx(0.9, abs=0.02) and coloured["consistent"] is False
    assert std_scale(fit_statistics(3 * z, ("a", "b"))) == pytest.approx(3.0, rel=0.02) and std_scale(good) == 1.0


def test_running_sums_equal_the_whole():
    z = np.random.default_rng(6).normal(size=(1, 5000))
    z[0, ::7] = np.nan
    whole = fit_statistics(z, ("a",))
    sums = FitSums(("a",))
    for part in np.array_split(z, 9, axis=1):
        sums.add(part)
    pieces = sums.statistics()
    assert pieces["samples"] == whole["samples"] and pieces["coverage"] == whole["coverage"]
    assert pieces["nis"] == pytest.approx(whole["nis"], rel=1e-12)
    assert pieces["whiteness"]["a"] == pytest.approx(whole["whiteness"]["a"], rel=1e-9, abs=1e-12)
    t = np.arange(5000.0)
    fit = model_fit(t, z, ("a",), [{"t_start": 0.0, "t_end": 2500.0}, {"t_start": 2500.0, "t_end": 4999.0}])
    assert sum(w["samples"] for w in fit["windows"]) == whole["samples"]


@pytest.fixture(scope="module")
def lqg():
    path = ROOT / "sample_logs" / "lqg_suppressed.csv"
    return summary(analyze(reader_for(path).read(path)))


def test_lqg_suppressed_is_headlined_as_suppressed_after_the_windup(lqg):
    # the 41 s from the start until the bit first breaks free (44.6 s) is the wind-up, not
    # stick-slip; after it the LQG loop holds the bit: the median window is none
    labels = [w["severity"] for w in lqg["windows"]]
    assert labels[0] == "windup" and lqg["overall"]["severity"] == "none"
    assert lqg["severity_fraction"]["windup"] > 0.2 and lqg["events"] == []
    from drillscope.report.page import _verdict

    assert "wind-up" in _verdict(lqg) and _verdict(lqg).startswith("<b>None</b>")


def test_a_simulated_log_fits_its_model(lqg):
    fit = lqg["model_fit"]
    assert fit["consistent"] is True and 0.8 < fit["nis"] < 1.2 and "withheld" not in lqg
    assert all(w["model_fit"]["consistent"] for w in lqg["windows"])


@pytest.mark.skipif(not PDC.exists(), reason="sample_logs/pdc is absent: the real rig log cannot be tested")
def test_real_rig_export_with_the_default_string_does_not_fit(tmp_path):
    part = tmp_path / "pdc.csv"  # the first 6 hours: enough to tell, a quarter of the time
    with PDC.open() as src:
        part.write_text("".join(line for _, line in zip(range(21600), src)))
    out = tmp_path / "out"
    assert main(["analyze", str(part), "--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map",
                 "surface_torque=9:ft.lbf", "--out", str(out), "--viewer", "none", "--quiet"]) == 0
    doc = json.loads((out / "summary.json").read_text())
    fit = doc["model_fit"]
    assert fit["consistent"] is False and fit["nis"] > 10 and fit["std_scale"] > 3
    # the estimate's classes are withheld, the surface-only indices lead, and the misfit is
    # the first warning and the first sentence of the report
    assert doc["overall"]["severity"] is None and doc["overall"]["withheld"] == doc["warnings"][0]
    assert doc["overall"]["surface_indices"]["torque_index"] is not None and doc["events"] == []
    assert doc["withheld"]["overall"]["worst"] is not None
    html = (out / "report.html").read_text()
    assert html.index("The string model does not fit this log") < html.index("Warnings")
