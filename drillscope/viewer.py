"""Stream an analysis or a simulation to rerun (rerun-sdk 0.46).

:func:`open_stream` picks a sink and returns a recording and one sentence saying where it
goes; :func:`log_analysis` and :func:`log_simulation` send whole columns to it; and
:func:`close_stream` flushes and closes it, so that a saved file is complete when it
returns. With ``mode="none"`` the recording is ``None`` and the other calls do nothing.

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
    Serve over gRPC from this process (``rr.serve_grpc``; port 9876 or the port of
    ``url``, a free one when taken); the sentence gives the URL for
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

Timeline and entities
---------------------
One timeline, ``time``: a duration in seconds from the log start, stored by rerun as
whole nanoseconds (``round(t * 1e9)``: float64 seconds keep that nanosecond for any log
shorter than 100 days). The log's absolute start time, when it has one, is the recording's start
time property; the summary's headline figures are the property ``drillscope``.

==============================  =========================================================
entity                          content
==============================  =========================================================
``speed/surface``               surface speed [rad/s] as logged (derived from the angle
                                when the log has no speed channel)
``speed/downhole``              measured downhole speed [rad/s], when logged
``speed/bit``                   four series: the bit-speed estimate [rad/s], its lower
                                and upper ±2σ band (estimate ∓ 2·``bit_speed_std``) and
                                the causal filter's ``bit_speed_filtered``
``torque/surface``              surface torque [N·m] as logged
``torque/friction``             three series: the bit-rock torque estimate [N·m] and its
                                ±2σ band
``angle/surface``               surface angle [rad], when logged
``truth/<group>/<name>``        ground truth of simulated logs, one entity per
                                ``truth_<name>`` channel, grouped by unit: ``speed``
                                [rad/s], ``torque`` [N·m], ``angle`` [rad], ``position``
                                [m], ``force`` [N]
``severity/class``              the window labels as a state timeline
                                (``rr.StateChange`` at each window start, coloured by
                                ``rr.StateConfiguration``)
``severity/ssi``                the window swing index, a step line coloured by class
``severity/thresholds``         the SSI lower bounds of mild, moderate, severe, critical
``events/stick_slip``           one ``rr.TextLog`` per stick-slip event at its start
``events/gaps``                 one ``rr.TextLog`` per gap in the log at its start
``collar/wall``                 simulations: the circle of radius ``Rh − R`` [m] where
                                the collar centre touches the borehole wall (static)
``collar/path``                 simulations: the whole collar-centre path [m] (static)
``collar/centre``               simulations: the collar centre at each sample [m]
==============================  =========================================================

Series of one entity share its rows, which keeps a day at 100 Hz (8.64 million samples)
under ten seconds to an ``.rrd``: a row costs its time and row id (24 bytes) plus 8 bytes
per series. Values are float64, rerun's scalar type. A missing sample (NaN) of a
single-series entity is an empty row, which rerun draws as a break in the line; so is an
empty row put in the middle of every gap of the log (:attr:`drillscope.log.Log.gaps`).
Scalars are sent in chunks of :data:`CHUNK_ROWS` rows with ``rr.send_columns``; styling
(``rr.SeriesLines`` names, colours, widths, min-max aggregation when zoomed out) is
logged once, static. Each entity is sent once per recording: logging an analysis of a
simulated log and the simulation itself shares the surface and truth channels.

The default blueprint, sent with the recording (and again after each ``log_*`` call,
covering what was sent), stacks speeds (surface, bit estimate and band, filter, bit
truth), torques (surface, friction estimate and band, bit-torque truth) and the severity
timeline, over a row with tabs (SSI, surface angle, truth groups), the events log and,
for simulations, the collar view. rerun's 2D view draws y downwards. docs/rerun.md
has the same in short.
"""

from __future__ import annotations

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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

import numpy as np

from .errors import FormatError, ParameterError
from .log import ROLES, TRUTH_PREFIX
from .report import COLOURS

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

    from .analysis import Analysis
    from .log import Log
    from .simulate import Simulation

__all__ = ["SINKS", "TIMELINE", "CHUNK_ROWS", "SERVE_MEMORY", "DEFAULT_URL", "open_stream", "preflight", "log_analysis",
           "log_simulation", "close_stream", "keep_serving", "has_display", "viewer_executable", "parse_url", "choose_sink",
           "series_rows", "plot_range", "truth_path", "wall_circle"]

