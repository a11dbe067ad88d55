"""SPZ (Niantic's compressed splat format): write v2 / v3 / v4, read v2 / v3 / v4.

Byte tables and the float <-> byte mappings are in ``shared-formats/SPEC.md``
("SPZ"); this module implements them and nothing else. SPZ is RUB, as Strata's
world is, so no axis conversion happens here.
"""

from __future__ import annotations

import gzip
import io
import struct
import zlib
from dataclasses import dataclass

import numpy as np
import zstandard

from .errors import BundleFormatError
from .splats import SH_C0, Splats, sh_rest_count, to_u8

MAGIC = 0x5053474E  # "NGSP" little-endian
HEADER_SIZE_V3 = 16
HEADER_SIZE_V4 = 32
TOC_ENTRY_SIZE = 16
FLAG_ANTIALIASED = 0x1
FLAG_EXTENSIONS = 0x2
READ_VERSIONS = (2, 3, 4)
WRITE_VERSIONS = (2, 3, 4)
COLOR_SCALE = 0.15
SQRT1_2 = float(np.sqrt(0.5))
ROT_MAG_MAX = (1 << 9) - 1  # 9-bit magnitude of each smallest-three component
MAX_SH_DEGREE_READ = 4  # the format allows degree 4; Strata's layout stops at 3 (rejected with a message)

# The best deflate ratio is ~1032:1 and zstd's is bounded similarly; a header
# that claims more bytes than that can expand to is lying (spz's own check).
MAX_COMPRESSION_RATIO = 1100
DEFAULT_MAX_POINTS = 1 << 26
ZSTD_MAX_WINDOW = 1 << 27  # 128 MiB: libzstd's own default decoding limit, made explicit  # 67M splats: ~1 GiB of decoded SPZ; a reader may pass less

_header_v3 = struct.Struct("<IIIBBBB")
_header_v4 = struct.Struct("<IIIBBBBI12x")
_toc_entry = struct.Struct("<QQ")
assert _header_v3.size == HEADER_SIZE_V3 and _header_v4.size == HEADER_SIZE_V4


@dataclass(frozen=True)
class SpzWriteOptions:
    """How ``encode_spz`` quantises (SPEC.md "SPZ", writer choices)."""

    version: int = 3  # 3: one gzip stream the browser's DecompressionStream reads; 2 / 4 for tests and interop
    fractional_bits: int | None = None  # None: 12 (0.24 mm steps) unless the extent needs fewer bits
    sh1_bits: int = 5  # quantisation bits kept for SH degree-1 coefficients (1-8)
    sh_rest_bits: int = 4  # bits kept for SH degree 2-3 coefficients (1-8)
    gzip_level: int = 6  # v2 / v3 gzip level: 9 is ~4% smaller on smooth scenes but ~10x slower (bench/bundle_sizes.py)
    zstd_level: int = 12  # v4 zstd level
    extensions: tuple[tuple[int, bytes], ...] = ()  # v4 only: (type, payload) records, written verbatim


@dataclass(frozen=True)
class SpzInfo:
    """Header facts of a decoded file (kept for tests and `strata bundle info`)."""

    version: int
    count: int
    sh_degree: int
    fractional_bits: int
    flags: int


def stream_sizes(count: int, sh_degree: int, version: int) -> list[int]:
    """Uncompressed byte size of each attribute block, in file order."""
    rot = 3 if version == 2 else 4
    sizes = [count * 9, count, count * 3, count * 3, count * rot]
    if sh_degree > 0:
        sizes.append(count * sh_rest_count(sh_degree) * 3)
    return sizes


# ----------------------------------------------------------------------------- encoding



def _fits(positions: np.ndarray, bits: int) -> bool:
    if not positions.size:
        return True
    fixed_hi = np.floor(float(positions.max()) * (1 << bits) + 0.5)
    fixed_lo = np.floor(float(positions.min()) * (1 << bits) + 0.5)
    return fixed_hi <= (1 << 23) - 1 and fixed_lo >= -(1 << 23)


