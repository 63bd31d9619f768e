"""Plausibility checks at ingest: the mistakes that read without an error but are wrong.

A unit label that is off (rpm written as rad/s, N·m written as kN·m) or a log that was
linearly interpolated from a slower one reads cleanly and gives a confident, wrong answer
(the issue-14 cases: rpm labelled rad/s classified "mild" where the truth is severe, N·m
labelled kN·m SSI 12.5 "critical", 20 Hz interpolated to 1 kHz SSI 19.5). Each check here
names the likely mistake and the evidence in one warning; nothing is changed. The limits are
far outside drilling practice, so that a real log does not trip them:

- surface speed while rotating: a top drive turns at most about 250-300 rpm (26-31 rad/s);
  a median above :data:`SPEED_LIMIT` (40 rad/s, 382 rpm) is beyond any;
- surface torque while rotating: top drives deliver up to about 100 kN·m; a median above
  :data:`TORQUE_HIGH` (1 MN·m) is three orders too large for any, one below
  :data:`TORQUE_LOW` (30 N·m) too small to turn a string;
- a held torque: a top drive's torque moves while it turns a string; one that sits at one
  value (within :data:`HELD_TOLERANCE` of its median) on :data:`HELD_SHARE` of the rotating
  samples, spikes or not, is a held or dead channel. The estimate is driven by the torque, so
  this warning withholds its verdict (:data:`HELD_TORQUE` starts it;
  drillscope.pipeline.summary);
- linear interpolation: in measured data with noise, second differences are almost never
  zero while the signal moves; in a log interpolated from one ``k`` times slower, all but one
  in ``k`` are (exactly, up to rounding), with the knots ``k`` samples apart.

The medians are taken over every ``s``-th sample (at most :data:`POINTS`,
:mod:`drillscope.io.strided`), the interpolation check over the first :data:`_PREFIX`
samples, so a log read in chunks (:class:`Plausibility`) gets the same warnings, to the
digit, as the same log read whole (:func:`check`).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .log import Log
from .strided import Strided, stride_for

__all__ = ["check", "Plausibility", "SPEED_LIMIT", "TORQUE_HIGH", "TORQUE_LOW", "LINEAR_SHARE", "POINTS",
           "HELD_SHARE", "HELD_TOLERANCE", "HELD_TORQUE", "distrusts"]

#: Median rotating surface speed above which no top drive turns [rad/s] (382 rpm).
SPEED_LIMIT = 40.0
#: Median rotating surface torque above which no top drive delivers [N·m].
TORQUE_HIGH = 1.0e6
#: Median rotating surface torque below which no string turns [N·m].
TORQUE_LOW = 30.0
#: Share of the rotating samples at one torque value that marks a held torque channel [-].
HELD_SHARE = 0.75
#: How close to the rotating median a torque sample counts as "at that value" [-, relative].
HELD_TOLERANCE = 1e-3
#: How the held-torque warning starts (what the summary withholds the verdict on).
HELD_TORQUE = "surface_torque: held at one value"
_SPEED_IMPLAUSIBLE = "surface_speed: implausible"
_TORQUE_IMPLAUSIBLE = "surface_torque: implausible"
#: Share of moving samples with a zero second difference that marks an interpolated log.
LINEAR_SHARE = 0.6
#: Samples the speed and torque medians are taken from, at most: every ``s``-th
#: (drillscope.io.strided), the same whether the log is read whole or in chunks.
POINTS = 1_000_000
#: Speed above which the string counts as rotating for these checks [rad/s] (as drillscope.io.qc).
_ROTATING = 0.5
#: Samples looked at by the interpolation check (the first ones; consecutive samples are needed).
_PREFIX = 1_000_000
_RPM = 2.0 * np.pi / 60.0


def check(log: Log) -> list[str]:
    """The plausibility warnings of a log in SI units (empty when nothing looks wrong)."""
    if "surface_speed" not in log:
        return []
    s = stride_for(log.time.size, POINTS)
    torque = log["surface_torque"][::s] if "surface_torque" in log else None
    return _warnings(log.channels, log.time.size, log["surface_speed"][::s], torque, log.time[:_PREFIX],
                     log["surface_speed"][:_PREFIX])


class Plausibility:
    """:func:`check` of a log given chunk by chunk (drillscope.pipeline.longlog), in bounded
    memory: the strided speed and torque samples (at most :data:`POINTS`) and the first
    samples the interpolation check reads; the same warnings as the whole log's.

    Parameters
    ----------
    channels : mapping of str to Channel
        The log's channels (their units name the likely mistake).
    """

    def __init__(self, channels: Mapping[str, Any]) -> None:
        self.channels = channels
        self.torque = "surface_torque" in channels
        self.pairs = Strided(POINTS)
        self.n = 0
        self.time: list[np.ndarray] = []
        self.speed: list[np.ndarray] = []
        self._kept = 0

    def add(self, t: np.ndarray, values: Mapping[str, np.ndarray]) -> None:
        """The next chunk: its times [s] and its channels by role (SI units)."""
        self.n += t.size
        if "surface_speed" not in self.channels:
            return
        speed = values["surface_speed"]
        torque = values["surface_torque"] if self.torque else None
        self.pairs.add(speed.size, lambda p: np.column_stack([speed[p], torque[p] if torque is not None else speed[p]]))
        if self._kept < _PREFIX:
            take = min(_PREFIX - self._kept, t.size)
            self.time.append(np.array(t[:take]))
            self.speed.append(np.array(speed[:take]))
            self._kept += take

    def warnings(self) -> list[str]:
        """The warnings :func:`check` gives for the whole log."""
        if "surface_speed" not in self.channels:
            return []
        pairs = self.pairs.values().reshape(-1, 2)
        return _warnings(self.channels, self.n, pairs[:, 0], pairs[:, 1] if self.torque else None,
                         np.concatenate(self.time) if self.time else np.empty(0),
                         np.concatenate(self.speed) if self.speed else np.empty(0))


def _warnings(channels: Mapping[str, Any], n: int, speed: np.ndarray, torque: np.ndarray | None,
              time_prefix: np.ndarray, speed_prefix: np.ndarray) -> list[str]:
    """The checks on the strided ``speed`` and ``torque`` samples and the first samples of a
    log of ``n`` samples."""
    warnings: list[str] = []
    rotating = np.abs(speed) > _ROTATING  # False for NaN
    if rotating.sum() >= 10:
        warnings += _speed(channels, float(np.median(np.abs(speed[rotating]))))
        if torque is not None:
            turning = np.abs(torque[rotating])
            turning = turning[np.isfinite(turning)]
            if turning.size >= 10:
                warnings += _torque(channels, float(np.median(turning)))
                warnings += _held(turning)
    if n >= 200:
        warnings += _interpolated(time_prefix, speed_prefix)
    return warnings


def distrusts(warning: str, default_string: bool) -> bool:
    """Whether a warning of this module makes the estimated bit speed untrustworthy, so that
    its classes are withheld (drillscope.pipeline.summary): a held torque, or a speed or a
    torque beyond any top drive's. A torque too small to turn a field string counts only
    with the default (paper's) string: a laboratory rig's given string turns at a few N·m."""
    if warning.startswith(HELD_TORQUE) or warning.startswith(f"{_SPEED_IMPLAUSIBLE} ("):
        return True
    if warning.startswith(f"{_TORQUE_IMPLAUSIBLE} ("):
        return default_string or " above the " in warning
    return False


def _source_unit(channels: Mapping[str, Any], role: str) -> str:
    unit = channels[role].source_unit
    return unit if unit else channels[role].unit


def _speed(channels: Mapping[str, Any], median: float) -> list[str]:
    if median <= SPEED_LIMIT:
        return []
    unit = _source_unit(channels, "surface_speed")
    likely = (f"the column is likely in rpm labelled rad/s (as rpm: {median * _RPM:.3g} rad/s)"
              if unit.replace(" ", "") == "rad/s" else f"check the column's unit ({unit})")
    return [f"{_SPEED_IMPLAUSIBLE} (median {median:.4g} rad/s, {median / _RPM:.4g} rpm, while rotating, "
            f"beyond any top drive: about 30 rad/s, 300 rpm); {likely}; give the unit with --map or in the header"]


def _torque(channels: Mapping[str, Any], median: float) -> list[str]:
    unit = _source_unit(channels, "surface_torque")
    if median > TORQUE_HIGH:
        likely = ("the column is likely in N·m labelled kN·m" if unit.lower().startswith("kn")
                  else "the unit is likely three orders too large")
        return [f"{_TORQUE_IMPLAUSIBLE} (median {median:.4g} N·m while rotating, above the {TORQUE_HIGH:.0e} "
                f"N·m no top drive reaches); {likely}; give the unit with --map or in the header"]
    if median < TORQUE_LOW:
        likely = ("the column is likely in kN·m labelled N·m" if unit in ("N·m", "N.m", "Nm", "N*m")
                  else "the unit is likely three orders too small")
        return [f"{_TORQUE_IMPLAUSIBLE} (median {median:.4g} N·m while rotating, below the {TORQUE_LOW:g} N·m "
                f"that turns a string); {likely}; give the unit with --map or in the header"]
    return []


def _held(turning: np.ndarray) -> list[str]:
    """The held-torque warning (module notes) of the rotating torque magnitudes ``turning`` [N·m]."""
    median = float(np.median(turning))
    at = float(np.mean(np.abs(turning - median) <= HELD_TOLERANCE * max(median, 1e-12)))
    if at < HELD_SHARE:
        return []
    return [f"{HELD_TORQUE} ({median:.4g} N·m on {at:.0%} of the rotating samples, a held or dead channel): the "
            "estimated bit speed, which the torque drives, cannot be trusted and its classes are withheld; map a "
            "torque channel that moves (--map surface_torque=COLUMN:UNIT)"]


def _interpolated(time: np.ndarray, x: np.ndarray) -> list[str]:
    d1 = np.diff(x)
    d2 = np.diff(x, 2)
    scale = np.nanmax(np.abs(x)) if np.isfinite(x).any() else 0.0
    moving = np.isfinite(d2) & (np.abs(d1[1:]) > 1e-9 * scale) & (np.abs(d1[:-1]) > 1e-9 * scale)
    if moving.sum() < 100 or not scale > 0:
        return []
    flat = moving & (np.abs(d2) <= 1e-9 * scale)
    share = float(flat.sum() / moving.sum())
    if share < LINEAR_SHARE:
        return []
    knots = np.flatnonzero(moving & ~flat)
    k = float(np.median(np.diff(knots))) if knots.size > 2 else float("nan")
    rate = 1.0 / float(np.median(np.diff(time)))
    slower = f"; the knots lie {k:.0f} samples apart, so the source was about {rate / k:.3g} Hz" if k == k else ""
    return [f"surface_speed: {100 * share:.0f} % of the moving samples lie on straight lines (zero second "
            f"differences){slower}: the log is likely a linear interpolation of a slower one at {rate:.4g} Hz, "
            "and the estimator sees a smooth signal it cannot tell from the truth; analyze the original log"]
