"""The compiled integrator and the closed loops: reference cases, convergence, scipy."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import after

from drillscope.detect.metrics import crossing_period
from drillscope.sim.integrate import integrate, integrate_reference
from drillscope.sim.scenario import load_preset


def _period_peak(t, states, t0=30.0):
    m = t >= t0
    return crossing_period(t[m], states[m, 7]), states[m, 7].max()


def test_pi_reference_case(pi_sim):
    """Fig. 7: the top drive holds 11.6 rad/s while the bit stick-slips (0 to 29 rad/s, ~15 s)."""
    t, wb = after(pi_sim, 30.0)
    assert wb.min() < 1.0
    assert 20.0 < wb.max() < 35.0
    assert 12.0 < crossing_period(t, wb) < 20.0
    wr = pi_sim.trajectory.states[pi_sim.trajectory.t >= 30.0, 4]
    assert np.all(np.abs(wr - 11.6) <= 0.15 * 11.6)
    torque = pi_sim.trajectory.aux[:, 0]
    assert torque.min() >= 0.0 and torque.max() <= 1e5  # motor torque clamp


def test_lqg_suppresses_stick_slip(lqg_sim):
    """Fig. 13: once the bit breaks free it never sticks again; from 100 s on it is within
    ±10 % of the set-point."""
    t, wb = lqg_sim.trajectory.t, lqg_sim.trajectory.states[:, 7]
    free = np.argmax(wb > 1.0)
    assert free > 0
    assert wb[free:].min() >= 1.0
    late = t >= 100.0
    assert np.all(np.abs(wb[late] - 11.6) <= 0.1 * 11.6)
    # the in-loop estimator sees only (φr, φ̇r); its bit-speed estimate tracks the truth
    # within 2 rad/s from 100 s on, with the small steady offset the reduced model leaves
    # (the paper's Figs 14-15 show the same kind of offset); measured 1.9 at 100 s, 0.22 at 150 s
    est = lqg_sim.trajectory.states[late, 17]
    assert np.abs(est - wb[late]).max() < 2.0
    assert abs(est[-1] - wb[late][-1]) < 0.5


def test_halving_tolerance_changes_little():
    """Convergence: halving rtol changes the period by < 0.5 % and the peak by < 2 %."""
    sc = load_preset("pi")
    a = integrate(sc.string, sc.controller, 150.0, rtol=sc.rtol)
    b = integrate(sc.string, sc.controller, 150.0, rtol=sc.rtol / 2)
    (pa, ka), (pb, kb) = _period_peak(a.t, a.states), _period_peak(b.t, b.states)
    assert abs(pa / pb - 1) < 0.005
    assert abs(ka / kb - 1) < 0.02


def test_same_as_solve_ivp_lsoda():
    """The same equations through scipy's LSODA (tight tolerance): period within 1 %,
    peak within 3 %."""
    sc = load_preset("pi")
    a = integrate(sc.string, sc.controller, 150.0)
    b = integrate_reference(sc.string, sc.controller, 150.0, method="LSODA", rtol=1e-8, atol=1e-8)
    (pa, ka), (pb, kb) = _period_peak(a.t, a.states), _period_peak(b.t, b.states)
    assert abs(pa / pb - 1) < 0.01
    assert abs(ka / kb - 1) < 0.03


def test_friction_rule_is_a_named_choice():
    """NOTES 3: the band rule decides how hard the model sticks. With the pi preset,
    'lower' gives a much smaller swing (measured 0.15 to 16.8 rad/s), 'sliding' a much
    larger one (0.16 to 50.8 rad/s) and 'mean' (default) the swing of Fig. 7 (0.09 to
    26.8 rad/s against the paper's 0 to 29)."""
    sc = load_preset("pi")
    runs = {rule: integrate(sc.string, sc.controller, 150.0, rule=rule) for rule in ("mean", "lower", "sliding")}
    late = runs["mean"].t >= 30.0
    bit = {rule: tr.states[late, 7] for rule, tr in runs.items()}
    assert bit["lower"].max() < 0.8 * bit["mean"].max()
    assert bit["sliding"].max() > 1.3 * bit["mean"].max()
    assert bit["mean"].min() < 1.0


def test_diverging_state_is_a_clear_error():
    from drillscope.errors import ScenarioError
    from drillscope.sim.integrate import initial_state

    sc = load_preset("pi")
    with pytest.raises(ScenarioError, match="the integration stopped near t = 0.000 s"):
        integrate(sc.string, sc.controller, 1.0, state0=initial_state(speeds=(1e300, 0, 0, 0)))


def test_output_rate_and_duration():
    sc = load_preset("pi")
    tr = integrate(sc.string, sc.controller, 2.5, 10.0)
    assert tr.t.shape == (26,) and tr.t[-1] == pytest.approx(2.5)
    fine = integrate(sc.string, sc.controller, 2.5, 100.0)
    assert np.allclose(fine.states[::10, 7], tr.states[:, 7], rtol=1e-4, atol=1e-6)


def test_runs_from_read_only_install(tmp_path):
    """A read-only copy of the package, with no usable home or XDG cache, still compiles
    and caches (in the temporary folder)."""
    import shutil

    import drillscope

    pkg = Path(drillscope.__file__).parent
    site = tmp_path / "site"
    shutil.copytree(pkg, site / "drillscope", ignore=shutil.ignore_patterns("__pycache__"))
    for path in sorted(site.rglob("*"), reverse=True):
        path.chmod(0o555 if path.is_dir() else 0o444)
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(site), HOME=str(blocker / "home"), XDG_CACHE_HOME=str(blocker / "cache"),
               TMPDIR=str(tmp), PYTHONDONTWRITEBYTECODE="1")
    code = (
        "from drillscope.sim.scenario import load_preset; from drillscope.sim.simulate import simulate;"
        "from drillscope._numba import cache_dir; import drillscope;"
        "sim = simulate(load_preset('pi').with_(duration=1.0));"
        "print(drillscope.__file__); print(cache_dir()); print(sim.trajectory.states[-1, 7])"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, cwd=tmp)
    assert out.returncode == 0, out.stderr
    file, cache, value = out.stdout.split()
    assert file.startswith(str(site)) and cache.startswith(str(tmp))
    assert list(Path(cache).rglob("*.nbi")), "nothing was cached"
    assert np.isfinite(float(value))
    for path in site.rglob("*"):
        path.chmod(0o755)
