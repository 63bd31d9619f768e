"""Reading field CSV exports into a canonical log.

Steps, in order: sniff the text (encoding, delimiter, decimal comma, header and unit rows),
read the table (pandas, pyarrow engine where it applies), resolve each role from an explicit
channel map or the mnemonic table, convert units once to SI, then quality control: missing
values (empty cells and null sentinels), non-numeric cells, time stamps, gaps, spikes, dead
channels and rotating segments. Every repair is counted in the log's warnings.

:func:`csv_chunks` reads the same file in pieces of bounded size (drillscope.io.chunks): the
time axis, time stamps included (:class:`_Clock`, drillscope_csv.stamps), and the channels are
made block by block by the functions the whole read applies to its one block, so the pieces
join to the whole read's samples bit for bit.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from datetime import datetime
from itertools import islice
from pathlib import Path
from typing import Iterator

import numpy as np

from drillscope.io import (
    CHUNK_ROWS,
    DEFAULT_UNITS,
    ROLES,
    Channel,
    ChannelMap,
    Chunk,
    ChunkedLog,
    FormatError,
    Log,
    is_plain_unit,
    match_columns,
    normalise_name,
    qc,
    role_unit,
    si_factor,
    text_blocks,
    unmapped_columns,
    vendor_unit,
)

from .stamps import NAT, StampPlan, block_stamps, distinct, holds_dates, plan_stamps, sample_complete, stamp_notes

__all__ = ["read_csv_log", "csv_chunks", "REQUIRED"]

REQUIRED = ("surface_speed", "surface_torque")
_HEAD_BYTES = 1 << 16
#: Whole lines the sniffer wants (header, unit row, data rows), reading past
#: :data:`_HEAD_BYTES` for long lines, up to :data:`_MAX_HEAD_BYTES`.
_HEAD_LINES = 4
_MAX_HEAD_BYTES = 256 << 20
_UNIT_IN_HEADER = re.compile(r"^(.*?)\s*[\(\[]\s*([^\)\]]*?)\s*[\)\]]\s*$")
_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$")
_FLOAT = re.compile(r"^[+-]?(\d+\.\d*|\.\d+|\d+(\.\d*)?[eE][+-]?\d+)$")  # not an integer


def _is_number(cell: str) -> bool:
    return bool(_NUMBER.match(cell.strip()))


def _head(path: Path) -> tuple[bytes, bool]:
    """The first :data:`_HEAD_BYTES` of the file, or more until :data:`_HEAD_LINES` whole
    lines are in (a header line of any length: 100 000 columns), at most
    :data:`_MAX_HEAD_BYTES`; and whether the file goes on after it."""
    with open(path, "rb") as handle:
        head = handle.read(_HEAD_BYTES)
        more = len(head) == _HEAD_BYTES
        while more and head.count(b"\n") < _HEAD_LINES:
            if len(head) >= _MAX_HEAD_BYTES:
                raise FormatError(f"{path}: the first {_HEAD_LINES} lines are longer than {_MAX_HEAD_BYTES >> 20} MiB; "
                                  "check that this is a CSV log with one row per line.")
            block = handle.read(len(head))
            head += block
            more = len(block) > 0
        more = more and bool(handle.read(1))
    return head, more


def _sniff(path: Path, policy: str) -> tuple[list[str], str]:
    """The first lines of text, and the encoding to read the file with."""
    head, cut = _head(path)
    if not head.strip():
        raise FormatError(f"{path}: the file is empty; export the log again with its data rows.")
    nul = head.find(bytes(1))
    if nul >= 0:
        raise FormatError(f"{path}: byte {nul} is a NUL: this is a binary file, not CSV text; "
                          "check that the right file was given.")
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        cut_at_end = cut and exc.start >= len(head) - 4  # a character cut by the sample
        if cut_at_end:
            text = head[: exc.start].decode("utf-8-sig", errors="replace")
        elif policy == "strict":
            line = head[: exc.start].count(b"\n") + 1
            raise FormatError(f"{path}: line {line} is not UTF-8 text; convert the file to UTF-8, or read it "
                              "with policy lenient (Latin-1).") from None
        else:
            return _lines(path, cut, head.decode("latin-1")), "latin-1"
    return _lines(path, cut, text), "utf-8"


def _lines(path: Path, cut: bool, text: str) -> list[str]:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if cut and len(lines) > 1:
        lines = lines[:-1]  # the last line of the sample may be cut
    if not lines:
        raise FormatError(f"{path}: the file holds no text lines; export the log again with its data rows.")
    return lines[:200]


def _delimiter(lines: list[str]) -> str:
    best, best_score = r"\s+", 0
    for cand in (",", ";", "\t", "|"):
        counts = [ln.count(cand) for ln in lines]
        if not counts or max(counts) == 0:
            continue
        mode = max(set(counts), key=counts.count)
        score = counts.count(mode) * (mode > 0)
        if score > best_score:
            best, best_score = cand, score
    return best


def _split(line: str, sep: str) -> list[str]:
    cells = re.split(sep, line.strip()) if sep == r"\s+" else line.split(sep)
    return [c.strip().strip('"').strip("'").strip() for c in cells]


def _column_label(index: int, names: list[str] | None) -> str:
    return f"column {index + 1}" + (f" {names[index]!r}" if names else "")


def _float_columns(sample: list[str], sep: str, needed: list[int]) -> list[int]:
    """The needed columns that pyarrow will infer as float64: numbers only in the sample,
    one of them written with a fraction or an exponent. The sample lies in pyarrow's first
    block, from which it infers a column's type, so reading these columns as float64 from
    the start gives the same values (and a column that holds something else after the
    sample still fails, as inferred it would)."""
    rows = [_split(line, sep) for line in sample]
    floats = []
    for j in needed:
        cells = [row[j] for row in rows if j < len(row) and row[j]]
        if cells and all(_is_number(c) for c in cells) and any(_FLOAT.match(c) for c in cells):
            floats.append(j)
    return floats


def _block_size(lines: list[str]) -> int:
    """pyarrow's parse block [bytes] for lines like ``lines``: its default of 1 MiB, or room
    for four of the longest line (a row must fit in a block; a 100 000-column header is 2 MB)."""
    return max(1 << 20, 4 * max(len(line.encode()) + 1 for line in lines))


def _pyarrow_columns(path: Path, sep: str, header_rows: int, width: int, needed: list[int], encoding: str,
                     floats: list[int], block_size: int,
                     texts: tuple[int, ...] = ()) -> dict[int, "list[np.ndarray] | object"]:
    """:func:`_read_columns` by pyarrow's parser, the ``floats`` columns read as float64 and
    the ``texts`` columns (time stamps) as text."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    names = [f"c{i}" for i in range(width)]
    table = pacsv.read_csv(
        path,
        read_options=pacsv.ReadOptions(skip_rows=header_rows, column_names=names, block_size=block_size,
                                       encoding="utf8" if encoding == "utf-8" else encoding),
        parse_options=pacsv.ParseOptions(delimiter=sep),
        convert_options=pacsv.ConvertOptions(include_columns=[names[j] for j in needed],
                                             column_types={**{names[j]: pa.float64() for j in floats},
                                                     **{names[j]: pa.string() for j in texts}}),
    )
    out: dict[int, object] = {}
    for j in needed:
        col = table.column(names[j])
        if pa.types.is_floating(col.type) or pa.types.is_integer(col.type) or pa.types.is_null(col.type):
            out[j] = _float_chunks(col.cast(pa.float64()))
        elif pa.types.is_binary(col.type):
            raise FormatError(f"{path}: column {j + 1} holds bytes that are not {encoding} text; convert the "
                              "file to UTF-8, or read it with policy lenient (Latin-1).")
        else:
            out[j] = col.to_pandas()
    return out


