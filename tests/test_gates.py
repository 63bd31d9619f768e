"""A verdict only where the log can show it (issue 25): each gate with a known truth.

The gates live in drillscope.pipeline.summary (the rig states, a held torque, a string that
cannot be at the log's bit depth, what withholds first) and drillscope.estimation.fit (the
robust NIS); the whole-log and the chunked path share them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_stands import BLOCK_WEIGHT, STRING_WEIGHT, _log

import drillscope
from drillscope.cli import main
from drillscope.estimation.fit import ROBUST_NIS_HIGH, FitSums
from drillscope.io.log import Channel, Log
from drillscope.io.plausibility import HELD_TORQUE
from drillscope.pipeline.summary import NO_BIT, WAVE_SPEED
from drillscope.report.results import read_summary

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def _sample() -> Log:
    return drillscope.read_log(SAMPLES / "stick_slip.csv")


def test_the_robust_nis_sees_a_misfit_that_spikes_would_hide_and_ignores_the_spikes():
    rng = np.random.default_rng(5)
    z = rng.standard_normal((1, 100_000))
    spiked = z.copy()
    spiked[0, ::200] = 400.0  # 0.5 % spikes: the plain NIS is 800, the fit is right
    fit = FitSums(("surface_speed",)).add(spiked).statistics()
    assert fit["nis"] > 100 and fit["robust_nis"]["surface_speed"] < 1.1 and fit["consistent"] is True
    # 5 % of the innovations miss by 10σ (a prediction off for whole stretches), the rest fit: the coverage
    # (91 %) passes, the robust NIS (central 99 %: 4 % of them at 100) does not
    missed = z.copy()
    missed[0, ::20] = 10.0
    fit = FitSums(("surface_speed",)).add(missed).statistics()
    assert fit["coverage"]["surface_speed"] > 0.9  # the coverage test alone would pass it
    assert fit["robust_nis"]["surface_speed"] > ROBUST_NIS_HIGH and fit["consistent"] is False


def test_off_bottom_rotation_only_gives_no_verdict_and_says_so_first():
    """Half an hour at 1 Hz rotating with the bit lifted 5 m off bottom right after the
    first sample (block up, string on the hook: no weight on the bit), one 200 s stop in the
    slips; the surface torque oscillates every 6 s, as stick-slip would show."""
    n = 1800
    t = np.arange(n, dtype=float)
    rng = np.random.default_rng(3)
    block = np.concatenate([[20.0], np.full(n - 1, 25.0)])
    hook = np.full(n, STRING_WEIGHT)
    hook[900:1100] = BLOCK_WEIGHT
    speed = np.full(n, 12.0)
    speed[880:1120] = 0.0
    torque = np.where(speed > 1, 8000.0 + 3000.0 * np.sin(2 * np.pi * t / 6.0), 0.0) + rng.normal(0, 50, n)
    channels = {
        "surface_speed": Channel(speed + rng.normal(0, 0.05, n) * (speed > 1), "rad/s", "RPM", "rad/s"),
        "surface_torque": Channel(torque, "N·m", "TQ", "N·m"),
        "block_height": Channel(block, "m", "BPOS", "m"),
        "hook_load": Channel(hook + rng.normal(0, 2e3, n), "N", "HKLD", "N"),
        "pump_strokes": Channel(np.full(n, 1.5), "1/s", "SPM", "1/s"),
    }
    doc = drillscope.summary(drillscope.analyze(Log(t, channels, source="off-bottom", reader="test"),
                                                start_depth=2500.0))
    assert doc["rig_state"]["time_fraction"]["rotating_off_bottom"] > 0.8 and doc["by_state"]["windows"] == 0
    assert doc["overall"]["severity"] is None and doc["events"] == []
    assert doc["warnings"][0].startswith("No drilling or sliding in this log: no stick-slip verdict")
    assert doc["consequences"][0] == doc["warnings"][0]
    assert "all_states" in doc and "not the verdict" in doc["all_states"]["note"]
    assert doc["all_states"]["overall"]["severity"] is not None  # what every window showed, reported apart


def test_a_log_with_drilling_headlines_its_drilling_windows_only():
    log, _ = _log()
    doc = drillscope.summary(drillscope.analyze(log, start_depth=0.0, bit_diameter=0.2159))
    by = doc["by_state"]
    if "withheld" in doc:  # the paper's string may not fit this synthetic log: then nothing is headlined
        assert doc["overall"]["severity"] is None
        return
    assert doc["overall"]["states"] == by["states"] == ["drilling", "sliding"]
    assert doc["overall"]["severity"] == by["severity"] and doc["events"] == by["events"]
    assert doc["all_states"]["overall"]["severity"] is not None  # every window, apart


def test_a_held_torque_withholds_the_estimate():
    log = _sample()
    torque = log.channels["surface_torque"]
    held = np.full(len(log), 95_000.0)
    held[::50] = 140_000.0  # spikes on a held value: 2 % of the samples move
    log.channels["surface_torque"] = Channel(held, torque.unit, torque.source_name, torque.source_unit)
    from drillscope.io.plausibility import check

    log.warnings = [*log.warnings, *check(log)]
    doc = drillscope.summary(drillscope.analyze(log))
    assert doc["warnings"][0].startswith(HELD_TORQUE) and "withheld" in doc
    assert doc["overall"]["severity"] is None


def _with_bit_depth(depth: float) -> Log:
    log = _sample()
    log.channels["bit_depth"] = Channel(np.full(len(log), depth), "m", "BITDEP", "m")
    return log


def test_the_default_string_at_a_depth_that_rules_it_out_is_withheld():
    natural = drillscope.summary(drillscope.analyze(_sample()))["natural_period_s"]
    shallow = 0.5 * WAVE_SPEED * natural / (4.0 * 5.0)  # half the shallowest bit the paper's string can be
    doc = drillscope.summary(drillscope.analyze(_with_bit_depth(shallow)))
    assert doc["overall"]["severity"] is None and doc["warnings"][0].startswith("The paper string")
    deep = WAVE_SPEED * natural / (4.0 * 2.0)  # within its range: analysed as before
    assert drillscope.summary(drillscope.analyze(_with_bit_depth(deep)))["overall"]["severity"] == "severe"


def test_a_given_string_at_a_depth_that_rules_it_out_is_warned_about_first(tmp_path):
    from drillscope.string.params import PAPER_STRING

    log = _with_bit_depth(100.0)
    doc = drillscope.summary(drillscope.analyze(log, string=PAPER_STRING, string_source="mine.toml"))
    assert doc["warnings"][0].startswith("The given string") and doc["overall"]["severity"] == "severe"


def test_no_mse_without_a_bit_diameter_and_mse_with_one():
    log, _ = _log()
    without = drillscope.summary(drillscope.analyze(log, start_depth=2500.0))
    assert all(s["mse_pa"] is None for s in without["stands"]) and NO_BIT in without["rig_state"]["notes"]
    with_bit = drillscope.summary(drillscope.analyze(log, start_depth=2500.0, bit_diameter=0.2159))
    assert all(s["mse_pa"] > 0 for s in with_bit["stands"] if s["drilling_s"] > 0)
    assert with_bit["rig_state"]["bit_diameter_m"] == 0.2159


def test_one_torque_period_in_the_summary_and_the_console(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "--out", str(out), "--viewer", "none",
                 "--no-report"]) == 0
    doc = read_summary(out)
    assert doc["torque_period_s"] == doc["overall"]["surface_indices"]["torque_period_s"] is not None
    assert f"{doc['torque_period_s']:.2f} s" in capsys.readouterr().out


def test_the_log_states_what_its_sampling_resolves():
    doc = drillscope.summary(drillscope.analyze(drillscope.read_log(SAMPLES / "recorder_1hz.csv")))
    assert doc["limits"]["shortest_period_s"] == pytest.approx(4.0, rel=0.02)
    assert doc["limits"]["sentence"].startswith("1.01 Hz resolves stick-slip periods of 3.96 s and longer")


def test_every_consequence_is_shown_in_the_console_however_many_warnings(tmp_path, capsys):
    log = _with_bit_depth(100.0)
    doc = drillscope.summary(drillscope.analyze(log))
    from drillscope.cli.logs import _summary_table

    doc["warnings"] = [*doc["warnings"], *(f"filler warning {i}" for i in range(20))]
    out = tmp_path / "o"
    out.mkdir()
    _summary_table(doc, out)
    text = " ".join(capsys.readouterr().out.split())
    for sentence in doc["consequences"]:
        assert " ".join(sentence.split()) in text


PDC = SAMPLES / "pdc" / "SampleData1.csv"
PDC_MAP = ["--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf"]


@pytest.mark.skipif(not PDC.exists(), reason="sample_logs/pdc is absent: the real rig log cannot be tested")
def test_identify_writes_a_complete_string_and_the_command_it_prints_runs(tmp_path, capsys):
    """On the real rig export: the string file identify writes carries its noise levels, the
    command it prints runs as printed, and gives what analyze --identify gives."""
    import shlex

    string = tmp_path / "pdc.string.toml"
    assert main(["identify", str(PDC), *PDC_MAP, "--out", str(string)]) == 0
    printed = capsys.readouterr().out
    command = next(line for line in printed.splitlines() if line.startswith("analyze with it: "))
    words = shlex.split(command[len("analyze with it: "):])
    assert words[:2] == ["drillscope", "analyze"] and "[noise]" in string.read_text()
    assert main([*words[1:], "--out", str(tmp_path / "with-string"), "--viewer", "none", "--no-report", "-q"]) == 0
    assert main(["analyze", str(PDC), *PDC_MAP, "--identify", "--out", str(tmp_path / "identified"),
                 "--viewer", "none", "--no-report", "-q"]) == 0
    a = read_summary(tmp_path / "with-string")
    b = read_summary(tmp_path / "identified")
    assert a["estimator"]["noise"]["speed"] == pytest.approx(b["estimator"]["noise"]["speed"], rel=1e-3)
    assert a["estimator"]["noise"]["torque"] == pytest.approx(b["estimator"]["noise"]["torque"], rel=1e-3)
    assert a["overall"]["severity"] == b["overall"]["severity"] and a["overall"]["worst"] == b["overall"]["worst"]
    assert [w["severity"] for w in a["windows"]] == [w["severity"] for w in b["windows"]]


def test_a_log_too_slow_for_its_string_classifies_nothing_and_says_what_it_resolves():
    """The 1 Hz recorder log with a string 100 times stiffer (first natural period 1.4 s,
    under the 4 s that 1 Hz resolves): every window is unresolved, and the summary says why."""
    from drillscope.string.modes import natural_period
    from drillscope.string.params import PAPER_STRING

    stiff = PAPER_STRING.updated(kp=100 * PAPER_STRING.kp, kc=100 * PAPER_STRING.kc, kb=100 * PAPER_STRING.kb)
    assert natural_period(stiff) < 2.0
    doc = drillscope.summary(drillscope.analyze(drillscope.read_log(SAMPLES / "recorder_1hz.csv"), string=stiff,
                                                string_source="stiff.toml"))
    assert doc["limits"]["sentence"].endswith("is not resolved")
    assert {w["severity"] for w in doc["windows"]} <= {"unresolved", "stopped", "gap", "unsettled"}
    assert doc["overall"]["severity"] is None
    assert any("cannot resolve the string's first natural period" in c for c in doc["consequences"])


def test_a_window_whose_swing_its_own_band_hides_is_unresolved():
    """The smooth sample (truth: no stick-slip, SSI under 0.1) is ``none`` with the noise
    levels measured on it; told its surface speed is 20 times noisier (1 rad/s), the
    estimate's ±2σ band (about ±4 rad/s on an 11.6 rad/s bit) is wider than its swing and
    wide enough to hide mild stick-slip, so every window is unresolved, reason ``band``. The
    severe sample's swing (twice the mean) is far outside the same band: still classified."""
    from drillscope.detect.windows import band_hides
    from drillscope.io.noise import Noise

    noisy = Noise(1.0, 20_000.0, 0.0)
    smooth = drillscope.read_log(SAMPLES / "no_stick_slip.csv")
    plain = drillscope.summary(drillscope.analyze(smooth))
    assert {w["severity"] for w in plain["windows"]} == {"none"} and plain["reason_fraction"]["verdict"] == 1.0
    doc = drillscope.summary(drillscope.analyze(smooth, noise=noisy))
    assert {(w["severity"], w["reason"]) for w in doc["windows"]} == {("unresolved", "band")}
    assert doc["reason_fraction"]["band"] == pytest.approx(1.0) and doc["overall"]["severity"] is None
    assert any("not larger than its own ±2σ band" in w for w in doc["warnings"])
    severe = drillscope.summary(drillscope.analyze(_sample(), noise=noisy))
    assert severe["overall"]["severity"] in ("severe", "critical") and severe["reason_fraction"]["band"] == 0.0
    # the rule itself: a swing inside a band that could hide mild (0.2) is unresolved; a band too narrow
    # to hide mild leaves a smooth bit "none"; a swing outside the band is seen whatever the band
    assert band_hides(1.0, 5.0, 10.0, 0.2) and not band_hides(1.0, 3.0, 10.0, 0.2)
    assert not band_hides(6.0, 5.0, 10.0, 0.2) and band_hides(0.1, 0.5, 0.0, 0.2)


