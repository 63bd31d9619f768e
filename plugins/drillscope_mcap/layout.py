"""drillscope's own MCAP layout: writer and bulk reader (with chunk-level recovery)."""

from __future__ import annotations

import json
import mmap
import os
import struct
import tempfile
import zlib
from datetime import datetime
from pathlib import Path
from typing import Iterator

import numpy as np

from drillscope.io import (
    CHUNK_ROWS,
    ROLES,
    TRUTH_PREFIX,
    Channel,
    Chunk,
    ChunkedLog,
    FormatError,
    Log,
    qc,
    role_unit,
    shared_mode,
)

from .scan import MAX_CHUNK_BYTES, ChunkRefused, decompress, gather_float64, iter_chunks, scan_messages

__all__ = ["SURFACE_TOPIC", "TRUTH_TOPIC", "write_layout", "read_layout", "read_metadata", "is_drillscope_layout",
           "LAYOUT", "layout_chunks"]

LAYOUT = "drillscope/1"
SURFACE_TOPIC = "/drillscope/surface"
TRUTH_TOPIC = "/drillscope/truth"
_SCHEMAS = {SURFACE_TOPIC: "drillscope_msgs/msg/Surface", TRUTH_TOPIC: "drillscope_msgs/msg/Truth"}
_CDR_LE = b"\x00\x01\x00\x00"


def _groups(log: Log) -> dict[str, list[str]]:
    roles = list(log.channels)
    return {SURFACE_TOPIC: [r for r in roles if not r.startswith(TRUTH_PREFIX)],
            TRUTH_TOPIC: [r for r in roles if r.startswith(TRUTH_PREFIX)]}


def write_layout(log: Log, path: Path, chunk_size: int = 1 << 20) -> None:
    """Write ``log`` in drillscope's MCAP layout through a temporary file (atomic)."""
    from mcap.writer import CompressionType, Writer

    start_ns = int(log.start_time.timestamp() * 1e9) if log.start_time else 0
    times = start_ns + np.round(log.time * 1e9).astype(np.int64)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            writer = Writer(handle, chunk_size=chunk_size, compression=CompressionType.ZSTD)
            writer.start(profile="ros2", library="drillscope")
            writer.add_metadata("drillscope", {
                "layout": LAYOUT,
                "units": json.dumps({r: ch.unit for r, ch in log.channels.items()}),
                "source": log.source,
                "reader": log.reader,
                "start_time": log.start_time.isoformat() if log.start_time else "",
                "history": json.dumps(log.history),
                "warnings": json.dumps(log.warnings),
            })
            streams = []
            for topic, roles in _groups(log).items():
                if not roles:
                    continue
                text = "".join(f"float64 {r}\n" for r in roles)
                sid = writer.register_schema(_SCHEMAS[topic], "ros2msg", text.encode())
                cid = writer.register_channel(topic, "cdr", sid)
                rows = np.ascontiguousarray(np.column_stack([log.channels[r].values for r in roles]), dtype="<f8")
                streams.append((cid, rows.tobytes(), 8 * len(roles)))
            # samples interleaved in time order, so that a cut file loses only its tail
            for i, t in enumerate(times.tolist()):
                for cid, payload, width in streams:
                    writer.add_message(cid, t, _CDR_LE + payload[i * width:(i + 1) * width], t, sequence=i)
            writer.finish()
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, shared_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_metadata(path: Path) -> dict[str, str] | None:
    """drillscope's metadata record, read from the summary (None when absent or unreadable)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as handle:
            for record in make_reader(handle).iter_metadata():
                if record.name == "drillscope":
                    return dict(record.metadata)
    except Exception:  # no summary (truncated file): fall back to a sequential scan
        return _metadata_sequential(path)
    return None


def _metadata_sequential(path: Path) -> dict[str, str] | None:
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    try:
        with open(path, "rb") as handle:
            for record in StreamReader(handle, emit_chunks=True).records:
                if isinstance(record, Metadata) and record.name == "drillscope":
                    return dict(record.metadata)
    except Exception:
        return None
    return None


def _meta_json(meta: dict[str, str], key: str, default, warnings: list[str]):  # type: ignore[no-untyped-def]
    try:
        value = json.loads(meta.get(key) or json.dumps(default))
    except ValueError:
        warnings.append(f"mcap: the drillscope metadata field {key!r} is damaged and was ignored")
        return default
    return value if isinstance(value, type(default)) else default


def is_drillscope_layout(meta: dict[str, str] | None) -> bool:
    """Whether metadata from :func:`read_metadata` marks drillscope's own layout."""
    return bool(meta and meta.get("layout") == LAYOUT)