def _float_chunks(col: object) -> list[np.ndarray]:
    """The chunks of a float64 pyarrow column as read-only numpy arrays, NaN for the nulls
    (empty cells), without pandas: pyarrow's ``to_numpy`` imports it (0.4 s), so nulls are
    filled first and every chunk's data buffer is taken as it is, without a copy."""
    import pyarrow.compute as pc

    out = []
    for chunk in col.chunks:  # type: ignore[attr-defined]
        if not len(chunk):
            continue
        if chunk.null_count:
            chunk = pc.fill_null(chunk, np.nan)
        out.append(np.frombuffer(chunk.buffers()[1], dtype=np.float64, count=len(chunk), offset=8 * chunk.offset))
    return out


def _read_columns(path: Path, sep: str, decimal: str, header_rows: int, width: int, needed: list[int],
                  encoding: str, sample: list[str], block_size: int,
                  texts: tuple[int, ...] = ()) -> dict[int, "list[np.ndarray] | object"]:
    """The needed columns only: a list of float arrays (the table's chunks, in order) where
    a column is all numbers (or empty), else a pandas string series. pyarrow's CSV parser
    where it applies (float64 from the start for the columns :func:`_float_columns` finds
    in the ``sample`` lines, all inferred if that read fails), pandas' C parser for decimal
    commas and white-space delimiters (pandas is imported only for those: the pyarrow path
    never needs it)."""
    try:
        if sep != r"\s+" and decimal == "." and len(sep) == 1:
            floats = [j for j in _float_columns(sample, sep, needed) if j not in texts]
            if floats:
                try:
                    return _pyarrow_columns(path, sep, header_rows, width, needed, encoding, floats, block_size, texts)
                except FormatError:
                    raise
                except Exception:  # a cell that is not a number after the sample: infer all types
                    pass
            return _pyarrow_columns(path, sep, header_rows, width, needed, encoding, [], block_size, texts)
        import pandas as pd

        frame = pd.read_csv(path, engine="c", decimal=decimal, sep=sep, header=None, skiprows=header_rows,
                            names=list(range(width)), usecols=needed, encoding=encoding)
        return {j: ([frame[j].to_numpy(dtype=np.float64)] if frame[j].dtype.kind in "fiu" else frame[j])
                for j in needed}
    except FormatError:
        raise
    except Exception as exc:  # pandas and pyarrow raise many types for a broken table
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FormatError(f"{path}: the table cannot be parsed ({detail}); check the delimiter and the row "
                          "lengths.") from None


