"""PLY in the 3DGS layout (binary little-endian), read and written.

Properties: x y z, [nx ny nz], f_dc_0..2, f_rest_0..(3K-1) channel-major,
opacity (logit), scale_0..2 (natural log), rot_0..3 (w x y z). The file's frame
is RDF (3DGS / COLMAP), Strata's is RUB: both directions flip y and z
(SPEC.md "PLY").
"""

from __future__ import annotations

import numpy as np

from .errors import BundleFormatError
from .splats import SH_C0, Splats, flip_yz, sh_rest_count

MAX_HEADER_BYTES = 64 * 1024
DEFAULT_MAX_POINTS = 1 << 26

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "<i2", "int16": "<i2", "ushort": "<u2", "uint16": "<u2",
    "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4",
    "float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8",
}


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(p.astype(np.float64), 1e-7, 1.0 - 1e-7)  # keep 0 / 1 finite in the file
    return np.log(p / (1.0 - p))


def encode_ply(splats: Splats) -> bytes:
    """Splats (RUB) -> binary PLY bytes in the 3DGS layout (RDF)."""
    splats.validate_finite("ply")
    rdf = flip_yz(splats)
    k = rdf.sh.shape[1]
    names = ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2"]
    names += [f"f_rest_{i}" for i in range(3 * k)]
    names += ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
    columns = [
        rdf.positions,
        (rdf.colors.astype(np.float64) - 0.5) / SH_C0,
        rdf.sh.transpose(0, 2, 1).reshape(len(rdf.sh), 3 * k),  # [N, K, 3] -> channel-major
        _logit(rdf.alphas)[:, None],
        np.log(rdf.scales.astype(np.float64)),
        rdf.rotations[:, [3, 0, 1, 2]],  # xyzw -> wxyz
    ]
    table = np.concatenate([np.asarray(c, np.float64).reshape(len(rdf.positions), -1) for c in columns], axis=1)
    header = "ply\nformat binary_little_endian 1.0\ncomment strata\n"
    header += f"element vertex {splats.count}\n" + "".join(f"property float {n}\n" for n in names)
    header += "end_header\n"
    return header.encode("ascii") + table.astype("<f4").tobytes()


def _parse_header(data: bytes) -> tuple[list[tuple[str, int, list[tuple[str, str]]]], int]:
    """-> elements [(name, count, [(property, dtype)])], byte offset of the body."""
    end = data.find(b"end_header", 0, MAX_HEADER_BYTES)
    if not data.startswith(b"ply"):
        raise BundleFormatError("ply", "header.magic", "file does not start with 'ply'")
    if end < 0:
        if len(data) >= MAX_HEADER_BYTES:
            raise BundleFormatError("ply", "header", f"no end_header in the first {MAX_HEADER_BYTES} bytes")
        raise BundleFormatError("ply", "header", "truncated: no end_header")
    body = data.find(b"\n", end)
    if body < 0:
        raise BundleFormatError("ply", "header", "truncated after end_header")
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise BundleFormatError("ply", "header", "header is not ASCII") from None
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    fmt = None
    for number, line in enumerate(lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1:2]
            if fmt != ["binary_little_endian"]:
                raise BundleFormatError("ply", "header.format", f"'{' '.join(words[1:])}' (only binary_little_endian)")
        elif words[0] == "element" and len(words) == 3:
            if not words[2].isdigit():
                raise BundleFormatError("ply", f"header.element.{words[1]}", f"count '{words[2]}' is not a number")
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and len(words) == 3 and elements:
            if words[1] not in _PLY_TYPES:
                raise BundleFormatError("ply", f"header.property.{words[2]}", f"unknown type '{words[1]}'")
            if any(words[2] == name for name, _ in elements[-1][2]):
                raise BundleFormatError("ply", f"header.property.{words[2]}", "declared twice")
            elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
        elif words[0] == "property" and len(words) >= 2 and words[1] == "list":
            raise BundleFormatError("ply", f"header line {number}", "list properties are not supported")
        else:
            raise BundleFormatError("ply", f"header line {number}", f"cannot parse '{line[:60]}'")
    if fmt is None:
        raise BundleFormatError("ply", "header.format", "missing format line")
    return elements, body + 1


