"""Found in review (issue 27): drillscope.detect.windows.plan_stages over-splits when the piece inside a
connection keeps the previous stand's natural period (the depth channel updated after the
connection, or missing while stopped and held: measured on tests/distributed_string.py's
log with the bit depth blank while the top drive is stopped). The stop's later boundary has
its step zeroed (``step[later] = 0``), so the splitter, which must still separate the stop's
piece from the next stand, cuts at the largest *remaining* step: a negligible one in the
middle of the next stand's drilling (4.04 → 4.08 s). And the stop's piece becomes a stage of
its own that passes the minimum-length check on its piece's extent (17.5 s) although the
stage, cut at the stop's middle, lasts 8.75 s (less than two windows)."""

from __future__ import annotations

import numpy as np

from drillscope.detect.windows import STAGE_MIN_WINDOWS, STAGE_RATIO, NaturalPeriods, plan_stages


def _plan():  # type: ignore[no-untyped-def]
    # stand 1 drilled to 100 s, a connection from 100 to 117.5 s (the bit depth still the
    # old one: 2.83 s), stand 2 drilled from 117.5 s on (4.04, then 4.08 s as it deepens)
    natural = NaturalPeriods(np.array([0.0, 100.0, 117.5, 180.0]), np.array([2.83, 2.83, 4.04, 4.08]), 4.04,
                             np.array([[100.0, 117.5]]))
    return plan_stages(0.0, 300.0, natural), natural


def test_no_cut_in_the_middle_of_drilling_between_like_periods() -> None:
    stages, natural = _plan()
    for k in range(1, stages.edges.size - 1):
        at = stages.edges[k]
        in_stop = bool(np.any((natural.stops[:, 0] <= at) & (at <= natural.stops[:, 1])))
        ratio = max(stages.natural[k - 1], stages.natural[k]) / min(stages.natural[k - 1], stages.natural[k])
        assert in_stop or ratio > STAGE_RATIO, (stages.edges, stages.natural)


def test_no_stage_shorter_than_the_minimum() -> None:
    stages, _ = _plan()
    lengths = np.diff(stages.edges)
    shortest = np.array([STAGE_MIN_WINDOWS * 3.0 * n for n in stages.natural])
    assert np.all(lengths >= shortest), (stages.edges, stages.natural)
