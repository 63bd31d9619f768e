"""Reading WITSML 1.3.1 / 1.4.1.1 ``log`` objects into a canonical log.

A file holds ``<logs>`` with one or more ``<log>``; a WITSML archive splits one log into
chunk files (``.../log/1/6/1/00001.xml``, ``00002.xml`` ...). Every ``<log>`` of the files
given (or of the ``.xml`` files of a folder) is one piece of the same log: the pieces must
name the same well, wellbore and log, and are put in index order, checked for overlap and
gaps.

The parse streams (``defusedxml.ElementTree.iterparse``, which forbids a DTD, and so entity
declarations and external references): header elements are kept, each ``<data>`` row is
taken as text and removed from the tree at once, and the rows are converted in blocks of
:data:`BLOCK_ROWS` by pyarrow's CSV parser (only the index and the channels a role needs),
so a 100 MB chunk is never held as a tree.

A folder can also be read in pieces (:func:`witsml_chunks`, a
:class:`~drillscope.io.chunks.ChunkedLog`): the head of every file (its header and first
indexed row) gives the channels, the order of the files and the first stamp; then the files
are read whole one at a time, by the same per-file parser (:func:`_pieces`), and their rows
cleaned and joined as :func:`read_witsml` joins them, so memory holds one file and one chunk.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from functools import lru_cache
from pathlib import Path
from typing import Iterator, Sequence
from xml.etree.ElementTree import ParseError

import numpy as np

from drillscope.io import (
    CHUNK_ROWS,
    Channel,
    ChannelMap,
    Chunk,
    ChunkedLog,
    FormatError,
    Log,
    build_log,
    qc,
    resolve_channels,
    role_unit,
    si_factor,
    vendor_unit,
)

__all__ = ["read_witsml", "witsml_chunks", "witsml_files", "is_witsml", "BLOCK_ROWS", "REQUIRED"]

#: Roles a time log must have (as the CSV reader requires them).
REQUIRED = ("surface_speed", "surface_torque")
#: Rows converted at a time.
BLOCK_ROWS = 65536
_NS_1 = ("http://www.witsml.org/schemas/1series", "http://www.witsml.org/schemas/131")
_HEADER = ("nameWell", "nameWellbore", "name", "serviceCompany", "indexType", "indexCurve", "nullValue",
           "startDateTimeIndex", "startIndex", "direction", "runNumber", "creationDate")
_TIME_TYPES = ("date time", "elapsed time")
_DEPTH_TYPES = ("measured depth", "vertical depth")


@lru_cache(maxsize=1024)
def _local(tag: str) -> tuple[str, str]:
    """Namespace and local name of an element tag (cached: a file repeats a few tags)."""
    ns, _, name = tag[1:].partition("}") if tag.startswith("{") else ("", "", tag)
    return ns, name


def is_witsml(path: Path) -> bool:
    """True for a file whose first 4 KiB hold a WITSML ``<logs>`` root (any version), or a
    folder with such a file."""
    if path.is_dir():
        return any(is_witsml(p) for p in sorted(path.glob("*.xml"))[:1])
    try:
        with open(path, "rb") as handle:
            head = handle.read(4096)
    except OSError:
        return False
    return b"<" in head and (b"witsml" in head.lower()) and (b"<logs" in head or b"<Log" in head
                                                            or b":logs" in head or b":Log" in head)


def witsml_files(path: Path) -> list[Path]:
    """The files of one log: ``path`` itself, or the ``.xml`` files of a folder."""
    if path.is_dir():
        files = sorted(p for p in path.glob("*.xml") if p.is_file())
        if not files:
            raise FormatError(f"{path}: the folder holds no .xml files; give a WITSML file or a folder of its chunks.")
        return files
    if not path.is_file():
        raise FormatError(f"{path}: no such file or folder; check the path.")
    return [path]


@dataclass
class _Curve:
    mnemonic: str
    unit: str | None
    column: int | None  # WITSML 1.3.1 columnIndex (1-based)


@dataclass
class _Piece:
    """One ``<log>`` element: its header, curves and the raw columns it needs."""

    file: Path
    number: int  # which <log> of the file, from 1
    version: str
    header: dict[str, str] = field(default_factory=dict)
    curves: list[_Curve] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    units: list[str | None] = field(default_factory=list)
    index_col: int = 0
    specs: dict[str, tuple[int, str, float]] = field(default_factory=dict)
    table: str | None = None
    index: list[np.ndarray] = field(default_factory=list)
    columns: dict[int, list[np.ndarray]] = field(default_factory=dict)
    rows: int = 0
    skipped: int = 0
    bad_cells: dict[int, int] = field(default_factory=dict)
    out_of_range: int = 0  # time stamps outside qc.STAMP_RANGE, set missing (lenient)

    @property
    def where(self) -> str:
        return f"{self.file}" + (f" (log {self.number})" if self.number > 1 else "")

    @property
    def identity(self) -> tuple[str, str, str]:
        return (self.header.get("nameWell", ""), self.header.get("nameWellbore", ""), self.header.get("name", ""))

    @property
    def index_type(self) -> str:
        return self.header.get("indexType", "").strip().lower()

    def index_array(self) -> np.ndarray:
        return np.concatenate(self.index) if self.index else np.empty(0)

    def column(self, j: int) -> np.ndarray:
        return np.concatenate(self.columns[j]) if self.columns.get(j) else np.full(self.rows, np.nan)


def _layout(piece: _Piece, mnemonics: str | None, units: str | None, channel_map: ChannelMap | None,
            required: Sequence[str]) -> None:
    """Column names and units of a piece (mnemonicList/unitList, else the curves'
    columnIndex order), its index column and each role's column."""
    if mnemonics is not None:
        piece.names = [n.strip() for n in mnemonics.split(",")]
        piece.units = [u.strip() or None for u in units.split(",")] if units is not None else []
        if units is not None and len(piece.units) != len(piece.names):
            raise FormatError(f"{piece.where}: the unitList has {len(piece.units)} units for {len(piece.names)} "
                              "mnemonics; fix the logData header.")
    else:
        piece.names = [c.mnemonic for c in _column_order(piece)]
    if not piece.names:
        raise FormatError(f"{piece.where}: the log names no curves (no mnemonicList and no logCurveInfo); "
                          "export it with its header.")
    by_name = {c.mnemonic: c.unit for c in piece.curves}
    if not piece.units:
        piece.units = [by_name.get(n) for n in piece.names]
    piece.units = [u if u is not None else by_name.get(n) for n, u in zip(piece.names, piece.units)]
    index_name = piece.header.get("indexCurve", "").strip()
    if index_name:
        if index_name not in piece.names:
            raise FormatError(f"{piece.where}: the index curve {index_name!r} is not among the columns "
                              f"({', '.join(piece.names[:10])} ...); fix indexCurve.")
        piece.index_col = piece.names.index(index_name)
    kind = piece.index_type
    if kind not in _TIME_TYPES + _DEPTH_TYPES:
        raise FormatError(f"{piece.where}: indexType {piece.header.get('indexType', '')!r} is not read; drillscope "
                          "reads logs indexed by date time, elapsed time or measured depth.")
    piece.specs, piece.table = resolve_channels(piece.where, piece.names, piece.units, channel_map,
                                                required if kind in _TIME_TYPES else (), exclude=[piece.index_col])


