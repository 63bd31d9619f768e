"""Reading and writing LAS (Log ASCII Standard) files through lasio.

Reading: the first curve is the index. It is a time index when its values are date-time
text (ISO 8601, or a clock time with a ``DATE`` curve beside it), or when its mnemonic is a
time name (``TIME``, ``ETIM`` ...) or its unit a time unit; else it is a depth index (unit
m or ft). lasio reads the file with its null policy off, so the ``~Well`` ``NULL`` value is
set missing here and counted. LAS 2.0 is read fully; LAS 3.0 as far as lasio reads it (its
first data section, ``~Log_Data``).

Reading in pieces (:func:`las_chunks`): a time-indexed LAS 1.2 or 2.0 file, unwrapped and
space-delimited, is read a block of rows at a time (``drillscope_las.blocks``: lasio reads
the header alone, the ``~ASCII`` rows are parsed as lasio parses them), and every block goes
through the conversion the whole-file reader applies once to all rows (:func:`_convert`):
the same samples, warnings and counts. What the first rows decide (the index's kind, a
``DATE`` curve beside a clock time, the text columns) is read from the first 64 rows by both
readers, and a date-time index counts from its first usable stamp (the first kept row).
Depth-indexed, wrapped and LAS 3.0 files, and other delimiters, are read whole. Both readers
refuse rows with more than :data:`MAX_EXTRA_COLUMNS` columns beyond the ``~Curve`` curves
before lasio sees them (it makes a curve of each, in time growing with the cube of their number).

Writing: LAS 2.0, the index ``TIME`` [s] (``DEPT`` [m] for a depth log), one curve per
channel named by its role, numbers with 17 significant digits (a round trip returns the
same float64), NaN written as the ``NULL`` value -999.25, the absolute start time (when
known) in the ``~Well`` item ``DATE`` as ISO 8601. The estimates table
(:class:`LasTableWriter`) is written as its pieces come, its rows into a temporary file
beside the target, and the header (whose ``STRT``, ``STOP`` and ``STEP`` only the last row
settles) put before them on ``close``: the bytes lasio writes for the whole table.
"""

from __future__ import annotations

import io
import logging
import os
import re
import shutil
import tempfile
import unicodedata
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

from drillscope.io import (
    CHUNK_ROWS,
    ROLES,
    Channel,
    ChannelMap,
    Chunk,
    ChunkedLog,
    FormatError,
    Log,
    atomic_write_bytes,
    build_log,
    match_role,
    qc,
    resolve_channels,
    role_unit,
    shared_mode,
    si_factor,
    vendor_unit,
)

from .blocks import AsciiData, column_count, data_start, is_number, section_after, short_rows

__all__ = ["read_las", "las_chunks", "write_las", "is_las", "LasTableWriter", "REQUIRED", "NULL"]

#: Roles a time log must have (as the CSV reader requires them).
REQUIRED = ("surface_speed", "surface_torque")
#: The null value drillscope writes.
NULL = -999.25
#: Rows of the file's start that decide how every row is read (at least the 50 a text index is judged by).
HEAD_ROWS = 64
#: Data columns beyond the ~Curve section's curves that a reader still reads by position (policy lenient).
MAX_EXTRA_COLUMNS = 100
#: Bytes of data text parsed at a time, at most (the text columns of a block are Python strings meanwhile).
PARSE_BYTES = 8 << 20
_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?(Z|[+-]\d{2}:?\d{2})$")
_ASCII_UNITS = {"N·m": "N.m", "m³/s": "m3/s"}
_NAT = np.iinfo(np.int64).min
# lasio logs its repairs; the reader reports its own, and library code prints nothing
logging.getLogger("lasio").addHandler(logging.NullHandler())


def is_las(path: Path) -> bool:
    """True for text whose first section (after comment lines) is ``~V`` (version)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(4096)
    except OSError:
        return False
    for line in head.decode("latin-1").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            return line.upper().startswith("~V")
    return False


class _Notes(logging.Handler):
    """lasio's log records during one read (its notes of curves without data)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if len(self.messages) < 1000:
            self.messages.append(record.getMessage())


