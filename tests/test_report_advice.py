"""The report's "What would have avoided it" section (issue 29, item 3): per-stand advice of
``summary.json`` (``stands[].advice`` and the ``advice`` block) drawn as one operating map per
advised stand with the logged and the advised point, a table of both points, the stands
without advice with their reasons, and one sentence where the summary holds no advice; on a
summary built by hand in that schema and in headless Chromium."""

from __future__ import annotations

import copy
import html
import re

import numpy as np
import pytest
from test_report_rig import PNG, _chromium, _count, _pixels, _section, rig_doc

from drillscope.detect.windows import SEVERITIES, severity_of
from drillscope.report import COLOURS, Result, render_report, write_report
from drillscope.report.advice import MANY

THRESHOLDS = (0.2, 0.5, 1.0, 1.5)  # rig_doc's detector thresholds
RPM = [60.0, 80.0, 100.0, 120.0, 140.0, 160.0]  # the map's surface speeds [rpm]
WOB = [40e3, 60e3, 80e3, 100e3, 120e3]  # and weights on bit [N]
NO_STRING = "The string is not known at this depth: no geometry, and identify did not determine its period."
MISMATCH = "The simulator predicts mild at the logged point where moderate was observed, so its map is not trusted."


def _ssi(rpm: float, wob: float, scale: float) -> float:
    """A made-up map: worse with weight, better with speed [-]."""
    return round(scale * (wob / 80e3) * (110.0 / rpm) ** 2, 3)


def _advice(k: int, rpm: float, wob: float, controller: str | None = None) -> dict:
    """Stand ``k``'s advice at the logged point (``rpm`` [rpm], ``wob`` [N]): the nearest map
    point that the map predicts mild or none, or the logged point with ``controller``."""
    scale = 1.05 + 0.04 * k
    ssi = [[_ssi(r, w, scale) for r in RPM] for w in WOB]
    classes = [[severity_of(v, THRESHOLDS) for v in row] for row in ssi]
    logged = _ssi(rpm, wob, scale)
    if controller is None:
        rpm_a, wob_a = min(((r, w) for r in RPM for w in WOB if _ssi(r, w, scale) < THRESHOLDS[1]),
                           key=lambda p: (abs(p[0] - rpm) / 100, abs(p[1] - wob) / 80e3))
    else:
        rpm_a, wob_a = rpm, wob
    by = {"logged": logged, "softtorque": round(0.31 + 0.01 * k, 3), "ztorque": round(0.14 + 0.01 * k, 3)}
    advised = by[controller] if controller else _ssi(rpm_a, wob_a, scale)
    observed = severity_of(logged, THRESHOLDS)
    return {"rpm_logged": rpm, "wob_logged_n": wob, "ssi_predicted_logged": logged,
            "class_predicted_logged": observed, "class_observed": observed,
            "ssi_observed": round(logged + 0.02, 3), "ssi_observed_se": 0.04,
            "rpm_advised": rpm_a, "wob_advised_n": wob_a, "ssi_predicted_advised": advised,
            "class_predicted_advised": severity_of(advised, THRESHOLDS), "controller": controller,
            "ssi_predicted_controller": by,
            "map": {"rpm": RPM, "wob_n": WOB, "ssi": ssi, "class": classes},
            "friction": {"static_nm": 11_500.0 + 100 * k, "dynamic_nm": 7_900.0 + 50 * k},
            "string_source": "geometry" if k % 2 else "identify", "reason": None}


def _without(reason: str, observed: str = "moderate") -> dict:
    return {"rpm_logged": 120.0, "wob_logged_n": 80e3, "ssi_predicted_logged": None, "class_predicted_logged": None,
            "class_observed": observed, "rpm_advised": None, "wob_advised_n": None, "ssi_predicted_advised": None,
            "class_predicted_advised": None, "controller": None, "ssi_predicted_controller": {}, "map": None,
            "friction": {}, "string_source": None, "reason": reason}


def advice_doc(advised: int = 7, *, stands: int = 24) -> dict:
    """rig_doc with advice: the first ``advised`` stands advised (the second by a controller,
    ztorque, at its logged point), the two after the next without advice (the string unknown),
    the one after those without (the prediction disagrees), the rest with no advice entry; the
    advice block."""
    doc = rig_doc(stands=stands)
    for k, row in enumerate(doc["stands"][:advised]):
        rpm, wob = 120.0 + 5 * (k % 3), 80e3 + 10e3 * (k % 2)
        row["rpm_mean"], row["wob_mean"] = rpm, wob
        row["advice"] = _advice(k, rpm, wob, "ztorque" if k == 1 else None)
    for k, reason in ((advised + 1, NO_STRING), (advised + 2, NO_STRING), (advised + 3, MISMATCH)):
        doc["stands"][k]["advice"] = _without(reason)
    doc["advice"] = {"stands_advised": advised, "stands_without": 3, "controllers": ["softtorque", "ztorque"],
                     "grid": {"rpm": len(RPM), "wob": len(WOB)}, "seconds": 41.7, "scheduler": "pool"}
    return doc


