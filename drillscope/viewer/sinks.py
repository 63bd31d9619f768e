"""Where a rerun recording goes: the sinks of :func:`open_stream`, checked before any
work (:func:`preflight`), and :func:`close_stream`, which flushes and closes them.

Sinks (:data:`SINKS`)
---------------------
``save``
    Write an ``.rrd`` file (``save_path``); ``rerun FILE.rrd`` opens it later.
``spawn``
    Start the viewer that rerun-sdk installs (:func:`viewer_executable`: the binary in
    the ``rerun_cli`` package, ``rerun`` beside the Python executable, or on ``PATH``),
    detached, with its own output, and stream to it; a viewer already listening on port
    9876 is reused. A viewer that exits before it listens is a :class:`ParameterError`
    with its last error line. Without a display (Linux: neither ``DISPLAY`` nor
    ``WAYLAND_DISPLAY`` set) rerun's own spawn would wait and lose the data, so this is
    refused with a :class:`ParameterError`.
``connect``
    Stream over gRPC to a running viewer at ``url`` (``rerun+http://HOST:PORT/proxy``,
    default ``rerun+http://127.0.0.1:9876/proxy``). rerun buffers what it cannot deliver
    and drops it when the stream closes, so the port is tried first and the connection
    confirmed by a flush: an unreachable viewer is a :class:`ParameterError`, and so is
    one that stops receiving before :func:`close_stream` has delivered everything.
``serve``
    Serve over gRPC from this process (``rr.GrpcServerSink``) on the address ``bind``
    (default :data:`DEFAULT_BIND`, loopback only: nothing listens outside unless
    ``--bind`` says so; ``rr.serve_grpc`` of rerun-sdk 0.46 binds every interface) and port
    9876 or the port of ``url``, a free one when 9876 is taken. The port is bound here
    first (so a busy or foreign address is a :class:`ParameterError`), and the server is
    confirmed listening before the sentence gives the address it listens on and the URL for
    ``rerun --connect URL``. The server lives as long as the recording: the caller keeps
    the process running (:func:`keep_serving`, e.g. until Ctrl-C) before
    :func:`close_stream`, which stops it.
    It buffers up to :data:`SERVE_MEMORY` of the machine's memory, then drops the oldest
    data (rerun's rule).
``none``
    No recording.
``auto``
    ``connect`` when a URL is given, else ``spawn`` when a display (and the viewer) is
    available, else ``save``; the sentence says which and why.
"""

from __future__ import annotations

import errno
import ipaddress
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import uuid
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

from ..errors import FormatError, ParameterError

if TYPE_CHECKING:
    import rerun as rr

SINKS = ("auto", "save", "spawn", "connect", "serve", "none")
#: Memory the ``serve`` sink may buffer before rerun drops the oldest data.
SERVE_MEMORY = "25%"
DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
#: Address the ``serve`` sink listens on unless told otherwise: loopback only.
DEFAULT_BIND = "127.0.0.1"
_SCHEMES = {"rerun": 443, "rerun+https": 443, "rerun+http": 80}
#: Seconds to wait for a viewer to accept the stream (open) and everything sent (close).
_CONNECT_TIMEOUT = 10.0
_FLUSH_TIMEOUT = 600.0
#: Seconds a started viewer may take to listen (a software renderer starts slowly).
_VIEWER_START_TIMEOUT = 30.0


# --------------------------------------------------------------------------- sinks

