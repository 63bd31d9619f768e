"""Logs read in pieces: the optional streaming side of a format plugin.

A format plugin may offer ``chunks(path, channel_map=None, policy="strict", rows=...)``
returning a :class:`ChunkedLog`, or ``None`` when that file's layout cannot be streamed (the
whole-log ``read`` still works). A :class:`ChunkedLog` is what ``read`` would return, but
its samples arrive as :class:`Chunk` pieces, as many times as it is opened: the time axis
cleaned (finite, increasing, from the first kept sample), every channel in SI. The
quality control that needs the whole log (gaps, spikes, dead channels, rotating segments)
is the core's (drillscope.pipeline.longlog), not the reader's; only the samples beyond
what any rig reads are set missing as the pieces arrive, where the whole channel's share
of them makes them spikes (:attr:`ChunkedLog.keep_beyond`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from ..errors import FormatError
from .log import Channel
from .qc import beyond_mask, spikes_beyond

__all__ = ["Chunk", "ChunkedLog", "CHUNK_ROWS", "MAX_LINE", "text_blocks"]

#: Rows a reader reads at a time, about.
CHUNK_ROWS = 1 << 18
#: Longest line :func:`text_blocks` reads [bytes]: a row of a log is a few kB at most.
MAX_LINE = 64 << 20


@dataclass
class Chunk:
    """Consecutive samples of a log.

    Attributes
    ----------
    time : ndarray
        Seconds from the log's first kept sample, increasing (also across chunks).
    values : dict of str to ndarray
        Each channel's samples [SI], by role, as long as ``time``.
    """

    time: np.ndarray
    values: dict[str, np.ndarray]


@dataclass
class ChunkedLog:
    """A log read in pieces (module notes).

    Attributes
    ----------
    channels : dict of str to Channel
        Each role's unit and source naming, with empty values.
    pieces : callable
        Opens the file and yields its :class:`Chunk` pieces, then fills ``warnings`` and
        ``history`` (a pass over the whole file: the counts of every repair it made).
    source, reader : str
        The file, and the plugin that reads it.
    start_time : datetime or None
        Absolute time of the first kept sample.
    warnings, history : list of str
        As :class:`~drillscope.io.log.Log`'s, complete after a whole pass.
    metadata : dict
    """

    channels: dict[str, Channel]
    pieces: Callable[["ChunkedLog"], Iterator[Chunk]]
    source: str = ""
    reader: str = ""
    start_time: datetime | None = None
    warnings: list[str] = field(default_factory=list)
    history: list[str] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)

    #: Roles whose samples beyond what any rig reads are kept as read: the whole channel's
    #: share of them is no spikes' (drillscope.io.qc.spikes_beyond). The others' are set
    #: missing as the pieces arrive. A pass that finds a channel beyond its limit throughout
    #: keeps it from the next pass on, so the first pass is provisional for such a channel
    #: (drillscope.pipeline.longlog reads it again) and every later one equals the whole read.
    keep_beyond: frozenset[str] = frozenset()
    #: Of the last whole pass, per role: the samples beyond the limit (``seen``), of the
    #: samples (``samples``), and those set missing (``beyond``), for the summary's warnings.
    beyond: dict[str, int] = field(default_factory=dict)
    seen: dict[str, int] = field(default_factory=dict)
    samples: dict[str, int] = field(default_factory=dict)

    def __iter__(self) -> Iterator[Chunk]:
        seen: dict[str, int] = {}
        samples: dict[str, int] = {}
        for chunk in self.pieces(self):
            for role, values in chunk.values.items():
                beyond = beyond_mask(role, values)
                if beyond is None:
                    continue
                seen[role] = seen.get(role, 0) + int(beyond.sum())
                samples[role] = samples.get(role, 0) + values.size
                if role not in self.keep_beyond and beyond.any():
                    if not values.flags.writeable:  # a reader's read-only view
                        values = chunk.values[role] = values.copy()
                    values[beyond] = np.nan
            yield chunk
        self.seen, self.samples = seen, samples
        self.beyond = {role: n for role, n in seen.items() if n and role not in self.keep_beyond}
        self.keep_beyond = self.kept_as_read()

    def kept_as_read(self) -> frozenset[str]:
        """The roles whose samples beyond the limit the last pass found to be more than
        spikes make (drillscope.io.qc.spikes_beyond), over the whole channel: those the
        next pass keeps as read."""
        return frozenset(r for r, n in self.seen.items() if n and not spikes_beyond(r, n, self.samples[r]))

    def __contains__(self, role: object) -> bool:
        return role in self.channels


def text_blocks(path: Path, header_rows: int, size: int) -> Iterator[bytes]:
    """The lines of a text file after its first ``header_rows``, in blocks of about ``size``
    bytes, each ending with a whole line (for parsing a block at a time: pyarrow's own
    streaming CSV reader reads ahead as far as its consumer lags, up to the whole file)."""
    with open(path, "rb") as handle:
        for _ in range(header_rows):
            handle.readline()
        carry = b""
        while data := handle.read(size):
            text = carry + data
            cut = text.rfind(b"\n") + 1
            text, carry = text[:cut], text[cut:]
            if len(carry) > MAX_LINE:  # no line end in sight: refused before it is copied again and again
                raise FormatError(f"{path}: a line after byte {handle.tell() - len(carry):,} is longer than "
                                  f"{MAX_LINE >> 20} MiB, more than any log row; check the file's line ends.")
            if text.strip():
                yield text
        if carry.strip():
            yield carry