def test_every_window_carries_its_reason_and_the_shares_add_up(tmp_path, capsys):
    """The stick-slip sample: its wind-up window has reason ``windup``, the rest ``None``
    (in the verdict); the shares per reason add up to the whole log, and the console says
    what is not in the verdict."""
    assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "-o", str(tmp_path / "o"), "--viewer", "none",
                 "--no-report"]) == 0
    doc = read_summary(tmp_path / "o")
    assert [w["reason"] for w in doc["windows"]] == [w["severity"] if w["severity"] == "windup" else None
                                                     for w in doc["windows"]]
    assert sum(doc["reason_fraction"].values()) == pytest.approx(1.0)
    assert doc["reason_fraction"]["windup"] == pytest.approx(doc["severity_fraction"]["windup"])
    out = capsys.readouterr().out
    assert "not in the verdict" in out and f"windup {doc['reason_fraction']['windup']:.0%}" in out


def test_off_bottom_windows_carry_the_rig_state_reason():
    log, _ = _log()
    doc = drillscope.summary(drillscope.analyze(log, start_depth=0.0, bit_diameter=0.2159))
    cause = doc.get("withheld", {}).get("reason")
    for w in doc["windows"]:
        if w["severity"] in ("none", "mild", "moderate", "severe", "critical"):
            expected = cause or (None if w["rig_state"] in doc["by_state"]["states"] else "rig_state")
            assert w["reason"] == expected
    assert sum(doc["reason_fraction"].values()) == pytest.approx(1.0)


