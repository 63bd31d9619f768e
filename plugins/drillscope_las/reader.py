"""Reading and writing LAS (Log ASCII Standard) files through lasio.

Reading: the first curve is the index. It is a time index when its values are date-time
text (ISO 8601, or a clock time with a ``DATE`` curve beside it), or when its mnemonic is a
time name (``TIME``, ``ETIM`` ...) or its unit a time unit; else it is a depth index (unit
m or ft). lasio reads the file with its null policy off, so the ``~Well`` ``NULL`` value is
set missing here and counted. LAS 2.0 is read fully; LAS 3.0 as far as lasio reads it (its
first data section, ``~Log_Data``).

Writing: LAS 2.0, the index ``TIME`` [s] (``DEPT`` [m] for a depth log), one curve per
channel named by its role, numbers with 17 significant digits (a round trip returns the
same float64), NaN written as the ``NULL`` value -999.25, the absolute start time (when
known) in the ``~Well`` item ``DATE`` as ISO 8601.
"""

from __future__ import annotations

import io
import logging
import re
import unicodedata
from datetime import datetime
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from drillscope.io import (
    ROLES,
    ChannelMap,
    FormatError,
    Log,
    atomic_write_bytes,
    build_log,
    match_role,
    qc,
    resolve_channels,
    si_factor,
)

__all__ = ["read_las", "write_las", "is_las", "LasTableWriter", "REQUIRED", "NULL"]

#: Roles a time log must have (as the CSV reader requires them).
REQUIRED = ("surface_speed", "surface_torque")
#: The null value drillscope writes.
NULL = -999.25
_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?(Z|[+-]\d{2}:?\d{2})$")
_ASCII_UNITS = {"N·m": "N.m", "m³/s": "m3/s"}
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


def _check_columns(las: Any, path: Path, defined: int, missing: list[str], policy: str, warnings: list[str]) -> None:
    """Refuse (strict) a file whose data rows have more or fewer columns than its ``~Curve``
    section defines curves, or (lenient) read it by position, the mismatch counted and named."""
    extra = len(las.curves) - defined if defined else 0
    if extra <= 0 and not missing:
        return
    if extra > 0:
        what = f"the ~ASCII rows have {len(las.curves)} columns for the {defined} curves of ~Curve"
        repair = f"the last {qc.counted(extra, 'column')} (not defined) ignored"
    else:
        what = (f"the ~ASCII rows have {defined - len(missing)} columns for the {defined} curves of ~Curve (no data "
                f"for {', '.join(missing[:5])})")
        repair = f"{qc.counted(len(missing), 'curve')} without a column left missing"
    if policy == "strict":
        raise FormatError(f"{path}: {what}; fix the ~Curve section (one line per data column), or read with policy "
                          "lenient to read the columns by position.")
    warnings.append(f"{what}: read by position, {repair}")
    if extra > 0:
        list.__delitem__(las.curves, slice(defined, None))  # lasio's SectionItems deletes by name only


def _load(path: Path) -> tuple[Any, list[str]]:
    """The file read by lasio, and the curves lasio found no data column for."""
    import lasio

    if not path.is_file():
        raise FormatError(f"{path}: no such file; check the path.")
    if not is_las(path):
        raise FormatError(f"{path}: does not start with a ~Version section; give a LAS 2.0 or 3.0 file.")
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
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0].rstrip(".")
        raise FormatError(f"{path}: lasio cannot read it ({detail}); check the ~Curve and ~ASCII sections.") from None


def _numbers(values: np.ndarray, name: str, where: str, policy: str, warnings: list[str]) -> np.ndarray:
    """A curve as float64: text cells that are not numbers are an error (strict) or
    missing (lenient, counted)."""
    if values.dtype.kind in "fiu":
        return values.astype(np.float64)
    import pandas as pd

    cells = pd.Series(values, dtype="string").str.strip()
    out, bad = qc.number_cells(cells, null_words=("nan", "null"))
    if bad.any():
        k = int(np.argmax(bad))
        if policy == "strict":
            raise FormatError(f"{where}: data row {k + 1}, {name}: {cells.iloc[k]!r} is not a number; fix the cell, "
                              "or read with policy lenient to set such cells missing.")
        warnings.append(qc.non_numeric_warning(name, bad, f"data row {k + 1}"))
    return out


