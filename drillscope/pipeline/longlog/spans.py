"""Chunks and their overlaps (drillscope.pipeline.longlog): where each chunk's estimate starts and
ends, the samples kept in memory meanwhile, and what is carried from chunk to chunk."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ...detect.windows import provisional_edges
from ...estimation.discretize import discretize
from ...estimation.estimator import measured_roles, weights
from ...estimation.kalman import steady_state
from ...estimation.statespace import state_model
from ...io import qc
from ...io.chunks import Chunk
from ...io.log import Log
from ...io.noise import Noise
from ...string.params import DrillString

__all__ = ["OVERLAP_TIME_CONSTANTS", "MIN_OVERLAP", "overlap_for", "Buffer", "chunk_bounds", "complete_samples",
           "left_start", "right_end", "held_torque", "padded", "merge_spans", "gaps_and_spikes"]

#: Overlap of the chunks, in time constants of the steady filter's slowest mode.
OVERLAP_TIME_CONSTANTS = 50.0
#: Shortest overlap [s] (the filter's covariance reaches its steady state from the wide
#: prior in about 30 s).
MIN_OVERLAP = 60.0


def overlap_for(string: DrillString, model: str, step: float, noise: Noise, channels: Any) -> float:
    """Chunk overlap [s]: :data:`OVERLAP_TIME_CONSTANTS` time constants of the slowest mode of
    the steady filter at the median step ``step`` for a log with ``channels`` (at least
    :data:`MIN_OVERLAP`; infinite when the filter does not settle)."""
    sm = state_model(string, model, angle="surface_angle" in channels)
    measured = measured_roles(sm, channels)
    q, q_rate, R, input_std = weights(string, model, measured, noise, step)
    disc = discretize(sm.A, sm.B, sm.noise_intensity(q, q_rate), np.array([step]), input_std)
    idx = np.array([sm.states.index(r) for r in measured])
    gain = steady_state(disc.Ad[0], disc.Qd[0], idx, R).K
    closed = (np.eye(sm.n) - gain @ np.eye(sm.n)[idx]) @ disc.Ad[0]
    rho = float(np.max(np.abs(np.linalg.eigvals(closed))))
    if not 0 < rho < 1:
        return math.inf
    return max(MIN_OVERLAP, OVERLAP_TIME_CONSTANTS * -step / math.log(rho))


class Buffer:
    """Consecutive samples kept in memory: appended at the end, dropped from the front."""

    def __init__(self) -> None:
        self.parts: list[dict[str, np.ndarray]] = []
        self.merged: dict[str, np.ndarray] | None = None

    def append(self, columns: dict[str, np.ndarray]) -> None:
        self.parts.append(columns)
        self.merged = None

    def columns(self) -> dict[str, np.ndarray]:
        if self.merged is None:
            if not self.parts:
                return {}
            self.merged = {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}
            self.parts = [self.merged]
        return self.merged

    def last_time(self) -> float:
        return float(self.parts[-1]["time"][-1]) if self.parts and self.parts[-1]["time"].size else -math.inf

    def drop_before(self, t: float) -> None:
        cols = self.columns()
        if cols:
            k = int(np.searchsorted(cols["time"], t))
            self.merged = {name: v[k:] for name, v in cols.items()}
            self.parts = [self.merged]


def chunk_bounds(t_last: float, chunk_s: float, natural: float | None = None,
                 provisional: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Chunk boundaries [s] on the provisional-window grid of a string of first natural
    period ``natural`` [s] (detect.provisional_edges), every ``chunk_s`` seconds (a whole
    number of provisional windows), and that number. Along a geometry's depth the grid is
    ``provisional``, the stages' own (detect.plan_stages), and the number is taken from its
    median window: the chunks last ``chunk_s`` on average, a stage of longer windows'
    longer."""
    if provisional is None:
        prov = provisional_edges(0.0, t_last, natural)
        length = prov[1] - prov[0] if prov.size > 2 else chunk_s
    else:
        prov = provisional
        length = float(np.median(np.diff(prov[:-1]))) if prov.size > 2 else chunk_s
    per = max(1, int(round(chunk_s / length)))
    return np.append(prov[:-1:per], prov[-1]), per


def complete_samples(cols: dict[str, np.ndarray], roles: list[str]) -> np.ndarray:
    """Samples where every measured channel (``roles``) is present."""
    ok = np.ones(cols["time"].size, bool) if "time" in cols else np.ones(0, bool)
    for role in roles:
        ok &= np.isfinite(cols[role])
    return ok


