"""Read / write any supported splat file by content sniffing and extension."""

from __future__ import annotations

import os
from pathlib import Path

from .atomic import write_bytes_atomic
from .dot_splat import decode_splat, encode_splat
from .errors import BundleFormatError
from .gltf import SplatNode, decode_glb_splats, encode_glb
from .ply import decode_ply, encode_ply
from .splats import Splats
from .spz import MAGIC, SpzWriteOptions, decode_spz, encode_spz

FORMATS = ("spz", "ply", "splat", "glb")


def sniff_format(data: bytes, name: str = "") -> str:
    """'spz' | 'ply' | 'splat' | 'glb' from magic bytes; .splat has none, so its extension decides."""
    if data[:4] == b"glTF":
        return "glb"
    if data[:2] == b"\x1f\x8b" or data[:4] == MAGIC.to_bytes(4, "little"):
        return "spz"
    if data[:3] == b"ply":
        return "ply"
    if name.lower().endswith(".splat"):
        return "splat"
    raise BundleFormatError("file", "format", f"'{name or 'data'}' is not SPZ, PLY, .splat or .glb")


def decode_splats(data: bytes, name: str = "") -> Splats:
    fmt = sniff_format(data, name)
    if fmt == "spz":
        return decode_spz(data)[0]
    if fmt == "glb":  # KHR_gaussian_splatting: every splat primitive, merged in world space
        return decode_glb_splats(data)
    return decode_ply(data) if fmt == "ply" else decode_splat(data)


def encode_splats(splats: Splats, fmt: str, spz_options: SpzWriteOptions = SpzWriteOptions()) -> bytes:
    if fmt == "spz":
        return encode_spz(splats, spz_options)
    if fmt == "ply":
        return encode_ply(splats)
    if fmt == "splat":
        return encode_splat(splats)
    if fmt == "glb":
        return encode_glb([SplatNode("splats", splats)])
    raise BundleFormatError("file", "format", f"unknown format '{fmt}' (one of {', '.join(FORMATS)})")


def as_stored(splats: Splats, fmt: str = "spz") -> Splats:
    """``splats`` as a file of ``fmt`` will hold them (encoded and decoded again: the quantisation applied)."""
    return decode_splats(encode_splats(splats, fmt), f"stored.{fmt}")


def read_splats(path: str | os.PathLike[str]) -> Splats:
    path = Path(path)
    return decode_splats(path.read_bytes(), path.name)


def write_splats(path: str | os.PathLike[str], splats: Splats,
                 spz_options: SpzWriteOptions = SpzWriteOptions()) -> None:
    """Write by extension (.spz / .ply / .splat), atomically."""
    path = Path(path)
    write_bytes_atomic(path, encode_splats(splats, path.suffix.lstrip(".").lower(), spz_options))
