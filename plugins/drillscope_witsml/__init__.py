"""WITSML format plugin.

Reads WITSML 1.3.1 and 1.4.1.1 ``log`` objects, time-indexed (``date time`` with ISO 8601
zones, or ``elapsed time``) and depth-indexed, one file or a folder of one log's chunk
files (``drillscope_witsml.reader``). WITSML 2.0 is not read: no well-kept Python library
parses its ``Log``/``ChannelSet`` objects, and the error says so in one sentence.
"""

from __future__ import annotations

from pathlib import Path

from drillscope.io import ChannelMap, Log

from .reader import is_witsml, read_witsml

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
