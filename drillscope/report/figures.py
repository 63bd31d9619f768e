"""The report's figures: severity timeline, surface channels with the estimates, time share
per class, periods, severity over depth and the fleet overview, each an embedded PNG.

matplotlib is imported only when a figure is drawn, through
:class:`matplotlib.figure.Figure` on the Agg canvas (no pyplot state); the PNG files carry
no software or date stamp, so the same input gives the same page. Long series are drawn
through :func:`~drillscope.report.decimation.envelope`.
"""

from __future__ import annotations

import base64
import io
import math
from dataclasses import dataclass
from datetime import datetime, tzinfo
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..detect.windows import LABELS, SEVERITIES
from .decimation import _band, envelope
from .values import (
    _DARK_TEXT,
    COLOURS,
    _colour,
    _e,
    _events,
    _get,
    _real,
    _start,
    _thresholds,
    _Windows,
    _windows,
    _zone_name,
)

if TYPE_CHECKING:
    from .results import Result

_TAU = 2.0 * math.pi

_WIDTH_IN = 12.0  # figure width [in]; shown 1200 CSS pixels wide
_HALF_IN = 5.9  # figures of the two-column rows [in]
_SHOW_DPI = 100  # CSS pixels per inch of figure
_SAVE_DPI = 150  # PNG pixels per inch (crisp on high-density screens)
_COLUMNS = int(_WIDTH_IN * _SAVE_DPI)  # envelope columns of the full-width figures


# --------------------------------------------------------------------------- figures


def _figure(width: float, height: float):  # type: ignore[no-untyped-def]
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_SHOW_DPI)
    fig.patch.set_facecolor("white")
    return fig


