"""The filter and smoother split over threads (drillscope.estimation.split) give the serial answer.

The proof of the overlaps is the filter's own convergence (module notes); these tests check
the stitched estimate against the serial one on logs with the cases the proof excludes near
a cut (gaps predicted through, restarts, irregular steps), and that the split falls back to
serial where no cut can be proven.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillscope.estimation import estimator, split
from drillscope.estimation.estimator import estimate
from drillscope.io.formats import reader_for

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def read_log(path: Path):  # type: ignore[no-untyped-def]
    return reader_for(path).read(path)

#: The brief's bound on the stitched bit speed [rad/s]; the a priori error is below
#: split.FORGET_TOL (1e-12) and the rest is rounding (1e-15 of a speed of ~10 rad/s).
BIT_TOL = 1e-9


def _long_log(repeats: int = 24):
    """The stick-slip sample (150 s at 20 Hz) tiled ``repeats`` times (an hour), with a
    short speed gap (predicted through), a long gap (a restart), and a jittered step (an
    irregular sample), placed near where the 2- and 3-piece cuts would fall."""
    log = read_log(SAMPLES / "stick_slip.mcap")
    t0 = np.asarray(log.time)
    step = float(t0[1] - t0[0])
    n = t0.size
    t = np.arange(n * repeats) * step
    channels = {}
    from dataclasses import replace

    for role in ("surface_speed", "surface_torque"):
        channels[role] = np.tile(np.asarray(log[role], dtype=np.float64), repeats)
    N = t.size
    channels["surface_speed"][N // 2 - 10:N // 2 + 10] = np.nan  # 1 s: predicted through
    t[N // 3 + 5] += 0.3 * step  # one irregular step each side
    keep = np.ones(N, bool)
    keep[2 * N // 3: 2 * N // 3 + 200] = False  # 10 s without samples: a restart
    from drillscope.io.log import Log

    return Log(time=t[keep], channels={role: replace(log.channels[role], values=v[keep])
                                       for role, v in channels.items()}, source="tiled stick_slip")


@pytest.fixture
def pieces_run(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The pieces each estimate ran in (recorded around the estimator's call)."""
    ran: list[int] = []
    real = split.filter_and_smooth

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        out = real(*args, **kwargs)
        ran.append(out[2])
        return out

    monkeypatch.setattr(estimator, "filter_and_smooth", spy)
    monkeypatch.setattr(split, "MIN_PIECE", 5000)  # the test log is 72,000 samples
    return ran


@pytest.mark.parametrize("smoother", [True, False])
@pytest.mark.parametrize("threads", [2, 3])
def test_split_equals_serial_with_gaps_and_restarts(threads: int, smoother: bool, pieces_run: list[int],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    log = _long_log()
    monkeypatch.setenv(split.THREADS_ENV, "1")
    serial = estimate(log, smoother=smoother)
    monkeypatch.setenv(split.THREADS_ENV, str(threads))
    parallel = estimate(log, smoother=smoother)
    assert pieces_run == [1, threads]
    assert serial.counts == parallel.counts
    np.testing.assert_array_equal(serial.propagated, parallel.propagated)
    np.testing.assert_array_equal(serial.starts, parallel.starts)
    for name, a in serial.columns.items():
        b = parallel.columns[name]
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        # rad/s columns within the brief's bound; the others (N·m, rad) relative to their size,
        # as the a priori bound is in each row's own unit
        tol = BIT_TOL if name.endswith(("speed", "speed_std")) else BIT_TOL * max(1.0, float(np.nanmax(np.abs(a))))
        assert float(np.nanmax(np.abs(a - b), initial=0.0)) <= tol, name
    np.testing.assert_allclose(parallel.innovations, serial.innovations, rtol=0, atol=1e-9)


def test_the_cut_avoids_gaps_and_the_overlap_forgets_the_start() -> None:
    good = np.ones(100_000, bool)
    good[49_990:50_010] = False  # a gap at the middle target
    at = split.cuts(good, 2, 3000, 2000)
    assert len(at) == 1 and not (45_000 < at[0] - 3000 < 50_010) and (at[0] >= 50_010 + 3000 or at[0] <= 49_990 - 2000)
    assert split.cuts(np.zeros(1000, bool), 2, 10, 10) == []  # no steady run: no cut, serial
    # forgetting: after n steps an initial error of norm `bound` is below the tolerance in every
    # row, for the worst initial direction (the largest singular vector), checked directly
    rng = np.random.default_rng(5)
    F = 0.9 * np.linalg.qr(rng.normal(size=(4, 4)))[0] + np.diag([0.0, 0.05, 0.0, 0.0])
    H = np.eye(4)[:2]
    n = split.forgetting(F, H, 1e3, 10_000)
    assert n is not None
    worst = np.linalg.norm(H @ np.linalg.matrix_power(F, n), 2, axis=1).max() * 1e3
    before = np.linalg.norm(H @ np.linalg.matrix_power(F, max(n - 16, 0)), 2, axis=1).max() * 1e3
    assert worst < split.FORGET_TOL <= before
    assert split.forgetting(np.eye(2), np.eye(2), 1.0, 1000) is None  # never forgets: no split


def test_a_short_or_unsplittable_log_runs_serially(pieces_run: list[int], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(split.THREADS_ENV, "2")
    estimate(read_log(SAMPLES / "stick_slip.mcap"))  # 3,000 samples, below MIN_PIECE
    log = _long_log()
    jittered = np.asarray(log.time) + np.random.default_rng(2).uniform(0, 0.2, log.time.size) * 0.05
    from drillscope.io.log import Log

    estimate(Log(time=np.sort(jittered), channels=log.channels, source="jittered"))  # no steady run anywhere
    assert pieces_run == [1, 1]


def test_threads_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    from drillscope.errors import ParameterError

    monkeypatch.setenv(split.THREADS_ENV, "0")
    with pytest.raises(ParameterError, match="DRILLSCOPE_THREADS"):
        split.threads()
    monkeypatch.delenv(split.THREADS_ENV)
    assert split.threads() >= 1


_ONE_COMPILE = """
import os, sys
sys.path.insert(0, sys.argv[1])
from numba.core.registry import CPUDispatcher
from drillscope.estimation import kalman, split
from drillscope.estimation.estimator import estimate
from test_split import _long_log
split.MIN_PIECE = 5000
log = _long_log()
for threads in ("1", "2"):
    os.environ[split.THREADS_ENV] = threads
    for smoother in (True, False):
        estimate(log, smoother=smoother)
for attr, obj in vars(kalman).items():
    if isinstance(obj, CPUDispatcher) and len(obj.signatures) > 1:
        print(attr, obj.signatures)
"""


def test_the_pieces_use_the_serial_kernels_specialisation() -> None:
    """A piece's arrays (views, copies, the per-segment priors) have the serial run's types,
    so the split compiles nothing more (tests/test_compile_once.py's rule; its sample logs
    are too short to be split)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", _ONE_COMPILE, str(Path(__file__).resolve().parent)],
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout == ""


def test_a_failed_stitch_check_falls_back_to_serial(pieces_run: list[int], monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the pieces disagree around a cut (here: any disagreement at all is too much),
    the log is filtered and smoothed serially, bit for bit the serial answer."""
    log = _long_log()
    monkeypatch.setenv(split.THREADS_ENV, "1")
    serial = estimate(log)
    monkeypatch.setenv(split.THREADS_ENV, "2")
    monkeypatch.setattr(split, "AGREE_TOL", -1.0)
    again = estimate(log)
    assert pieces_run == [1, 1]
    for name, a in serial.columns.items():
        np.testing.assert_array_equal(a, again.columns[name])
