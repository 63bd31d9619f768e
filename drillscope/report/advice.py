"""The report's "What would have avoided it" section (issue 29): per stand, the advice of
``summary.json`` (``stands[].advice`` and the top-level ``advice`` block, docs/formats.md).

For each advised stand its operating map (the predicted SSI class over the grid of surface
speed and WOB around the logged point, in the class colours of the whole report), the logged
and the advised point marked and labelled, and the predicted SSI with each controller; a
table of the logged and advised points with their predicted classes; the stands without
advice with their reasons. A summary without advice gets one sentence saying how to compute
it instead.

Every number drawn is the summary's; a missing or malformed value shows as a dash.
"""

from __future__ import annotations

import re
from collections import Counter
from typing import Any, Mapping, Sequence

import numpy as np

from ..detect.windows import SEVERITIES, severity_of
from .figures import _figure, _img, _plain, _png, _style
from .values import (
    _DARK_TEXT,
    _KLBF,
    COLOURS,
    _colour,
    _e,
    _label,
    _list,
    _num,
    _real,
    _thresholds,
    _units,
)

__all__ = ["advice_section", "advice_map_png", "advice_map_figure", "MANY"]

#: From this many advised stands on, the maps are drawn small (a compact grid of small
#: multiples, no SSI written in the cells); below it, larger with each cell's SSI.
MANY = 5
_LARGE_IN, _SMALL_IN = (4.6, 3.5), (2.75, 2.35)  # map figure sizes [in]
_LOGGED, _ADVISED = "#ffffff", "#111111"  # the two markers' fill colours


def _advice(row: Mapping[str, Any]) -> Mapping[str, Any] | None:
    found = row.get("advice")
    return found if isinstance(found, Mapping) else None


def _advised(advice: Mapping[str, Any]) -> bool:
    """A stand's advice holds a point (no ``reason`` why there is none)."""
    return advice.get("reason") is None


