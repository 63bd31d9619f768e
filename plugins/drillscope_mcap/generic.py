"""Reading other MCAP recordings through mcap's decoders and a channel map.

Columns of the channel map are ``/topic.field.path[index]`` (e.g.
``/top_drive/joint_states.velocity[0]``, ``/top_drive/torque.data``). Message encodings:
``json`` (schema ``jsonschema``), ``cdr`` (ROS 2, schema ``ros2msg``) and ``protobuf``.

Time: each message's log time, or with ``--map time=header`` its ``header.stamp``
(``sec`` + ``nanosec``), which then every mapped topic must have. Alignment rule: the time base is the
surface-speed topic's
message times; every other channel is interpolated linearly onto it, and set missing where
the nearest samples of its own topic are more than three of that topic's median steps apart
(a gap is never bridged). The count of such missing samples is in the warnings.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path
from typing import Any, Callable

import numpy as np

from drillscope.io import Channel, ChannelMap, ColumnSpec, FormatError, Log, qc, role_unit, si_factor

from .scan import MAX_CHUNK_BYTES, ChunkRefused, decompress, iter_chunks

__all__ = ["read_generic", "field_getter"]

_PATH = re.compile(r"^(/[^.\s]*)\.(.+)$")
_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def field_getter(path: str) -> Callable[[Any], Any]:
    """A function that takes ``field.sub[2].x`` out of a decoded message (object or dict)."""
    steps: list[str | int] = [m.group(1) or int(m.group(2)) for m in _TOKEN.finditer(path)]

    def get(msg: Any) -> Any:
        for step in steps:
            if isinstance(step, int):
                msg = msg[step]
            elif isinstance(msg, dict):
                msg = msg[step]
            else:
                msg = getattr(msg, step)
        return msg

    return get


class _JsonDecoders:
    def decoder_for(self, message_encoding: str, schema: Any) -> Callable[[bytes], Any] | None:
        return json.loads if message_encoding == "json" else None


def _decoders() -> list[Any]:
    from mcap_protobuf.decoder import DecoderFactory as Protobuf
    from mcap_ros2.decoder import DecoderFactory as Ros2

    return [_JsonDecoders(), Ros2(), Protobuf()]


def _topics(path: Path) -> dict[str, str]:
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as handle:
            summary = make_reader(handle).get_summary()
    except Exception:
        return {}
    if summary is None:
        return {}
    return {ch.topic: (summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else ch.message_encoding)
            for ch in summary.channels.values()}


def _align(base: np.ndarray, t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, int]:
    if t.size == 0:
        return np.full(base.size, np.nan), base.size
    if t.size == 1:
        out = np.where(base == t[0], v[0], np.nan)
        return out, int(np.isnan(out).sum())
    out = np.interp(base, t, v, left=np.nan, right=np.nan)
    limit = qc.GAP_FACTOR * np.median(np.diff(t))
    j = np.clip(np.searchsorted(t, base), 1, t.size - 1)
    wide = (t[j] - t[j - 1]) > limit
    out[wide] = np.nan
    return out, int(np.isnan(out).sum())


_STAMP = field_getter("header.stamp")


def _header_time(decoded: Any) -> int | None:
    """``header.stamp`` in ns, or None for a message without a header."""
    try:
        stamp = _STAMP(decoded)
        sec, nsec = (stamp["sec"], stamp.get("nanosec", 0)) if isinstance(stamp, dict) else (stamp.sec, stamp.nanosec)
        return int(sec) * 1_000_000_000 + int(nsec)
    except (KeyError, AttributeError, TypeError, IndexError):
        return None


def _refuse_bombs(path: Path) -> None:
    """Decompress every whole chunk in bounded memory (:func:`drillscope_mcap.scan.decompress`)
    before mcap's reader, which trusts a chunk's sizes, decompresses it; a chunk that would
    inflate past its declared size or the ceiling is an error under either policy (mcap's
    reader cannot skip one chunk). Other damage is left for mcap's reader to report."""
    import mmap

    with open(path, "rb") as handle:
        if not path.stat().st_size:
            return
        with mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as view:
            for k, item in enumerate(iter_chunks(view)):
                if item[0] == "truncated":
                    return
                try:
                    decompress(item[0], item[1], item[2])
                except ChunkRefused as exc:
                    raise FormatError(f"{path}: chunk {k + 1} {exc}, so the recording was refused as a possible "
                                      f"decompression bomb (at most {MAX_CHUNK_BYTES >> 20} MiB a chunk); "
                                      "re-record it with smaller chunks.") from None
                except ValueError:
                    pass


