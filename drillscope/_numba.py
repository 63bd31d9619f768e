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
import re
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["njit", "cache_dir", "kernel_input"]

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
