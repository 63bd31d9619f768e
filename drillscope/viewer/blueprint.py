"""The default blueprint of a recording: the viewer's layout for what was sent.

The default blueprint, sent with the recording (and again after each ``log_*`` call,
covering what was sent), stacks speeds (surface, bit estimate and band, filter, bit
truth), torques (surface, friction estimate and band, bit-torque truth) and the severity
timeline, over a row with tabs (SSI, surface angle, truth groups), the events log and,
for simulations, the collar view. rerun's 2D view draws y downwards. docs/rerun.md
has the same in short.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .paths import (
    ANGLE_SURFACE,
    COLLAR_CENTRE,
    RIG_DEPTH,
    RIG_STATE,
    SEVERITY_CLASS,
    SEVERITY_SSI,
    SEVERITY_THRESHOLDS,
    TRUTH_GROUPS,
    truth_path,
)

if TYPE_CHECKING:
    import rerun.blueprint as rrb

    from .sinks import _Stream

def _has(sent: set[str], prefix: str) -> bool:
    return any(p == prefix or p.startswith(prefix + "/") for p in sent)


def plot_range(arrays: Sequence[np.ndarray], share: float = 0.005, margin: float = 0.1) -> tuple[float, float] | None:
    """Initial y range of a plot: from the ``share`` to the ``1 − share`` quantile of the
    finite values (of at most a million, evenly spaced), widened by ``margin`` of the span
    on each side; ``None`` without a span. The ±2σ bands are left out by the caller: at
    the filter's start-up they are wide and would squash the rest."""
    parts = [np.asarray(a, dtype=np.float64)[:: max(1, np.size(a) // 1_000_000)] for a in arrays]
    values = np.concatenate(parts) if parts else np.empty(0)
    values = values[np.isfinite(values)]
    if values.size < 2:
        return None
    lo, hi = np.quantile(values, [share, 1.0 - share])
    if not hi > lo:
        return None
    pad = margin * (hi - lo)
    return float(lo - pad), float(hi + pad)


def _blueprint(stream: _Stream) -> "rrb.Blueprint":
    """The default layout for what was sent."""
    import rerun.blueprint as rrb

    sent = stream.sent
    link = rrb.TimeAxis(link="LinkToGlobal")

    def series(name: str, contents: list[str], plot: str = "") -> rrb.TimeSeriesView:
        span = stream.ranges.get(plot)
        return rrb.TimeSeriesView(name=name, origin="/", contents=contents, axis_x=link,
                                  axis_y=rrb.ScalarAxis(range=span) if span else None)

    def extra(path: str) -> list[str]:
        return [f"+ /{path}"] if path in sent else []

    rows: list[Any] = []
    shares: list[float] = []
    if _has(sent, "speed"):
        rows.append(series("Speed [rad/s]", ["+ /speed/**", *extra(truth_path("truth_bit_speed"))], "speed"))
        shares.append(3)
    if _has(sent, "torque"):
        rows.append(series("Torque [N·m]", ["+ /torque/**", *extra(truth_path("truth_bit_torque"))], "torque"))
        shares.append(3)
    if SEVERITY_CLASS in sent:
        rows.append(rrb.StateTimelineView(name="Severity", origin="/", contents=[f"+ /{SEVERITY_CLASS}"],
                                          time_view=link))
        shares.append(1)
    if RIG_STATE in sent:
        rows.append(rrb.StateTimelineView(name="Rig state", origin="/", contents=[f"+ /{RIG_STATE}"],
                                          time_view=link))
        shares.append(1)
    tabs: list[Any] = []
    if RIG_DEPTH in sent:
        tabs.append(series("Depth [m]", [f"+ /{RIG_DEPTH}"]))
    if SEVERITY_SSI in sent:
        tabs.append(series("Swing index SSI", [f"+ /{SEVERITY_SSI}", *extra(SEVERITY_THRESHOLDS)]))
    if ANGLE_SURFACE in sent:
        tabs.append(series("Surface angle [rad]", [f"+ /{ANGLE_SURFACE}"]))
    units = {group: unit for unit, group in TRUTH_GROUPS.items()}
    for group in ("speed", "torque", "angle", "position", "force", "other"):
        if _has(sent, f"truth/{group}"):
            tabs.append(series(f"Truth: {group} [{units.get(group, '-')}]", [f"+ /truth/{group}/**"]))
    bottom: list[Any] = []
    if tabs:
        bottom.append(rrb.Tabs(*tabs, name="Details"))
    if _has(sent, "events"):
        bottom.append(rrb.TextLogView(name="Events", origin="/", contents=["+ /events/**"]))
    if COLLAR_CENTRE in sent:
        bottom.append(rrb.Spatial2DView(name="Collar centre x, y [m] (y down)", origin="/collar"))
    if bottom:
        rows.append(rrb.Horizontal(*bottom))
        shares.append(3)
    return rrb.Blueprint(rrb.Vertical(*rows, row_shares=shares), collapse_panels=False)