SINKS = ("auto", "save", "spawn", "connect", "serve", "none")
#: The one timeline: seconds from the log start.
TIMELINE = "time"
#: Rows per chunk of ``rr.send_columns`` (2^16 to 2^18 were fastest in trials on a day at
#: 100 Hz; 2^20 rows or whole columns took twice as long).
CHUNK_ROWS = 1 << 17
#: Memory the ``serve`` sink may buffer before rerun drops the oldest data.
SERVE_MEMORY = "25%"
DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
_SCHEMES = {"rerun": 443, "rerun+https": 443, "rerun+http": 80}
#: Seconds to wait for a viewer to accept the stream (open) and everything sent (close).
_CONNECT_TIMEOUT = 10.0
_FLUSH_TIMEOUT = 600.0
#: Chunks sent between flushes (backpressure from the file or the network).
_FLUSH_EVERY = 8
#: Seconds a started viewer may take to listen (a software renderer starts slowly).
_VIEWER_START_TIMEOUT = 30.0
#: Points of the static collar path at most (the temporal centre keeps every sample).
_PATH_POINTS = 200_000

SPEED_SURFACE = "speed/surface"
SPEED_DOWNHOLE = "speed/downhole"
SPEED_BIT = "speed/bit"
TORQUE_SURFACE = "torque/surface"
TORQUE_FRICTION = "torque/friction"
ANGLE_SURFACE = "angle/surface"
SEVERITY_CLASS = "severity/class"
SEVERITY_SSI = "severity/ssi"
SEVERITY_THRESHOLDS = "severity/thresholds"
EVENTS = "events/stick_slip"
GAPS = "events/gaps"
COLLAR_WALL = "collar/wall"
COLLAR_PATH = "collar/path"
COLLAR_CENTRE = "collar/centre"
#: Unit of a truth channel -> its group under ``truth/``.
TRUTH_GROUPS = {"rad/s": "speed", "N·m": "torque", "rad": "angle", "m": "position", "N": "force"}

# colours 0xRRGGBBAA
_GREY, _BLUE, _PALE_BLUE, _ORANGE = 0x8C8C8CFF, 0x1F5FBFFF, 0x7FA7E6B4, 0xF28C28FF
_RED, _PALE_RED, _TRUTH, _CYAN = 0xC0392BFF, 0xE6948CB4, 0x4CD964FF, 0x33BBCCFF  # truth: bright on rerun's dark theme
#: Window labels (drillscope.detect.LABELS) and their colours.
LABEL_COLORS = {label: int(colour.lstrip("#"), 16) << 8 | 0xFF for label, colour in COLOURS.items()}


def _rgba(colors: Sequence[int]) -> np.ndarray:
    """0xRRGGBBAA integers as rerun takes them unambiguously."""
    return np.asarray(colors, dtype=np.uint32)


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


def preflight(mode: str, url: str | None = None) -> None:
    """Fail before any work when the sink ``mode`` cannot work: an unknown mode, a malformed
    URL, no viewer at the URL, ``spawn`` without a display or viewer.

    Raises
    ------
    ParameterError
    """
    chosen, _ = choose_sink(mode, url=url, display=False, executable=None)
    if mode == "spawn":
        _check_spawn()
    if chosen == "connect":
        _check_connect(url or DEFAULT_URL)
    if mode == "serve" and url:
        parse_url(url)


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


_STREAMS: "weakref.WeakKeyDictionary[Any, _Stream]" = weakref.WeakKeyDictionary()


def _stream(rec: "rr.RecordingStream") -> _Stream:
    stream = _STREAMS.get(rec)
    if stream is None:  # a recording drillscope did not open: track it all the same
        stream = _STREAMS[rec] = _Stream("unknown", "the sink")
    return stream