@pytest.fixture(scope="module")
def doc() -> dict:
    return advice_doc()


@pytest.fixture(scope="module")
def section(doc) -> str:
    return _section(render_report([Result(doc, {}, "advised")]), "panel advice")


# --------------------------------------------------------------------------- structure


def test_section_after_the_stands_table_with_its_summary(doc, section):
    page = render_report([Result(doc, {}, "advised")])
    assert page.index("stands-panel") < page.index('id="log-1-advice"') < page.index("rig-time")
    assert "What would have avoided it" in section
    lead = section[section.index('class="advice-lead"'):section.index("</p>", section.index("advice-lead"))]
    assert "<b>7 stands advised</b>" in lead and "<b>3 without advice</b>" in lead
    assert "14 other stands carry no advice entry" in lead  # 24 stands: 7 advised, 3 without
    assert "6 by surface speed and WOB alone and 1 with a damping controller" in lead
    reasons = section[section.index('<ul class="reasons">'):section.index("</ul>")]
    assert f"<li><b>2 stands</b> (9, 10): {html.escape(NO_STRING)}</li>" in reasons  # grouped, most first
    assert f"<li><b>1 stand</b> (11): {html.escape(MISMATCH)}</li>" in reasons
    assert reasons.index(html.escape(NO_STRING)) < reasons.index(html.escape(MISMATCH))
    facts = section[section.index("advice-facts"):]
    for text in ("softtorque, ztorque", "rpm 6 · wob 5", "41.7 s", "scheduler: pool"):  # extra keys tolerated
        assert text in facts, text


def test_one_map_per_advised_stand_in_class_colours(doc, section):
    maps = re.findall(r'<figure class="advice-map">.*?</figure>', section)
    assert len(maps) == 7 and len(PNG.findall(section)) == 7  # one image each, none for the others
    assert "advice-maps small" in section  # seven is many: the compact grid
    for row, fig in zip(doc["stands"][:7], maps):
        assert f"stand {row['stand']}, {row['depth_start_m']:.1f}–{row['depth_end_m']:.1f} m" in fig
        a = row["advice"]
        assert f"advised: {a['rpm_advised']:.0f} rpm, {a['wob_advised_n'] / 1e3:.0f} kN" in fig
        for name, ssi in a["ssi_predicted_controller"].items():
            assert f"{name} {ssi:.2f}" in fig, name
    assert "<b>ztorque 0.15</b>" in maps[1]  # the advised controller in bold
    image = _pixels(PNG.findall(maps[0])[0])
    shown = {c for row in doc["stands"][0]["advice"]["map"]["class"] for c in row}
    for label in shown:  # every class of the map in its report colour, a cell's worth at least
        assert _count(image, COLOURS[label], 3) > 400, label
    for label in set(SEVERITIES) - shown:
        assert _count(image, COLOURS[label], 3) < 30, label


def test_logged_and_advised_points_marked_where_the_summary_puts_them(doc):
    """Move the advised point and the star moves with it; the logged circle stays."""
    from drillscope.report.advice import advice_map_png

    row = copy.deepcopy(doc["stands"][0])
    a, b = dict(row, advice={**row["advice"], "rpm_advised": 60.0}), dict(row, advice={**row["advice"],
                                                                                        "rpm_advised": 160.0})

    one, other = _pixels(advice_map_png(doc, a)), _pixels(advice_map_png(doc, b))
    black_one, black_other = one.max(axis=-1) < 30, other.max(axis=-1) < 30  # the star (#111111) and its label
    left = np.flatnonzero((black_one & ~black_other).any(axis=0))
    right = np.flatnonzero((black_other & ~black_one).any(axis=0))
    assert left.size > 50 and right.size > 50
    assert np.median(left) < one.shape[1] * 0.35 < one.shape[1] * 0.65 < np.median(right)  # 60 and 160 rpm