def choose_fractional_bits(positions: np.ndarray, requested: int | None) -> int:
    """Fractional bits so every position fits a signed 24-bit integer: ``requested``, or 12 and fewer if needed."""
    if requested is not None:
        if not 0 <= requested <= 23:
            raise BundleFormatError("spz", "fractional_bits", f"{requested} is outside 0..23")
        if not _fits(positions, requested):
            extent = float(np.abs(positions).max())
            raise BundleFormatError(
                "spz", "positions", f"|coordinate| {extent:.3f} m does not fit 24 bits with {requested} fractional bits"
            )
        return requested
    bits = 12
    while bits > 0 and not _fits(positions, bits):
        bits -= 1
    if not _fits(positions, bits):
        raise BundleFormatError("spz", "positions", f"|coordinate| {float(np.abs(positions).max()):.1f} m exceeds the 24-bit range")
    return bits


def pack_positions(positions: np.ndarray, fractional_bits: int) -> bytes:  # [N, 3] float32 metres -> N*9 bytes
    fixed = np.floor(positions.astype(np.float64) * (1 << fractional_bits) + 0.5).astype(np.int64)
    le = (fixed & 0xFFFFFF).astype("<u4").view(np.uint8).reshape(-1, 4)[:, :3]
    return np.ascontiguousarray(le).tobytes()


