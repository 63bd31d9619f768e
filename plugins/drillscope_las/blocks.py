"""The ``~ASCII`` section of a LAS file in blocks of rows, as lasio reads it whole.

lasio's normal engine (the one the whole-file reader runs: it reads with no null policy)
reads the data section as one stream of values: every line stripped, lines that start with
``#`` and empty lines skipped, the character 26 removed, the rest split at white space
(text in quotes kept together), each value a float64 where :class:`numpy.float64` takes it
and text otherwise; the stream is then cut into rows of the column count that the first 21
lines show (every line the same count, else one column per ``~Curve`` item). A column whose
first-row value is a number is a number column (a text cell anywhere turns it into text,
its numbers then written as numpy writes them); any other column is text.

:class:`AsciiData` gives the same rows a block at a time, so that memory follows the block
and not the file: blocks end at a line end, the values a block leaves over begin the next
block's first row, and a stream that ends inside a row is an error, as lasio's is.
:func:`data_start` finds the section by reading the header only, :func:`column_count`
counts the columns as lasio does.
"""

from __future__ import annotations

import io
import re
import warnings
from pathlib import Path
from typing import Iterator

import numpy as np

from drillscope.io import FormatError

__all__ = ["AsciiData", "Block", "data_start", "column_count", "short_rows", "MAX_HEADER", "MAX_LINE"]

#: Bytes of the file searched for the ``~ASCII`` line; a longer header is left to the whole-file reader.
MAX_HEADER = 64 << 20
#: The longest data line read [bytes].
MAX_LINE = 64 << 20
#: Lines lasio looks at to count the columns (the first 21 that are not comments).
INSPECT_LINES = 21
#: lasio's split of a line at white space, text in quotes kept together.
_SOW = re.compile(r"""([^\s"']+)|"([^"]*)"|'([^']*)'""")
#: Characters for which a block is split line by line, as lasio splits it.
_SPECIAL = ("#", '"', "'", "\x1a")


def data_start(path: Path) -> tuple[str, int] | None:
    """The header (the text up to and including the ``~A`` line, Latin-1) and the byte
    offset of the first data line, reading no more than the header; ``None`` when no ``~A``
    line comes within :data:`MAX_HEADER` bytes or a LAS 3.0 data section comes first."""
    size = 1 << 16
    with open(path, "rb") as handle:
        while True:
            handle.seek(0)
            head = handle.read(size)
            at_end = len(head) < size
            pos = 0
            for line in head.splitlines(keepends=True):
                if not at_end and not line.endswith((b"\n", b"\r")):
                    break  # cut by the read: read more
                title = line.decode("latin-1").strip()
                if title.startswith("~"):
                    if title.startswith("~A"):
                        return head[: pos + len(line)].decode("latin-1"), pos + len(line)
                    if "_Data" in title:
                        return None  # LAS 3.0 (~Log_Data ...)
                pos += len(line)
            if at_end or size >= MAX_HEADER:
                return None
            size *= 4


def section_after(path: Path, start: int) -> bool:
    """Whether a ``~`` (a section line: a second ``~A``, an ``~Other`` after the data) comes
    after byte ``start``: such a file is read whole, as lasio reads it (one scan of the
    bytes, ``mmap.find``)."""
    import mmap

    with open(path, "rb") as handle:
        if handle.seek(0, 2) <= start:
            return False
        with mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as view:
            return view.find(b"~", start) >= 0


