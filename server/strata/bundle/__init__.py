"""The scene bundle: scene.json + SPZ / PLY / .splat payloads (spec: shared-formats/SPEC.md)."""

from .errors import BundleFormatError
from .io import decode_splats, encode_splats, read_splats, sniff_format, write_splats
from .manifest import parse_manifest, read_manifest, validate_manifest, write_manifest
from .splats import SH_C0, Splats, random_splats, sh_rest_count
from .spz import SpzInfo, SpzWriteOptions, decode_spz, encode_spz

__all__ = [
    "BundleFormatError", "Splats", "SH_C0", "SpzInfo", "SpzWriteOptions", "decode_splats", "decode_spz",
    "encode_splats", "encode_spz", "parse_manifest", "random_splats", "read_manifest", "read_splats",
    "sh_rest_count", "sniff_format", "validate_manifest", "write_manifest", "write_splats",
]
