"""The high-fidelity model: energy, the Cartesian lateral form, the stick rule."""

from __future__ import annotations

import numpy as np
import pytest

from drillscope.sim.controllers import OpenLoop
from drillscope.sim.integrate import initial_state, integrate
from drillscope.sim.model import COUPLINGS, N_AUX, N_STATE, energy, pack_string, rhs
from drillscope.string.params import PAPER_STRING


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_energy_never_rises_without_torque_and_wob(coupling):
    """No motor torque, no WOB: kinetic + torsional + bending + wall energy only falls.

    The string starts wound and spinning, the collar near the wall and moving outward, so
    that wall contact, wall friction and whirl all take part. The integrator's error per
    1 ms output step is far below 1e-9 of the energy at rtol 1e-9; a rise larger than that
    would be energy the model creates (e.g. a wall friction pushing along the slip).
    """
    string = PAPER_STRING.updated(wob=0.0)
    s0 = initial_state(angles=(0.3, 0.2, 0.1, 0.0), speeds=(10.0, 12.0, 15.0, 20.0),
                       collar=(0.095, 0.0, 0.0, 0.5))
    tr = integrate(string, OpenLoop(0.0), 30.0, 1000.0, state0=s0, rtol=1e-9, coupling=coupling)
    e = energy(tr.states, string)
    r = np.hypot(tr.states[:, 8], tr.states[:, 9])
    assert (r > string.clearance).any()  # the wall was hit
    assert np.abs(tr.aux[:, 5]).max() > 0  # wall friction acted
    assert np.diff(e).max() < 1e-9 * e[0]
    assert e[-1] < 0.5 * e[0]


def test_wall_friction_is_dissipative():
    """F_θ opposes the slip velocity v = r·θ̇ + R·φ̇c (NOTES 5)."""
    p = pack_string(PAPER_STRING)
    c = OpenLoop(0.0).pack(PAPER_STRING)
    ds, aux = np.empty(N_STATE), np.empty(N_AUX)
    for wc, vy in ((10.0, 0.0), (-10.0, 0.0), (0.0, 3.0), (0.0, -3.0)):
        s = initial_state(speeds=(0, 0, wc, 0), collar=(0.105, 0.0, 0.0, vy))
        rhs(s, p, c, 0, 0, ds, aux)
        v = vy + PAPER_STRING.R * wc
        assert aux[4] < 0  # in contact, pushing inward
        assert aux[5] * v < 0


def test_wall_cannot_pull():
    p = pack_string(PAPER_STRING)
    c = OpenLoop(0.0).pack(PAPER_STRING)
    ds, aux = np.empty(N_STATE), np.empty(N_AUX)
    # barely in contact but leaving fast: the damper alone would pull the collar outward
    s = initial_state(collar=(0.100001, 0.0, -5.0, 0.0))
    rhs(s, p, c, 0, 0, ds, aux)
    assert aux[4] == 0.0


def test_collar_passes_through_centre_without_nan(pi_sim):
    """NOTES 2: from r = 0.03 m the collar crosses r = 0 within about 0.3 s; the polar form
    of eqs (5)-(6) would divide by zero there, the Cartesian form does not."""
    states = pi_sim.trajectory.states
    r = np.hypot(states[:, 8], states[:, 9])
    early = pi_sim.trajectory.t < 1.0
    assert r[early].min() < 2e-3
    assert np.isfinite(states).all()


def test_bit_held_exactly_in_stick():
    """T_d of eq (15) is the non-friction part of eq (7), so the held bit has φ̈b = 0 exactly."""
    p = pack_string(PAPER_STRING)
    c = OpenLoop(0.0).pack(PAPER_STRING)
    ds, aux = np.empty(N_STATE), np.empty(N_AUX)
    # bit at rest, string wound backwards by 5 kN·m: eq (15) holds it
    s = initial_state(angles=(0.0, 0.0, -5000.0 / PAPER_STRING.kb, 0.0), speeds=(0, 0, 0, 5e-4))
    rhs(s, p, c, 0, 0, ds, aux)
    assert ds[7] == 0.0
    assert aux[1] == pytest.approx(aux[3])  # T_b = T_d
