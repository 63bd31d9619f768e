"""Reduced model (eqs 17-26) and the paper's LQG design (eqs 27-32)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drillscope.cli import main
from drillscope.string.design import design
from drillscope.string.params import PAPER_STRING
from drillscope.string.reduced import reduced_model

PAPER_K = np.array([212.3, -12.3, 1141.5, 196.9])  # eq (32)


def test_reduced_model_derived_from_string():
    m = reduced_model(PAPER_STRING)
    assert m.J1 == 930.0 + 2122.0 and m.J2 == 549.0 + 370.0
    assert m.kT == pytest.approx(289.27, abs=0.005)  # NOTES: kT = 289.27 N·m/rad
    assert m.cT == pytest.approx(23.14, abs=0.005)
    # derived, not typed: a change of kp moves kT by the series rule
    m2 = reduced_model(PAPER_STRING.updated(kp=1400.0))
    assert 1 / m2.kT == pytest.approx(1 / 1400 + 1 / 1080 + 1 / 907)
    assert m.A0.shape == (5, 5) and np.allclose(m.A0[:4, 4], m.B_dm.ravel())
    assert np.allclose(m.A_m[2], [-m.kT / m.J1, m.kT / m.J1, -m.cT / m.J1, m.cT / m.J1])


def test_eq32_lqr_gains_and_rank_tests():
    d = design(reduced_model(PAPER_STRING))
    # eq (32) within 0.2 per gain (the paper rounds; NOTES: 212.26, -12.26, 1141.52, 196.78)
    assert np.all(np.abs(d.K - PAPER_K) < 0.2)
    assert d.controllable and d.observable
    assert np.all(d.controller_poles.real < 0)


def test_kalman_poles_as_notes():
    d = design(reduced_model(PAPER_STRING))
    expected = np.array([-0.20 + 0.83j, -0.20 - 0.83j, -0.59, -0.51 + 0.44j, -0.51 - 0.44j])
    got = np.sort_complex(d.estimator_poles)
    assert np.allclose(got, np.sort_complex(expected), atol=0.01)  # NOTES give two decimals
    assert d.L.shape == (5, 2)


def test_design_cli_json(capsys):
    assert main(["design", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert np.all(np.abs(np.array(doc["lqr"]["K"]) - PAPER_K) < 0.2)
    assert doc["kalman"]["observable"] is True and len(doc["kalman"]["L"]) == 5


def test_design_cli_text(capsys):
    assert main(["design"]) == 0
    out = capsys.readouterr().out
    assert "K = [ 212.26  -12.26 1141.52  196.78]" in out and "observable" in out
