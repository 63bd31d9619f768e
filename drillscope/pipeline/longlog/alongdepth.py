"""A string geometry rebuilt along the bit depth, on the chunked path (drillscope.pipeline.longlog).

:func:`drillscope.estimation.estimator.estimate_along_depth` cuts the whole log at the top
drive's stops (:func:`~drillscope.estimation.estimator.stop_runs`) and into stretches of
nearly constant depth (:func:`~drillscope.estimation.estimator.depth_segments`), and
estimates each stretch with its own string over the stretch and ``DEPTH_OVERLAP`` seconds
of its neighbours, clipped at the stops. The cuts need the whole log's time, surface speed
and depth (:data:`DEPTH_ROLES`), which the first pass keeps whole
(:class:`~drillscope.pipeline.longlog.kept.KeptChannels`, 24 bytes a sample); the
stretches are then known before any estimate. Each chunk's samples are estimated stretch by
stretch (:func:`chunk_estimate`) over the stretch's own span (where it starts and ends
within the chunk's reach: exactly as the whole log's) or the chunk's reach (where the
stretch runs on beyond it: at least the chunk overlap, 50 filter time constants of every
stretch's string, away from the chunk's samples), so each sample's estimate is the whole
log's to rounding, as for a lumped string (docs/model.md, 14).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ...estimation.discretize import discretize
from ...estimation.estimator import (
    DEPTH_OVERLAP,
    DepthSegment,
    Estimates,
    depth_segments,
    estimate,
    measured_roles,
    stop_runs,
    string_depth,
    weights,
)
from ...estimation.kalman import steady_state
from ...estimation.statespace import state_model
from ...io.log import Log
from ...io.noise import Noise
from ...string.geometry import Geometry, Reduction, reduce
from ...string.params import DrillString

__all__ = ["DEPTH_ROLES", "DepthRuns", "depth_runs", "chunk_estimate", "stops_warning", "steady_std"]


#: The channels the stretches are cut by.
DEPTH_ROLES = ("surface_speed", "bit_depth", "hole_depth")


@dataclass
class DepthRuns:
    """The whole log's stretches of one string each.

    Attributes
    ----------
    t : ndarray
        Every sample's time [s].
    runs : list of (int, int, float)
        Each stretch's samples ``[start, stop)`` and the depth its string is built for [m].
    spans : list of (int, int)
        The samples each stretch is estimated over in the whole log (its own and
        ``DEPTH_OVERLAP`` seconds either side, within the stretch between stops).
    strings : list of Reduction
        Each stretch's string (drillscope.string.geometry.reduce).
    stops : ndarray
        Sample indices where the top drive's stops begin and end (restarts).
    """

    t: np.ndarray
    runs: list[tuple[int, int, float]]
    spans: list[tuple[int, int]]
    strings: list[Reduction]
    stops: np.ndarray

    @property
    def segments(self) -> list[DepthSegment]:
        """The summary's depth segments (as estimate_along_depth's)."""
        return [DepthSegment(a, b, float(self.t[a]), float(self.t[b - 1]), d, float(red.periods[0]))
                for (a, b, d), red in zip(self.runs, self.strings)]


def depth_runs(log: Log, geometry: Geometry, restart_gap: float, depth: float | None = None) -> DepthRuns:
    """The stretches of ``log`` (time and :data:`DEPTH_ROLES`)
    as :func:`drillscope.estimation.estimator.estimate_along_depth` cuts them."""
    t = log.time
    bit_depth, _ = string_depth(log, depth)
    pieces = stop_runs(t, log["surface_speed"] if "surface_speed" in log else None, restart_gap)
    runs = [(a + lo, a + hi, d) for a, b in pieces for lo, hi, d in depth_segments(t[a:b], bit_depth[a:b])]
    strings = [reduce(geometry, d) for _, _, d in runs]
    bounds = np.array([a for a, _ in pieces] + [t.size])
    spans = []
    for a, b, _ in runs:  # as estimate_along_depth
        k = int(np.searchsorted(bounds, a, side="right")) - 1
        spans.append((max(int(bounds[k]), int(np.searchsorted(t, t[a] - DEPTH_OVERLAP))),
                      min(int(bounds[k + 1]), int(np.searchsorted(t, t[b - 1] + DEPTH_OVERLAP, side="right")))))
    if len(runs) == 1:  # one string over the whole log: estimated as a lumped one
        spans = [(0, t.size)]
    return DepthRuns(t, runs, spans, strings, bounds[1:-1])


def chunk_estimate(sub: Log, first: int, a: int, b: int, runs: DepthRuns, model: str, options: dict[str, Any]
                   ) -> Estimates:
    """The estimates of the samples ``a:b`` of ``sub`` (a chunk and its overlaps, whose first
    sample is the log's sample ``first``), stretch by stretch (module notes); elsewhere NaN.
    ``starts`` holds the restarts after gaps only (a stretch's start is none, a stop's ends
    are counted apart), and the stretches' own normalised innovations are joined, as the
    whole log's."""
    n = sub.time.size
    columns: dict[str, np.ndarray] = {}
    starts, propagated, irregular = [], [], []
    blind: list[tuple[float, float]] = []
    steady = -math.inf
    settings = None
    innovations: np.ndarray | None = None
    constrained = np.zeros(n, np.int8)
    for (ra, rb, _), (ea, eb), red in zip(runs.runs, runs.spans, runs.strings):
        ka, kb = max(ra - first, a), min(rb - first, b)  # the stretch's samples in this chunk
        if kb <= ka:
            continue
        sa, sb = max(ea - first, 0), min(eb - first, n)
        part = Log(time=sub.time[sa:sb],
                   channels={r: replace(c, values=c.values[sa:sb]) for r, c in sub.channels.items()},
                   source=sub.source)
        est = estimate(part, red.string, model, **options)
        if settings is None:
            settings = est.settings
        steady = max(steady, est.settings.steady_bit_speed_std)
        for name, v in est.columns.items():
            columns.setdefault(name, np.full(n, np.nan))[ka:kb] = v[ka - sa:kb - sa]
        if innovations is None:
            innovations = np.full((est.innovations.shape[0], n), np.nan)
        innovations[:, ka:kb] = est.innovations[:, ka - sa:kb - sa]
        constrained[ka:kb] = est.constrained[ka - sa:kb - sa]
        for store, idx in ((starts, est.starts[est.starts > 0]), (propagated, est.propagated),
                           (irregular, est.irregular)):
            idx = idx + sa
            store.append(idx[(idx >= ka) & (idx < kb)])
        blind.extend(span for span in est.blind if sub.time[ka] <= span[1] and span[0] <= sub.time[kb - 1])
    assert settings is not None  # b > a: some stretch holds the chunk's samples

    def cat(parts: list[np.ndarray]) -> np.ndarray:
        return np.unique(np.concatenate(parts)).astype(np.int64)

    return Estimates(columns, replace(settings, steady_bit_speed_std=steady), {}, [], blind, cat(starts),
                     cat(propagated), cat(irregular), innovations=innovations, constrained=constrained)


def steady_std(string: DrillString, model: str, step: float, noise: Noise, channels: Any, smoother: bool) -> float:
    """The steady filter's (or smoother's) bit-speed standard deviation [rad/s] at the median
    step ``step`` [s], as :func:`drillscope.estimation.estimator.estimate` reports it
    (``steady_bit_speed_std``), without a log: the whole log's along-depth estimate takes
    the largest over its stretches' strings, which the detector needs before the chunks are
    estimated (as drillscope.pipeline.longlog.spans.overlap_for)."""
    sm = state_model(string, model, angle="surface_angle" in channels)
    measured = measured_roles(sm, channels)
    q, q_rate, R, input_std = weights(string, model, measured, noise, step)
    disc = discretize(sm.A, sm.B, sm.noise_intensity(q, q_rate), np.array([step]), input_std)
    idx = np.array([sm.states.index(r) for r in measured])
    steady = steady_state(disc.Ad[0], disc.Qd[0], idx, R)
    return float(np.sqrt(sm.bit_speed @ (steady.Ps if smoother else steady.Pf) @ sm.bit_speed))


def stops_warning(stops: np.ndarray, restart_gap: float) -> list[str]:
    """estimate_along_depth's warning for the restarts at the top drive's stops."""
    if not stops.size:
        return []
    return [f"estimator: restarted at both ends of {stops.size // 2} stops of the top drive longer than "
            f"{restart_gap:g} s (connections)"]
