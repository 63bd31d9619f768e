"""Import numba with an on-disk cache that is always writable and never stale.

numba caches a compiled function beside its source and checks only that one file's time
stamp, so a kernel that calls a changed function in another module can load stale machine
code; and in a read-only install without a writable home, ``cache=True`` fails. Unless the
user set ``NUMBA_CACHE_DIR``, drillscope therefore caches in a folder keyed by a hash of
the kernel modules and the package modules they import, under the first writable of
``$XDG_CACHE_HOME/drillscope`` (or ``~/.cache/drillscope``) and the system temporary folder.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterable

import numpy as np

__all__ = ["njit", "cache_dir", "kernel_input", "preload", "load_cached"]

_HERE = Path(__file__).resolve().parent


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe"):
            pass
        return True
    except OSError:
        return False


def _kernel_sources() -> list[Path]:
    """The modules that compile kernels and every package module they import, in any
    subpackage (the rest of the package can change without invalidating the cache)."""
    pending = [p for p in _HERE.rglob("*.py") if "_numba import" in p.read_text(encoding="utf-8")]
    seen: set[Path] = {_HERE / "_numba.py"}
    while pending:
        path = pending.pop()
        if path in seen or not path.exists():
            continue
        seen.add(path)
        text = path.read_text(encoding="utf-8")
        for dots, module, names in re.findall(r"^\s*from (\.+)([\w.]*) import \(?([\w, ]+)", text, re.M):
            base = path.parent
            for _ in range(len(dots) - 1):
                base = base.parent
            target = base.joinpath(*module.split(".")) if module else base
            pending.append(target.with_suffix(".py") if target.with_suffix(".py").exists() else target / "__init__.py")
            pending.extend(target / f"{name.strip()}.py" for name in names.split(",") if name.strip())
    return sorted(seen)


def _source_hash() -> str:
    digest = hashlib.sha256()
    for path in _kernel_sources():
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _choose_cache_dir() -> str | None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    key = f"numba-{_source_hash()}"
    home_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    user = os.getuid() if hasattr(os, "getuid") else "user"
    for base in (home_cache / "drillscope", Path(tempfile.gettempdir()) / f"drillscope-{user}"):
        if _writable(base / key):
            return str(base / key)
    return None


_chosen = _choose_cache_dir()
if _chosen is not None:
    os.environ["NUMBA_CACHE_DIR"] = _chosen

import numba  # noqa: E402  (numba reads NUMBA_CACHE_DIR when first imported)

if _chosen is not None:
    numba.config.CACHE_DIR = _chosen


def cache_dir() -> str:
    """Where numba caches compiled functions in this process."""
    return str(numba.config.CACHE_DIR or _HERE / "__pycache__")


def njit(func):  # type: ignore[no-untyped-def]
    """``numba.njit`` with drillscope's settings: cached, numpy error model, without the GIL
    (the filter and smoother run split over threads, drillscope.estimation.split)."""
    return numba.njit(cache=True, error_model="numpy", nogil=True)(func)


def njit_inline(func):  # type: ignore[no-untyped-def]
    """:func:`njit`, inlined into its callers at numba's IR level (hot-loop helpers)."""
    return numba.njit(cache=True, error_model="numpy", inline="always")(func)


def kernel_input(values: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """``values`` as a kernel's read-only input: C-ordered, of ``dtype``, not writeable.

    numba compiles one specialisation per argument type, and layout, dtype and the
    writeable flag are part of it: an array from pyarrow or ``np.frombuffer`` is
    read-only, one from numpy writeable, so the same kernel would compile twice (seconds
    each) on a user's first run of each kind of log. A view marked read-only costs
    nothing; a copy is made only when the layout or dtype differ.
    """
    view = np.ascontiguousarray(values, dtype=dtype).view()
    view.flags.writeable = False
    return view


def load_cached(dispatcher: Any) -> int:
    """Load every specialisation of the kernel ``dispatcher`` that numba's on-disk cache holds
    for this machine (the same load its first call would make); return how many were loaded.

    Nothing is compiled that is not cached: a cache that is empty, stale (numba checks the
    source's time stamp and size when it reads the index) or disabled loads nothing.
    """
    index = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if index is None:
        return 0
    from numba.core import sigutils

    magic = dispatcher.targetctx.codegen().magic_tuple()
    loaded = 0
    for key in index._load_index():
        sig = key[0]  # the argument types, as the first call compiled them
        if key[1] == magic and tuple(sigutils.normalize_signature(sig)[0]) not in dispatcher.overloads:
            dispatcher.compile(sig)  # from the cache (numba's load_overload) before any compile
            loaded += 1
    return loaded


def preload(dispatchers: Iterable[Any]) -> threading.Thread:
    """Load the cached machine code of ``dispatchers`` (:func:`load_cached`) on a background
    thread, in order, and return the thread (a daemon: it never holds the process up).

    Meant to run while the main thread parses a log (pyarrow's parser releases the GIL), so
    that the cache loads (40-70 ms a kernel) are not paid after it. numba's compiler lock
    makes a kernel the main thread calls meanwhile wait for its load, never load twice. Any
    error is left for the kernel's own first call to meet (this only saves time).
    """
    todo = list(dispatchers)

    def run() -> None:
        for dispatcher in todo:
            try:
                load_cached(dispatcher)
            except Exception:  # noqa: BLE001  (the first call compiles or fails as it would have)
                pass

    thread = threading.Thread(target=run, name="drillscope-kernel-preload", daemon=True)
    thread.start()
    return thread
