"""Stage "compose": the scene's first manifest + its ordered, active edits -> the manifest of a revision.

An edit moves / rotates / scales / hides an object, or hides / shows a layer. Edits are an
append-only log (the server's SQLite), so any revision can be rebuilt and an edit undone.
Today composition applies the transforms and visibility; support-plane snapping, contact
shadows and occlusion clean-up join here with the objects stage.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

EDIT_FIELDS = {"object", "layer", "transform", "visible"}
TRANSFORM_FIELDS = {"translation", "rotation", "scale"}
MAX_COORD = 1.0e4  # metres: a move farther than this is a mistake, not a scene
MAX_SCALE = 100.0


class EditError(ValueError):
    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class Edit:
    target: str  # "object" or "layer"
    id: str
    translation: tuple[float, float, float] | None = None
    rotation: tuple[float, float, float, float] | None = None  # unit quaternion x, y, z, w
    scale: float | None = None
    visible: bool | None = None

    def to_json(self) -> dict:
        out: dict = {self.target: self.id}
        transform = {k: v for k, v in (("translation", self.translation), ("rotation", self.rotation), ("scale", self.scale)) if v is not None}
        if transform:
            out["transform"] = {k: list(v) if isinstance(v, tuple) else v for k, v in transform.items()}
        if self.visible is not None:
            out["visible"] = self.visible
        return out


def _finite_list(value, n: int, field: str) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise EditError(field, f"must be a list of {n} numbers")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise EditError(f"{field}[{i}]", "must be a finite number")
        out.append(float(v))
    return out


def parse_edit(raw, manifest: dict, field: str = "edit") -> Edit:
    """Validate one edit against the scene; errors name the field (e.g. ``transform.scale``)."""
    if not isinstance(raw, dict):
        raise EditError(field, "an edit is a JSON object")
    unknown = sorted(set(raw) - EDIT_FIELDS)
    if unknown:
        raise EditError(unknown[0], f"unknown field (known: {', '.join(sorted(EDIT_FIELDS))})")
    if ("object" in raw) == ("layer" in raw):
        raise EditError("object", "name exactly one of 'object' or 'layer'")
    target = "object" if "object" in raw else "layer"
    ids = {o["id"] for o in manifest[f"{target}s"]}
    if raw[target] not in ids:
        raise EditError(target, f"no {target} '{str(raw[target])[:60]}' in this scene")
    edit: dict = {"target": target, "id": raw[target]}
    if "visible" in raw:
        if not isinstance(raw["visible"], bool):
            raise EditError("visible", "must be true or false")
        edit["visible"] = raw["visible"]
    if "transform" in raw:
        if target == "layer":
            raise EditError("transform", "layers cannot be moved, only shown or hidden")
        t = raw["transform"]
        if not isinstance(t, dict) or not t:
            raise EditError("transform", "must be an object with translation, rotation and / or scale")
        unknown = sorted(set(t) - TRANSFORM_FIELDS)
        if unknown:
            raise EditError(f"transform.{unknown[0]}", "unknown field")
        if "translation" in t:
            xyz = _finite_list(t["translation"], 3, "transform.translation")
            if max(abs(v) for v in xyz) > MAX_COORD:
                raise EditError("transform.translation", f"|coordinate| must be <= {MAX_COORD:g} m")
            edit["translation"] = tuple(xyz)
        if "rotation" in t:
            q = _finite_list(t["rotation"], 4, "transform.rotation")
            norm = math.sqrt(sum(c * c for c in q))
            if abs(norm - 1.0) > 1e-3:
                raise EditError("transform.rotation", f"must be a unit quaternion (length {norm:.4f})")
            edit["rotation"] = tuple(c / norm for c in q)
        if "scale" in t:
            s = t["scale"]
            if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or not 0 < s <= MAX_SCALE:
                raise EditError("transform.scale", f"must be a number in (0, {MAX_SCALE:g}]")
            edit["scale"] = float(s)
    if len(edit) == 2:
        raise EditError(field, "the edit changes nothing (give transform and / or visible)")
    return Edit(**edit)


def compose(base: dict, edits: list[Edit], revision: int) -> dict:
    """The manifest of ``revision``: ``base`` with ``edits`` applied in order (base is not modified)."""
    manifest = copy.deepcopy(base)
    objects = {o["id"]: o for o in manifest["objects"]}
    layers = {layer["id"]: layer for layer in manifest["layers"]}
    for edit in edits:
        entry = objects[edit.id] if edit.target == "object" else layers[edit.id]
        if edit.visible is not None:
            entry["visible"] = edit.visible
        if edit.translation is not None:
            entry["transform"]["translation"] = list(edit.translation)
        if edit.rotation is not None:
            entry["transform"]["rotation"] = list(edit.rotation)
        if edit.scale is not None:
            entry["transform"]["scale"] = edit.scale
    manifest["revision"] = revision
    return manifest


def edit_from_json(raw: dict) -> Edit:
    """Rebuild a stored (already validated) edit."""
    target = "object" if "object" in raw else "layer"
    t = raw.get("transform", {})
    return Edit(target, raw[target], tuple(t["translation"]) if "translation" in t else None,
                tuple(t["rotation"]) if "rotation" in t else None, t.get("scale"), raw.get("visible"))