def open_stream(mode: str, *, application_id: str, recording_name: str, save_path: Path | None,
                url: str | None = None) -> tuple["rr.RecordingStream | None", str]:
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
    serve_port = parse_url(url)[1] if chosen == "serve" and url else None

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
        try:
            where = rec.serve_grpc(grpc_port=serve_port, server_memory_limit=SERVE_MEMORY)
        except RuntimeError as err:
            raise ParameterError(f"cannot serve rerun on port {serve_port} ({err}); give a free port in the "
                                 "URL.") from None
        sentence = (f"the rerun recording is served at {where}: open it with `rerun --connect {where}` "
                    "while this process runs")
    rec.send_recording_name(recording_name)
    _STREAMS[rec] = _Stream(chosen, where, process=process)
    return rec, sentence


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
    useful = [line for line in lines if line and ("rror" in line or "panicked" in line)] or [line for line in lines if line]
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


# --------------------------------------------------------------------------- rows

def series_rows(t_ns: np.ndarray, columns: Sequence[np.ndarray], gap_ns: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Rows of a scalar entity with ``len(columns)`` series.

    Parameters
    ----------
    t_ns : ndarray of int64
        Sample times [ns], increasing.
    columns : sequence of ndarray
        One array per series, each as long as ``t_ns``.
    gap_ns : ndarray of int64, optional
        Times [ns] where an empty row (a break in the lines) goes in.

    Returns
    -------
    times : ndarray of int64
        Row times [ns] (``t_ns`` itself when nothing goes in).
    lengths : ndarray of int32 or None
        Values per row; ``None`` when every row holds one value per series. A row is
        empty at a gap, and where a single series is NaN or every series is NaN.
    values : ndarray of float64
        The rows' values, row by row.
    """
    k = len(columns)
    if k == 1:
        block = np.asarray(columns[0], dtype=np.float64)
        keep = np.isfinite(block)
    else:
        block = np.empty((t_ns.size, k))
        for j, column in enumerate(columns):
            block[:, j] = column
        keep = np.isfinite(block).any(axis=1)
    lengths = None
    values = block.reshape(-1)
    if not keep.all():
        lengths = np.where(keep, k, 0).astype(np.int32)
        values = block[keep].reshape(-1)
    times = t_ns
    if gap_ns is not None and gap_ns.size:
        at = np.searchsorted(t_ns, gap_ns)
        times = np.insert(t_ns, at, gap_ns)
        lengths = np.insert(lengths if lengths is not None else np.full(t_ns.size, k, np.int32), at, 0)
    return times, lengths, values


def _nanos(t: np.ndarray) -> np.ndarray:
    """Seconds -> whole nanoseconds, as rerun rounds them."""
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _gap_nanos(gaps: Sequence[tuple[float, float]]) -> np.ndarray:
    """The middle of each gap [ns]."""
    return _nanos(np.array([0.5 * (a + b) for a, b in gaps], dtype=np.float64))


Column = Callable[[int, int], np.ndarray]


@dataclass(frozen=True)
class _Series:
    """A scalar entity: its series (as slices of arrays, computed chunk by chunk) and style."""

    path: str
    columns: tuple[Column, ...]
    names: tuple[str, ...]
    colors: tuple[int, ...]
    widths: tuple[float, ...]


def _col(x: np.ndarray) -> Column:
    return lambda a, b: x[a:b]


def _band(mean: np.ndarray, std: np.ndarray, sigmas: float) -> Column:
    return lambda a, b: mean[a:b] + sigmas * std[a:b]


def _send_series(rec: "rr.RecordingStream", stream: _Stream, t: np.ndarray, gaps: Sequence[tuple[float, float]],
                 entities: Sequence[_Series]) -> None:
    """Send entities of one time axis chunk by chunk (all entities of a chunk, then the
    next chunk, so that a live viewer fills every plot from the start); style each once."""
    import rerun as rr

    entities = [e for e in entities if e.path not in stream.sent]
    if not entities:
        return
    for e in entities:
        if e.path not in stream.styled:
            rec.log(e.path, rr.SeriesLines(names=list(e.names), colors=_rgba(e.colors), widths=list(e.widths),
                                           aggregation_policy="MinMax"), static=True)
            stream.styled.add(e.path)
    t_ns = _nanos(t)
    gap_ns = _gap_nanos(gaps)
    gap_at = np.searchsorted(t_ns, gap_ns)  # each break goes in before this sample
    for a in range(0, t_ns.size, CHUNK_ROWS):
        b = min(t_ns.size, a + CHUNK_ROWS)
        inside = gap_ns[(gap_at >= a) & (gap_at < b)]
        for e in entities:
            times, lengths, values = series_rows(t_ns[a:b], [c(a, b) for c in e.columns], inside)
            scalars = rr.Scalars.columns(scalars=values)
            if lengths is not None:
                scalars = scalars.partition(lengths)
            elif len(e.columns) > 1:
                scalars = scalars.partition(np.full(times.size, len(e.columns), np.int32))
            rec.send_columns(e.path, indexes=[rr.TimeColumn(TIMELINE, duration=times.view("timedelta64[ns]"))],
                             columns=scalars)
        if (a // CHUNK_ROWS) % _FLUSH_EVERY == _FLUSH_EVERY - 1:
            _flush(rec, stream)  # bounds what waits in memory: 0.17 GB instead of 0.64 GB for a day
    stream.sent.update(e.path for e in entities)


def _measured(log: "Log", speed: np.ndarray | None = None) -> list[_Series]:
    """The log's surface (and downhole) channels."""
    out = []
    if speed is not None or "surface_speed" in log:
        name = "surface speed" if "surface_speed" in log else "surface speed (from the angle)"
        out.append(_Series(SPEED_SURFACE, (_col(speed if speed is not None else log["surface_speed"]),),
                           (name,), (_GREY,), (1.0,)))
    if "downhole_speed" in log:
        out.append(_Series(SPEED_DOWNHOLE, (_col(log["downhole_speed"]),), ("downhole speed (measured)",),
                           (_CYAN,), (1.0,)))
    if "surface_torque" in log:
        out.append(_Series(TORQUE_SURFACE, (_col(log["surface_torque"]),), ("surface torque",), (_GREY,), (1.0,)))
    if "surface_angle" in log:
        out.append(_Series(ANGLE_SURFACE, (_col(log["surface_angle"]),), ("surface angle",), (_GREY,), (1.0,)))
    return out


def truth_path(role: str) -> str:
    """Entity of a ``truth_*`` channel: ``truth/<group by unit>/<name>``."""
    unit = ROLES.get(role, ("",))[0]
    return f"truth/{TRUTH_GROUPS.get(unit, 'other')}/{role[len(TRUTH_PREFIX):]}"


def _truth(log: "Log") -> list[_Series]:
    return [_Series(truth_path(role), (_col(log[role]),), (f"{role[len(TRUTH_PREFIX):].replace('_', ' ')} (truth)",),
                    (_TRUTH,), (1.0,))
            for role in log.truth_roles]


# --------------------------------------------------------------------------- analysis

def log_analysis(rec: "rr.RecordingStream | None", analysis: "Analysis", doc: dict[str, Any]) -> None:
    """Send an analysis: surface channels, estimates with ±2σ bands, the causal filter's
    bit speed, ground truth (simulated logs), window severities, events and gaps, the
    summary's headline figures, and the default blueprint.

    Parameters
    ----------
    rec : rerun.RecordingStream or None
        From :func:`open_stream` (``None`` does nothing).
    analysis : drillscope.analysis.Analysis
    doc : dict
        ``drillscope.analysis.summary(analysis)``.
    """
    if rec is None:
        return
    import rerun as rr

    stream = _stream(rec)
    log, est = analysis.log, analysis.estimates
    t = est["time_s"]
    bit, bit_std = est["bit_speed"], est["bit_speed_std"]
    fr, fr_std = est["friction_torque"], est["friction_torque_std"]
    entities = [
        *_measured(log, est["surface_speed"]),
        _Series(SPEED_BIT, (_col(bit), _band(bit, bit_std, -2.0), _band(bit, bit_std, 2.0), _col(est["bit_speed_filtered"])),
                ("bit speed (estimate)", "bit speed −2σ", "bit speed +2σ", "bit speed (causal filter)"),
                (_BLUE, _PALE_BLUE, _PALE_BLUE, _ORANGE), (1.5, 0.75, 0.75, 1.0)),
        _Series(TORQUE_FRICTION, (_col(fr), _band(fr, fr_std, -2.0), _band(fr, fr_std, 2.0)),
                ("bit-rock torque (estimate)", "bit-rock torque −2σ", "bit-rock torque +2σ"),
                (_RED, _PALE_RED, _PALE_RED), (1.5, 0.75, 0.75)),
        *_truth(log),
    ]
    _send_series(rec, stream, t, log.gaps, entities)
    for plot, arrays in (("speed", (est["surface_speed"], bit)), ("torque", (est["surface_torque"], fr))):
        span = plot_range(arrays)
        if span is not None:
            stream.ranges.setdefault(plot, span)
    _log_severity(rec, stream, doc, float(t[0]), float(t[-1]))
    _log_events(rec, stream, doc)
    _send_start_time(rec, log.start_time)
    overall = doc.get("overall") or {}
    rec.send_property("drillscope", rr.AnyValues(
        source=doc.get("source", {}).get("path") or log.source, samples=doc.get("samples"),
        duration_s=doc.get("duration_s"), severity=overall.get("severity"), worst=overall.get("worst"),
        ssi=overall.get("ssi"), period_s=doc.get("period_s"), natural_period_s=doc.get("natural_period_s"),
        drillscope_version=doc.get("drillscope_version")))
    rec.send_blueprint(_blueprint(stream), make_active=True, make_default=True)


def _log_severity(rec: "rr.RecordingStream", stream: _Stream, doc: dict[str, Any], t0: float, t1: float) -> None:
    import rerun as rr

    windows = doc.get("windows") or []
    if not windows or SEVERITY_CLASS in stream.sent:
        return
    labels = [w["severity"] for w in windows]
    known = list(LABEL_COLORS)
    rec.log(SEVERITY_CLASS, rr.StateConfiguration(values=known, colors=_rgba([LABEL_COLORS[k] for k in known])), static=True)
    # each window's label from its start; the timeline ends (a reset) at the last window's end
    starts = _nanos([w["t_start"] for w in windows] + [windows[-1]["t_end"]])
    rec.send_columns(SEVERITY_CLASS, indexes=[rr.TimeColumn(TIMELINE, duration=starts.view("timedelta64[ns]"))],
                     columns=rr.StateChange.columns(state=[*labels, ""]))
    # the swing index as a step line, one colour per class; unclassified windows are breaks
    ssi = [w.get("ssi") for w in windows]
    ssi.append(ssi[-1])  # holds the last window's value to its end
    colors = [LABEL_COLORS.get(s, _GREY) for s in labels] + [LABEL_COLORS.get(labels[-1], _GREY)]
    lengths = np.array([0 if v is None else 1 for v in ssi], dtype=np.int32)
    if lengths.any():
        rec.log(SEVERITY_SSI, rr.SeriesLines(names=["SSI"], widths=[2.0], interpolation_mode="StepAfter"),
                static=True)
        values = np.array([v for v in ssi if v is not None], dtype=np.float64)
        rec.send_columns(SEVERITY_SSI, indexes=[rr.TimeColumn(TIMELINE, duration=starts.view("timedelta64[ns]"))],
                         columns=[*rr.Scalars.columns(scalars=values).partition(lengths),
                                  *rr.SeriesLines.columns(colors=_rgba(colors))])
        stream.sent.add(SEVERITY_SSI)
    thresholds = (doc.get("detector") or {}).get("thresholds") or {}
    if thresholds:
        names = list(thresholds)
        rec.log(SEVERITY_THRESHOLDS, rr.SeriesLines(names=[f"{n} ≥ {thresholds[n]:g}" for n in names],
                                                    colors=_rgba([LABEL_COLORS.get(n, _GREY) for n in names]),
                                                    widths=[0.5] * len(names)), static=True)
        ends = _nanos([t0, t1])
        rec.send_columns(SEVERITY_THRESHOLDS, indexes=[rr.TimeColumn(TIMELINE, duration=ends.view("timedelta64[ns]"))],
                         columns=rr.Scalars.columns(scalars=np.tile([float(thresholds[n]) for n in names], 2)
                                                    ).partition([len(names)] * 2))
        stream.sent.add(SEVERITY_THRESHOLDS)
    stream.sent.add(SEVERITY_CLASS)


def _fmt(value: float | None, unit: str) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.2f} {unit}"