def _defined_curves(path: Path) -> int:
    """The curves the ``~Curve`` section defines (its item lines), 0 where there is none
    (LAS 3.0 names its sections otherwise)."""
    count, inside = 0, False
    with open(path, encoding="latin-1") as handle:
        for line in handle:
            text = line.strip()
            if text.startswith("~"):
                if inside or text[1:2].upper() == "A":
                    break
                inside = text[1:2].upper() == "C"
            elif inside and text and not text.startswith("#"):
                count += 1
    return count


def _column_notes(path: Path, found: int, defined: int, missing: list[str], policy: str) -> list[str]:
    """Refuse (strict) a file whose data rows have more or fewer columns (``found`` curves in
    all) than its ``~Curve`` section defines curves, or (lenient) read it by position, the
    mismatch counted and named; the caller drops the curves past ``defined``."""
    extra = found - defined if defined else 0
    if extra <= 0 and not missing:
        return []
    if extra > 0:
        what = f"the ~ASCII rows have {found} columns for the {defined} curves of ~Curve"
        repair = f"the last {qc.counted(extra, 'column')} (not defined) ignored"
    else:
        what = (f"the ~ASCII rows have {defined - len(missing)} columns for the {defined} curves of ~Curve (no data "
                f"for {', '.join(missing[:5])})")
        repair = f"{qc.counted(len(missing), 'curve')} without a column left missing"
    if policy == "strict":
        raise FormatError(f"{path}: {what}; fix the ~Curve section (one line per data column), or read with policy "
                          "lenient to read the columns by position.")
    return [f"{what}: read by position, {repair}"]


def _lasio_error(path: Path, exc: Exception) -> FormatError:
    """One sentence for an exception of lasio's (it raises many types for a broken file)."""
    text = str(exc)
    cut = re.search(r"Cannot reshape ~A data size \((\d+),?\) into (\d+) columns", text)
    if cut:
        return short_rows(path, int(cut.group(1)), int(cut.group(2)))
    detail = (text.strip().splitlines() or [type(exc).__name__])[0].rstrip(".")
    return FormatError(f"{path}: lasio cannot read it ({detail}); check the ~Curve and ~ASCII sections.")


def _check_file(path: Path) -> None:
    if not path.is_file():
        raise FormatError(f"{path}: no such file; check the path.")
    if not is_las(path):
        raise FormatError(f"{path}: does not start with a ~Version section; give a LAS 2.0 or 3.0 file.")


def _check_width(path: Path, found: tuple[str, int] | None) -> tuple[int, float] | None:
    """The data's column count and line length (``drillscope_las.blocks.column_count``),
    refused when the rows hold more than :data:`MAX_EXTRA_COLUMNS` columns beyond the
    ``~Curve`` section's curves (before lasio makes a curve of each, in time that grows with
    the cube of their number)."""
    counted = column_count(path, found[1]) if found is not None else None
    defined = _defined_curves(path) if counted is not None else 0
    if counted is not None and defined and counted[0] > defined + MAX_EXTRA_COLUMNS:
        raise FormatError(f"{path}: the ~ASCII rows have {counted[0]} columns for the {defined} curves of ~Curve, "
                          f"more than {MAX_EXTRA_COLUMNS} too many to read by position; fix the ~Curve section (one "
                          "line per data column).")
    return counted


def _load(path: Path) -> tuple[Any, list[str]]:
    """The file read by lasio, and the curves lasio found no data column for."""
    import lasio

    _check_file(path)
    try:
        # no null policy (the reader counts the nulls) and no regular-expression repairs of
        # the data (they split ISO dates at their hyphens): every cell is judged here
        notes = _Notes()
        logger = logging.getLogger("lasio")
        logger.addHandler(notes)
        try:
            las = lasio.read(str(path), null_policy="none", read_policy=(), mnemonic_case="preserve",
                             autodetect_encoding=False, encoding="latin-1")
        finally:
            logger.removeHandler(notes)
        missing = [m.group(1) for m in (re.search(r"Curve #\d+ '(.*)' is defined in the ~C section but there is no "
                                                  r"data", text) for text in notes.messages) if m]
        return las, missing
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc}); check the path and permissions.") from None
    except Exception as exc:  # lasio raises many types for a broken file
        raise _lasio_error(path, exc) from None


def _load_header(path: Path, header: str) -> Any:
    """The header text (up to the ``~A`` line) read by lasio as :func:`_load` reads the file."""
    import lasio

    text = header.replace("\r\n", "\n").replace("\r", "\n")  # the lines lasio reads from the file
    try:
        return lasio.read(text, ignore_data=True, null_policy="none", read_policy=(), mnemonic_case="preserve")
    except Exception as exc:  # lasio raises many types for a broken file
        raise _lasio_error(path, exc) from None


