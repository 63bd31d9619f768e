"""WITSML format plugin.

Reads WITSML 1.3.1 and 1.4.1.1 ``log`` objects, time-indexed (``date time`` with ISO 8601
zones, or ``elapsed time``) and depth-indexed, one file or a folder of one log's chunk
files (``drillscope_witsml.reader``): whole, or a time log in pieces with one file of the
folder in memory at a time (:meth:`WitsmlFormat.chunks`). WITSML 2.0 is not read: no
well-kept Python library parses its ``Log``/``ChannelSet`` objects, and the error says so in
one sentence.
"""

from __future__ import annotations

from pathlib import Path

from drillscope.io import CHUNK_ROWS, ChannelMap, ChunkedLog, Log

from .reader import is_witsml, read_witsml, witsml_chunks

__all__ = ["WitsmlFormat"]


class WitsmlFormat:
    """Read WITSML 1.x logs."""

    name = "witsml"
    version = "0.1.0"
    suffixes = (".xml",)

    def sniff(self, path: Path) -> bool:
        """True for XML with a WITSML ``<logs>`` root (or a folder of such files)."""
        return is_witsml(Path(path))

    def read(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict") -> Log:
        """Read a WITSML log: a file or a folder of its chunk files."""
        return read_witsml(path, channel_map, policy, reader=self.name, version=self.version)

    def chunks(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict",
               rows: int = CHUNK_ROWS) -> ChunkedLog | None:
        """The log in pieces of ``rows`` rows [-] (drillscope.io.chunks), a folder's files read
        one at a time, or ``None`` for a depth-indexed log (only :meth:`read` reads it)."""
        return witsml_chunks(path, channel_map, policy, rows, reader=self.name, version=self.version)
