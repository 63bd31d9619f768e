"""Hostile MCAP files: hostile lengths, decompression bombs, lying sizes and CRCs.

Crafted by tests/hostile_files.py from valid records (the random-byte fuzz of test_fuzz.py
almost never forms a record with a hostile length). A file that crashed the compiled scan is
read in a child process, so a regression fails this test instead of killing the test run.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zlib
from pathlib import Path

import hostile_files as hf
import numpy as np
import pytest
from conftest import assert_cli_error
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drillscope.cli import main
from drillscope.errors import DrillscopeError, FormatError
from drillscope.io.formats import reader_for
from drillscope_mcap.scan import MAX_CHUNK_BYTES, ChunkRefused, decompress

HERE = Path(__file__).parent
GOOD = hf.good_mcap()
#: Samples of the good recording in its first chunk, and in all.
ALL = hf.SAMPLES


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _child(script: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=300,
                          cwd=HERE)


def test_overflowing_record_length_is_an_error_not_a_crash(tmp_path):
    # a message claiming 2**63 - 8 bytes: p + 9 + length overflowed int64 in the compiled scan
    path = _write(tmp_path, "overflow.mcap", hf.overflow_file(GOOD))
    for policy in ("strict", "lenient"):
        done = _child("import sys; from drillscope.cli import main; sys.exit(main(sys.argv[1:]))",
                      "inspect", str(path), "--policy", policy)
        assert done.returncode == 2, (done.returncode, done.stderr[-500:])
        assert_cli_error(done.stderr, path)


@pytest.mark.parametrize("length", [2**63 - 8, 2**63 - 1, 2**62, 2**64 - 1, 21, 0, 10**6])
def test_hostile_message_lengths_inside_a_good_file(tmp_path, length):
    # a lying message length in an uncompressed chunk with a correct CRC, between good chunks
    path = _write(tmp_path, "lying.mcap", hf.with_chunk(GOOD, hf.hostile_length_chunk(length, extra=64)))
    for policy in ("strict", "lenient"):
        log = reader_for(path).read(path, policy=policy)
        assert len(log) == ALL  # the hostile chunk held no whole message; every good sample is kept
        assert np.isfinite(log["surface_speed"]).all()
        assert any("1 of 8 chunks hold a record whose length runs past the chunk" in w for w in log.warnings)


def test_chunk_record_with_hostile_header_lengths(tmp_path):
    # a chunk record too short for its own header, and one whose compression name runs past it
    short = hf.record(hf.CHUNK, bytes(12))
    name = hf.record(hf.CHUNK, bytes(28) + (2**32 - 1).to_bytes(4, "little") + bytes(12))
    for hostile in (short, name):
        path = _write(tmp_path, "header.mcap", hf.with_chunk(GOOD, hostile))
        for policy in ("strict", "lenient"):
            log = reader_for(path).read(path, policy=policy)
            assert 0 < len(log) < ALL and any("damaged after 1 chunks" in w for w in log.warnings)


def test_decompress_caps_the_output():
    zeros = hf.zstd_zeros(64 << 20)  # states its content size (64 MiB)
    with pytest.raises(ChunkRefused, match="inflates past its declared 1000"):
        decompress("zstd", zeros, 1000)
    with pytest.raises(ChunkRefused, match="inflates past"):
        decompress("lz4", hf.lz4_zeros(64 << 20), 1 << 20)
    with pytest.raises(ChunkRefused, match="ceiling"):
        decompress("zstd", zeros, MAX_CHUNK_BYTES + 1)
    with pytest.raises(ValueError, match="holds 3 bytes where it declares 4"):
        decompress("", b"abc", 4)
    assert decompress("zstd", zeros, 64 << 20) == bytes(64 << 20)
    assert decompress("lz4", hf.lz4_zeros(5 << 20), 5 << 20) == bytes(5 << 20)
    with pytest.raises(ValueError):
        decompress("zstd", b"\x28\xb5\x2f\xfd" + bytes(20), 100)


@pytest.fixture(scope="module")
def bombs(tmp_path_factory):
    """Bomb files (1 GiB of zeros in a 30 kB zstd chunk, 512 MiB in a 2 MB lz4 one) and the
    sizes they declare: the truth, a lie below it, and a claim past the ceiling."""
    folder = tmp_path_factory.mktemp("bombs")
    zstd = hf.zstd_zeros(1 << 30)
    lz4 = hf.lz4_zeros(1 << 29)
    files = {
        "zstd_lies": hf.with_chunk(GOOD, hf.chunk(zstd, "zstd", 1 << 20)),
        "zstd_claims": hf.with_chunk(GOOD, hf.chunk(zstd, "zstd", 1 << 30)),
        "lz4_lies": hf.with_chunk(GOOD, hf.chunk(lz4, "lz4", 1 << 20)),
        "lz4_claims": hf.with_chunk(GOOD, hf.chunk(lz4, "lz4", 10 << 30)),
    }
    return {name: _write(folder, f"{name}.mcap", data) for name, data in files.items()}


_READ_ALL = """
import json, sys
from drillscope.errors import DrillscopeError
from drillscope.io.formats import reader_for
out = {}
for name in sys.argv[1:]:
    for policy in ("strict", "lenient"):
        try:
            log = reader_for(name).read(name, policy=policy)
            out[name + " " + policy] = [len(log), log.warnings]
        except DrillscopeError as exc:
            out[name + " " + policy] = str(exc)
