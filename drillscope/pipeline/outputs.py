"""Output folders written atomically, claimed exclusively, and the checks before any work starts.

A result folder is made as a fresh temporary folder beside the target, filled, and then
renamed into the target's place, so it is never half written or half overwritten:

- **Exclusive claim.** Without ``force`` the target is claimed by creating it (``mkdir``,
  which only one process can win) with an owner file in it, before the temporary folder
  is filled; a second run into the same folder is refused with one sentence, and the
  claimed (empty) folder is then replaced by the finished one. Nothing is replaced without
  ``force``.
- **Manifest.** Every finished folder holds :data:`MANIFEST`, the list of files drillscope
  wrote into it. ``force`` replaces a folder only when every entry in it is a regular file
  the manifest lists (a user's ``report.html/`` folder, or any other file, makes it refuse);
  a folder without a manifest (written before manifests) is judged by its files' names,
  and only regular files count. The old folder is renamed aside, then only the files it
  listed are removed.
- **Run token.** A fleet run gives every job its token (:attr:`drillscope.pipeline.fleet.AnalyzeJob.run`),
  and the manifest of a folder it finishes holds it (``"run"``). A job that Dask runs again
  (its worker died after the folder was finished, the result lost with it) finds the folder
  finished by its own run (:func:`finished_by`) and takes that result: nothing is analysed
  again or replaced. A folder of another run is refused as before.
- **Dead runs.** Temporary folders, old folders renamed aside and claims carry an owner
  file (:data:`OWNER`: process id and host); the next run into the same target removes
  those whose process is gone (a ``kill -9`` no longer leaks them).
- **Files written early.** A file whose content is known before the rest
  (:class:`BackgroundFile`: the estimates table, while detection runs) is written on a
  background thread into a temporary folder of its own beside the target (with an owner
  file, so a dead run's is removed like the others) and moved into the result folder when
  that is filled; its errors are raised there, as one sentence, and a run that fails
  removes it.
- **Faults.** Every OS error at the output location (read-only file system, disk full, a
  dangling symbolic link, a mount point, no permission) is a :class:`FormatError` of one
  sentence naming the folder and the cause.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from ..errors import FormatError
from ..tomlio import shared_mode

__all__ = ["check_folder", "atomic_folder", "MANIFEST", "OWNER", "folder_name", "remove_stale", "output_fault",
           "finished_by", "BackgroundFile"]

#: The list of the files drillscope wrote into a result folder (JSON).
MANIFEST = ".drillscope-manifest.json"
#: The owner of a folder being written: ``{"pid": ..., "host": ...}`` (JSON).
OWNER = ".drillscope-owner"
MANIFEST_SCHEMA = "drillscope.manifest/1"


def folder_name(stem: str, source: str) -> str:
    """``stem`` as the name of an output folder for the log ``source``; a stem that names no
    folder of its own (``""``, ``"."``, ``".."``: logs called ``.csv``, ``..csv``, ``...csv``)
    is refused."""
    if stem in ("", ".", "..") or "/" in stem or "\0" in stem:
        raise FormatError(f"{source}: its name gives no usable output folder name ({stem!r}); rename the log, or "
                          "analyze it alone with --out FOLDER.")
    return stem


def output_fault(out: Path, exc: OSError, doing: str) -> FormatError:
    """One sentence for an OS error at the output location ``out`` while ``doing`` it."""
    cause = os.strerror(exc.errno) if exc.errno else (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    where = f" at {exc.filename}" if exc.filename and str(exc.filename) != str(out) else ""
    return FormatError(f"{out}: {doing} failed ({cause}{where}); free space, check the permissions, or choose "
                       "another --out.")


def _owner_data() -> bytes:
    return json.dumps({"pid": os.getpid(), "host": socket.gethostname()}).encode()


def _dead(folder: Path) -> bool:
    """Whether ``folder`` carries an owner file of a process of this host that is gone."""
    try:
        owner = json.loads((folder / OWNER).read_bytes())
        pid, host = int(owner["pid"]), str(owner["host"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if host != socket.gethostname() or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # another user's process: alive
        return False
    return False


def remove_stale(out: Path) -> int:
    """Remove what dead runs left for ``out``: temporary and old folders beside it
    (``.<name>.*`` with a dead owner) and a claim of ``out`` itself that holds nothing
    else. Returns how many were removed; errors are ignored (the next run tries again)."""
    out = Path(out)
    removed = 0
    try:
        beside = [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.") and p.is_dir()
                  and not p.is_symlink()]
    except OSError:
        return 0
    for folder in beside:
        if _dead(folder):
            shutil.rmtree(folder, ignore_errors=True)
            removed += not folder.exists()
    try:
        if out.is_dir() and not out.is_symlink() and [p.name for p in out.iterdir()] == [OWNER] and _dead(out):
            (out / OWNER).unlink()
            out.rmdir()
            removed += 1
    except OSError:
        pass
    return removed


def _manifest(folder: Path) -> dict[str, int] | None:
    """The files (name to size [bytes]) a result folder's manifest lists; None without one."""
    path = folder / MANIFEST
    if not path.is_file() or path.is_symlink():
        return None
    try:
        doc = json.loads(path.read_bytes())
        files = doc["files"]
        return {str(k): int(v) for k, v in files.items()} if doc.get("schema") == MANIFEST_SCHEMA else None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def finished_by(out: Path, run: str) -> bool:
    """Whether ``out`` is a result folder finished by the run ``run``: its manifest holds
    that run token and every file it lists is there, a regular file of the listed size."""
    out = Path(out)
    if not run or out.is_symlink() or not out.is_dir():
        return False
    try:
        doc = json.loads((out / MANIFEST).read_bytes())
        listed = _manifest(out)
        return doc.get("run") == run and listed is not None and all(
            not (out / name).is_symlink() and (out / name).is_file() and (out / name).stat().st_size == size
            for name, size in listed.items())
    except (OSError, ValueError, AttributeError):
        return False


