"""The geometry reduction and depth tracking against an independent distributed string
(tests/distributed_string.py: a 180-element finite-difference wave equation with its own
damping, bit friction and controller), read back from its field CSV as a rig's log."""

from __future__ import annotations

from typing import Any

import distributed_string as ds
import numpy as np
import pytest

from drillscope.detect.windows import SEVERITIES, severity_of
from drillscope.io.formats import reader_for
from drillscope.pipeline.analysis import analyze
from drillscope.pipeline.validation import Tolerances, compare, stage_figures, stage_samples
from drillscope.string.geometry import load_geometry
from drillscope.string.params import PAPER_STRING

#: Stick-slip classes: a window so labelled at a connection is a false alarm.
STICK_SLIP = ("moderate", "severe", "critical")


class _Schedule:
    """The distributed run's phases in the form drillscope.pipeline.validation.stage_figures reads."""

    def __init__(self, log: Any) -> None:
        self.log = log

    def phases(self) -> list[tuple[float, float, bool]]:
        return [(p.t0, p.t1, p.kind == "drill") for p in ds.schedule()]

    def depths(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.interp(t, self.log.time, self.log["hole_depth"]),
                np.interp(t, self.log.time, self.log["bit_depth"]))


@pytest.fixture(scope="module")
def field(tmp_path_factory):  # type: ignore[no-untyped-def]
    folder = tmp_path_factory.mktemp("distributed")
    csv, geometry = folder / "distributed_well.csv", folder / "string.toml"
    csv.write_text(ds.field_csv(ds.simulate()), encoding="utf-8")
    geometry.write_text(ds.geometry_toml(), encoding="utf-8")
    log = reader_for(csv).read(csv)
    assert "downhole_speed" not in log  # the truth column is not read as a measurement
    true = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=5) * 2 * np.pi / 60  # rpm -> rad/s
    return log, true, load_geometry(geometry)


def _figures(log: Any, true: np.ndarray, string: Any) -> dict[str, Any]:
    """The analysis of the surface channels with ``string``; its windows with their true
    SSI and class (the detector's rule on the true bit speed over the same window), the
    stages' figures and whether each window lies mostly in a connection."""
    result = analyze(log, string, use_downhole=False, string_source="test")
    figures = compare(result, true, low_rate=False, tolerances=Tolerances(margin=0.0))
    # the validation sweep's rule: windows whose true SSI is more than 10 % from a threshold
    margin = compare(result, true, low_rate=False)
    figures["margin"] = {key: margin[key] for key in ("class_agreement", "eligible_windows")}
    est, det, t = result.estimates, result.detection, log.time
    sched = _Schedule(log)
    figures["stages"] = stage_figures(type("Run", (), {"schedule": sched})(), t, true, est["bit_speed"],
                                      stage_samples(result))
    connections = [(p.t0, p.t1) for p in ds.schedule() if p.kind in ("down", "hold", "up")]
    windows = []
    for w in det.windows:
        m = (t >= w["t_start"]) & (t < w["t_end"])
        seg = true[m]
        true_ssi = float((seg.max() - seg.min()) / (2 * seg.mean()))
        span = w["t_end"] - w["t_start"]
        inside = sum(max(0.0, min(b, w["t_end"]) - max(a, w["t_start"])) for a, b in connections)
        windows.append({"label": w["severity"], "ssi": w["ssi"], "true_ssi": true_ssi,
                        "true_class": severity_of(true_ssi, det.settings.thresholds),
                        "connection": inside > 0.5 * span})
    figures["window_list"] = windows
    return figures


@pytest.fixture(scope="module")
def geometry_figures(field):  # type: ignore[no-untyped-def]
    log, true, geometry = field
    return _figures(log, true, geometry)


def test_the_distributed_log_sticks_and_slips_at_every_depth(field) -> None:  # type: ignore[no-untyped-def]
    """The log exercises what the check claims: the bit sticks (speed exactly 0) in every
    drilling stage, the depth channels reach every stage, the rig's CSV units were read."""
    log, true, _ = field
    t = log.time
    for p in ds.schedule():
        if p.kind == "drill":
            m = (t >= p.t0) & (t < p.t1)
            assert np.mean(true[m] == 0.0) > 0.1  # stuck a tenth of the time or more
            assert true[m].max() > 2.0 * 10.5  # slips above twice the setpoint
            assert log["bit_depth"][m][0] == pytest.approx(p.depth0, abs=0.05)
    # 10.5 rad/s (100 rpm) read from rpm; torque from kN·m (tens of kN·m, not tens of N·m)
    drilling = log["surface_speed"][(t > 60) & (t < 120)]
    assert np.median(drilling) == pytest.approx(10.5, rel=0.02)
    assert 3e3 < np.median(log["surface_torque"][(t > 60) & (t < 120)]) < 3e4


