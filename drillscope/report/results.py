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
from .windowtable import WINDOWS_TABLE, read_windows

#: The summary schema this module reads (``drillscope.pipeline.summary.SCHEMA``, repeated here so
#: that reading a report does not import the estimator), and the one before it (the windows
#: inside ``summary.json``), still read.
SCHEMA = "drillscope.summary/2"
SCHEMAS = (SCHEMA, "drillscope.summary/1")


@dataclass(frozen=True)
class Result:
    """One analysed log.

    Attributes
    ----------
    summary : dict
        The ``drillscope.summary/2`` document (docs/formats.md), its ``windows`` read back
        from the windows table.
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
        raise FormatError(f"{path}: byte {exc.start} is not UTF-8 text; rerun drillscope analyze to "
                          "rewrite it.") from None
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror}); check its permissions.") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}); rerun drillscope "
                          "analyze to rewrite it.") from None
    found = doc.get("schema") if isinstance(doc, dict) else None
    if found not in SCHEMAS:
        shown = repr(found)[:60] if found is not None else "none"
        raise FormatError(f"{path}: is not a {SCHEMA} document (schema {shown}); give a summary.json written by "
                          "drillscope analyze.")
    return doc


#: Estimates tables longer than this are read a row group at a time and thinned for plotting.
THIN_ROWS = 4_000_000
#: Time bins of a thinned table: ten times the envelope columns of the widest figure (1800),
#: so that each of its columns holds whole bins.
THIN_BINS = 18_000
#: The columns the report draws; a thinned table keeps, per bin, the rows that hold their
#: extremes (and those of the ±2σ band), its first row and its first missing value.
DRAWN = ("bit_speed", "surface_speed", "surface_torque", "friction_torque")


def _first_where(mask: np.ndarray, segment: np.ndarray) -> np.ndarray:
    """Per segment id (``segment``, non-decreasing), the first index where ``mask`` holds."""
    hits = np.flatnonzero(mask)
    _, first = np.unique(segment[hits], return_index=True)
    return hits[first]


def thin_rows(t: np.ndarray, columns: dict[str, np.ndarray], span: tuple[float, float],
              bins: int = THIN_BINS) -> np.ndarray:
    """Rows of a time-ordered piece of an estimates table to keep for plotting it over
    ``span`` [s]: per time bin, its first row and, of each drawn series (:data:`DRAWN` and
    the ±2σ band), the first rows holding its minimum, its maximum and a missing value. An
    envelope (decimation.envelope) at a coarser resolution than the bins is the same from
    these rows as from all."""
    lo, hi = span
    scale = bins / (hi - lo) if hi > lo else 0.0
    b = np.clip(((t - lo) * scale).astype(np.int64), 0, bins - 1)
    starts = np.flatnonzero(np.diff(b, prepend=-1))
    segment = np.repeat(np.arange(starts.size), np.diff(np.append(starts, t.size)))
    series = [columns[c] for c in DRAWN if c in columns]
    if "bit_speed" in columns and "bit_speed_std" in columns:
        with np.errstate(invalid="ignore"):
            series += [columns["bit_speed"] - 2 * columns["bit_speed_std"],
                       columns["bit_speed"] + 2 * columns["bit_speed_std"]]
    keep = [starts]
    for y in series:
        missing = np.isnan(y)
        if not missing.all():
            low = np.fmin.reduceat(y, starts)
            high = np.fmax.reduceat(y, starts)
            keep += [_first_where(y == low[segment], segment), _first_where(y == high[segment], segment)]
        if missing.any():
            keep.append(_first_where(missing, segment))
    return np.unique(np.concatenate(keep))


def _batches(path: Path):  # type: ignore[no-untyped-def]
    """The drawn columns of the table, a row group (or 16 MB of text) at a time (not
    ``iter_batches``, which reads ahead: 350 MB for a day of 100 Hz)."""
    wanted = ["time_s", *DRAWN, "bit_speed_std"]
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.ParquetFile(path)
        columns = [c for c in wanted if c in table.schema_arrow.names]
        for i in range(table.metadata.num_row_groups):
            yield from table.read_row_group(i, columns=columns).to_batches()
    else:
        import pyarrow as pa
        import pyarrow.csv as pacsv

        from ..io.chunks import text_blocks

        with open(path, "rb") as handle:
            names = pacsv.read_csv(pa.py_buffer(handle.readline())).column_names
        options = {"read_options": pacsv.ReadOptions(column_names=names),
                   "convert_options": pacsv.ConvertOptions(include_columns=[c for c in wanted if c in names])}
        for text in text_blocks(path, 1, 16 << 20):
            yield from pacsv.read_csv(pa.py_buffer(text), **options).to_batches()


def _numeric(names: Sequence[str], column: Any) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in names:
        try:
            out[name] = column(name).to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
        except Exception:  # pyarrow's conversion errors: not a number column, not one the report draws
            continue
    return out


def _rows(path: Path) -> int:
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.ParquetFile(path).metadata.num_rows
    return path.stat().st_size // 40  # text rows of an estimates table take 40 bytes or more


def _read_estimates(folder: Path, span: tuple[float, float] | None) -> dict[str, np.ndarray]:
    """The estimates table of ``folder``; longer than :data:`THIN_ROWS` (and with the log's
    time ``span`` [s]), thinned (:func:`thin_rows`) a row group at a time."""
    parquet, csv = folder / "estimates.parquet", folder / "estimates.csv"
    path = parquet if parquet.is_file() else csv if csv.is_file() else None
    if path is None:
        raise FormatError(f"{folder}: holds no estimates.parquet or estimates.csv; rerun drillscope analyze into "
                          "this folder.")
    try:
        if span is not None and _rows(path) > THIN_ROWS:
            parts = []
            for batch in _batches(path):
                columns = _numeric(batch.schema.names, batch.column)
                if "time_s" in columns:
                    rows = thin_rows(columns["time_s"], columns, span)
                    parts.append({name: v[rows] for name, v in columns.items()})
            columns = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]} if parts else {}
        elif path is parquet:
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            columns = _numeric(table.column_names, table.column)
        else:
            import pyarrow.csv as pacsv

            table = pacsv.read_csv(path)
            columns = _numeric(table.column_names, table.column)
    except Exception as exc:  # pyarrow raises its own types for every kind of damage
        raise FormatError(f"{path}: cannot be read as an estimates table ({_first_line(exc)}); rerun drillscope "
                          "analyze to rewrite it.") from None
    if "time_s" not in columns:
        raise FormatError(f"{path}: has no numeric time_s column; rerun drillscope analyze to rewrite it.")
    return columns


def read_summary(folder: Path) -> dict[str, Any]:
    """The summary of an output folder of ``drillscope analyze``: its ``summary.json`` with
    ``windows``, the per-window rows, read back from the windows table
    (drillscope.report.windowtable) where the summary names one.

    Raises
    ------
    FormatError
        As :func:`load_result`.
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
    if doc.get("schema") != SCHEMA:  # version 1: the windows are inside
        return doc
    table = doc.pop("windows_table", None)
    rows = table.get("rows") if isinstance(table, dict) else None
    if not (isinstance(rows, int) and not isinstance(rows, bool) and rows >= 0):
        raise FormatError(f"{path}: windows_table must be an object with a whole number of rows (found "
                          f"{json.dumps(table)[:60]}); rerun drillscope analyze to rewrite it.")
    # the rows are in the table beside it, always of that name: no path from the file is followed
    doc["windows"] = read_windows(folder / WINDOWS_TABLE, rows)
    return doc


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
        When the folder or a file is missing, unreadable, or not a ``drillscope.summary/2``
        (or ``/1``) document with its windows table: one sentence naming the path and the fix.
    """
    folder = Path(folder)
    doc = read_summary(folder)
    duration = doc.get("duration_s")
    span = (0.0, float(duration)) if isinstance(duration, (int, float)) and duration > 0 else None
    return Result(doc, _read_estimates(folder, span), folder.name or folder.resolve().name)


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
