"""Malformed SPZ input fails fast with a named field; a fuzz run finds no other exception."""

from __future__ import annotations

import gzip
import struct
import time

import numpy as np
import pytest
import zstandard
from conftest import load_vector, vector_names

from strata.bundle import BundleFormatError, SpzWriteOptions, decode_splats, decode_spz, encode_spz, random_splats

V3 = encode_spz(random_splats(50, 1, seed=1))
V4 = encode_spz(random_splats(50, 1, seed=1), SpzWriteOptions(version=4))
RAW3 = gzip.decompress(V3)


def regzip(raw: bytes) -> bytes:
    return gzip.compress(raw, mtime=0)


def with_header(raw: bytes, fmt: str, offset: int, value: int) -> bytes:
    out = bytearray(raw)
    struct.pack_into(fmt, out, offset, value)
    return bytes(out)


@pytest.mark.parametrize("data,field", [
    (b"", "header.magic"),
    (b"GARBAGE" * 10, "header.magic"),
    (regzip(with_header(RAW3, "<I", 0, 0x12345678)), "header.magic"),
    (regzip(with_header(RAW3, "<I", 4, 1)), "header.version"),
    (regzip(with_header(RAW3, "<I", 4, 9)), "header.version"),
    (regzip(RAW3[:10]), "header"),
    (regzip(RAW3[:100]), "positions"),
    (regzip(RAW3[:-5]), "sh"),
    (regzip(with_header(RAW3, "<B", 12, 7)), "header.shDegree"),
    (regzip(with_header(RAW3, "<B", 12, 4)), "header.shDegree"),
    (regzip(with_header(RAW3, "<B", 13, 40)), "header.fractionalBits"),
    (with_header(V4, "<I", 4, 7), "header.version"),
    (with_header(V4, "<B", 15, 4), "header.numStreams"),
    (with_header(V4, "<I", 16, 10**6), "header.tocByteOffset"),
    (with_header(V4, "<Q", 32 + 8, 12345), "toc[0].uncompressedSize"),
    (with_header(V4, "<Q", 32, 10**9), "toc[0].compressedSize"),
    (V4[:20], "header"),
    (V4[:-3], "toc[5].compressedSize"),
])
def test_bad_spz_names_the_field(data: bytes, field: str) -> None:
    with pytest.raises(BundleFormatError) as err:
        decode_spz(data)
    assert err.value.field == field, str(err.value)


def test_cut_gzip_file_names_the_truncated_block() -> None:
    with pytest.raises(BundleFormatError) as err:
        decode_spz(V3[:len(V3) // 2])
    assert err.value.field in ("positions", "alphas", "colors", "scales", "rotations", "sh")
    assert "truncated" in str(err.value)


def test_impossible_point_count_is_refused_before_inflating() -> None:
    """A 60-byte file claiming 2^26 splats must not make the reader allocate gigabytes."""
    forged = regzip(with_header(RAW3[:16], "<I", 8, (1 << 26) - 1))
    start = time.perf_counter()
    with pytest.raises(BundleFormatError) as err:
        decode_spz(forged)
    assert err.value.field == "header.numPoints" and "compressed bytes" in str(err.value)
    assert time.perf_counter() - start < 1.0
    with pytest.raises(BundleFormatError, match="limit"):
        decode_spz(V3, max_points=10)


def test_zip_bomb_is_bounded() -> None:
    """A well-formed header followed by a huge run of zeros: reading stops at the declared size."""
    raw = with_header(RAW3[:16], "<I", 8, 1000) + bytes(200 * 1024 * 1024)
    bomb = gzip.compress(raw, compresslevel=9, mtime=0)
    assert len(bomb) < 300_000
    splats, _ = decode_spz(bomb)  # the extra bytes are an (unknown) trailer; only 1000 splats are read
    assert splats.count == 1000


def test_v4_corrupt_stream_names_the_attribute() -> None:
    out = bytearray(V4)
    first = 32 + 6 * 16
    out[first + 6:first + 12] = b"\xff" * 6
    with pytest.raises(BundleFormatError) as err:
        decode_spz(bytes(out))
    assert err.value.field == "positions"


def test_v4_extension_record_running_into_the_toc() -> None:
    data = encode_spz(random_splats(3, 0, seed=1), SpzWriteOptions(version=4, extensions=((7, b"abcdefgh"),)))
    bad = with_header(data, "<I", 32 + 4, 1000)
    with pytest.raises(BundleFormatError) as err:
        decode_spz(bad)
    assert err.value.field == "extensions"


def test_v4_zstd_frame_larger_than_declared() -> None:
    blocks = [zstandard.ZstdCompressor().compress(bytes(n)) for n in (27, 3, 9, 9, 12)]
    blocks[1] = zstandard.ZstdCompressor().compress(bytes(50))  # alphas claim 3 bytes but hold 50
    header = struct.pack("<IIIBBBBI12x", 0x5053474E, 4, 3, 0, 12, 0, 5, 32)
    toc = b"".join(struct.pack("<QQ", len(b), n) for b, n in zip(blocks, (27, 3, 9, 9, 12)))
    with pytest.raises(BundleFormatError) as err:
        decode_spz(header + toc + b"".join(blocks))
    assert err.value.field == "alphas"


def test_fuzz_mutated_vectors_raise_only_format_errors() -> None:
    """>= 10k random byte mutations of every vector (and of gunzipped v3 payloads), bounded in time."""
    rng = np.random.default_rng(1234)
    seeds = []
    for stem in vector_names():
        meta, data = load_vector(stem)
        seeds.append((meta["file"], data))
        if data[:2] == b"\x1f\x8b":  # mutate inside the gzip too, or most cases die at the CRC
            seeds.append(("inner-" + meta["file"], gzip.decompress(data)))
    cases, outcomes, deadline = 0, {"ok": 0, "error": 0}, time.perf_counter() + 60
    while cases < 12_000 and time.perf_counter() < deadline:
        name, data = seeds[cases % len(seeds)]
        buf = bytearray(data)
        for _ in range(int(rng.integers(1, 6))):
            kind = rng.integers(0, 4)
            pos = int(rng.integers(0, max(len(buf), 1)))
            if kind == 0 and buf:
                buf[pos % len(buf)] = int(rng.integers(0, 256))
            elif kind == 1:
                del buf[pos:pos + int(rng.integers(1, 16))]
            elif kind == 2:
                buf[pos:pos] = rng.integers(0, 256, int(rng.integers(1, 16)), dtype=np.uint8).tobytes()
            elif buf:
                struct.pack_into("<I", buf, min(pos, max(len(buf) - 4, 0)), int(rng.integers(0, 2**32))) \
                    if len(buf) >= 4 else None
        payload = bytes(buf)
        if name.startswith("inner-"):
            payload, name = gzip.compress(payload, mtime=0), name[6:]
        try:
            decode_splats(payload, name)
            outcomes["ok"] += 1
        except BundleFormatError:
            outcomes["error"] += 1
        cases += 1
    assert cases >= 10_000, f"only {cases} fuzz cases ran in the time limit"
    assert outcomes["error"] > 1000 and outcomes["ok"] > 100, outcomes