def _numbers(values: np.ndarray, name: str, where: str, policy: str, row0: int = 0) -> tuple[np.ndarray, int, int]:
    """A curve as float64: text cells that are not numbers are an error (strict) or
    missing (lenient), with their count and the first one's data row (``row0`` the rows
    before ``values``)."""
    if values.dtype.kind in "fiu":
        return values.astype(np.float64), 0, 0
    import pandas as pd

    cells = pd.Series(values, dtype="string").str.strip()
    out, bad = qc.number_cells(cells, null_words=("nan", "null"))
    if not bad.any():
        return out, 0, 0
    k = int(np.argmax(bad))
    if policy == "strict":
        raise FormatError(f"{where}: data row {row0 + k + 1}, {name}: {cells.iloc[k]!r} is not a number; fix the "
                          "cell, or read with policy lenient to set such cells missing.")
    return out, int(bad.sum()), row0 + k + 1


def _has_text(values: np.ndarray) -> bool:
    """Whether a cell of ``values`` is text that is not a number."""
    return values.dtype.kind not in "fiu" and not all(is_number(v) for v in values)


def _mostly_numbers(values: np.ndarray) -> bool:
    import pandas as pd

    head = pd.Series(values[:50], dtype="string").str.strip().dropna()
    return bool(head.size) and pd.to_numeric(head, errors="coerce").notna().mean() > 0.5


@dataclass
class _Plan:
    """How every row of a file is read, from its header and its first rows (:func:`_plan`).

    Attributes
    ----------
    where, policy : str
        The file, and the policy.
    names, units : list
        The curves' mnemonics and units.
    kind : str
        ``time`` or ``depth``.
    stamps : bool
        The index is date-time text.
    factor : float
        The numeric index's factor to s (or m).
    null : float or None
        The ``~Well`` ``NULL`` value.
    date : int or None
        The ``DATE`` curve whose dates go before the index's clock times.
    specs : dict
        Each role's curve (:func:`drillscope.io.resolve_channels`).
    table : str or None
        The mnemonic table that named them.
    base : int or None
        The first readable time stamp [ns since 1970] (``stamps``), once known.
    labels : list of str
        The curves read as numbers, in the order of their warnings (the index, then each
        role's curve).
    """

    where: str
    policy: str
    names: list[str]
    units: list[str | None]
    kind: str
    stamps: bool
    factor: float
    null: float | None
    date: int | None
    specs: dict[str, tuple[int, str, float]]
    table: str | None
    base: int | None = None
    labels: list[str] = field(default_factory=list)


def _plan(las: Any, where: str, policy: str, channel_map: ChannelMap | None, required: Sequence[str],
          head: Callable[[int], np.ndarray]) -> _Plan:
    """The :class:`_Plan` of a file read by lasio (its header at least), ``head(j)`` the
    first :data:`HEAD_ROWS` values of curve ``j``."""
    names = [c.mnemonic for c in las.curves]
    units = [(c.unit or "").strip() or None for c in las.curves]
    first = head(0)
    stamps = _has_text(first) and not _mostly_numbers(first)
    date = None
    if stamps:
        import pandas as pd

        kind, factor = "time", 1.0
        dates = [j for j in range(1, len(names)) if names[j].upper() == "DATE" and _has_text(head(j))]
        text = pd.Series(first, dtype="string").str.strip()
        if dates and not text.dropna().head(5).str.contains(r"\d{4}-\d{2}-\d{2}").any():
            date = dates[0]
    else:
        kind, factor = _index_kind(las, where)
    skip = [0] + [j for j in range(1, len(names)) if names[j].upper() == "DATE"]
    specs, table = resolve_channels(where, names, units, channel_map, required if kind == "time" else (), exclude=skip)
    return _Plan(where, policy, names, units, kind, stamps, factor, _header_float(las, "NULL"), date, specs, table,
                 labels=[names[0]] + [names[j] for j, _, _ in specs.values()])


