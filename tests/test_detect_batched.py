"""The batched, compiled detector (drillscope.detect.kernels) gives the same windows, bit for
bit, as the per-window numpy code it replaced (tests/detect_reference.py, kept verbatim).

Every call of ``classify_windows`` and ``provisional_periods`` made while analysing real and
simulated logs (the PDC rig export at 1 Hz, the bundled samples at 20 Hz and 1 Hz with
jitter and nulls, a chunked run, an hour simulated at 100 Hz) is recorded and run again
through the reference; then synthetic logs add what those do not hold: missing samples,
gaps, stops, jittered steps, a fixed stick speed and long windows (sums and FFTs of more
than 8 192 values). No tolerance: the table must be identical, value for value.
"""

from __future__ import annotations

import copy
from pathlib import Path

import detect_reference as ref
import numpy as np
import pytest

from drillscope.cli import main
from drillscope.detect import windows
from drillscope.detect.windows import (
    DetectorSettings,
    dominant_period,
    natural_period,
    period_lags,
    sample_masks,
    windup_mask,
    with_rotating_speed,
)
from drillscope.string.params import PAPER_STRING

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
RIG_MAP = ["--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf"]
NATURAL = natural_period(PAPER_STRING)


@pytest.fixture
def recorded(monkeypatch):
    """Every call of classify_windows and provisional_periods: its name, the new code's
    answer and the reference's on the same arguments (taken at the call: the chunked path
    reuses its buffers)."""
    from drillscope.pipeline import longlog

    calls: list[tuple[str, list, list]] = []

    def recorder(name, function):  # type: ignore[no-untyped-def]
        def wrapper(*args, **kwargs):  # type: ignore[no-untyped-def]
            new = function(*args, **kwargs)
            # the reference predates the band gate and the windows' reason (issue 25): both
            # are compared without them (tests/test_gates.py tests the gate)
            plain = {k: v for k, v in kwargs.items() if k not in ("bit_speed_std", "band_scale")}
            answer = function(*args, **plain) if plain != kwargs else copy.deepcopy(new)  # the pipeline adds keys
            if name == "classify_windows":
                answer = _unreasoned(answer)
            calls.append((name, answer, getattr(ref, name)(*args, **plain)))
            return new
        return wrapper

    for module in (windows, longlog):
        for name in ("classify_windows", "provisional_periods"):
            if hasattr(module, name):  # longlog calls provisional_periods through windows' stage rule
                monkeypatch.setattr(module, name, recorder(name, getattr(windows, name)))
    return calls


def _unreasoned(found):  # type: ignore[no-untyped-def]
    """The windows without their ``reason``: the reference predates it (issue 25)."""
    return [{k: v for k, v in w.items() if k != "reason"} for w in found]


def _identical(new, old) -> bool:  # type: ignore[no-untyped-def]
    """The same windows (or periods): equal values, NaN where the reference has NaN."""
    def same(a, b):  # type: ignore[no-untyped-def]
        if isinstance(a, dict):
            return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
        if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
            return True
        return type(a) is type(b) and a == b
    return len(new) == len(old) and all(same(a, b) for a, b in zip(new, old))


def _same(calls) -> int:  # type: ignore[no-untyped-def]
    """Assert every recorded answer equals the reference's; the number of windows compared."""
    for name, new, old in calls:
        assert _identical(new, old), (name, [(i, a, b) for i, (a, b) in enumerate(zip(new, old))
                                             if not _identical([a], [b])][:2])
    return sum(len(new) for _, new, _ in calls)


def _analyze(path: Path, out: Path, *options: str) -> None:
    code = main(["analyze", str(path), "--out", str(out), "--viewer", "none", "--no-report", "-q", "--force", *options])
    assert code == 0


@pytest.mark.parametrize("name, options", [
    ("pdc/SampleData1.csv", RIG_MAP),  # the real rig export, 1 Hz
    ("stick_slip.mcap", []),
    ("recorder_1hz.csv", []),  # 1 Hz, jittered, nulls
    ("mild_oscillation.csv", ["--causal"]),
    ("no_stick_slip.mcap", []),
    ("lqg_suppressed.csv", ["--chunk", "120"]),  # the chunked path: windows classified batch by batch
], ids=lambda v: v if isinstance(v, str) else None)
def test_same_windows_as_the_reference_on_the_logs(recorded, tmp_path, name, options):
    _analyze(SAMPLES / name, tmp_path / "out", *options)
    assert any(c[0] == "classify_windows" for c in recorded)
    assert _same(recorded) > 0