def _column_order(piece: _Piece) -> list[_Curve]:
    """The curves in data-column order: by their ``columnIndex`` when any has one (then every
    curve must, and the indices must be 1 to the number of curves, each once), else as listed."""
    if all(c.column is None for c in piece.curves):
        return list(piece.curves)
    numbers = [c.column for c in piece.curves]
    for c in piece.curves:
        if c.column is None:
            raise FormatError(f"{piece.where}: logCurveInfo {c.mnemonic!r} has no columnIndex while others have one; "
                              "give every curve its columnIndex (1 to the number of curves).")
    if sorted(numbers) != list(range(1, len(numbers) + 1)):  # type: ignore[type-var]
        seen = sorted(n for n in numbers if numbers.count(n) > 1 or not 1 <= n <= len(numbers))  # type: ignore
        raise FormatError(f"{piece.where}: the columnIndex values of the {len(numbers)} curves are not 1 to "
                          f"{len(numbers)} each once (found {seen[0] if seen else 'a gap'}); fix the logCurveInfo "
                          "columnIndex values, or the columns would shift.")
    return sorted(piece.curves, key=lambda c: c.column)  # type: ignore[arg-type, return-value]


def _column_index(text: str | None, mnemonic: str, where: str) -> int | None:
    """A ``columnIndex``: a positive whole number in ASCII digits, None when absent."""
    if text is None or text == "":
        return None
    if not (text.isascii() and text.isdigit()) or int(text) < 1 or len(text) > 9:
        raise FormatError(f"{where}: logCurveInfo {mnemonic!r} has columnIndex {text[:20]!r}, not a positive whole "
                          "number; fix it (1 for the first data column), or the columns would shift.")
    return int(text)


