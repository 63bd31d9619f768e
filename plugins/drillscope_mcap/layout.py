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

import numpy as np

from drillscope import qc
from drillscope.errors import FormatError
from drillscope.log import ROLES, TRUTH_PREFIX, Channel, Log
from drillscope.tomlio import shared_mode

from .scan import decompress, gather_float64, iter_chunks, scan_messages

__all__ = ["SURFACE_TOPIC", "TRUTH_TOPIC", "write_layout", "read_layout", "read_metadata", "is_drillscope_layout", "LAYOUT"]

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


def read_layout(path: Path, meta: dict[str, str], policy: str = "strict", version: str = "") -> Log:
    """Bulk-read a recording in drillscope's layout (``meta`` from :func:`read_metadata`);
    damaged chunks are skipped and counted."""
    warnings: list[str] = []
    units = _meta_json(meta, "units", {}, warnings)
    fields: dict[int, list[str]] = {}  # channel id -> roles
    topic_of: dict[int, str] = {}
    schema_fields: dict[int, list[str]] = {}
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {SURFACE_TOPIC: [], TRUTH_TOPIC: []}
    chunks = bad = 0
    with open(path, "rb") as handle:
        size = path.stat().st_size
        view = mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
        try:
            for item in iter_chunks(view):
                if item[0] == "truncated":
                    warnings.append(f"mcap: the file is damaged after {chunks} chunks (a record is cut at byte "
                                    f"{item[1]}); the rest of {size - item[1]} bytes is lost")
                    break
                compression, raw, usize, crc = item
                chunks += 1
                try:
                    data = decompress(compression, raw, usize)
                except Exception:
                    bad += 1
                    continue
                if crc and zlib.crc32(data) != crc:
                    bad += 1
                    continue
                channel, log_time, start, msize, schemas, chans, buf, _ = scan_messages(data)
                for sid, _name, _enc, text in schemas:
                    schema_fields[sid] = [ln.split()[1] for ln in text.decode(errors="replace").splitlines()
                                          if len(ln.split()) == 2]
                for cid, sid, topic, _enc in chans:
                    fields[cid], topic_of[cid] = schema_fields.get(sid, []), topic
                for cid, roles in fields.items():
                    pick = channel == cid
                    if not roles or not pick.any() or topic_of[cid] not in parts:
                        continue
                    width = 8 * len(roles)
                    if np.any(msize[pick] != 4 + width):
                        raise FormatError(f"{path}: topic {topic_of[cid]}: a message is not {4 + width} bytes; the "
                                          "file does not follow drillscope's layout, read it with a channel map.")
                    values = gather_float64(buf, start[pick] + 4, len(roles))
                    parts[topic_of[cid]].append((log_time[pick], values))
        except (struct.error, ValueError, IndexError) as exc:
            warnings.append(f"mcap: the file is damaged after {chunks} chunks ({type(exc).__name__}); the rest is lost")
        finally:
            if size:
                view.close()
    if bad:
        warnings.append(f"mcap: {bad} of {chunks} chunks failed their CRC or decompression and were skipped")
    if not parts[SURFACE_TOPIC]:
        raise FormatError(f"{path}: no complete {SURFACE_TOPIC} message could be read; the file is empty or damaged.")
    roles_of = {topic_of[c]: fields[c] for c in fields}
    t_ns = np.concatenate([p[0] for p in parts[SURFACE_TOPIC]])
    surface = np.concatenate([p[1] for p in parts[SURFACE_TOPIC]])
    order = np.argsort(t_ns, kind="stable")
    t_ns, surface = t_ns[order], surface[order]
    t = (t_ns - t_ns[0]) / 1e9
    keep, time_warnings = qc.clean_time(t, policy, str(path), np.arange(t.size) + 1)
    warnings.extend(time_warnings)
    channels: dict[str, Channel] = {}
    for k, role in enumerate(roles_of[SURFACE_TOPIC]):
        unit = units.get(role, ROLES.get(role, ("", ""))[0])
        channels[role] = Channel(np.ascontiguousarray(surface[keep, k]), unit, f"{SURFACE_TOPIC}.{role}", unit)
    if parts[TRUTH_TOPIC]:
        tt = np.concatenate([p[0] for p in parts[TRUTH_TOPIC]])
        truth = np.concatenate([p[1] for p in parts[TRUTH_TOPIC]])
        o = np.argsort(tt, kind="stable")
        tt, truth = tt[o], truth[o]
        same = tt.size == t_ns.size and np.array_equal(tt, t_ns)
        for k, role in enumerate(roles_of[TRUTH_TOPIC]):
            values = truth[:, k] if same else np.interp(t_ns, tt, truth[:, k], left=np.nan, right=np.nan)
            unit = units.get(role, ROLES.get(role, ("", ""))[0])
            channels[role] = Channel(np.ascontiguousarray(values[keep]), unit, f"{TRUTH_TOPIC}.{role}", unit)
    t = t[keep]
    for role, ch in channels.items():
        missing = int(np.isnan(ch.values).sum())
        if missing and not role.startswith(TRUTH_PREFIX):
            warnings.append(f"{role}: {missing} missing values")
    try:
        start_time = datetime.fromisoformat(meta["start_time"]) if meta.get("start_time") else None
    except ValueError:
        start_time = None
        warnings.append("mcap: the start time in drillscope's metadata is damaged and was ignored")
    history = _meta_json(meta, "history", [], warnings) + [
        f"read by mcap {version} (bulk path): {t.size} samples from {chunks} chunks of {path}"]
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
