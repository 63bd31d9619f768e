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
- **Run token.** A fleet run gives every job its token (:attr:`drillscope.pipeline.run.AnalyzeJob.run`),
  and the manifest of a folder it finishes holds it (``"run"``). A job that Dask runs again
  (its worker died after the folder was finished, the result lost with it) finds the folder
  finished by its own run (:func:`finished_by`) and takes that result: nothing is analysed
  again or replaced. A folder of another run is refused as before.
- **Dead runs.** Temporary folders, old folders renamed aside and claims carry an owner
  file (:data:`OWNER`: host, process id, the process's start time and the boot it ran in,
  the time of the claim and the fleet run's token); the next run into the same target
  removes those that are stale (:func:`stale_reason`) and says so in one sentence: the
  process is gone on this host (or its id now belongs to another process, or the host
  rebooted since), the claim was left by an earlier attempt of the same fleet run (a Dask
  worker that died mid-write: Dask runs a task again only once its worker is lost), or,
  for a claim made on another host, whose processes cannot be checked from here, nothing
  of the run was written for :data:`LEASE_S` seconds. ``force`` takes over any claim.
- **Files written early.** A file whose content is known before the rest
  (:class:`BackgroundFile`: the estimates table, while detection runs) is written on a
  background thread into a temporary folder of its own beside the target (with an owner
  file, so a dead run's is removed like the others) and moved into the result folder when
  that is filled; its errors are raised there, as one sentence, and a run that fails
  removes it.
- **Single files.** A command that writes one file (``identify``, ``report``, ``simulate``,
  ``validate``) writes it through :func:`write_file`: into a temporary file beside the
  target, then linked into its place (``os.link`` fails when the name exists, so of two runs
  into one file one wins and the other is refused in one sentence, nothing replaced; where
  the file system has no hard links the name is claimed with ``O_EXCL`` first), or with
  ``force`` renamed over it (``os.replace``: the old file whole or the new one whole).
- **Faults.** Every OS error at the output location (read-only file system, disk full, a
  dangling symbolic link, a mount point, no permission) is a :class:`FormatError` of one
  sentence naming the folder and the cause.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import socket
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from ..errors import FormatError
from ..tomlio import shared_mode

__all__ = ["check_folder", "atomic_folder", "MANIFEST", "OWNER", "folder_name", "remove_stale", "output_fault",
           "finished_by", "stale_reason", "LEASE_S", "BackgroundFile", "write_file", "check_file"]

#: The list of the files drillscope wrote into a result folder (JSON).
MANIFEST = ".drillscope-manifest.json"
#: The owner of a folder being written (JSON): ``host``, ``pid``, ``proc_start`` (the process's
#: start in clock ticks after boot, Linux), ``boot`` (the boot id, Linux), ``claimed`` (Unix
#: time [s]) and ``run`` (the fleet run's token, or null).
OWNER = ".drillscope-owner"
#: A claim made on another host is stale when nothing of its run was written for this long
#: [s] (its owner file, its temporary folder or the files in it): a running analysis writes
#: its temporary folder at least once a chunk (a long log) or holds the claim only while it
#: writes its results (a log read whole), both far shorter.
LEASE_S = 3600.0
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


def _proc_start(pid: int) -> int | None:
    """When process ``pid`` started [clock ticks after boot] (Linux's /proc; None elsewhere or
    when it is gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_bytes()
        return int(stat[stat.rindex(b")") + 2:].split()[19])
    except (OSError, ValueError, IndexError):
        return None


def _boot_id() -> str | None:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip() or None
    except OSError:
        return None


def _owner_data(run: str | None = None) -> bytes:
    return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "proc_start": _proc_start(os.getpid()),
                       "boot": _boot_id(), "claimed": time.time(), "run": run}).encode()


def _last_activity(folder: Path, owner: bytes) -> float:
    """The newest modification time [Unix s] of ``folder``'s owner file and of the temporary
    folders beside it with the same owner, and their files."""
    times = []
    candidates = [folder]
    try:
        candidates += [p for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.") and p.is_dir()]
    except OSError:
        pass
    for place in candidates:
        try:
            if place is not folder and (place / OWNER).read_bytes() != owner:
                continue
            times.append((place / OWNER).stat().st_mtime)
            times.extend(p.stat().st_mtime for p in place.iterdir())
            times.extend(p.stat().st_mtime for p in (place / ".spill").iterdir() if (place / ".spill").is_dir())
        except OSError:
            continue
    return max(times) if times else 0.0


def _describe(owner: dict) -> str:
    claimed = owner.get("claimed")
    since = (time.strftime(" since %Y-%m-%d %H:%M:%S UTC", time.gmtime(claimed))
             if isinstance(claimed, (int, float)) else "")
    return f"process {owner.get('pid')} on host {owner.get('host')}{since}"


def _owner(folder: Path) -> dict | None:
    try:
        owner = json.loads((folder / OWNER).read_bytes())
        int(owner["pid"]), str(owner["host"])
        return owner if isinstance(owner, dict) else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def stale_reason(folder: Path, run: str | None = None, now: float | None = None) -> str | None:
    """Why the claim, temporary or old folder ``folder`` of a drillscope run is stale (see the
    module docstring), as the end of a sentence; None while its run may still be writing.

    Parameters
    ----------
    folder : Path
        A folder holding an :data:`OWNER` file.
    run : str, optional
        The token of the fleet run asking: a claim of the same run was left by an earlier
        attempt of the same job.
    now : float, optional
        The time [Unix s] to measure the lease against (default: now).
    """
    owner = _owner(folder)
    if owner is None:
        return None
    pid, host = int(owner["pid"]), str(owner["host"])
    if pid == os.getpid() and host == socket.gethostname():
        return None
    if run and owner.get("run") == run:
        return f"was left by an earlier attempt of this run ({_describe(owner)}), whose worker is gone"
    if host == socket.gethostname():
        boot = _boot_id()
        if owner.get("boot") and boot and owner["boot"] != boot:
            return f"was left by {_describe(owner)} before this host restarted"
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return f"was left by {_describe(owner)}, which is gone"
        except OSError:  # another user's process: alive
            pass
        started = owner.get("proc_start")
        if isinstance(started, int) and _proc_start(pid) not in (None, started):
            return f"was left by {_describe(owner)}, which is gone (its process id now belongs to another process)"
        return None
    idle = (time.time() if now is None else now) - _last_activity(folder, (folder / OWNER).read_bytes())
    if idle > LEASE_S:
        return (f"was left by {_describe(owner)}, which wrote nothing for {idle / 3600:.1f} h (the lease for another "
                f"host's claim is {LEASE_S / 3600:g} h)")
    return None


def _dead(folder: Path, run: str | None = None) -> bool:
    """Whether ``folder`` carries an owner file of a run that is gone (:func:`stale_reason`)."""
    try:
        return stale_reason(folder, run) is not None
    except OSError:
        return False


def remove_stale(out: Path, run: str | None = None) -> list[str]:
    """Remove what dead runs left for ``out``: temporary and old folders beside it
    (``.<name>.*`` that are stale, :func:`stale_reason`; ``run`` the asking fleet run's
    token) and a claim of ``out`` itself that holds nothing else. Returns a sentence for
    each claim taken over (leftover temporary folders are removed silently); errors are
    ignored (the next run tries again)."""
    out = Path(out)
    said: list[str] = []
    try:
        beside = [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.") and p.is_dir()
                  and not p.is_symlink()]
    except OSError:
        return said
    try:
        claim = (out.is_dir() and not out.is_symlink() and [p.name for p in out.iterdir()] == [OWNER]
                 and stale_reason(out, run))
    except OSError:
        claim = None
    for folder in beside:
        if _dead(folder, run):
            shutil.rmtree(folder, ignore_errors=True)
    if claim:
        try:
            (out / OWNER).unlink()
            out.rmdir()
            said.append(f"{out}: the output folder's claim {claim}; taken over.")
        except OSError:
            pass
    return said


def _claim_holder(out: Path) -> str:
    """Who holds the claim of ``out`` (for the refusal), or an empty string."""
    try:
        if out.is_dir() and not out.is_symlink() and [p.name for p in out.iterdir()] == [OWNER]:
            owner = _owner(out)
            if owner is not None:
                return f" (claimed by {_describe(owner)}, a drillscope run that may still be writing it)"
    except OSError:
        pass
    return ""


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


def check_folder(out: Path, force: bool, is_result: Callable[[str], bool], kind: str,
                 run: str | None = None) -> list[str]:
    """Refuse an output folder that cannot or must not be written: one that exists (without
    ``force``), a file, a dangling symbolic link, a mount point, the working folder or one
    above it, a folder under a file, a location that cannot be written, or (even with
    ``force``) a folder holding anything drillscope did not write (by its manifest; see the
    module docstring; ``is_result(name)`` judges a folder without one). ``kind`` names the
    results in the message (``"drillscope result"``). Leftovers of dead runs are removed
    first (:func:`remove_stale`, ``run`` the fleet run's token); returns the sentences
    saying which claims were taken over."""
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
    said = remove_stale(out, run)
    if not out.exists():
        _probe(next(p for p in resolved.parents if p.exists()), out)
        return said
    if not out.is_dir():
        raise FormatError(f"{out}: exists and is not a folder; choose another --out.")
    if not force:
        raise FormatError(f"{out}: the output folder already exists{_claim_holder(out)}; pass --force to replace "
                          "it, or choose another --out.")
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
    return said


def _write_manifest(folder: Path, run: str | None) -> None:
    files = {p.name: p.stat().st_size for p in sorted(folder.iterdir())
             if p.is_file() and not p.is_symlink() and p.name not in (MANIFEST, OWNER)}
    doc: dict[str, object] = {"schema": MANIFEST_SCHEMA, "files": files}
    if run:
        doc["run"] = run
    (folder / MANIFEST).write_text(json.dumps(doc, indent=1) + "\n")


def _owned_folder(out: Path, prefix: str, owner: bytes | None = None) -> Path:
    """A new temporary folder beside ``out`` with an owner file (``owner``, default this
    process's), open to the group as configured (mkdtemp makes it private)."""
    folder = Path(tempfile.mkdtemp(prefix=f".{out.name}.{prefix}", dir=out.parent))
    (folder / OWNER).write_bytes(owner or _owner_data())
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
    owner = _owner_data(run)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale(out, run)
        if not force:
            try:
                os.mkdir(out)
            except FileExistsError:
                raise FormatError(f"{out}: the output folder already exists (another drillscope run may be writing "
                                  f"it){_claim_holder(out)}; pass --force to replace it, or choose another --out."
                                  ) from None
            claimed = out
            (out / OWNER).write_bytes(owner)
        tmp = _owned_folder(out, "", owner)
    except OSError as exc:
        _undo(claimed, tmp)
        raise output_fault(out, exc, "creating the output folder") from None
    try:
        yield tmp
        _write_manifest(tmp, run)
        (tmp / OWNER).unlink()
        if claimed is not None:
            holder = (out / OWNER).read_bytes() if (out / OWNER).is_file() else b""
            if holder != owner:
                claimed = None  # taken over by another run (stale_reason): the claim is not ours to remove
            if sorted(p.name for p in out.iterdir()) != [OWNER] or holder != owner:
                raise FormatError(f"{out}: something else was written into the output folder (or another run took "
                                  "it over) while drillscope wrote its results; nothing was replaced, choose another "
                                  "--out.")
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


def check_file(out: Path, force: bool = False, option: str = "--out") -> None:
    """Refuse, before the work, an output file that cannot be written: a folder, a missing
    folder, or (without ``force``) a name that exists, a dangling symbolic link included.

    Parameters
    ----------
    out : Path
        The file to write.
    force : bool
        Whether an existing file may be replaced.
    option : str
        The option that names it, for the message.

    Raises
    ------
    FormatError
        One sentence naming the file and the fix.
    """
    out = Path(out)
    if out.is_dir():
        raise FormatError(f"{out}: is a folder; give {option} a file name, e.g. {out / 'out'}.")
    if not out.parent.is_dir():
        raise FormatError(f"{out}: the folder {out.parent} does not exist; create it or choose another {option}.")
    if not force and (out.exists() or out.is_symlink()):
        raise FormatError(f"{out}: already exists; pass --force to replace it, or choose another {option}.")


#: errno values of a file system without hard links (FAT, some network file systems).
_NO_LINKS = {getattr(errno, name) for name in ("EPERM", "EOPNOTSUPP", "ENOTSUP", "EXDEV", "EMLINK")
             if hasattr(errno, name)}


def write_file(out: Path, write: Callable[[Path], None], force: bool = False, doing: str = "writing the file",
               option: str = "--out") -> None:
    """Write one output file exclusively and atomically.

    ``write`` fills a temporary file beside ``out`` (same folder, same suffix); it is then
    linked into place without ``force`` (refused, nothing replaced, when ``out`` appeared in
    the meantime: another run wrote it) or renamed over ``out`` with ``force``. The
    temporary file never outlives the call.

    Parameters
    ----------
    out : Path
        The file to write.
    write : callable
        Writes the content into the path it is given.
    force : bool
        Whether an existing ``out`` may be replaced.
    doing : str
        What is written, for a fault's message (``"writing the report"``).
    option : str
        The option that names ``out``, for the messages.

    Raises
    ------
    FormatError
        One sentence for a file that exists (without ``force``), appeared meanwhile, or
        any OS error (read-only folder, disk full, no permission).
    """
    out = Path(out)
    check_file(out, force, option)
    tmp = out.parent / f".{out.stem}.{os.getpid()}.{os.urandom(4).hex()}.tmp{out.suffix}"
    try:
        write(tmp)
        if force:
            os.replace(tmp, out)
            return
        try:
            os.link(tmp, out)
        except FileExistsError:
            raise
        except OSError as exc:
            if exc.errno not in _NO_LINKS:
                raise
            os.close(os.open(out, os.O_WRONLY | os.O_CREAT | os.O_EXCL, shared_mode()))  # the name claimed
            os.replace(tmp, out)
    except FileExistsError:
        raise FormatError(f"{out}: was written by another run while this one worked, and is left as it is; pass "
                          f"--force to replace it, or choose another {option}.") from None
    except OSError as exc:
        raise output_fault(out, exc, doing) from None
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