def _parse_block(piece: _Piece, rows: list[str], first_row: int, policy: str) -> None:
    """Convert a block of ``<data>`` rows: the index column and the columns of the roles."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    width = len(piece.names)
    names = [f"c{i}" for i in range(width)]
    needed = sorted({piece.index_col, *(j for j, _, _ in piece.specs.values())})
    time_index = piece.index_type == "date time"
    bad_rows: list[int] = []

    def invalid(row: "pacsv.InvalidRow") -> str:
        bad_rows.append(row.number if row.number is not None else -1)
        return "skip" if policy == "lenient" else "error"

    for k, row in enumerate(rows):
        if not row.strip() or "\n" in row or "\r" in row:
            if policy == "strict":
                what = "is empty" if not row.strip() else "holds a line break"
                raise FormatError(f"{piece.where}: data row {first_row + k} {what}; fix the row, or read with policy "
                                  "lenient to skip such rows.")
            rows[k] = "," * width  # one cell too many: skipped and counted with the ragged rows
    text = pa.py_buffer("\n".join(rows).encode("utf-8"))

    def read(numbers: bool) -> "pa.Table":
        """The block, the channel columns as float64 (``numbers``: fast, fails on a text
        cell) or as text."""
        bad_rows.clear()
        types = {n: pa.string() for n in names}
        if numbers:
            types.update({names[j]: pa.float64() for j in needed if j != piece.index_col or not time_index})
        options = dict(read_options=pacsv.ReadOptions(column_names=names, use_threads=False),
                       parse_options=pacsv.ParseOptions(delimiter=",", quote_char=False, escape_char=False,
                                                        ignore_empty_lines=False, invalid_row_handler=invalid),
                       convert_options=pacsv.ConvertOptions(include_columns=[names[j] for j in needed],
                                                            column_types=types, strings_can_be_null=True))
        return pacsv.read_csv(text, **options)

    try:
        try:
            table = read(numbers=True)
        except pa.ArrowInvalid:
            if bad_rows:
                raise
            table = read(numbers=False)  # a cell that is not a number: found and judged below
    except pa.ArrowInvalid as exc:
        where = f"data row {first_row + bad_rows[0] - 1}" if bad_rows and bad_rows[0] > 0 else "a data row"
        got = re.search(r"got (\d+)", str(exc))
        detail = f"it has {got.group(1)}" if got else str(exc).strip().splitlines()[0].rstrip(".")
        raise FormatError(f"{piece.where}: {where} does not have the {width} cells of the mnemonicList ({detail}); "
                          "fix the row, or read with policy lenient to skip such rows.") from None
    if table.num_rows + len(bad_rows) != len(rows):  # every row read or counted, never lost
        raise FormatError(f"{piece.where}: data rows {first_row} to {first_row + len(rows) - 1} read as "
                          f"{table.num_rows + len(bad_rows)} rows, not {len(rows)}; export the log again.")
    piece.skipped += len(bad_rows)
    import pandas as pd

    for j in needed:
        column = table.column(names[j])
        if pa.types.is_floating(column.type):
            values = column.to_numpy()
            (piece.index if j == piece.index_col else piece.columns.setdefault(j, [])).append(values)
            continue
        cells = column.to_pandas()
        if j == piece.index_col and time_index:
            stamps = pd.to_datetime(cells, utc=True, errors="coerce", format="ISO8601")
            bad = stamps.isna().to_numpy() & cells.notna().to_numpy()
            if bad.any() and policy == "strict":
                k = int(np.argmax(bad))
                raise FormatError(f"{piece.where}: data row {first_row + k}: {cells.iloc[k]!r} is not an ISO 8601 "
                                  "time; fix the row, or read with policy lenient to drop it.")
            ns, outside = qc.stamps_ns(stamps, piece.where, policy, lambda k: f"data row {first_row + k}")
            piece.out_of_range += outside
            piece.index.append(ns)  # NaT: int64 minimum
            continue
        values = pd.to_numeric(cells, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
        bad = np.isnan(values) & cells.notna().to_numpy()
        if bad.any():
            k = int(np.argmax(bad))
            if policy == "strict":
                raise FormatError(f"{piece.where}: data row {first_row + k}, {piece.names[j]}: {cells.iloc[k]!r} is "
                                  "not a number; fix the cell, or read with policy lenient to set such cells missing.")
            piece.bad_cells[j] = piece.bad_cells.get(j, 0) + int(bad.sum())
        (piece.index if j == piece.index_col else piece.columns.setdefault(j, [])).append(values)
    piece.rows += table.num_rows


def _one_log(path: Path) -> FormatError:
    """The chunked reader's refusal of a file with a second ``<log>``."""
    return FormatError(f"{path}: holds more than one <log>, and a folder is read in chunks one log per file; analyze "
                       "it whole with --chunk off.")