def _row_count(col: "list[np.ndarray] | object") -> int:
    """Rows in a column as :func:`_read_columns` returns it."""
    return sum(chunk.size for chunk in col) if isinstance(col, list) else len(col)


def _series(col: "list[np.ndarray] | object") -> object:
    """A column as :func:`_read_columns` returns it, as one pandas series."""
    import pandas as pd

    return pd.Series(np.concatenate(col)) if isinstance(col, list) else pd.Series(col)


def _text(col: "list[np.ndarray] | object") -> object:
    """A column as :func:`_read_columns` returns it, as one pandas series of text (a date
    column of numbers such as 20240501 as their digits; a number with a fraction, or too
    large for its digits to be exact, as Python writes it, which no date format reads)."""
    if isinstance(col, list):
        import pandas as pd

        x = np.concatenate(col) if col else np.empty(0)
        with np.errstate(invalid="ignore"):
            whole = (np.abs(x) < 2.0**53) & (x == np.floor(x))
        out = pd.Series(pd.NA, index=range(x.size), dtype="string")
        out[whole] = pd.Series(x[whole]).astype("int64").astype("string").to_numpy()
        other = ~whole & ~np.isnan(x)
        if other.any():
            out[other] = [repr(float(v)) for v in x[other]]
        return out
    return _series(col)


def _scaled(chunks: list[np.ndarray], factor: float) -> np.ndarray:
    """The chunks of a numeric column times ``factor``, as one new array."""
    out = np.empty(sum(chunk.size for chunk in chunks))
    start = 0
    for chunk in chunks:
        np.multiply(chunk, factor, out=out[start:start + chunk.size])
        start += chunk.size
    return out


@dataclass(frozen=True)
class _Layout:
    """What the first lines of a CSV file say: text, delimiter, header, and each role's
    column ``(index, unit, scale)``."""

    lines: list[str]
    encoding: str
    sep: str
    decimal: str
    header_rows: int
    width: int
    names: list[str] | None
    specs: dict[str, tuple[int, str | None, float]]
    table: str | None = None
    #: Each role's unit as the file (or the map) spells it, before the vendor table's spelling.
    raw_units: dict[str, str | None] = field(default_factory=dict)
    #: Warnings of the layout: channels left out for want of a unit.
    notes: tuple[str, ...] = ()
    #: Header names no role took.
    unmapped: tuple[str, ...] = ()

    def metadata(self) -> dict[str, str]:
        """``mnemonic_table`` and ``unmapped_columns`` (printed by ``inspect``)."""
        out = {"mnemonic_table": self.table} if self.table else {}
        if self.unmapped:
            out["unmapped_columns"] = f"{len(self.unmapped)} left out: " + ", ".join(self.unmapped)
        return out


