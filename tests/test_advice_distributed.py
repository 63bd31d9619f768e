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
from drillscope.pipeline.advice import ADVISED
from drillscope.report.results import read_summary


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("advice_distributed")
    log, geometry, out = tmp / "distributed.csv", tmp / "geometry.toml", tmp / "out"
    log.write_text(ds.field_csv(ds.simulate(), wob=True), encoding="utf-8")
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
    second halves); stands 3 and 4 advised 200 and 150 rpm at the logged WOB, after which the
    model drills at SSI 0.001 and 0.002."""
    considered = [s for s in trial["stands"] if s.get("advice")]
    advised = [s for s in considered if s["advice"]["reason"] is None]
    assert len(considered) == 4 and len(advised) >= 2, trial["advice"]["without_advice"]
    logged = ds.simulate()
    for stand in considered:
        assert _truth(logged, stand)["severity"] not in ADVISED
    calm = []
    for stand in advised:
        a = stand["advice"]
        if a["controller"]:
            calm.append(False)
            continue
        calm.append(_truth(_applied(a["rpm_advised"] * math.pi / 30, a["wob_advised_n"]), stand)["severity"]
                    in ADVISED)
    assert np.mean(calm) >= 0.9, calm


def test_stands_the_model_does_not_reproduce_say_so(trial: dict) -> None:
    """The stands without advice there are those whose prediction at the logged point the
    paper's law (its Stribeck factor refitted) cannot bring to the log's class: the model's
    bit is ``μc + (μs − μc)·exp(−ω/ωs)`` with a static excess of 60 % and a slow decay, which
    the law reaches only past a cliff (measured: stands 1 and 2, predicted none at SSI 0.04
    where the log shows severe at 1.07 and 1.14). Each says so, and carries no advice numbers;
    what would move them is a fit of the law's decay (``α2``) as well (docs/model.md 20)."""
    refused = [s["advice"] for s in trial["stands"] if s.get("advice") and s["advice"]["reason"] is not None]
    for a in refused:
        assert a["reason"].startswith("The simulator predicts") and "so its string and bit do not reproduce" in \
            a["reason"]
        assert a["rpm_advised"] is None and a["wob_advised_n"] is None and a["controller"] is None


def test_the_log_carries_the_wob() -> None:
    """The model's WOB column is the bit's weight while it drills and zero off bottom."""
    columns = ds.simulate()
    rows = ds.field_csv(columns, wob=True).splitlines()
    assert rows[0].endswith(",WOB [kN]")
    wob = np.array([float(r.rsplit(",", 1)[1]) for r in rows[1:]])
    drilling = columns["phase"] == 0
    assert np.all(wob[drilling] == ds.FRICTION[0] / 1e3) and np.all(wob[~drilling] == 0.0)