def _pieces(path: Path, channel_map: ChannelMap | None, policy: str, required: Sequence[str], *, head: bool = False,
            single: bool = False) -> Iterator[_Piece]:
    """Stream the ``<log>`` elements of one file: the one parser of the whole read and of the
    chunked one.

    Parameters
    ----------
    path : Path
        The file.
    channel_map, policy, required
        As :func:`read_witsml`'s.
    head : bool
        Look only as far as the chunked reader's plan needs: the first piece is yielded as soon
        as a row with a readable index is parsed (rows parsed 1, 2, 4 ... at a time), or at the
        end of its ``<log>``; implies ``single``.
    single : bool
        Refuse a second ``<log>`` when it starts (:func:`_one_log`).

    Raises
    ------
    FormatError
        One sentence naming the file, the place and the fix.
    """
    import defusedxml
    from defusedxml.ElementTree import iterparse

    piece: _Piece | None = None
    stack: list[str] = []
    logdata = None
    lists: dict[str, str] = {}
    rows: list[str] = []
    first_row = 1
    version = ""
    count = 0
    curve: dict[str, str] = {}

    def flush() -> None:
        nonlocal first_row
        if rows:
            _parse_block(piece, rows, first_row, policy)
            first_row += len(rows)
            rows.clear()

    data_tag = None  # the <data> tag in the document's namespace, once <logData> starts
    in_data = False  # inside a <data> row (one may not hold another)
    block = 1 if head else BLOCK_ROWS
    try:
        for event, elem in iterparse(str(path), events=("start", "end"), forbid_dtd=True):
            if elem.tag == data_tag:  # the bulk of the file: kept short
                if stack[-1:] != ["logData"] or len(stack) != 3 or (event == "start" and in_data):
                    inside = "another <data>" if in_data else f"<{stack[-1]}>"
                    raise FormatError(f"{path}: a <data> row lies inside {inside}, not directly in <logData>; "
                                      "export the log again (rows belong directly in logData).")
                in_data = event == "start"
                if event == "end":
                    if len(elem):
                        raise FormatError(f"{path}: data row {first_row + len(rows)} holds XML elements, not only "
                                          "text; export the log again.")
                    if not piece.names:
                        _layout(piece, lists.get("mnemonicList"), lists.get("unitList"), channel_map, required)
                    rows.append(elem.text or "")
                    logdata.remove(elem)
                    if len(rows) >= block:
                        flush()
                        if head and _indexed(piece).any():
                            yield piece  # the caller closes the file here
                            return
                        block = min(2 * block, BLOCK_ROWS)
                continue
            ns, name = _local(elem.tag)
            if event == "start":
                stack.append(name)
                if len(stack) == 1:
                    if "energistics" in ns or name == "Log":
                        raise FormatError(f"{path}: this is a WITSML 2.0 log, which drillscope does not read; export "
                                          "the log as WITSML 1.4.1.1 (or 1.3.1), LAS or CSV.")
                    if name != "logs" or (ns and ns not in _NS_1):
                        raise FormatError(f"{path}: the XML root is <{name}>, not a WITSML 1.x <logs>; give a "
                                          "WITSML log file.")
                    version = elem.get("version", "1.3.1" if ns.endswith("131") else "1.4.1.1")
                elif len(stack) == 2 and name == "log":
                    count += 1
                    if count > 1 and (head or single):
                        raise _one_log(path)
                    piece, lists, first_row = _Piece(path, count, version), {}, 1
                elif name == "logData" and len(stack) == 3 and piece is not None:
                    logdata = elem
                    data_tag = elem.tag[: -len("logData")] + "data"
                continue
            stack.pop()
            if piece is None:
                continue
            depth = len(stack)
            if depth == 2 and name in _HEADER:
                piece.header[name] = (elem.text or "").strip()
            elif depth == 3 and stack[-1] == "logCurveInfo" and name in ("mnemonic", "unit", "columnIndex"):
                curve[name] = (elem.text or "").strip()
            elif depth == 2 and name == "logCurveInfo":
                column = curve.get("columnIndex")
                mnemonic = curve.get("mnemonic", "")
                piece.curves.append(_Curve(mnemonic, curve.get("unit") or None,
                                           _column_index(column, mnemonic, piece.where)))
                curve = {}
                elem.clear()
            elif depth == 3 and stack[-1] == "logData" and name in ("mnemonicList", "unitList"):
                lists[name] = elem.text or ""
            elif depth == 1 and name == "log":
                if not piece.names:
                    _layout(piece, lists.get("mnemonicList"), lists.get("unitList"), channel_map, required)
                flush()
                yield piece
                piece, data_tag = None, None
                elem.clear()
    except defusedxml.DefusedXmlException:
        raise FormatError(f"{path}: the XML declares a DTD, which WITSML never needs and drillscope refuses (its "
                          "entities could expand without bound or read other files); export the log again without "
                          "it.") from None
    except ParseError as exc:
        raise FormatError(f"{path}: not well-formed XML ({exc}); the file may be cut short: export it again.") from None
    except (LookupError, UnicodeError) as exc:  # an unknown or lying declared encoding
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0].rstrip(".")[:200]
        raise FormatError(f"{path}: the XML cannot be decoded ({detail}); export it again in UTF-8.") from None
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc}); check the path and permissions.") from None
    if not count:
        raise FormatError(f"{path}: the <logs> element holds no <log>; give a WITSML log file with data.")


_NAT = np.iinfo(np.int64).min