def decode_ply(data: bytes, max_points: int = DEFAULT_MAX_POINTS) -> Splats:
    """Binary PLY bytes (3DGS layout, RDF) -> Splats (RUB). Raises ``BundleFormatError``."""
    data = bytes(data)
    elements, offset = _parse_header(data)
    vertex = None
    for name, count, props in elements:
        dtype = np.dtype([(p, t) for p, t in props])
        if name == "vertex":
            vertex = (count, dtype, offset)
            break
        offset += count * dtype.itemsize  # elements before the vertices are skipped
    if vertex is None:
        raise BundleFormatError("ply", "header.element.vertex", "no vertex element")
    count, dtype, offset = vertex
    if count > max_points:
        raise BundleFormatError("ply", "header.element.vertex", f"{count} splats exceeds the limit of {max_points}")
    if offset + count * dtype.itemsize > len(data):
        raise BundleFormatError(
            "ply", "body", f"truncated: {count} vertices need {count * dtype.itemsize} bytes, {len(data) - offset} left"
        )
    table = np.frombuffer(data, dtype, count, offset)
    fields = set(dtype.names or ())
    required = ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity"]
    required += [f"scale_{i}" for i in range(3)] + [f"rot_{i}" for i in range(4)]
    for name in required:
        if name not in fields:
            raise BundleFormatError("ply", f"property.{name}", "missing (a 3DGS PLY needs it)")
    rest = [f for f in fields if f.startswith("f_rest_")]
    if any(not f[7:].isdigit() for f in rest):
        raise BundleFormatError("ply", "property.f_rest", "f_rest_ properties must be numbered")
    rest.sort(key=lambda f: int(f[7:]))
    k = len(rest) // 3
    if len(rest) % 3 or k not in [sh_rest_count(d) for d in range(4)] or rest != [f"f_rest_{i}" for i in range(3 * k)]:
        raise BundleFormatError("ply", "property.f_rest", f"{len(rest)} f_rest properties is no SH degree 0-3")
    col = lambda names: np.stack([table[n].astype(np.float64) for n in names], axis=1)  # noqa: E731
    for name in required + rest:
        # opacity = logit(alpha) is +/-inf for alpha 1 / 0, and other writers (splat-transform) do write
        # that; it is a limit, not corruption. NaN anywhere and inf elsewhere are rejected.
        bad = np.isnan(table[name]) if name == "opacity" else ~np.isfinite(table[name])
        if bad.any():
            raise BundleFormatError("ply", f"property.{name}[{int(np.argmax(bad))}]", "value is NaN or infinite")
    rotations = col(["rot_1", "rot_2", "rot_3", "rot_0"])
    norms = np.linalg.norm(rotations, axis=1, keepdims=True)
    if (norms < 1e-12).any():
        raise BundleFormatError("ply", f"property.rot[{int(np.argmax(norms[:, 0] < 1e-12))}]", "quaternion is zero")
    sh = col(rest).reshape(count, 3, k).transpose(0, 2, 1) if k else None
    log_scales = np.clip(col(["scale_0", "scale_1", "scale_2"]), -80.0, 80.0)  # exp stays finite in float32
    rdf = Splats(
        positions=col(["x", "y", "z"]),
        scales=np.exp(log_scales),
        rotations=rotations / norms,
        colors=0.5 + SH_C0 * col(["f_dc_0", "f_dc_1", "f_dc_2"]),
        alphas=_sigmoid(np.clip(table["opacity"].astype(np.float64), -80.0, 80.0)),
        sh=sh,
    )
    return flip_yz(rdf)