def _time_stamps(las: Any, where: str, policy: str) -> tuple[np.ndarray, datetime]:
    """A date-time index (with a ``DATE`` curve when the index is a clock time) as seconds
    after its first stamp, and that stamp; unreadable stamps NaN (dropped and counted by
    :func:`drillscope.io.mnemonics.build_log`) under policy lenient."""
    import pandas as pd

    stamps = pd.Series(las.curves[0].data, dtype="string").str.strip()
    dates = [c for c in las.curves[1:] if c.mnemonic.upper() == "DATE" and c.data.dtype.kind not in "fiu"]
    if dates and not stamps.dropna().head(5).str.contains(r"\d{4}-\d{2}-\d{2}").any():
        stamps = pd.Series(dates[0].data, dtype="string").str.strip() + "T" + stamps
    parsed = pd.to_datetime(stamps, utc=True, errors="coerce", format="ISO8601")
    bad = parsed.isna().to_numpy() & stamps.notna().to_numpy()
    if bad.any() and (policy == "strict" or bad.all()):
        k = int(np.argmax(bad))
        raise FormatError(f"{where}: data row {k + 1}, {las.curves[0].mnemonic}: {stamps.iloc[k]!r} is not a time "
                          "stamp; use ISO 8601 (2024-05-01T12:00:00Z) or elapsed seconds.")
    ns, outside = qc.stamps_ns(parsed, where, policy, lambda k: f"data row {k + 1}, {las.curves[0].mnemonic}")
    bad = bad | (ns == np.iinfo(np.int64).min)
    if bad.all():
        raise FormatError(f"{where}: no row of {las.curves[0].mnemonic} holds a time stamp drillscope can read; use "
                          "ISO 8601 (2024-05-01T12:00:00Z) or elapsed seconds.")
    base = int(ns[~bad].min())
    t = np.where(bad, np.nan, (ns - base) / 1e9)
    return t, pd.Timestamp(base, tz="UTC").to_pydatetime()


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
    las, missing = _load(path)
    if not las.curves or las.curves[0].data.size == 0:
        raise FormatError(f"{path}: the file has no data rows; export it again with its ~ASCII section.")
    warnings: list[str] = []
    _check_columns(las, path, _defined_curves(path), missing, policy, warnings)
    start_time = None
    first = las.curves[0]
    if first.data.dtype.kind not in "fiu" and not _mostly_numbers(first.data):
        kind = "time"
        index, start_time = _time_stamps(las, where, policy)
    else:
        kind, factor = _index_kind(las, where)
        index = _numbers(first.data, first.mnemonic, where, policy, warnings) * factor
        null = _header_float(las, "NULL")
        if null is not None:
            index[index == null * factor] = np.nan
        date = str(_header(las, "DATE") or "")
        if kind == "time" and _ISO.match(date):
            import pandas as pd

            start_time = pd.Timestamp(date).tz_convert("UTC").to_pydatetime()
    names = [c.mnemonic for c in las.curves]
    units = [(c.unit or "").strip() or None for c in las.curves]
    skip = [0] + [j for j, c in enumerate(las.curves) if j and c.mnemonic.upper() == "DATE"]
    specs, table = resolve_channels(where, names, units, channel_map, required if kind == "time" else (), exclude=skip)
    columns = {j: _numbers(las.curves[j].data, names[j], where, policy, warnings) for j, _, _ in specs.values()}
    meta = {key: str(value) for key, value in (
        ("well", _header(las, "WELL")), ("company", _header(las, "COMP")), ("service_company", _header(las, "SRVC")),
        ("field", _header(las, "FLD")), ("uwi", _header(las, "UWI")), ("las_version", _header(las, "VERS", "version")),
        ("mnemonic_table", table)) if value not in (None, "")}
    history = (f"LAS {meta.get('las_version', '?')} indexed by {kind} ({first.mnemonic})"
               + (f", well {meta['well']!r}" if "well" in meta else "")
               + (f", channels named by the {table} table" if table else ""))
    return build_log(where, index, specs, names, columns.__getitem__, policy, depth=kind == "depth",
                     null=_header_float(las, "NULL"), start_time=start_time, reader=reader, version=version,
                     metadata=meta, history=history, warnings=warnings)


def _mostly_numbers(values: np.ndarray) -> bool:
    import pandas as pd

    head = pd.Series(values[:50], dtype="string").str.strip().dropna()
    return bool(head.size) and pd.to_numeric(head, errors="coerce").notna().mean() > 0.5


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


class LasTableWriter:
    """The estimates table as LAS 2.0 (``time_s`` the index), given in pieces
    (``write_table``, then ``close``, as pyarrow's writers). A LAS header states the index
    range before the data, so the pieces are held until ``close``.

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
        self.pieces: list[Any] = []

    def write_table(self, table: Any) -> None:
        """Add the next rows."""
        self.pieces.append(table)

    def close(self) -> None:
        """Write the file (atomically)."""
        import pyarrow as pa

        table = pa.concat_tables(self.pieces) if self.pieces else self.schema.empty_table()
        curves = [(name, table.column(name).to_numpy(zero_copy_only=False), self.units.get(name, ""),
                   "drillscope estimate") for name in self.schema.names]
        atomic_write_bytes(self.path, _las_bytes(curves, {}))