def _log_events(rec: "rr.RecordingStream", stream: _Stream, doc: dict[str, Any]) -> None:
    import rerun as rr

    events = doc.get("events") or []
    if events and EVENTS not in stream.sent:
        text = [f"stick-slip {e['t_start']:.1f}–{e['t_end']:.1f} s: worst {e['worst']}, period "
                f"{_fmt(e.get('period_s'), 's')}, {e['windows']} windows" for e in events]
        rec.send_columns(EVENTS, indexes=[rr.TimeColumn(TIMELINE, duration=_nanos([e["t_start"] for e in events])
                                                        .view("timedelta64[ns]"))],
                         columns=rr.TextLog.columns(text=text,
                                                    level=["ERROR" if e["worst"] == "critical" else "WARN" for e in events],
                                                    color=_rgba([LABEL_COLORS.get(e["worst"], _GREY) for e in events])))
        stream.sent.add(EVENTS)
    gaps = doc.get("gaps") or []
    if gaps and GAPS not in stream.sent:
        rec.send_columns(GAPS, indexes=[rr.TimeColumn(TIMELINE, duration=_nanos([g[0] for g in gaps])
                                                      .view("timedelta64[ns]"))],
                         columns=rr.TextLog.columns(text=[f"gap: no samples from {a:.2f} to {b:.2f} s ({b - a:.2f} s)"
                                                          for a, b in gaps], level=["INFO"] * len(gaps)))
        stream.sent.add(GAPS)