def _layout(path: Path, channel_map: ChannelMap | None, policy: str, required: tuple[str, ...]) -> _Layout:
    """Sniff the file and resolve every role to a column (one sentence on failure)."""
    qc.check_policy(policy, str(path))
    if not path.is_file():
        raise FormatError(f"{path}: no such file; check the path.")
    lines, encoding = _sniff(path, policy)
    sep = _delimiter(lines)
    first = _split(lines[0], sep)
    has_header = not any(_is_number(c) for c in first if c)
    header_rows = 0
    names: list[str] | None = None
    units: list[str | None] = [None] * len(first)
    if has_header:
        header_rows = 1
        names = first
        if len(lines) > 2 and not any(_is_number(c) for c in _split(lines[1], sep) if c):
            header_rows = 2
            units = ([u or None for u in _split(lines[1], sep)] + [None] * len(first))[: len(first)]
        for i, name in enumerate(names):
            m = _UNIT_IN_HEADER.match(name)
            if m and m.group(1):
                names[i], units[i] = m.group(1).strip(), units[i] or m.group(2).strip() or None
    if len(lines) <= header_rows:
        raise FormatError(f"{path}: there are no data rows after the header (line {header_rows}); "
                          "export the log again with its data.")
    sample = lines[header_rows: header_rows + 50]
    decimal = "," if sep != "," and any(re.search(r"\d,\d", ln) for ln in sample) else "."
    width = len(_split(lines[header_rows], sep))
    if names is not None and len(names) != width:
        raise FormatError(f"{path}: line {header_rows + 1} has {width} fields but the header has {len(names)}; "
                          "fix the header or the delimiter.")

    # resolve roles
    specs: dict[str, tuple[int, str | None, float]] = {}
    raw: dict[str, str | None] = {}
    for role, spec in (channel_map or {}).items():
        if isinstance(spec.column, int):
            if spec.column > width:
                raise FormatError(f"{path}: the map puts {role} in column {spec.column}, but the file has {width} "
                                  "columns.")
            j = spec.column - 1
        else:
            matches = [i for i, n in enumerate(names or [])
                       if n == spec.column or normalise_name(n) == normalise_name(spec.column)]
            if not matches:
                raise FormatError(f"{path}: the map names column {spec.column!r} for {role}, but the header has "
                                  f"{', '.join(names or ['no names'])}; use one of those names or a column number.")
            j = matches[0]
        specs[role] = (j, spec.unit or units[j], spec.scale)
        raw[role] = specs[role][1]
    table = None
    if names is not None:
        columns, table = match_columns(names, {role: j for role, (j, _, _) in specs.items()}, units)
        for role, j in columns.items():
            if role not in specs:
                unit = units[j] or DEFAULT_UNITS.get(normalise_name(names[j]))
                if unit is None and role in ROLES and ROLES[role][0] == "-":
                    unit = "-"  # a code or a flag needs no unit
                specs[role] = (j, unit, 1.0)
                raw[role] = unit
    notes: list[str] = []
    for role, (j, unit, scale) in list(specs.items()):
        if role in ("time", "date") or role not in ROLES:
            continue
        if ROLES[role][0] != "-" and is_plain_unit(unit):
            label = _column_label(j, names)
            if role == "surface_torque":
                raise FormatError(f"{path}: {label} ({role}) is logged {unit!r}, a plain number (on some rigs a "
                                  "share of motor current), not a torque; give its unit (and scale) with --map "
                                  f"{role}={j + 1}:kft.lbf or a channel-map file.")
            if role in required:
                raise FormatError(f"{path}: {label} ({role}) is logged {unit!r}, a plain number without a unit; "
                                  f"give its unit with --map {role}={j + 1}:UNIT or a channel-map file.")
            notes.append(f"{role}: {label} is logged {unit!r}, a plain number, so it is left out; map it with "
                         f"--map {role}={j + 1}:UNIT to use it")
            del specs[role]
            continue
        specs[role] = (j, vendor_unit(unit, table), scale)
    found = (", ".join(f"{j + 1}: {n!r}" for j, n in enumerate(names)) if names
             else f"{width} unnamed columns (no header)")
    # a measured bit speed is classified as it is: the surface channels are then optional
    for role in ("time", *(() if "downhole_speed" in specs else required)):
        if role not in specs:
            raise FormatError(f"{path}: no column for {role}; found {found}; map it with --map {role}=COLUMN:UNIT "
                              "or a channel-map file.")
    unmapped = tuple(unmapped_columns(names, [j for j, _, _ in specs.values()])) if names else ()

    return _Layout(lines, encoding, sep, decimal, header_rows, width, names, specs, table, raw, tuple(notes), unmapped)


def _stamp_columns(layout: _Layout) -> tuple[int, ...]:
    """The time and date columns, when their sampled cells are not all numbers (time stamps,
    read as text)."""
    rows = [_split(line, layout.sep) for line in layout.lines[layout.header_rows:]]
    out = []
    for role in ("time", "date"):
        if role in layout.specs:
            j = layout.specs[role][0]
            cells = [r[j] for r in rows if j < len(r) and r[j]]
            if cells and not all(_is_number(c) for c in cells):
                out.append(j)
    return tuple(out)


def _factors(path: Path, layout: _Layout) -> list[tuple[str, int, str, float, str]]:
    """Per channel role: its column, unit (the ordinary spelling of the vendor's), factor to
    SI and label."""
    names = layout.names
    out = []
    for role, (j, unit, scale) in layout.specs.items():
        if role in ("time", "date") or role not in ROLES:
            continue
        label = _column_label(j, names)
        if unit is None:
            raise FormatError(f"{path}: {label} ({role}) has no unit; give it in the header, e.g. "
                              f"'{names[j] if names else role} [{ROLES[role][0]}]', or map it with "
                              f"--map {role}={j + 1}:UNIT.")
        out.append((role, j, unit, si_factor(unit, role_unit(role, unit), f"{path}: {label}") * scale, label))
    return out


def _utc(ns: int) -> datetime:
    """A time-zone aware datetime (UTC) of ``ns`` [ns since the epoch]."""
    import pandas as pd

    return pd.Timestamp(ns, tz="UTC").to_pydatetime()