def _foreign(out: Path, is_result: Callable[[str], bool]) -> list[str]:
    """Names in ``out`` that drillscope did not write: not regular files, or not listed in its
    manifest (without a manifest: whose name ``is_result`` refuses)."""
    listed = _manifest(out)
    names = []
    for p in out.iterdir():
        if p.name in (MANIFEST, OWNER):
            continue
        ours = p.name in listed if listed is not None else is_result(p.name)
        if not ours or p.is_symlink() or not p.is_file():
            names.append(p.name)
    return sorted(names)


def _probe(folder: Path, out: Path) -> None:
    """Make and remove a temporary folder in ``folder`` (the nearest existing folder above
    the output), so that a location that cannot be written fails before any work."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".drillscope-probe.", dir=folder))
    except OSError as exc:
        raise output_fault(out, exc, f"writing into {folder}") from None


def check_folder(out: Path, force: bool, is_result: Callable[[str], bool], kind: str) -> None:
    """Refuse an output folder that cannot or must not be written: one that exists (without
    ``force``), a file, a dangling symbolic link, a mount point, the working folder or one
    above it, a folder under a file, a location that cannot be written, or (even with
    ``force``) a folder holding anything drillscope did not write (by its manifest; see the
    module docstring; ``is_result(name)`` judges a folder without one). ``kind`` names the
    results in the message (``"drillscope result"``). Leftovers of dead runs are removed
    first."""
    out = Path(out)
    try:
        resolved = out.resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop
        raise FormatError(f"{out}: the path cannot be resolved ({exc}); choose another --out.") from None
    if resolved == Path.cwd() or resolved in Path.cwd().parents or resolved.parent == resolved:
        raise FormatError(f"{out}: is the working folder or above it; give a new folder with --out.")
    for parent in resolved.parents:
        if parent.exists() and not parent.is_dir():
            raise FormatError(f"{out}: {parent} is a file, not a folder; choose another --out.")
    if out.is_symlink() and not out.exists():
        raise FormatError(f"{out}: is a symbolic link to {os.readlink(out)}, which does not exist; remove the link "
                          "or choose another --out.")
    remove_stale(out)
    if not out.exists():
        _probe(next(p for p in resolved.parents if p.exists()), out)
        return
    if not out.is_dir():
        raise FormatError(f"{out}: exists and is not a folder; choose another --out.")
    if not force:
        raise FormatError(f"{out}: the output folder already exists; pass --force to replace it, or choose "
                          "another --out.")
    if os.path.ismount(out):
        raise FormatError(f"{out}: is a mount point, which cannot be replaced; give a folder inside it with --out.")
    try:
        others = _foreign(out, is_result)
    except OSError as exc:
        raise output_fault(out, exc, "reading the output folder") from None
    if others:
        raise FormatError(f"{out}: holds {others[0]!r}, which is not a {kind} drillscope wrote, so --force will "
                          "not replace it; choose another --out.")
    _probe(resolved.parent, out)


def _write_manifest(folder: Path, run: str | None) -> None:
    files = {p.name: p.stat().st_size for p in sorted(folder.iterdir())
             if p.is_file() and not p.is_symlink() and p.name not in (MANIFEST, OWNER)}
    doc: dict[str, object] = {"schema": MANIFEST_SCHEMA, "files": files}
    if run:
        doc["run"] = run
    (folder / MANIFEST).write_text(json.dumps(doc, indent=1) + "\n")


def _owned_folder(out: Path, prefix: str) -> Path:
    """A new temporary folder beside ``out`` with an owner file, open to the group as
    configured (mkdtemp makes it private)."""
    folder = Path(tempfile.mkdtemp(prefix=f".{out.name}.{prefix}", dir=out.parent))
    (folder / OWNER).write_bytes(_owner_data())
    os.chmod(folder, shared_mode(0o777))
    return folder


def _remove_listed(folder: Path, is_result: Callable[[str], bool]) -> None:
    """Remove the files drillscope wrote into ``folder`` (those its manifest lists; without
    one, the regular files ``is_result`` accepts), the manifest and the owner file, then the
    folder if nothing else is in it (anything else is left, with the folder)."""
    listed = _manifest(folder)
    if listed is None:
        listed = {p.name: 0 for p in folder.iterdir() if p.is_file() and not p.is_symlink() and is_result(p.name)}
    for name in (*listed, MANIFEST, OWNER):
        (folder / name).unlink(missing_ok=True)
    try:
        folder.rmdir()
    except OSError:
        pass


def _replace(out: Path, tmp: Path, is_result: Callable[[str], bool]) -> None:
    """Put the finished folder ``tmp`` in the place of the existing result ``out``: the old
    one is renamed aside, the new one renamed in, then the old one's files are removed."""
    others = _foreign(out, is_result) if out.is_dir() and not out.is_symlink() else [out.name]
    if others:
        raise FormatError(f"{out}: holds {others[0]!r}, which drillscope did not write, so it was not replaced; "
                          "choose another --out.")
    old = _owned_folder(out, "old.")
    try:
        os.rename(out, old / out.name)
        try:
            os.rename(tmp, out)
        except OSError:
            os.rename(old / out.name, out)  # the old result back in its place
            raise
        _remove_listed(old / out.name, is_result)
    finally:
        _remove_listed(old, is_result)