def test_same_windows_on_an_hour_simulated_at_100_hz(recorded, tmp_path):
    """An hour of the pi preset at 100 Hz (360 000 samples, the day-long bench's log, cut
    short): the stick-slip windows, their periods and the 3 s blocks of the surface indices."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    from _daylog import day_surface, write_vendor_csv

    csv = tmp_path / "hour.csv"
    write_vendor_csv(csv, *day_surface(1.0))
    _analyze(csv, tmp_path / "out")
    windows_compared = _same(recorded)
    assert windows_compared > 70  # about 75 windows of 3 periods and 30 provisional ones


def _synthetic(seed: int, measured: bool, n: int = 60_000, rate: float = 50.0):  # type: ignore[no-untyped-def]
    """A stick-slip-like log with what real logs hold: jittered steps, missing samples (in
    the bit speed only if ``measured``), a stop, and, estimated, the estimator's start-up
    (a large standard deviation)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.7, 1.3, n)) / rate
    phase = 2 * np.pi * t / 16.3
    bit = 10.0 * (1 + np.sin(phase) + 0.3 * np.sin(3 * phase)) + rng.normal(0, 0.5, n)
    surface = 10.0 + 0.4 * np.sin(phase + 1) + rng.normal(0, 0.05, n)
    torque = 8000 + 2500 * np.cos(phase) + rng.normal(0, 50, n)
    bit[:300] = 0.3  # held at the start: the string winds up
    std = np.full(n, 0.2)
    std[:400] = 5.0  # start-up
    std[rng.integers(0, n, 30)] = 3.0  # single unsettled samples
    stop = slice(n // 3, n // 3 + 5000)
    surface[stop], bit[stop] = 0.0, 0.0
    for x in (bit, surface, torque) if measured else (surface, torque):
        x[rng.integers(0, n, n // 200)] = np.nan
    torque[n // 2:n // 2 + 700] = np.nan  # a stretch without torque
    gaps = [(float(t[int(0.7 * n)]), float(t[int(0.7 * n)] + 3.0)),
            (float(t[int(0.8 * n)]), float(t[int(0.8 * n)] + 9.0))]
    return t, bit, surface, torque, None if measured else std, gaps


@pytest.mark.parametrize("seed, measured, settings", [
    (1, False, DetectorSettings()),
    (2, True, DetectorSettings(stick_speed=4.0)),
    (3, False, DetectorSettings(window_s=300.0)),  # 15 000 samples a window: sums and FFTs past 8 192 values
    (4, True, DetectorSettings(window_s=5.0, short_window_s=1.0)),  # windows shorter than the period search needs
])
def test_same_windows_as_the_reference_on_synthetic_logs(seed, measured, settings):
    t, bit, surface, torque, std, gaps = _synthetic(seed, measured)
    settings = with_rotating_speed(settings, surface)
    settled, stopped = sample_masks(bit, surface, std, 0.2, settings)
    windup, _ = windup_mask(bit, surface, stopped)
    for free in (False, True):  # the wind-up from the start (or not) and after the stop
        for part in (slice(None), slice(len(t) // 3 + 100, None), slice(0, 0)):
            for judged in (None, settled[part]):  # every sample, or only settled ones, can show the bit free
                new_mask, new_free = windup_mask(bit[part], surface[part], stopped[part], free, judged)
                old_mask, old_free = ref.windup_mask(bit[part], surface[part], stopped[part], free, judged)
                assert np.array_equal(new_mask, old_mask) and new_free == old_free
    assert windup[:300].all() and not windup[300:].all()
    step = float(np.median(np.diff(t)))
    lags = period_lags(step, NATURAL)
    for x in (bit, torque):
        edges = windows.provisional_edges(t[0], t[-1], NATURAL)
        usable = settled & ~stopped & ~windup
        for swing in (True, False):
            assert _identical(windows.provisional_periods(t, x, usable, edges, settings, lags, swing),
                              ref.provisional_periods(t, x, usable, edges, settings, lags, swing))
    length = settings.window_s or 3 * 16.3
    edges = windows.window_edges(t[0], t[-1], length)
    kwargs = {"origin": float(t[0]), "gaps": gaps, "restart_gap": 5.0, "settings": settings, "windup": windup,
              "step": step, "natural": NATURAL}
    new = _unreasoned(windows.classify_windows(t, bit, surface, torque, settled, stopped, edges, **kwargs))
    old = ref.classify_windows(t, bit, surface, torque, settled, stopped, edges, **kwargs)
    labels = {w["severity"] for w in old}  # the log holds what it was built to hold
    assert labels > {"gap", "stopped"} and labels & {"moderate", "severe", "critical"}
    # periods, except in windows shorter than the shortest period searched for
    assert any(w["period_s"] is not None for w in old) == (length > 3 * lags[0])
    assert _identical(new, old)
    # a part of the log starting at a window edge, with windows without samples at its end
    # (the chunked path's batches): numpy's reduceat segments, clamped, as before
    cut = np.searchsorted(t, edges[3])
    end = np.searchsorted(t, edges[-3])
    part = slice(cut, end)
    args = (t[part], bit[part], surface[part], torque[part], settled[part], stopped[part], edges[3:])
    kwargs["windup"] = windup[part]
    assert _identical(_unreasoned(windows.classify_windows(*args, **kwargs)), ref.classify_windows(*args, **kwargs))


def test_dominant_period_as_the_reference():
    """One window at a time, as the simulator's sweep, the validation and classify_bit_speed
    call it: noise, jitter, missing samples, lags given or not, too few samples."""
    rng = np.random.default_rng(7)
    for k in range(40):
        n = int(rng.integers(5, 6000))
        t = np.cumsum(rng.uniform(0.5, 1.5, n)) * 10.0 ** rng.uniform(-3, 0)
        x = np.sin(2 * np.pi * t / (t[-1] / rng.uniform(1, 12))) + rng.normal(0, rng.uniform(0, 2), n)
        if k % 3 == 0:
            x[rng.integers(0, n, n // 10 + 1)] = np.nan
        lags = None if k % 2 else period_lags(float(np.median(np.diff(t))), t[-1] / 20)
        assert dominant_period(t, x, lags) == ref.dominant_period(t, x, lags), k