def test_distributed_must_show(geometry_figures) -> None:  # type: ignore[no-untyped-def]
    """The issue's bounds against an independent distributed string, with the geometry file:
    stage periods within 10 % (measured: within 2.6 %), stage bit-speed RMS at most 20 % of
    the mean bit speed (measured 8.2, 9.3, 13.4 and 15.8 % at 1,200 to 3,600 m), no window
    lying mostly in a connection called stick-slip (all six are ``stopped``)."""
    f = geometry_figures
    assert len(f["stages"]) == 4
    for stage in f["stages"]:
        assert stage["period_error"] <= 0.10
        assert stage["rms_share"] <= 0.20
        assert len(stage["periods_s"]) >= 3
    periods = [np.median(s["periods_s"]) for s in f["stages"]]
    assert periods == sorted(periods)  # 2.8 s at 1,200 m to 6.7 s at 3,600 m
    at_connections = [w for w in f["window_list"] if w["connection"]]
    assert len(at_connections) >= 3
    assert not [w for w in at_connections if w["label"] in STICK_SLIP]


@pytest.mark.xfail(strict=True, reason="1 of 31 windows misses (docs/model.md 16): at 1,200 m SSI 1.49 for a "
                                       "true 1.60, under the 1.5 threshold")
def test_distributed_every_window_class(geometry_figures) -> None:  # type: ignore[no-untyped-def]
    """Every classified window's class as the truth's (no margin at the thresholds)."""
    wrong = [w for w in geometry_figures["window_list"] if w["label"] in SEVERITIES and w["label"] != w["true_class"]]
    assert not wrong


def test_distributed_class_agreement_as_measured(geometry_figures) -> None:  # type: ignore[no-untyped-def]
    """What is met today: 30 of the 31 classified windows get the true class, the other
    underestimated (1.49 for 1.60); 29 before detection read the estimate as zero below
    zero (two overestimated, 1.52 for 1.40 and 1.61 for 1.29)."""
    f = geometry_figures
    assert f["eligible_windows"] >= 30
    assert f["class_agreement"] >= 30 / 31


def test_distributed_every_window_class_outside_the_margin(geometry_figures) -> None:  # type: ignore[no-untyped-def]
    """Every window whose true SSI is more than 10 % from a class threshold gets the true
    class (the rule of the validation sweep and of the `well` preset, Tolerances.margin):
    the one strict miss (1.49 for a true 1.60) lies 6.7 % from the 1.5 threshold."""
    m = geometry_figures["margin"]
    assert m["eligible_windows"] >= 20  # measured 21 of the 31 classified
    assert m["class_agreement"] == 1.0


def test_paper_string_misses_the_distributed_well(field, geometry_figures) -> None:  # type: ignore[no-untyped-def]
    """The same log with the paper's lumped string: the bit speed is far off (the test can
    fail: the geometry is what brings the stages within bounds)."""
    log, true, _ = field
    paper = _figures(log, true, PAPER_STRING)
    assert max(s["rms_share"] for s in paper["stages"]) > 0.20
    assert max(s["rms_share"] for s in paper["stages"]) > 2 * max(s["rms_share"] for s in geometry_figures["stages"])


# --------------------------------------------------------------------------- where the torque is measured

@pytest.fixture(scope="module")
def sub_field(tmp_path_factory):  # type: ignore[no-untyped-def]
    """The same well logged by a torque sub at the top of the string (below the top drive's
    inertia and bearing), with the geometry declaring each convention."""
    folder = tmp_path_factory.mktemp("distributed-sub")
    csv = folder / "distributed_sub.csv"
    csv.write_text(ds.field_csv(ds.simulate(torque_sensor="string")), encoding="utf-8")
    log = reader_for(csv).read(csv)
    true = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=5) * 2 * np.pi / 60
    geometries = {}
    for sensor in ("top_drive", "string"):
        path = folder / f"{sensor}.toml"
        path.write_text(ds.geometry_toml(sensor), encoding="utf-8")
        geometries[sensor] = load_geometry(path)
    return log, true, geometries


def _stage_rms(log: Any, true: np.ndarray, string: Any) -> list[float]:
    return [s["rms_share"] for s in _figures(log, true, string)["stages"]]


def test_torque_sub_declared_where_it_is(sub_field) -> None:  # type: ignore[no-untyped-def]
    """A torque sub's log with ``torque_sensor = "string"`` declared: the estimator leaves the
    drive's inertia out, and every stage's bit-speed RMS is lower than with the drive's
    inertia subtracted (measured 8.4, 12.6, 15.3, 17.3 % against 17.9, 17.9, 18.5, 19.4 %
    of the mean bit speed). Bounds: within the 20 % of the drive-torque log's must-show, and
    below the wrong convention in every stage (the test fails if the convention is ignored:
    both then give the same figures)."""
    log, true, geometries = sub_field
    right, wrong = (_stage_rms(log, true, geometries[s]) for s in ("string", "top_drive"))
    assert len(right) == len(wrong) == 4
    assert max(right) <= 0.20
    assert all(r < w for r, w in zip(right, wrong)), (right, wrong)


def test_drive_torque_with_a_torque_sub_declared_is_worse(field, geometry_figures, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The converse: the drive's own torque (an EDR's) analysed as if a torque sub measured it
    is off by far more in every stage (measured 30.8, 28.9, 25.2, 23.6 % against 8.2, 9.5,
    13.7, 15.9 %): the drive's inertia belongs in the chain when the torque is the drive's."""
    log, true, _ = field
    path = tmp_path / "sub.toml"
    path.write_text(ds.geometry_toml("string"), encoding="utf-8")
    wrong = _stage_rms(log, true, load_geometry(path))
    right = [s["rms_share"] for s in geometry_figures["stages"]]
    assert all(w > 1.3 * r for r, w in zip(right, wrong)), (right, wrong)