def _write_csv(path: Path, log: Log, torque: np.ndarray, unit: str = "N·m") -> Path:
    cols = {"time [s]": log.time, "surface_speed [rad/s]": log["surface_speed"], f"surface_torque [{unit}]": torque}
    import pandas as pd

    pd.DataFrame(cols).to_csv(path, index=False)
    return path


@pytest.mark.parametrize("chunk", [None, "120"])
def test_spikes_beyond_any_rig_are_set_missing_and_counted(tmp_path, chunk):
    """Torque spikes to 30 MN·m (no top drive delivers 1 MN·m) on 0.5 % of the samples of
    the stick-slip sample: set missing and counted, whole and in chunks, and the verdict is
    the clean log's."""
    log = _sample()
    torque = log["surface_torque"].copy()
    torque[7::200] = 3.0e7
    path = _write_csv(tmp_path / "spiky.csv", log, torque)
    back = drillscope.read_log(path)
    assert np.isnan(back["surface_torque"][7::200]).all()
    sentence = f"surface_torque: {torque[7::200].size} values beyond 1e+06 N·m (beyond any rig's: spikes) set missing"
    assert sentence in back.warnings
    args = ["analyze", str(path), "-o", str(tmp_path / "o"), "--viewer", "none", "--no-report", "-q"]
    assert main([*args, *(["--chunk", chunk] if chunk else [])]) == 0
    doc = read_summary(tmp_path / "o")
    assert sentence in doc["warnings"]
    assert doc["overall"]["severity"] == "severe"
    # a whole channel beyond (a unit three orders off) is kept as read: the plausibility warning names it
    assert drillscope.read_log(_write_csv(tmp_path / "knm.csv", log, log["surface_torque"], "kN·m")).warnings