class _Clock:
    """The time axis of a file whose time column holds stamps, one block of rows at a time
    (the whole file is one block): the stamps as the file's plan reads them
    (drillscope_csv.stamps), the unreadable ones refused (strict) or counted (lenient), and
    each row's time [s] after the file's first readable stamp. The whole read and the read in
    pieces share it, so they give the same time axis and warnings to the bit.

    Parameters
    ----------
    path : Path
        The file, for messages.
    layout : _Layout
        Its layout (the time and date columns, their names).
    policy : str
        ``strict`` or ``lenient``.
    plan : StampPlan
        How the file's stamps are read (:func:`drillscope_csv.stamps.plan_stamps`).
    """

    def __init__(self, path: Path, layout: _Layout, policy: str, plan: StampPlan) -> None:
        self.path, self.policy, self.plan = path, policy, plan
        self.label = _column_label(layout.specs["time"][0], layout.names)
        #: The file's first readable stamp [ns since the epoch]: known before any time is asked for.
        self.first: int | None = None
        self.rows = self.bad = self.beyond = 0
        #: The first unreadable row: its line, its cell as written, and whether it is a stamp
        #: outside the range (not one that does not read).
        self.first_bad: tuple[int, str, bool] | None = None

    def ns(self, tcol: object, dcol: object, line0: int) -> np.ndarray:
        """The stamps of one block [ns since the epoch, :data:`NAT` where none]: its time column
        ``tcol`` and date column ``dcol`` (``None`` where the plan reads none) as
        :func:`_read_columns` returns them, its first row on file line ``line0``."""
        time_text = _series(tcol)
        date_text = None if dcol is None else _text(dcol)
        stamps = block_stamps(self.plan, time_text, date_text)
        self.rows += stamps.ns.size
        self.beyond += stamps.beyond
        if stamps.bad.any():
            self.bad += int(stamps.bad.sum())
            if self.first_bad is None:
                k = int(np.argmax(stamps.bad))
                cell = str(time_text.iloc[k]) if date_text is None else f"{date_text.iloc[k]} {time_text.iloc[k]}"
                self.first_bad = (line0 + k, cell, bool(stamps.outside[k]))
            if self.policy == "strict":
                self.refuse()
        return stamps.ns

    def refuse(self) -> None:
        """Raise for the first unreadable stamp, in one sentence."""
        assert self.first_bad is not None
        line, cell, outside = self.first_bad
        if outside:
            raise FormatError(f"{self.path}: line {line}, {self.label}: {cell!r} is not a time stamp drillscope can "
                              "hold (1677-09-21 to 2262-04-11); check the date, or read with --policy lenient to "
                              "drop such rows.")
        raise FormatError(f"{self.path}: line {line}, {self.label}: {cell!r} is not a time stamp; use ISO 8601 "
                          "(2024-05-01T12:00:00Z) or elapsed seconds.")

    def seconds(self, ns: np.ndarray) -> np.ndarray:
        """Time [s] after the first stamp (:attr:`first`), NaN where ``ns`` has none."""
        assert self.first is not None
        return np.where(ns != NAT, (ns - self.first) / 1e9, np.nan)

    def start_time(self) -> datetime:
        """The first stamp (:attr:`first`), a time-zone aware datetime (UTC)."""
        assert self.first is not None
        return _utc(self.first)

    def warnings(self) -> list[str]:
        """The unreadable stamps dropped and the stamps' notes, counted over the blocks so far."""
        out = [f"time: {qc.counted(self.bad, 'unreadable time stamp')} dropped"] if self.bad else []
        return out + stamp_notes(self.plan, self.beyond)


