"""Log-format plugins: discovery and selection.

A format plugin is an object with ``name`` (str), ``version`` (str), ``suffixes`` (tuple of
lower-case file suffixes), ``sniff(path) -> bool``, ``read(path) -> Log`` and optionally
``write(log, path)`` and ``chunks(path, channel_map, policy, rows) -> ChunkedLog | None``
(the log in pieces, for long logs analysed in bounded memory: drillscope.io.chunks). Plugins are registered under the entry-point group
:data:`ENTRY_POINT_GROUP` and discovered once per process; the core never imports one by
name. A plugin that fails to load gives a warning and the others still work.
"""

from __future__ import annotations

import os
import warnings
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Iterable, Protocol, runtime_checkable

from ..errors import FormatError
from .log import Log

__all__ = ["FormatPlugin", "ENTRY_POINT_GROUP", "plugins", "load_plugins", "writer_for", "reader_for"]

ENTRY_POINT_GROUP = "drillscope.formats"


@runtime_checkable
class FormatPlugin(Protocol):
    """The interface of a log-format plugin."""

    name: str
    version: str
    suffixes: tuple[str, ...]

    def sniff(self, path: Path) -> bool: ...

    def read(self, path: Path) -> Log: ...


def load_plugins(eps: Iterable[EntryPoint]) -> dict[str, FormatPlugin]:
    """Load plugins from entry points; a broken one warns and is skipped."""
    found: dict[str, FormatPlugin] = {}
    for ep in eps:
        try:
            obj = ep.load()
            plugin = obj() if isinstance(obj, type) else obj
            if not isinstance(plugin, FormatPlugin):
                raise TypeError("it lacks name, version, suffixes, sniff or read")
        except Exception as exc:  # a broken third-party plugin must not break the rest
            warnings.warn(f"drillscope: format plugin {ep.name!r} ({ep.value}) failed to load: {exc}", stacklevel=2)
            continue
        found[plugin.name] = plugin
    return found


@lru_cache(maxsize=1)
def plugins() -> dict[str, FormatPlugin]:
    """Installed format plugins by name (discovered once)."""
    return load_plugins(entry_points(group=ENTRY_POINT_GROUP))


def _installed() -> str:
    names = [f"{p.name} ({', '.join(p.suffixes)})" for p in plugins().values()]
    return ", ".join(names) or "none"


def writer_for(path: str | os.PathLike[str], fmt: str | None = None) -> FormatPlugin:
    """The plugin that writes ``path``: by ``fmt`` name, else by suffix."""
    path = Path(path)
    if fmt is not None:
        plugin = plugins().get(fmt)
        if plugin is None:
            raise FormatError(f"{path}: no format named {fmt!r} is installed; installed: {_installed()}.")
    else:
        matches = [p for p in plugins().values() if path.suffix.lower() in p.suffixes]
        if not matches:
            raise FormatError(
                f"{path}: no installed format writes {path.suffix or 'files without a suffix'}; "
                f"use a suffix of one of: {_installed()}."
            )
        plugin = matches[0]
    if not callable(getattr(plugin, "write", None)):
        raise FormatError(f"{path}: the {plugin.name} format cannot write; choose another suffix.")
    return plugin


def reader_for(path: str | os.PathLike[str], fmt: str | None = None) -> FormatPlugin:
    """The plugin that reads ``path``: by ``fmt`` name, else the one plugin that claims its
    suffix, else the first that recognises its content (suffix claimants first)."""
    path = Path(path)
    available = plugins()
    if fmt is not None:
        if fmt not in available:
            raise FormatError(f"{path}: no format named {fmt!r} is installed; installed: {_installed()}.")
        return available[fmt]
    by_suffix = [p for p in available.values() if path.suffix.lower() in p.suffixes]
    if len(by_suffix) == 1:
        return by_suffix[0]  # its reader says precisely what is wrong with a broken file
    for plugin in by_suffix + [p for p in available.values() if p not in by_suffix]:
        if plugin.sniff(path):
            return plugin
    raise FormatError(f"{path}: no installed reader recognises this file; installed: {_installed()}.")