def test_an_implausible_torque_unit_withholds_the_default_strings_estimate(tmp_path):
    """The stick-slip sample's torque ten thousand times too small (median about 4 N·m): with the
    paper's string the estimate it drives is withheld, reason ``input``, and the sentence
    says so first; with a string the user gave (a laboratory rig turns at a few N·m) it is
    only warned about."""
    from drillscope.string.params import PAPER_STRING

    log = _sample()
    path = _write_csv(tmp_path / "small.csv", log, log["surface_torque"] / 1e4)
    doc = drillscope.summary(drillscope.analyze(drillscope.read_log(path)))
    assert doc["warnings"][0].startswith("surface_torque: implausible") and "withheld" in doc["warnings"][0]
    assert doc["overall"]["severity"] is None and doc["withheld"]["reason"] == "input"
    assert {w["reason"] for w in doc["windows"] if w["severity"] != "windup"} == {"input"}
    given = drillscope.summary(drillscope.analyze(drillscope.read_log(path), string=PAPER_STRING,
                                                  string_source="lab.toml"))
    warned = [w for w in given["warnings"] if w.startswith("surface_torque: implausible")]
    assert warned and "withheld" not in warned[0]  # a warning, not what withholds (the misfit may still)
    assert given.get("withheld", {}).get("reason") != "input"


