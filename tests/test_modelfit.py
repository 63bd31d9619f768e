"""The model-fit check (drillscope.estimation.fit) on innovations whose answer is known, on the
sample logs (the model they were simulated with fits) and on the real rig export with the
paper's string (it does not)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from drillscope.cli import main
from drillscope.estimation.estimator import estimate
from drillscope.estimation.fit import (
    BAND_MIN_BLOCKS,
    FitSums,
    applied_scale,
    band_scale,
    fit_statistics,
    model_fit,
    std_scale,
)
from drillscope.io.formats import reader_for
from drillscope.io.mnemonics import parse_map_option
from drillscope.pipeline.analysis import analyze, summary
from drillscope.report.results import read_summary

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


def test_band_scale_is_the_long_run_spread_of_the_innovations():
    rng = np.random.default_rng(7)
    z = rng.normal(size=(1, 200_000))
    # 100 Hz, natural period 13.6 s: blocks of 136 samples, 1470 of them; the variance of
    # white unit innovations is 1 ± 0.037 (chi-square, 1470 degrees of freedom) and its upper
    # 95 % bound 1.064 times that, so the scale is 1.03 ± 0.02
    white = band_scale(z, 0.01, 13.6)
    assert 0.97 < white < 1.10
    # noise levels twice too high: the innovations are half as wide, so is the scale
    assert band_scale(0.5 * z, 0.01, 13.6) == pytest.approx(0.5 * white, rel=1e-12)
    # the innovations of a model that misses a slow dynamic: unit variance, so the NIS and
    # the per-sample coverage pass, but AR(1) with 0.9 has a long-run variance of
    # (1 + 0.9) / (1 - 0.9) = 19, 17.7 over blocks of 136 samples: a scale of 4.2 (± 0.2)
    e = rng.normal(size=z.size) * np.sqrt(1 - 0.9**2)
    ar = np.empty(z.size)
    ar[0] = e[0]
    for k in range(1, ar.size):
        ar[k] = 0.9 * ar[k - 1] + e[k]
    assert fit_statistics(ar[None], ("a",), whole=False)["consistent"] and 3.8 < band_scale(ar[None], 0.01, 13.6) < 4.8
    # too few samples in a block (1 Hz: one sample per 1.36 s block) or too few blocks: the
    # model's own bands (scale 1)
    assert band_scale(3 * z, 1.0, 13.6) == 1.0
    assert band_scale(3 * z[:, : 136 * (BAND_MIN_BLOCKS - 1)], 0.01, 13.6) == 1.0
    # missing innovations are left out, not counted as zeros
    holes = 2 * z.copy()
    holes[0, ::3] = np.nan
    assert band_scale(holes, 0.01, 13.6) == pytest.approx(2.0, rel=0.1)
    # applied: the calibration, or the misfit's sqrt(NIS) where the fit is inconsistent and that is wider
    assert applied_scale({"consistent": True, "nis": 9.0, "band_scale": 0.6}) == 0.6
    assert applied_scale({"consistent": False, "nis": 9.0, "band_scale": 0.6}) == pytest.approx(3.0)
    assert applied_scale({"consistent": False, "nis": 9.0, "band_scale": 4.0}) == 4.0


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
    # band_scale's block sums carried across pieces (a chunked analysis) equal the whole's;
    # 3 times too narrow innovations in 5000 samples: 71 blocks of 50 (100 Hz, 5 s period)
    blocks = FitSums(("a",), 50)
    for part in np.array_split(3 * z, 9, axis=1):
        blocks.add(part)
    assert blocks.band_scale() == pytest.approx(band_scale(3 * z, 0.01, 5.0), rel=1e-12) and blocks.band_scale() > 2.5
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
    doc = read_summary(out)
    fit = doc["model_fit"]
    assert fit["consistent"] is False and fit["nis"] > 10 and fit["std_scale"] > 3
    # the bands are widened by sqrt(NIS) (the 1 Hz log is too slow for the long-run
    # calibration: scale 1) in the estimates table, which the report draws from, and in the
    # summary's steady standard deviation; the misfit sentence says so
    assert fit["band_scale"] == 1.0 and fit["applied_scale"] == pytest.approx(fit["std_scale"], rel=1e-12)
    log = reader_for(part).read(part, channel_map=parse_map_option(["time=1:s", "surface_speed=5:rpm",
                                                                    "surface_torque=9:ft.lbf"]))
    raw = estimate(log)
    table = pq.read_table(out / "estimates.parquet")
    for name in ("bit_speed_std", "friction_torque_std", "twist_std"):
        np.testing.assert_allclose(table.column(name).to_numpy(), raw[name] * fit["applied_scale"], rtol=1e-9)
    np.testing.assert_allclose(table.column("bit_speed").to_numpy(), raw["bit_speed"], rtol=1e-12)  # means unchanged
    assert doc["estimator"]["steady_bit_speed_std"] == pytest.approx(raw.settings.steady_bit_speed_std
                                                                     * fit["applied_scale"], rel=1e-9)
    assert f"bands are widened {fit['applied_scale']:.3g} times" in doc["warnings"][0]
    # the recording draws the analysis' own estimates: the same widened columns
    analysis = analyze(log)
    np.testing.assert_allclose(analysis.estimates["bit_speed_std"], table.column("bit_speed_std").to_numpy(),
                               rtol=1e-12)
    # the estimate's classes are withheld, the surface-only indices lead, and the misfit is
    # the first warning and the first sentence of the report
    assert doc["overall"]["severity"] is None and doc["overall"]["withheld"] == doc["warnings"][0]
    assert doc["overall"]["surface_indices"]["torque_index"] is not None and doc["events"] == []
    assert doc["withheld"]["overall"]["worst"] is not None
    html = (out / "report.html").read_text()
    assert html.index("The string model does not fit this log") < html.index("Warnings")


@pytest.mark.skipif(not PDC.exists(), reason="sample_logs/pdc is absent: the real rig log cannot be tested")
@pytest.mark.parametrize("chunk", ["off", "3600"])
def test_the_rig_sections_withhold_what_the_overall_withholds(tmp_path, chunk):
    """Where the model does not fit, the classes per rig state, per stand and per depth
    interval are the same estimate's: withheld with the overall ones (moved to
    ``withheld``), on the whole-log and on the chunked path; the drilling parameters, which
    read the surface channels, stay."""
    part = tmp_path / "pdc.csv"  # the first 12 hours: drilling, connections and stands
    with PDC.open() as src:
        part.write_text("".join(line for _, line in zip(range(43200), src)))
    out = tmp_path / "out"
    assert main(["analyze", str(part), "--map", "time=1:s", "--map", "block_height=2:ft", "--map", "hook_load=4:klbf",
                 "--map", "surface_speed=5:rpm", "--map", "pump_strokes=6:1/min", "--map", "standpipe_pressure=8:psi",
                 "--map", "surface_torque=9:ft.lbf", "--start-depth", "914.4", "--policy", "lenient", "--chunk", chunk,
                 "--bit-diameter", "0.2159",  # 8.5 in: the export names no bit, and MSE needs one
                 "--out", str(out), "--viewer", "none", "--no-report", "--quiet"]) == 0
    doc = read_summary(out)
    assert doc["overall"]["withheld"] and doc["overall"]["severity"] is None
    held = doc["withheld"]
    # the log's period and class time shares are the estimate's too; the other labels stay
    assert doc["period_s"] is None and held["period_s"] > 0
    assert set(held["severity_fraction"]) == {"none", "mild", "moderate", "severe", "critical"}
    assert all(doc["severity_fraction"][k] is None for k in held["severity_fraction"])
    assert doc["severity_fraction"]["stopped"] > 0
    for key in ("by_state", "off_bottom"):
        assert doc[key]["severity"] is None and doc[key]["ssi"] is None and doc[key]["events"] == []
        assert doc[key]["time_s"] > 0 and held[key]["severity_fraction"]  # the states' time stays
    assert held["by_state"]["severity"] in ("none", "mild", "moderate", "severe", "critical")
    assert len(doc["stands"]) >= 2 and len(held["stands"]) == len(doc["stands"])
    for row, kept in zip(doc["stands"], held["stands"]):
        assert row["ssi_median"] is None and set(row["share"].values()) == {None}
        assert row["depth_end_m"] >= row["depth_start_m"]
        assert set(kept) == {"share", "ssi_median", "ssi_p90", "period_s"}
    assert any(row["rpm_mean"] for row in doc["stands"]) and any(row["mse_pa"] for row in doc["stands"])
    assert len(held["intervals"]) == len(doc["intervals"]) > 0
    lines = (out / "stands.csv").read_text().splitlines()
    header, first = lines[0].split(","), lines[1].split(",")
    assert first[header.index("ssi_median")] == "" and first[header.index("depth_start_m")] != ""