def has_display(environ: dict[str, str] | None = None, platform: str | None = None) -> bool:
    """Whether a viewer window can open: on Linux (and other X11/Wayland systems) when
    ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set; always on macOS and Windows."""
    env = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform == "darwin" or platform.startswith("win"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def viewer_executable() -> Path | None:
    """The rerun viewer that rerun-sdk installs, found without an activated environment:
    the binary inside the ``rerun_cli`` package (the same release as the SDK), ``rerun``
    beside the Python executable (a script that starts that binary), then ``rerun`` on
    ``PATH``; ``None`` when there is none."""
    suffix = ".exe" if sys.platform.startswith("win") else ""
    candidates = []
    try:
        import rerun_cli

        here = Path(rerun_cli.__file__).parent
        if sys.platform == "darwin":
            candidates.append(here / "Rerun.app" / "Contents" / "MacOS" / "Rerun")
        candidates.append(here / f"rerun{suffix}")
    except ImportError:
        pass
    candidates.append(Path(sys.executable).parent / f"rerun{suffix}")
    on_path = shutil.which("rerun")
    if on_path:
        candidates.append(Path(on_path))
    return next((p for p in candidates if p.is_file() and os.access(p, os.X_OK)), None)


def parse_url(url: str) -> tuple[str, int]:
    """Host and port of a rerun gRPC URL (``rerun+http://HOST:PORT/proxy``; ``rerun://``
    and ``rerun+https://`` too).

    Raises
    ------
    ParameterError
        The URL is malformed.
    """
    fix = f"give one like {DEFAULT_URL}."
    try:
        parts = urlsplit(url.strip())
        port = parts.port
    except ValueError:
        raise ParameterError(f"rerun URL {url!r} has a malformed port; {fix}") from None
    if parts.scheme not in _SCHEMES:
        raise ParameterError(f"rerun URL {url!r} must start with rerun+http://, rerun+https:// or rerun://; {fix}")
    if not parts.hostname:
        raise ParameterError(f"rerun URL {url!r} names no host; {fix}")
    if parts.path.rstrip("/") != "/proxy" or parts.query or parts.fragment:
        raise ParameterError(f"rerun URL {url!r} must end in /proxy; {fix}")
    return parts.hostname, port if port is not None else _SCHEMES[parts.scheme]


def choose_sink(mode: str, *, url: str | None, display: bool, executable: Path | None) -> tuple[str, str]:
    """The sink ``mode`` resolves to and, for ``auto``, why (a clause ending in ", so ")."""
    if mode not in SINKS:
        raise ParameterError(f"--viewer {mode!r} is unknown; use one of {', '.join(SINKS)}.")
    if mode != "auto":
        return mode, ""
    if url:
        return "connect", "a viewer URL was given, so "
    if display and executable is not None:
        return "spawn", "a display is available, so "
    if display:
        return "save", "no rerun viewer executable was found, so "
    return "save", "no display, so "


def _check_spawn() -> Path:
    """The viewer executable, when a viewer window can open."""
    if not has_display():
        raise ParameterError("no display (DISPLAY and WAYLAND_DISPLAY are unset), so no viewer window can "
                             "open; use --viewer save and open the .rrd file later, or --viewer serve.")
    exe = viewer_executable()
    if exe is None:
        raise ParameterError("the rerun viewer is not installed beside Python or on PATH; reinstall "
                             "rerun-sdk, or use --viewer save.")
    return exe


def _check_connect(url: str) -> None:
    host, port = parse_url(url)
    if not _port_open(host, port):
        raise ParameterError(f"no rerun viewer answers at {url}; start one with `rerun` there, or use "
                             "--viewer save.")


def preflight(mode: str, url: str | None = None, bind: str | None = None) -> None:
    """Fail before any work when the sink ``mode`` cannot work: an unknown mode, a malformed
    URL, no viewer at the URL, ``spawn`` without a display or viewer, a ``serve`` address
    or port that cannot be bound, ``bind`` without ``serve``.

    Raises
    ------
    ParameterError
    """
    chosen, _ = choose_sink(mode, url=url, display=False, executable=None)
    if bind is not None and mode != "serve":
        raise ParameterError(f"--bind {bind} applies to --viewer serve only; drop it, or add --viewer serve.")
    if mode == "spawn":
        _check_spawn()
    if chosen == "connect":
        _check_connect(url or DEFAULT_URL)
    if mode == "serve":
        serve_port(bind or DEFAULT_BIND, parse_url(url)[1] if url else None)


def _port_open(host: str, port: int, timeout: float = 2.0) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


@dataclass
class _Stream:
    """What drillscope knows about one recording: its sink and what it was sent."""

    mode: str
    where: str
    sent: set[str] = field(default_factory=set)
    styled: set[str] = field(default_factory=set)
    #: The viewer drillscope started (``spawn``), to tell if it quit before the end.
    process: "subprocess.Popen[bytes] | None" = None
    #: Initial y range of a plot (``speed``, ``torque``), set by :func:`log_analysis`.
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: Column chunks sent so far (a flush every few bounds what waits in memory).
    chunks: int = 0


_STREAMS: "weakref.WeakKeyDictionary[Any, _Stream]" = weakref.WeakKeyDictionary()


def _stream(rec: "rr.RecordingStream") -> _Stream:
    stream = _STREAMS.get(rec)
    if stream is None:  # a recording drillscope did not open: track it all the same
        stream = _STREAMS[rec] = _Stream("unknown", "the sink")
    return stream


def open_stream(mode: str, *, application_id: str, recording_name: str, save_path: Path | None,
                url: str | None = None, bind: str | None = None) -> tuple["rr.RecordingStream | None", str]:
    """Open a rerun recording on the sink ``mode`` (:data:`SINKS`).

    Parameters
    ----------
    mode : str
        ``auto``, ``save``, ``spawn``, ``connect``, ``serve`` or ``none``.
    application_id : str
        rerun's application id (recordings of one id share a blueprint in the viewer).
    recording_name : str
        Name shown in the viewer.
    save_path : Path or None
        The ``.rrd`` file of ``save`` (and of ``auto`` when it saves), written under this
        name whatever its suffix (a temporary name to be renamed is fine); its folder must
        exist.
    url : str, optional
        Viewer URL for ``connect`` (default :data:`DEFAULT_URL`); for ``serve``, its port
        is the port to serve on.
    bind : str, optional
        IP address ``serve`` listens on (default :data:`DEFAULT_BIND`; ``0.0.0.0`` for
        every interface).

    Returns
    -------
    recording : rerun.RecordingStream or None
        ``None`` for ``none``.
    sentence : str
        One line saying which sink was chosen and where the data goes.

    Raises
    ------
    ParameterError
        An unknown mode, a malformed URL, no viewer at the URL, ``spawn`` without a display
        or viewer, a busy ``serve`` port, or rerun switched off (``RERUN=off``).
    FormatError
        The ``.rrd`` file cannot be created.
    """
    process = None
    chosen, why = choose_sink(mode, url=url, display=has_display(),
                              executable=viewer_executable() if mode in ("auto", "spawn") else None)
    if chosen == "none":
        return None, "no rerun recording (--viewer none)"
    if chosen == "save":
        if save_path is None:
            raise ParameterError(f"{why}the rerun recording would be saved, but no .rrd file was given; "
                                 "give one, or use --viewer none.")
    if chosen == "connect":
        url = url or DEFAULT_URL
        _check_connect(url)
    port = parse_url(url)[1] if chosen == "serve" and url else None

    import rerun as rr

    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4(), make_default=False,
                             make_thread_default=False)
    if not rec.is_enabled():
        raise ParameterError("rerun logging is switched off by the environment variable RERUN; unset it, "
                             "or use --viewer none.")
    if chosen == "save":
        try:
            rec.save(Path(save_path))  # type: ignore[arg-type]
        except RuntimeError as err:
            raise FormatError(f"{save_path}: cannot write the rerun recording ({err}); choose a writable "
                              "folder.") from None
        where, sentence = str(save_path), f"{why}the rerun recording is saved to {save_path}"
    elif chosen == "spawn":
        try:
            where, sentence, process = _spawn(rec, why)
        except ParameterError as err:
            if mode != "auto" or save_path is None:
                raise
            # auto must not lose the analysis to a display that cannot show the viewer
            rec, _ = open_stream("save", application_id=application_id, recording_name=recording_name,
                                 save_path=save_path)
            reason = str(err).split(";")[0]
            return rec, f"{reason}, so the rerun recording is saved to {save_path}"
    elif chosen == "connect":
        rec.connect_grpc(url)
        _confirm(rec, f"the rerun viewer at {url} does not accept the stream")
        where = url  # type: ignore[assignment]
        sentence = (f"{why}the rerun recording streams to the viewer at {url} (the viewer keeps it in "
                    "memory only; save it there to keep it)")
    else:  # serve
        where, sentence = _serve(rec, bind or DEFAULT_BIND, port)
    rec.send_recording_name(recording_name)
    _STREAMS[rec] = _Stream(chosen, where, process=process)
    return rec, sentence