class _Tally:
    """Non-numeric cells over the row blocks, per curve read (the index, then each role's
    curve: the order of the whole-file reader's warnings)."""

    def __init__(self, labels: list[str]) -> None:
        self.labels = labels
        self.counts = [0] * len(labels)
        self.first = [0] * len(labels)

    def add(self, k: int, count: int, first: int) -> None:
        if count:
            if not self.counts[k]:
                self.first[k] = first
            self.counts[k] += count

    def warnings(self) -> list[str]:
        return [qc.non_numeric_warning(label, np.array([n]), f"data row {row}")
                for label, n, row in zip(self.labels, self.counts, self.first) if n]


def _stamp_ns(plan: _Plan, index: np.ndarray, dates: np.ndarray | None,
              row0: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
    """The time stamps of ``index`` (after the dates of ``dates``, when given) as int64
    nanoseconds, which are unusable, which of those are not date-times at all, and the
    stamps as text; an unreadable stamp is an error under policy strict."""
    import pandas as pd

    stamps = pd.Series(index, dtype="string").str.strip()
    if dates is not None:
        stamps = pd.Series(dates, dtype="string").str.strip() + "T" + stamps
    parsed = pd.to_datetime(stamps, utc=True, errors="coerce", format="ISO8601")
    unparsed = parsed.isna().to_numpy() & stamps.notna().to_numpy()
    name = plan.names[0]
    if unparsed.any() and plan.policy == "strict":
        k = int(np.argmax(unparsed))
        raise FormatError(f"{plan.where}: data row {row0 + k + 1}, {name}: {stamps.iloc[k]!r} is not a time stamp; "
                          "use ISO 8601 (2024-05-01T12:00:00Z) or elapsed seconds.")
    ns, _ = qc.stamps_ns(parsed, plan.where, plan.policy, lambda k: f"data row {row0 + k + 1}, {name}")
    return ns, unparsed | (ns == _NAT), unparsed, stamps


def _no_stamp(plan: _Plan, first: Any, unparsed: bool) -> FormatError:
    """The error for an index without one usable time stamp (``unparsed``: none is a date-time)."""
    name = plan.names[0]
    if unparsed:
        return FormatError(f"{plan.where}: data row 1, {name}: {first!r} is not a time stamp; use ISO 8601 "
                           "(2024-05-01T12:00:00Z) or elapsed seconds.")
    return FormatError(f"{plan.where}: no row of {name} holds a time stamp drillscope can read; use ISO 8601 "
                       "(2024-05-01T12:00:00Z) or elapsed seconds.")


def _convert(plan: _Plan, column: Callable[[int], np.ndarray], row0: int,
             tally: _Tally) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """The rows ``column`` gives (``column(j)``: curve ``j`` as lasio reads it), ``row0``
    rows after the first, as the index [s, or m] (NaN where unusable) and the raw values of
    every role's curve, non-numeric cells counted in ``tally``: what both readers do to
    every row. A date-time index is counted in seconds from :attr:`_Plan.base` (set here,
    from these rows, when not known yet).

    Raises
    ------
    FormatError
        A bad cell or time stamp under policy strict; no usable time stamp at all.
    """
    if plan.stamps:
        ns, bad, unparsed, stamps = _stamp_ns(plan, column(0), None if plan.date is None else column(plan.date), row0)
        if plan.base is None:
            usable = np.flatnonzero(~bad)
            if not usable.size:
                raise _no_stamp(plan, stamps.iloc[0], bool(unparsed.all()))
            plan.base = int(ns[usable[0]])
        index = np.where(bad, np.nan, (ns - plan.base) / 1e9)
    else:
        raw, count, first = _numbers(column(0), plan.names[0], plan.where, plan.policy, row0)
        tally.add(0, count, first)
        index = raw * plan.factor
        if plan.null is not None:
            index[index == plan.null * plan.factor] = np.nan
    values: dict[int, np.ndarray] = {}
    for k, (j, _, _) in enumerate(plan.specs.values(), 1):
        values[j], count, first = _numbers(column(j), plan.names[j], plan.where, plan.policy, row0)
        tally.add(k, count, first)
    return index, values


def _time_stamps_start(plan: _Plan) -> datetime:
    """The absolute time of a date-time index's first usable stamp (:attr:`_Plan.base`)."""
    import pandas as pd

    return pd.Timestamp(plan.base, tz="UTC").to_pydatetime()


def _described(las: Any, plan: _Plan) -> tuple[dict[str, str], str]:
    """The log's metadata and its line of history."""
    meta = {key: str(value) for key, value in (
        ("well", _header(las, "WELL")), ("company", _header(las, "COMP")), ("service_company", _header(las, "SRVC")),
        ("field", _header(las, "FLD")), ("uwi", _header(las, "UWI")), ("las_version", _header(las, "VERS", "version")),
        ("mnemonic_table", plan.table)) if value not in (None, "")}
    history = (f"LAS {meta.get('las_version', '?')} indexed by {plan.kind} ({plan.names[0]})"
               + (f", well {meta['well']!r}" if "well" in meta else "")
               + (f", channels named by the {plan.table} table" if plan.table else ""))
    return meta, history


def _date_item(las: Any, plan: _Plan) -> datetime | None:
    """The ``~Well`` ``DATE`` of an elapsed-time log, when it is an ISO 8601 date-time."""
    date = str(_header(las, "DATE") or "")
    if plan.kind == "time" and not plan.stamps and _ISO.match(date):
        import pandas as pd

        return pd.Timestamp(date).tz_convert("UTC").to_pydatetime()
    return None


def _index_kind(las: Any, where: str) -> tuple[str, float]:
    """``time`` or ``depth`` for a numeric first curve, and its factor to s or m."""
    curve = las.curves[0]
    unit = (curve.unit or "").strip()
    named_time = match_role(curve.mnemonic) == "time"
    for kind, si in (("time", "s"), ("depth", "m")):
        if kind == "time" and not (named_time or unit):
            continue
        try:
            return kind, si_factor(unit or "s", si, where)
        except FormatError:
            continue
    raise FormatError(f"{where}: the index curve {curve.mnemonic!r} in {unit or 'no unit'!r} is neither a time nor a "
                      "depth; give it a unit such as s or m in the ~Curve section.")


def read_las(path: str | Path, channel_map: ChannelMap | None = None, policy: str = "strict",
             required: Sequence[str] = REQUIRED, reader: str = "las", version: str = "") -> Log:
    """Read a LAS file into a :class:`~drillscope.io.log.Log` (time- or depth-indexed).

    Parameters
    ----------
    path : path-like
        The file.
    channel_map : dict of role to ColumnSpec, optional
        Explicit curves (mnemonic or 1-based curve number) and units.
    policy : str
        ``strict`` (default) or ``lenient``.
    required : sequence of str
        Roles a time log must have.

    Raises
    ------
    FormatError
        One sentence naming the file, the place and the fix.
    """
    path = Path(path)
    where = str(path)
    qc.check_policy(policy, where)
    _check_file(path)
    _check_width(path, data_start(path))
    las, missing = _load(path)
    if not las.curves or las.curves[0].data.size == 0:
        raise FormatError(f"{path}: the file has no data rows; export it again with its ~ASCII section.")
    defined = _defined_curves(path)
    warnings = _column_notes(path, len(las.curves), defined, missing, policy)
    if defined and len(las.curves) > defined:
        list.__delitem__(las.curves, slice(defined, None))  # lasio's SectionItems deletes by name only
    plan = _plan(las, where, policy, channel_map, required, lambda j: las.curves[j].data[:HEAD_ROWS])
    tally = _Tally(plan.labels)
    index, columns = _convert(plan, lambda j: las.curves[j].data, 0, tally)
    warnings += tally.warnings()
    start_time = _time_stamps_start(plan) if plan.stamps else _date_item(las, plan)
    meta, history = _described(las, plan)
    return build_log(where, index, plan.specs, plan.names, columns.__getitem__, policy, depth=plan.kind == "depth",
                     null=plan.null, start_time=start_time, reader=reader, version=version, metadata=meta,
                     history=history, warnings=warnings)


def _streamable(las: Any) -> bool:
    """A LAS 1.2 or 2.0 header of an unwrapped, space-delimited file."""
    try:
        vers = float(_header(las, "VERS", "version"))
    except (TypeError, ValueError):
        return False
    wrap = str(_header(las, "WRAP", "version") or "").strip().upper()
    dlm = str(_header(las, "DLM", "version") or "SPACE").strip().upper()
    return vers < 3 and wrap == "NO" and dlm == "SPACE" and len(las.curves) > 0


def las_chunks(path: str | Path, channel_map: ChannelMap | None = None, policy: str = "strict",
               rows: int = CHUNK_ROWS, required: Sequence[str] = REQUIRED, reader: str = "las",
               version: str = "") -> ChunkedLog | None:
    """:func:`read_las` in pieces of about ``rows`` rows (drillscope.io.chunks), or ``None``
    for a file only the whole-file reader reads: depth-indexed, wrapped, LAS 3.0, a
    delimiter other than spaces, a header past ``drillscope_las.blocks.MAX_HEADER``.

    The header is read alone, the ``~ASCII`` rows a block at a time; a full pass gives the
    samples, warnings and counts of :func:`read_las` (module notes).

    Parameters
    ----------
    path : path-like
        The file.
    channel_map : dict of role to ColumnSpec, optional
        Explicit curves (mnemonic or 1-based curve number) and units.
    policy : str
        ``strict`` (default) or ``lenient``.
    rows : int
        Rows per piece, about.
    required : sequence of str
        Roles the log must have.

    Raises
    ------
    FormatError
        One sentence naming the file, the place and the fix: here for what the header and
        the first rows show, during a pass for the rest.
    """
    path = Path(path)
    where = str(path)
    qc.check_policy(policy, where)
    _check_file(path)
    found = data_start(path)
    if found is None or section_after(path, found[1]):  # a section after the data: lasio's whole read
        return None
    header, start = found
    inspected = _check_width(path, found)
    las = _load_header(path, header)
    if not _streamable(las):
        return None
    if inspected is None:
        return None
    width, line_bytes = inspected
    ncurves = len(las.curves)
    width = ncurves if width == -1 else width
    if width <= 0:
        return None
    data = AsciiData(path, start, width)
    head = data.head(HEAD_ROWS)
    if head.rows == 0:
        raise FormatError(f"{path}: the file has no data rows; export it again with its ~ASCII section.")
    notes = _column_notes(path, max(width, ncurves), _defined_curves(path), [c.mnemonic for c in las.curves[width:]],
                          policy)
    plan = _plan(las, where, policy, channel_map, required, lambda j: head.column(j)[:HEAD_ROWS])
    if plan.kind == "depth":
        return None
    start_time = _first_time(plan, data, las)
    meta, history = _described(las, plan)
    sentinels = qc.null_sentinels(plan.null)
    roles: list[tuple[str, int, float]] = []
    channels: dict[str, Channel] = {}
    for role, (j, unit, scale) in plan.specs.items():
        ordinary = vendor_unit(unit) or unit  # as build_log converts
        si = role_unit(role, ordinary)
        factor = si_factor(ordinary, si, f"{where}: channel {plan.names[j]!r}") * scale
        roles.append((role, j, factor))
        channels[role] = Channel(np.empty(0), si, plan.names[j], unit, "none" if factor == 1.0 else f"× {factor:.10g}")
    rows = max(1, int(rows))
    size = int(np.clip(rows * line_bytes, 1 << 12, PARSE_BYTES))

    def pieces(log: ChunkedLog) -> Iterator[Chunk]:
        order = qc.TimeOrder("lenient", where)
        tally = _Tally(plan.labels)
        empty = dict.fromkeys(channels, 0)
        infinite = dict.fromkeys(channels, 0)
        hits = {role: np.zeros(sentinels.size, np.int64) for role in channels}
        total = kept = 0
        offset: float | None = None
        waiting: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []  # converted blocks not yielded yet
        buffered = 0
        for row0, block in data.blocks(size):
            index, columns = _convert(plan, block.column, row0, tally)
            keep = order.add(index, range(row0 + 1, row0 + 1 + index.size))
            order.refuse_backward(policy)
            total += index.size
            t = index[keep]
            if not t.size:
                continue
            if offset is None:
                offset = float(t[0])
            values = {}
            for role, j, factor in roles:
                values[role], n_empty, found_nulls, _, n_inf = qc.convert_channel([columns[j]], sentinels, keep,
                                                                                  factor)
                empty[role] += n_empty
                hits[role] += found_nulls
                infinite[role] += n_inf
            waiting.append((t - offset, values))
            kept += t.size
            buffered += t.size
            if buffered >= rows:
                yield _joined(waiting)
                waiting, buffered = [], 0
        if waiting:
            yield _joined(waiting)
        if not kept:
            raise FormatError(f"{where}: no row has a usable time index; check the index channel.")
        log.warnings = (notes + tally.warnings() + [w.replace(" at line ", " at data row ") for w in order.warnings()]
                        + [w for role in channels for w in _missing(role, empty[role], sentinels, hits[role],
                                                                    infinite[role])])
        log.history = [f"read by {reader} {version}: {kept} of {total} rows, policy {policy}"
                       + (f", time offset {offset:g} s removed" if offset else "") + f"; {history}"
                       + f", in pieces of about {rows} rows"]

    return ChunkedLog(channels, pieces, source=where, reader=reader, start_time=start_time, metadata=meta)


def _joined(waiting: list[tuple[np.ndarray, dict[str, np.ndarray]]]) -> Chunk:
    if len(waiting) == 1:
        return Chunk(*waiting[0])
    return Chunk(np.concatenate([t for t, _ in waiting]),
                 {role: np.concatenate([v[role] for _, v in waiting]) for role in waiting[0][1]})


def _missing(role: str, empty: int, sentinels: np.ndarray, hits: np.ndarray, infinite: int) -> list[str]:
    """A role's warnings for its empty, null and non-finite cells, as build_log words them."""
    out = [f"{role}: {qc.counted(empty, 'empty cell')} left missing"] if empty else []
    if hits.sum():
        found = ", ".join(f"{v:g}" for v, n in sorted(zip(sentinels, hits)) if n)
        out.append(f"{role}: {qc.counted(int(hits.sum()), 'null value')} ({found}) set missing")
    return out + qc.non_finite_warning(role, infinite)


def _first_time(plan: _Plan, data: AsciiData, las: Any) -> datetime | None:
    """The log's start time, from the first usable row: for a date-time index its stamp
    (:attr:`_Plan.base` set), for elapsed seconds the ``~Well`` ``DATE`` plus that row's
    time. Reads small blocks until that row.

    Raises
    ------
    FormatError
        A date-time index without one usable stamp (as :func:`read_las` refuses it).
    """
    date = _date_item(las, plan)
    if not plan.stamps and date is None:
        return None
    first: Any = None
    unparsed = True
    for row0, block in data.blocks(1 << 16):
        if plan.stamps:
            ns, bad, not_stamps, stamps = _stamp_ns(plan, block.column(0),
                                                    None if plan.date is None else block.column(plan.date), row0)
            first = stamps.iloc[0] if row0 == 0 else first
            unparsed = unparsed and bool(not_stamps.all())
            usable = np.flatnonzero(~bad)
            if usable.size:
                plan.base = int(ns[usable[0]])
                return _time_stamps_start(plan)
        else:
            raw, _, _ = _numbers(block.column(0), plan.names[0], plan.where, plan.policy, row0)
            index = raw * plan.factor
            if plan.null is not None:
                index[index == plan.null * plan.factor] = np.nan
            finite = np.flatnonzero(np.isfinite(index))
            if finite.size and date is not None:
                return date + timedelta(microseconds=round(float(index[finite[0]]) * 1e6))
    if plan.stamps:
        raise _no_stamp(plan, first, unparsed)
    return None


def _header(las: Any, key: str, section: str = "well") -> Any:
    items = getattr(las, section)
    return items[key].value if key in items else None


def _header_float(las: Any, key: str) -> float | None:
    try:
        return float(_header(las, key))
    except (TypeError, ValueError):
        return None


def _ascii(text: str) -> str:
    return unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")


def _las_bytes(curves: Iterable[tuple[str, np.ndarray, str, str]], well: dict[str, str]) -> bytes:
    """A LAS 2.0 file of ``curves`` (mnemonic, values, unit, description), the first the
    index, with the ``~Well`` items ``well``."""
    import lasio

    las = lasio.LASFile()
    for key, value in well.items():
        if key in las.well:
            las.well[key].value = value
        else:
            las.well.append(lasio.HeaderItem(key, value=value))
    las.well["NULL"].value = NULL
    for mnemonic, values, unit, descr in curves:
        las.append_curve(mnemonic, np.asarray(values, np.float64), unit=_ASCII_UNITS.get(unit, _ascii(unit)),
                         descr=_ascii(descr))
    buffer = io.StringIO()
    las.write(buffer, version=2.0, fmt="%.17g")
    return buffer.getvalue().encode("ascii")


def write_las(log: Log, path: str | Path) -> None:
    """Write ``log`` as LAS 2.0, atomically (module notes)."""
    depth = log.metadata.get("index") == "depth"
    index = ("DEPT", log.time, "m", "depth") if depth else ("TIME", log.time, "s", "seconds from the log start")
    well = {"WELL": log.metadata.get("well", ""), "SRVC": log.metadata.get("service_company", "")}
    if log.start_time is not None and not depth:
        well["DATE"] = log.start_time.isoformat().replace("+00:00", "Z")
    curves = [index] + [(role, ch.values, ch.unit, ROLES.get(role, ("", role))[1]) for role, ch in log.channels.items()]
    atomic_write_bytes(Path(path), _las_bytes(curves, well))


def _data_lines(columns: list[np.ndarray]) -> bytes:
    """Rows of a LAS 2.0 ``~ASCII`` section as lasio writes them with ``fmt="%.17g"``: each
    value right-aligned in 19 characters after one space (lasio's width for that format),
    NaN as the ``NULL`` value; 256 rows to a format call."""
    cells = np.column_stack(columns)
    cells[np.isnan(cells)] = NULL
    width = cells.shape[1]
    line = " %19.17g" * width + "\n"
    flat = cells.ravel().tolist()
    step = 256 * width
    whole = len(flat) - len(flat) % step
    parts = [(line * 256) % tuple(flat[i:i + step]) for i in range(0, whole, step)]
    if whole < len(flat):
        parts.append((line * ((len(flat) - whole) // width)) % tuple(flat[whole:]))
    return "".join(parts).encode("ascii")


class LasTableWriter:
    """The estimates table as LAS 2.0 (``time_s`` the index), given in pieces
    (``write_table``, then ``close``, as pyarrow's writers).

    A LAS header states the index range before the data, so the rows go to disk as they
    come, into a nameless temporary file in the target's folder (gone when closed, or when
    the process dies), and :meth:`close` writes the header and then those rows to a
    temporary file beside the target that replaces it: memory holds one piece, and the
    bytes are those lasio writes for the whole table.

    Parameters
    ----------
    path : path-like
        The file to write.
    schema : pyarrow.Schema
        The table's columns; its ``units`` metadata (JSON, column -> unit) gives the units.
    """

    def __init__(self, path: str | Path, schema: Any) -> None:
        import json

        self.path, self.schema = Path(path), schema
        meta = schema.metadata or {}
        self.units: dict[str, str] = json.loads(meta.get(b"units", b"{}"))
        #: Rows written so far.
        self.rows = 0
        self._data: Any = None  # the rows' temporary file
        self._first: list[float] = []  # the index's first two values, and its last: all the header needs
        self._last = np.nan
        self._closed = False

    def write_table(self, table: Any) -> None:
        """Write the next rows (to the temporary file)."""
        if self._closed:
            raise ValueError(f"{self.path}: the LAS table writer is closed")
        columns = [np.asarray(table.column(name).to_numpy(zero_copy_only=False), np.float64)
                   for name in self.schema.names]
        n = len(columns[0]) if columns else 0
        if not n:
            return
        if self._data is None:
            self._data = tempfile.TemporaryFile(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".rows")
        self._data.write(_data_lines(columns))
        index = columns[0]
        if len(self._first) < 2:
            self._first += index[: 2 - len(self._first)].tolist()
        self._last = float(index[-1])
        self.rows += n

    def _header(self) -> bytes:
        """The header lasio writes for the table: its ``~Well`` ``STRT``, ``STOP`` and
        ``STEP`` read from the index's first, second and last values only."""
        index = np.asarray(self._first + [self._last] if self.rows > 2 else self._first, np.float64)
        curves = [(name, index, self.units.get(name, ""), "drillscope estimate") for name in self.schema.names]
        text = _las_bytes(curves, {})
        lines = text.split(b"\n")  # ends with "\n": the last item is empty
        return b"\n".join(lines[: len(lines) - 1 - index.size]) + b"\n"

    def close(self) -> None:
        """Write the file: the header, then the rows (atomically; nothing temporary is left)."""
        if self._closed:
            return
        self._closed = True
        data, self._data = self._data, None
        try:
            header = self._header()
            fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
            try:
                os.fchmod(fd, shared_mode())
                with os.fdopen(fd, "wb") as out:
                    out.write(header)
                    if data is not None:
                        data.seek(0)
                        shutil.copyfileobj(data, out, 1 << 20)
                    out.flush()
                    os.fsync(out.fileno())
                os.replace(tmp, self.path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        finally:
            if data is not None:
                data.close()
