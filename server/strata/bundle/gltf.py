"""Binary glTF 2.0 (.glb) with the KHR_gaussian_splatting extension: export a bundle, import any such file.

Written to the extension's Release Candidate text (KhronosGroup/glTF,
extensions/2.0/Khronos/KHR_gaussian_splatting/README.md, status "Release
Candidate", copyright 2026); the mapping to Strata's splats is SPEC.md section 8.
glTF's frame (right-handed, +Y up, metres) is Strata's RUB, so no axis change.

Export: one node per visible layer, object and contact shadow; an object's
Gaussians stay in its local frame under its transform as the node's TRS (the
spec rotates SH by the node's rotation, as ``object_to_world`` does). Import:
every ``KHR_gaussian_splatting`` point primitive of the default scene, with
its node's local splats and global matrix; ``world_splats`` applies them.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import BundleFormatError
from .splats import SH_C0, Splats, normalized_quaternions

EXTENSION = "KHR_gaussian_splatting"
PREFIX = EXTENSION + ":"
GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
MAX_GLB_BYTES = 2**32 - 1  # the header's length is a uint32
MAX_IMPORT_JSON = 64 * 1024 * 1024
POINTS = 0
FLOAT, UNSIGNED_BYTE, BYTE, UNSIGNED_SHORT, SHORT, UNSIGNED_INT = 5126, 5121, 5120, 5123, 5122, 5125
ARRAY_BUFFER = 34962
_DTYPES = {FLOAT: "<f4", UNSIGNED_BYTE: "u1", BYTE: "i1", UNSIGNED_SHORT: "<u2", SHORT: "<i2", UNSIGNED_INT: "<u4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
# Component types the extension allows per attribute (None: glTF's own rules for POSITION).
_ALLOWED = {
    "ROTATION": ("VEC4", {FLOAT: False, BYTE: True, SHORT: True}),  # type -> normalized required
    "SCALE": ("VEC3", {FLOAT: False, UNSIGNED_BYTE: None, UNSIGNED_SHORT: None}),  # None: either
    "OPACITY": ("SCALAR", {FLOAT: False, UNSIGNED_BYTE: True, UNSIGNED_SHORT: True}),
}
SH_BANDS = (1, 2, 3)


def sh_attribute(degree: int, coef: int) -> str:
    return f"{PREFIX}SH_DEGREE_{degree}_COEF_{coef}"


@dataclass
class SplatNode:
    """One splat primitive: Gaussians in the node's frame, placed by ``matrix`` (column-major glTF, as a 4x4 here)."""

    name: str
    splats: Splats
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))  # [4, 4] float64, local -> world
    extras: dict = field(default_factory=dict)
    trs: dict | None = None  # {translation, rotation xyzw, scale}: written as the node's TRS (export)

    @staticmethod
    def placed(name: str, splats: Splats, t: dict, extras: dict) -> "SplatNode":
        """A node under a scene.json transform (translation, rotation xyzw, uniform scale)."""
        q = np.asarray(t["rotation"], np.float64)
        trs = {"translation": [float(v) for v in t["translation"]], "rotation": [float(v) for v in q / np.linalg.norm(q)],
               "scale": [float(t["scale"])] * 3}
        return SplatNode(name, splats, trs_matrix(trs["translation"], trs["rotation"], trs["scale"]), extras, trs)


def trs_matrix(translation, rotation, scale) -> np.ndarray:  # xyzw quaternion, scalar or [3] scale -> [4, 4]
    from ..ops.rasterize_reference import quaternion_to_matrix

    q = np.asarray(rotation, np.float64)
    m = np.eye(4)
    m[:3, :3] = quaternion_to_matrix((q / np.linalg.norm(q))[None])[0] * np.broadcast_to(np.asarray(scale, np.float64), 3)[None, :]
    m[:3, 3] = translation
    return m


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


# ---------------------------------------------------------------- export