@contextmanager
def atomic_folder(out: Path, force: bool = False,
                  is_result: Callable[[str], bool] = lambda name: False, run: str | None = None) -> Iterator[Path]:
    """Yield a temporary folder beside ``out``; when the block ends without an error it takes
    ``out``'s place (with a :data:`MANIFEST` of its files), otherwise it is removed and
    ``out`` is left as it was.

    Without ``force`` ``out`` is claimed first and must not exist; with ``force`` an
    existing ``out`` is replaced only if it holds nothing but files drillscope wrote
    (``is_result`` judges a folder without a manifest). ``run``, the run token of a fleet
    run, goes into the manifest (:func:`finished_by`). See the module docstring.

    Raises
    ------
    FormatError
        ``out`` is claimed by another run or exists (without ``force``), holds other
        files, or an OS error at the output location.
    """
    out = Path(out)
    claimed = tmp = None
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale(out)
        if not force:
            try:
                os.mkdir(out)
            except FileExistsError:
                raise FormatError(f"{out}: the output folder already exists (another drillscope run may be writing "
                                  "it); pass --force to replace it, or choose another --out.") from None
            claimed = out
            (out / OWNER).write_bytes(_owner_data())
        tmp = _owned_folder(out, "")
    except OSError as exc:
        _undo(claimed, tmp)
        raise output_fault(out, exc, "creating the output folder") from None
    try:
        yield tmp
        _write_manifest(tmp, run)
        (tmp / OWNER).unlink()
        if claimed is not None:
            if sorted(p.name for p in out.iterdir()) != [OWNER]:
                raise FormatError(f"{out}: something else was written into the output folder while drillscope "
                                  "wrote its results; nothing was replaced, choose another --out.")
            (out / OWNER).unlink()
            claimed = None  # from here the folder is the result's
            os.rename(tmp, out)  # onto the empty claimed folder
        elif out.exists() or out.is_symlink():
            _replace(out, tmp, is_result)
        else:
            os.rename(tmp, out)
    except OSError as exc:
        _undo(claimed, tmp)
        raise output_fault(out, exc, "writing the results") from None
    except BaseException:
        _undo(claimed, tmp)
        raise


