"""Regenerate docs/report.png: the first screen of the report on the bundled sample log.

Analyzes ``sample_logs/stick_slip.mcap`` as ``drillscope analyze`` does (default options),
renders the report and screenshots its first 1280 × 1200 CSS pixels with headless
Chromium (``apt-get install chromium``)::

    PYTHONPATH=.:plugins python3 docs/make_report_png.py [--height 1200] [--html report.html]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOG = Path("sample_logs") / "stick_slip.mcap"  # as given on the command line, from ROOT
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--hide-scrollbars", "--force-device-scale-factor=1")


def chromium() -> str | None:
    """The Chromium executable, or None."""
    for name in ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(html: Path, png: Path, width: int = 1280, height: int = 1200) -> None:
    """Screenshot the top ``width`` × ``height`` CSS pixels of a local HTML file."""
    exe = chromium()
    if exe is None:
        raise SystemExit("chromium is not installed: apt-get install -y chromium")
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={png}",
                        f"--window-size={width},{height}", html.resolve().as_uri()],
                       check=True, capture_output=True, timeout=180)
    if not png.is_file():
        raise SystemExit(f"chromium wrote no screenshot to {png}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=1200, help="screenshot height [CSS px]")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "report.png")
    parser.add_argument("--html", type=Path, default=None, help="also keep the HTML report here")
    args = parser.parse_args()
    out, keep = args.out.resolve(), args.html.resolve() if args.html else None
    os.chdir(ROOT)  # the summary shows the log's path as given: sample_logs/stick_slip.mcap

    from drillscope.io.formats import reader_for
    from drillscope.pipeline.analysis import analyze, summary
    from drillscope.report import Result, render_report, write_report

    log = reader_for(LOG, None).read(LOG, channel_map=None, policy="strict")
    analysis = analyze(log)
    result = Result(summary(analysis), analysis.estimates.columns, LOG.stem)
    start = time.perf_counter()
    page = render_report([result])
    print(f"rendered in {time.perf_counter() - start:.2f} s ({len(page) / 1e3:.0f} kB)", file=sys.stderr)
    with tempfile.TemporaryDirectory() as folder:
        html = Path(folder) / "report.html"
        write_report(page, html)
        if keep:
            write_report(page, keep)
        screenshot(html, out, 1280, args.height)
    print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
