"""Advice tried on a well it has not seen (issue 29's last must-show): the independent
distributed-string model of tests/distributed_string.py (its own wave equation, damping,
exponential bit law and PI), logged with a WOB channel as a rig's would be, analysed with
its geometry and ``--states drilling --advise``; each advised stand's advice is then applied
in that model (the whole well re-run at the advised top-drive speed and weight on bit) and
the true bit speed over the stand's drilling is classified."""

from __future__ import annotations

import math
from functools import lru_cache

import distributed_string as ds
import numpy as np
import pytest

from drillscope.cli import main
from drillscope.detect.metrics import classify_bit_speed
from drillscope.pipeline.advice import ADVISED, DECAYS
from drillscope.report.results import read_summary


@pytest.fixture(scope="module", params=["wob", "no_wob"])
def trial(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The analysed and advised log, with its WOB column, and without one (as the model's own
    log is: the simulated weight is then the one the bit's torque shows, and only the speed
    or a controller is advised)."""
    tmp = tmp_path_factory.mktemp("advice_distributed")
    log, geometry, out = tmp / "distributed.csv", tmp / "geometry.toml", tmp / "out"
    log.write_text(ds.field_csv(ds.simulate(), wob=request.param == "wob"), encoding="utf-8")
    geometry.write_text(ds.geometry_toml(), encoding="utf-8")
    assert main(["analyze", str(log), "--string", str(geometry), "--states", "drilling", "--advise", "--jobs", "2",
                 "--out", str(out), "--no-report", "--viewer", "none", "--quiet"]) == 0
    return read_summary(out)


@lru_cache(maxsize=4)
def _applied(setpoint: float, wob: float) -> dict[str, np.ndarray]:
    return ds.simulate(setpoint=setpoint, wob=wob)


def _truth(columns: dict[str, np.ndarray], stand: dict) -> dict:
    """The model's true bit speed over the second half of the stand's drilling, as one window
    (as the advice's runs and the other wells' truth are classified: the bit set down on bottom
    at a new speed sticks for 20 to 40 s before it settles, 1.01 over the whole of the last
    stand at 150 rpm, 0.002 over its second half)."""
    t = columns["time"]
    drilling = np.flatnonzero((t >= stand["t_start"]) & (t < stand["t_end"]) & (columns["phase"] == 0))
    keep = drilling[drilling.size // 2:]
    return classify_bit_speed(t[keep], columns["true_bit_speed"][keep])


def test_advice_removes_the_stick_slip_on_an_unseen_string(trial: dict) -> None:
    """Every stick-slip stand the log shows stick-slips in the model's truth too; at least 90 %
    of the advised stands then drill mild or none in the model at the advised point (a
    damping controller cannot be applied in it: such advice would count as not removing the
    stick-slip). Measured: the four stands severe in the truth (SSI 1.08 to 1.22 over their
    second halves), all four advised (measured: 145, 150, 200 and 200 rpm at the logged WOB; at
    least three required), after which
    the model drills at SSI 0.0001 to 0.0005. Before the law's decay was refitted and the
    calibration held past the onset, stands 1 and 2 had no advice; before the advice kept a
    grid step past the onset, stand 1's 121 rpm left it at SSI 1.07 in the model."""
    considered = [s for s in trial["stands"] if s.get("advice")]
    advised = [s for s in considered if s["advice"]["reason"] is None]
    assert len(considered) == 4 and len(advised) >= 3, trial["advice"]["without_advice"]
    logged = ds.simulate()
    for stand in considered:
        assert _truth(logged, stand)["severity"] not in ADVISED
    calm = []
    for stand in advised:
        a = stand["advice"]
        if a["controller"]:
            calm.append(False)
            continue
        # the change, on the model's own WOB (none where no WOB was logged)
        wob = ds.FRICTION[0] * (a["wob_advised_n"] / a["wob_logged_n"] if a["wob_logged_n"] else 1.0)
        calm.append(_truth(_applied(a["rpm_advised"] * math.pi / 30, wob), stand)["severity"] in ADVISED)
    assert np.mean(calm) >= 0.9, calm


def test_prediction_there_matches_the_observed_class(trial: dict) -> None:
    """The predicted class at the logged point equals the observed one for at least 90 % of
    the stands (measured: 4 of 4, severe), the bit's law refitted where the paper's decay does
    not reproduce the stand (measured: stands 1 and 3 with ``α2`` 3, half the paper's; the
    model's bit is exponential with a 60 % static excess, docs/model.md 20)."""
    predicted = [s["advice"] for s in trial["stands"] if s.get("advice") and s["advice"]["class_predicted_logged"]]
    assert len(predicted) == 4
    assert np.mean([a["class_predicted_logged"] == a["class_observed"] for a in predicted]) >= 0.9
    decays = [a["friction"]["alpha2"] / 6.0 for a in predicted]
    assert all(any(math.isclose(d, k) for k in DECAYS) for d in decays) and min(decays) < 1.0  # a slower one used


def test_the_log_carries_the_wob() -> None:
    """The model's WOB column is the bit's weight while it drills and zero off bottom."""
    columns = ds.simulate()
    rows = ds.field_csv(columns, wob=True).splitlines()
    assert rows[0].endswith(",WOB [kN]")
    wob = np.array([float(r.rsplit(",", 1)[1]) for r in rows[1:]])
    drilling = columns["phase"] == 0
    assert np.all(wob[drilling] == ds.FRICTION[0] / 1e3) and np.all(wob[~drilling] == 0.0)