def _send_start_time(rec: "rr.RecordingStream", start: datetime | None) -> None:
    if start is None:
        return
    if start.tzinfo is None:  # the readers take time stamps without an offset as UTC
        start = start.replace(tzinfo=timezone.utc)
    delta = start - datetime(1970, 1, 1, tzinfo=timezone.utc)
    rec.send_recording_start_time_nanos((delta.days * 86_400 + delta.seconds) * 1_000_000_000
                                        + delta.microseconds * 1000)


# --------------------------------------------------------------------------- simulation

def log_simulation(rec: "rr.RecordingStream | None", sim: "Simulation") -> None:
    """Send a simulation: its log's surface channels and ground truth (shared with
    :func:`log_analysis` of the same log, sent once), the collar centre at each sample
    and its whole path inside the wall-contact circle of radius ``Rh − R``, the
    scenario, and the default blueprint.

    Parameters
    ----------
    rec : rerun.RecordingStream or None
        From :func:`open_stream` (``None`` does nothing).
    sim : drillscope.simulate.Simulation
    """
    if rec is None:
        return
    import rerun as rr

    stream = _stream(rec)
    log = sim.log()
    _send_series(rec, stream, log.time, log.gaps, [*_measured(log), *_truth(log)])
    if COLLAR_CENTRE not in stream.sent:
        _log_collar(rec, log.time, sim.trajectory.states[:, 8], sim.trajectory.states[:, 9],
                    float(sim.scenario.string.clearance))
        stream.sent.update((COLLAR_WALL, COLLAR_PATH, COLLAR_CENTRE))
    sc = sim.scenario
    rec.send_property("simulation", rr.AnyValues(
        scenario=sc.name, controller=type(sc.controller).__name__, duration_s=float(sc.duration),
        output_rate_hz=float(sc.output_rate), seed=int(sc.seed), R_m=float(sc.string.R), Rh_m=float(sc.string.Rh)))
    rec.send_blueprint(_blueprint(stream), make_active=True, make_default=True)


