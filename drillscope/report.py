"""The post-well report: one self-contained HTML file per analysis (docs/report.md).

:func:`load_result` reads an output folder of ``drillscope analyze`` (``summary.json`` and
the estimates table) into a :class:`Result`; :func:`render_report` turns one or more results
into a single HTML page whose figures are embedded PNG images (no external style sheet,
script, font or address, so it opens offline in any browser); :func:`write_report` writes
it atomically.

The page leads with what a reader needs first: a one-sentence verdict, the headline
figures and the severity timeline (window SSI coloured by class, events numbered), then the
summary table and the time share per class, the surface channels with the estimated bit
speed and its ±2σ band, the periods against the string's natural period, severity over
depth (when the windows carry ``depth_m``), the events, the reader's warnings, the
estimator and detector settings and the processing history. Several logs get an overview
first (one timeline on a shared axis and a table), then one section per log, ordered by
start time.

Every string taken from a summary is escaped (logs are untrusted). Long logs are plotted
through a min/max envelope per pixel column (:func:`envelope`), so a day at 100 Hz renders
in about a second. matplotlib is imported only when a figure is drawn, through
:class:`matplotlib.figure.Figure` on the Agg canvas (no pyplot state); the PNG files carry
no software or date stamp, so the same input gives the same page.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone, tzinfo
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from . import __version__
from .detect import LABELS, SEVERITIES
from .errors import FormatError
from .tomlio import atomic_write_bytes

__all__ = ["Result", "load_result", "render_report", "write_report", "envelope", "order_results",
           "COLOURS", "SCHEMA"]

#: The summary schema this module reads (``drillscope.analysis.SCHEMA``, repeated here so
#: that reading a report does not import the estimator).
SCHEMA = "drillscope.summary/1"

#: One colour per window label: the severity classes from green to dark red, the labels of
#: unclassified windows in neutral greys.
COLOURS: dict[str, str] = {
    "none": "#3b9c4f",
    "mild": "#f2c12e",
    "moderate": "#f07f1f",
    "severe": "#d7301f",
    "critical": "#6e0a0a",
    "stopped": "#8f969e",
    "gap": "#d5d9de",
    "unsettled": "#aebccb",
}
_UNKNOWN_COLOUR = "#eeeeee"
_DARK_TEXT = {"mild", "moderate", "gap", "unsettled"}  # labels whose colour takes dark text
_STICK_SLIP = SEVERITIES[2:]  # moderate or worse: what makes an event
_TAU = 2.0 * math.pi

_WIDTH_IN = 12.0  # figure width [in]; shown 1200 CSS pixels wide
_HALF_IN = 5.9  # figures of the two-column rows [in]
_SHOW_DPI = 100  # CSS pixels per inch of figure
_SAVE_DPI = 150  # PNG pixels per inch (crisp on high-density screens)
_COLUMNS = int(_WIDTH_IN * _SAVE_DPI)  # envelope columns of the full-width figures


@dataclass(frozen=True)
class Result:
    """One analysed log.

    Attributes
    ----------
    summary : dict
        The ``drillscope.summary/1`` document (docs/formats.md).
    estimates : mapping of str to ndarray
        The estimates table's columns (``time_s`` [s], ``surface_speed`` [rad/s],
        ``surface_torque`` [N·m], ``bit_speed``, ``bit_speed_std`` [rad/s],
        ``friction_torque`` [N·m], ...), all of one length.
    name : str
        What the report calls it (the output folder's name or the log's stem).
    """

    summary: dict[str, Any]
    estimates: Mapping[str, np.ndarray]
    name: str


# --------------------------------------------------------------------------- reading


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return text.rstrip(".")


def _read_summary(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(f"{path}: byte {exc.start} is not UTF-8 text; rerun drillscope analyze to rewrite it.") from None
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror}); check its permissions.") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}); rerun drillscope "
                          "analyze to rewrite it.") from None
    found = doc.get("schema") if isinstance(doc, dict) else None
    if found != SCHEMA:
        shown = repr(found)[:60] if found is not None else "none"
        raise FormatError(f"{path}: is not a {SCHEMA} document (schema {shown}); give a summary.json written by "
                          "drillscope analyze.")
    return doc


def _read_estimates(folder: Path) -> dict[str, np.ndarray]:
    parquet, csv = folder / "estimates.parquet", folder / "estimates.csv"
    path = parquet if parquet.is_file() else csv if csv.is_file() else None
    if path is None:
        raise FormatError(f"{folder}: holds no estimates.parquet or estimates.csv; rerun drillscope analyze into "
                          "this folder.")
    try:
        if path is parquet:
            import pyarrow.parquet as pq

            table = pq.read_table(path)
        else:
            import pyarrow.csv as pacsv

            table = pacsv.read_csv(path)
    except Exception as exc:  # pyarrow raises its own types for every kind of damage
        raise FormatError(f"{path}: cannot be read as an estimates table ({_first_line(exc)}); rerun drillscope "
                          "analyze to rewrite it.") from None
    columns: dict[str, np.ndarray] = {}
    for name in table.column_names:
        try:
            columns[name] = table.column(name).to_numpy().astype(np.float64, copy=False)
        except Exception:  # pyarrow's conversion errors: not a number column, not one the report draws
            continue
    if "time_s" not in columns:
        raise FormatError(f"{path}: has no numeric time_s column; rerun drillscope analyze to rewrite it.")
    return columns


def load_result(folder: Path) -> Result:
    """Read an output folder of ``drillscope analyze``.

    Parameters
    ----------
    folder : Path
        A folder holding ``summary.json`` and ``estimates.parquet`` (or ``estimates.csv``).

    Returns
    -------
    Result
        Named after the folder.

    Raises
    ------
    FormatError
        When the folder or a file is missing, unreadable, or not a ``drillscope.summary/1``
        document: one sentence naming the path and the fix.
    """
    folder = Path(folder)
    if not folder.exists():
        raise FormatError(f"{folder}: no such folder; give an output folder of drillscope analyze.")
    if not folder.is_dir():
        raise FormatError(f"{folder}: is a file, not a folder; give the output folder of drillscope analyze, "
                          "which holds summary.json.")
    path = folder / "summary.json"
    if not path.is_file():
        raise FormatError(f"{folder}: holds no summary.json; give an output folder of drillscope analyze, or "
                          "rerun it into this one.")
    doc = _read_summary(path)
    return Result(doc, _read_estimates(folder), folder.name or folder.resolve().name)


# --------------------------------------------------------------------------- writing


def write_report(html: str, path: Path) -> None:
    """Write the report atomically: through a temporary file beside ``path`` and
    ``os.replace``, so an existing file is replaced whole or left whole.

    Raises
    ------
    FormatError
        When the folder does not exist, ``path`` is a folder, or the file cannot be written.
    """
    path = Path(path)
    if path.is_dir():
        raise FormatError(f"{path}: is a folder; give the report's file name, e.g. {path / 'report.html'}.")
    if not path.parent.is_dir():
        raise FormatError(f"{path}: the folder {path.parent} does not exist; create it or choose another path.")
    data = html.encode("utf-8", errors="strict")
    try:
        atomic_write_bytes(path, data)
    except OSError as exc:
        raise FormatError(f"{path}: cannot be written ({exc.strerror or _first_line(exc)}); check the folder's "
                          "permissions and free space, or choose another path.") from None


# --------------------------------------------------------------------------- values


def _real(x: Any) -> float | None:
    """A finite float, or None (for null, text, booleans, NaN and infinities)."""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _get(doc: Any, *keys: str) -> Any:
    """``doc[k1][k2]...``, or None where a level is missing or not a mapping."""
    for key in keys:
        if not isinstance(doc, Mapping):
            return None
        doc = doc.get(key)
    return doc


def _list(x: Any) -> list[Any]:
    return list(x) if isinstance(x, (list, tuple)) else []


def _e(x: Any) -> str:
    """Escaped text of any value from a summary."""
    return html.escape(str(x), quote=True)


def _num(x: Any, fmt: str = ".3g", unit: str = "") -> str:
    """A number formatted and escaped; a dash for null; other values shown escaped."""
    value = _real(x)
    if value is not None:
        return f"{value:{fmt}}{unit}"
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else _e(x)


def _pct(x: Any) -> str:
    value = _real(x)
    return "—" if value is None else f"{100 * value:.0f} %"


def _duration(seconds: Any) -> str:
    """A span for people: ``42.5 s``, ``12 min 05 s``, ``3 h 20 min``, ``2 d 04 h``."""
    s = _real(seconds)
    if s is None:
        return "—"
    if s < 0:
        return "−" + _duration(-s)
    if s < 100:
        return f"{s:.3g} s"
    if s < 3600:
        m, r = divmod(int(round(s)), 60)
        return f"{m} min {r:02d} s"
    if s < 86400 * 2:
        h, r = divmod(int(round(s / 60)), 60)
        return f"{h} h {r:02d} min"
    d, r = divmod(int(round(s / 3600)), 24)
    return f"{d} d {r:02d} h"


def _start(doc: Mapping[str, Any]) -> datetime | None:
    """The log's start time (timezone-aware; naive ISO strings taken as UTC), or None when
    it is null or not ISO 8601."""
    text = _get(doc, "source", "start_time")
    if not isinstance(text, str) or not text:
        return None
    try:
        when = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        return None
    return when if when.tzinfo else when.replace(tzinfo=timezone.utc)


def _zone_name(tz: tzinfo | None, when: datetime) -> str:
    offset = when.utcoffset() if tz else None
    if not offset:
        return "UTC"
    minutes = int(offset.total_seconds() // 60)
    sign = "+" if minutes >= 0 else "−"
    return f"UTC{sign}{abs(minutes) // 60:02d}:{abs(minutes) % 60:02d}"


def _clock(start: datetime | None, t: Any) -> str | None:
    s = _real(t)
    if start is None or s is None:
        return None
    try:
        return (start + timedelta(seconds=s)).strftime("%Y-%m-%d %H:%M:%S")
    except OverflowError:
        return None


def _label(x: Any) -> str:
    """A window label known to the report, or ``"unknown"``."""
    return x if isinstance(x, str) and x in COLOURS else "unknown"


def _colour(label: Any) -> str:
    return COLOURS.get(label, _UNKNOWN_COLOUR) if isinstance(label, str) else _UNKNOWN_COLOUR


def _thresholds(doc: Mapping[str, Any]) -> list[float]:
    """The SSI lower bounds of mild ... critical from the detector settings (the defaults
    where missing)."""
    found = _get(doc, "detector", "thresholds")
    default = (0.2, 0.5, 1.0, 1.5)
    values = [_real(_get(found, k)) for k in SEVERITIES[1:]] if isinstance(found, Mapping) else []
    return [v if v is not None else d for v, d in zip(values, default)] if values else list(default)


@dataclass(frozen=True)
class _Windows:
    """Per-window arrays of one log (NaN where a value is null)."""

    t0: np.ndarray
    t1: np.ndarray
    label: list[str]
    ssi: np.ndarray
    period: np.ndarray
    torque_period: np.ndarray
    depth: np.ndarray | None  # None when no window has a depth


def _windows(doc: Mapping[str, Any]) -> _Windows:
    rows = [w for w in _list(doc.get("windows")) if isinstance(w, Mapping)]
    rows = [w for w in rows if _real(w.get("t_start")) is not None and _real(w.get("t_end")) is not None]

    def col(key: str) -> np.ndarray:
        return np.array([v if (v := _real(w.get(key))) is not None else np.nan for w in rows], dtype=float)

    depth = col("depth_m")
    return _Windows(col("t_start"), col("t_end"), [_label(w.get("severity")) for w in rows], col("ssi"),
                    col("period_s"), col("torque_period_s"), depth if np.isfinite(depth).any() else None)


def _events(doc: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    return [e for e in _list(doc.get("events")) if isinstance(e, Mapping)]


def _share(doc: Mapping[str, Any], labels: Iterable[str]) -> float:
    fractions = doc.get("severity_fraction")
    if not isinstance(fractions, Mapping):
        return 0.0
    return float(sum(_real(fractions.get(k)) or 0.0 for k in labels))


def order_results(results: Sequence[Result]) -> list[Result]:
    """The results by start time: those with an ISO 8601 ``source.start_time`` first, earliest
    first, then those without one in the given order (the sort is stable)."""
    dated = [(when, i) for i, r in enumerate(results) if (when := _start(r.summary)) is not None]
    undated = [i for i, r in enumerate(results) if _start(r.summary) is None]
    return [results[i] for _, i in sorted(dated, key=lambda p: (p[0], p[1]))] + [results[i] for i in undated]


# --------------------------------------------------------------------------- decimation


def _extremes(t: np.ndarray, y: np.ndarray, columns: int,
              span: tuple[float, float] | None) -> tuple[np.ndarray, ...]:
    """Per pixel column of ``span``: centre, minimum, maximum and whether a sample in it is
    missing; or, for a short series (at most three samples per column), the samples in
    ``span`` with ``None`` for the flags."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size == 0:
        return t, y, y, None
    lo, hi = span if span is not None else (float(t[0]), float(t[-1]))
    if span is not None:
        a, b = np.searchsorted(t, lo, side="left"), np.searchsorted(t, hi, side="right")
        t, y = t[a:b], y[a:b]
    columns = max(1, int(columns))
    if t.size <= 3 * columns or not hi > lo:
        return t, y, y, None
    edges = np.linspace(lo, hi, columns + 1)
    start = np.searchsorted(t, edges[:-1], side="left")
    filled = np.diff(np.append(start, t.size)) > 0
    first = start[filled]  # increasing: each reduceat segment is exactly one column's samples
    vmin = np.full(columns, np.nan)
    vmax = np.full(columns, np.nan)
    broken = np.ones(columns, dtype=bool)  # an empty column breaks the line too
    vmin[filled] = np.fmin.reduceat(y, first)  # fmin/fmax skip NaN; an all-NaN column stays NaN
    vmax[filled] = np.fmax.reduceat(y, first)
    broken[filled] = np.logical_or.reduceat(np.isnan(y), first)
    return 0.5 * (edges[:-1] + edges[1:]), vmin, vmax, broken


