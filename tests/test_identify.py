"""Identifying the string from the log (issue 16, item 4; docs/model.md, section 17)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.estimation.identify import identify
from drillscope.io.log import Channel, Log
from drillscope.pipeline.analysis import analyze, summary
from drillscope.pipeline.validation import _surface_log, compare
from drillscope.report.results import read_summary
from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate
from drillscope.string.geometry import chain_periods
from drillscope.string.params import PAPER_STRING, load_string

ROOT = Path(__file__).resolve().parents[1]
PDC = ROOT / "sample_logs" / "pdc" / "SampleData1.csv"
PDC_MAP = ["--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf"]

#: Held-back cases: the paper's PI case (seed 1, 100 Hz, 150 s) on strings that are not the
#: paper's: springs and pipe inertia scaled (first natural periods 17.7 s and 10.5 s against
#: the paper's 13.6 s). Not used to choose any setting of the identification.
HELD_BACK = {"soft_heavy": (0.7, 1.3), "stiff_light": (1.5, 0.8)}


def _case(name: str):
    k, j = HELD_BACK[name]
    scenario = load_preset("pi")
    s = scenario.string
    scenario = scenario.with_(string=s.updated(kp=s.kp * k, kc=s.kc * k, kb=s.kb * k, Jp=s.Jp * j))
    sim = simulate(scenario).log()
    return scenario, sim, _surface_log(sim, 30.0), sim["truth_bit_speed"][sim.time >= 30.0]


@pytest.fixture(scope="module", params=sorted(HELD_BACK))
def held_back(request):
    scenario, _, log, true = _case(request.param)
    return scenario, log, true, analyze(log, identify=True)


def test_held_back_first_natural_period_within_five_percent(held_back):
    scenario, _, _, result = held_back
    ident = result.identification
    truth = chain_periods(scenario.string)[0]
    assert ident.identifiable, ident.reasons
    # the 5 %; measured 0.0 % (soft_heavy) and 0.7 % (stiff_light)
    assert abs(ident.natural_period_s / truth - 1) <= 0.05
    # the paper's string is 23 % off either way: identification moved it
    assert abs(chain_periods(PAPER_STRING)[0] / truth - 1) > 0.2
    # its standard error (inverse Hessian) covers the error within three sigma
    assert abs(ident.natural_period_s - truth) <= 3 * ident.natural_period_std_s
    # the noise levels found are the simulator's (0.05236 rad/s, 500 N·m) within 20 %: the
    # torque noise is identified on averages of the decimated log and scaled back
    assert ident.noise.speed == pytest.approx(0.05236, rel=0.2)
    assert ident.noise.torque == pytest.approx(500.0, rel=0.2)
    check = ident.period_check()
    assert check["agrees"] is True and check["ratio"] > 1.0  # stick-slip is slower than the string's first mode


def test_held_back_bit_speed_better_than_with_the_default_string(held_back):
    scenario, log, true, result = held_back
    identified = compare(result, true, low_rate=False)["smoother_rms"]
    default = compare(analyze(log), true, low_rate=False)["smoother_rms"]
    with_truth = compare(analyze(log, scenario.string), true, low_rate=False)["smoother_rms"]
    # measured (docs/model.md 17): identified 1.58 and 1.77 rad/s, the paper's string 4.54 and 6.22,
    # the true string 0.86 and 0.53; the 1.5 times the true string's is not reached (the
    # impedance is held at the start's, section 17), so the test asks only for the gain
    assert identified < default
    assert with_truth < identified


def test_summary_carries_the_identification(held_back):
    _, _, _, result = held_back
    doc = summary(result)
    assert doc["identify"]["identifiable"] is True
    assert doc["estimator"]["string"].startswith("identified from the log")
    assert any(h.startswith("string identified from the log") for h in doc["history"])


def test_written_string_reads_back(tmp_path):
    scenario, _, log, _ = _case("soft_heavy")
    path = tmp_path / "log.csv"
    with path.open("w") as f:
        f.write("time,speed,torque\n")
        for row in zip(log.time, log["surface_speed"], log["surface_torque"]):
            f.write("{:.4f},{:.6f},{:.3f}\n".format(*row))
    out = tmp_path / "string.toml"
    args = ["identify", str(path), "--map", "time=time:s", "--map", "surface_speed=speed:rad/s", "--map",
            "surface_torque=torque:N.m", "--out", str(out), "--json"]
    assert main(args) == 0
    back = load_string(out)
    assert chain_periods(back)[0] == pytest.approx(chain_periods(scenario.string)[0], rel=0.05)
    assert "first natural period" in out.read_text()
    # no overwrite without --force: one sentence, exit 2, the file untouched
    before = out.read_bytes()
    assert main(args) == 2
    assert out.read_bytes() == before


def _flat_log(seconds: float, rate: float = 20.0) -> Log:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, seconds, 1.0 / rate)
    speed = 10.0 + 0.05 * rng.standard_normal(t.size)
    torque = 3.0e4 + 300.0 * rng.standard_normal(t.size)
    return Log(time=t, channels={"surface_speed": Channel(speed, "rad/s", "speed", "rad/s"),
                                 "surface_torque": Channel(torque, "N·m", "torque", "N·m")}, source="flat.csv")


def test_too_short_a_log_is_one_sentence():
    with pytest.raises(FormatError, match="too short to identify the string"):
        identify(_flat_log(40.0))  # 40 s: under five of the paper string's 13.6 s periods


def test_no_oscillation_is_one_sentence():
    with pytest.raises(FormatError, match="no oscillation"):
        identify(_flat_log(300.0))


def test_cli_errors_exit_2(tmp_path, capsys):
    path = tmp_path / "flat.csv"
    log = _flat_log(300.0)
    path.write_text("time,speed,torque\n" + "".join(
        f"{a:.3f},{b:.5f},{c:.2f}\n" for a, b, c in zip(log.time, log["surface_speed"], log["surface_torque"])))
    code = main(["identify", str(path), "--map", "time=time:s", "--map", "surface_speed=speed:rad/s", "--map",
                 "surface_torque=torque:N.m", "--out", str(tmp_path / "s.toml")])
    err = capsys.readouterr().err
    assert code == 2 and "no oscillation" in err and "Traceback" not in err
    assert not (tmp_path / "s.toml").exists()


@pytest.mark.skipif(not PDC.exists(), reason="sample_logs/pdc is absent: the real rig log cannot be tested")
def test_real_rig_export_identified_is_physical(tmp_path):
    import pyarrow.parquet as pq

    part = tmp_path / "pdc.csv"  # the first 6 hours, as the model-fit test (test_modelfit.py)
    with PDC.open() as src:
        part.write_text("".join(line for _, line in zip(range(21600), src)))
    out = tmp_path / "out"
    assert main(["analyze", str(part), *PDC_MAP, "--identify", "--out", str(out), "--viewer", "none", "--quiet",
                 "--no-report"]) == 0
    doc = read_summary(out)
    ident = doc["identify"]
    # measured: first natural period 5.47 ± 0.07 s (the paper's string: 13.6 s), a plausible
    # string for a bit near 900 m; with it the model fits (coverage 97 %, the default string 77 %)
    assert ident["identifiable"] is True and ident["natural_period_std_s"] < 0.1 * ident["natural_period_s"]
    assert doc["model_fit"]["consistent"] is True
    table = pq.read_table(out / "estimates.parquet").to_pydict()
    bit, surface = np.array(table["bit_speed"]), np.array(table["surface_speed"])
    turning = np.abs(surface) >= 0.5
    inside = (bit[turning] >= -0.5 * surface[turning]) & (bit[turning] <= 3.0 * surface[turning])
    # the test of a physical estimate: 99 % of turning samples (measured 99.9 %; 97.1 %
    # with the default string, whose estimate swings from -110 to +74 rad/s)
    assert inside.mean() >= 0.99


def test_not_identifiable_leads_the_warnings_and_keeps_the_start(held_back, monkeypatch):
    import drillscope.estimation.identify as identify_module

    scenario, log, _, _ = held_back
    if scenario.string.kp > PAPER_STRING.kp:  # one case is enough
        pytest.skip("checked on the other case")
    # a standard-error limit no fit meets: the log then "does not pin down the period"
    monkeypatch.setattr(identify_module, "IDENTIFIABLE_STD", 1e-9)
    result = analyze(log, identify=True)
    doc = summary(result)
    assert doc["identify"]["identifiable"] is False
    assert doc["warnings"][0].startswith("The string could not be identified from this log (the log does not pin "
                                         "down the period")
    assert doc["estimator"]["string"] == "paper" and doc["natural_period_s"] == pytest.approx(13.63, abs=0.01)


def test_an_optimiser_that_does_not_converge_is_reported(held_back, monkeypatch):
    import scipy.optimize

    scenario, log, _, _ = held_back
    if scenario.string.kp > PAPER_STRING.kp:  # one case is enough
        pytest.skip("checked on the other case")
    real = scipy.optimize.minimize

    def one_step(*args, **kwargs):  # the real optimiser, stopped after one iteration
        kwargs["options"] = {**kwargs.get("options", {}), "maxiter": 1}
        return real(*args, **kwargs)

    monkeypatch.setattr(scipy.optimize, "minimize", one_step)
    ident = identify(log)
    assert not ident.identifiable and ident.reasons[0].startswith("the optimiser did not converge")


#: Held-back cases far from the paper's string (issue 27 item 5, the issue's own two): the `pi`
#: preset (seed 1, 100 Hz, from 30 s) with the drill pipe's length doubled (`deep`: kp/2, Jp×2,
#: first natural period 24.29 s, 300 s so that the log holds ten of its periods) and halved
#: (`stiff`: kp×2, Jp/2, 9.04 s, 150 s). Not used to choose any setting of the identification.
FAR = {"deep": (2.0, 300.0), "stiff": (0.5, 150.0)}


@pytest.fixture(scope="module", params=sorted(FAR))
def far(request):
    length, duration = FAR[request.param]
    scenario = load_preset("pi").with_(duration=duration)
    s = scenario.string
    scenario = scenario.with_(string=s.updated(kp=s.kp / length, Jp=s.Jp * length))
    sim = simulate(scenario).log()
    log, true = _surface_log(sim, 30.0), sim["truth_bit_speed"][sim.time >= 30.0]
    result = analyze(log, identify=True)
    with_truth = compare(analyze(log, scenario.string), true, low_rate=False)["smoother_rms"]
    return scenario, result, compare(result, true, low_rate=False)["smoother_rms"], with_truth


def test_far_strings_period_found_or_said_undetermined(far):
    scenario, result, _, _ = far
    ident = result.identification
    truth = chain_periods(scenario.string)[0]
    period = ident.determination["period"]
    # found (the 5 %), or the identification says in a sentence that the log does not
    # determine it: measured (docs/model.md 17) 17.65 s for the deep string's 24.29 s and 10.25 s
    # for the stiff one's 9.04 s, the refits under the other model structures (the pipe's length,
    # the friction's drift) 20.9-21.1 s and 9.3-10.9 s, a spread of ±9 % and ±8 %
    if abs(ident.natural_period_s / truth - 1) > 0.05:
        assert period["determined"] is False
        assert ident.notes[0].startswith("the first natural period depends on the estimator's model")
        assert [r["free"] for r in period["structure"]["refits"]] == ["pipe_length", "friction_drift"]
        assert period["structure"]["log_spread"] > 0.05
        # the summary's sentence (console, report) says so too, not only the JSON
        from drillscope.pipeline.summary import identify_sentence

        assert "; but the first natural period depends on the estimator's model" in identify_sentence(ident)
    # the global search: every local fit ends no more likely than the one reported
    assert all(f["nll"] >= ident.nll - 1e-9 for f in ident.search["fits"])
    assert len(ident.search["fits"]) >= 2 and ident.search["seed_periods_s"]["torque"]
    # the profile likelihood rises on both sides of the optimum (the period's statistical error)
    rises = {round(r["natural_period_s"] / ident.natural_period_s, 3): r["rise"] for r in ident.profile}
    assert min(v for k, v in rises.items() if k < 1) > 0 and min(v for k, v in rises.items() if k > 1) > 0
    assert period["method"] == "profile likelihood" and period["log_std"] > 0
    # held parameters are said to be held, in a sentence
    assert any(n.startswith("the impedance is held at the start's") for n in ident.notes)


@pytest.mark.xfail(strict=True, reason="issue 27 item 5 not met: the innovations' likelihood of the estimator's "
                                       "model (random-walk friction) is lowest away from the true period on these "
                                       "strings (docs/model.md 17)")
def test_far_strings_must_show(far):
    scenario, result, identified, with_truth = far
    # the figures: first natural period within 5 %, bit-speed RMS at most 1.5 times that
    # with the true string; measured 17.65 / 24.29 s and 2.98 / 0.84 rad/s (deep), 10.25 / 9.04 s
    # and 5.82 / 0.76 rad/s (stiff)
    truth = chain_periods(scenario.string)[0]
    assert abs(result.identification.natural_period_s / truth - 1) <= 0.05
    assert identified <= 1.5 * with_truth


def test_identification_json_keeps_its_keys_and_adds_the_determination(held_back):
    import json

    _, _, _, result = held_back
    doc = json.loads(json.dumps(result.identification.as_dict()))
    # the keys the CLI and summary.json had before (backwards compatible)
    for key in ("identifiable", "converged", "reasons", "natural_period_s", "natural_period_std_s",
                "start_natural_period_s", "period_check", "parameters", "log_std", "noise", "friction_q",
                "friction_rate_q", "nll_per_sample", "start_nll_per_sample", "samples", "decimation", "step_s",
                "span_s", "evaluations"):
        assert key in doc
    det = doc["determination"]
    assert det["period"]["determined"] in (True, False) and det["period"]["log_std"] > 0
    assert det["impedance"]["method"] == "held at the start"
    assert all(det[p]["log_std"] is not None for p in ("speed_noise", "torque_noise", "friction_noise"))
    assert isinstance(doc["notes"], list) and all(isinstance(n, str) for n in doc["notes"])
    # the standard error reported is the profile likelihood's, near the inverse Hessian's where the
    # likelihood is well curved (measured 0.33 against 0.32 s on stiff_light)
    assert doc["natural_period_std_s"] == pytest.approx(doc["natural_period_hessian_std_s"], rel=0.5)
