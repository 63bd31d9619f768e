"""Output folders written atomically, and the checks before any work starts.

A result folder is made as a fresh temporary folder beside the target, filled, and then
renamed into the target's place (an old result is first renamed aside, then removed), so
it is never half written or half overwritten. ``--force`` replaces only a folder that holds
nothing but results of the same kind.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from .errors import FormatError
from .tomlio import shared_mode

__all__ = ["check_folder", "atomic_folder"]


def check_folder(out: Path, force: bool, is_result: Callable[[str], bool], kind: str) -> None:
    """Refuse an output folder that cannot or must not be written: one that exists (without
    ``force``), a file, the working folder or one above it, a folder under a file, or (even
    with ``force``) a folder holding a file for which ``is_result(name)`` is false.
    ``kind`` names the results in the message (``"drillscope result"``)."""
    out = Path(out)
    resolved = out.resolve()
    if resolved == Path.cwd() or resolved in Path.cwd().parents or resolved.parent == resolved:
        raise FormatError(f"{out}: is the working folder or above it; give a new folder with --out.")
    for parent in resolved.parents:
        if parent.exists() and not parent.is_dir():
            raise FormatError(f"{out}: {parent} is a file, not a folder; choose another --out.")
    if not out.exists():
        return
    if not out.is_dir():
        raise FormatError(f"{out}: exists and is not a folder; choose another --out.")
    if not force:
        raise FormatError(f"{out}: the output folder already exists; pass --force to replace it, or choose "
                          "another --out.")
    others = sorted(p.name for p in out.iterdir() if not is_result(p.name))
    if others:
        raise FormatError(f"{out}: holds {others[0]!r}, which is not a {kind}, so --force will not "
                          "replace it; choose another --out.")


@contextmanager
def atomic_folder(out: Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``out``; when the block ends without an error it takes
    ``out``'s place, otherwise it is removed and ``out`` is left as it was."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    os.chmod(tmp, shared_mode(0o777))  # mkdtemp makes it private
    try:
        yield tmp
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
