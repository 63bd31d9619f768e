"""LAS format plugin (LAS 2.0, and LAS 3.0 as far as lasio reads it).

Reads time-indexed (elapsed seconds, or date-time text) and depth-indexed LAS files, a
time-indexed LAS 2.0 file also in pieces for long logs (``chunks``), and writes logs and the
estimates table as LAS 2.0, the table a piece at a time (``drillscope_las.reader``), so that
results go back into the tools engineers use (``analyze --format las``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drillscope.io import CHUNK_ROWS, ChannelMap, ChunkedLog, Log

from .reader import LasTableWriter, is_las, las_chunks, read_las, write_las

__all__ = ["LasFormat"]


class LasFormat:
    """Read and write LAS files."""

    name = "las"
    version = "0.1.0"
    suffixes = (".las",)

    def sniff(self, path: Path) -> bool:
        """True for text that opens with a ``~Version`` section."""
        return is_las(Path(path))

    def read(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict") -> Log:
        """Read a LAS log (time- or depth-indexed)."""
        return read_las(path, channel_map, policy, reader=self.name, version=self.version)

    def chunks(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict",
               rows: int = CHUNK_ROWS) -> ChunkedLog | None:
        """The log in pieces of about ``rows`` rows (drillscope.io.chunks), or ``None`` for a
        file only :meth:`read` handles (depth-indexed, wrapped, LAS 3.0, not space-delimited)."""
        return las_chunks(path, channel_map, policy, rows, reader=self.name, version=self.version)

    def write(self, log: Log, path: Path) -> None:
        """Write ``log`` as LAS 2.0, atomically."""
        write_las(log, path)

    def write_table(self, path: Path, schema: Any) -> LasTableWriter:
        """A writer of the estimates table (``write_table`` pieces, then ``close``), whose
        memory does not grow with the table."""
        return LasTableWriter(path, schema)
