"""Bulk scan of MCAP chunks: every message record of a decompressed chunk in one compiled pass.

The pure-Python ``iter_decoded_messages`` path builds objects per message (about 80
thousand a second); here each chunk is decompressed once and its records are walked by a
numba loop that returns, per message, the channel id, log time and payload offset and size.
"""

from __future__ import annotations

import struct

import numpy as np

from drillscope.io import njit

__all__ = ["scan_messages", "decompress", "gather_float64", "iter_chunks", "MAX_CHUNK_BYTES", "ChunkRefused"]

_MESSAGE = 0x05
#: Bytes of a message record's fields before its payload: channel id, sequence, log and
#: publish times.
_MESSAGE_HEAD = 22
#: Hard ceiling on a chunk's decompressed records [bytes]: drillscope writes chunks of
#: 1 MiB, the mcap library's default is 1 MiB; a chunk that claims or inflates to more is
#: refused (a decompression bomb costs at most this much memory).
MAX_CHUNK_BYTES = 256 << 20
#: Compressed bytes fed to the decompressor at a time.
_FEED = 1 << 20


class ChunkRefused(ValueError):
    """A chunk whose records would inflate past their declared size or the ceiling."""


@njit
def _scan(buf):  # type: ignore[no-untyped-def]
    """Walk the records of a decompressed chunk. The walk stops at the first record whose
    length runs past the buffer (compared as ``length > n - p - 9``: with ``length`` up to
    2**63 - 1 the sum ``p + 9 + length`` would overflow int64) or at a message record too
    short for its own fields; ``end`` is where it stopped."""
    n = buf.shape[0]
    count = 0
    p = 0
    while p + 9 <= n:
        length = 0
        for k in range(8):
            length |= np.int64(buf[p + 1 + k]) << (8 * k)
        if length < 0 or length > n - p - 9:
            break
        if buf[p] == _MESSAGE:
            if length < _MESSAGE_HEAD:
                break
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


def decompress(compression: str, data: bytes | memoryview, size: int, ceiling: int = MAX_CHUNK_BYTES) -> bytes:
    """Decompress an MCAP chunk's records (``""``, ``"zstd"`` or ``"lz4"``) in bounded memory.

    Parameters
    ----------
    compression : str
        The chunk's compression.
    data : bytes-like
        Its compressed records.
    size : int
        Its declared uncompressed size [bytes] (a claim from the file, not a fact).
    ceiling : int
        The most any chunk may inflate to [bytes] (:data:`MAX_CHUNK_BYTES`).

    Raises
    ------
    ChunkRefused
        The declared size exceeds ``ceiling``, or the records inflate past the declared
        size: decompression stops at ``min(size, ceiling) + 1`` bytes of output, so a
        decompression bomb never holds more (python-zstandard's one-shot ``decompress``
        would trust a frame's stated content size; lz4's would inflate without limit).
    ValueError
        Unknown compression, the decompressor rejects the data, or the records are not
        as long as declared (damage, not a bomb).
    """
    if size > ceiling:
        raise ChunkRefused(f"declares {size} uncompressed bytes, more than the ceiling of {ceiling}")
    if compression == "":
        out = bytes(data)
    elif compression == "zstd":
        import zstandard

        reader = zstandard.ZstdDecompressor().stream_reader(memoryview(data), read_across_frames=True)
        try:
            out = reader.read(size + 1)
            while len(out) <= size:  # read may return less than asked before the end
                more = reader.read(size + 1 - len(out))
                if not more:
                    break
                out += more
        except zstandard.ZstdError as exc:
            raise ValueError(f"zstd: {exc}") from None
    elif compression == "lz4":
        import lz4.frame

        dctx = lz4.frame.LZ4FrameDecompressor()
        view, out = memoryview(data), b""
        try:
            for p in range(0, max(len(view), 1), _FEED):
                out += dctx.decompress(bytes(view[p:p + _FEED]), max_length=size + 1 - len(out))
                while len(out) <= size and dctx.needs_input is False and not dctx.eof:
                    more = dctx.decompress(b"", max_length=size + 1 - len(out))
                    if not more:
                        break
                    out += more
                if len(out) > size or dctx.eof:
                    break
        except RuntimeError as exc:
            raise ValueError(f"lz4: {exc}") from None
    else:
        raise ValueError(f"unknown chunk compression {compression!r}")
    if len(out) > size and compression:
        raise ChunkRefused(f"inflates past its declared {size} uncompressed bytes")
    if len(out) != size:
        raise ValueError(f"holds {len(out)} bytes where it declares {size}")
    return out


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
            end = body + length
            if length < 40:  # times, sizes, CRC, compression length, records length
                yield ("truncated", p)
                return
            _start, _end, usize, crc = struct.unpack_from("<QQQI", data, body)
            q = body + 28
            (n,) = struct.unpack_from("<I", data, q)
            if q + 4 + n + 8 > end:
                yield ("truncated", p)
                return
            compression = bytes(data[q + 4: q + 4 + n]).decode("ascii", errors="replace")
            q += 4 + n
            (nrec,) = struct.unpack_from("<Q", data, q)
            if q + 8 + nrec > end:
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
