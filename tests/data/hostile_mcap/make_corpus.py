"""Regenerate the hostile-MCAP corpus: ``python tests/data/hostile_mcap/make_corpus.py``.

Small crafted files (tests/hostile_files.py) beside the broken-file corpus of tests/data/bad_mcap:
valid records with hostile lengths, sizes and compression. Larger bombs are made in the tests.
"""

from __future__ import annotations

import sys
import zlib
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parents[1]))

import hostile_files as hf  # noqa: E402

#: Samples of the good recording the files are made from.
SAMPLES = 400


def main() -> None:
    good = hf.good_mcap(SAMPLES)
    recs = hf.message(1, 5, bytes(20))
    files = {
        # the compiled scan's int64 overflow (a segfault before): one chunk, nothing readable
        "overflow": hf.overflow_file(good),
        # the same lying message between good chunks: those are read
        "lying_length": hf.with_chunk(good, hf.hostile_length_chunk(2**63 - 8, extra=200)),
        # 1 GiB of zeros in a 33 kB zstd frame that states its size; the chunk claims 64 kB
        "zstd_bomb": hf.bomb(good, "zstd", 1 << 30, declared=1 << 16),
        # 16 MiB of zeros in a 64 kB lz4 frame; the chunk claims 64 kB
        "lz4_bomb": hf.bomb(good, "lz4", 16 << 20, declared=1 << 16),
        # a chunk that claims 10 GiB uncompressed (past the 256 MiB ceiling)
        "huge_claim": hf.with_chunk(good, hf.chunk(hf.zstd_zeros(1 << 16), "zstd", 10 << 30)),
        # a chunk record too short for its own header
        "short_chunk": hf.with_chunk(good, hf.record(hf.CHUNK, bytes(12))),
        # an uncompressed chunk whose CRC is wrong
        "crc_lies": hf.with_chunk(good, hf.chunk(recs, "", len(recs), zlib.crc32(recs) ^ 1)),
    }
    for name, data in files.items():
        (HERE / f"{name}.mcap").write_bytes(data)


if __name__ == "__main__":
    main()