def read_generic(path: Path, channel_map: ChannelMap, policy: str = "strict", version: str = "") -> Log:
    """Read the channels of ``channel_map`` from any MCAP recording."""
    from mcap.reader import make_reader

    topics = _topics(path)
    listing = ", ".join(f"{k} ({v})" for k, v in topics.items()) or "none readable"
    if not channel_map and not topics:
        raise FormatError(f"{path}: neither drillscope's layout nor a readable topic list was found (the file may be "
                          "damaged or truncated); map its channels with --map ROLE=/topic.field:UNIT.")
    for role in ("surface_speed", "surface_torque"):
        if role not in channel_map:
            raise FormatError(f"{path}: no channel for {role}; topics: {listing}; map it with "
                              f"--map {role}=/topic.field:UNIT.")
    time_spec = channel_map.get("time", ColumnSpec("log_time"))
    use_header = str(time_spec.column) == "header"
    if str(time_spec.column) not in ("log_time", "header"):
        raise FormatError(f"{path}: time must be mapped to log_time or header, not {time_spec.column!r}.")
    wanted: dict[str, list[tuple[str, Callable[[Any], Any], ColumnSpec]]] = {}
    for role, spec in channel_map.items():
        if role in ("time", "date"):
            continue
        m = _PATH.match(str(spec.column))
        if not m:
            raise FormatError(f"{path}: the map gives {role} as {spec.column!r}; write /topic.field (e.g. "
                              "/top_drive/joint_states.velocity[0]).")
        topic, field = m.groups()
        if topics and topic not in topics:
            raise FormatError(f"{path}: topic {topic} (for {role}) is not in the file; topics: {listing}.")
        wanted.setdefault(topic, []).append((role, field_getter(field), spec))
    warnings: list[str] = []
    try:
        _refuse_bombs(path)
    except (struct.error, OSError):  # damage mcap's reader reports in its own way below
        pass
    series: dict[str, tuple[list[float], list[float]]] = {role: ([], []) for t in wanted.values() for role, _, _ in t}
    try:
        with open(path, "rb") as handle:
            reader = make_reader(handle, decoder_factories=_decoders())
            for _schema, channel, message, decoded in reader.iter_decoded_messages(topics=list(wanted)):
                t_ns = _header_time(decoded) if use_header else message.log_time
                if t_ns is None:
                    raise FormatError(f"{path}: topic {channel.topic} has no header.stamp, so time=header cannot "
                                      "apply to it; map time=log_time, or map only topics with headers.")
                for role, get, _spec in wanted[channel.topic]:
                    try:
                        value = float(get(decoded))
                    except (KeyError, IndexError, AttributeError, TypeError, ValueError):
                        if policy == "strict":
                            raise FormatError(f"{path}: topic {channel.topic}, message at {message.log_time} ns: "
                                              f"the field for {role} is missing or not a number; check the field "
                                              "path, or read with policy lenient.") from None
                        value = float("nan")
                    series[role][0].append(t_ns)
                    series[role][1].append(value)
    except FormatError:
        raise
    except Exception as exc:
        if not any(s[0] for s in series.values()):
            raise FormatError(f"{path}: the recording cannot be decoded ({type(exc).__name__}: {exc}); check that it "
                              "is a complete MCAP file with json, ros2 or protobuf messages.") from None
        warnings.append(f"mcap: reading stopped early ({type(exc).__name__}); the messages after that are lost")
    base_ns = np.asarray(series["surface_speed"][0], dtype=np.int64)
    if base_ns.size == 0:
        raise FormatError(f"{path}: the surface_speed topic has no messages; check the channel map.")
    order = np.argsort(base_ns, kind="stable")
    base_ns = base_ns[order]
    t = (base_ns - base_ns[0]) / 1e9
    keep, time_warnings = qc.clean_time(t, policy, str(path), np.arange(t.size) + 1)
    warnings.extend(time_warnings)
    channels: dict[str, Channel] = {}
    for role, (times, values) in series.items():
        spec = channel_map[role]
        si = role_unit(role, spec.unit)
        unit = spec.unit or si
        if spec.unit is None:
            warnings.append(f"{role}: no unit given in the map; taken as {si}")
        factor = si_factor(unit, si, f"{path}: {spec.column}") * spec.scale
        tr = (np.asarray(times, dtype=np.int64) - base_ns[0]) / 1e9
        v = np.asarray(values, dtype=np.float64) * factor
        o = np.argsort(tr, kind="stable")
        if role == "surface_speed":
            aligned, missing = v[order], 0
        else:
            aligned, missing = _align(t, tr[o], v[o])
        if missing:
            warnings.append(f"{role}: {missing} samples missing after alignment on the surface-speed time base")
        channels[role] = Channel(aligned[keep], si, str(spec.column), unit, "none" if factor == 1 else f"× "
                                                                                                       f"{factor:.10g}")
    t = t[keep]
    return qc.finish(Log(
        time=t,
        channels=channels,
        source=str(path),
        reader="mcap",
        warnings=warnings,
        history=[f"read by mcap {version} (decoders): {t.size} samples, time from "
                 f"{'header stamps' if use_header else 'log time'}, aligned on {channel_map['surface_speed'].column}"],
    ))
