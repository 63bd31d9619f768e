"""LAS format plugin (LAS 2.0, and LAS 3.0 as far as lasio reads it).

Reads time-indexed (elapsed seconds, or date-time text) and depth-indexed LAS files, and
writes logs and the estimates table as LAS 2.0 (``drillscope_las.reader``), so that
results go back into the tools engineers use (``analyze --format las``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drillscope.io import ChannelMap, Log

from .reader import LasTableWriter, is_las, read_las, write_las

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

    def write(self, log: Log, path: Path) -> None:
        """Write ``log`` as LAS 2.0, atomically."""
        write_las(log, path)

    def write_table(self, path: Path, schema: Any) -> LasTableWriter:
        """A writer of the estimates table (``write_table`` pieces, then ``close``)."""
        return LasTableWriter(path, schema)
