"""Every figure README.md states, and the command that measures it again.

``python tools/readme_figures.py`` lists the figures (the README text that holds each, and its
command) and checks that every number on the README is one of them;
``python tools/readme_figures.py --measure [NAME...]`` runs the commands (all, or the named
figures) from the repository root and prints, figure by figure, what the README says beside
what was measured. It exits 1 when a deterministic figure differs, or when the README holds a
number that no entry below accounts for; a timing figure outside the README's range is
reported, not failed (timings move with the machine's load: measure again, and widen the range
or say why).

``FIGURES`` is the table: each entry names a README passage by a regular expression whose
groups are the figures, the shell command that prints the measurement (``{tmp}`` is a scratch
folder), and how to read the figures out of its output, formatted as the README writes them.
``NOT_FIGURES`` lists the numbers that are names, not measurements (a format version, a
licence, column numbers in a channel map). tests/test_readme_figures.py runs the cheap check
(no command), so a number added to the README without an entry here fails the suite.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: A number as the README writes one: digits, with decimals or thousands separators, not part
#: of a word (``python3``, ``F-4_GenTime_00022``, ``e2e`` are not numbers).
NUMBER = re.compile(r"(?<![\w.])\d+(?:[.,]\d+)*(?![\w])")


def _json_docs(text: str) -> list[dict]:
    """Every JSON object printed in ``text`` (one command may print several), in order."""
    decoder, docs, i = json.JSONDecoder(), [], 0
    while (start := text.find("{", i)) >= 0:
        try:
            doc, end = decoder.raw_decode(text, start)
        except json.JSONDecodeError:
            i = start + 1
            continue
        if isinstance(doc, dict):
            docs.append(doc)
        i = end
    return docs


def _last_json(text: str) -> dict:
    docs = _json_docs(text)
    if not docs:
        raise ValueError("the command printed no JSON object")
    return docs[-1]


def _quickstart(text: str) -> list[str]:
    s = _last_json(text)
    return [f"{s['duration_s']:.0f}", f"{s['sample_rate_hz']:.0f}", f"{s['overall']['ssi']:.2f}",
            f"{s['period_s']:.2f}", f"{s['natural_period_s']:.2f}", f"{100 * s['overall']['stick_fraction']:.0f}"]


def _samples(text: str) -> list[str]:
    """The rate and duration shared by every simulated sample log (one value each, or a list
    that differs from the README's)."""
    docs = _json_docs(text)
    rates = sorted({f"{d['sample_rate_hz']:.0f}" for d in docs})
    durations = sorted({f"{d['duration_s']:.0f}" for d in docs})
    return [",".join(rates), ",".join(durations)] if len(docs) == 8 else [f"{len(docs)} logs read, not 8"]


def _rate(text: str) -> list[str]:
    return [f"{_last_json(text)['sample_rate_hz']:.0f}"]


def _startup(text: str) -> list[str]:
    """Cold and warm CPU [s], the cores, and the highest load average (1 min) seen around the run."""
    doc = _last_json(text)
    return [f"{doc['analyze_cold_cpu_s']:.1f}", f"{doc['analyze_warm_cpu_s']:.1f}", str(doc["cores"]),
            f"{max(doc['load_1min']):.1f}"]


@dataclass(frozen=True)
class Figure:
    name: str  #: for ``--measure NAME``
    readme: str  #: regular expression of the README passage; its groups are the figures
    command: str  #: prints the measurement; run from the repository root, ``{tmp}`` a scratch folder
    read: Callable[[str], list[str]]  #: the figures from the command's output, as the README writes them
    timing: bool = False  #: the README gives ranges ("29–32"); a measurement is one value in each


_SIMULATED = " ".join(f"sample_logs/{n}.{s}" for n in ("stick_slip", "lqg_suppressed", "no_stick_slip",
                                                      "mild_oscillation") for s in ("csv", "mcap"))
_PDC_MAP = "--map time=1:s --map surface_speed=5:rpm --map surface_torque=9:ft.lbf"

FIGURES: list[Figure] = [
    Figure(
        "quickstart",
        r"bundled (\d+) s surface log \(the paper's PI reference\s+case at (\d+) Hz.*?SSI ([\d.]+)\), a stick-slip"
        r" period of ([\d.]+) s beside the string's first natural\s+period of ([\d.]+) s, and the bit stuck (\d+) %",
        "drillscope analyze sample_logs/stick_slip.mcap --out {tmp}/quickstart --force --viewer none --no-report"
        " --json",
        _quickstart,
    ),
    Figure(
        "startup",
        r"once per\s+install: ([\d.]+–[\d.]+) s of CPU, and ([\d.]+–[\d.]+) s for each later run,[^(]*\(`bench/startup"
        r"\.py`[^)]*?on a (\d+)-core machine at a load average of ([\d.]+–[\d.]+)\s",
        "python bench/startup.py --repeat 1 --csv-repeat 1",
        _startup,
        timing=True,
    ),
    Figure(
        "samples",
        r"each as CSV and MCAP at (\d+) Hz for (\d+) s",
        f"for f in {_SIMULATED}; do drillscope inspect $f --json || exit 1; done",
        _samples,
    ),
    Figure(
        "recorder",
        r"and a (\d+) Hz recorder-like CSV",
        "drillscope inspect sample_logs/recorder_1hz.csv --json",
        _rate,
    ),
    Figure(
        "pdc",
        r"a real (\d+) Hz rig export",
        f"drillscope inspect sample_logs/pdc/SampleData1.csv {_PDC_MAP} --json",
        _rate,
    ),
]

#: README numbers that are names, not measurements: (regular expression, why).
NOT_FIGURES: list[tuple[str, str]] = [
    (r"\b\d{4}-\d{2}-\d{2}\b", "the date of a measurement"),
    (r"\bexit \d\b", "an exit code"),
    (r"WITSML 1\.x", "the WITSML version read"),
    (r"Apache License 2\.0", "the licence's name"),
    (re.escape(f"drillscope analyze sample_logs/pdc/SampleData1.csv {_PDC_MAP}"), "column numbers of a channel map"),
]


def _flexible(pattern: str) -> str:
    """``pattern`` with each space matching any run of white space, so that a passage may be
    wrapped anew in the README without its figure being lost."""
    return pattern.replace(" ", r"\s+")


def check(text: str) -> list[str]:
    """What is wrong with the figures of README ``text``: an entry whose passage is gone, and
    every number that no entry accounts for (empty when all is well)."""
    covered: list[tuple[int, int]] = []
    problems = []
    for figure in FIGURES:
        found = list(re.finditer(_flexible(figure.readme), text, flags=re.S))
        if len(found) != 1:
            problems.append(f"figure {figure.name!r}: its passage is {'gone from' if not found else 'repeated in'} "
                            f"README.md (tools/readme_figures.py: {figure.readme!r})")
        covered += [m.span(g) for m in found for g in range(1, (m.lastindex or 0) + 1)]
    for pattern, _why in NOT_FIGURES:
        covered += [m.span() for m in re.finditer(pattern, text)]
    for m in NUMBER.finditer(text):
        if not any(a <= m.start() and m.end() <= b for a, b in covered):
            line = text.count("\n", 0, m.start()) + 1
            problems.append(f"README.md:{line}: {m.group()!r} is no figure of tools/readme_figures.py; add the "
                            "command that measures it to FIGURES (or, for a name or a version, to NOT_FIGURES), "
                            "or leave it out")
    return problems


def stated(figure: Figure, text: str) -> list[str]:
    """The figures of ``figure`` as the README states them."""
    m = re.search(_flexible(figure.readme), text, flags=re.S)
    return list(m.groups()) if m else []


def _within(measured: str, stated_range: str) -> bool:
    low, _, high = stated_range.partition("–")
    try:
        return float(low) <= float(measured) <= float(high or low)
    except ValueError:
        return measured == stated_range


def measure(names: list[str]) -> int:
    text = README.read_text(encoding="utf-8")
    chosen = [f for f in FIGURES if not names or f.name in names]
    unknown = set(names) - {f.name for f in FIGURES}
    if unknown:
        print(f"no figure named {', '.join(sorted(unknown))}; the figures: {', '.join(f.name for f in FIGURES)}")
        return 2
    failed = 0
    with tempfile.TemporaryDirectory(prefix="readme-figures-") as tmp:
        for figure in chosen:
            command = figure.command.format(tmp=tmp)
            print(f"{figure.name}: {command}", flush=True)
            done = subprocess.run(command, shell=True, cwd=ROOT, capture_output=True, text=True)
            if done.returncode != 0:
                print(f"  the command failed ({done.returncode}): {done.stderr.strip()[-400:]}")
                failed += 1
                continue
            measured, says = figure.read(done.stdout), stated(figure, text)
            for i, said in enumerate(says):
                got = measured[i] if i < len(measured) else "?"
                if figure.timing:  # reported, not failed: the machine and its load move these
                    same = _within(got, said) if "–" in said else got == said
                    verdict = ("within" if "–" in said else "same") if same else "OUTSIDE (timing: load-dependent)"
                else:
                    verdict = "same" if got == said else "DIFFERS"
                    failed += got != said
                print(f"  README {said:>12}   measured {got:>12}   {verdict}")
    problems = check(text)
    for p in problems:
        print(p)
    return 1 if failed or problems else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--measure", nargs="*", metavar="NAME", help="run the commands (all, or these figures)")
    args = parser.parse_args(argv)
    if args.measure is not None:
        return measure(args.measure)
    text = README.read_text(encoding="utf-8")
    for figure in FIGURES:
        print(f"{figure.name}: README {', '.join(stated(figure, text)) or '(passage not found)'}")
        print(f"  measured by: {figure.command}")
    problems = check(text)
    for p in problems:
        print(p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
