"""Analysed logs read for the report and the report written (docs/report.md).

:func:`load_result` reads an output folder of ``drillscope analyze`` (``summary.json`` and
the estimates table) into a :class:`Result`; :func:`order_results` puts results in start
time order; :func:`write_report` writes the page atomically.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import FormatError
from ..tomlio import atomic_write_bytes
from .values import _start

#: The summary schema this module reads (``drillscope.analysis.SCHEMA``, repeated here so
#: that reading a report does not import the estimator).
SCHEMA = "drillscope.summary/1"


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


# --------------------------------------------------------------------------- ordering


def order_results(results: Sequence[Result]) -> list[Result]:
    """The results by start time: those with an ISO 8601 ``source.start_time`` first, earliest
    first, then those without one in the given order (the sort is stable)."""
    dated = [(when, i) for i, r in enumerate(results) if (when := _start(r.summary)) is not None]
    undated = [i for i, r in enumerate(results) if _start(r.summary) is None]
    return [results[i] for _, i in sorted(dated, key=lambda p: (p[0], p[1]))] + [results[i] for i in undated]