class _Scan:
    """What a pass over a recording found besides the messages: chunk counts, each topic's
    roles, and the damage met. Under the ``strict`` policy a chunk refused as a
    decompression bomb is an error; under ``lenient`` it is skipped and counted."""

    def __init__(self, policy: str = "strict") -> None:
        self.policy = policy
        self.chunks = self.bad = self.refused = self.cut = 0
        self.roles: dict[str, list[str]] = {}
        self.warnings: list[str] = []

    def refuse(self, path: Path, exc: ChunkRefused) -> None:
        """Count chunk :attr:`chunks` refused for ``exc`` (raise under ``strict``)."""
        if self.policy == "strict":
            raise FormatError(f"{path}: chunk {self.chunks} {exc}, so it was refused as a possible decompression "
                              f"bomb (at most {MAX_CHUNK_BYTES >> 20} MiB a chunk); read with policy lenient to "
                              "skip such chunks and keep the rest.") from None
        self.refused += 1

    def damage(self) -> list[str]:
        extra = [f"mcap: {self.bad} of {self.chunks} chunks failed their CRC or decompression and were skipped"]
        bomb = [f"mcap: {self.refused} of {self.chunks} chunks inflate past their declared size or "
                f"{MAX_CHUNK_BYTES >> 20} MiB and were refused (possible decompression bombs)"]
        cut = [f"mcap: {self.cut} of {self.chunks} chunks hold a record whose length runs past the chunk (or a "
               "message too short for its fields); the records from there to the chunk's end were skipped"]
        return self.warnings + (extra if self.bad else []) + (bomb if self.refused else []) + (cut if self.cut else [])


def _messages(path: Path, scan: _Scan) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """``(topic, log times [ns], values (k, roles))`` for each topic of each whole chunk of
    a recording in drillscope's layout, in file order; damaged chunks are skipped and
    counted in ``scan``."""
    fields: dict[int, list[str]] = {}  # channel id -> roles
    topic_of: dict[int, str] = {}
    schema_fields: dict[int, list[str]] = {}
    with open(path, "rb") as handle:
        size = path.stat().st_size
        view = mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
        try:
            for item in iter_chunks(view):
                if item[0] == "truncated":
                    scan.warnings.append(f"mcap: the file is damaged after {scan.chunks} chunks (a record is cut at "
                                         f"byte {item[1]}); the rest of {size - item[1]} bytes is lost")
                    break
                compression, raw, usize, crc = item
                scan.chunks += 1
                try:
                    data = decompress(compression, raw, usize)
                except ChunkRefused as exc:
                    scan.refuse(path, exc)
                    continue
                except Exception:
                    scan.bad += 1
                    continue
                if crc and zlib.crc32(data) != crc:
                    scan.bad += 1
                    continue
                try:
                    channel, log_time, start, msize, schemas, chans, buf, end = scan_messages(data)
                except (struct.error, ValueError, IndexError):  # a schema or channel record that does not parse
                    scan.bad += 1
                    continue
                scan.cut += end < len(data)
                for sid, _name, _enc, text in schemas:
                    schema_fields[sid] = [ln.split()[1] for ln in text.decode(errors="replace").splitlines()
                                          if len(ln.split()) == 2]
                for cid, sid, topic, _enc in chans:
                    fields[cid], topic_of[cid] = schema_fields.get(sid, []), topic
                for cid, roles in fields.items():
                    pick = channel == cid
                    if not roles or not pick.any() or topic_of[cid] not in (SURFACE_TOPIC, TRUTH_TOPIC):
                        continue
                    width = 8 * len(roles)
                    if np.any(msize[pick] != 4 + width):
                        raise FormatError(f"{path}: topic {topic_of[cid]}: a message is not {4 + width} bytes; the "
                                          "file does not follow drillscope's layout, read it with a channel map.")
                    scan.roles[topic_of[cid]] = roles
                    yield topic_of[cid], log_time[pick], gather_float64(buf, start[pick] + 4, len(roles))
        except FormatError:  # a ValueError too, but drillscope's own sentence
            raise
        except (struct.error, ValueError, IndexError) as exc:
            scan.warnings.append(f"mcap: the file is damaged after {scan.chunks} chunks ({type(exc).__name__}); "
                                 "the rest is lost")
        finally:
            if size:
                view.close()