def test_the_points_table(doc, section):
    table = section[section.index('<table class="advised">'):section.index("</table>", section.index("advised\">"))]
    rows = table.split("<tbody>")[1].split("<tr>")[1:]
    assert len(rows) == 7
    for row, html_row in zip(doc["stands"][:7], rows):
        a = row["advice"]
        assert f"<td class=r>{row['stand']}</td>" in html_row
        assert f"{a['wob_logged_n'] / 1e3:.1f} / {a['wob_logged_n'] / 4448.2216:.1f}" in html_row  # kN / klbf
        for key in ("ssi_predicted_logged", "ssi_predicted_advised"):  # beside its class
            assert f"</span> {a[key]:.2f}</span>" in html_row, key
        assert f"{a['class_observed']}</span>" in html_row and f"<td>{a['string_source']}</td>" in html_row
        assert f"</span> {a['ssi_observed']:.2f} ± 0.04</span>" in html_row  # the observed SSI and its s.e.
    assert "<td>ztorque</td><td class=r>0.15</td>" in rows[1]  # the controller and its predicted SSI
    assert "<td>no change</td>" in rows[0]


def test_stands_without_advice_listed_with_their_reason(doc, section):
    table = section[section.index('<table class="without">'):]
    rows = table.split("<tbody>")[1].split("<tr>")[1:]
    assert [re.search(r"<td class=r>(\d+)</td>", r).group(1) for r in rows] == ["9", "10", "11"]
    assert html.escape(NO_STRING) in rows[0] and html.escape(MISMATCH) in rows[2]


def test_numbers_come_from_the_summary(doc):
    other = copy.deepcopy(doc)
    other["advice"]["stands_advised"] = 123  # not the stands' count: said beside it
    other["advice"]["seconds"] = 98.76
    a = other["stands"][3]["advice"]
    a["rpm_advised"], a["wob_advised_n"], a["ssi_predicted_advised"] = 147.0, 43_210.0, 0.123
    page = render_report([Result(other, {}, "other")])
    assert "<b>7 stands advised</b> (the advice block says 123)" in page and "98.8 s" in page
    assert "advised: 147 rpm, 43 kN" in page and "43.2 / 9.7" in page and "</span> 0.12</span>" in page


def test_few_stands_get_large_maps_with_each_cells_ssi():
    doc = advice_doc(advised=2)
    section = _section(render_report([Result(doc, {}, "few")]), "panel advice")
    assert len(PNG.findall(section)) == 2 < MANY and "advice-maps small" not in section
    assert 'width="460"' in section  # the larger map (4.6 in)


def test_left_out_with_one_sentence_when_advice_is_absent():
    page = render_report([Result(rig_doc(), {}, "plain")])
    panel = _section(page, "panel advice missing")
    assert "Advice was not computed" in panel
    assert "<code>drillscope advise DIR</code>" in panel and "--advise" in panel
    assert "advice-map" not in panel and "<table" not in panel
    bare = {k: v for k, v in rig_doc().items() if k not in ("rig_state", "stands", "intervals")}
    assert "What would have avoided it" not in render_report([Result(bare, {}, "bare")])  # no stands: no section


def test_malformed_advice_shows_dashes_not_a_crash(doc):
    broken = copy.deepcopy(doc)
    broken["advice"] = {"stands_advised": "many", "grid": [7, None], "controllers": "x"}
    broken["stands"][0]["advice"]["map"] = {"rpm": [1, 2], "wob_n": [3], "ssi": "<script>"}
    broken["stands"][1]["advice"]["ssi_predicted_controller"] = ["<b>"]
    broken["stands"][2]["advice"]["class_observed"] = "<script>alert(1)</script>"
    page = render_report([Result(broken, {}, "broken")])
    assert "<script>alert" not in page and "&lt;script&gt;alert(1)" in page
    assert "No readable map in its advice." in page



def test_reasons_that_differ_only_in_their_figures_are_one_group():
    doc = advice_doc(advised=2)
    for k, (predicted, ssi) in zip((6, 7, 8), (("severe", 1.23), ("critical", 1.71), ("mild", 0.33))):
        doc["stands"][k]["advice"] = _without(f"The simulator predicts {predicted} (SSI {ssi:.2f}) at the logged "
                                              "point where the log shows moderate (SSI 0.72), so it gives no advice.")
    doc["advice"] = {"stands_advised": 2, "without_advice": [{"stand": 4, "reason": NO_STRING}],
                     "stands_considered": 8}
    section = _section(render_report([Result(doc, {}, "grouped")]), "panel advice")
    reasons = section[section.index('<ul class="reasons">'):section.index("</ul>")]
    assert reasons.count("<li>") == 3  # the string unknown, the disagreeing prediction, the mismatch of stand 6
    assert ("<li><b>3 stands</b> (7, 8, 9): The simulator predicts … (SSI …) at the logged point where the log "
            "shows … (SSI …), so it gives no advice.</li>") in reasons
    assert "(the advice block says 1)" in section and "(the advice block says 8 considered)" not in section
    assert "without advice: " not in section  # the block's list of objects is the table's, not repeated



