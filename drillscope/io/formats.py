"""Log-format plugins: discovery and selection.

A format plugin (:class:`FormatPlugin`) is an object with ``name`` (str), ``version`` (str),
``suffixes`` (tuple of lower-case file suffixes), ``sniff(path) -> bool`` and
``read(path, *, channel_map=None, policy="strict") -> Log``, and optionally
``chunks(path, *, channel_map=None, policy="strict") -> ChunkedLog | None`` (the log in
pieces, for long logs analysed in bounded memory: drillscope.io.chunks), ``write(log, path)``
and ``write_table(path, schema)`` (a writer of the estimates table with ``write_table(table)``
and ``close()``). What a plugin declares is checked when it loads (:func:`load_plugins`), and
:func:`capabilities` tells callers which of the optional methods it has. Plugins are
registered under the entry-point group :data:`ENTRY_POINT_GROUP` and discovered once per
process; the core never imports one by name. A plugin that fails to load gives a warning and
the others still work.
"""

from __future__ import annotations

import inspect
import os
import warnings
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Any, Iterable, Mapping, Protocol, runtime_checkable

from ..errors import FormatError
from .log import Log

__all__ = ["FormatPlugin", "ENTRY_POINT_GROUP", "OPTIONAL", "plugins", "load_plugins", "capabilities", "check_plugin",
           "writer_for", "reader_for"]

ENTRY_POINT_GROUP = "drillscope.formats"


@runtime_checkable
class FormatPlugin(Protocol):
    """The interface of a log-format plugin (module notes).

    Required: ``name``, ``version``, ``suffixes``, :meth:`sniff` and :meth:`read`. Optional,
    and found by :func:`capabilities`: ``chunks(path, *, channel_map=None, policy="strict")
    -> ChunkedLog | None`` (``None``: this file cannot be read in pieces), ``write(log,
    path)`` and ``write_table(path, schema)``.
    """

    name: str
    version: str
    suffixes: tuple[str, ...]

    def sniff(self, path: Path) -> bool:
        """Whether the file at ``path`` is in this format (read no more than its head)."""
        ...

    def read(self, path: Path, *, channel_map: Mapping[str, Any] | None = None, policy: str = "strict") -> Log:
        """The canonical log of the file at ``path`` (SI units), its channels mapped by
        ``channel_map`` (roles to column specifications) or by their names; ``policy``
        ``strict`` refuses a backward time step or a bad cell, ``lenient`` counts and drops it."""
        ...


#: The optional methods of a plugin, and the keyword parameters each must take.
OPTIONAL: dict[str, tuple[str, ...]] = {"chunks": ("channel_map", "policy"), "write": (), "write_table": ()}


def _takes(method: Any, keywords: tuple[str, ...]) -> bool:
    """Whether ``method`` accepts the keyword arguments ``keywords``."""
    try:
        params = inspect.signature(method).parameters
    except (TypeError, ValueError):  # a builtin without a signature: trusted
        return True
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return True
    return all(k in params and params[k].kind is not inspect.Parameter.POSITIONAL_ONLY for k in keywords)


def check_plugin(plugin: Any) -> None:
    """Refuse a plugin that does not declare what the core calls: the attributes and
    methods of :class:`FormatPlugin` (``read`` taking ``channel_map`` and ``policy``), and
    any optional method (:data:`OPTIONAL`) with the keywords the core passes it.

    Raises
    ------
    TypeError
        Naming what is missing.
    """
    if not isinstance(plugin, FormatPlugin):
        raise TypeError("it lacks name, version, suffixes, sniff or read")
    if not (isinstance(plugin.name, str) and isinstance(plugin.version, str) and isinstance(plugin.suffixes, tuple)):
        raise TypeError("its name and version must be text and its suffixes a tuple")
    if not _takes(plugin.read, ("channel_map", "policy")):
        raise TypeError("its read() does not take the channel_map and policy keywords")
    for name, keywords in OPTIONAL.items():
        method = getattr(plugin, name, None)
        if method is not None and not (callable(method) and _takes(method, keywords)):
            raise TypeError(f"its {name} is not a method taking {', '.join(keywords) or 'its arguments'}")


def capabilities(plugin: FormatPlugin) -> tuple[str, ...]:
    """What ``plugin`` can do: ``read``, and those of ``chunks``, ``write``, ``write_table``
    it has (checked when it loaded, :func:`check_plugin`)."""
    return ("read", *(name for name in OPTIONAL if callable(getattr(plugin, name, None))))


def load_plugins(eps: Iterable[EntryPoint]) -> dict[str, FormatPlugin]:
    """Load plugins from entry points, each checked (:func:`check_plugin`); a broken one
    warns and is skipped."""
    found: dict[str, FormatPlugin] = {}
    for ep in eps:
        try:
            obj = ep.load()
            plugin = obj() if isinstance(obj, type) else obj
            check_plugin(plugin)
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
    if "write" not in capabilities(plugin):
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