def _stands(doc: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    return [r for r in _list(doc.get("stands")) if isinstance(r, Mapping)]


def _chip(label: Any) -> str:
    if not isinstance(label, str) or not label:
        return "—"
    name = _label(label)
    fg = "#222" if name in _DARK_TEXT or name == "unknown" else "#fff"
    return f'<span class="chip" style="background:{_colour(name)};color:{fg}">{_e(label)}</span>'


def _controller(name: Any) -> str:
    return _e(name) if isinstance(name, str) and name else "the logged one"


def _depth(row: Mapping[str, Any]) -> str:
    return f"{_num(row.get('depth_start_m'), '.1f')}–{_num(row.get('depth_end_m'), '.1f')}"


def _stand_name(row: Mapping[str, Any]) -> str:
    return f"stand {_num(row.get('stand'), 'g')}"


# --------------------------------------------------------------------------- the map


def _grid(advice: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[list[Any]]] | None:
    """The map's RPM [rpm] and WOB [N] values and its SSI and class per cell (rows per WOB,
    columns per RPM), or None when its axes and its SSI rows do not fit together."""
    found = advice.get("map")
    if not isinstance(found, Mapping):
        return None

    def axis(key: str) -> np.ndarray:
        return np.array([v if (v := _real(x)) is not None else np.nan for x in _list(found.get(key))], dtype=float)

    rpm, wob = axis("rpm"), axis("wob_n")
    rows = _list(found.get("ssi"))
    if not rpm.size or not wob.size or len(rows) != wob.size or not np.isfinite(rpm).all() \
            or not np.isfinite(wob).all():
        return None
    ssi = np.full((wob.size, rpm.size), np.nan)
    for i, row in enumerate(rows):
        for j, x in enumerate(_list(row)[:rpm.size]):
            ssi[i, j] = v if (v := _real(x)) is not None else np.nan
    classes = _list(found.get("class"))
    labels = [[(_list(classes[i])[j] if i < len(classes) and j < len(_list(classes[i])) else None)
               for j in range(rpm.size)] for i in range(wob.size)]
    return rpm, wob, ssi, labels


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around sorted cell centres (half-way between neighbours; a lone centre ±5 %)."""
    if centres.size == 1:
        half = max(abs(float(centres[0])) * 0.05, 1e-6)
        return np.array([centres[0] - half, centres[0] + half])
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def _cell_classes(doc: Mapping[str, Any], ssi: np.ndarray, labels: list[list[Any]]) -> list[list[str]]:
    """Each cell's class: the map's, else the class of its SSI under the detector's
    thresholds; ``unknown`` (the neutral colour) where it has neither."""
    thresholds = tuple(_thresholds(doc))

    def one(label: Any, value: float) -> str:
        if isinstance(label, str) and label in SEVERITIES:
            return label
        return severity_of(value, thresholds) if np.isfinite(value) else "unknown"

    return [[one(labels[i][j], float(ssi[i, j])) for j in range(ssi.shape[1])] for i in range(ssi.shape[0])]


def advice_map_png(doc: Mapping[str, Any], row: Mapping[str, Any], *, small: bool = False) -> str | None:
    """:func:`advice_map_figure` as a base64 PNG."""
    fig = advice_map_figure(doc, row, small=small)
    return None if fig is None else _png(fig)


def advice_map_figure(doc: Mapping[str, Any], row: Mapping[str, Any], *, small: bool = False):  # type: ignore[no-untyped-def]
    """One stand's operating map: the predicted class per cell of RPM × WOB, the logged point
    (white circle) and the advised one (black star), each labelled; ``small`` for the compact
    grid (no SSI in the cells). None when the stand's advice has no readable map."""
    from matplotlib import patheffects
    from matplotlib.colors import to_rgb

    advice = _advice(row)
    grid = _grid(advice) if advice is not None else None
    if grid is None:
        return None
    rpm, wob, ssi, labels = grid
    order_x, order_y = np.argsort(rpm, kind="stable"), np.argsort(wob, kind="stable")
    rpm, wob = rpm[order_x], wob[order_y] * 1e-3  # [rpm], [kN]
    ssi = ssi[np.ix_(order_y, order_x)]
    labels = [[labels[i][j] for j in order_x] for i in order_y]
    classes = _cell_classes(doc, ssi, labels)
    colours = np.array([[to_rgb(_colour(k)) for k in row] for row in classes]).reshape(*ssi.shape, 3)
    width, height = _SMALL_IN if small else _LARGE_IN
    fig = _figure(width, height)
    ax = fig.add_axes((0.2, 0.17, 0.74, 0.74) if small else (0.14, 0.13, 0.8, 0.8))
    xe, ye = _edges(rpm), _edges(wob)
    ax.pcolormesh(xe, ye, colours, shading="flat", edgecolors="white", linewidth=0.6)
    fontsize = 6.5 if small else 8
    if not small and rpm.size <= 9 and wob.size <= 9:  # each cell's SSI in its upper part, clear of the markers
        for i in range(wob.size):
            for j in range(rpm.size):
                if np.isfinite(ssi[i, j]):
                    ax.text(rpm[j], ye[i + 1] - 0.08 * (ye[i + 1] - ye[i]), f"{ssi[i, j]:.2f}", ha="center",
                            va="top", fontsize=7,
                            color="#222222" if classes[i][j] in _DARK_TEXT | {"unknown"} else "white")
    halo = [patheffects.withStroke(linewidth=2.4, foreground="white")]
    found = advice.get("map") if isinstance(advice.get("map"), Mapping) else {}
    torque = found.get("wob_source") == "torque"  # no WOB logged: the map's axis is the torque's weight
    at = _real(found.get("wob_at_logged_n")) if torque else None
    points = [("logged", _real(advice.get("rpm_logged")), _real(advice.get("wob_logged_n")) or at, "o", _LOGGED),
              ("advised", _real(advice.get("rpm_advised")), _real(advice.get("wob_advised_n")) or at, "*", _ADVISED)]
    shown = [(name, x, y * 1e-3, marker, fill) for name, x, y, marker, fill in points
             if x is not None and y is not None]
    same = len(shown) == 2 and shown[0][1:3] == shown[1][1:3]  # advice by a controller alone, at the logged point
    controller = advice.get("controller")
    for name, x, y, marker, fill in shown:
        ax.plot([x], [y], marker, markersize=(11 if marker == "*" else 7) * (0.8 if small else 1.0),
                markerfacecolor=fill, markeredgecolor="#111111" if fill == _LOGGED else "white",
                markeredgewidth=1.0, zorder=5, clip_on=False)
        if same and name == "logged":
            continue  # one label for both
        if same:
            name = "logged = advised" + (f", {_plain(controller, 16)}" if isinstance(controller, str) and not small
                                         else "")
        # the label level with its marker (clear of the cells' SSI in their upper part), to the
        # right unless it would leave the map
        right = x < xe[0] + (0.6 if not same else 0.4) * (xe[-1] - xe[0])
        ax.annotate(name, (x, y), xytext=(8 if right else -8, 0), textcoords="offset points",
                    ha="left" if right else "right", va="center", fontsize=fontsize + 0.5, fontweight="bold",
                    color="#111111", path_effects=halo, zorder=6)
    xs = [p[1] for p in shown] + [xe[0], xe[-1]]
    ys = [p[2] for p in shown] + [ye[0], ye[-1]]
    ax.set_xlim(min(xs), max(xs))
    ax.set_ylim(min(ys), max(ys))
    ax.set_xlabel("surface speed [rpm]", fontsize=fontsize + 0.5, labelpad=1)
    ax.set_ylabel("WOB the bit's torque shows [kN]" if torque else "WOB [kN]", fontsize=fontsize + 0.5, labelpad=1)
    _style(ax, grid=False)
    ax.tick_params(labelsize=fontsize)
    from matplotlib.ticker import MaxNLocator

    for axis, values in ((ax.xaxis, rpm), (ax.yaxis, wob)):  # ticks on the grid's own values where they fit
        if values.size <= (5 if small else 8):
            axis.set_ticks(values, [f"{v:.0f}" for v in values])
        else:
            axis.set_major_locator(MaxNLocator(4 if small else 6))
    return fig


# --------------------------------------------------------------------------- the HTML


def _controllers(advice: Mapping[str, Any]) -> str:
    """The predicted SSI at the logged point with the logged controller and with each other
    one, the advised one in bold: "logged 1.31 · softtorque 0.42 · ztorque 0.18"."""
    found = advice.get("ssi_predicted_controller")
    found = found if isinstance(found, Mapping) else {}
    chosen = advice.get("controller")
    parts = [] if "logged" in found else [f"logged {_num(advice.get('ssi_predicted_logged'), '.2f')}"]
    for name, ssi in found.items():
        text = f"{_e(name)} {_num(ssi, '.2f')}"
        parts.append(f"<b>{text}</b>" if name == chosen else text)
    return " · ".join(parts)


def _map_cell(doc: Mapping[str, Any], row: Mapping[str, Any], small: bool) -> str:
    advice = _advice(row) or {}
    png = advice_map_png(doc, row, small=small)
    name = f"{_stand_name(row)}, {_depth(row)} m"
    figure = (_img(png, f"operating map of {name}", (_SMALL_IN if small else _LARGE_IN)[0]) if png is not None
              else '<p class="note">No readable map in its advice.</p>')
    controller = advice.get("controller")
    weight = ("WOB unchanged (not logged)" if advice.get("wob_source") == "torque"
              else _num(_kn(advice.get("wob_advised_n")), ".0f", " kN"))
    change = (f"advised: {_num(advice.get('rpm_advised'), '.0f', ' rpm')}, {weight}"
              + (f", with {_e(controller)}" if isinstance(controller, str) and controller else ""))
    return (f'<figure class="advice-map"><figcaption><b>{_e(name)}</b><br><span class="t">{change} · predicted '
            f'SSI per controller: {_controllers(advice)}</span></figcaption>{figure}</figure>')


def _kn(newtons: Any) -> float | None:
    value = _real(newtons)
    return None if value is None else value * 1e-3


def _ssi_class(ssi: Any, label: Any) -> str:
    return f'<span class="nw">{_chip(label)} {_num(ssi, ".2f")}</span>'


def _observed(a: Mapping[str, Any]) -> str:
    """The observed class, with its median SSI ± the median's standard error where known."""
    ssi, se = _real(a.get("ssi_observed")), _real(a.get("ssi_observed_se"))
    if ssi is None:
        return _chip(a.get("class_observed"))
    spread = f" ± {se:.2f}" if se is not None else ""
    return f'<span class="nw">{_chip(a.get("class_observed"))} {ssi:.2f}{spread}</span>'


def _advised_table(rows: Sequence[Mapping[str, Any]]) -> str:
    head = ("<tr><th class=r>stand</th><th class=r>depth [m]</th><th>string</th>"
            "<th class=r>logged RPM [rpm]</th><th class=r>logged WOB [kN] / [klbf]</th>"
            "<th>predicted there (SSI, as the log's estimate)</th><th>observed (SSI ± s.e.)</th>"
            "<th class=r>advised RPM [rpm]</th><th class=r>advised WOB [kN] / [klbf]</th>"
            "<th>predicted there (SSI)</th><th>advised controller</th><th class=r>its predicted SSI</th></tr>")
    body = []
    for row in rows:
        a = _advice(row) or {}
        controller = a.get("controller")
        by = a.get("ssi_predicted_controller") if isinstance(a.get("ssi_predicted_controller"), Mapping) else {}
        its = _num(by.get(controller), ".2f") if isinstance(controller, str) and controller else "—"
        body.append(
            f"<tr><td class=r>{_num(row.get('stand'), 'g')}</td><td class='r nw'>{_depth(row)}</td>"
            f"<td>{_e(a.get('string_source') or '—')}</td>"
            f"<td class=r>{_num(a.get('rpm_logged'), '.0f')}</td>"
            f"<td class='r nw'>{_units(_real(a.get('wob_logged_n')), 1e3, '.1f', _KLBF, '.1f')}</td>"
            f"<td>{_ssi_class(a.get('ssi_predicted_logged'), a.get('class_predicted_logged'))}</td>"
            f"<td>{_observed(a)}</td>"
            f"<td class=r>{_num(a.get('rpm_advised'), '.0f')}</td>"
            f"<td class='r nw'>{_units(_real(a.get('wob_advised_n')), 1e3, '.1f', _KLBF, '.1f')}</td>"
            f"<td>{_ssi_class(a.get('ssi_predicted_advised'), a.get('class_predicted_advised'))}</td>"
            f"<td>{_e(controller) if isinstance(controller, str) and controller else 'no change'}</td>"
            f"<td class=r>{its}</td></tr>")
    return (f'<div class="tablewrap full"><table class="advised"><thead>{head}</thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')


def _without_table(rows: Sequence[Mapping[str, Any]]) -> str:
    head = ("<tr><th class=r>stand</th><th class=r>depth [m]</th><th>observed (SSI ± s.e.)</th><th>string</th>"
            "<th>why there is no advice</th></tr>")
    body = "".join(
        f"<tr><td class=r>{_num(r.get('stand'), 'g')}</td><td class='r nw'>{_depth(r)}</td>"
        f"<td>{_observed(_advice(r) or {})}</td>"
        f"<td>{_e((_advice(r) or {}).get('string_source') or '—')}</td>"
        f"<td class=reason>{_e((_advice(r) or {}).get('reason'))}</td></tr>" for r in rows)
    return (f'<div class="tablewrap full"><table class="without"><thead>{head}</thead>'
            f'<tbody>{body}</tbody></table></div>')


def _aside(block: Mapping[str, Any], key: str, counted: int, what: str = "") -> str:
    """Where the advice block's own count ``key`` (a number, or a list's length) differs from
    the ``counted`` stands (those drawn), that count in brackets; else nothing."""
    value = block.get(key)
    value = len(value) if isinstance(value, (list, tuple)) else _real(value)
    if value is None or value == counted:
        return ""
    return f" (the advice block says {_num(value, 'g')}{f' {what}' if what else ''})"


_SAID = ("stands_advised", "stands_without", "without_advice", "stands_considered", "controllers", "grid", "seconds")


def _facts(block: Mapping[str, Any]) -> str:
    """The advice block's other keys (controllers, grid, time taken, and any more) as one
    line; lists of objects (the stands without advice) are the tables' and left out here."""
    parts = []
    controllers = block.get("controllers")
    if isinstance(controllers, (list, tuple)):
        parts.append(f"controllers simulated: {', '.join(_e(c) for c in controllers) or '—'}")
    if block.get("grid") is not None:
        parts.append(f"grid: {_flat(block['grid'])}")
    if _real(block.get("seconds")) is not None:
        parts.append(f"computed in {_num(block.get('seconds'), '.3g', ' s')}")
    for key, value in block.items():
        listed = isinstance(value, (list, tuple)) and any(isinstance(v, Mapping) for v in value)
        if key not in _SAID and not listed and value is not None:
            parts.append(f"{_e(str(key).replace('_', ' '))}: {_flat(value)}")
    return f'<p class="note advice-facts">{"; ".join(parts)}.</p>' if parts else ""


def _flat(value: Any) -> str:
    """Any JSON value as short escaped text: mappings as ``key value`` pairs, lists comma-separated."""
    if isinstance(value, Mapping):
        return " · ".join(f"{_e(str(k).replace('_', ' '))} {_flat(v)}" for k, v in value.items()) or "—"
    if isinstance(value, (list, tuple)):
        return ", ".join(_flat(v) for v in value) or "—"
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return _num(value, ".6g") if _real(value) is not None else _e(value)


def _summary(doc: Mapping[str, Any], advised: Sequence[Mapping[str, Any]],
             without: Sequence[Mapping[str, Any]], unassessed: int) -> str:
    block = doc.get("advice") if isinstance(doc.get("advice"), Mapping) else {}
    controllers = sum(1 for r in advised if isinstance((_advice(r) or {}).get("controller"), str))
    smooth = sum(1 for r in advised if (_advice(r) or {}).get("class_predicted_advised") in SEVERITIES[:2])
    lead = (f"<b>{_stands_n(len(advised))} advised</b>{_aside(block, 'stands_advised', len(advised))}, "
            f"<b>{len(without)} without advice</b>"
            f"{_aside(block, 'stands_without' if 'stands_without' in block else 'without_advice', len(without))}"
            f"{_aside(block, 'stands_considered', len(advised) + len(without), 'considered')}")
    if unassessed:
        lead += (f"; {unassessed} other {'stand carries' if unassessed == 1 else 'stands carry'} no advice entry "
                 "(advice is computed for stands that stick-slip moderate or worse)")
    lead += "."
    if advised:
        lead += (f" Of the advised, {smooth} reach mild or none at the advised point (predicted), "
                 f"{len(advised) - controllers} by surface speed and WOB alone and {controllers} with a "
                 "damping controller.")
    return f'<p class="advice-lead">{lead}</p>{_reasons(without)}{_facts(block)}'


_FIGURE = re.compile(r"\d+(?:[.,]\d+)*|\b(?:" + "|".join(SEVERITIES) + r")\b")  # what differs between stands


def _reasons(without: Sequence[Mapping[str, Any]]) -> str:
    """The reasons why stands have no advice, grouped: the stands whose reasons differ only in
    their figures (numbers, classes) together, most stands first, each group with its stands;
    a group's reason with its figures as "…" where they differ (each stand's own in the table)."""
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for row in without:
        groups.setdefault(_FIGURE.sub("…", str((_advice(row) or {}).get("reason"))), []).append(row)
    items = []
    for template, rows in sorted(groups.items(), key=lambda g: -len(g[1])):
        texts = Counter(str((_advice(r) or {}).get("reason")) for r in rows)
        text = next(iter(texts)) if len(texts) == 1 else template
        names = ", ".join(_num(r.get("stand"), "g") for r in rows)
        items.append(f"<li><b>{_stands_n(len(rows))}</b> ({names}): {_e(text)}</li>")
    return f'<ul class="reasons">{"".join(items)}</ul>' if items else ""


def _stands_n(n: int) -> str:
    return f"{n} stand" if n == 1 else f"{n} stands"


def _legend() -> str:
    classes = "".join(f'<span><span class="sw" style="background:{COLOURS[k]}"></span>{k}</span>' for k in SEVERITIES)
    return ('<div class="legend">'
            f'<span class="lt">predicted class:</span>{classes}'
            '<span><span class="mk">○</span>logged point</span><span><span class="mk">★</span>advised point</span>'
            "</div>")


def advice_section(doc: Mapping[str, Any], anchor: str) -> str:
    """The section "What would have avoided it" for a log's stands: the summary of the advice
    (how many stands advised, how many not and why), one operating map per advised stand,
    the table of logged and advised points, and the stands without advice with their
    reasons. Without advice in the summary (no ``advice`` block and no stand with one), one
    sentence saying how to compute it."""
    stands = _stands(doc)
    with_entry = [r for r in stands if _advice(r) is not None]
    title = "<h3>What would have avoided it</h3>"
    if not isinstance(doc.get("advice"), Mapping) and not with_entry:
        return (f'<div class="panel advice missing" id="{anchor}-advice">{title}<p class="note">Advice was not '
                "computed for this log (the summary holds no <code>advice</code>): run "
                "<code>drillscope advise DIR</code> on its output folder, or analyze it with "
                "<code>drillscope analyze LOG --advise</code> (after <code>advise</code>, "
                "<code>drillscope report DIR</code> redraws this page).</p></div>")
    advised = [r for r in with_entry if _advised(_advice(r) or {})]
    without = [r for r in with_entry if not _advised(_advice(r) or {})]
    small = len(advised) >= MANY
    parts = [f'<div class="panel advice" id="{anchor}-advice">{title}',
             _summary(doc, advised, without, len(stands) - len(with_entry))]
    if advised:
        maps = "".join(_map_cell(doc, r, small) for r in advised)
        parts.append(f'<h3>Operating map per advised stand (predicted by the simulator)</h3>{_legend()}'
                     f'<div class="advice-maps{" small" if small else ""}">{maps}</div>')
        parts.append(f"<h3>Logged and advised points</h3>{_advised_table(advised)}")
    if without:
        parts.append(f"<h3>Stands without advice</h3>{_without_table(without)}")
    parts.append("</div>")
    return "".join(parts)