# --------------------------------------------------------------------------- real advice


def test_the_well_preset_advised_for_real(tmp_path):
    """The `well` preset simulated, analyzed with its geometry and ``--advise``
    (drillscope.pipeline.advice): the report draws every advised stand's map and lists the
    others with the summary's own reasons and numbers."""
    from test_advice import GEOMETRY

    from drillscope.cli import main
    from drillscope.report import load_result

    geometry, log, out = tmp_path / "well_geometry.toml", tmp_path / "well.csv", tmp_path / "well_out"
    geometry.write_text(GEOMETRY["well"])
    assert main(["simulate", "--preset", "well", "--out", str(log), "--viewer", "none", "--quiet"]) == 0
    assert main(["analyze", str(log), "--string", str(geometry), "--states", "drilling", "--advise", "--jobs", "2",
                 "--out", str(out), "--viewer", "none", "--quiet"]) == 0
    doc = load_result(out).summary
    section = _section((out / "report.html").read_text(), "panel advice")
    entries = [(r, r["advice"]) for r in doc["stands"] if isinstance(r.get("advice"), dict)]
    advised = [(r, a) for r, a in entries if a["reason"] is None]
    without = [(r, a) for r, a in entries if a["reason"] is not None]
    assert advised, "the well preset's stick-slip stands have advice"
    assert len(PNG.findall(section)) == len(advised)
    assert f"<b>{len(advised)} stand{'s' if len(advised) != 1 else ''} advised</b>" in section
    assert any(a["wob_source"] == "torque" for r, a in advised)  # the first stand: no WOB logged
    for r, a in advised:
        weight = "WOB unchanged (not logged)" if a["wob_source"] == "torque" else f"{a['wob_advised_n'] / 1e3:.0f} kN"
        assert f"advised: {a['rpm_advised']:.0f} rpm, {weight}" in section
        assert f"</span> {a['ssi_predicted_advised']:.2f}</span>" in section
        for name, ssi in a["ssi_predicted_controller"].items():
            assert f"{name} {ssi:.2f}" in section, name
    for r, a in without:
        assert html.escape(a["reason"]) in section
    assert f"computed in {doc['advice']['seconds']:.3g} s" in section


# --------------------------------------------------------------------------- in a browser


def test_chromium_section_drawn_within_the_page(tmp_path):
    """The section alone (the other panels hidden) in a 1280 px window: not blank, its maps
    in class colours, nothing past the window's right edge; printed, no map split."""
    import matplotlib.image as mpimg

    doc = advice_doc(advised=12, stands=30)
    page = render_report([Result(doc, {}, "advised")])
    hide = ("<style>main>*:not(section),section>*:not(.review),.review>*:not(.advice){display:none}"
            ".advice{outline:3px solid #00ffff;outline-offset:-3px}</style></head>")
    path = tmp_path / "advice.html"
    write_report(page.replace("</head>", hide, 1), path)
    png = tmp_path / "advice.png"
    _chromium(tmp_path, path, f"--screenshot={png}", "--window-size=1280,3000")
    shot = (mpimg.imread(png)[..., :3] * 255).round().astype(np.int32)
    box = np.abs(shot - np.array([0, 255, 255])).max(axis=-1) <= 10
    rows, cols = np.flatnonzero(box.any(axis=1)), np.flatnonzero(box.any(axis=0))
    assert rows.size and rows.max() - rows.min() > 800, "the advice section is not drawn"
    inside = shot[rows.min():rows.max(), cols.min():cols.max()]
    assert np.unique(inside.reshape(-1, 3) @ np.array([65536, 256, 1])).size > 300, "the section looks blank"
    for label in ("mild", "moderate", "severe", "critical"):  # the classes of the made-up maps
        assert _count(inside, COLOURS[label], 3) > 3000, label
    assert cols.max() < shot.shape[1] - 10  # within the window's width
    background = shot[5, 5]
    assert np.abs(shot[:, -12:] - background).max() <= 8  # nothing drawn past the page's right margin


def test_print_keeps_each_map_whole_and_nothing_scrolls(section):
    page = render_report([Result(advice_doc(), {}, "advised")])
    printed = page[page.index("@media print"):page.index("</style>")]
    avoid = next(rule for rule in printed.split("}") if "break-inside:avoid" in rule)
    assert "figure.advice-map" in avoid  # a map and its caption never split across pages
    assert ".advice-maps.small{grid-template-columns:repeat(4,1fr)}" in printed  # four across an A4 landscape page
    assert "scroll" not in section and "max-height" not in section
    assert section.count("<thead>") == 2  # both tables repeat their header on each printed page
