"""Crafted hostile MCAP files: valid records with hostile lengths, sizes, compression and CRCs.

Used by tests/test_hostile*.py and bench/hostile.py. Every file starts from a small good
recording in drillscope's layout (:func:`good_mcap`); the hostile chunk is put after its
first chunk (which holds the schema and channel records), the rest of the good chunks
follow, so that a reader that skips the hostile chunk keeps every other sample.
"""

from __future__ import annotations

import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np

from drillscope.io.log import Channel, Log
from drillscope_mcap.layout import write_layout

MAGIC = b"\x89MCAP0\r\n"
CHUNK, DATA_END, MESSAGE = 0x06, 0x0F, 0x05
#: Samples of the good recording, and its chunk size [bytes] (several chunks).
SAMPLES = 4000
CHUNK_BYTES = 1 << 15


def good_log(samples: int = SAMPLES) -> Log:
    """A 100 Hz log with a steady stick-slip-free speed and torque (SI units)."""
    t = np.arange(samples) * 0.01
    return Log(time=t, channels={"surface_speed": Channel(11 + np.sin(t), "rad/s", "s", "rad/s"),
                                 "surface_torque": Channel(3e4 + 1e3 * np.cos(t), "N·m", "t", "N·m")})


def good_mcap(samples: int = SAMPLES) -> bytes:
    """The bytes of a good recording in drillscope's layout, in chunks of :data:`CHUNK_BYTES`."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "good.mcap"
        write_layout(good_log(samples), path, chunk_size=CHUNK_BYTES)
        return path.read_bytes()


def records(data: bytes) -> list[tuple[int, int, int]]:
    """``(opcode, offset, length)`` of the top-level records of an MCAP file up to its data end."""
    out, p = [], len(MAGIC)
    while p + 9 <= len(data):
        op, (n,) = data[p], struct.unpack_from("<Q", data, p + 1)
        out.append((op, p, n))
        if op == DATA_END:
            break
        p += 9 + n
    return out


def record(op: int, body: bytes) -> bytes:
    """One MCAP record."""
    return bytes([op]) + struct.pack("<Q", len(body)) + body


def chunk(payload: bytes, compression: str, usize: int, crc: int | None = 0) -> bytes:
    """A chunk record around compressed ``payload`` that declares ``usize`` bytes and ``crc``."""
    name = compression.encode()
    body = (struct.pack("<QQQI", 0, 0, usize, crc or 0) + struct.pack("<I", len(name)) + name
            + struct.pack("<Q", len(payload)) + payload)
    return record(CHUNK, body)


def with_chunk(good: bytes, hostile: bytes) -> bytes:
    """``good`` with the record ``hostile`` after its first chunk; summary and footer are
    dropped (readers fall back to a sequential scan), a data-end record closes the file."""
    recs = records(good)
    chunks = [(p, n) for op, p, n in recs if op == CHUNK]
    first_end = chunks[0][0] + 9 + chunks[0][1]
    data_end = next(p for op, p, n in recs if op == DATA_END)
    return good[:first_end] + hostile + good[first_end:data_end] + record(DATA_END, struct.pack("<I", 0))


def zstd_zeros(size: int) -> bytes:
    """A zstd frame of ``size`` zero bytes that states its content size (about 30 000:1)."""
    import zstandard

    cctx = zstandard.ZstdCompressor(level=1, write_content_size=True)
    obj = cctx.compressobj(size=size)
    block = bytes(1 << 22)
    parts = [obj.compress(block[:min(len(block), size - p)]) for p in range(0, size, len(block))]
    return b"".join(parts) + obj.flush()


def lz4_zeros(size: int) -> bytes:
    """An lz4 frame of ``size`` zero bytes, written without a content size (about 250:1)."""
    import lz4.frame

    cctx = lz4.frame.LZ4FrameCompressor()
    block = bytes(1 << 22)
    parts = [cctx.begin()] + [cctx.compress(block[:min(len(block), size - p)]) for p in range(0, size, len(block))]
    return b"".join(parts) + cctx.flush()


def bomb(good: bytes, compression: str, inflated: int, declared: int | None = None) -> bytes:
    """``good`` with a chunk of ``inflated`` zero bytes compressed by ``compression``
    (``zstd`` or ``lz4``) that declares ``declared`` bytes (default: the truth)."""
    payload = zstd_zeros(inflated) if compression == "zstd" else lz4_zeros(inflated)
    return with_chunk(good, chunk(payload, compression, inflated if declared is None else declared))


def message(channel: int, t_ns: int, payload: bytes, length: int | None = None) -> bytes:
    """A message record; ``length`` overrides the length field (a lie about its size)."""
    body = struct.pack("<HIQQ", channel, 0, t_ns, t_ns) + payload
    return bytes([MESSAGE]) + struct.pack("<Q", len(body) if length is None else length) + body


def hostile_length_chunk(length: int, extra: int = 0) -> bytes:
    """An uncompressed chunk whose first record is a message claiming ``length`` bytes
    (2**63 - 8 overflowed the compiled scan), with a correct CRC, padded by ``extra`` bytes."""
    recs = message(1, 0, bytes(20), length=length) + bytes(extra)
    return chunk(recs, "", len(recs), zlib.crc32(recs))


def overflow_file(good: bytes) -> bytes:
    """The compiled scan's overflow alone: the header and drillscope metadata of ``good``,
    then one uncompressed chunk whose message claims 2**63 - 8 bytes, and a data end."""
    first = next(p for op, p, n in records(good) if op == CHUNK)
    return good[:first] + hostile_length_chunk(2**63 - 8, extra=200) + record(DATA_END, struct.pack("<I", 0))
