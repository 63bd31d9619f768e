"""The hysteretic bit-friction law and its explicit branch rule."""

from __future__ import annotations

import numpy as np
import pytest

from drillscope.sim.friction import BAND_RULES, bit_torque, f_minus, f_plus
from drillscope.sim.model import pack_string
from drillscope.string.params import PAPER_STRING

P = pack_string(PAPER_STRING)
WR = PAPER_STRING.wob * PAPER_STRING.R
JB = PAPER_STRING.Jb
MEAN, LOWER, SLIDING = (BAND_RULES.index(r) for r in ("mean", "lower", "sliding"))


def test_f_plus_zero_at_rest_and_presliding_peak():
    # NOTES 4: f+(0) = 0 and "about 1.81 at about 0.41 rad/s", which is f+ at the peak of
    # its Stribeck term (a = 1/sqrt(6)); the maximum of the whole f+ is a little higher and
    # later: 1.868 at 0.559 rad/s, so the breakaway torque is 1.868·WOB·R = 64.1 kN·m.
    assert f_plus(0.0, P) == 0.0
    assert f_plus(1 / np.sqrt(6), P) == pytest.approx(1.816, abs=1e-3)
    a = np.linspace(0.01, 3.0, 29901)
    values = np.array([f_plus(x, P) for x in a])
    assert values.max() == pytest.approx(1.868, abs=1e-3)
    assert a[values.argmax()] == pytest.approx(0.559, abs=1e-3)


def test_f_minus_constants():
    # eq (12) at rest: 0.97 - (f + Δf - f2)/f2 = 0.97 - 0.36
    assert f_minus(0.0, 0.0, P) == pytest.approx(0.61)
    # fast: g -> 0, f- -> 0.97
    assert f_minus(100.0, 0.0, P) == pytest.approx(0.97, abs=1e-3)


def test_upper_branch_when_drive_exceeds_t_plus():
    w = 5.0
    t_plus = WR * f_plus(w, P)
    tb, tf = bit_torque(w, t_plus + 1000.0, WR, JB, P, MEAN)
    assert tb == tf == pytest.approx(t_plus)


def test_lower_branch_when_drive_below_t_minus():
    w = 5.0
    td = 0.5 * WR * f_minus(w, 0.0, P)
    tb, _ = bit_torque(w, td, WR, JB, P, MEAN)
    acc = (td - tb) / JB
    # self-consistent with the tau term of eq (14) at the resulting deceleration
    assert tb == pytest.approx(WR * f_minus(w, acc, P), rel=1e-6)
    assert acc < 0


@pytest.mark.parametrize("rule", BAND_RULES)
def test_band_rules(rule):
    w = 5.0
    t_plus, t_minus = WR * f_plus(w, P), WR * f_minus(w, 0.0, P)
    td = 0.5 * (t_plus + t_minus) + 0.1 * (t_plus - t_minus)
    tb, _ = bit_torque(w, td, WR, JB, P, BAND_RULES.index(rule))
    if rule == "sliding":
        assert tb == td  # speed held: Filippov sliding mode
    elif rule == "lower":
        assert tb == pytest.approx(t_minus, rel=1e-3)
    else:
        assert tb == pytest.approx(0.5 * (t_plus + t_minus), rel=1e-3)


def test_stick_rule_holds_bit_in_zero_velocity_band():
    # eq (15): |w| < Dv and branch friction >= |T_d| -> T_b = T_d (no acceleration)
    # a creeping bit pulled back by the string is caught by the lower branch (0.61·WR)
    for td in (-5000.0, -20000.0):
        tb, _ = bit_torque(5e-4, td, WR, JB, P, MEAN)
        assert tb == td
    assert bit_torque(0.0, 0.0, WR, JB, P, MEAN) == (0.0, 0.0)
    # beyond the lower-branch friction it slips
    tb, _ = bit_torque(5e-4, -30000.0, WR, JB, P, MEAN)
    assert tb != -30000.0
    # a drive at rest meets f+(0) = 0: the bit starts to creep (either way, odd symmetry)
    assert bit_torque(0.0, 1000.0, WR, JB, P, MEAN)[0] == 0.0
    assert bit_torque(0.0, -1000.0, WR, JB, P, MEAN)[0] == 0.0


def test_odd_in_speed():
    for w, td in ((3.0, 20000.0), (0.2, 40000.0), (8.0, 50000.0)):
        a = bit_torque(w, td, WR, JB, P, MEAN)
        b = bit_torque(-w, -td, WR, JB, P, MEAN)
        assert a[0] == pytest.approx(-b[0]) and a[1] == pytest.approx(-b[1])