def read_csv_log(path: str | Path, channel_map: ChannelMap | None = None, policy: str = "strict",
                 required: tuple[str, ...] = REQUIRED, reader: str = "csv", version: str = "") -> Log:
    """Read a CSV export into a :class:`~drillscope.io.log.Log` (SI units, quality-controlled).

    Parameters
    ----------
    path : path-like
        The file.
    channel_map : dict of role to ColumnSpec, optional
        Explicit columns and units; they take precedence over the mnemonic table.
    policy : str
        ``strict`` (default) or ``lenient`` (drillscope.io.qc.POLICIES).
    required : tuple of str
        Roles that must be found.

    Raises
    ------
    FormatError
        One sentence with the file, the line or column, and the fix.
    """
    path = Path(path)
    layout = _layout(path, channel_map, policy, required)
    lines, encoding, sep, decimal = layout.lines, layout.encoding, layout.sep, layout.decimal
    header_rows, width, names, specs = layout.header_rows, layout.width, layout.names, layout.specs
    needed = sorted({j for j, _, _ in specs.values()})
    frame = _read_columns(path, sep, decimal, header_rows, width, needed, encoding, lines[header_rows:],
                          _block_size(lines), _stamp_columns(layout))
    n_rows = _row_count(next(iter(frame.values())))

    warnings: list[str] = list(layout.notes)
    line_of = range(header_rows + 1, header_rows + 1 + n_rows)  # file line of each row

    def numeric(j: int, label: str) -> list[np.ndarray]:
        col = frame[j]
        if isinstance(col, list):
            return col

        text = col.astype("string").str.strip()
        if decimal == ",":
            text = text.str.replace(",", ".", regex=False)
        values, bad = qc.number_cells(text)
        if bad.any():
            k = int(np.argmax(bad))
            if policy == "strict":
                raise FormatError(f"{path}: line {line_of[k]}, {label}: {text.iloc[k]!r} is not a number; fix the "
                                  "cell, or read with policy lenient to treat such cells as missing.")
            warnings.append(qc.non_numeric_warning(label, bad, f"line {line_of[k]}"))
        return [values]

    # time axis
    tj, tunit, _ = specs["time"]
    tcol = frame[tj]
    start_time = None
    if isinstance(tcol, list) or all(_is_number(c) for c in tcol.astype("string").dropna().head(20)):
        label = _column_label(tj, names)
        t = _scaled(numeric(tj, label), si_factor(vendor_unit(tunit) or "s", "s", f"{path}: {label}"))
    else:  # time stamps (drillscope_csv.stamps)
        dj = specs["date"][0] if "date" in specs else None
        dates = None if dj is None else _text(frame[dj])
        plan = plan_stamps(_series(tcol), dates, zone=layout.raw_units.get("time"),
                           date_name=names[dj] if names and dj is not None else None)
        clock = _Clock(path, layout, policy, plan)
        ns = clock.ns(tcol, frame[dj] if plan.dates is not None else None, header_rows + 1)
        if clock.bad and clock.bad == n_rows:  # every row unreadable: no policy reads this
            clock.refuse()
        warnings.extend(clock.warnings())
        ok = ns != NAT
        if not ok.any():
            raise FormatError(f"{path}: no row has a usable time stamp; check the time column.")
        clock.first = int(ns[int(np.argmax(ok))])
        start_time = clock.start_time()
        t = clock.seconds(ns)

    keep, time_warnings = qc.clean_time(t, policy, str(path), line_of)
    warnings.extend(time_warnings)
    if not keep.all():
        t = t[keep]
    if t.size == 0:
        raise FormatError(f"{path}: no row has a usable time stamp; check the time column.")
    offset = t[0]
    if offset or np.signbit(offset):
        t -= offset  # in place: t is this reader's own array

    channels: dict[str, Channel] = {}
    ranges: dict[str, tuple[int, float, float]] = {}
    for role, j, unit, factor, label in _factors(path, layout):
        si = role_unit(role, unit)
        raw = numeric(j, label)
        values, n_empty, hits, ranges[role], n_inf = qc.convert_channel(raw, np.asarray(qc.NULL_SENTINELS), keep,
                                                                        factor)
        warnings.extend(_missing_warnings(role, n_empty, hits, n_inf))
        channels[role] = Channel(values, si, names[j] if names else f"column {j + 1}",
                                 layout.raw_units.get(role) or unit, _conversion(factor))

    return qc.finish(Log(
        time=t,
        channels=channels,
        start_time=start_time,
        source=str(path),
        reader=reader,
        warnings=warnings,
        history=[_history(reader, version, int(keep.sum()), n_rows, layout, policy, offset)],
        metadata=layout.metadata(),
    ), ranges)


def _missing_warnings(role: str, n_empty: int, hits: np.ndarray, n_inf: int) -> list[str]:
    out = [f"{role}: {qc.counted(n_empty, 'empty cell')} left missing"] if n_empty else []
    out += qc.non_finite_warning(role, n_inf)
    if hits.sum():
        found = ", ".join(f"{v:g}" for v, n in sorted(zip(qc.NULL_SENTINELS, hits)) if n)
        out.append(f"{role}: {qc.counted(int(hits.sum()), 'null value')} ({found}) set missing")
    return out


def _conversion(factor: float) -> str:
    return "none" if factor == 1.0 else f"× {factor:.10g}"


def _history(reader: str, version: str, kept: int, rows: int, layout: _Layout, policy: str, offset: float) -> str:
    return (f"read by {reader} {version}: {kept} of {rows} rows, delimiter {layout.sep!r}, decimal "
            f"{layout.decimal!r}, {layout.header_rows} header lines, policy {policy}"
            + (f", time offset {offset:g} s removed" if offset else ""))


#: Bytes of text read and parsed at a time (:func:`_blocks`): a block of more is parsed in parts.
_PARSE_BYTES = 4 << 20
_CONVERSION = re.compile(r"In CSV column #(\d+): (?:Row #\d+: )?CSV conversion error to \w+: invalid value '(.*)'$",
                         re.DOTALL)
_FIELDS = re.compile(r"CSV parse error: Expected (\d+) columns, got (\d+)")


def _broken_row(path: Path, layout: _Layout, text: bytes, lines_before: int, detail: str) -> FormatError:
    """The error of a block pyarrow cannot parse (its message ``detail``), naming the file line
    it names: the first line of ``text`` (after ``lines_before`` lines of the file) holding
    the cell that is not a number, or the fields too few or too many."""
    lines = text.decode("utf-8" if layout.encoding == "utf-8" else layout.encoding, errors="replace").split("\n")
    if (m := _CONVERSION.match(detail)) is not None:
        j, value = int(m.group(1)), m.group(2)
        k = next((k for k, ln in enumerate(lines) if (cells := _split(ln, layout.sep)) and len(cells) > j
                  and cells[j] == value.strip().strip('"')), None)
        if k is not None:
            return FormatError(f"{path}: line {lines_before + k + 1}, {_column_label(j, layout.names)}: {value!r} "
                               "is not a number; fix the cell, or analyze with --chunk off to read text cells (as "
                               "missing under policy lenient).")
    if (m := _FIELDS.match(detail)) is not None:
        got = int(m.group(2))
        k = next((k for k, ln in enumerate(lines) if ln.strip() and len(ln.split(layout.sep)) == got), None)
        if k is not None:
            return FormatError(f"{path}: line {lines_before + k + 1} has {got} fields but the header has "
                               f"{layout.width}; fix the row, or remove it.")
    return FormatError(f"{path}: after line {lines_before}, a row cannot be read ({detail.splitlines()[0]}); fix "
                       "the row, or analyze with --chunk off to read text cells (as missing under policy lenient).")


