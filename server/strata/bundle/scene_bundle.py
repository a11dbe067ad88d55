"""A scene bundle on disk: scene.json + payloads. Write (payloads first, manifest last) and load merged splats."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..ops.rasterize_reference import quaternion_to_matrix
from ..ops.sh import rotate_sh
from .io import read_splats, write_splats
from .lod import LodConfig, build_levels, splat_size
from .manifest import FORMAT_VERSION, read_manifest, write_manifest
from .splats import Splats

MANIFEST = "scene.json"


def _aabb(s: Splats) -> dict:
    if s.count == 0:
        return {"min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0]}
    return {"min": [float(v) for v in s.positions.min(0)], "max": [float(v) for v in s.positions.max(0)]}


def write_lod_levels(folder: Path, file: str, splats: Splats, config: LodConfig | None) -> dict | None:
    """A file's coarser levels as <file>.lod<k>.spz beside it; its scene.json "lod" entry (None: no levels)."""
    levels = build_levels(splats, config) if config is not None else []
    if not levels:
        return None
    stem = file[: -len(".spz")] if file.endswith(".spz") else file.rsplit(".", 1)[0]
    entries = []
    for k, level in enumerate(levels, 1):
        name = f"{stem}.lod{k}.spz"
        write_splats(folder / name, level)
        entries.append({"file": name, "splat_count": level.count, "splat_size": splat_size(level)})
    return {"splat_size": splat_size(splats), "levels": entries}


def write_layer_bundle(folder: str | Path, scene_id: str, prompt: str, settings: dict,
                       layers: list[tuple[str, Splats, tuple[float, float]]], metrics: dict | None = None,
                       revision: int = 1, objects: list[dict] | None = None, planes: list[dict] | None = None,
                       lod: LodConfig | None = LodConfig()) -> dict:
    """Write layers (name, splats, depth range) as layers/layer-<order>.spz, objects as
    objects/<id>.spz (each dict: id, label, layer, splats in the object frame, transform,
    support_plane; optional shadow: (file, world-space splats)), each layer's and object's
    coarser levels (bundle/lod.py; ``lod=None``: none), and then scene.json (with the
    support planes, scene.json "planes", when given)."""
    folder = Path(folder)
    entries = []
    for order, (name, splats, depth_range) in enumerate(layers):
        file = f"layers/layer-{order}.spz"
        write_splats(folder / file, splats)
        entries.append({"id": f"layer-{order}", "name": name, "order": order, "depth_range": [float(depth_range[0]), float(depth_range[1])],
                        "file": file, "splat_count": splats.count, "aabb": _aabb(splats), "visible": True})
        if (levels := write_lod_levels(folder, file, splats, lod)) is not None:
            entries[-1]["lod"] = levels
    object_entries = []
    for obj in objects or []:
        file = f"objects/{obj['id']}.spz"
        write_splats(folder / file, obj["splats"])
        entry = {"id": obj["id"], "label": obj["label"], "layer": obj["layer"], "file": file,
                 "splat_count": obj["splats"].count, "local_aabb": _aabb(obj["splats"]),
                 "transform": obj["transform"], "support_plane": obj.get("support_plane"), "visible": True}
        if (levels := write_lod_levels(folder, file, obj["splats"], lod)) is not None:
            entry["lod"] = levels
        if "shadow" in obj:
            entry["shadow"] = None
            if obj["shadow"] is not None:
                shadow_name, shadow = obj["shadow"]
                write_splats(folder / shadow_name, shadow)
                entry["shadow"] = {"file": shadow_name, "splat_count": shadow.count}
        object_entries.append(entry)
    manifest = {
        "format": "strata-scene", "format_version": FORMAT_VERSION, "scene_id": scene_id, "revision": revision,
        "created_at": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"), "prompt": prompt,
        "settings": settings, "layers": entries, "objects": object_entries, "metrics": metrics or {},
    }
    if planes is not None:
        manifest["planes"] = planes
    write_manifest(folder / MANIFEST, manifest)
    return manifest


def object_to_world(s: Splats, t: dict) -> Splats:
    """An object's Gaussians (its local frame) in world space under ``t`` (translation, rotation xyzw, scale)."""
    rot = quaternion_to_matrix(np.asarray([t["rotation"]], np.float64))[0]
    sh = rotate_sh(s.sh, rot).astype(np.float32) if s.sh is not None and s.sh.shape[1] else s.sh  # view-dependent colour turns with it
    return Splats((s.positions.astype(np.float64) @ rot.T * t["scale"] + np.asarray(t["translation"])).astype(np.float32),
                  (s.scales * t["scale"]).astype(np.float32),
                  (Rotation.from_quat(t["rotation"]) * Rotation.from_quat(s.rotations.astype(np.float64))).as_quat().astype(np.float32),
                  s.colors, s.alphas, sh, s.antialiased)


def load_bundle_splats(folder: str | Path, include_hidden: bool = False) -> tuple[dict, Splats]:
    """All visible layers and objects (object transforms applied, with their contact shadows) merged into one world-space Splats."""
    folder = Path(folder)
    manifest = read_manifest(folder / MANIFEST)
    parts: list[Splats] = []
    for layer in manifest["layers"]:
        if include_hidden or layer.get("visible", True):
            parts.append(read_splats(folder / layer["file"]))
    for obj in manifest["objects"]:
        if not (include_hidden or obj.get("visible", True)):
            continue
        parts.append(object_to_world(read_splats(folder / obj["file"]), obj["transform"]))
        if obj.get("shadow"):  # world space already: shown with its object
            parts.append(read_splats(folder / obj["shadow"]["file"]))
    if not parts:
        return manifest, Splats(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0))
    k = max(p.sh.shape[1] for p in parts)
    sh = [np.concatenate([p.sh, np.zeros((p.count, k - p.sh.shape[1], 3), np.float32)], 1) for p in parts]
    merged = Splats(np.concatenate([p.positions for p in parts]), np.concatenate([p.scales for p in parts]),
                    np.concatenate([p.rotations for p in parts]), np.concatenate([p.colors for p in parts]),
                    np.concatenate([p.alphas for p in parts]), np.concatenate(sh) if k else None)
    return manifest, merged