def _indexed(piece: _Piece) -> np.ndarray:
    """Which rows of a piece have a readable index (a stamp, or a finite number)."""
    raw = piece.index_array()
    return raw != _NAT if piece.index_type == "date time" else np.isfinite(raw)


def _index_seconds(piece: _Piece, base: int) -> np.ndarray:
    """A piece's index in seconds after ``base`` [ns since the epoch] (date time), seconds
    (elapsed) or metres (depth), NaN where unreadable."""
    raw = piece.index_array()
    if piece.index_type == "date time":
        return np.where(raw == _NAT, np.nan, (raw - base) / 1e9)  # integer ns first: exact
    unit = piece.units[piece.index_col] if piece.units else None
    si = "s" if piece.index_type == "elapsed time" else "m"
    if unit is None:
        raise FormatError(f"{piece.where}: the index curve {piece.names[piece.index_col]!r} has no unit; give it "
                          "in the unitList.")
    return raw * si_factor(unit, si, f"{piece.where}: index curve {piece.names[piece.index_col]!r}")


def _files(path: str | Path | Sequence[str | Path]) -> tuple[str, list[Path]]:
    """What a log is read from (for messages and ``Log.source``) and its files."""
    if isinstance(path, (str, Path)):
        return str(path), witsml_files(Path(path))
    files = [Path(p) for p in path]
    if not files:
        raise FormatError("no WITSML file given (an empty list); give a file or a folder of its chunks.")
    for p in files:
        witsml_files(p)
    return ", ".join(str(p) for p in files), files


def _same_log(pieces: list[_Piece]) -> None:
    """Refuse pieces of different logs, or of a time and a depth index."""
    first = pieces[0]
    for p in pieces[1:]:
        if p.identity != first.identity:
            raise FormatError(f"{p.where}: holds log {p.identity[2]!r} of wellbore {p.identity[1]!r}, but "
                              f"{first.where} holds {first.identity[2]!r} of {first.identity[1]!r}; read one log "
                              "at a time (one folder per log).")
        if (p.index_type in _TIME_TYPES) != (first.index_type in _TIME_TYPES):
            raise FormatError(f"{p.where}: is indexed by {p.index_type}, {first.where} by {first.index_type}; "
                              "read one log at a time.")


def _base(pieces: list[_Piece]) -> int:
    """The earliest stamp of the date-time pieces [ns since the epoch], 0 without one."""
    stamps = [p.index_array() for p in pieces if p.rows and p.index_type == "date time"]
    finite = [s[s != _NAT] for s in stamps]
    return int(min(s.min() for s in finite if s.size)) if any(s.size for s in finite) else 0


def _order_key(index: np.ndarray) -> float:
    """Where a piece goes in index order: its least index [s or m], infinite without one."""
    return float(np.nanmin(index)) if np.isfinite(index).any() else np.inf