def column_count(path: Path, start: int) -> tuple[int, float] | None:
    """The columns lasio cuts the data stream into (the item count of the first
    :data:`INSPECT_LINES` lines after the comments, -1 where they differ) and the mean
    length of those lines [bytes]; ``None`` for lines too long to sample."""
    size = 1 << 16
    with open(path, "rb") as handle:
        while True:
            handle.seek(start)
            sample = handle.read(size)
            at_end = len(sample) < size
            lines = list(io.StringIO(sample.decode("latin-1"), newline=None))
            if not at_end:
                lines = lines[:-1]  # the last may be cut by the read
            counts: list[int] = []
            done = at_end
            for i, line in enumerate(lines):  # lasio.reader.inspect_data_section
                line = line.strip()
                if line.startswith("#"):
                    continue
                counts.append(len(_SOW.findall(line)))
                if i >= INSPECT_LINES - 1:
                    done = True
                    break
            if done:
                mean = np.mean([len(line) for line in lines[:INSPECT_LINES]]) if lines else 1.0
                return (counts[0] if len(set(counts)) == 1 else -1), float(max(mean, 1.0))
            if size >= MAX_LINE:
                return None
            size *= 4


def short_rows(path: Path, values: int, width: int) -> FormatError:
    """The error for a data stream that ends inside a row (as lasio refuses it)."""
    return FormatError(f"{path}: the ~ASCII section holds {values} values, not a whole number of rows of {width} "
                       f"columns (the last row has {values % width}); complete or delete the row cut short, or "
                       "check that ~Curve defines one curve per data column.")


def _tokens(text: str) -> list[str]:
    """The values of ``text`` as lasio splits them (module notes)."""
    if not any(ch in text for ch in _SPECIAL):
        return text.split()
    tokens: list[str] = []
    for line in io.StringIO(text, newline=None):  # lasio.reader.read_data_section_iterative_normal_engine
        line = line.strip()
        if line.startswith("#"):
            continue
        line = line.replace("\x1a", "")
        if line:
            tokens.extend("".join(groups) for groups in _SOW.findall(line))
    return tokens


def _values(text: str) -> np.ndarray:
    """The values of whole lines, in order: float64 when every one is a number (numpy's
    own parser first, which reads exactly what :class:`numpy.float64` reads), else an
    object array of the text values (the numbers among them as text too)."""
    if not any(ch in text for ch in _SPECIAL):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "input contained no data"
                return np.loadtxt(io.StringIO(text), dtype=np.float64, comments=None, ndmin=1).ravel()
        except ValueError:  # a text cell, or lines of different lengths
            pass
    tokens = _tokens(text)
    if "\x00" in text:  # numpy's text arrays, lasio's, drop a value's trailing NULs
        tokens = [token.rstrip("\x00") for token in tokens]
    try:
        return np.array(tokens, dtype=np.float64)
    except ValueError:
        return np.array(tokens, dtype=object)


