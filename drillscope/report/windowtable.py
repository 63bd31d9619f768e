"""The per-window rows of a summary as a table file beside ``summary.json``: ``windows.csv``.

A month at 1 s has about 100,000 windows; as JSON objects inside ``summary.json`` they made
it 99 MB and took longer to write than the estimate (issue 26). ``summary.json`` keeps the
aggregates, the stands and the intervals and names the table (``windows_table``); the table
holds one row per window, its nested entries flattened with dots (``model_fit.nis``,
``model_fit.coverage.surface_speed``), a missing value empty. :func:`read_windows` gives
back the same list of dicts: numbers as floats (written in their shortest exact form, so
the round trip is exact), ``True``/``False`` as booleans, text as text.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from ..errors import FormatError

__all__ = ["WINDOWS_TABLE", "MAX_TABLE_BYTES", "flatten", "windows_csv", "read_windows"]

#: The table's file name in a result folder.
WINDOWS_TABLE = "windows.csv"
#: Largest windows table read back [bytes] (a century at 1 s in 30 s windows is about 40 GB
#: of log; its table about 2 GB): a larger file is not drillscope's.
MAX_TABLE_BYTES = 4 << 30


def flatten(row: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A window's entries with nested dicts flattened to dotted keys, in order."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return repr(value) if isinstance(value, float) else value


def windows_csv(windows: list[dict[str, Any]]) -> str:
    """The windows (``summary["windows"]``) as CSV text: one header of every key any window
    has (first seen first), one row per window."""
    rows = [flatten(w) for w in windows]
    fields = list(dict.fromkeys(k for r in rows for k in r))
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(fields)
    for r in rows:
        writer.writerow([_cell(r.get(k)) for k in fields])
    return out.getvalue()


def _value(text: str) -> Any:
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    """Dotted keys as nested dicts (the header was checked: no key is also a parent)."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, last = key.split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return out


def read_windows(path: Path, rows: int | None = None) -> list[dict[str, Any]]:
    """The windows of a table :func:`windows_csv` wrote (``rows``: the count the summary
    says, checked).

    Raises
    ------
    FormatError
        When the file is missing, too large, not such a table, or holds another number of
        rows: one sentence naming it and the fix.
    """
    fix = "rerun drillscope analyze to rewrite the folder"
    try:
        if path.exists() and not path.is_file():  # a folder, a FIFO, a device: nothing to read (or no end)
            raise FormatError(f"{path}: is not a regular file; {fix}.")
        size = path.stat().st_size
        if size > MAX_TABLE_BYTES:
            raise FormatError(f"{path}: {size:,} bytes, more than any windows table ({MAX_TABLE_BYTES:,}); {fix}.")
        with open(path, encoding="utf-8", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if not header or "t_start" not in header:
                raise FormatError(f"{path}: line 1 is not a windows table header (no t_start column); {fix}.")
            names = set(header)
            parents = {".".join(h.split(".")[:i]) for h in header for i in range(1, h.count(".") + 1)}
            if len(names) != len(header) or names & parents:
                raise FormatError(f"{path}: line 1 names a column twice, or a column and a dotted one of the same "
                                  f"name; {fix}.")
            windows = []
            for line, cells in enumerate(reader, start=2):
                if len(cells) != len(header):
                    raise FormatError(f"{path}: line {line} has {len(cells)} cells for {len(header)} columns; {fix}.")
                row = _nest({k: _value(c) for k, c in zip(header, cells)})
                if not all(isinstance(row.get(k), float) and math.isfinite(row[k]) for k in ("t_start", "t_end")):
                    raise FormatError(f"{path}: line {line}: t_start and t_end must be finite numbers; {fix}.")
                windows.append(row)
    except FormatError:
        raise
    except FileNotFoundError:
        raise FormatError(f"{path}: missing beside summary.json; {fix}.") from None
    except UnicodeDecodeError as exc:
        raise FormatError(f"{path}: byte {exc.start} is not UTF-8 text; {fix}.") from None
    except (OSError, csv.Error) as exc:
        raise FormatError(f"{path}: cannot be read ({getattr(exc, 'strerror', None) or exc}); {fix}.") from None
    if rows is not None and len(windows) != rows:
        raise FormatError(f"{path}: {len(windows)} rows where summary.json says {rows}; {fix}.")
    return windows