def _undo(claimed: Path | None, tmp: Path | None) -> None:
    """Remove the temporary folder and the claim of a run that did not finish."""
    if tmp is not None:
        shutil.rmtree(tmp, ignore_errors=True)
    if claimed is not None:
        try:
            (claimed / OWNER).unlink(missing_ok=True)
            claimed.rmdir()
        except OSError:
            pass


class BackgroundFile:
    """The file ``name`` of the result folder ``out``, written by ``write(path)`` on a
    background thread from now, into a temporary folder of its own beside ``out``
    (``.<out>.part.*``, with an owner file).

    :meth:`finish` waits for it and moves the file into the folder being filled (the one
    :func:`atomic_folder` yields); :meth:`discard` waits and removes it. The thread's error
    is raised by :meth:`finish`: an OS error as the one sentence of :func:`output_fault`, a
    :class:`FormatError` as it is. Check the output folder (:func:`check_folder`) before
    starting one: nothing here claims or replaces ``out``.

    Raises
    ------
    FormatError
        The temporary folder cannot be made (an OS error at the output location).
    """

    def __init__(self, out: Path, name: str, write: Callable[[Path], None]) -> None:
        self.out, self.name = Path(out), name
        self._error: BaseException | None = None
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.folder: Path | None = _owned_folder(self.out, "part.")
        except OSError as exc:
            raise output_fault(self.out, exc, f"writing {name}") from None
        self._thread = threading.Thread(target=self._run, args=(write,), name=f"drillscope-{name}", daemon=True)
        self._thread.start()

    def _run(self, write: Callable[[Path], None]) -> None:
        try:
            write(self.folder / self.name)  # type: ignore[operator]
        except BaseException as exc:  # raised on the caller's thread by finish
            self._error = exc

    def finish(self, folder: Path) -> None:
        """Wait for the file and move it into ``folder`` (on the same file system as ``out``)."""
        self._thread.join()
        try:
            if self._error is not None:
                raise self._error
            os.replace(self.folder / self.name, Path(folder) / self.name)  # type: ignore[operator]
        except OSError as exc:
            raise output_fault(self.out, exc, "writing the results") from None
        finally:
            self._error = None
            self.discard()

    def discard(self) -> None:
        """Wait for the thread and remove the temporary folder and what it holds."""
        self._thread.join()
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder = None