def envelope(t: np.ndarray, y: np.ndarray, columns: int,
             span: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A line that looks like ``y(t)`` drawn ``columns`` pixels wide, from a few points.

    Each pixel column of ``span`` keeps the minimum and the maximum of its samples (missing
    samples left out), so every peak and trough stays visible. A column without a finite
    sample is NaN, and a column that holds a missing sample ends its line, so gaps wider
    than a pixel stay gaps. Short series (at most three samples per column) come back as
    they are. Vectorised: 8.64 million samples take about 0.1 s.

    Parameters
    ----------
    t : ndarray
        Sample times, increasing [any unit].
    y : ndarray
        Values (NaN where missing).
    columns : int
        Pixel columns of the plot.
    span : (float, float), optional
        The plotted time range, in the unit of ``t`` (default: ``t[0]`` to ``t[-1]``).

    Returns
    -------
    x, v : ndarray
        Points to draw as one line: per column its centre three times, with the minimum,
        the maximum, and the maximum again (NaN where the column breaks the line).
    """
    x, vmin, vmax, broken = _extremes(t, y, columns, span)
    if broken is None:
        return x, vmin
    return np.repeat(x, 3), np.column_stack([vmin, vmax, np.where(broken, np.nan, vmax)]).ravel()


def _band(t: np.ndarray, lower: np.ndarray, upper: np.ndarray, columns: int,
          span: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A band to fill: per pixel column the lowest ``lower`` and the highest ``upper``."""
    x, lo, _, _ = _extremes(t, lower, columns, span)
    _, _, up, _ = _extremes(t, upper, columns, span)  # a short series comes back as it is, twice
    return x, lo, up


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
    y0, y1 = np.broadcast_to(np.asarray(y0, dtype=float), x0.shape), np.broadcast_to(np.asarray(y1, dtype=float), x0.shape)
    verts = np.stack([np.column_stack([x0, y0]), np.column_stack([x0, y1]), np.column_stack([x1, y1]),
                      np.column_stack([x1, y0])], axis=1)
    style.setdefault("linewidth", 0)
    ax.add_collection(PolyCollection(verts, facecolors=list(colours), **style), autolim=False)


def _strip(ax, windows: _Windows, axis: _Axis, offset: float = 0.0, y: float = 0.0,  # type: ignore[no-untyped-def]
           height: float = 1.0) -> None:
    """Window labels as coloured bands in the row ``[y, y + height]``."""
    _rects(ax, axis.x(windows.t0 + offset), axis.x(windows.t1 + offset), y, y + height,
           [_colour(k) for k in windows.label])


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
    strip.set_ylim(0, 1)
    strip.set_yticks([0.5], ["class"], fontsize=8)
    lane.set_ylim(0, 1)
    lane.set_yticks([0.5], ["events"], fontsize=8)
    for ax in (strip, lane):
        ax.tick_params(bottom=False, labelbottom=False, left=False, labelsize=8)
        for side in ax.spines.values():
            side.set_visible(False)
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


def _signals_png(est: Mapping[str, np.ndarray], windows: _Windows, axis: _Axis,
                 span: tuple[float, float]) -> str | None:
    """Surface speed with the estimated bit speed and its ±2σ band; surface torque with the
    estimated friction torque."""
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
    strip.set_ylim(0, 1)
    strip.set_yticks([0.5], ["class"], fontsize=8)
    strip.tick_params(bottom=False, labelbottom=False, left=False)
    for side in strip.spines.values():
        side.set_visible(False)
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
        line(speed, bit, color="#08519c", linewidth=0.9, label="bit speed (estimated)")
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
    values = [100 * (_real(fractions.get(k)) or 0.0) for k in LABELS]
    fig = _figure(_HALF_IN, 3.0)
    ax = fig.add_axes((0.2, 0.17, 0.72, 0.78))
    y = np.arange(len(LABELS))[::-1]
    ax.barh(y, values, color=[COLOURS[k] for k in LABELS], height=0.72, linewidth=0)
    for yi, v in zip(y, values):
        ax.text(v + 1.2, yi, f"{v:.0f} %" if v >= 0.5 or v == 0 else "<1 %", va="center", fontsize=8.5,
                color="#333333")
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


# --------------------------------------------------------------------------- HTML

_CSS = """
*{box-sizing:border-box}
body{margin:0;background:#f4f5f7;color:#1d1f23;font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",Arial,sans-serif}
main{max-width:1240px;margin:0 auto;padding:14px 20px 40px}
h1{font-size:21px;margin:4px 0 2px}
h2{font-size:18px;margin:26px 0 6px;padding-top:10px;border-top:2px solid #d5d9de}
h3{font-size:14.5px;margin:4px 2px 6px}
.sub{color:#5b6270;margin:0 0 10px;font-size:13px}
.verdict{font-size:15.5px;margin:6px 0 10px}
.cards{display:flex;flex-wrap:wrap;gap:8px;margin:8px 0 6px}
.card{flex:1 1 0;background:#fff;border:1px solid #dde0e5;border-radius:6px;padding:6px 12px;min-width:140px}
.card .k{font-size:11.5px;color:#5b6270;text-transform:uppercase;letter-spacing:.03em}
.card .v{font-size:20px;font-weight:650}
.card .n{font-size:12px;color:#5b6270}
.card.sev .v{font-size:21px;text-transform:uppercase}
.card.sev .k,.card.sev .n{color:inherit;opacity:.85}
.panel{background:#fff;border:1px solid #dde0e5;border-radius:6px;padding:8px;margin:8px 0}
.fig{display:block;max-width:100%;height:auto}
.legend{display:flex;flex-wrap:wrap;gap:4px 14px;font-size:12.5px;padding:2px 6px 2px}
.legend span{white-space:nowrap}
.sw{display:inline-block;width:12px;height:12px;border-radius:2px;vertical-align:-1px;margin-right:4px;border:1px solid rgba(0,0,0,.15)}
.row{display:flex;flex-wrap:wrap;gap:12px}
.row>.panel,.row>.col{flex:1 1 560px;min-width:0}
.col>.panel:first-child{margin-top:8px}
table{border-collapse:collapse;font-size:13px;width:100%}
th,td{text-align:left;padding:3px 8px;border-bottom:1px solid #eceef1;vertical-align:top}
th{color:#5b6270;font-weight:600}
td.r,th.r{text-align:right;font-variant-numeric:tabular-nums}
.kv td:first-child{color:#5b6270;width:42%}
.chip{display:inline-block;padding:0 7px;border-radius:9px;font-size:12px;font-weight:600;line-height:18px}
.nw{white-space:nowrap}
.t{color:#5b6270;font-size:11.5px}
.note{color:#5b6270;font-size:13px;margin:4px 2px}
.scroll{max-height:460px;overflow:auto}
ul.warn{margin:4px 0;padding-left:20px}
ol.hist{margin:4px 0;padding-left:22px}
code{font-family:"DejaVu Sans Mono",Menlo,Consolas,monospace;font-size:12.5px}
a{color:#0b5cad}
@media print{body{background:#fff}.panel{break-inside:avoid}.scroll{max-height:none;overflow:visible}}
"""


def _chip(label: Any) -> str:
    if label is None:
        return "—"
    name = _label(label)
    fg = "#222" if name in _DARK_TEXT or name == "unknown" else "#fff"
    return f'<span class="chip" style="background:{_colour(name)};color:{fg}">{_e(label)}</span>'


def _swatch(label: str) -> str:
    return f'<span class="sw" style="background:{_colour(label)}"></span>'


def _legend(doc: Mapping[str, Any]) -> str:
    fractions = doc.get("severity_fraction") if isinstance(doc.get("severity_fraction"), Mapping) else {}
    items = []
    for label in LABELS:
        share = _real(fractions.get(label))
        if label in SEVERITIES or (share or 0) > 0:
            items.append(f"<span>{_swatch(label)}{label} {_pct(share) if share is not None else '—'}</span>")
    return f'<div class="legend">{"".join(items)}</div>'


def _verdict(doc: Mapping[str, Any]) -> str:
    """One sentence: how severe, for how long, when."""
    overall = doc.get("overall") if isinstance(doc.get("overall"), Mapping) else {}
    severity, worst = overall.get("severity"), overall.get("worst")
    duration = _duration(doc.get("duration_s"))
    if severity is None:
        return (f"No window of this {duration} log could be classified (the rotary stopped, the log has gaps, "
                "or the estimate never settled).")
    share = _share(doc, _STICK_SLIP)
    events = _events(doc)
    start = _start(doc)
    head = f"<b>{_e(str(severity).capitalize())}</b> overall (median window SSI {_num(overall.get('ssi'), '.2f')}), " \
           f"worst window <b>{_e(worst)}</b>"
    if not events:
        tail = f"no stick-slip event; moderate or worse during {_pct(share)} of the {duration} log."
        return f"{head}: {tail}"

    def when(t: Any) -> str:
        clock = _clock(start, t)
        return _e(clock) if clock else _duration(t)

    longest = max(events, key=lambda e: (_real(e.get("t_end")) or 0) - (_real(e.get("t_start")) or 0))
    span = f"from {when(longest.get('t_start'))} to {when(longest.get('t_end'))}"
    if len(events) == 1:
        what = f"in one event {span}"
    else:
        length = _duration((_real(longest.get("t_end")) or 0) - (_real(longest.get("t_start")) or 0))
        what = f"in {len(events)} events, the longest ({length}) {span}"
    return f"{head}: stick-slip (moderate or worse) during {_pct(share)} of the {duration} log, {what}."


def _card(key: str, value: str, note: str = "", cls: str = "", style: str = "") -> str:
    attr = f' style="{style}"' if style else ""
    return (f'<div class="card {cls}"{attr}><div class="k">{key}</div><div class="v">{value}</div>'
            f'<div class="n">{note}</div></div>')


def _cards(doc: Mapping[str, Any]) -> str:
    overall = doc.get("overall") if isinstance(doc.get("overall"), Mapping) else {}

    def severity_card(key: str, label: Any, note: str) -> str:
        if label is None:
            return _card(key, "—", note)
        name = _label(label)
        fg = "#222" if name in _DARK_TEXT or name == "unknown" else "#fff"
        return _card(key, _e(label), note, "sev", f"background:{_colour(name)};color:{fg};border-color:{_colour(name)}")

    events = _events(doc)
    natural = doc.get("natural_period_s")
    return "".join([
        severity_card("overall severity", overall.get("severity"), f"median SSI {_num(overall.get('ssi'), '.2f')}"),
        severity_card("worst window", overall.get("worst"), "highest window class"),
        _card("stick-slip time", _pct(_share(doc, _STICK_SLIP)), "moderate or worse"),
        _card("events", str(len(events)), "runs of windows above mild"),
        _card("period", _num(doc.get("period_s"), ".3g", " s"),
              f"torque {_num(doc.get('torque_period_s'), '.3g', ' s')} · natural {_num(natural, '.3g', ' s')}"),
        _card("bit stuck", _pct(overall.get("stick_fraction")), "share of classified time"),
        _card("warnings", str(len(_list(doc.get("warnings")))), "from reading and estimating"),
    ])


def _kv(rows: Iterable[tuple[str, str]]) -> str:
    body = "".join(f"<tr><td>{k}</td><td>{v}</td></tr>" for k, v in rows)
    return f'<table class="kv">{body}</table>'


def _summary_table(doc: Mapping[str, Any]) -> str:
    overall = doc.get("overall") if isinstance(doc.get("overall"), Mapping) else {}
    start = _get(doc, "source", "start_time")
    return _kv([
        ("source", f"<code>{_e(_get(doc, 'source', 'path'))}</code>"),
        ("reader", _e(_get(doc, "source", "reader"))),
        ("start time", _e(start) if start else "— (not in the log)"),
        ("duration", f"{_duration(doc.get('duration_s'))} ({_num(doc.get('duration_s'), '.6g', ' s')})"),
        ("samples", _num(doc.get("samples"), ",.0f")),
        ("sample rate", _num(doc.get("sample_rate_hz"), ".4g", " Hz")),
        ("overall severity (median window)", _chip(overall.get("severity"))),
        ("SSI (median window)", _num(overall.get("ssi"), ".3f")),
        ("worst window", _chip(overall.get("worst"))),
        ("period from bit speed", _num(doc.get("period_s"), ".4g", " s")),
        ("period from surface torque", _num(doc.get("torque_period_s"), ".4g", " s")),
        ("first natural period of the string", _num(doc.get("natural_period_s"), ".4g", " s")),
        ("stick fraction", _pct(overall.get("stick_fraction"))),
        ("events", str(len(_events(doc)))),
        ("warnings", str(len(_list(doc.get("warnings"))))),
        ("windows", f"{len(_list(doc.get('windows')))} of {_num(_get(doc, 'detector', 'window_s'), 'g', ' s')}"),
        ("bit speed classified", _e(_get(doc, "detector", "bit_speed_source") or "—")),
        ("written by", f"drillscope {_e(doc.get('drillscope_version'))}"),
    ])


def _events_table(doc: Mapping[str, Any]) -> str:
    events = _events(doc)
    if not events:
        return '<p class="note">No stick-slip event (two or more consecutive windows above mild).</p>'
    start = _start(doc)
    unit = f" ({_zone_name(start.tzinfo, start)})" if start else " [s]"
    head = (f"<tr><th class=r>#</th><th class=r>start{unit}</th><th class=r>end{unit}</th>"
            "<th class=r>duration</th><th>worst class</th><th class=r>period [s]</th><th class=r>windows</th></tr>")

    def when(t: Any) -> str:
        clock = _clock(start, t)
        if clock is None:
            return _num(t, ".6g")
        return f'<span class="nw">{_e(clock)}</span><br><span class="t">t = {_num(t, ".6g")} s</span>'

    rows = []
    for n, e in enumerate(events, start=1):
        a, b = _real(e.get("t_start")), _real(e.get("t_end"))
        rows.append(f"<tr><td class=r>{n}</td><td class=r>{when(e.get('t_start'))}</td>"
                    f"<td class=r>{when(e.get('t_end'))}</td>"
                    f"<td class='r nw'>{_duration(b - a) if a is not None and b is not None else '—'}</td>"
                    f"<td>{_chip(e.get('worst'))}</td><td class=r>{_num(e.get('period_s'), '.4g')}</td>"
                    f"<td class=r>{_num(e.get('windows'), 'g')}</td></tr>")
    scroll = " scroll" if len(events) > 15 else ""
    return f'<div class="tablewrap{scroll}"><table class="events">{head}{"".join(rows)}</table></div>'


def _flatten(value: Any, prefix: str = "") -> list[tuple[str, str]]:
    """Settings as (dotted key, escaped value) rows."""
    if isinstance(value, Mapping):
        rows: list[tuple[str, str]] = []
        for key, item in value.items():
            rows.extend(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
        return rows
    if isinstance(value, (list, tuple)):
        shown = ", ".join(_num(v, ".6g") if _real(v) is not None else _e(v) for v in value)
        return [(_e(prefix), shown or "—")]
    if isinstance(value, bool):
        return [(_e(prefix), "yes" if value else "no")]
    return [(_e(prefix), _num(value, ".6g") if _real(value) is not None else ("—" if value is None else _e(value)))]


def _warnings(doc: Mapping[str, Any]) -> str:
    items = _list(doc.get("warnings"))
    if not items:
        return '<p class="note">None: the reader and the estimator repaired nothing.</p>'
    body = "".join(f"<li>{_e(w)}</li>" for w in items)
    return f'<ul class="warn">{body}</ul>'


def _history(doc: Mapping[str, Any]) -> str:
    items = _list(doc.get("history"))
    if not items:
        return '<p class="note">No history recorded.</p>'
    return f'<ol class="hist">{"".join(f"<li>{_e(h)}</li>" for h in items)}</ol>'


def _log_section(result: Result, anchor: str, heading: str | None) -> str:
    """One log's part of the page; ``heading`` None when it is the page's only log."""
    doc = result.summary
    windows = _windows(doc)
    start = _start(doc)
    duration = _real(doc.get("duration_s"))
    t = result.estimates.get("time_s") if isinstance(result.estimates, Mapping) else None
    t_arr = np.asarray(t, dtype=float) if t is not None else np.empty(0)
    lo = float(np.nanmin(t_arr)) if t_arr.size else (float(windows.t0[0]) if windows.t0.size else 0.0)
    hi = float(np.nanmax(t_arr)) if t_arr.size else (float(windows.t1[-1]) if windows.t1.size else 1.0)
    if windows.t1.size:
        lo, hi = min(lo, float(windows.t0[0])), max(hi, float(windows.t1[-1]))
    if not hi > lo:
        hi = lo + 1.0
    span = (lo, hi)
    axis = _axis_for(duration if duration is not None else hi - lo, start)
    parts = [f'<section id="{anchor}">']
    if heading is not None:
        parts.append(f"<h2>{heading}</h2>")
    parts.append(f'<p class="verdict">{_verdict(doc)}</p>')
    parts.append(f'<div class="cards">{_cards(doc)}</div>')
    if windows.t0.size:
        parts.append('<div class="panel"><h3>Severity over time (window SSI, coloured by class; events numbered as '
                     f'in the table below)</h3>{_img(_timeline_png(doc, windows, axis, span), "severity timeline", _WIDTH_IN)}'
                     f'{_legend(doc)}</div>')
    else:
        parts.append('<p class="note">The summary holds no windows: no severity timeline.</p>')
    signals = _signals_png(result.estimates, windows, axis, span)
    if signals is not None:
        parts.append('<div class="panel"><h3>Surface speed and torque, with the estimated bit speed (±2σ band) and '
                     f'friction torque</h3>{_img(signals, "surface speed and torque with estimates", _WIDTH_IN)}</div>')
    else:
        parts.append('<p class="note">The estimates table is empty: no speed and torque figure.</p>')
    period = (_img(_period_png(doc, windows, axis), "period against the natural period", _HALF_IN)
              if windows.t0.size else '<p class="note">No windows: no periods.</p>')
    parts.append('<div class="row"><div class="col">'
                 f'<div class="panel"><h3>Summary</h3>{_summary_table(doc)}</div>'
                 f'<div class="panel"><h3>Events</h3>{_events_table(doc)}</div></div><div class="col">'
                 f'<div class="panel"><h3>Time share per class</h3>'
                 f'{_img(_histogram_png(doc), "time share per class", _HALF_IN)}</div>'
                 f'<div class="panel"><h3>Stick-slip period against the natural period</h3>{period}</div>'
                 '</div></div>')
    warnings = f'<div class="panel"><h3>Warnings</h3>{_warnings(doc)}</div>'
    if windows.depth is not None:
        depth = _img(_depth_png(doc, windows), "severity over depth", _HALF_IN)
        parts.append(f'<div class="row"><div class="panel"><h3>Severity over depth</h3>{depth}</div>{warnings}</div>')
    else:
        parts.append('<p class="note depth">Severity over depth: the windows carry no depth (<code>depth_m</code>), '
                     'so that figure is left out.</p>')
        parts.append(warnings)
    estimator, detector = doc.get("estimator"), doc.get("detector")
    parts.append('<div class="row">'
                 f'<div class="panel"><h3>Estimator settings</h3>{_kv(_flatten(estimator)) if estimator else "—"}</div>'
                 f'<div class="panel"><h3>Detector settings</h3>{_kv(_flatten(detector)) if detector else "—"}</div>'
                 '</div>')
    parts.append(f'<div class="panel"><h3>Processing history</h3>{_history(doc)}</div>')
    parts.append("</section>")
    return "".join(parts)


def _overview(results: Sequence[Result]) -> str:
    """The fleet overview: totals, one timeline across the logs, one table row per log."""
    total = sum(_real(r.summary.get("duration_s")) or 0.0 for r in results)
    events = sum(len(_events(r.summary)) for r in results)
    worst = [(_get(r.summary, "overall", "worst")) for r in results]
    ranked = [w for w in worst if w in SEVERITIES]
    worst_all = max(ranked, key=SEVERITIES.index) if ranked else None
    stick = sum(_share(r.summary, _STICK_SLIP) * (_real(r.summary.get("duration_s")) or 0.0) for r in results)
    worst_logs = [r.name for r, w in zip(results, worst) if w == worst_all] if worst_all else []
    shown = ", ".join(_e(n) for n in worst_logs[:3]) + (f" and {len(worst_logs) - 3} more" if len(worst_logs) > 3 else "")
    verdict = (f"{len(results)} logs, {_duration(total)} in all: stick-slip (moderate or worse) during "
               f"{_pct(stick / total) if total > 0 else '—'} of the time, {events} events; worst window "
               f"<b>{_e(worst_all) if worst_all else '—'}</b>{f' (in {shown})' if worst_all else ''}.")
    head = ("<tr><th>log</th><th>start</th><th class=r>duration</th><th>overall</th><th>worst</th>"
            "<th class=r>SSI</th><th class=r>period [s]</th><th class=r>stick fraction</th>"
            "<th class=r>stick-slip time</th><th class=r>events</th><th class=r>warnings</th></tr>")
    rows = []
    for i, r in enumerate(results, start=1):
        doc = r.summary
        start = _get(doc, "source", "start_time")
        rows.append(f'<tr><td><a href="#log-{i}">{_e(r.name)}</a></td><td>{_e(start) if start else "—"}</td>'
                    f"<td class=r>{_duration(doc.get('duration_s'))}</td><td>{_chip(_get(doc, 'overall', 'severity'))}</td>"
                    f"<td>{_chip(_get(doc, 'overall', 'worst'))}</td><td class=r>{_num(_get(doc, 'overall', 'ssi'), '.2f')}</td>"
                    f"<td class=r>{_num(doc.get('period_s'), '.4g')}</td>"
                    f"<td class=r>{_pct(_get(doc, 'overall', 'stick_fraction'))}</td>"
                    f"<td class=r>{_pct(_share(doc, _STICK_SLIP))}</td><td class=r>{len(_events(doc))}</td>"
                    f"<td class=r>{len(_list(doc.get('warnings')))}</td></tr>")
    legend = "".join(f"<span>{_swatch(k)}{k}</span>" for k in LABELS)
    return ('<section id="overview">'
            f'<p class="verdict">{verdict}</p>'
            f'<div class="panel"><h3>Severity of every window, all logs</h3>'
            f'{_img(_overview_png(results), "severity timeline of all logs", _WIDTH_IN)}'
            f'<div class="legend">{legend}</div></div>'
            f'<div class="panel"><h3>Logs</h3><div class="tablewrap"><table>{head}{"".join(rows)}</table></div></div>'
            "</section>")


def render_report(results: Sequence[Result], *, title: str | None = None) -> str:
    """The post-well report as one self-contained HTML page.

    Parameters
    ----------
    results : sequence of Result
        One or more analysed logs. They are shown ordered by start time
        (:func:`order_results`): logs with a start time first, earliest first; the others
        after them, in the given order.
    title : str, optional
        The page title (default: ``Stick-slip report: <name>``, or ``... <n> logs``).

    Returns
    -------
    str
        The HTML, with every figure embedded as a base64 PNG and no external reference.
    """
    if not results:
        raise ValueError("render_report needs at least one result")
    ordered = order_results(results)
    if title is None:
        title = f"Stick-slip report: {ordered[0].name}" if len(ordered) == 1 else f"Stick-slip report: {len(ordered)} logs"
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f'<meta name="generator" content="drillscope {_e(__version__)}">',
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body><main>",
        f"<h1>{_e(title)}</h1>",
    ]
    if len(ordered) == 1:
        doc = ordered[0].summary
        parts.append(f'<p class="sub">{_e(_get(doc, "source", "path"))} · {_duration(doc.get("duration_s"))} · '
                     f'{_num(doc.get("sample_rate_hz"), ".4g", " Hz")} · drillscope {_e(__version__)}</p>')
        parts.append(_log_section(ordered[0], "log-1", None))
    else:
        links = " · ".join(f'<a href="#log-{i}">{_e(r.name)}</a>' for i, r in enumerate(ordered, start=1))
        parts.append(f'<p class="sub">Logs, by start time: {links} · drillscope {_e(__version__)}</p>')
        parts.append(_overview(ordered))
        for i, r in enumerate(ordered, start=1):
            parts.append(_log_section(r, f"log-{i}", f"{i}. {_e(r.name)}"))
    parts.append("</main></body></html>\n")
    return "\n".join(parts)
