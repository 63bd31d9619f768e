"""Bulk scan of MCAP chunks: every message record of a decompressed chunk in one compiled pass.

The pure-Python ``iter_decoded_messages`` path builds objects per message (about 80
thousand a second); here each chunk is decompressed once and its records are walked by a
numba loop that returns, per message, the channel id, log time and payload offset and size.
"""

from __future__ import annotations

import struct

import numpy as np

from drillscope._numba import njit

__all__ = ["scan_messages", "decompress", "gather_float64", "iter_chunks"]

_MESSAGE = 0x05


@njit
def _scan(buf):  # type: ignore[no-untyped-def]
    n = buf.shape[0]
    count = 0
    p = 0
    while p + 9 <= n:
        length = 0
        for k in range(8):
            length |= np.int64(buf[p + 1 + k]) << (8 * k)
        if length < 0 or p + 9 + length > n:
            break
        if buf[p] == _MESSAGE:
            count += 1
        p += 9 + length
    channel = np.empty(count, np.int64)
    log_time = np.empty(count, np.int64)
    start = np.empty(count, np.int64)
    size = np.empty(count, np.int64)
    others = []  # (opcode, start, length) of schema and channel records
    end = p
    p = 0
    i = 0
    while p < end:
        length = 0
        for k in range(8):
            length |= np.int64(buf[p + 1 + k]) << (8 * k)
        if buf[p] == 0x03 or buf[p] == 0x04:
            others.append((np.int64(buf[p]), np.int64(p + 9), length))
        if buf[p] == _MESSAGE:
            channel[i] = np.int64(buf[p + 9]) | (np.int64(buf[p + 10]) << 8)
            t = np.int64(0)
            for k in range(8):
                t |= np.int64(buf[p + 15 + k]) << (8 * k)
            log_time[i] = t
            start[i] = p + 31
            size[i] = length - 22
            i += 1
        p += 9 + length
    return channel, log_time, start, size, others, end


@njit
def gather_float64(buf, start, nf):  # type: ignore[no-untyped-def]
    """Rows of ``nf`` little-endian float64 values at byte offsets ``start`` of ``buf``."""
    out = np.empty((start.size, nf))
    for i in range(start.size):
        p = start[i]
        row = buf[p:p + 8 * nf].view(np.float64)
        for j in range(nf):  # not out[i, :] = row: that compiles numba's shape-error message (5 s)
            out[i, j] = row[j]
    return out


def decompress(compression: str, data: bytes, size: int) -> bytes:
    """Decompress an MCAP chunk's records (``""``, ``"zstd"`` or ``"lz4"``)."""
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(bytes(data))
    raise ValueError(f"unknown chunk compression {compression!r}")


_CHUNK, _DATA_END = 0x06, 0x0F


def iter_chunks(data: bytes | memoryview):  # type: ignore[no-untyped-def]
    """Walk the top-level records of an MCAP file's data section.

    Yields ``(compression, records, uncompressed_size, uncompressed_crc)`` for every whole
    chunk record, then, when the data section ends early (truncated file), one
    ``("truncated", offset)`` tuple. Message indexes and the summary are skipped unread.
    """
    size = len(data)
    p = 8  # after the magic
    while p + 9 <= size:
        op = data[p]
        (length,) = struct.unpack_from("<Q", data, p + 1)
        body = p + 9
        if body + length > size:
            yield ("truncated", p)
            return
        if op == _DATA_END:
            return
        if op == _CHUNK:
            _start, _end, usize, crc = struct.unpack_from("<QQQI", data, body)
            q = body + 28
            (n,) = struct.unpack_from("<I", data, q)
            compression = bytes(data[q + 4: q + 4 + n]).decode("ascii", errors="replace")
            q += 4 + n
            (nrec,) = struct.unpack_from("<Q", data, q)
            if q + 8 + nrec > body + length:
                yield ("truncated", p)
                return
            yield (compression, data[q + 8: q + 8 + nrec], usize, crc)
        p = body + length
    if p < size:
        yield ("truncated", p)


def _string(buf: bytes, p: int) -> tuple[str, int]:
    n = struct.unpack_from("<I", buf, p)[0]
    return buf[p + 4: p + 4 + n].decode("utf-8", errors="replace"), p + 4 + n


def parse_schema(buf: bytes, p: int) -> tuple[int, str, str, bytes]:
    """Schema record at ``p``: id, name, encoding, data."""
    sid = struct.unpack_from("<H", buf, p)[0]
    name, p = _string(buf, p + 2)
    encoding, p = _string(buf, p)
    n = struct.unpack_from("<I", buf, p)[0]
    return sid, name, encoding, buf[p + 4: p + 4 + n]


def parse_channel(buf: bytes, p: int) -> tuple[int, int, str, str]:
    """Channel record at ``p``: id, schema id, topic, message encoding."""
    cid, sid = struct.unpack_from("<HH", buf, p)
    topic, p = _string(buf, p + 4)
    encoding, p = _string(buf, p)
    return cid, sid, topic, encoding


def scan_messages(records: bytes):  # type: ignore[no-untyped-def]
    """Scan the records of a decompressed chunk.

    Returns channel ids, log times [ns], payload starts and sizes of its message records,
    the schema and channel records found (parsed), the buffer as uint8, and the number of
    bytes that held whole records (less than the length when the chunk is cut).
    """
    buf = np.frombuffer(records, dtype=np.uint8)
    channel, log_time, start, size, others, end = _scan(buf)
    schemas = [parse_schema(records, int(p)) for op, p, _ in others if op == 0x03]
    channels = [parse_channel(records, int(p)) for op, p, _ in others if op == 0x04]
    return channel, log_time, start, size, schemas, channels, buf, int(end)
