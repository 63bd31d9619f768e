"""Reading and writing TOML files with errors that name the file and the line."""

from __future__ import annotations

import os
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from .errors import DrillscopeError

__all__ = ["read_toml", "write_toml", "atomic_write_bytes"]


def read_toml(path: str | os.PathLike[str], error: type[DrillscopeError]) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into one sentence.

    Parameters
    ----------
    path : path-like
        The file to read.
    error : type
        The :class:`DrillscopeError` subclass to raise.

    Returns
    -------
    dict
        The parsed document.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such file; check the path.") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a TOML file; name the file itself.") from None
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: byte {exc.start} is not UTF-8 text; save the file as UTF-8 TOML."
        ) from None
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror}); check its permissions.") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc}); fix the syntax there.") from None


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The process's umask, read once at import: changing it to read it is not thread-safe (a
#: Dask worker runs several tasks at once), so nothing reads it again.
UMASK = _read_umask()


def shared_mode(mode: int = 0o666) -> int:
    """``mode`` with the process's umask applied: the permissions of a file made normally
    (temporary files are made private; results are for the team)."""
    return mode & ~UMASK


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename.

    An existing file at ``path`` is either left whole or replaced whole.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, shared_mode())
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_toml(path: str | os.PathLike[str], document: dict[str, Any]) -> None:
    """Write ``document`` as TOML, atomically."""
    atomic_write_bytes(path, tomli_w.dumps(document).encode("utf-8"))
