"""The log and what every reader shares: stage 1 of the data's path.

The canonical log (:mod:`.log`: a time axis and channels by role, in SI units), quality
control at ingest (:mod:`.qc`), units at the boundary (:mod:`.units`), vendor mnemonics and
channel maps (:mod:`.mnemonics`), the format-plugin registry (:mod:`.formats`), logs read in
pieces (:mod:`.chunks`) and strided whole-log statistics (:mod:`.strided`). The names a
format plugin needs are re-exported here (``Log``, ``Channel``, ``ROLES``, ``ChannelMap``,
``ColumnSpec``, ``Chunk``, ``ChunkedLog``, ``si_factor``) lazily.

Imports: the package root's shared tools (``errors``, ``_numba``, ``tomlio``) only.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_PLUGIN_API = {"Log": "log", "Channel": "log", "ROLES": "log", "ChannelMap": "mnemonics", "ColumnSpec": "mnemonics",
               "Chunk": "chunks", "ChunkedLog": "chunks", "si_factor": "units"}

__all__ = list(_PLUGIN_API)


def __getattr__(name: str) -> Any:
    if name in _PLUGIN_API:
        return getattr(import_module(f".{_PLUGIN_API[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
