"""Simulator sweeps, the map: each grid point's class as a coloured cell, its stick-slip period
written in it, one panel per value of a third axis (docs/sweep.md)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..detect.windows import SEVERITIES
from ..report import COLOURS
from ..sim.integrate import initial_state
from ..sim.sweep import FRICTION_AXES, RPM, SweepSpec, axis_doc, axis_unit

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .sweeprun import SweepResult

__all__ = ["map_figure", "SEVERITY_COLOURS"]

#: Class colours of the map, from green (none) to dark red (critical): the report's.
SEVERITY_COLOURS = {s: COLOURS[s] for s in SEVERITIES}  # the report's palette
_FAILED_COLOUR = "#bdbdbd"


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around increasing centres (half-way between neighbours)."""
    if values.size == 1:
        half = 0.5 * abs(values[0]) or 0.5
        return np.array([values[0] - half, values[0] + half])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def _axis_text(name: str) -> tuple[str, str, float]:
    """What an axis is, its displayed unit ("" for none) and the factor from SI to that unit."""
    if name == "setpoint":
        return "top-drive set-point", "rad/s", 1.0
    if name == "wob":
        return "weight on bit", "kN", 1e-3
    unit = axis_unit(name)
    return f"{axis_doc(name)} {name}", "" if unit == "-" else unit, 1.0


def _axis_label(name: str) -> tuple[str, float]:
    """Axis label with its unit, and the factor from SI to the displayed unit."""
    what, unit, factor = _axis_text(name)
    return (f"{what} [{unit}]" if unit else what), factor


def _base_value(spec: SweepSpec, name: str) -> float | None:
    if name == "setpoint":
        return getattr(spec.base.controller, "setpoint", None)
    if name in FRICTION_AXES:
        return float(getattr(spec.base.string.friction, name))
    return float(getattr(spec.base.string, name))


def _cells(result: SweepResult) -> tuple[np.ndarray, np.ndarray]:
    """Class codes (-1 failed, else the index in SEVERITIES) and periods [s], shaped
    (x, y, panel) whatever the number of axes."""
    spec = result.spec
    code = np.full(spec.size, -1.0)
    sev = result.table["severity"].to_numpy()
    for i, s in enumerate(SEVERITIES):
        code[sev == s] = i
    period = result.table["period_s"].to_numpy(dtype=float)
    shape = spec.shape + (1,) * (3 - len(spec.shape))
    return code.reshape(shape), period.reshape(shape)