def wall_circle(radius: float, points: int = 361) -> np.ndarray:
    """A closed polyline of ``points`` points on the circle of ``radius`` [m] about the
    hole axis, shape (points, 2)."""
    phi = np.linspace(0.0, 2.0 * np.pi, points)
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


def _log_collar(rec: "rr.RecordingStream", t: np.ndarray, x: np.ndarray, y: np.ndarray, clearance: float) -> None:
    import rerun as rr

    rec.log(COLLAR_WALL, rr.LineStrips2D([wall_circle(clearance)], colors=_rgba([_GREY]), radii=[clearance * 0.004],
                                         labels=[f"wall contact: clearance Rh − R = {clearance:g} m"]), static=True)
    step = max(1, x.size // _PATH_POINTS)
    rec.log(COLLAR_PATH, rr.LineStrips2D([np.column_stack([x[::step], y[::step]])], colors=_rgba([_PALE_BLUE]),
                                         radii=[clearance * 0.002]), static=True)
    rec.log(COLLAR_CENTRE, rr.Points2D.from_fields(radii=[clearance * 0.03], colors=_rgba([_RED])), static=True)
    t_ns = _nanos(t)
    for a in range(0, t_ns.size, CHUNK_ROWS):
        b = min(t_ns.size, a + CHUNK_ROWS)
        rec.send_columns(COLLAR_CENTRE, indexes=[rr.TimeColumn(TIMELINE, duration=t_ns[a:b].view("timedelta64[ns]"))],
                         columns=rr.Points2D.columns(positions=np.column_stack([x[a:b], y[a:b]])))


# --------------------------------------------------------------------------- blueprint

def _has(sent: set[str], prefix: str) -> bool:
    return any(p == prefix or p.startswith(prefix + "/") for p in sent)


def plot_range(arrays: Sequence[np.ndarray], share: float = 0.005, margin: float = 0.1) -> tuple[float, float] | None:
    """Initial y range of a plot: from the ``share`` to the ``1 − share`` quantile of the
    finite values (of at most a million, evenly spaced), widened by ``margin`` of the span
    on each side; ``None`` without a span. The ±2σ bands are left out by the caller: at
    the filter's start-up they are wide and would squash the rest."""
    parts = [np.asarray(a, dtype=np.float64)[:: max(1, np.size(a) // 1_000_000)] for a in arrays]
    values = np.concatenate(parts) if parts else np.empty(0)
    values = values[np.isfinite(values)]
    if values.size < 2:
        return None
    lo, hi = np.quantile(values, [share, 1.0 - share])
    if not hi > lo:
        return None
    pad = margin * (hi - lo)
    return float(lo - pad), float(hi + pad)


def _blueprint(stream: _Stream) -> "rrb.Blueprint":
    """The default layout for what was sent."""
    import rerun.blueprint as rrb

    sent = stream.sent
    link = rrb.TimeAxis(link="LinkToGlobal")

    def series(name: str, contents: list[str], plot: str = "") -> rrb.TimeSeriesView:
        span = stream.ranges.get(plot)
        return rrb.TimeSeriesView(name=name, origin="/", contents=contents, axis_x=link,
                                  axis_y=rrb.ScalarAxis(range=span) if span else None)

    def extra(path: str) -> list[str]:
        return [f"+ /{path}"] if path in sent else []

    rows: list[Any] = []
    shares: list[float] = []
    if _has(sent, "speed"):
        rows.append(series("Speed [rad/s]", ["+ /speed/**", *extra(truth_path("truth_bit_speed"))], "speed"))
        shares.append(3)
    if _has(sent, "torque"):
        rows.append(series("Torque [N·m]", ["+ /torque/**", *extra(truth_path("truth_bit_torque"))], "torque"))
        shares.append(3)
    if SEVERITY_CLASS in sent:
        rows.append(rrb.StateTimelineView(name="Severity", origin="/", contents=[f"+ /{SEVERITY_CLASS}"],
                                          time_view=link))
        shares.append(1)
    tabs: list[Any] = []
    if SEVERITY_SSI in sent:
        tabs.append(series("Swing index SSI", [f"+ /{SEVERITY_SSI}", *extra(SEVERITY_THRESHOLDS)]))
    if ANGLE_SURFACE in sent:
        tabs.append(series("Surface angle [rad]", [f"+ /{ANGLE_SURFACE}"]))
    units = {group: unit for unit, group in TRUTH_GROUPS.items()}
    for group in ("speed", "torque", "angle", "position", "force", "other"):
        if _has(sent, f"truth/{group}"):
            tabs.append(series(f"Truth: {group} [{units.get(group, '-')}]", [f"+ /truth/{group}/**"]))
    bottom: list[Any] = []
    if tabs:
        bottom.append(rrb.Tabs(*tabs, name="Details"))
    if _has(sent, "events"):
        bottom.append(rrb.TextLogView(name="Events", origin="/", contents=["+ /events/**"]))
    if COLLAR_CENTRE in sent:
        bottom.append(rrb.Spatial2DView(name="Collar centre x, y [m] (y down)", origin="/collar"))
    if bottom:
        rows.append(rrb.Horizontal(*bottom))
        shares.append(3)
    return rrb.Blueprint(rrb.Vertical(*rows, row_shares=shares), collapse_panels=False)