def _blocks(path: Path, layout: _Layout, size: int, needed: list[int],
            texts: tuple[int, ...]) -> Iterator[tuple[int, int, dict[int, object]]]:
    """The rows after the header in blocks of about ``size`` bytes of whole lines, parsed by
    pyarrow: per block, the file line of its first row, its rows, and its ``needed`` columns
    as :func:`_read_columns` returns them (the ``texts`` columns as text, the others as
    float64 chunks). The text is read and parsed :data:`_PARSE_BYTES` at a time
    (drillscope.io.text_blocks) and the parts joined, so that the memory a block takes beyond
    its columns does not grow with ``size``. A row pyarrow cannot parse is an error naming
    its line (:func:`_broken_row`)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    names = [f"c{i}" for i in range(layout.width)]
    options = {"read_options": pacsv.ReadOptions(column_names=names, block_size=_block_size(layout.lines),
                                                 encoding="utf8" if layout.encoding == "utf-8" else layout.encoding),
               "parse_options": pacsv.ParseOptions(delimiter=layout.sep),
               "convert_options": pacsv.ConvertOptions(
                   include_columns=[names[j] for j in needed],
                   column_types={names[j]: pa.string() if j in texts else pa.float64() for j in needed})}
    part = min(size, _PARSE_BYTES)

    def joined(parts: list[dict[int, object]]) -> dict[int, object]:
        if len(parts) == 1:
            return parts[0]
        import pandas as pd

        return {j: pd.concat([c[j] for c in parts], ignore_index=True) if j in texts
                else [chunk for c in parts for chunk in c[j]] for j in needed}  # type: ignore[attr-defined]

    row = held = rows = 0
    parts: list[dict[int, object]] = []
    for k, text in enumerate(text_blocks(path, layout.header_rows, part)):
        try:
            batch = pacsv.read_csv(pa.py_buffer(text), **options)
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            # the file lines before this part, blank ones too (pyarrow skips them): counted only now
            before = sum(b.count(b"\n") for b in islice(text_blocks(path, layout.header_rows, part), k))
            raise _broken_row(path, layout, text, layout.header_rows + before,
                              str(exc).strip() or type(exc).__name__) from None
        parts.append({j: batch.column(names[j]).to_pandas() if j in texts else _float_chunks(batch.column(names[j]))
                      for j in needed})
        held += len(text)
        rows += batch.num_rows
        if held + part > size:  # another part would take the block past its size
            yield layout.header_rows + 1 + row, rows, joined(parts)
            row, held, rows, parts = row + rows, 0, 0, []
    if parts:
        yield layout.header_rows + 1 + row, rows, joined(parts)


def _stamp_plan(path: Path, layout: _Layout, policy: str, size: int,
                texts: tuple[int, ...]) -> tuple[StampPlan, int] | None:
    """How the file's stamps are read and its first readable stamp [ns since the epoch],
    decided as the whole read decides them, before any piece is read: the time column's first
    cells (the layout, the format of a date-time column), the distinct dates of the whole
    file (a first pass over the date column alone, in blocks), then the rows up to the first
    readable stamp (unreadable ones before it refused under strict). ``None`` where the whole
    read takes the time column for numbers after all."""
    import pandas as pd

    tj = layout.specs["time"][0]
    dj = layout.specs["date"][0] if "date" in layout.specs else None
    small = min(size, 1 << 20)
    head: list[object] = []
    for _, _, columns in _blocks(path, layout, small, [tj], texts):
        head.append(columns[tj])
        if sample_complete(pd.concat(head, ignore_index=True)):
            break
    first_cells = pd.concat(head, ignore_index=True) if head else pd.Series([], dtype="string")
    if all(_is_number(c) for c in first_cells.astype("string").dropna().head(20)):
        return None  # numbers in the first cells: the whole read takes them for elapsed time
    dates = None
    if dj is not None and not holds_dates(first_cells):
        seen: dict[str, None] = {}
        for _, _, columns in _blocks(path, layout, _PARSE_BYTES, [dj], texts):
            seen.update(dict.fromkeys(distinct(_text(columns[dj]))))
        dates = list(seen)
    plan = plan_stamps(first_cells, dates, zone=layout.raw_units.get("time"),
                       date_name=layout.names[dj] if layout.names and dj is not None else None)
    probe = _Clock(path, layout, policy, plan)
    read = [tj] if plan.dates is None else [tj, dj]
    for line0, _, columns in _blocks(path, layout, small, read, texts):  # type: ignore[arg-type]
        ns = probe.ns(columns[tj], None if plan.dates is None else columns[dj], line0)
        ok = ns != NAT
        if ok.any():
            return plan, int(ns[int(np.argmax(ok))])
    if probe.bad and probe.bad == probe.rows:
        probe.refuse()
    raise FormatError(f"{path}: no row has a usable time stamp; check the time column.")


def csv_chunks(path: str | Path, channel_map: ChannelMap | None = None, policy: str = "strict",
               rows: int = CHUNK_ROWS, required: tuple[str, ...] = REQUIRED, reader: str = "csv",
               version: str = "") -> ChunkedLog | None:
    """:func:`read_csv_log` in pieces of about ``rows`` rows (drillscope.io.chunks): the same
    samples, start time, warnings (those of the reader: the core checks gaps, spikes and dead
    channels over the pieces) and history, or ``None`` for a layout only the whole-file reader
    handles: white-space delimiters and decimal commas.

    The time column may hold elapsed numbers or time stamps: a date-time column, or a date
    column and a time-of-day column (EDR exports), read by the same plan as the whole read
    (drillscope_csv.stamps), which is made before the first piece: from the time column's
    first cells and, with a date column, every distinct date of the file (a first pass over
    that column alone). An unreadable stamp is refused (strict) when its piece is read, so a
    strict read may refuse, in one sentence, a file whose pieces it has begun to give. Cells
    of the channels must be numbers (or empty, or null words pyarrow knows): a text cell is an
    error here under either policy, where the whole-file reader sets it missing under
    ``lenient``.
    """
    path = Path(path)
    layout = _layout(path, channel_map, policy, required)
    if layout.sep == r"\s+" or len(layout.sep) != 1 or layout.decimal != ".":
        return None
    tj, tunit, _ = layout.specs["time"]
    factors = _factors(path, layout)
    line_bytes = np.mean([len(line.encode()) + 1 for line in layout.lines[layout.header_rows:]])
    block = max(1 << 12, int(rows * line_bytes))  # bytes of text pyarrow parses at a time
    texts = _stamp_columns(layout)
    plan: StampPlan | None = None
    first = 0
    tfactor = 1.0
    if tj in texts:  # time stamps, not numbers, in the sampled cells
        found = _stamp_plan(path, layout, policy, block, texts)
        if found is None:
            return None
        plan, first = found
    else:
        tfactor = si_factor(vendor_unit(tunit) or "s", "s", f"{path}: {_column_label(tj, layout.names)}")
    dj = layout.specs["date"][0] if plan is not None and plan.dates is not None else None
    needed = sorted({tj, *(() if dj is None else (dj,)), *(j for _, j, *_ in factors)})
    channels = {role: Channel(np.empty(0), role_unit(role, unit),
                              layout.names[j] if layout.names else f"column {j + 1}",
                              layout.raw_units.get(role) or unit, _conversion(factor))
                for role, j, unit, factor, _ in factors}
    sentinels = np.asarray(qc.NULL_SENTINELS)

    def pieces(log: ChunkedLog) -> Iterator[Chunk]:
        order = qc.TimeOrder(policy, str(path))
        clock = None if plan is None else _Clock(path, layout, policy, plan)
        if clock is not None:
            clock.first = first
        empty = {role: 0 for role, *_ in factors}
        infinite = {role: 0 for role, *_ in factors}
        hits = {role: np.zeros(len(sentinels), np.int64) for role, *_ in factors}
        row = kept = 0
        offset = None
        for line0, n, columns in _blocks(path, layout, block, needed, texts if plan is not None else ()):
            row += n
            if clock is None:
                t = _scaled(columns[tj], tfactor)  # type: ignore[arg-type]
            else:
                t = clock.seconds(clock.ns(columns[tj], None if dj is None else columns[dj], line0))
            keep = order.add(t, range(line0, line0 + n))
            t = t[keep]
            if not t.size:
                continue
            if offset is None:
                offset = float(t[0])
            t -= offset
            kept += t.size
            values = {}
            for role, j, _unit, factor, _label in factors:
                values[role], n_empty, found, _, n_inf = qc.convert_channel(columns[j], sentinels,  # type: ignore[arg-type]
                                                                            keep, factor)
                empty[role] += n_empty
                infinite[role] += n_inf
                hits[role] += found
            yield Chunk(t, values)
        if not kept:
            raise FormatError(f"{path}: no row has a usable time stamp; check the time column.")
        log.warnings = (list(layout.notes) + (clock.warnings() if clock is not None else []) + order.warnings()
                        + [w for role, *_ in factors
                           for w in _missing_warnings(role, empty[role], hits[role], infinite[role])])
        log.history = [_history(reader, version, kept, row, layout, policy, offset or 0.0)
                       + f", in pieces of about {rows} rows"]

    return ChunkedLog(channels, pieces, source=str(path), reader=reader,
                      start_time=None if plan is None else _utc(first),
                      metadata=layout.metadata())
