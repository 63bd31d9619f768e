"""Regenerate docs/report_review.png: the post-well review part of the report (depth track,
operating map, rig states, stands; the page's other panels hidden) on the PDC rig export, at
1400 CSS pixels width.

Analyzes ``../shared/data/pdc/SampleData1.csv`` with the channel map of its README and
``--start-depth 914.4`` (docs/model.md, rig states), renders the report, and screenshots its
review with headless Chromium (``apt-get install chromium``)::

    PYTHONPATH=.:plugins python3 docs/make_review_png.py [--height 1700] [--html report.html]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PDC = ROOT.parent / "shared" / "data" / "pdc" / "SampleData1.csv"
MAP = ["time=1:s", "block_height=2:ft", "flow_out=3:%", "hook_load=4:klbf", "surface_speed=5:rpm",
       "pump_strokes=6:1/min", "standpipe_pressure=8:psi", "surface_torque=9:ft.lbf"]
sys.path.insert(0, str(ROOT / "docs"))

from make_report_png import CHROMIUM_FLAGS, chromium  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=1700, help="screenshot height [CSS px]")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "report_review.png")
    parser.add_argument("--html", type=Path, default=None, help="also keep the HTML report here")
    parser.add_argument("--log", type=Path, default=PDC)
    args = parser.parse_args()

    from drillscope.io.mnemonics import parse_map_option
    from drillscope.pipeline.analysis import analyze, summary
    from drillscope.pipeline.run import ReadOptions, read_log
    from drillscope.report import Result, render_report, write_report

    log = read_log(args.log, ReadOptions(parse_map_option(MAP), "lenient"))
    analysis = analyze(log, start_depth=914.4)
    html = render_report([Result(summary(analysis), analysis.estimates.columns, args.log.stem)])
    # the screenshot shows the review alone: the log's other panels hidden
    shot = html.replace("</style>", "section>*:not(.review),.sub{display:none}</style>", 1)
    exe = chromium()
    if exe is None:
        raise SystemExit("chromium is not installed: apt-get install -y chromium")
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "report.html"
        write_report(shot, page)
        if args.html:
            write_report(html, args.html)
        subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={tmp}/profile", f"--screenshot={args.out.resolve()}",
                        f"--window-size=1400,{args.height}", page.as_uri()],
                       check=True, capture_output=True, timeout=300)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