VOLVE = Path(__file__).resolve().parents[2] / "shared" / "data" / "volve" / "F-4_GenTime_00022.xml"


@pytest.mark.skipif(not VOLVE.exists(), reason="../shared/data/volve is absent: the real WITSML chunk cannot be tested")
def test_the_volve_chunk_with_its_torque_in_kilonewton_metres_gets_no_verdict_and_says_why(tmp_path):
    """Volve F-4's last GenTime chunk, TORQUE_AVG mapped as kN·m as its values say: no drilling
    (rig states), a held torque with spikes to 24,600 kN·m, a bit at the surface. No headline,
    the no-drilling sentence first, every cause among the consequences, the spikes beyond any
    rig set missing, and no window in the verdict."""
    assert main(["analyze", str(VOLVE), "--map", "surface_torque=TORQUE_AVG:kN.m", "-o", str(tmp_path / "o"),
                 "--viewer", "none", "--no-report", "-q"]) == 0
    doc = read_summary(tmp_path / "o")
    assert doc["overall"]["severity"] is None and doc["overall"]["worst"] is None and doc["events"] == []
    assert doc["warnings"][0].startswith("No drilling or sliding in this log: no stick-slip verdict")
    assert any(c.startswith(HELD_TORQUE) for c in doc["consequences"])
    assert any(c.startswith("The paper string") for c in doc["consequences"])
    assert any("beyond 1e+06 N·m (beyond any rig's: spikes) set missing" in w for w in doc["warnings"])
    assert doc["reason_fraction"]["verdict"] == 0.0


def test_spikes_in_one_piece_are_judged_by_the_whole_channel(tmp_path):
    """Spikes on 0.5 % of the log, all in its last piece (10 % of that piece): set missing as
    the whole read sets them, not kept for the piece's share; a channel beyond the limit
    throughout (a unit three orders off) is kept as read once the whole channel is seen."""
    from drillscope.io.formats import reader_for

    log = _sample()
    torque = log["surface_torque"].copy()
    torque[-150::10] = 3.0e7  # 15 of 3,001 samples, in the last 150
    path = _write_csv(tmp_path / "late.csv", log, torque)
    whole = drillscope.read_log(path)
    pieces = reader_for(path).chunks(path, rows=150)
    values = np.concatenate([p.values["surface_torque"] for p in pieces])
    assert np.array_equal(np.isnan(values), np.isnan(whole["surface_torque"])) and np.isnan(values[-150::10]).all()
    assert pieces.beyond == {"surface_torque": 15} and pieces.kept_as_read() == frozenset()
    off = _write_csv(tmp_path / "off.csv", log, log["surface_torque"] * 1000.0)  # N·m written as kN·m
    pieces = reader_for(off).chunks(off, rows=150)
    assert np.isnan(np.concatenate([p.values["surface_torque"] for p in pieces])).all()  # the first pass: provisional
    assert pieces.keep_beyond == {"surface_torque"}  # what analyze_chunked then reads again, kept
    kept = np.concatenate([p.values["surface_torque"] for p in pieces])
    assert np.array_equal(kept, drillscope.read_log(off)["surface_torque"]) and pieces.beyond == {}


def test_a_channel_beyond_the_limit_throughout_reads_alike_in_chunks(tmp_path):
    log = _sample()
    path = _write_csv(tmp_path / "off.csv", log, log["surface_torque"] * 1000.0)
    docs = []
    for chunk in ("off", "120"):
        assert main(["analyze", str(path), "-o", str(tmp_path / chunk), "--chunk", chunk, "--viewer", "none",
                     "--no-report", "-q"]) == 0
        docs.append(read_summary(tmp_path / chunk))
    implausible = [[w for w in d["warnings"] if "implausible" in w] for d in docs]
    assert implausible[0] and implausible[0] == implausible[1]  # the unit warning, not a dead channel
    assert not any("beyond any rig" in w for d in docs for w in d["warnings"])
    assert docs[0]["withheld"]["reason"] == docs[1]["withheld"]["reason"] == "input"