out["peak_mb"] = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")) / 1024  # MB
print(json.dumps(out))
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="peak memory from Linux's /proc/self/status")
def test_decompression_bombs_are_refused_in_bounded_memory(bombs):
    done = _child(_READ_ALL, *map(str, bombs.values()))
    assert done.returncode == 0, done.stderr[-2000:]
    found = json.loads(done.stdout.strip().splitlines()[-1])
    # today a 1 GiB bomb takes more than 1 GiB; a refused one costs at most a chunk's declared
    # size (1 MiB here) over the good read (about 200 MB with numba and pyarrow loaded); the
    # child's own peak (VmHWM: not the parent's, as ru_maxrss would be after exec)
    assert found.pop("peak_mb") < 500
    for name, path in bombs.items():
        strict, lenient = found[f"{path} strict"], found[f"{path} lenient"]
        assert isinstance(strict, str) and strict.startswith(str(path)) and "decompression bomb" in strict, strict
        assert "read with policy lenient" in strict
        samples, warnings = lenient
        assert samples == ALL  # the bomb chunk held nothing; the rest of the file is read
        assert any("1 of 8 chunks inflate past their declared size or 256 MiB and were refused" in w
                   for w in warnings), warnings


def test_bomb_through_the_cli_exits_2(bombs, capsys):
    path = bombs["zstd_lies"]
    assert main(["inspect", str(path)]) == 2
    assert_cli_error(capsys.readouterr().err, path)
    assert main(["inspect", str(path), "--policy", "lenient"]) == 0
    assert "refused (possible decompression bombs)" in capsys.readouterr().out


def test_bomb_in_another_recording_is_refused(bombs, tmp_path):
    # the decoders path (a channel map): mcap's reader would inflate the chunk itself
    from drillscope.io.mnemonics import ColumnSpec

    cmap = {"surface_speed": ColumnSpec("/drillscope/surface.surface_speed", "rad/s"),
            "surface_torque": ColumnSpec("/drillscope/surface.surface_torque", "N·m")}
    with pytest.raises(FormatError, match="refused as a possible decompression bomb"):
        reader_for(bombs["zstd_claims"]).read(bombs["zstd_claims"], channel_map=cmap)


def test_lying_crc_and_uncompressed_size(tmp_path):
    recs = hf.message(1, 5, bytes(20))
    for hostile in (hf.chunk(recs, "", len(recs), zlib.crc32(recs) ^ 1),  # wrong CRC
                    hf.chunk(recs, "", len(recs) + 5, zlib.crc32(recs))):  # wrong size
        path = _write(tmp_path, "lies.mcap", hf.with_chunk(GOOD, hostile))
        log = reader_for(path).read(path, policy="lenient")
        assert len(log) == ALL


