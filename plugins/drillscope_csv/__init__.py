"""CSV format plugin.

Reads field CSV exports (vendor mnemonics, units in the header, a unit row, ISO or elapsed
time, any common delimiter, decimal commas, headerless files through a channel map; see
``drillscope_csv.reader``) and writes drillscope's own layout.

drillscope's layout: one header line of ``role [unit]`` columns, the first being ``time [s]``, then one
row per sample, comma-separated, numbers in their shortest exact form (a round trip
returns the same bits). Roles are the canonical ones of
:data:`drillscope.io.log.ROLES` and units their SI units; ground truth columns start with
``truth_``.
"""

from __future__ import annotations

import io
from pathlib import Path

from drillscope.io import CHUNK_ROWS, ChannelMap, ChunkedLog, Log, atomic_write_bytes

from .reader import csv_chunks, read_csv_log

__all__ = ["CsvFormat"]

class CsvFormat:
    """Read and write drillscope's CSV layout."""

    name = "csv"
    version = "0.1.0"
    suffixes = (".csv",)

    def sniff(self, path: Path) -> bool:
        """True for text whose first lines split into the same number (> 1) of fields."""
        try:
            with open(path, "rb") as handle:
                head = handle.read(4096)
        except OSError:
            return False
        if b"\x00" in head:
            return False
        lines = [ln for ln in head.decode("utf-8", errors="replace").splitlines() if ln.strip()][:5]
        return any(len(lines) > 1 and len({ln.count(d) for ln in lines}) == 1 and lines[0].count(d) > 0
                   for d in (",", ";", "\t", "|"))

    def write(self, log: Log, path: Path) -> None:
        """Write ``log`` atomically (an existing file is replaced whole or not at all)."""
        import pandas as pd

        columns = {"time [s]": log.time}
        columns.update({f"{role} [{ch.unit}]": ch.values for role, ch in log.channels.items()})
        buffer = io.StringIO()
        pd.DataFrame(columns).to_csv(buffer, index=False, lineterminator="\n")
        atomic_write_bytes(path, buffer.getvalue().encode("utf-8"))

    def read(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict") -> Log:
        """Read a CSV log: drillscope's own layout or a field export (see ``reader``)."""
        return read_csv_log(path, channel_map, policy, reader=self.name, version=self.version)

    def chunks(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict",
               rows: int = CHUNK_ROWS) -> ChunkedLog | None:
        """The log in pieces of about ``rows`` rows (drillscope.io.chunks): elapsed time or time
        stamps (EDR date and time columns too), the samples, start time, warnings and history
        :meth:`read` gives; ``None`` for a layout only :meth:`read` handles (white-space
        delimiters, decimal commas)."""
        return csv_chunks(path, channel_map, policy, rows, reader=self.name, version=self.version)
