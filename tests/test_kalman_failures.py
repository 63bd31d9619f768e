"""A short, stiff string sampled slowly: the discretisation doubles finer steps instead of
overflowing, and the estimator runs (issue 16)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillscope.errors import ParameterError
from drillscope.estimation.discretize import MAX_NORM_STEP, discretize
from drillscope.estimation.estimator import estimate
from drillscope.estimation.kalman import steady_state
from drillscope.estimation.statespace import state_model
from drillscope.io.log import Channel, Log
from drillscope.string.params import PAPER_STRING


def _short_string(scale: float):
    """The paper's string shortened ``scale`` times: inertias times ``scale``, stiffnesses over it."""
    s = PAPER_STRING
    return s.updated(Jp=s.Jp * scale, Jc=s.Jc * scale, Jb=s.Jb * scale,
                     kp=s.kp / scale, kc=s.kc / scale, kb=s.kb / scale)


def test_doubled_discretisation_equals_the_direct_one():
    sm = state_model(PAPER_STRING, "chain", angle=False)
    Qc = sm.noise_intensity(1e3, 1.0)
    h = 4 * MAX_NORM_STEP / float(np.abs(sm.A).sum(axis=0).max())  # two doublings
    direct = discretize(sm.A, sm.B, Qc, [h / 4])
    doubled = discretize(sm.A, sm.B, Qc, [h])
    A4 = np.linalg.matrix_power(direct.Ad[0], 4)
    # exact algebra: agreement to rounding of a few matrix products
    np.testing.assert_allclose(doubled.Ad[0], A4, rtol=1e-9, atol=1e-12)
    Q = direct.Qd[0]
    for _ in range(2):  # Q_2h = A_h Q_h A_hᵀ + Q_h
        a = direct.Ad[0] if _ == 0 else direct.Ad[0] @ direct.Ad[0]
        Q = a @ Q @ a.T + Q
    np.testing.assert_allclose(doubled.Qd[0], Q, rtol=1e-9, atol=1e-12 * np.abs(Q).max())


@pytest.mark.parametrize("scale, step", [(0.005, 1.0), (0.02, 5.0)])
def test_short_stiff_string_at_slow_steps_is_estimated(scale, step):
    # these failed with "LinAlgError: Failed to find a finite solution" before the doubling
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 300.0, step)
    log = Log(time=t, channels={
        "surface_speed": Channel(10 + 0.05 * rng.normal(size=t.size), "rad/s", "speed", "rad/s"),
        "surface_torque": Channel(2e4 + 500 * rng.normal(size=t.size), "N·m", "torque", "N·m")})
    est = estimate(log, _short_string(scale))
    assert np.isfinite(est["bit_speed"]).all() and np.isfinite(est["bit_speed_std"]).all()


def test_riccati_failure_is_one_sentence():
    n = 2
    with pytest.raises(ParameterError, match="Riccati") as info:
        steady_state(np.full((n, n), np.nan), np.eye(n), np.array([0]), np.array([1.0]))
    assert str(info.value).endswith(".") and "\n" not in str(info.value)


def test_an_ill_conditioned_geometry_is_refused_in_one_sentence(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """A string whose top section is a tube of wall 5 µm (found in review, issue 27): the
    smoother's steady covariance sum diverged (numpy's overflow warning on stderr, negative
    variances in the table, exit 0); now one sentence, exit 2."""
    from drillscope.cli import main

    path = tmp_path / "thin.toml"
    path.write_text('[rig]\ntop_drive_inertia = 2900.0\n[mud]\ndensity = 1.0\n[bit]\ndiameter = 0.2159\n'
                    '[[section]]\nlength = 230.0\nod = 0.1715\nid = 0.0714\n'
                    '[[section]]\nlength = 1000\nod = 0.127\nid = 0.1086\n'
                    '[[section]]\nod = 0.127\nid = 0.12699\n', encoding="utf-8")
    log = Path(__file__).resolve().parents[1] / "sample_logs" / "stick_slip.mcap"
    code = main(["analyze", str(log), "--string", str(path), "--depth", "1500", "--out", str(tmp_path / "out"),
                 "--viewer", "none", "--no-report", "-q"])
    err = capsys.readouterr().err
    assert code == 2 and "stick_slip.mcap: the estimator's smoother has no steady state for this string" in err, err
    assert "RuntimeWarning" not in err and "Traceback" not in err