def _start(first: _Piece, base: int) -> datetime | None:
    """Absolute time of index 0 (``base`` [ns]), for a date-time log."""
    if first.index_type != "date time":
        return None
    return datetime.fromtimestamp(0, timezone.utc) + timedelta(microseconds=base // 1000)


def _provenance(first: _Piece, count: int) -> tuple[dict[str, str], str]:
    """The log's metadata and the reader's part of its history line (``count`` pieces)."""
    head = first.header
    meta = {k: v for k, v in (("well", head.get("nameWell")), ("wellbore", head.get("nameWellbore")),
                              ("log", head.get("name")), ("service_company", head.get("serviceCompany")),
                              ("witsml_version", first.version), ("mnemonic_table", first.table)) if v}
    history = (f"WITSML {first.version} log {meta.get('log', '?')!r} of well {meta.get('well', '?')!r}, wellbore "
               f"{meta.get('wellbore', '?')!r}"
               + (f", by {meta['service_company']}" if "service_company" in meta else "")
               + f", indexed by {first.index_type}, {count} piece{'s' if count > 1 else ''}"
               + (f", channels named by the {first.table} table" if first.table else ""))
    return meta, history


def read_witsml(path: str | Path | Sequence[str | Path], channel_map: ChannelMap | None = None,
                policy: str = "strict", required: Sequence[str] = REQUIRED, reader: str = "witsml",
                version: str = "") -> Log:
    """Read a WITSML 1.x log (a file, a folder of chunk files, or a list of files) into a
    :class:`~drillscope.io.log.Log`.

    Parameters
    ----------
    path : path-like or sequence of path-like
        One file, a folder (its ``.xml`` files), or several files of one log.
    channel_map : dict of role to ColumnSpec, optional
        Explicit curves (mnemonic, or 1-based position in the mnemonicList) and units.
    policy : str
        ``strict`` (default) or ``lenient``.
    required : sequence of str
        Roles a time log must have.
    reader, version : str
        The plugin, for the history.

    Returns
    -------
    Log
        Time [s] from the first kept sample (or depth [m]), channels in SI.

    Raises
    ------
    FormatError
        One sentence naming the file, the place and the fix.
    """
    where, files = _files(path)
    qc.check_policy(policy, where)
    pieces = [p for f in files for p in _pieces(f, channel_map, policy, required)]
    _same_log(pieces)
    first = pieces[0]
    base = _base(pieces)
    indexed = [(p, _index_seconds(p, base)) for p in pieces if p.rows]
    if not indexed:
        raise FormatError(f"{where}: the log holds no data rows; export it again with its data.")
    indexed.sort(key=lambda item: _order_key(item[1]))
    joins = _Joins(policy)
    for p, idx in indexed:
        joins.add(p, idx)
    names, roles = _roles([p for p, _ in indexed])
    warnings = joins.warnings() + [w for p, _ in indexed for w in _piece_notes(p, roles)]
    index = np.concatenate([idx for _, idx in indexed])
    columns = {j: np.concatenate([_column(p, role, _null(first)) for p, _ in indexed])
               for role, (j, _, _) in roles.items()}
    meta, history = _provenance(first, len(indexed))
    return build_log(where, index, roles, names, columns.__getitem__, policy, depth=first.index_type in _DEPTH_TYPES,
                     null=_null(first), start_time=_start(first, base), reader=reader, version=version,
                     metadata=meta, history=history, warnings=warnings)


def _null(piece: _Piece) -> float | None:
    try:
        return float(piece.header["nullValue"])
    except (KeyError, ValueError):
        return None


def _column(piece: _Piece, role: str, null: float | None) -> np.ndarray:
    """A piece's raw values for ``role``, NaN where the piece lacks it; its own null value
    set to NaN when it differs from ``null`` (the first piece's, which the log counts)."""
    if role not in piece.specs:
        return np.full(piece.rows, np.nan)
    values = piece.column(piece.specs[role][0])
    own = _null(piece)
    if own is not None and own != null:
        values[values == own] = np.nan
    return values


def _roles(pieces: list[_Piece]) -> tuple[list[str], dict[str, tuple[int, str, float]]]:
    """One set of roles over all pieces (in index order): each role's name, unit and scale
    from the first piece that has it; a piece whose unit differs is an error (a log's curve
    changes unit)."""
    names: list[str] = []
    roles: dict[str, tuple[int, str, float]] = {}
    for piece in pieces:
        for role, (j, unit, scale) in piece.specs.items():
            if role not in roles:
                roles[role] = (len(names), unit, scale)
                names.append(piece.names[j])
            elif roles[role][1] != unit:
                raise FormatError(f"{piece.where}: {piece.names[j]} is in {unit}, in an earlier chunk in "
                                  f"{roles[role][1]}; export the chunks with one unit per curve.")
    return names, roles


def _piece_notes(piece: _Piece, roles: dict[str, tuple[int, str, float]]) -> list[str]:
    """What a piece's reading repaired, and the roles it lacks (left missing there)."""
    out = []
    lacking = [r for r in roles if r not in piece.specs]
    if lacking:
        out.append(f"{piece.where}: no curve for {', '.join(lacking)}; {piece.rows} rows left missing there")
    for j, n in piece.bad_cells.items():
        out.append(f"{piece.where}: {piece.names[j]}: {qc.counted(n, 'non-numeric cell')} set missing")
    if piece.skipped:
        out.append(f"{piece.where}: {piece.skipped} data rows with the wrong number of cells skipped")
    if piece.out_of_range:
        out.append(f"{piece.where}: {qc.counted(piece.out_of_range, 'time stamp')} outside "
                   f"{qc.STAMP_RANGE[0]} to {qc.STAMP_RANGE[1]} set missing")
    return out


def _extreme(reduce: "np.ufunc | object", index: np.ndarray) -> float:
    """``np.nanmin`` or ``np.nanmax`` of an index, NaN when it holds no number."""
    return float(reduce(index)) if (~np.isnan(index)).any() else np.nan  # type: ignore[operator]


class _Joins:
    """Overlaps and gaps between consecutive pieces, given one at a time in index order.

    An overlap (a piece starting before the previous one ends) is an error under policy
    strict, counted under lenient; a gap (a start more than ``qc.GAP_FACTOR`` median steps
    after the previous end) is named once every piece is in, the median step being exact (a
    count of each positive step, not the steps themselves).
    """

    def __init__(self, policy: str) -> None:
        self.policy = policy
        self.steps: dict[float, int] = {}
        self.last: tuple[str, float] | None = None
        self.found: list[str | tuple[str, str, float]] = []

    def add(self, piece: _Piece, index: np.ndarray) -> None:
        """The next piece and its index [s or m]."""
        step = np.diff(index[np.isfinite(index)])
        values, counts = np.unique(step[step > 0], return_counts=True)
        for v, n in zip(values.tolist(), counts.tolist()):
            self.steps[v] = self.steps.get(v, 0) + n
        first = _extreme(np.nanmin, index)
        if self.last is not None:
            where, last = self.last
            if first < last:
                overlap = int(np.sum(index <= last))
                if self.policy == "strict":
                    raise FormatError(f"{piece.where}: overlaps {where} ({overlap} rows at or before its last "
                                      "index); remove the duplicate chunk, or read with policy lenient to drop the "
                                      "repeated rows.")
                self.found.append(f"{piece.where}: overlaps {where} by {overlap} rows (dropped)")
            else:
                self.found.append((piece.where, where, first - last))
        self.last = (piece.where, _extreme(np.nanmax, index))

    def median_step(self) -> float:
        """The median of the positive steps within the pieces [s or m], 0 without one."""
        if not self.steps:
            return 0.0
        values = sorted(self.steps)
        ends = np.cumsum([self.steps[v] for v in values])
        n = int(ends[-1])
        ranks = [n // 2] if n % 2 else [n // 2 - 1, n // 2]
        return float(np.median(np.array([values[int(np.searchsorted(ends, r, side="right"))] for r in ranks])))

    def warnings(self) -> list[str]:
        """The overlaps and gaps, in index order."""
        step = self.median_step()
        out = []
        for item in self.found:
            if isinstance(item, str):
                out.append(item)
            elif step and item[2] > qc.GAP_FACTOR * step:
                out.append(f"{item[0]}: starts {item[2]:g} after the end of {item[1]} (a gap between chunks)")
        return out


def _head(path: Path, channel_map: ChannelMap | None, policy: str, required: Sequence[str]) -> _Piece:
    """The first ``<log>`` of a file as far as its first readable index: its header, layout
    and that index alone (the rest of the file is left unread, unless no row has an index:
    then a second ``<log>`` is refused)."""
    scan = _pieces(path, channel_map, policy, required, head=True)
    try:
        piece = next(scan)
        if not _indexed(piece).any():
            for _ in scan:  # the rest of the file: refuses a second <log>
                pass
    finally:
        scan.close()
    piece.index, piece.columns, piece.curves = [piece.index_array()[_indexed(piece)][:1]], {}, []
    return piece


def _file(head: _Piece, channel_map: ChannelMap | None, policy: str, required: Sequence[str]) -> _Piece:
    """The one ``<log>`` of a file, whole, checked against its head."""
    piece, = list(_pieces(head.file, channel_map, policy, required, single=True))  # to the end: one <log>
    if (piece.identity, piece.index_type, piece.names, piece.units, piece.specs, _null(piece)) != (
            head.identity, head.index_type, head.names, head.units, head.specs, _null(head)):
        raise FormatError(f"{piece.where}: its header changed while the log was read; read it again once the "
                          "export is complete.")
    return piece


class _Blocks:
    """Kept samples re-blocked into chunks of ``rows`` rows (the last one shorter), copied
    into one chunk's arrays as they come: the reader holds one chunk, not the samples of
    several files and their join."""

    def __init__(self, rows: int, roles: Sequence[str]) -> None:
        self.rows, self.roles = max(1, int(rows)), list(roles)
        self.chunk: Chunk | None = None
        self.count = 0

    def add(self, t: np.ndarray, values: dict[str, np.ndarray]) -> Iterator[Chunk]:
        """Take the samples of one file; yield the chunks now full."""
        a = 0
        while a < t.size:
            if self.chunk is None:
                self.chunk = Chunk(np.empty(self.rows), {r: np.empty(self.rows) for r in self.roles})
                self.count = 0
            n = min(self.rows - self.count, t.size - a)
            span = slice(self.count, self.count + n)
            self.chunk.time[span] = t[a:a + n]
            for r in self.roles:
                self.chunk.values[r][span] = values[r][a:a + n]
            self.count += n
            a += n
            if self.count == self.rows:
                full, self.chunk = self.chunk, None
                yield full

    def close(self) -> Iterator[Chunk]:
        """The last, shorter chunk (views of the chunk's arrays: no copy)."""
        if self.chunk is not None and self.count:
            n = self.count
            yield Chunk(self.chunk.time[:n], {r: v[:n] for r, v in self.chunk.values.items()})
        self.chunk, self.count = None, 0


def witsml_chunks(path: str | Path | Sequence[str | Path], channel_map: ChannelMap | None = None,
                  policy: str = "strict", rows: int = CHUNK_ROWS, required: Sequence[str] = REQUIRED,
                  reader: str = "witsml", version: str = "") -> ChunkedLog | None:
    """:func:`read_witsml` in pieces of ``rows`` rows (drillscope.io.chunks), one file of a
    folder in memory at a time; ``None`` for a depth-indexed log.

    The head of every file (header and first indexed row, :func:`_head`) gives the channels
    (all the files' roles; a unit that changes between files is an error, a curve a file
    lacks is missing there), the order of the files (by their first index, which must be
    their least) and the first stamp. A pass then reads the files whole in that order and
    cleans their rows as the whole read does: the same samples, and after a full pass the
    same ``warnings`` and ``history`` as :func:`read_witsml`'s log before the core's quality
    control (gaps, spikes, dead channels: drillscope.pipeline.longlog).

    Parameters
    ----------
    path : path-like or sequence of path-like
        One file, a folder (its ``.xml`` files), or several files of one log.
    channel_map, policy, required, reader, version
        As :func:`read_witsml`'s.
    rows : int
        Rows per chunk [-].

    Returns
    -------
    ChunkedLog or None

    Raises
    ------
    FormatError
        One sentence naming the file, the place and the fix: here for what the heads show,
        during a pass for the rest (an overlap under policy strict, a broken file, a file with
        a second ``<log>``, a file whose rows do not start with its least index).
    """
    where, files = _files(path)
    qc.check_policy(policy, where)
    heads = [_head(f, channel_map, policy, required) for f in files]
    _same_log(heads)
    first = heads[0]
    if first.index_type in _DEPTH_TYPES:
        return None
    base = _base(heads)
    plan = [(p, _order_key(_index_seconds(p, base))) for p in heads if p.rows]
    if not plan:
        raise FormatError(f"{where}: the log holds no data rows; export it again with its data.")
    plan.sort(key=lambda item: item[1])
    names, roles = _roles([p for p, _ in plan])
    if not np.isfinite(plan[0][1]):
        raise FormatError(f"{where}: no row has a usable time index; check the index channel.")
    null = _null(first)
    sentinels = qc.null_sentinels(null)
    factors = {}
    channels = {}
    for role, (j, unit, scale) in roles.items():
        ordinary = vendor_unit(unit) or unit  # as build_log converts
        si = role_unit(role, ordinary)
        factors[role] = si_factor(ordinary, si, f"{where}: channel {names[j]!r}") * scale
        channels[role] = Channel(np.empty(0), si, names[j], unit,
                                 "none" if factors[role] == 1.0 else f"× {factors[role]:.10g}")
    meta, history = _provenance(first, len(plan))
    start_time = _start(first, base)
    if start_time is not None:
        start_time += timedelta(microseconds=round(plan[0][1] * 1e6))  # the first kept sample's

    def pieces(log: ChunkedLog) -> Iterator[Chunk]:
        joins = _Joins(policy)
        order = qc.TimeOrder("lenient", where)
        empty, infinite = dict.fromkeys(roles, 0), dict.fromkeys(roles, 0)
        hits = {role: np.zeros(sentinels.size, np.int64) for role in roles}
        notes: list[str] = []
        blocks = _Blocks(rows, roles)
        total = kept = 0
        offset = None
        for head, key in plan:
            piece = _file(head, channel_map, policy, required)
            index = _index_seconds(piece, base)
            if _order_key(index) != key:
                raise FormatError(f"{piece.where}: its first indexed row is not its earliest, so the folder's order "
                                  "is not known from the files' first rows; sort the file by its index, or analyze "
                                  "it whole with --chunk off.")
            joins.add(piece, index)
            notes.extend(_piece_notes(piece, roles))
            keep = order.add(index, range(total + 1, total + 1 + index.size))
            order.refuse_backward(policy)
            total += index.size
            t = index[keep]
            if t.size and offset is None:
                offset = float(t[0])
            t = t - (offset or 0.0)
            kept += t.size
            values = {}
            for role in roles:
                raw = np.asarray(_column(piece, role, null), np.float64)
                values[role], n_empty, found, _, n_inf = qc.convert_channel([raw], sentinels, keep, factors[role])
                empty[role] += n_empty
                infinite[role] += n_inf
                hits[role] += found
            del piece, index, keep
            yield from blocks.add(t, values)
        yield from blocks.close()
        if not kept:
            raise FormatError(f"{where}: no row has a usable time index; check the index channel.")
        warnings = joins.warnings() + notes + [w.replace(" at line ", " at data row ") for w in order.warnings()]
        for role in roles:
            if empty[role]:
                warnings.append(f"{role}: {qc.counted(empty[role], 'empty cell')} left missing")
            if hits[role].sum():
                found = ", ".join(f"{v:g}" for v, n in sorted(zip(sentinels, hits[role])) if n)
                warnings.append(f"{role}: {qc.counted(int(hits[role].sum()), 'null value')} ({found}) set missing")
            warnings.extend(qc.non_finite_warning(role, infinite[role]))
        log.warnings = warnings
        log.history = [f"read by {reader} {version}: {kept} of {total} rows, policy {policy}"
                       + (f", time offset {offset:g} s removed" if offset else "") + f"; {history}"]

    return ChunkedLog(channels, pieces, source=where, reader=reader, start_time=start_time, metadata=meta)
