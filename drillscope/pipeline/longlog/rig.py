"""Rig states, depths and stands of a long log (drillscope.pipeline.longlog).

The rig-state rules (:mod:`drillscope.detect.rigstate`) take their thresholds from
percentiles of the whole log and track the depth from the block sample by sample, and the
stands and depth intervals (:mod:`drillscope.detect.stands`) sum over the whole log, so the
first pass keeps the channels they read (:data:`RIG_ROLES` that the log has, and the time)
whole (:class:`~drillscope.pipeline.longlog.kept.KeptChannels`), and the same public functions
classify them once, before the estimation pass writes
each chunk's ``rig_state``, ``bit_depth`` and ``hole_depth`` columns. The estimates, the
innovations and the detector's inputs stay chunked; these channels cost 8 bytes per channel
per sample (docs/model.md, 14).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...detect.rigstate import STATES, RigStates

__all__ = ["RIG_ROLES", "has_rig_channels", "rig_columns"]

#: The channels rig states, depths, stands and intervals read (when the log has them).
RIG_ROLES = ("hook_load", "bit_depth", "hole_depth", "block_height", "surface_speed", "surface_torque", "flow_in",
             "flow_out", "pump_strokes", "standpipe_pressure", "wob", "rop", "rig_activity", "on_bottom", "in_slips")
_NAMES = np.asarray(STATES, dtype=object)


def has_rig_channels(channels: Any) -> bool:
    """Whether a log with ``channels`` gets rig states (a hook load, or both depth channels;
    :func:`drillscope.detect.rigstate.classify_rig_states`)."""
    return "hook_load" in channels or ("bit_depth" in channels and "hole_depth" in channels)


def rig_columns(rig: RigStates, t: np.ndarray, time: np.ndarray) -> dict[str, np.ndarray]:
    """The table's rig columns (drillscope.pipeline.analysis.RIG_COLUMNS) for the samples at
    times ``time`` [s], a run of consecutive samples of the log whose times are ``t``."""
    i = int(np.searchsorted(t, time[0])) if time.size else 0
    j = i + time.size
    nan = np.full(time.size, np.nan)
    depths = rig.depths
    return {"rig_state": _NAMES[rig.codes[i:j]],
            "bit_depth": depths.bit_depth[i:j] if depths is not None else nan,
            "hole_depth": depths.hole_depth[i:j] if depths is not None else nan.copy()}
