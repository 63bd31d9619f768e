"""The log and what every reader shares: stage 1 of the data's path.

The canonical log (:mod:`.log`: a time axis and channels by role, in SI units), quality
control at ingest (:mod:`.qc`), units at the boundary (:mod:`.units`), vendor mnemonics and
channel maps (:mod:`.mnemonics`), the format-plugin registry (:mod:`.formats`), logs read in
pieces (:mod:`.chunks`) and strided whole-log statistics (:mod:`.strided`).

The reader toolkit: everything a format plugin needs is exported here, lazily, so a plugin
imports from ``drillscope.io`` alone (the plugin protocol is :class:`FormatPlugin`, checked
when a plugin loads).

Imports: the package root's shared tools (``errors``, ``_numba``, ``tomlio``) only.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_PLUGIN_API = {
    # the canonical log
    "Log": "log", "Channel": "log", "ROLES": "log", "TRUTH_PREFIX": "log", "role_unit": "log",
    # channels: names, maps and units
    "ChannelMap": "mnemonics", "ColumnSpec": "mnemonics", "DEFAULT_UNITS": "mnemonics", "build_log": "mnemonics",
    "is_plain_unit": "mnemonics", "match_columns": "mnemonics", "match_role": "mnemonics",
    "normalise_name": "mnemonics", "resolve_channels": "mnemonics", "unmapped_columns": "mnemonics",
    "vendor_unit": "mnemonics", "si_factor": "units",
    # logs read in pieces
    "Chunk": "chunks", "ChunkedLog": "chunks", "CHUNK_ROWS": "chunks", "text_blocks": "chunks",
    # the plugin protocol
    "FormatPlugin": "formats", "capabilities": "formats",
}
#: Shared tools of the package root a plugin also needs, re-exported with the toolkit.
_SHARED = {"FormatError": "..errors", "atomic_write_bytes": "..tomlio", "shared_mode": "..tomlio", "njit": ".._numba"}

__all__ = [*_PLUGIN_API, *_SHARED, "qc"]


def __getattr__(name: str) -> Any:
    if name in _PLUGIN_API:
        return getattr(import_module(f".{_PLUGIN_API[name]}", __name__), name)
    if name in _SHARED:
        return getattr(import_module(_SHARED[name], __name__), name)
    if name == "qc":
        return import_module(".qc", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
