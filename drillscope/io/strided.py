"""Subsamples that a whole log and the same log read in chunks agree on.

Long logs take their medians and percentiles (median step, sensor noise, spike limits) from
every ``s``-th item rather than from all of them. ``s`` is the smallest power of two that
keeps at most ``cap`` items (:func:`stride_for`), so the same items are kept whether the
log is seen at once or chunk by chunk: :class:`Strided` keeps every item whose index is a
multiple of its stride and, when it holds more than ``cap``, doubles the stride and drops
every second item it kept. Both end with the items ``0, s, 2s, ...`` of the same ``s``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["stride_for", "Strided", "median_step", "STEP_POINTS"]

#: Steps a median step is taken from, at most.
STEP_POINTS = 200_000


def stride_for(items: int, cap: int) -> int:
    """The smallest power of two ``s`` with ``ceil(items / s) <= cap``."""
    s = 1
    while -(-items // s) > cap:
        s *= 2
    return s


def median_step(t: np.ndarray) -> float:
    """Median time step [s]: the median of ``t[i + 1] − t[i]`` for ``i = 0, s, 2s, ...``
    (:func:`stride_for` with :data:`STEP_POINTS`), without the full difference array; NaN
    for fewer than two samples."""
    if t.size < 2:
        return float("nan")
    s = stride_for(t.size - 1, STEP_POINTS)
    return float(np.median(t[1::s] - t[:-1:s]))


class Strided:
    """The items ``0, s, 2s, ...`` of a stream of items given chunk by chunk.

    Parameters
    ----------
    cap : int
        Most items kept; the stride doubles to stay within it.
    """

    def __init__(self, cap: int) -> None:
        self.cap = cap
        self.stride = 1
        self.seen = 0
        self._parts: list[np.ndarray] = []
        self._count = 0

    def add(self, count: int, gather: Callable[[np.ndarray], np.ndarray]) -> None:
        """Take the next ``count`` items; ``gather(positions)`` returns the items at those
        positions (0 being the first of these ``count``), along its first axis."""
        first = (-self.seen) % self.stride
        positions = np.arange(first, count, self.stride)
        if positions.size:
            self._parts.append(np.asarray(gather(positions)))
            self._count += positions.size
        self.seen += count
        while self._count > self.cap:
            self.stride *= 2
            kept = np.concatenate(self._parts)[::2]
            self._parts, self._count = [kept], kept.shape[0]

    def values(self) -> np.ndarray:
        """The items kept, in order."""
        return np.concatenate(self._parts) if self._parts else np.empty(0)