def left_start(t: np.ndarray, complete: np.ndarray, edge: float, overlap: float, need: int,
                restart_gap: float) -> float:
    """Where the estimate of the chunk that starts at ``edge`` [s] starts: ``overlap``
    before it, or earlier, so that ``need`` samples with every measured channel precede
    the chunk (a channel missing for longer than the overlap leaves a state, the angle,
    that only its own samples fix), but not before the filter's last restart (a step
    longer than ``restart_gap``), where the whole log's filter starts afresh too."""
    j = int(np.searchsorted(t, edge))
    start = int(np.searchsorted(t, edge - overlap))
    have = np.flatnonzero(complete[:j])
    if have.size and have.size >= need:
        start = min(start, int(have[-need]))
    elif j:
        start = 0
    steps = np.flatnonzero(np.diff(t[start:j]) > restart_gap)
    if steps.size:
        start = max(start, start + int(steps[-1]) + 1)
    return float(t[start]) if start < t.size else edge


def right_end(t: np.ndarray, complete: np.ndarray, edge: float, overlap: float, need: int, restart_gap: float,
               ended: bool) -> int:
    """Where the estimate of the chunk that ends at ``edge`` [s] ends (an index of ``t``,
    exclusive): ``overlap`` after it, or later, so that ``need`` samples with every
    measured channel follow the chunk (the smoother learns about a channel's missing
    stretch from its return), but not after the filter's next restart. ``t.size`` when
    ``t`` does not reach so far (and the log goes on, unless ``ended``)."""
    j = int(np.searchsorted(t, edge))
    end = int(np.searchsorted(t, edge + overlap))
    have = np.flatnonzero(complete[j:])
    if have.size >= need:
        end = max(end, j + int(have[need - 1]) + 1)
    elif not ended:
        end = t.size
    steps = np.flatnonzero(np.diff(t[max(j - 1, 0):end]) > restart_gap)
    if steps.size:
        end = min(end, max(j - 1, 0) + int(steps[0]) + 1)
    return min(end, t.size)


def held_torque(sub: Log, held: float) -> Log:
    """``sub`` with its leading missing torque samples set to ``held``, the last finite
    torque before it (the whole log holds the previous sample; a chunk alone would take the
    next one)."""
    if "surface_torque" not in sub or not math.isfinite(held):
        return sub
    torque = sub["surface_torque"]
    finite = np.flatnonzero(np.isfinite(torque))
    first = int(finite[0]) if finite.size else torque.size
    if not first:
        return sub
    torque = torque.copy()
    torque[:first] = held
    return replace(sub, channels={**sub.channels, "surface_torque": replace(sub.channels["surface_torque"],
                                                                            values=torque)})


def padded(sub: Log, restart_gap: float) -> Log:
    """A lone sample (between gaps longer than the overlap) with an empty sample after it
    beyond the restart gap, so that the estimator restarts on it as the whole log's does;
    any other chunk as it is."""
    if sub.time.size != 1:
        return sub
    return replace(sub, time=np.append(sub.time, sub.time[0] + 3.0 * restart_gap),
                   channels={role: replace(ch, values=np.append(ch.values, np.nan))
                             for role, ch in sub.channels.items()})


def merge_spans(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Spans sorted, the same run seen by two chunks once: equal spans, and a span cut by
    a chunk's end with the whole one, are joined (two runs that only share the measured
    sample between them are not)."""
    out: list[tuple[float, float]] = []
    for a, b in sorted(set(spans)):
        if out and a < out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def gaps_and_spikes(chunk: Chunk, tail: dict[str, np.ndarray], gap_limit: float, limits: dict[str, float],
                     gaps: list[tuple[float, float]], spikes: dict[str, int]) -> None:
    """Add the chunk's gaps (steps longer than ``gap_limit``, the one into the chunk
    included) and spikes (qc.count_outliers, centred on the samples whose both neighbours
    have arrived)."""
    t = np.concatenate([tail.get("time", np.empty(0))[-1:], chunk.time])
    gaps.extend((float(t[i]), float(t[i + 1])) for i in qc.long_steps(t, gap_limit))
    for role, limit in limits.items():
        x = np.concatenate([tail.get(role, np.empty(0))[-2:], chunk.values[role]])
        spikes[role] += qc.count_outliers(x, limit)
        tail[role] = x[-2:]
    tail["time"] = t[-1:]