def _sorted(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    t = np.concatenate([p[0] for p in parts])
    v = np.concatenate([p[1] for p in parts])
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def _truth_on(t_ns: np.ndarray, parts: list[tuple[np.ndarray, np.ndarray]], count: int) -> np.ndarray:
    """Truth values at the surface times ``t_ns`` (interpolated where their times differ),
    shape (len(t_ns), count); NaN without truth messages."""
    if not parts:
        return np.full((t_ns.size, count), np.nan)
    tt, truth = _sorted(parts)
    if tt.size == t_ns.size and np.array_equal(tt, t_ns):
        return truth
    return np.column_stack([np.interp(t_ns, tt, truth[:, k], left=np.nan, right=np.nan) for k in range(count)])


def _checked_units(units: dict, warnings: list[str]) -> dict[str, str]:
    """The metadata's units that may be believed: drillscope's layout holds every role in
    its SI unit (:func:`drillscope.io.log.role_unit`), so another unit for a known role, a unit
    that is not text, or one of more than 32 characters (or with control characters) for
    another channel is dropped with a warning and the role's SI unit used."""
    out: dict[str, str] = {}
    for role, unit in units.items():
        expected = role_unit(role, unit if isinstance(unit, str) else None) if role in ROLES else None
        if isinstance(unit, str) and (unit == expected or (expected is None and len(unit) <= 32
                                                          and unit.isprintable())):
            out[role] = unit
        else:
            shown = repr(unit)[:40]
            warnings.append(f"mcap: the drillscope metadata gives {role!r} the unit {shown}, where the layout "
                            f"holds {expected or 'a short unit name'}; the unit was ignored")
    return out


def _unit(units: dict[str, str], role: str) -> str:
    """A role's unit: from drillscope's metadata, else the role's SI unit."""
    return units.get(role, ROLES.get(role, ("", ""))[0])


def _start_time(meta: dict[str, str], warnings: list[str]) -> datetime | None:
    try:
        return datetime.fromisoformat(meta["start_time"]) if meta.get("start_time") else None
    except ValueError:
        warnings.append("mcap: the start time in drillscope's metadata is damaged and was ignored")
        return None


def _missing_warnings(missing: dict[str, int]) -> list[str]:
    return [f"{role}: {n} missing values" for role, n in missing.items() if n and not role.startswith(TRUTH_PREFIX)]


def layout_chunks(path: Path, meta: dict[str, str], policy: str = "strict", version: str = "",
                  rows: int = CHUNK_ROWS) -> ChunkedLog:
    """:func:`read_layout` in pieces of at least ``rows`` messages (drillscope.io.chunks). The
    messages of each piece are put in time order; pieces must follow each other in time (a
    message older than the piece before it is a backward time step, where the whole-file
    reader sorts it in)."""
    head: list[str] = []
    units = _checked_units(_meta_json(meta, "units", {}, head), head)
    first = _Scan(policy)
    for topic, _t, _v in _messages(path, first):  # the roles, from the first chunks that hold them
        if SURFACE_TOPIC in first.roles and (TRUTH_TOPIC in first.roles or first.chunks > 2):
            break
    if SURFACE_TOPIC not in first.roles:
        raise FormatError(f"{path}: no complete {SURFACE_TOPIC} message could be read; the file is empty or damaged.")
    roles = {topic: first.roles.get(topic, []) for topic in (SURFACE_TOPIC, TRUTH_TOPIC)}
    channels = {role: Channel(np.empty(0), _unit(units, role), f"{topic}.{role}", _unit(units, role))
                for topic in (SURFACE_TOPIC, TRUTH_TOPIC) for role in roles[topic]}

    def pieces(log: ChunkedLog) -> Iterator[Chunk]:
        scan = _Scan(policy)
        order = qc.TimeOrder(policy, str(path))
        parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {SURFACE_TOPIC: [], TRUTH_TOPIC: []}
        missing = {role: 0 for role in channels}
        infinite = {role: 0 for role in channels}
        t0: list[int] = []
        seen = kept = 0

        def emit(final: bool = False) -> Chunk | None:
            nonlocal seen, kept
            t_ns, surface = _sorted(parts[SURFACE_TOPIC])
            parts[SURFACE_TOPIC] = []
            truth_parts = parts[TRUTH_TOPIC]
            if roles[TRUTH_TOPIC] and not final:  # hold back the samples whose truth is still to come
                tt, tv = _sorted(truth_parts) if truth_parts else (np.empty(0, np.int64), np.empty((0, 0)))
                n = int(np.searchsorted(t_ns, tt[-1], "right")) if tt.size else 0
                m = int(np.searchsorted(tt, t_ns[n - 1], "right")) if n else 0
                parts[SURFACE_TOPIC] = [(t_ns[n:], surface[n:])] if n < t_ns.size else []
                parts[TRUTH_TOPIC] = [(tt[m:], tv[m:])] if m < tt.size else []
                t_ns, surface, truth_parts = t_ns[:n], surface[:n], [(tt[:m], tv[:m])] if m else []
                if not n:
                    return None
            else:
                parts[TRUTH_TOPIC] = []
            truth = _truth_on(t_ns, truth_parts, len(roles[TRUTH_TOPIC]))
            if not t0:
                t0.append(int(t_ns[0]))
            t = (t_ns - t0[0]) / 1e9
            keep = order.add(t, np.arange(seen, seen + t.size) + 1)
            seen += t.size
            kept += int(keep.sum())
            values = {role: np.ascontiguousarray(surface[keep, k]) for k, role in enumerate(roles[SURFACE_TOPIC])}
            values.update({role: np.ascontiguousarray(truth[keep, k]) for k, role in enumerate(roles[TRUTH_TOPIC])})
            for role, v in values.items():
                infinite[role] += qc.mask_non_finite(v) if not role.startswith(TRUTH_PREFIX) else 0
                missing[role] += int(np.isnan(v).sum())
            return Chunk(t[keep], values) if keep.any() else None

        pending = current = 0
        for topic, t_ns, values in _messages(path, scan):
            if scan.roles.get(topic) != roles[topic]:
                raise FormatError(f"{path}: topic {topic} changes its fields part way; analyze with --chunk off.")
            if scan.chunks != current and pending >= rows:  # a piece ends with a whole MCAP chunk
                pending = 0
                if (chunk := emit()) is not None:
                    yield chunk
            current = scan.chunks
            parts[topic].append((t_ns, values))
            pending += t_ns.size if topic == SURFACE_TOPIC else 0
        if parts[SURFACE_TOPIC] and (chunk := emit(final=True)) is not None:
            yield chunk
        if not kept:
            raise FormatError(f"{path}: no complete {SURFACE_TOPIC} message could be read; the file is empty or "
                              "damaged.")
        warnings = head + scan.damage() + order.warnings() + [w for role, n in infinite.items()
                                                               for w in qc.non_finite_warning(role, n)]
        warnings += _missing_warnings(missing)
        log.start_time = _start_time(meta, warnings)
        # the file's name, not its path: the history (in summary.json) is the same in every folder
        log.history = _meta_json(meta, "history", [], warnings) + [
            f"read by mcap {version} (bulk path): {kept} samples from {scan.chunks} chunks of {Path(path).name}, "
            f"in pieces of about {rows} messages"]
        log.warnings = _meta_json(meta, "warnings", [], warnings) + warnings

    return ChunkedLog(channels, pieces, source=str(path), reader="mcap", start_time=_start_time(meta, []),
                      metadata={"mcap_layout": LAYOUT})


def read_layout(path: Path, meta: dict[str, str], policy: str = "strict", version: str = "") -> Log:
    """Bulk-read a recording in drillscope's layout (``meta`` from :func:`read_metadata`);
    damaged chunks are skipped and counted."""
    warnings: list[str] = []
    units = _checked_units(_meta_json(meta, "units", {}, warnings), warnings)
    scan = _Scan(policy)
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {SURFACE_TOPIC: [], TRUTH_TOPIC: []}
    for topic, t_ns, values in _messages(path, scan):
        parts[topic].append((t_ns, values))
    warnings.extend(scan.damage())
    chunks = scan.chunks
    if not parts[SURFACE_TOPIC]:
        raise FormatError(f"{path}: no complete {SURFACE_TOPIC} message could be read; the file is empty or damaged.")
    roles_of = scan.roles
    t_ns, surface = _sorted(parts[SURFACE_TOPIC])
    t = (t_ns - t_ns[0]) / 1e9
    keep, time_warnings = qc.clean_time(t, policy, str(path), np.arange(t.size) + 1)
    warnings.extend(time_warnings)
    channels: dict[str, Channel] = {}
    for k, role in enumerate(roles_of[SURFACE_TOPIC]):
        unit = _unit(units, role)
        channels[role] = Channel(np.ascontiguousarray(surface[keep, k]), unit, f"{SURFACE_TOPIC}.{role}", unit)
    if parts[TRUTH_TOPIC]:
        truth = _truth_on(t_ns, parts[TRUTH_TOPIC], len(roles_of[TRUTH_TOPIC]))
        for k, role in enumerate(roles_of[TRUTH_TOPIC]):
            unit = _unit(units, role)
            channels[role] = Channel(np.ascontiguousarray(truth[keep, k]), unit, f"{TRUTH_TOPIC}.{role}", unit)
    t = t[keep]
    warnings.extend(_missing_warnings({role: int(np.isnan(ch.values).sum()) for role, ch in channels.items()}))
    start_time = _start_time(meta, warnings)
    history = _meta_json(meta, "history", [], warnings) + [  # the file's name: the same in every folder
        f"read by mcap {version} (bulk path): {t.size} samples from {chunks} chunks of {Path(path).name}"]
    return qc.finish(Log(
        time=t,
        channels=channels,
        start_time=start_time,
        source=str(path),
        reader="mcap",
        warnings=_meta_json(meta, "warnings", [], warnings) + warnings,
        history=history,
        metadata={"mcap_layout": LAYOUT},
    ))
