"""Edge cases of the analysis found in review: odd logs and odd options."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, preset_simulation

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.estimation.estimator import estimate
from drillscope.estimation.sensornoise import noise_std
from drillscope.io.log import Channel, Log
from drillscope.pipeline.analysis import analyze

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def _log(channels, t=None, gaps=None):  # type: ignore[no-untyped-def]
    sim = preset_simulation("pi").log()
    t = sim.time if t is None else t
    log = Log(time=t, source="edge",
              channels={r: Channel(np.asarray(v, float), "", "", "") for r, v in channels.items()})
    log.gaps = gaps or []
    return log


@pytest.fixture(scope="module")
def pi():  # type: ignore[no-untyped-def]
    return preset_simulation("pi").log()


def test_missing_downhole_sample_is_left_out(pi):  # type: ignore[no-untyped-def]
    down = pi["truth_bit_speed"].copy()
    down[3000] = np.nan
    a = analyze(_log({"surface_speed": pi["surface_speed"], "surface_torque": pi["surface_torque"],
                      "downhole_speed": down}))
    assert a.bit_speed_source == "downhole_speed"
    assert all(w["ssi"] is None or np.isfinite(w["ssi"]) for w in a.detection.windows)
    assert a.detection.overall["severity"] == "severe"


def test_a_string_turning_backwards_is_classified_like_forwards(pi):  # type: ignore[no-untyped-def]
    fwd = analyze(_log({"surface_speed": pi["surface_speed"], "surface_torque": pi["surface_torque"]}))
    back = analyze(_log({"surface_speed": -pi["surface_speed"], "surface_torque": -pi["surface_torque"]}))
    assert [w["severity"] for w in back.detection.windows] == [w["severity"] for w in fwd.detection.windows]
    assert back.detection.overall["ssi"] == pytest.approx(fwd.detection.overall["ssi"], rel=1e-6)


def test_a_channel_without_any_valid_sample_is_an_error(pi):  # type: ignore[no-untyped-def]
    with pytest.raises(FormatError, match="the surface_torque channel has no valid sample"):
        estimate(_log({"surface_speed": pi["surface_speed"], "surface_torque": np.full(len(pi), np.nan)}))


def test_missing_speed_is_not_a_stop_and_short_dropouts_are_not_gaps(pi):  # type: ignore[no-untyped-def]
    speed = pi["surface_speed"].copy()
    speed[8000:8400] = np.nan  # 4 s without speed, under the 5 s restart gap: predicted through
    t = pi.time.copy()
    keep = np.ones(t.size, bool)
    keep[11000:11004] = False  # a 0.05 s dropout: a gap for the reader, predicted through
    log = _log({"surface_speed": speed[keep], "surface_torque": pi["surface_torque"][keep]}, t=t[keep],
               gaps=[(float(t[10999]), float(t[11004]))])
    labels = [w["severity"] for w in analyze(log).detection.windows]
    assert "stopped" not in labels and "gap" not in labels, labels


def test_period_is_not_doubled_by_the_causal_filter(tmp_path, capsys):  # type: ignore[no-untyped-def]
    assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "--causal", "--out", str(tmp_path / "o"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["period_s"] == pytest.approx(16.3, rel=0.03)


def test_wrapped_angle_with_a_missing_sample(pi):  # type: ignore[no-untyped-def]
    base = {"surface_speed": pi["surface_speed"], "surface_torque": pi["surface_torque"]}
    plain = estimate(_log({**base, "surface_angle": pi["surface_angle"]}))
    angle = np.mod(pi["surface_angle"], 2 * np.pi)
    angle[4000] = np.nan
    holed = estimate(_log({**base, "surface_angle": angle}))
    assert np.abs(holed["bit_speed"] - plain["bit_speed"]).max() < 0.5
    # a turning angle channel's noise is its noise, not its smallest step per sample
    assert noise_std(pi["surface_angle"], 2 * np.pi) == pytest.approx(0.001, rel=0.1)


@pytest.mark.parametrize("args", [["--window", "inf"], ["--window", "0.001"], ["--speed-noise", "inf"],
                                  ["--torque-noise", "1e300"]])
def test_impossible_options_exit_2(tmp_path, capsys, args):  # type: ignore[no-untyped-def]
    out = tmp_path / "o"
    assert main(["analyze", str(SAMPLES / "stick_slip.csv"), "--out", str(out), *args]) == 2
    assert_cli_error(capsys.readouterr().err)
    assert not out.exists()


def test_output_folder_safety(tmp_path, capsys, monkeypatch):  # type: ignore[no-untyped-def]
    log = str(SAMPLES / "stick_slip.csv")
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    assert main(["analyze", log, "--out", str(other), "--force", "-q"]) == 2  # not a drillscope result
    assert (other / "notes.txt").read_text() == "keep me"
    assert_cli_error(capsys.readouterr().err, other)
    monkeypatch.chdir(tmp_path)
    assert main(["analyze", log, "--out", ".", "--force", "-q"]) == 2  # the working folder
    (tmp_path / "afile").write_text("")
    assert main(["analyze", log, "--out", str(tmp_path / "afile" / "x"), "-q"]) == 2
    capsys.readouterr()
    old = os.umask(0o022)
    try:
        assert main(["analyze", log, "--out", "res", "-q"]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "res").stat().st_mode) == 0o755  # readable by the team


def test_validate_checks_its_output_before_simulating(tmp_path, capsys):  # type: ignore[no-untyped-def]
    assert main(["validate", "--out", str(tmp_path), "--force", "-q"]) == 2
    assert main(["validate", "--out", str(tmp_path / "missing" / "v.json"), "-q"]) == 2
    assert_cli_error(capsys.readouterr().err.splitlines()[-1])


def test_slowly_sampled_log_gets_a_longer_restart_gap(pi):  # type: ignore[no-untyped-def]
    step = 400  # every 4 s
    est = estimate(_log({"surface_speed": pi["surface_speed"][::step], "surface_torque": pi["surface_torque"][::step]},
                        t=pi.time[::step]))
    assert est.settings.restart_gap == pytest.approx(20.0) and est.counts["restarts"] == 0


def test_a_long_run_without_measurements_is_a_gap_not_a_prediction(pi):  # type: ignore[no-untyped-def]
    # a recorder writing nulls for 20 s (speed and torque): the filter must not predict
    # 20 s blind (its mean drifts to nonsense and its band explodes); the run is left
    # unestimated, the filter restarts after it, and the detector calls it a gap
    speed, torque = pi["surface_speed"].copy(), pi["surface_torque"].copy()
    blind = (pi.time >= 80.0) & (pi.time < 100.0)
    speed[blind] = np.nan
    torque[blind] = np.nan
    log = _log({"surface_speed": speed, "surface_torque": torque})
    est = estimate(log)
    assert np.isnan(est["bit_speed"][blind]).all() and np.isnan(est["friction_torque_std"][blind]).all()
    assert np.isfinite(est["bit_speed"][~blind]).all()
    assert est.counts["samples_unestimated"] == blind.sum() and est.counts["restarts"] == 1
    assert est.counts["speed_missing_predicted"] == 0
    assert est.blind == [(pytest.approx(79.99), pytest.approx(100.0))]
    assert any("left unestimated" in w for w in est.warnings)
    truth = pi["truth_bit_speed"]
    after = pi.time >= 110.0  # settled again ten seconds after the restart
    assert np.sqrt(np.mean((est["bit_speed"][after] - truth[after]) ** 2)) < 1.5
    det = analyze(log).detection
    assert any(w["severity"] == "gap" for w in det.windows if w["t_start"] < 100.0 and w["t_end"] > 80.0)