def test_metadata_units_are_checked(tmp_path):
    from drillscope_mcap.layout import write_layout

    log = hf.good_log(200)
    log.channels["surface_speed"].unit = "rpm"  # a writer that lies: the layout holds SI
    log.channels["surface_torque"].unit = "N·m\x1b[2J"
    path = tmp_path / "units.mcap"
    write_layout(log, path)
    back = reader_for(path).read(path)
    assert back.channels["surface_speed"].unit == "rad/s" and back.channels["surface_torque"].unit == "N·m"
    assert sum("the unit was ignored" in w for w in back.warnings) == 2


# --------------------------------------------------------------------------- structure-aware fuzz

def _hostile_chunk(kind: str, length: int, compression: str, crc_ok: bool, declared_delta: int) -> bytes:
    """A chunk of valid records with one hostile field."""
    if kind == "message":
        recs = hf.message(1, 1_000_000, bytes(20), length=length)
    elif kind == "schema":
        recs = hf.record(0x03, b"\x01\x00" + length.to_bytes(4, "little") + b"x")
    else:
        recs = hf.record(0x04, b"\x01\x00\x01\x00" + length.to_bytes(4, "little") + b"/t")
    recs += hf.message(1, 2_000_000, bytes(20))
    payload = recs
    if compression == "zstd":
        import zstandard

        payload = zstandard.ZstdCompressor().compress(recs)
    elif compression == "lz4":
        import lz4.frame

        payload = lz4.frame.compress(recs)
    crc = zlib.crc32(recs) if crc_ok else zlib.crc32(recs) ^ 0x5A
    return hf.chunk(payload, compression, max(0, len(recs) + declared_delta), crc)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(["message", "schema", "channel"]),
       length=st.one_of(st.sampled_from([0, 1, 21, 22, 2**31, 2**32 - 1, 2**63 - 8, 2**63 - 1, 2**64 - 1]),
                        st.integers(0, 2**64 - 1)),
       compression=st.sampled_from(["", "zstd", "lz4", "bz2"]), crc_ok=st.booleans(),
       declared_delta=st.sampled_from([0, -1, 1, -10, 2**40]), policy=st.sampled_from(["strict", "lenient"]))
def test_structure_aware_fuzz(tmp_path, kind, length, compression, crc_ok, declared_delta, policy):
    """Valid records with hostile lengths, compression, sizes and CRCs: a log with every
    good sample, or drillscope's own error."""
    if kind != "message":
        length %= 2**32  # the string lengths of schema and channel records are u32
    path = _write(tmp_path, "fuzz.mcap",
                  hf.with_chunk(GOOD, _hostile_chunk(kind, length, compression, crc_ok, declared_delta)))
    try:
        log = reader_for(path).read(path, policy=policy)
    except DrillscopeError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
        return
    assert ALL <= len(log) <= ALL + 2 and log.time[0] == 0.0


# --------------------------------------------------------------------------- corpus

CORPUS_DIR = HERE / "data" / "hostile_mcap"
#: hostile file -> per policy ("recovered", warning fragment) or ("error", message fragment)
_BOMB = ("error", "refused as a possible decompression bomb"), ("recovered", "refused (possible decompression bombs)")
CORPUS = {
    "overflow": (("error", "no complete /drillscope/surface message"),) * 2,
    "lying_length": (("recovered", "hold a record whose length runs past the chunk"),) * 2,
    "zstd_bomb": _BOMB,
    "lz4_bomb": _BOMB,
    "huge_claim": (("error", "more than the ceiling of 268435456"), _BOMB[1]),
    "short_chunk": (("recovered", "a record is cut at byte"),) * 2,
    "crc_lies": (("recovered", "failed their CRC or decompression"),) * 2,
}


def test_hostile_corpus_is_complete():
    assert {p.stem for p in CORPUS_DIR.glob("*.mcap")} == set(CORPUS)


@pytest.mark.parametrize("name", sorted(CORPUS))
@pytest.mark.parametrize("policy", ["strict", "lenient"])
def test_hostile_corpus(name, policy, capsys):
    path = CORPUS_DIR / f"{name}.mcap"
    outcome, fragment = CORPUS[name][policy == "lenient"]
    code = main(["inspect", str(path), "--policy", policy])
    out, err = capsys.readouterr()
    if outcome == "recovered":
        assert code == 0 and fragment in out, out
        assert len(reader_for(path).read(path, policy=policy)) == 400  # every good sample
    else:
        assert code == 2 and fragment in err, err
        assert_cli_error(err, path)
