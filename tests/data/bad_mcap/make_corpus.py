"""Regenerate the broken-MCAP corpus: ``python tests/data/bad_mcap/make_corpus.py``."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from drillscope.io.log import Channel, Log
from drillscope_mcap.layout import write_layout

HERE = Path(__file__).parent


def main() -> None:
    t = np.arange(8000) * 0.01
    log = Log(time=t, channels={"surface_speed": Channel(11 + np.sin(t), "rad/s", "s", "rad/s"),
                                "surface_torque": Channel(3e4 + 1e3 * np.cos(t), "N·m", "t", "N·m")})
    good = HERE / "_good.mcap"
    write_layout(log, good, chunk_size=1 << 16)  # small chunks: 7 of them
    data = good.read_bytes()
    good.unlink()
    chunks, p = [], 8
    while p + 9 <= len(data):
        op, (n,) = data[p], struct.unpack_from("<Q", data, p + 1)
        if op == 0x06:
            chunks.append((p, n))
        if op == 0x0F:
            break
        p += 9 + n
    start, size = chunks[1]
    broken = bytearray(data)
    broken[start + 9 + size // 2] ^= 0xFF  # inside the second chunk's compressed records
    (HERE / "crc_broken.mcap").write_bytes(bytes(broken))
    (HERE / "truncated.mcap").write_bytes(data[: len(data) // 2])
    (HERE / "empty.mcap").write_bytes(b"")
    (HERE / "not_mcap.mcap").write_bytes(b"TIME,RPM\n0,1\n")
    (HERE / "magic_then_garbage.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 8)


if __name__ == "__main__":
    main()