def _png(fig) -> str:  # type: ignore[no-untyped-def]
    """The figure as a base64 PNG, with no software or time stamp in it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=_SAVE_DPI, metadata={"Software": None})
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _img(data: str, alt: str, width_in: float) -> str:
    return (f'<img class="fig" alt="{_e(alt)}" width="{int(round(width_in * _SHOW_DPI))}" '
            f'src="data:image/png;base64,{data}">')


def _plain(text: Any, limit: int = 48) -> str:
    """Text safe for matplotlib (no mathtext), cut to ``limit`` characters."""
    s = str(text).replace("\n", " ")
    s = s if len(s) <= limit else s[:limit - 1] + "…"
    return s.replace("\\", "\\\\").replace("$", r"\$")


def _style(ax, *, grid: bool = True) -> None:  # type: ignore[no-untyped-def]
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    ax.tick_params(labelsize=9)
    if grid:
        ax.grid(True, color="#e6e6e6", linewidth=0.6)
        ax.set_axisbelow(True)


@dataclass(frozen=True)
class _Axis:
    """The time axis of a figure: seconds from a log start to plotted x values.

    With a start time, x is a matplotlib date number (clock time, in the first log's zone);
    else seconds, minutes or hours from the start.
    """

    origin: float | None  # date number of t = 0, or None for a relative axis
    scale: float  # seconds per unit of a relative axis
    label: str
    tz: tzinfo | None = None

    def x(self, t: Any) -> Any:
        t = np.asarray(t, dtype=float)
        return self.origin + t / 86400.0 if self.origin is not None else t / self.scale

    def apply(self, ax) -> None:  # type: ignore[no-untyped-def]
        if self.origin is not None:
            from matplotlib.dates import AutoDateLocator, ConciseDateFormatter

            locator = AutoDateLocator(tz=self.tz, minticks=4, maxticks=10)
            ax.xaxis.set_major_locator(locator)
            ax.xaxis.set_major_formatter(ConciseDateFormatter(locator, tz=self.tz, show_offset=True))
        ax.set_xlabel(self.label, fontsize=9)


def _axis_for(duration: float, start: datetime | None) -> _Axis:
    if start is not None:
        from matplotlib.dates import date2num

        return _Axis(float(date2num(start)), 1.0, f"time ({_zone_name(start.tzinfo, start)})", start.tzinfo)
    if duration <= 600:
        return _Axis(None, 1.0, "time from the log start [s]")
    if duration <= 3 * 3600:
        return _Axis(None, 60.0, "time from the log start [min]")
    return _Axis(None, 3600.0, "time from the log start [h]")


def _runs(labels: Sequence[str]) -> list[tuple[int, int, str]]:
    """Runs of equal labels: (first index, last index + 1, label)."""
    runs: list[tuple[int, int, str]] = []
    for i, label in enumerate(labels):
        if runs and runs[-1][2] == label:
            runs[-1] = (runs[-1][0], i + 1, label)
        else:
            runs.append((i, i + 1, label))
    return runs


def _rects(ax, x0: np.ndarray, x1: np.ndarray, y0: Any, y1: Any, colours: Sequence[str],  # type: ignore[no-untyped-def]
           **style: Any) -> None:
    """Rectangles ``[x0, x1] × [y0, y1]`` as one collection (thousands of windows draw in
    milliseconds, where one patch per bar takes a second)."""
    from matplotlib.collections import PolyCollection

    x0, x1 = np.asarray(x0, dtype=float), np.asarray(x1, dtype=float)
    y0, y1 = (np.broadcast_to(np.asarray(y0, dtype=float), x0.shape),
              np.broadcast_to(np.asarray(y1, dtype=float), x0.shape))
    verts = np.stack([np.column_stack([x0, y0]), np.column_stack([x0, y1]), np.column_stack([x1, y1]),
                      np.column_stack([x1, y0])], axis=1)
    style.setdefault("linewidth", 0)
    ax.add_collection(PolyCollection(verts, facecolors=list(colours), **style), autolim=False)


def _strip(ax, windows: _Windows, axis: _Axis, offset: float = 0.0, y: float = 0.0,  # type: ignore[no-untyped-def]
           height: float = 1.0) -> None:
    """Window labels as coloured bands in the row ``[y, y + height]``: each run of adjacent
    windows with one label as one band (a month's 100,000 windows are a few thousand runs)."""
    label = np.array(windows.label, dtype=object)
    if not label.size:
        return
    new = np.ones(label.size, bool)
    new[1:] = (label[1:] != label[:-1]) | (windows.t0[1:] != windows.t1[:-1])
    first = np.flatnonzero(new)
    last = np.append(first[1:], label.size) - 1
    _rects(ax, axis.x(windows.t0[first] + offset), axis.x(windows.t1[last] + offset), y, y + height,
           [_colour(k) for k in label[first]])


def _label_row(ax, name: str) -> None:  # type: ignore[no-untyped-def]
    """A thin row above a figure's plots (the class strip, the event lane): one label, no
    frame, no ticks."""
    ax.set_ylim(0, 1)
    ax.set_yticks([0.5], [name], fontsize=8)
    ax.tick_params(bottom=False, labelbottom=False, left=False, labelsize=8)
    for side in ax.spines.values():
        side.set_visible(False)


def _timeline_png(doc: Mapping[str, Any], windows: _Windows, axis: _Axis, span: tuple[float, float]) -> str:
    """Class strip, numbered events and the window SSI bars over time."""
    from matplotlib.transforms import blended_transform_factory

    thresholds = _thresholds(doc)
    events = _events(doc)
    fig = _figure(_WIDTH_IN, 3.1)
    grid = fig.add_gridspec(3, 1, height_ratios=[0.55, 0.45, 4.2], hspace=0.08, left=0.065, right=0.93, top=0.97,
                            bottom=0.17)
    strip = fig.add_subplot(grid[0])
    lane = fig.add_subplot(grid[1], sharex=strip)
    main = fig.add_subplot(grid[2], sharex=strip)
    xa, xb = axis.x(span[0]), axis.x(span[1])
    _strip(strip, windows, axis)
    _label_row(strip, "class")
    _label_row(lane, "events")
    for n, event in enumerate(events, start=1):
        a, b = _real(event.get("t_start")), _real(event.get("t_end"))
        if a is None or b is None:
            continue
        ea, eb = axis.x(a), axis.x(b)
        lane.broken_barh([(ea, eb - ea)], (0.15, 0.7), facecolors=_colour(event.get("worst")), linewidth=0)
        if len(events) <= 40 and (eb - ea) > 0.012 * (xb - xa):
            light = event.get("worst") in _DARK_TEXT
            lane.text(0.5 * (ea + eb), 0.5, str(n), ha="center", va="center", fontsize=7.5, fontweight="bold",
                      color="#222222" if light else "white", clip_on=True)
    ssi = windows.ssi
    finite = ssi[np.isfinite(ssi)]
    ceiling = max(thresholds[-1] * 1.25, min(float(finite.max()) * 1.08 if finite.size else 0.0, thresholds[-1] * 3))
    x0, x1 = axis.x(windows.t0), axis.x(windows.t1)
    classified = np.isfinite(ssi)
    unclassified = ~classified
    colours = np.array([_colour(k) for k in windows.label], dtype=object)
    if unclassified.any():
        _rects(main, x0[unclassified], x1[unclassified], 0.0, ceiling, colours[unclassified], alpha=0.55)
    if classified.any():
        thin = (x1 - x0).min() < 0.004 * (xb - xa)  # white edges would hide narrow bars
        _rects(main, x0[classified], x1[classified], 0.0, np.minimum(ssi[classified], ceiling), colours[classified],
               linewidth=0 if thin else 0.3, edgecolor="white")
        over = classified & (ssi > ceiling)
        if over.any():
            main.scatter(0.5 * (x0 + x1)[over], np.full(int(over.sum()), ceiling), marker="^", s=16,
                         color="#222222", zorder=4, linewidths=0, clip_on=False)
    for run_a, run_b, label in _runs(windows.label):
        if label in SEVERITIES or label == "unknown":
            continue
        ra, rb = x0[run_a], x1[run_b - 1]
        if rb - ra > 0.035 * (xb - xa):
            main.text(0.5 * (ra + rb), ceiling * 0.5, label, ha="center", va="center", fontsize=8.5, color="#333333",
                      rotation=90 if rb - ra < 0.06 * (xb - xa) else 0)
    right = blended_transform_factory(main.transAxes, main.transData)
    for name, value in zip(SEVERITIES[1:], thresholds):
        if value < ceiling:
            main.axhline(value, color=COLOURS[name], linewidth=0.9, linestyle=(0, (4, 3)), zorder=0.5)
            main.text(1.004, value, name, transform=right, fontsize=8, va="center", color="#333333")
    main.set_ylim(0, ceiling)
    main.set_xlim(xa, xb)
    main.set_ylabel("window SSI [-]", fontsize=9)
    _style(main)
    main.grid(False, axis="x")
    axis.apply(main)
    return _png(fig)


def _fit_lines(ax, arrays: Sequence[np.ndarray | None]) -> bool:  # type: ignore[no-untyped-def]
    """Fit ``ax``'s y axis to the lines (``arrays``, never cut) when the ±2σ band reaches
    more than their span beyond them (at a filter start-up, or across missing samples,
    it would flatten them); return whether it did."""
    finite = [a[np.isfinite(a)] for a in arrays if a is not None]
    finite = [a for a in finite if a.size]
    if not finite:
        return False
    lo, hi = min(float(a.min()) for a in finite), max(float(a.max()) for a in finite)
    span = hi - lo
    bottom, top = ax.get_ylim()
    if not span > 0 or (bottom >= lo - span and top <= hi + span):
        return False
    ax.set_ylim(lo - 0.05 * span, hi + 0.05 * span)
    return True


def _signals_png(est: Mapping[str, np.ndarray], windows: _Windows, axis: _Axis,
                 span: tuple[float, float], bit_label: str = "bit speed (estimated)") -> str | None:
    """Surface speed with the table's bit speed (labelled ``bit_label``: a measured one is
    named so, :func:`drillscope.report.page.bit_speed_label`) and its ±2σ band; surface
    torque with the estimated friction torque."""
    t = np.asarray(est.get("time_s", np.empty(0)), dtype=float)
    if t.size < 2:
        return None
    if np.any(np.diff(t) < 0):  # a table out of order (hand-made): sort it once
        order = np.argsort(t, kind="stable")
        est = {k: np.asarray(v)[order] for k, v in est.items() if np.shape(v) == t.shape}
        t = t[order]
    columns = _COLUMNS

    def series(name: str) -> np.ndarray | None:
        v = est.get(name)
        return np.asarray(v, dtype=float) if v is not None and np.shape(v) == t.shape else None

    def line(ax, y: np.ndarray, scale: float = 1.0, **style: Any) -> None:  # type: ignore[no-untyped-def]
        x, v = envelope(t, y, columns, span)
        ax.plot(axis.x(x), v * scale, **style)

    fig = _figure(_WIDTH_IN, 5.0)
    grid = fig.add_gridspec(3, 1, height_ratios=[0.3, 3.0, 2.4], hspace=0.1, left=0.065, right=0.93, top=0.9,
                            bottom=0.1)
    strip = fig.add_subplot(grid[0])
    speed = fig.add_subplot(grid[1], sharex=strip)
    torque = fig.add_subplot(grid[2], sharex=strip)
    _strip(strip, windows, axis)
    _label_row(strip, "class")
    handles = []
    bit, std = series("bit_speed"), series("bit_speed_std")
    if bit is not None and std is not None:
        with np.errstate(invalid="ignore"):
            xb, lo, up = _band(t, bit - 2 * std, bit + 2 * std, columns, span)
        handles.append(speed.fill_between(axis.x(xb), lo, up, color="#9ecae1", alpha=0.55, linewidth=0,
                                          label="bit speed ±2σ"))
    surface = series("surface_speed")
    if surface is not None:
        line(speed, surface, color="#444444", linewidth=0.8, label="surface speed (logged)")
    if bit is not None:
        line(speed, bit, color="#08519c", linewidth=0.9, label=bit_label)
    speed.axhline(0.0, color="#999999", linewidth=0.6)
    speed.set_ylabel("speed [rad/s]", fontsize=9)
    rpm = speed.secondary_yaxis("right", functions=(lambda w: w * 60 / _TAU, lambda r: r * _TAU / 60))
    rpm.set_ylabel("[rpm]", fontsize=9)
    rpm.tick_params(labelsize=9)
    speed.tick_params(labelbottom=False)
    surface_torque, friction = series("surface_torque"), series("friction_torque")
    if surface_torque is not None:
        line(torque, surface_torque, 1e-3, color="#444444", linewidth=0.8, label="surface torque (logged)")
    if friction is not None:
        line(torque, friction, 1e-3, color="#b2182b", linewidth=0.9, label="friction torque at the bit (estimated)")
    torque.set_ylabel("torque [kN·m]", fontsize=9)
    if _fit_lines(speed, [surface, bit]):
        speed.set_title("the ±2σ band leaves the scale in places (it widens where the filter starts or "
                        "measurements are missing)", fontsize=8, color="#666666", loc="left")
    for ax in (speed, torque):
        _style(ax)
    speed.set_xlim(axis.x(span[0]), axis.x(span[1]))
    axis.apply(torque)
    lines = [h for ax in (speed, torque) for h in ax.get_lines() if not h.get_label().startswith("_")]
    fig.legend([*handles, *lines], [h.get_label() for h in [*handles, *lines]], loc="upper center", ncol=5,
               fontsize=8.5, frameon=False, bbox_to_anchor=(0.5, 1.0))
    return _png(fig)


def _histogram_png(doc: Mapping[str, Any]) -> str:
    """Time share per window label."""
    fractions = doc.get("severity_fraction") if isinstance(doc.get("severity_fraction"), Mapping) else {}
    known = [_real(fractions.get(k)) if k in fractions else 0.0 for k in LABELS]  # None: the class withheld
    values = [100 * (v or 0.0) for v in known]
    fig = _figure(_HALF_IN, 3.0)
    ax = fig.add_axes((0.2, 0.17, 0.72, 0.78))
    y = np.arange(len(LABELS))[::-1]
    ax.barh(y, values, color=[COLOURS[k] for k in LABELS], height=0.72, linewidth=0)
    for yi, v, k in zip(y, values, known):
        ax.text(v + 1.2, yi, "withheld" if k is None else f"{v:.0f} %" if v >= 0.5 or v == 0 else "<1 %", va="center",
                fontsize=8.5, color="#333333")
    ax.set_yticks(y, list(LABELS), fontsize=9)
    ax.set_xlim(0, 112)
    ax.set_xticks([0, 25, 50, 75, 100])
    ax.set_xlabel("share of the log's time [%]", fontsize=9)
    _style(ax)
    ax.grid(False, axis="y")
    return _png(fig)


def _period_png(doc: Mapping[str, Any], windows: _Windows, axis: _Axis) -> str:
    """Window periods from bit speed and from surface torque, against the natural period."""
    fig = _figure(_HALF_IN, 3.0)
    ax = fig.add_axes((0.12, 0.2, 0.84, 0.68))
    mid = axis.x(0.5 * (windows.t0 + windows.t1))
    size = 4.5 if mid.size <= 150 else 3.0 if mid.size <= 600 else 2.0
    ax.plot(mid, windows.torque_period, "^", color="#777777", markersize=size, markerfacecolor="none",
            markeredgewidth=0.8, label="from surface torque")
    ax.plot(mid, windows.period, "o", color="#08519c", markersize=size, markeredgewidth=0, label="from bit speed")
    natural = _real(doc.get("natural_period_s"))
    if natural is not None:
        ax.axhline(natural, color="#b2182b", linewidth=1.1, linestyle=(0, (5, 3)),
                   label=f"natural period {natural:.3g} s")
    values = np.concatenate([windows.period, windows.torque_period, [natural if natural is not None else np.nan]])
    values = values[np.isfinite(values)]
    if values.size:
        ax.set_ylim(0, max(float(values.max()) * 1.25, 1.0))
    if windows.t0.size:
        ax.set_xlim(axis.x(float(windows.t0[0])), axis.x(float(windows.t1[-1])))
    ax.set_ylabel("period [s]", fontsize=9)
    _style(ax)
    axis.apply(ax)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=8, frameon=False)
    if not np.isfinite(windows.period).any() and not np.isfinite(windows.torque_period).any():
        ax.text(0.5, 0.5, "no window oscillates", transform=ax.transAxes, ha="center", va="center", fontsize=9,
                color="#555555")
    return _png(fig)


def _depth_png(doc: Mapping[str, Any], windows: _Windows) -> str:
    """Window SSI over depth (depth down), classes coloured; unclassified windows at SSI 0."""
    assert windows.depth is not None
    thresholds = _thresholds(doc)
    fig = _figure(_HALF_IN, 3.0)
    ax = fig.add_axes((0.14, 0.17, 0.8, 0.78))
    depth = windows.depth
    ceiling = thresholds[-1] * 3
    ssi = np.minimum(np.where(np.isfinite(windows.ssi), windows.ssi, 0.0), ceiling)
    keep = np.isfinite(depth)
    ax.scatter(ssi[keep], depth[keep], c=[_colour(k) for k, ok in zip(windows.label, keep) if ok], s=16,
               linewidths=0.3, edgecolors="#555555", clip_on=False)
    for name, value in zip(SEVERITIES[1:], thresholds):
        ax.axvline(value, color=COLOURS[name], linewidth=0.9, linestyle=(0, (4, 3)), zorder=0.5)
    ax.set_ylim(float(np.nanmax(depth)) + 1e-9, float(np.nanmin(depth)) - 1e-9)  # depth increases downwards
    ax.set_xlim(0, max(thresholds[-1] * 1.25, float(np.nanmax(ssi[keep])) * 1.04))
    ax.set_xlabel(f"window SSI [-] (beyond {ceiling:g} drawn at {ceiling:g}; unclassified windows at 0)", fontsize=9)
    ax.set_ylabel("depth [m]", fontsize=9)
    _style(ax)
    return _png(fig)


def _overview_png(results: Sequence[Result]) -> str:
    """One row of window classes per log on a shared time axis: clock time when every log
    has a start time, else the logs end to end."""
    starts = [_start(r.summary) for r in results]
    rows = [_windows(r.summary) for r in results]
    durations = [_real(r.summary.get("duration_s")) or (float(w.t1[-1]) if w.t1.size else 0.0)
                 for r, w in zip(results, rows)]
    if all(s is not None for s in starts):
        first = min(s for s in starts if s is not None)
        offsets = [(s - first).total_seconds() for s in starts if s is not None]
        axis = _axis_for(0.0, first)
    else:
        offsets = list(np.concatenate([[0.0], np.cumsum(durations)[:-1]]))
        total = float(sum(durations))
        relative = _axis_for(total, None)
        axis = _Axis(None, relative.scale, relative.label.replace("the log start", "the first log's start")
                     + ", logs end to end (no start times)")
    n = len(results)
    height = 0.7 + 0.34 * n
    fig = _figure(_WIDTH_IN, height)
    ax = fig.add_axes((0.16, 0.55 / height, 0.8, 0.34 * n / height))
    ends = [o + d for o, d in zip(offsets, durations)]
    lo, hi = min(offsets), max(ends) if max(ends) > min(offsets) else min(offsets) + 1.0
    for i, (r, w, offset, duration) in enumerate(zip(results, rows, offsets, durations)):
        _strip(ax, w, axis, offset=offset, y=n - 1 - i + 0.12, height=0.76)
        if duration < 0.005 * (hi - lo):  # too short to see at this scale: a marker in its worst class
            ax.plot(axis.x(offset + 0.5 * duration), n - 0.5 - i, "D", markersize=7, markeredgecolor="#222222",
                    markeredgewidth=0.7, color=_colour(_get(r.summary, "overall", "worst")), clip_on=False)
    ax.set_ylim(0, n)
    ax.set_yticks(np.arange(n)[::-1] + 0.5, [_plain(r.name, 28) for r in results], fontsize=8.5)
    ax.set_xlim(axis.x(lo), axis.x(hi))
    _style(ax)
    ax.grid(False, axis="y")
    ax.tick_params(left=False)
    axis.apply(ax)
    return _png(fig)
