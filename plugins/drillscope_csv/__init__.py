"""CSV format plugin: drillscope's own CSV layout.

Layout: one header line of ``role [unit]`` columns, the first being ``time [s]``, then one
row per sample, comma-separated, numbers in their shortest exact form (a round trip
returns the same bits). Roles are the canonical ones of
:data:`drillscope.log.ROLES` and units their SI units; ground truth columns start with
``truth_``. Field CSV exports with vendor mnemonics are the ingest issue's reader.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from drillscope.errors import FormatError
from drillscope.log import ROLES, Channel, Log
from drillscope.tomlio import atomic_write_bytes

__all__ = ["CsvFormat"]

_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[([^\]]*)\]\s*$")


class CsvFormat:
    """Read and write drillscope's CSV layout."""

    name = "csv"
    version = "0.1.0"
    suffixes = (".csv",)

    def sniff(self, path: Path) -> bool:
        try:
            with open(path, "rb") as handle:
                first = handle.readline(4096).decode("utf-8", errors="replace")
        except OSError:
            return False
        return first.lower().startswith("time [s]")

    def write(self, log: Log, path: Path) -> None:
        """Write ``log`` atomically (an existing file is replaced whole or not at all)."""
        import pandas as pd

        columns = {"time [s]": log.time}
        columns.update({f"{role} [{ch.unit}]": ch.values for role, ch in log.channels.items()})
        buffer = io.StringIO()
        pd.DataFrame(columns).to_csv(buffer, index=False, lineterminator="\n")
        atomic_write_bytes(path, buffer.getvalue().encode("utf-8"))

    def read(self, path: Path) -> Log:
        import pandas as pd

        path = Path(path)
        try:
            frame = pd.read_csv(path, engine="c", dtype=np.float64)
        except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise FormatError(f"{path}: not a drillscope CSV log ({exc}); write it with drillscope simulate.") from None
        columns = list(frame.columns)
        if not columns or not columns[0].lower().startswith("time [s]"):
            raise FormatError(f"{path}: line 1, column 1 is {columns[:1]}, not 'time [s]'; this reader takes drillscope's own CSV layout.")
        channels: dict[str, Channel] = {}
        for number, column in enumerate(columns[1:], start=2):
            match = _HEADER.match(column)
            if not match or match.group(1) not in ROLES:
                raise FormatError(f"{path}: line 1, column {number} {column!r} is not a canonical 'role [unit]' header.")
            role, unit = match.groups()
            if unit != ROLES[role][0]:
                raise FormatError(f"{path}: line 1, column {number} gives {role} in {unit!r}; drillscope CSV stores {ROLES[role][0]}.")
            channels[role] = Channel(frame[column].to_numpy(), unit, role, unit)
        return Log(
            time=frame[columns[0]].to_numpy(),
            channels=channels,
            source=str(path),
            reader=self.name,
            history=[f"read by csv {self.version} from {path}"],
        )