def pack_rotations_smallest_three(q: np.ndarray) -> bytes:  # [N, 4] xyzw -> N*4 bytes (v3 / v4)
    q = q.astype(np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    largest = np.argmax(np.abs(q), axis=1)
    rows = np.arange(len(q))
    q = np.where((q[rows, largest] < 0)[:, None], -q, q)  # q and -q are one rotation: make the largest positive
    packed = largest.astype(np.uint32)
    for i in range(4):
        keep = largest != i
        mag = np.floor(ROT_MAG_MAX * np.abs(q[:, i]) / SQRT1_2 + 0.5).astype(np.uint32)
        mag = np.minimum(mag, ROT_MAG_MAX)
        sign = (q[:, i] < 0).astype(np.uint32)
        packed = np.where(keep, (packed << 10) | (sign << 9) | mag, packed)
    return packed.astype("<u4").tobytes()


def pack_rotations_xyz(q: np.ndarray) -> bytes:  # [N, 4] xyzw -> N*3 bytes (v2)
    q = q.astype(np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where((q[:, 3] < 0)[:, None], -q, q)
    return to_u8(q[:, :3] * 127.5 + 127.5).tobytes()


def quantize_sh(sh: np.ndarray, sh1_bits: int, sh_rest_bits: int) -> bytes:  # [N, K, 3] -> N*K*3 bytes
    out = np.empty(sh.shape, np.uint8)
    for k in range(sh.shape[1]):
        bits = sh1_bits if k < 3 else sh_rest_bits
        bucket = float(1 << (8 - bits))
        q = np.floor(sh[:, k, :].astype(np.float64) * 128.0 / bucket + 0.5) * bucket + 128.0
        out[:, k, :] = np.clip(q, 0, 255).astype(np.uint8)
    return out.tobytes()


def colour_level(c):
    """The fractional byte a colour (0..1 as displayed: the SH DC term's colour) encodes to before rounding."""
    return (c - 0.5) / SH_C0 * (COLOR_SCALE * 255.0) + 127.5


def level_colour(level):
    """The colour a stored colour byte (0..255, or a fractional level) decodes to: ``colour_level``'s inverse."""
    return 0.5 + SH_C0 * ((level / 255.0 - 0.5) / COLOR_SCALE)


def encode_blocks(splats: Splats, version: int, options: SpzWriteOptions) -> tuple[int, list[bytes]]:
    """The uncompressed attribute blocks (positions, alphas, colours, scales, rotations[, sh])."""
    if not 1 <= options.sh1_bits <= 8 or not 1 <= options.sh_rest_bits <= 8:
        raise BundleFormatError("spz", "sh1_bits", "SH quantisation bits must be 1..8")
    splats.validate_finite("spz")
    bits = choose_fractional_bits(splats.positions, options.fractional_bits)
    blocks = [
        pack_positions(splats.positions, bits),
        to_u8(np.clip(splats.alphas.astype(np.float64), 0.0, 1.0) * 255.0).tobytes(),
        to_u8(colour_level(splats.colors.astype(np.float64))).tobytes(),
        to_u8((np.log(splats.scales.astype(np.float64)) + 10.0) * 16.0).tobytes(),
        pack_rotations_xyz(splats.rotations) if version == 2 else pack_rotations_smallest_three(splats.rotations),
    ]
    if splats.sh_degree > 0:
        blocks.append(quantize_sh(splats.sh, options.sh1_bits, options.sh_rest_bits))
    return bits, blocks


def encode_spz(splats: Splats, options: SpzWriteOptions = SpzWriteOptions()) -> bytes:
    """Splats -> SPZ file bytes."""
    version = options.version
    if version not in WRITE_VERSIONS:
        raise BundleFormatError("spz", "version", f"cannot write version {version} (writable: 2, 3, 4)")
    bits, blocks = encode_blocks(splats, version, options)
    flags = FLAG_ANTIALIASED if splats.antialiased else 0
    if version < 4:
        if options.extensions:
            raise BundleFormatError("spz", "extensions", "extension records are written only in version 4")
        header = _header_v3.pack(MAGIC, version, splats.count, splats.sh_degree, bits, flags, 0)
        raw = header + b"".join(blocks)
        # mtime=0 so identical splats give identical bytes
        return gzip.compress(raw, compresslevel=options.gzip_level, mtime=0)
    ext = b"".join(struct.pack("<II", t, len(p)) + p for t, p in options.extensions)
    if ext:
        flags |= FLAG_EXTENSIONS
    compressor = zstandard.ZstdCompressor(level=options.zstd_level, write_content_size=True)
    streams = [compressor.compress(b) for b in blocks]
    toc_offset = HEADER_SIZE_V4 + len(ext)
    header = _header_v4.pack(MAGIC, 4, splats.count, splats.sh_degree, bits, flags, len(streams), toc_offset)
    toc = b"".join(_toc_entry.pack(len(c), len(u)) for c, u in zip(streams, blocks))
    return header + ext + toc + b"".join(streams)


# ----------------------------------------------------------------------------- decoding


def _check_common(version: int, count: int, sh_degree: int, fractional_bits: int, max_points: int) -> None:
    if version not in READ_VERSIONS:
        raise BundleFormatError("spz", "header.version", f"unsupported version {version} (readable: 2, 3, 4)")
    if count > max_points:
        raise BundleFormatError("spz", "header.numPoints", f"{count} splats exceeds the limit of {max_points}")
    if sh_degree > MAX_SH_DEGREE_READ:
        raise BundleFormatError("spz", "header.shDegree", f"{sh_degree} is not an SH degree 0..4")
    if sh_degree > 3:
        raise BundleFormatError("spz", "header.shDegree", "SH degree 4 is valid SPZ but Strata stores at most degree 3")
    if fractional_bits > 23:
        raise BundleFormatError("spz", "header.fractionalBits", f"{fractional_bits} is more than 23")


def _gunzip_bounded(data: bytes, limit: int) -> bytes:
    """Inflate at most ``limit`` bytes of a gzip member; never allocates more."""
    try:
        inflater = zlib.decompressobj(wbits=31)
        return inflater.decompress(data, limit)
    except zlib.error as exc:
        raise BundleFormatError("spz", "gzip", f"corrupt gzip stream ({exc})") from None


def decode_spz(data: bytes, max_points: int = DEFAULT_MAX_POINTS) -> tuple[Splats, SpzInfo]:
    """SPZ bytes (v2, v3 or v4) -> splats and header facts. Raises ``BundleFormatError``."""
    data = bytes(data)
    if len(data) >= 2 and data[0] == 0x1F and data[1] == 0x8B:
        return _decode_gzip(data, max_points)
    if len(data) >= 4 and struct.unpack_from("<I", data)[0] == MAGIC:
        return _decode_v4(data, max_points)
    raise BundleFormatError("spz", "header.magic", "not an SPZ file (neither a gzip stream nor an NGSP header)")


def _decode_gzip(data: bytes, max_points: int) -> tuple[Splats, SpzInfo]:
    head = _gunzip_bounded(data, HEADER_SIZE_V3)
    if len(head) < HEADER_SIZE_V3:
        raise BundleFormatError("spz", "header", f"stream ends after {len(head)} of 16 header bytes")
    magic, version, count, sh_degree, bits, flags, _reserved = _header_v3.unpack(head)
    if magic != MAGIC:
        raise BundleFormatError("spz", "header.magic", f"0x{magic:08x} is not NGSP (0x{MAGIC:08x})")
    if version == 4:
        raise BundleFormatError("spz", "header.version", "version 4 is not gzip-wrapped; this file is malformed")
    _check_common(version, count, sh_degree, bits, max_points)
    sizes = stream_sizes(count, sh_degree, version)
    need = HEADER_SIZE_V3 + sum(sizes)
    if need > len(data) * MAX_COMPRESSION_RATIO:
        raise BundleFormatError(
            "spz", "header.numPoints", f"{count} splats need {need} bytes, more than {len(data)} compressed bytes can hold"
        )
    raw = _gunzip_bounded(data, need)  # trailing v3 extension records (flag 0x2) are skipped
    if len(raw) < need:
        block = _block_at(len(raw) - HEADER_SIZE_V3, sizes)
        raise BundleFormatError("spz", block, f"truncated: {need} bytes expected, stream holds {len(raw)}")
    blocks, offset = [], HEADER_SIZE_V3
    for size in sizes:
        blocks.append(raw[offset:offset + size])
        offset += size
    return _unpack(blocks, version, count, sh_degree, bits, flags), SpzInfo(version, count, sh_degree, bits, flags)


_BLOCK_NAMES = ("positions", "alphas", "colors", "scales", "rotations", "sh")


def _block_at(offset: int, sizes: list[int]) -> str:
    for name, size in zip(_BLOCK_NAMES, sizes):
        if offset < size:
            return name
        offset -= size
    return "sh"


def _decode_v4(data: bytes, max_points: int) -> tuple[Splats, SpzInfo]:
    if len(data) < HEADER_SIZE_V4:
        raise BundleFormatError("spz", "header", f"file ends after {len(data)} of 32 header bytes")
    magic, version, count, sh_degree, bits, flags, num_streams, toc_offset = _header_v4.unpack_from(data)
    _check_common(version, count, sh_degree, bits, max_points)
    if version != 4:
        raise BundleFormatError("spz", "header.version", f"version {version} must be gzip-wrapped")
    sizes = stream_sizes(count, sh_degree, version)
    if num_streams != len(sizes):
        raise BundleFormatError("spz", "header.numStreams", f"{num_streams} streams, expected {len(sizes)}")
    if toc_offset < HEADER_SIZE_V4 or toc_offset + num_streams * TOC_ENTRY_SIZE > len(data):
        raise BundleFormatError("spz", "header.tocByteOffset", f"{toc_offset} is outside the file")
    _check_extensions(data, flags, toc_offset)
    if sum(sizes) > len(data) * MAX_COMPRESSION_RATIO:
        raise BundleFormatError("spz", "header.numPoints", f"{count} splats cannot fit in {len(data)} bytes")
    offset = toc_offset + num_streams * TOC_ENTRY_SIZE
    decompressor = zstandard.ZstdDecompressor(max_window_size=ZSTD_MAX_WINDOW)
    blocks = []
    for i, expected in enumerate(sizes):
        compressed, uncompressed = _toc_entry.unpack_from(data, toc_offset + i * TOC_ENTRY_SIZE)
        name = _BLOCK_NAMES[i]
        if uncompressed != expected:
            raise BundleFormatError("spz", f"toc[{i}].uncompressedSize", f"{uncompressed} for {name}, expected {expected}")
        if compressed > len(data) - offset:
            raise BundleFormatError("spz", f"toc[{i}].compressedSize", f"{name} runs past the end of the file")
        block = _unzstd_bounded(decompressor, data[offset:offset + compressed], expected, name) if expected else b""
        if len(block) != expected:
            raise BundleFormatError("spz", name, f"stream decodes to {len(block)} bytes, expected {expected}")
        blocks.append(block)
        offset += compressed
    return _unpack(blocks, version, count, sh_degree, bits, flags), SpzInfo(version, count, sh_degree, bits, flags)


def _unzstd_bounded(decompressor: zstandard.ZstdDecompressor, chunk: bytes, limit: int, name: str) -> bytes:
    """Decode at most ``limit`` + 1 bytes; a frame's own content-size claim is never trusted for allocation."""
    out = bytearray()
    try:
        with decompressor.stream_reader(io.BytesIO(chunk), read_across_frames=False) as reader:
            while len(out) <= limit:
                piece = reader.read(min(limit + 1 - len(out), 1 << 20))
                if not piece:
                    break
                out += piece
    except (zstandard.ZstdError, MemoryError) as exc:
        raise BundleFormatError("spz", name, f"corrupt zstd stream ({exc})") from None
    return bytes(out)


def _check_extensions(data: bytes, flags: int, toc_offset: int) -> None:
    """Walk the v4 extension records so a malformed one is reported; their contents are skipped."""
    offset = HEADER_SIZE_V4
    if not flags & FLAG_EXTENSIONS:
        return
    while offset < toc_offset:
        if offset + 8 > toc_offset:
            raise BundleFormatError("spz", "extensions", f"record header at byte {offset} crosses the TOC")
        _type, length = struct.unpack_from("<II", data, offset)
        offset += 8 + length
        if offset > toc_offset:
            raise BundleFormatError("spz", "extensions", f"record of {length} bytes runs into the TOC")


def unpack_positions(block: bytes, bits: int) -> np.ndarray:  # N*9 bytes -> [N, 3] float32 metres
    b = np.frombuffer(block, np.uint8).reshape(-1, 3).astype(np.int32)
    fixed = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
    fixed = np.where(fixed & 0x800000, fixed - (1 << 24), fixed)
    return (fixed.astype(np.float64) / (1 << bits)).astype(np.float32).reshape(-1, 3)


def unpack_rotations_smallest_three(block: bytes) -> np.ndarray:  # N*4 bytes -> [N, 4] xyzw
    packed = np.frombuffer(block, "<u4").astype(np.uint32)
    largest = packed >> 30
    q = np.zeros((len(packed), 4), np.float64)
    rest = packed.copy()
    for i in (3, 2, 1, 0):  # the last component written sits in the lowest bits
        here = largest != i
        mag = (rest & ROT_MAG_MAX).astype(np.float64)
        sign = np.where((rest >> 9) & 1, -1.0, 1.0)
        q[:, i] = np.where(here, sign * SQRT1_2 * mag / ROT_MAG_MAX, 0.0)
        rest = np.where(here, rest >> 10, rest)
    sum_sq = (q**2).sum(axis=1)
    q[np.arange(len(q)), largest] = np.sqrt(np.maximum(0.0, 1.0 - sum_sq))
    return q.astype(np.float32)


def unpack_rotations_xyz(block: bytes) -> np.ndarray:  # N*3 bytes -> [N, 4] xyzw
    xyz = np.frombuffer(block, np.uint8).reshape(-1, 3).astype(np.float64) / 127.5 - 1.0
    w = np.sqrt(np.maximum(0.0, 1.0 - (xyz**2).sum(axis=1)))
    return np.concatenate([xyz, w[:, None]], axis=1).astype(np.float32)


def _unpack(blocks: list[bytes], version: int, count: int, sh_degree: int, bits: int, flags: int) -> Splats:
    u8 = lambda b: np.frombuffer(b, np.uint8).astype(np.float64)  # noqa: E731
    k = sh_rest_count(sh_degree)
    sh = ((u8(blocks[5]) - 128.0) / 128.0).reshape(count, k, 3) if sh_degree else None
    rotations = unpack_rotations_xyz(blocks[4]) if version == 2 else unpack_rotations_smallest_three(blocks[4])
    return Splats(
        positions=unpack_positions(blocks[0], bits),
        scales=np.exp(u8(blocks[3]) / 16.0 - 10.0).reshape(count, 3),
        rotations=rotations,
        colors=level_colour(u8(blocks[2])).reshape(count, 3),
        alphas=u8(blocks[1]) / 255.0,
        sh=sh,
        antialiased=bool(flags & FLAG_ANTIALIASED),
    )


__all__ = ["SpzWriteOptions", "SpzInfo", "encode_spz", "decode_spz", "stream_sizes"]