def _draw_panel(ax: Any, result: SweepResult, code: np.ndarray, period: np.ndarray, font: float,
                ring: bool) -> None:
    """One map: coloured cells, the periods written in them, the base point ringed (when
    ``ring`` and it lies on the map)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    spec = result.spec
    names = list(spec.axes)
    _, xf = _axis_label(names[0])
    yf = _axis_label(names[1])[1] if len(names) > 1 else 1.0
    xs = spec.axes[names[0]] * xf
    ys = spec.axes[names[1]] * yf if len(names) > 1 else np.array([0.0])
    ex, ey = _edges(xs), _edges(ys)
    cmap = ListedColormap([_FAILED_COLOUR, *SEVERITY_COLOURS.values()])
    norm = BoundaryNorm(np.arange(-1.5, len(SEVERITIES)), cmap.N)
    ax.pcolormesh(ex, ey, code.T, cmap=cmap, norm=norm, edgecolors="white", linewidth=0.6)
    for (i, j), c in np.ndenumerate(code):
        if c < 0:
            ax.text(xs[i], ys[j], "×", ha="center", va="center", fontsize=font, zorder=4)
        elif c > 0 and math.isfinite(period[i, j]):
            ax.text(xs[i], ys[j], f"{period[i, j]:.1f}", ha="center", va="center", fontsize=font,
                    color="white" if c >= SEVERITIES.index("severe") else "black", zorder=4)
    bx = _base_value(spec, names[0])
    by = _base_value(spec, names[1]) if len(names) > 1 else 0.0
    if ring and bx is not None and by is not None:
        bx, by = bx * xf, by * yf
        if ex[0] <= bx <= ex[-1] and ey[0] <= by <= ey[-1]:
            for colour, edge in (("white", 3.5), ("black", 1.6)):  # under the numbers
                ax.plot([bx], [by], marker="o", markersize=10, markerfacecolor="none", markeredgecolor=colour,
                        markeredgewidth=edge, linestyle="none", zorder=3)
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])


def _legend_handles(result: SweepResult) -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    thr = result.settings.thresholds
    ranges = [f"< {thr[0]:g}", *(f"{a:g}–{b:g}" for a, b in zip(thr, thr[1:])), f"≥ {thr[-1]:g}"]
    handles: list[Any] = [Patch(facecolor=SEVERITY_COLOURS[s], label=f"{s} (SSI {r})")
                          for s, r in zip(SEVERITIES, ranges)]
    if result.failed:
        handles.append(Patch(facecolor=_FAILED_COLOUR, label=f"× failed ({result.failed})"))
    handles.append(Line2D([], [], marker="o", markersize=10, markerfacecolor="none", markeredgecolor="black",
                          markeredgewidth=1.6, linestyle="none", label=f"base scenario ({result.spec.base.name})"))
    return handles


def _title(result: SweepResult) -> str:
    spec, base = result.spec, result.spec.base
    nat = result.table["natural_period_s"].to_numpy(dtype=float)
    nat = nat[np.isfinite(nat)]
    natural = (f"{result.natural_period_s:.2f} s" if nat.size == 0 or np.ptp(nat) < 0.005
               else f"{nat.min():.2f} to {nat.max():.2f} s")
    panels = f"one panel per {_axis_text(list(spec.axes)[2])[0]}\n" if len(spec.axes) > 2 else ""
    return (f"Stick-slip map: {spec.name} (base {base.name}, {base.duration:g} s from {_start_words(spec)}, "
            f"classified after {spec.skip_s:g} s)\n{panels}"
            f"numbers: stick-slip period of the bit [s]; first natural period of the string {natural}")


def map_figure(result: SweepResult) -> "Figure":
    """The stick-slip map.

    The severity class of every grid cell over the first two axes in the detector's
    colours, the stick-slip period [s] written in each oscillating cell, one panel per
    value of a third axis, the base scenario's operating point ringed, the start, the
    skip and the first natural period in the title. Set-point axes carry an rpm scale too;
    WOB is shown in kN.
    """
    from matplotlib.figure import Figure

    spec = result.spec
    names = list(spec.axes)
    code, period = _cells(result)
    nx, ny, npanel = code.shape
    cols = min(npanel, 3)
    rows = math.ceil(npanel / cols)
    cell = min(0.5, 9.0 / nx)  # [in]
    width = max(6.5, min(15.0, cols * (1.6 + nx * cell)))
    height = max(3.2, min(12.0, rows * (1.5 + (ny if len(names) > 1 else 1.5) * cell * 0.9))) + 1.2
    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    font = float(np.clip(cell * 72.0 / 4.5, 5.0, 10.0))  # four characters ("16.4") to a cell
    to_rpm = (lambda v: v / RPM, lambda v: v * RPM)
    for p, ax in enumerate(axes.flat):
        if p >= npanel:
            ax.set_visible(False)
            continue
        _draw_panel(ax, result, code[:, :, p], period[:, :, p], font, _base_in_panel(spec, p))
        if npanel > 1:
            _, unit, factor = _axis_text(names[2])
            ax.set_title(f"{names[2]} = {spec.axes[names[2]][p] * factor:g}" + (f" {unit}" if unit else ""),
                         fontsize=10)
        if p + cols >= npanel:  # the lowest panel of its column
            ax.set_xlabel(_axis_label(names[0])[0])
            ax.tick_params(labelbottom=True)
        if len(names) == 1:
            ax.set_yticks([])
        elif p % cols == 0:
            ax.set_ylabel(_axis_label(names[1])[0])
        if names[0] == "setpoint" and p < cols:
            ax.secondary_xaxis("top", functions=to_rpm).set_xlabel("set-point [rpm]", fontsize=9)
        elif len(names) > 1 and names[1] == "setpoint" and (p % cols == cols - 1 or p == npanel - 1):
            ax.secondary_yaxis("right", functions=to_rpm).set_ylabel("set-point [rpm]", fontsize=9)
    handles = _legend_handles(result)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles) if width >= 10 else 3, fontsize=9,
               frameon=False)
    fig.suptitle(_title(result), fontsize=11)
    return fig


def _base_in_panel(spec: SweepSpec, panel: int) -> bool:
    """Whether the base scenario's value of a third axis lies in that panel's cell."""
    names = list(spec.axes)
    if len(names) < 3:
        return True
    edges = _edges(spec.axes[names[2]])
    value = _base_value(spec, names[2])
    return value is not None and edges[panel] <= value < edges[panel + 1]


def _start_words(spec: SweepSpec) -> str:
    if spec.start == "steady":
        return "steady rotation"
    if spec.start == "rest" or np.array_equal(np.asarray(spec.base.state0), initial_state()):
        return "rest"
    return "the base's initial state"
