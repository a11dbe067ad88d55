"""antimatter15's ``.splat``: 32 bytes per splat, no header, no SH.

Layout per splat (little-endian): position 3 x float32, scale 3 x float32
(linear), colour RGBA 4 x uint8 (base colour and opacity, x255), rotation
4 x uint8 (w x y z, q * 128 + 128). Converted from 3DGS PLYs without an axis
change, so its frame is RDF like PLY's (SPEC.md ".splat").
"""

from __future__ import annotations

import numpy as np

from .errors import BundleFormatError
from .splats import Splats, flip_yz, to_u8

RECORD_BYTES = 32
DEFAULT_MAX_POINTS = 1 << 26
_record = np.dtype([("position", "<f4", 3), ("scale", "<f4", 3), ("rgba", "u1", 4), ("rot", "u1", 4)])
assert _record.itemsize == RECORD_BYTES



def encode_splat(splats: Splats) -> bytes:
    """Splats (RUB) -> .splat bytes (RDF). SH beyond the base colour is dropped (the format has none)."""
    splats.validate_finite("splat")
    rdf = flip_yz(splats)
    out = np.zeros(rdf.count, _record)
    out["position"] = rdf.positions
    out["scale"] = rdf.scales
    out["rgba"][:, :3] = to_u8(rdf.colors.astype(np.float64) * 255.0)
    out["rgba"][:, 3] = to_u8(np.clip(rdf.alphas.astype(np.float64), 0, 1) * 255.0)
    q = rdf.rotations[:, [3, 0, 1, 2]].astype(np.float64)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    out["rot"] = to_u8(q * 128.0 + 128.0)
    return out.tobytes()


def decode_splat(data: bytes, max_points: int = DEFAULT_MAX_POINTS) -> Splats:
    """.splat bytes (RDF) -> Splats (RUB). Raises ``BundleFormatError``."""
    if len(data) % RECORD_BYTES:
        raise BundleFormatError("splat", "size", f"{len(data)} bytes is not a multiple of {RECORD_BYTES}")
    count = len(data) // RECORD_BYTES
    if count > max_points:
        raise BundleFormatError("splat", "size", f"{count} splats exceeds the limit of {max_points}")
    table = np.frombuffer(data, _record, count)
    for name in ("position", "scale"):
        bad = ~np.isfinite(table[name]).all(axis=1)
        if bad.any():
            raise BundleFormatError("splat", f"{name}[{int(np.argmax(bad))}]", "value is NaN or infinite")
    q = table["rot"].astype(np.float64) - 128.0
    norms = np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(norms > 0, q / np.maximum(norms, 1e-12), np.array([1.0, 0, 0, 0]))  # all-128 bytes: identity
    rdf = Splats(
        positions=table["position"],
        scales=np.abs(table["scale"]),
        rotations=q[:, [1, 2, 3, 0]],
        colors=table["rgba"][:, :3].astype(np.float64) / 255.0,
        alphas=table["rgba"][:, 3].astype(np.float64) / 255.0,
    )
    return flip_yz(rdf)
