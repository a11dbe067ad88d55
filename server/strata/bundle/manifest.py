"""scene.json: validate (JSON Schema + the rules a schema cannot state), read, write atomically.

The schema is ``shared-formats/scene.schema.json``; the extra rules are listed
in SPEC.md "scene.json" and mirrored in ``web/src/format/manifest.ts``.
"""

from __future__ import annotations

import json
import math
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import jsonschema

from .atomic import write_bytes_atomic
from .errors import BundleFormatError
from .walkable import check_walkable

FORMAT_VERSION = 2  # 2 added "lod" (coarser levels per layer / object); version 1 bundles still read
MAX_MANIFEST_BYTES = 4 * 1024 * 1024
UNIT_TOLERANCE = 1e-3  # |‖q‖ - 1| and |‖n‖ - 1| allowed in a manifest


def schema_path() -> Path:
    """shared-formats/scene.schema.json of this checkout (strata is installed editable from it)."""
    path = Path(__file__).resolve().parents[3] / "shared-formats" / "scene.schema.json"
    if not path.is_file():
        raise FileNotFoundError(f"scene schema not found at {path}; install strata from a Strata checkout")
    return path


@lru_cache(maxsize=1)
def _validator() -> jsonschema.Draft202012Validator:
    schema = json.loads(schema_path().read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _path(parts: Any) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(root)"


def _rule(ok: bool, field: str, message: str) -> None:
    if not ok:
        raise BundleFormatError("scene.json", field, message)


def _check_aabb(box: dict, field: str) -> None:
    _rule(all(a <= b for a, b in zip(box["min"], box["max"])), field, "min must be <= max on every axis")


def _check_lod(entry: dict, field: str, version: int, files: set[str]) -> None:
    lod = entry.get("lod")
    if lod is None:
        return
    _rule(version >= 2, f"{field}.lod", "level of detail needs format_version 2")
    count = entry["splat_count"]
    for k, level in enumerate(lod["levels"]):
        _rule(level["file"] not in files, f"{field}.lod.levels[{k}].file", f"file '{level['file']}' is used twice")
        _rule(level["splat_count"] < count, f"{field}.lod.levels[{k}].splat_count",
              f"{level['splat_count']} is not fewer than the finer level's {count}")
        files.add(level["file"])
        count = level["splat_count"]


def validate_manifest(manifest: Any) -> dict:
    """Raise ``BundleFormatError`` naming the first wrong field; return the manifest."""
    errors = sorted(_validator().iter_errors(manifest), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        error = errors[0]
        raise BundleFormatError("scene.json", _path(error.absolute_path), error.message[:300])
    layer_ids: set[str] = set()
    orders: set[int] = set()
    files: set[str] = set()
    for i, layer in enumerate(manifest["layers"]):
        _rule(layer["id"] not in layer_ids, f"layers[{i}].id", f"duplicate layer id '{layer['id']}'")
        _rule(layer["order"] not in orders, f"layers[{i}].order", f"duplicate layer order {layer['order']}")
        _rule(layer["file"] not in files, f"layers[{i}].file", f"file '{layer['file']}' is used twice")
        near, far = layer["depth_range"]
        _rule(near <= far, f"layers[{i}].depth_range", "near must be <= far")
        _check_aabb(layer["aabb"], f"layers[{i}].aabb")
        layer_ids.add(layer["id"])
        orders.add(layer["order"])
        files.add(layer["file"])
    object_ids: set[str] = set()
    for i, obj in enumerate(manifest["objects"]):
        _rule(obj["id"] not in object_ids, f"objects[{i}].id", f"duplicate object id '{obj['id']}'")
        _rule(obj["layer"] in layer_ids, f"objects[{i}].layer", f"no layer '{obj['layer']}'")
        _rule(obj["file"] not in files, f"objects[{i}].file", f"file '{obj['file']}' is used twice")
        _check_aabb(obj["local_aabb"], f"objects[{i}].local_aabb")
        norm = math.sqrt(sum(c * c for c in obj["transform"]["rotation"]))
        _rule(abs(norm - 1) <= UNIT_TOLERANCE, f"objects[{i}].transform.rotation", f"quaternion length {norm:.6f} is not 1")
        plane = obj["support_plane"]
        if plane is not None:
            norm = math.sqrt(sum(c * c for c in plane["normal"]))
            _rule(abs(norm - 1) <= UNIT_TOLERANCE, f"objects[{i}].support_plane.normal", f"length {norm:.6f} is not 1")
        object_ids.add(obj["id"])
        files.add(obj["file"])
    version = manifest["format_version"]
    for kind in ("layers", "objects"):
        for i, entry in enumerate(manifest[kind]):
            _check_lod(entry, f"{kind}[{i}]", version, files)
    for i, obj in enumerate(manifest["objects"]):
        shadow = obj.get("shadow")
        if shadow is not None:
            _rule(shadow["file"] not in files, f"objects[{i}].shadow.file", f"file '{shadow['file']}' is used twice")
            files.add(shadow["file"])
    plane_ids: set[str] = set()
    for i, plane in enumerate(manifest.get("planes", [])):
        _rule(plane["id"] not in plane_ids, f"planes[{i}].id", f"duplicate plane id '{plane['id']}'")
        norm = math.sqrt(sum(c * c for c in plane["normal"]))
        _rule(abs(norm - 1) <= UNIT_TOLERANCE, f"planes[{i}].normal", f"length {norm:.6f} is not 1")
        _check_aabb(plane["extent"], f"planes[{i}].extent")
        plane_ids.add(plane["id"])
    if "walkable" in manifest:
        check_walkable(manifest["walkable"])
    return manifest


def parse_manifest(data: bytes) -> dict:
    if len(data) > MAX_MANIFEST_BYTES:
        raise BundleFormatError("scene.json", "(root)", f"{len(data)} bytes exceeds {MAX_MANIFEST_BYTES}")
    try:
        manifest = json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BundleFormatError("scene.json", "(root)", f"not valid JSON ({exc})") from None
    return validate_manifest(manifest)


def _reject_constant(name: str) -> None:
    raise BundleFormatError("scene.json", "(root)", f"{name} is not a JSON number")


def read_manifest(path: str | os.PathLike[str]) -> dict:
    return parse_manifest(Path(path).read_bytes())


def dump_manifest(manifest: dict) -> bytes:
    validate_manifest(manifest)
    return (json.dumps(manifest, indent=2, sort_keys=False, allow_nan=False) + "\n").encode("utf-8")


def write_manifest(path: str | os.PathLike[str], manifest: dict) -> None:
    """Validate, then write atomically (a reader never sees a half-written scene.json)."""
    write_bytes_atomic(path, dump_manifest(manifest))
