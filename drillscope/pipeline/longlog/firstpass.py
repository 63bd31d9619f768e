"""The first pass over a long log (drillscope.pipeline.longlog): what the whole log's analysis takes
from all of it, gathered chunk by chunk."""

from __future__ import annotations

import math

import numpy as np

from ...estimation.sensornoise import MAX_POINTS, NOISE_PERIODS, noise_of_triples
from ...io import qc
from ...io.chunks import Chunk, ChunkedLog
from ...io.noise import Noise
from ...io.plausibility import Plausibility
from ...io.strided import STEP_POINTS, Strided
from ..analysis import DIRECTION_POINTS, turns_backwards

__all__ = ["Scan", "wrapped"]


class Scan:
    """What the first pass learns about a log given chunk by chunk (module notes)."""

    def __init__(self, log: ChunkedLog) -> None:
        self.roles = [r for r in log.channels if not r.startswith("truth_")]
        self.n = 0
        self.t_last = math.nan
        self.longest = (0, -math.inf, 0.0)  # the longest time step: (sample before it, length [s], its time [s])
        self.steps = Strided(STEP_POINTS)
        self.pairs = {r: Strided(STEP_POINTS) for r in self.roles}
        self.triples = {r: Strided(MAX_POINTS) for r in NOISE_PERIODS if r in log}
        self.direction = Strided(DIRECTION_POINTS)
        self.ranges = {r: [0, math.inf, -math.inf] for r in self.roles}
        self.rotating = qc.Rotating()
        self._tail: dict[str, np.ndarray] = {}
        self.plausibility = Plausibility(log.channels)  # the whole log's unit and interpolation checks

    def add(self, chunk: Chunk) -> None:
        """The next chunk."""
        t = chunk.time
        tail = self._tail.get("time", np.empty(0))
        ext = np.concatenate([tail[-1:], t])
        self.steps.add(ext.size - 1, lambda p: ext[p + 1] - ext[p])
        if ext.size > 1:  # the longest jump so far: sample index before it, its length, its time
            d = np.diff(ext)
            k = int(np.argmax(d))
            if d[k] > self.longest[1]:
                self.longest = (self.n - tail[-1:].size + k, float(d[k]), float(ext[k]))
        if "surface_speed" not in chunk.values and "surface_angle" in chunk.values:  # the direction from the angle
            angle = np.concatenate([self._tail.get("surface_angle", np.empty(0))[-1:], chunk.values["surface_angle"]])
            self.direction.add(angle.size - 1, lambda p: wrapped(angle[p + 1] - angle[p]) / (ext[p + 1] - ext[p]))
        for role in self.roles:
            x = chunk.values[role]
            old = self._tail.get(role, np.empty(0))
            two, three = np.concatenate([old[-1:], x]), np.concatenate([old[-2:], x])
            self.pairs[role].add(two.size - 1, lambda p, a=two: np.column_stack([a[p], a[p + 1]]))
            if role in self.triples:
                self.triples[role].add(max(0, three.size - 2),
                                       lambda p, a=three: np.column_stack([a[p], a[p + 1], a[p + 2]]))
            n, lo, hi = qc.finite_range(x)
            r = self.ranges[role]
            r[0], r[1], r[2] = r[0] + n, min(r[1], lo), max(r[2], hi)
            self._tail[role] = three[-2:]
        if "surface_speed" in chunk.values:
            speed = chunk.values["surface_speed"]
            self.direction.add(speed.size, lambda p: speed[p])
            self.rotating.add(t, speed)
        self._tail["time"] = ext[-2:]
        self.plausibility.add(t, chunk.values)
        self.n += t.size
        if t.size:
            self.t_last = float(t[-1])

    def check_span(self, where: str) -> None:
        """:func:`drillscope.io.qc.check_span` of the log seen (its time starts at zero), as
        the whole read checks it: a stamp decades off is refused before anything is sized
        by the span."""
        qc.span_check(self.n, self.t_last, self.median_step(), lambda: self.longest, where)

    def median_step(self) -> float:
        return float(np.median(self.steps.values())) if self.n > 1 else math.nan

    def noise(self) -> Noise:
        """Sensor-noise levels (:func:`drillscope.estimation.sensornoise.sensor_noise` of the whole log)."""
        levels = []
        for role, period in NOISE_PERIODS.items():
            v = self.triples[role].values() if role in self.triples else np.empty((0, 3))
            levels.append(noise_of_triples(v[:, 0], v[:, 1], v[:, 2], period) if v.size else 0.0)
        return Noise(*levels)

    def dead(self) -> dict[str, str | None]:
        return {r: qc.dead_reason(int(n), lo, hi) for r, (n, lo, hi) in self.ranges.items()}

    def spike_limits(self) -> dict[str, float]:
        """Per live channel with ten finite samples or more, its spike limit (qc.spike_limit)."""
        out = {}
        for role, reason in self.dead().items():
            if reason is None and self.ranges[role][0] >= 10:
                v = self.pairs[role].values()
                out[role] = qc.spike_limit(v[:, 0], v[:, 1])
        return out

    def backwards(self) -> bool:
        """Whether the median surface speed is negative (analysis.turns_backwards; for a log
        with an angle and no speed, the median of its wrapped steps over their time)."""
        return turns_backwards(self.direction.values())  # at most its cap: every item counts


def wrapped(d: np.ndarray) -> np.ndarray:
    """Angle steps [rad] wrapped into [−π, π)."""
    return np.mod(d + np.pi, 2 * np.pi) - np.pi