class _Bin:
    """The BIN chunk and its bufferViews / accessors, each view 4-byte aligned."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, values: np.ndarray, gltf_type: str, component: int, normalized: bool = False,
            bounds: bool = False) -> int:
        data = np.ascontiguousarray(values, _DTYPES[component]).tobytes()
        self.views.append({"buffer": 0, "byteOffset": self.size, "byteLength": len(data), "target": ARRAY_BUFFER})
        self.parts.append(data)
        self.size += len(data)
        pad = -self.size % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": int(len(values)), "type": gltf_type}
        if normalized:
            acc["normalized"] = True
        if bounds:  # POSITION needs exact float32 min / max
            v = np.asarray(values, np.float32)
            acc["min"] = [float(x) for x in v.min(0)]
            acc["max"] = [float(x) for x in v.max(0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _primitive(b: _Bin, s: Splats) -> dict:
    attributes = {
        "POSITION": b.add(s.positions, "VEC3", FLOAT, bounds=True),
        "COLOR_0": b.add(np.concatenate([np.floor(srgb_to_linear(s.colors) * 255 + 0.5),
                                         np.floor(np.clip(s.alphas, 0, 1)[:, None] * 255 + 0.5)], 1).astype(np.uint8),
                         "VEC4", UNSIGNED_BYTE, normalized=True),  # the point-cloud fallback: linear colour, opacity
        PREFIX + "SCALE": b.add(s.scales, "VEC3", FLOAT),
        PREFIX + "ROTATION": b.add(normalized_quaternions(s.rotations), "VEC4", FLOAT),
        PREFIX + "OPACITY": b.add(np.clip(s.alphas, 0.0, 1.0), "SCALAR", FLOAT),
        PREFIX + "SH_DEGREE_0_COEF_0": b.add((s.colors.astype(np.float64) - 0.5) / SH_C0, "VEC3", FLOAT),
    }
    start = 0
    for degree in range(1, s.sh_degree + 1):  # 3DGS order within a band is m = -l..l, the spec's order
        for coef in range(2 * degree + 1):
            attributes[sh_attribute(degree, coef)] = b.add(s.sh[:, start + coef], "VEC3", FLOAT)
        start += 2 * degree + 1
    return {"attributes": attributes, "mode": POINTS,
            "extensions": {EXTENSION: {"kernel": "ellipse", "colorSpace": "srgb_rec709_display",
                                       "projection": "perspective", "sortingMethod": "cameraDistance"}}}


def encode_glb(nodes: list[SplatNode], asset_extras: dict | None = None, generator: str = "Strata") -> bytes:
    """A .glb of ``nodes`` (each a node with one point primitive; empty ones become nodes without a mesh)."""
    b = _Bin()
    meshes, gltf_nodes = [], []
    for node in nodes:
        node.splats.validate_finite("glb")
        entry: dict = {"name": node.name}
        m = np.asarray(node.matrix, np.float64)
        if node.trs is not None:
            entry.update(node.trs)
        elif not np.allclose(m, np.eye(4)):
            entry["matrix"] = [float(v) for v in m.T.reshape(-1)]  # glTF stores column-major
        if node.extras:
            entry["extras"] = node.extras
        if node.splats.count:
            entry["mesh"] = len(meshes)
            meshes.append({"name": node.name, "primitives": [_primitive(b, node.splats)]})
        gltf_nodes.append(entry)
    doc: dict = {"asset": {"version": "2.0", "generator": generator}, "extensionsUsed": [EXTENSION],
                 "scene": 0, "scenes": [{"nodes": list(range(len(gltf_nodes)))}], "nodes": gltf_nodes}
    if asset_extras:
        doc["asset"]["extras"] = asset_extras
    if meshes:
        doc.update(meshes=meshes, accessors=b.accessors, bufferViews=b.views, buffers=[{"byteLength": b.size}])
    else:
        doc.pop("extensionsUsed")
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()
    text += b" " * (-len(text) % 4)
    body = b"".join(b.parts)
    total = 12 + 8 + len(text) + (8 + len(body) if meshes else 0)
    if total > MAX_GLB_BYTES:
        raise BundleFormatError("glb", "length", f"{total} bytes is more than a .glb can hold (4 GiB); export layers separately")
    out = [struct.pack("<III", GLB_MAGIC, 2, total), struct.pack("<II", len(text), CHUNK_JSON), text]
    if meshes:
        out += [struct.pack("<II", len(body), CHUNK_BIN), body]
    return b"".join(out)


def bundle_nodes(folder: str | Path, include_hidden: bool = False) -> tuple[dict, list[SplatNode]]:
    """The bundle's layers, objects (local frame under their transform) and shadows as nodes, in the
    order ``load_bundle_splats`` merges them."""
    from .io import read_splats
    from .manifest import read_manifest
    from .scene_bundle import MANIFEST

    folder = Path(folder)
    manifest = read_manifest(folder / MANIFEST)
    nodes = []
    for layer in manifest["layers"]:
        if include_hidden or layer.get("visible", True):
            nodes.append(SplatNode(layer["id"], read_splats(folder / layer["file"]),
                                   extras={"strata": {"kind": "layer", "id": layer["id"], "name": layer["name"],
                                                      "depth_range": layer["depth_range"], "visible": layer.get("visible", True)}}))
    for obj in manifest["objects"]:
        if not (include_hidden or obj.get("visible", True)):
            continue
        nodes.append(SplatNode.placed(obj["id"], read_splats(folder / obj["file"]), obj["transform"],
                                      {"strata": {"kind": "object", "id": obj["id"], "label": obj["label"], "layer": obj["layer"],
                                                  "visible": obj.get("visible", True)}}))
        if obj.get("shadow"):  # world space already
            nodes.append(SplatNode(f"{obj['id']}-shadow", read_splats(folder / obj["shadow"]["file"]),
                                   extras={"strata": {"kind": "shadow", "object": obj["id"]}}))
    return manifest, nodes


def export_bundle_glb(folder: str | Path, include_hidden: bool = False) -> bytes:
    """The bundle at ``folder`` (its current revision) as one .glb."""
    from .. import __version__

    manifest, nodes = bundle_nodes(folder, include_hidden)
    extras = {"strata": {"scene_id": manifest["scene_id"], "revision": manifest["revision"], "prompt": manifest.get("prompt", "")}}
    return encode_glb(nodes, extras, generator=f"Strata {__version__}")


# ---------------------------------------------------------------- import

def _fail(field_: str, message: str) -> None:
    raise BundleFormatError("glb", field_, message)


def parse_glb(data: bytes) -> tuple[dict, bytes]:
    """The JSON document and the BIN chunk (b"" when absent) of a .glb, checked against the container rules."""
    if len(data) < 20:
        _fail("header", f"{len(data)} bytes is shorter than a .glb header")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        _fail("header.magic", "not a binary glTF file (magic is not 'glTF')")
    if version != 2:
        _fail("header.version", f"version {version}; only glTF 2 is read")
    if length > len(data):
        _fail("header.length", f"header says {length} bytes but the file has {len(data)}")
    offset, chunks = 12, []
    while offset + 8 <= length:
        size, kind = struct.unpack_from("<II", data, offset)
        if offset + 8 + size > length:
            _fail(f"chunks[{len(chunks)}].chunkLength", "chunk runs past the end of the file")
        chunks.append((kind, data[offset + 8: offset + 8 + size]))
        offset += 8 + size + (-size % 4)
    if not chunks or chunks[0][0] != CHUNK_JSON:
        _fail("chunks[0]", "the first chunk must be JSON")
    if len(chunks[0][1]) > MAX_IMPORT_JSON:
        _fail("chunks[0]", "JSON chunk over 64 MiB")
    try:
        doc = json.loads(chunks[0][1].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        _fail("chunks[0]", f"JSON does not parse ({exc})")
    if not isinstance(doc, dict):
        _fail("(root)", "the JSON document must be an object")
    if str(doc.get("asset", {}).get("version", "")).split(".")[0] != "2":
        _fail("asset.version", "only glTF 2.x is read")
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == CHUNK_BIN else b""
    return doc, binary


def _item(doc: dict, kind: str, index) -> dict:
    items = doc.get(kind)
    if not isinstance(index, int) or not isinstance(items, list) or not 0 <= index < len(items) or not isinstance(items[index], dict):
        _fail(f"{kind}[{index}]", f"no such {kind[:-1]}")
    return items[index]


def read_accessor(doc: dict, binary: bytes, index: int) -> np.ndarray:
    """Accessor ``index`` as float64 [count, width] (normalized integers mapped as glTF 2.0 section 3.11 says)."""
    acc = _item(doc, "accessors", index)
    where = f"accessors[{index}]"
    component, kind, count = acc.get("componentType"), acc.get("type"), acc.get("count")
    if component not in _DTYPES:
        _fail(f"{where}.componentType", f"{component} is not a glTF component type")
    if kind not in _WIDTH:
        _fail(f"{where}.type", f"'{kind}' is not read here")
    if not isinstance(count, int) or count < 1:
        _fail(f"{where}.count", "must be an integer >= 1")
    if "sparse" in acc:
        _fail(f"{where}.sparse", "sparse accessors are not read")
    if "bufferView" not in acc:
        _fail(f"{where}.bufferView", "an accessor without a bufferView (all zeros) holds no splats")
    view = _item(doc, "bufferViews", acc["bufferView"])
    if view.get("buffer") != 0 or "uri" in _item(doc, "buffers", 0):
        _fail(f"bufferViews[{acc['bufferView']}].buffer", "only the .glb's own BIN chunk is read (no external buffers)")
    dtype = np.dtype(_DTYPES[component])
    width = _WIDTH[kind]
    element = dtype.itemsize * width
    stride = view.get("byteStride") or element
    start = int(view.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
    end = start + stride * (count - 1) + element
    if end > int(view.get("byteOffset", 0)) + int(view.get("byteLength", 0)) or end > len(binary):
        _fail(f"{where}", "runs past the end of its bufferView or the BIN chunk")
    raw = np.ndarray((count, width), dtype, buffer=binary, offset=start, strides=(stride, dtype.itemsize))
    out = raw.astype(np.float64)
    if acc.get("normalized"):
        if component == FLOAT:
            _fail(f"{where}.normalized", "a float accessor cannot be normalized")
        info = np.iinfo(dtype)
        out = np.maximum(out / info.max, -1.0)
    if not np.isfinite(out).all():
        _fail(f"{where}", "holds NaN or infinite values")
    return out


def _checked(doc: dict, binary: bytes, attributes: dict, name: str, where: str, count: int | None) -> np.ndarray:
    if name not in attributes:
        _fail(f"{where}.attributes", f"missing the required attribute {name}")
    index = attributes[name]
    acc = _item(doc, "accessors", index)
    short = name.removeprefix(PREFIX)
    expected = {"POSITION": ("VEC3", None)}.get(short) or _ALLOWED.get(short) or ("VEC3", {FLOAT: False})
    if acc.get("type") != expected[0]:
        _fail(f"{where}.attributes.{name}", f"accessor type must be {expected[0]}, not {acc.get('type')}")
    if expected[1] is not None:
        norm = expected[1].get(acc.get("componentType"), "no")
        if norm == "no" or (norm is not None and bool(acc.get("normalized")) != norm):
            _fail(f"{where}.attributes.{name}", f"component type {acc.get('componentType')}"
                  f"{' normalized' if acc.get('normalized') else ''} is not allowed by {EXTENSION}")
    values = read_accessor(doc, binary, index)
    if count is not None and len(values) != count:
        _fail(f"{where}.attributes.{name}", f"{len(values)} values where POSITION has {count}")
    return values


def _primitive_splats(doc: dict, binary: bytes, prim: dict, where: str) -> Splats:
    ext = prim["extensions"][EXTENSION]
    if not isinstance(ext, dict) or ext.get("kernel") != "ellipse":
        _fail(f"{where}.extensions.{EXTENSION}.kernel", f"kernel {ext.get('kernel')!r} is not read (only 'ellipse')")
    if ext.get("colorSpace") != "srgb_rec709_display":
        _fail(f"{where}.extensions.{EXTENSION}.colorSpace", f"{ext.get('colorSpace')!r}: Strata blends display sRGB; "
              "only 'srgb_rec709_display' is read")
    if ext.get("projection", "perspective") != "perspective":
        _fail(f"{where}.extensions.{EXTENSION}.projection", "only 'perspective' is read")
    if prim.get("mode", 4) != POINTS:
        _fail(f"{where}.mode", f"must be POINTS (0), not {prim.get('mode', 4)}")
    attributes = prim.get("attributes")
    if not isinstance(attributes, dict):
        _fail(f"{where}.attributes", "missing")
    positions = _checked(doc, binary, attributes, "POSITION", where, None)
    n = len(positions)
    rotations = _checked(doc, binary, attributes, PREFIX + "ROTATION", where, n)
    scales = _checked(doc, binary, attributes, PREFIX + "SCALE", where, n)
    opacity = _checked(doc, binary, attributes, PREFIX + "OPACITY", where, n)[:, 0]
    dc = _checked(doc, binary, attributes, PREFIX + "SH_DEGREE_0_COEF_0", where, n)
    if (scales < 0).any():
        _fail(f"{where}.attributes.{PREFIX}SCALE", "scale values must not be negative")
    if ((opacity < 0) | (opacity > 1)).any():
        _fail(f"{where}.attributes.{PREFIX}OPACITY", "opacity outside [0, 1]")
    norms = np.linalg.norm(rotations, axis=1)
    if (norms < 1e-8).any():
        _fail(f"{where}.attributes.{PREFIX}ROTATION", "a quaternion has zero length")
    bands, degree = [], 0
    for d in SH_BANDS:
        present = [sh_attribute(d, c) in attributes for c in range(2 * d + 1)]
        if any(present) and not all(present):
            _fail(f"{where}.attributes.{sh_attribute(d, present.index(False))}", f"SH degree {d} is partly defined")
        if not any(present):
            break
        bands += [_checked(doc, binary, attributes, sh_attribute(d, c), where, n) for c in range(2 * d + 1)]
        degree = d
    for d in SH_BANDS[degree:]:
        if any(sh_attribute(d, c) in attributes for c in range(2 * d + 1)):
            _fail(f"{where}.attributes.{sh_attribute(d, 0)}", f"SH degree {d} without the degrees below it")
    # the smallest positive float32 keeps a zero scale (allowed: a flat Gaussian) readable by Splats
    return Splats(positions, np.maximum(scales, np.finfo(np.float32).tiny), rotations / norms[:, None],
                  0.5 + SH_C0 * dc, opacity, np.stack(bands, 1) if bands else None)


def _node_matrix(node: dict, where: str) -> np.ndarray:
    if "matrix" in node:
        m = np.asarray(node["matrix"], np.float64)
        if m.shape != (16,) or not np.isfinite(m).all():
            _fail(f"{where}.matrix", "must be 16 finite numbers")
        return m.reshape(4, 4).T
    return trs_matrix(node.get("translation", [0, 0, 0]), node.get("rotation", [0, 0, 0, 1]), node.get("scale", [1, 1, 1]))


def decode_glb(data: bytes) -> tuple[dict, list[SplatNode]]:
    """The document and every KHR_gaussian_splatting primitive of its default scene (local splats, global matrix)."""
    doc, binary = parse_glb(data)
    scenes = doc.get("scenes") or []
    roots = _item(doc, "scenes", doc.get("scene", 0)).get("nodes", []) if scenes else list(range(len(doc.get("nodes", []))))
    out: list[SplatNode] = []
    stack = [(r, np.eye(4), 0) for r in reversed(roots)]
    while stack:
        index, parent, depth = stack.pop()
        if depth > 64:
            _fail(f"nodes[{index}]", "node hierarchy deeper than 64 (a cycle?)")
        node = _item(doc, "nodes", index)
        world = parent @ _node_matrix(node, f"nodes[{index}]")
        if "mesh" in node:
            mesh = _item(doc, "meshes", node["mesh"])
            for p, prim in enumerate(mesh.get("primitives", [])):
                if EXTENSION in (prim.get("extensions") or {}):
                    splats = _primitive_splats(doc, binary, prim, f"meshes[{node['mesh']}].primitives[{p}]")
                    out.append(SplatNode(node.get("name", f"node-{index}"), splats, world, node.get("extras") or {}))
        stack += [(c, world, depth + 1) for c in reversed(node.get("children", []))]
    if not out:
        _fail("meshes", f"no {EXTENSION} primitive in the default scene")
    return doc, out


def _decomposed(node: SplatNode) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # A [3, 3], column lengths [3], rotation [3, 3]
    m = np.asarray(node.matrix, np.float64)
    a = m[:3, :3]
    lengths = np.linalg.norm(a, axis=0)
    if not (np.isfinite(lengths).all() and (lengths > 0).all()):
        _fail(f"nodes[{node.name}].matrix", "a column has zero length (not decomposable)")
    rot = a / lengths
    if np.linalg.det(rot) < 0:
        _fail(f"nodes[{node.name}].matrix", "negative scale: splat rendering is undefined for it")
    return a, lengths, rot


def _placed(node: SplatNode, scales: np.ndarray, rotations: np.ndarray, rot: np.ndarray) -> Splats:
    s, m = node.splats, np.asarray(node.matrix, np.float64)
    from ..ops.sh import rotate_sh

    positions = s.positions.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    sh = rotate_sh(s.sh, rot).astype(np.float32) if s.sh.shape[1] else s.sh  # the spec: SH turn with the node
    return Splats(positions, np.maximum(scales, np.finfo(np.float32).tiny), rotations, s.colors, s.alphas, sh, s.antialiased)


def _world_by_covariance(node: SplatNode) -> Splats:
    """The general path (and the reference): covariance A R S S^T R^T A^T, decomposed again by eigh."""
    from scipy.spatial.transform import Rotation

    from ..ops.rasterize_reference import quaternion_to_matrix

    a, _, rot = _decomposed(node)
    s = node.splats
    r = quaternion_to_matrix(s.rotations.astype(np.float64))
    c = a @ r @ (np.square(s.scales.astype(np.float64))[:, :, None] * np.swapaxes(r, 1, 2)) @ a.T
    w, v = np.linalg.eigh(c)
    v[np.linalg.det(v) < 0, :, 0] *= -1  # a proper rotation
    return _placed(node, np.sqrt(np.maximum(w, 0.0)), Rotation.from_matrix(v).as_quat(), rot)


def node_to_world(node: SplatNode) -> Splats:
    """The node's Gaussians under its global matrix: positions, covariances and SH turned as the spec says
    (uniform scale: quaternion product, exact; otherwise ``_world_by_covariance``)."""
    from scipy.spatial.transform import Rotation

    a, lengths, rot = _decomposed(node)
    if not (np.allclose(lengths, lengths[0], rtol=1e-6) and np.allclose(rot.T @ rot, np.eye(3), atol=1e-6)):
        return _world_by_covariance(node)
    s = node.splats
    return _placed(node, s.scales.astype(np.float64) * lengths[0],
                   (Rotation.from_matrix(rot) * Rotation.from_quat(s.rotations.astype(np.float64))).as_quat(), rot)


def world_splats(nodes: list[SplatNode]) -> Splats:
    """All nodes' Gaussians in world space, merged in node order (SH padded to the highest degree)."""
    parts = [node_to_world(n) for n in nodes]
    k = max(p.sh.shape[1] for p in parts)
    sh = [np.concatenate([p.sh, np.zeros((p.count, k - p.sh.shape[1], 3), np.float32)], 1) for p in parts]
    return Splats(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("positions", "scales", "rotations", "colors", "alphas")),
                  np.concatenate(sh) if k else None)


def decode_glb_splats(data: bytes) -> Splats:
    """A .glb's Gaussians merged in world space (what ``strata bundle info`` / ``convert`` read)."""
    return world_splats(decode_glb(data)[1])