def serve_port(bind: str, port: int | None) -> tuple[str, int]:
    """The address and port the ``serve`` sink will listen on: ``port``, or 9876 and a free
    one when that is taken (``port`` None).

    Raises
    ------
    ParameterError
        ``bind`` is not an IP address of this machine, or ``port`` is taken.
    """
    try:
        family = socket.AF_INET6 if ":" in bind else socket.AF_INET
        socket.inet_pton(family, bind)
    except OSError:
        raise ParameterError(f"--bind {bind!r} is not an IP address; give one like 127.0.0.1 (this machine only) "
                             "or 0.0.0.0 (every interface).") from None
    for candidate in ([port] if port is not None else [DEFAULT_PORT, 0]):
        try:
            with socket.socket(family, socket.SOCK_STREAM) as probe:
                probe.bind((bind, candidate))
                return bind, probe.getsockname()[1]
        except OSError as err:
            if port is None and candidate == DEFAULT_PORT and err.errno == errno.EADDRINUSE:
                continue
            raise ParameterError(f"cannot serve rerun on {bind} port {candidate} ({err.strerror}); give a free "
                                 "port in the URL, or with --bind an address of this machine.") from None
    raise AssertionError("unreachable")  # pragma: no cover


def _serve(rec: "rr.RecordingStream", bind: str, port: int | None) -> tuple[str, str]:
    """Start the gRPC server of ``serve`` on ``bind`` and return the URL and the sentence."""
    import rerun as rr

    host, port = serve_port(bind, port)
    rec.set_sinks(rr.GrpcServerSink(bind_ip=host, port=port, server_memory_limit=SERVE_MEMORY))
    local = {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(host, host)  # where this machine reaches it
    deadline = time.monotonic() + _CONNECT_TIMEOUT
    while not _port_open(local, port, timeout=0.5):
        if time.monotonic() > deadline:
            raise ParameterError(f"the rerun server on {host} port {port} did not start listening; give another "
                                 "port or --bind address.")
        time.sleep(0.05)
    url = f"rerun+http://{f'[{local}]' if ':' in local else local}:{port}/proxy"
    scope = ("this machine only" if ipaddress.ip_address(host).is_loopback
             else "every interface" if host in ("0.0.0.0", "::") else "that address only")
    return url, (f"the rerun recording is served on {f'[{host}]' if ':' in host else host}:{port} ({scope}): "
                 f"open it with `rerun --connect {url}` while this process runs")


def _flush(rec: "rr.RecordingStream", stream: _Stream) -> None:
    """Wait until everything sent is written or delivered; a failure is the sink's."""
    try:
        rec.flush(timeout_sec=_FLUSH_TIMEOUT)
    except RuntimeError as err:
        if stream.mode == "save":
            raise FormatError(f"{stream.where}: the rerun recording was not written completely ({err}); check "
                              "the free space.") from None
        raise ParameterError(f"the rerun viewer at {stream.where} stopped receiving before the recording was "
                             f"complete ({err}); use --viewer save.") from None


def _confirm(rec: "rr.RecordingStream", what: str) -> None:
    """Flush, which fails when a gRPC sink has not connected."""
    try:
        rec.flush(timeout_sec=_CONNECT_TIMEOUT)
    except RuntimeError as err:
        raise ParameterError(f"{what} ({err}); check the viewer, or use --viewer save.") from None


def _spawn(rec: "rr.RecordingStream", why: str) -> tuple[str, str, "subprocess.Popen[bytes] | None"]:
    """Start the viewer (or find one on the default port) and stream to it.

    The viewer is started here rather than by ``rr.spawn``, which hands the viewer this
    process's standard output and error (a pipe such as ``drillscope ... | tee`` then
    stays open until the viewer closes) and cannot tell a viewer that failed to start."""
    exe = _check_spawn()
    url = DEFAULT_URL
    process = None
    if _port_open("127.0.0.1", DEFAULT_PORT, timeout=0.5):
        sentence = f"{why}the rerun recording streams to the viewer already running at {url}"
    else:
        process = _start_viewer(exe, DEFAULT_PORT)
        sentence = f"{why}the rerun recording streams to a new viewer window ({exe})"
    rec.connect_grpc(url)
    _confirm(rec, f"the rerun viewer at {url} does not accept the stream")
    return url, sentence, process


def _start_viewer(exe: Path, port: int) -> "subprocess.Popen[bytes]":
    """Start ``exe`` detached (own session, no inherited standard streams) and wait until
    it listens on ``port``; its log goes to a temporary file that is read if it fails."""
    log = tempfile.TemporaryFile()
    env = {**os.environ, "RERUN_APP_ONLY": "true"}  # as rr.spawn: no analytics prompt
    try:
        process = subprocess.Popen([str(exe), "--port", str(port), "--expect-data-soon", "--hide-welcome-screen",
                                    "--memory-limit", "75%"], stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                   env=env, start_new_session=True)
    except OSError as err:
        log.close()
        raise ParameterError(f"the rerun viewer {exe} cannot be started ({err}); use --viewer save.") from None
    deadline = time.monotonic() + _VIEWER_START_TIMEOUT
    while not _port_open("127.0.0.1", port, timeout=0.2):
        if process.poll() is not None or time.monotonic() > deadline:
            code = process.poll()
            if code is None:
                process.kill()
            reason = _last_line(log, code) if code is not None else f"not listening after {_VIEWER_START_TIMEOUT:g} s"
            log.close()
            raise ParameterError(f"the rerun viewer {exe} did not start ({reason}); use --viewer save.")
        time.sleep(0.1)
    log.close()  # the viewer keeps writing to the unnamed file
    return process


def _last_line(log: Any, code: int) -> str:
    """The last line of a viewer's log that says something, without terminal colours."""
    log.seek(0)
    lines = [re.sub(r"\x1b\[[0-9;]*m", "", line).strip() for line in log.read().decode(errors="replace").splitlines()]
    useful = ([line for line in lines if line and ("rror" in line or "panicked" in line)]
              or [line for line in lines if line])
    return useful[-1][:300] if useful else f"exit code {code}"


def keep_serving(rec: "rr.RecordingStream | None", timeout_s: float | None = None) -> None:
    """Block while a ``serve`` sink serves: until ``timeout_s`` [s] have passed (``None``:
    until interrupted; Ctrl-C raises ``KeyboardInterrupt`` as usual, so call
    :func:`close_stream` in a ``finally``). Returns at once for any other sink.

    Parameters
    ----------
    rec : rerun.RecordingStream or None
        From :func:`open_stream`.
    timeout_s : float, optional
        Longest wait [s].
    """
    stream = _STREAMS.get(rec) if rec is not None else None
    if stream is None or stream.mode != "serve":
        return
    deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(min(0.5, max(0.0, deadline - time.monotonic())))


def close_stream(rec: "rr.RecordingStream | None", mode: str) -> None:
    """Flush everything sent and close the sink: a saved file is complete (footer
    written) when this returns; a streamed recording has been delivered; a served one
    stops being served.

    Parameters
    ----------
    rec : rerun.RecordingStream or None
        From :func:`open_stream` (``None`` does nothing).
    mode : str
        The mode given to :func:`open_stream`; the sink it chose is remembered.

    Raises
    ------
    ParameterError
        A viewer stopped receiving before everything was delivered.
    FormatError
        The ``.rrd`` file could not be written completely.
    """
    if rec is None:
        return
    stream = _STREAMS.pop(rec, None) or _Stream(mode, "the sink")
    try:
        _flush(rec, stream)
    finally:
        rec.disconnect()
    code = stream.process.poll() if stream.process else None
    if code not in (None, 0):  # the window drillscope opened failed (closing it gives 0)
        raise ParameterError(f"the rerun viewer drillscope started exited (code {code}) before showing the "
                             "recording; use --viewer save.")