def _join(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    if first.dtype == second.dtype == np.float64:
        return np.concatenate([first, second])
    return np.concatenate([first.astype(object), second.astype(object)])


def _maybe_number(cell: str) -> bool:
    """False for text that no float spelling can be (a clock's ``:``, a date's ``-`` after a digit)."""
    return ":" not in cell and "/" not in cell and ("-" not in cell[1:] or "e" in cell or "E" in cell)


def as_text(values: np.ndarray) -> np.ndarray:
    """A column as lasio gives a text column: every value text, the numbers written as
    numpy writes a float64 (``12`` as ``12.0``)."""
    if values.dtype.kind == "f":
        return values.astype(str)
    out = values.copy()
    for k, cell in enumerate(values):
        if isinstance(cell, str):
            if _maybe_number(cell):
                try:
                    out[k] = str(np.float64(cell))
                except ValueError:
                    pass
        else:
            out[k] = str(np.float64(cell))
    return out


def is_number(cell: object) -> bool:
    """Whether lasio reads ``cell`` as a number (:func:`float` takes it)."""
    try:
        float(cell)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return True


class Block:
    """Consecutive data rows.

    Parameters
    ----------
    cells : ndarray
        Rows by columns: float64, or objects (text, and numbers as text or float).
    text : frozenset of int
        The text columns (module notes).
    """

    def __init__(self, cells: np.ndarray, text: frozenset[int]) -> None:
        self.cells, self.text = cells, text

    @property
    def rows(self) -> int:
        """The rows of the block."""
        return int(self.cells.shape[0])

    def column(self, j: int) -> np.ndarray:
        """Column ``j`` as lasio gives it: float64 for a number column without text cells,
        else text (:func:`as_text`); NaN for a curve past the data columns."""
        if j >= self.cells.shape[1]:
            return np.full(self.rows, np.nan)
        col = self.cells[:, j]
        if j not in self.text:
            if col.dtype.kind == "f":
                return col
            try:
                return col.astype(np.float64)
            except (TypeError, ValueError):
                pass
        return as_text(col)


class AsciiData:
    """The data section of a LAS file from byte ``start`` on, cut into rows of ``width``
    columns, a block at a time (module notes).

    Parameters
    ----------
    path : Path
        The file.
    start : int
        Byte offset of the first line after the ``~A`` line.
    width : int
        Values per row (:func:`column_count`).
    """

    def __init__(self, path: Path, start: int, width: int) -> None:
        self.path, self.start, self.width = path, start, width
        #: The text columns, from the first row (:meth:`head`).
        self.text: frozenset[int] = frozenset()

    def head(self, rows: int) -> Block:
        """The first ``rows`` rows or more (all, in a shorter file); sets :attr:`text`."""
        parts, count = [], 0
        for _, block in self.blocks(1 << 16):
            parts.append(block.cells)
            count += block.rows
            if count >= rows:
                break
        if not parts:
            return Block(np.empty((0, self.width)), self.text)
        if all(p.dtype == np.float64 for p in parts):
            cells = np.vstack(parts)
        else:
            cells = np.vstack([p.astype(object) for p in parts])
        self.text = frozenset(j for j in range(self.width) if not is_number(cells[0, j]))
        return Block(cells, self.text)

    def blocks(self, size: int) -> Iterator[tuple[int, Block]]:
        """``(row, block)``: the rows in blocks read ``size`` bytes at a time, ``row`` the
        0-based number of the block's first row.

        Raises
        ------
        FormatError
            A line longer than :data:`MAX_LINE`, a section line among the data, or a
            stream that ends inside a row.
        """
        width = self.width
        carry = np.empty(0)
        row = total = 0
        want, pending = size, b""
        with open(self.path, "rb") as handle:
            handle.seek(self.start)
            while True:
                data = handle.read(want)
                text = pending + data if pending else data
                if data:
                    cut = max(text.rfind(b"\n"), text.rfind(b"\r")) + 1
                    if not cut:
                        if len(text) > MAX_LINE:
                            raise FormatError(f"{self.path}: the ~ASCII line after data row {row} is longer than "
                                              f"{MAX_LINE >> 20} MiB; check that the file is LAS text with one row "
                                              "per line.")
                        pending, want = text, 2 * want
                        continue
                    text, pending, want = text[:cut], text[cut:], size
                else:
                    pending = b""
                if text.strip():
                    decoded = text.decode("latin-1")
                    if "~" in decoded:
                        self._no_section(decoded, total)
                    values = _values(decoded)
                    total += values.size
                    if carry.size:
                        values = _join(carry, values)
                    n = values.size - values.size % width
                    carry = values[n:]
                    if n:
                        yield row, Block(values[:n].reshape(-1, width), self.text)
                        row += n // width
                if not data:
                    break
        if carry.size:
            raise short_rows(self.path, total, width)

    def _no_section(self, text: str, before: int) -> None:
        """Refuse a section line among the data (lasio would end the data there)."""
        lines = io.StringIO(text, newline=None).readlines()
        for i, line in enumerate(lines):
            title = line.strip()
            if title.startswith("~"):
                rows = (before + (_values("".join(lines[:i])).size if i else 0)) // self.width
                raise FormatError(f"{self.path}: the line {title[:40]!r} after data row {rows} starts a section "
                                  "inside the ~ASCII data, which LAS 2.0 puts last; analyze the file whole "
                                  "(--chunk off).")
