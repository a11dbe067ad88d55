"""Stage "compose": the scene's first manifest + its ordered, active edits -> a revision.

An edit moves / rotates / scales / hides an object, or hides / shows a layer. Edits are an
append-only log (the server's SQLite, or ``edits.json`` of ``strata edit``), so any revision can be
rebuilt from ``scene.base.json`` and an edit undone.

``compose`` applies the edits in order and places every moved object (no I/O):
- walls: the object's bounding box is pushed out of any wall plane it would stand in (the
  reason is returned, e.g. "inside wall plane-2: pushed back 0.41 m");
- support: its base goes onto the highest floor / ground / table plane under its new position
  (at most ``step_up`` above the requested height, so dropping it from above lands it on the
  table below, and a move along the floor stays on the floor); off every plane's extent it is
  moved back to the nearest one's edge (reason returned); it is turned upright on that plane.
  Scenes without planes keep the object on its own support plane (height only).
``rebake_shadows`` then gives every object that has a contact shadow the shadow of where it now
stands: the file is named by a digest of what it depends on (object file, transform, plane,
shadow settings), so an unmoved object keeps its file, a moved one gets a new small file, and
an undo points back at the old file, byte-identical. Object Gaussians stay in their local frame:
a move rewrites no splat file but the moved object's shadow. ``write_revision`` writes the new
shadow files and then scene.json (atomically), and removes shadow files that neither the new
nor the previous revision names.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..bundle.atomic import write_bytes_atomic
from ..bundle.errors import BundleFormatError
from ..bundle.io import as_stored, encode_splats, read_splats
from ..bundle.manifest import dump_manifest, read_manifest
from ..bundle.splats import Splats
from ..ops.planes import Plane, clamp_out_of_walls, nearest_support, rotation_between, support_under
from ..ops.shadows import ShadowConfig, contact_shadow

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
    if not isinstance(raw[target], str) or raw[target] not in ids:  # a list or object id is unhashable: refused, not a 500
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


@dataclass(frozen=True)
class ComposeConfig:
    step_up: float = 0.05  # metres: a support plane at most this far above the requested base height is still "under" it
    extent_margin: float = 0.1  # metres a support plane's extent is grown by when asking what is under a point
    wall_clearance: float = 0.01  # metres kept between an object and a wall it was pushed out of
    wall_margin: float = 0.3  # metres a wall's extent is grown by when testing which walls an object is near
    shadow: ShadowConfig = field(default_factory=ShadowConfig)


@dataclass
class EditResult:
    target: str
    id: str
    transform: dict | None = None  # the object's transform after snapping
    support: str | None = None  # the id of the plane it rests on (None: none known)
    clamped: str | None = None  # why the placement differs from the request, in words

    def to_json(self) -> dict:
        out: dict = {self.target: self.id}
        if self.target == "object":
            out.update(transform=self.transform, support=self.support, clamped=self.clamped)
        return out


@dataclass
class Composition:
    manifest: dict
    results: list[EditResult]  # one per edit, in order


def _matrix(q) -> np.ndarray:
    return Rotation.from_quat(np.asarray(q, np.float64)).as_matrix()


def _quat(m: np.ndarray) -> list[float]:
    q = Rotation.from_matrix(m).as_quat()
    if q[3] < 0:  # one of the two signs, always the same
        q = -q
    return [float(round(v, 9)) for v in q]


def _box_corners(aabb: dict) -> np.ndarray:  # -> [8, 3]
    lo, hi = np.asarray(aabb["min"], np.float64), np.asarray(aabb["max"], np.float64)
    return np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def place_object(entry: dict, planes: list[Plane], config: ComposeConfig = ComposeConfig()) -> tuple[dict, str | None, str | None]:
    """The entry's requested transform -> (placed transform, support plane id, reason it was clamped)."""
    t = entry["transform"]
    translation = np.asarray(t["translation"], np.float64)
    rot = _matrix(t["rotation"])
    scale = float(t["scale"])
    reasons = []
    support_id = None
    if not planes:
        plane = entry.get("support_plane")
        if plane is not None and plane["normal"][1] > 0.9:  # keep the base on its own plane
            n = np.asarray(plane["normal"], np.float64)
            translation[1] = (plane["offset"] - n[0] * translation[0] - n[2] * translation[2]) / n[1]
        return {"translation": [float(v) for v in translation], "rotation": t["rotation"], "scale": scale}, None, None
    support = None
    if entry.get("support_plane") is not None:  # an object that rests on something (not one hanging on a wall)
        support = support_under(planes, translation, config.step_up, config.extent_margin)
        if support is None:  # requested below every plane there: kept from sinking, onto the lowest
            support = support_under(planes, np.array([translation[0], np.inf, translation[2]]), 0.0, config.extent_margin,
                                    lowest=True)
        if support is None:
            support, moved = nearest_support(planes, translation)
            if support is not None:
                reasons.append(f"no surface under ({translation[0]:.2f}, {translation[2]:.2f}): moved to the edge of "
                               f"{support.id} ({support.kind}), {float(np.hypot(*(moved - translation)[[0, 2]])):.2f} m away")
                translation = moved
        if support is not None:
            rot = rotation_between(rot @ np.array([0.0, 1.0, 0.0]), support.normal) @ rot  # upright on its plane
    corners = _box_corners(entry["local_aabb"]) * scale @ rot.T + translation
    push, walls = clamp_out_of_walls(corners, planes, config.wall_clearance, config.wall_margin)
    if walls:
        translation = translation + push
        reasons.append(f"inside wall {', '.join(walls)}: pushed back {float(np.linalg.norm(push)):.2f} m")
        if support is not None:  # pushed back: it may now stand over another plane's extent
            support = support_under(planes, translation, config.step_up, config.extent_margin) or support
    if support is not None:
        support_id = support.id
        translation[1] = support.height_at(translation[0], translation[2])
        entry["support_plane"] = support.support_json()
    placed = {"translation": [float(round(v, 6)) for v in translation], "rotation": _quat(rot), "scale": scale}
    return placed, support_id, "; ".join(reasons) or None


def compose(base: dict, edits: list[Edit], revision: int, config: ComposeConfig = ComposeConfig()) -> Composition:
    """The manifest of ``revision``: ``base`` with ``edits`` applied in order and each moved object
    placed (``place_object``); base is not modified. Shadow entries are updated by ``rebake_shadows``.
    The ``walkable`` region passes through unchanged: it is the background's (v1 does not recompute it when
    objects move or hide; a moved object's new footprint is not blocked)."""
    manifest = copy.deepcopy(base)
    objects = {o["id"]: o for o in manifest["objects"]}
    layers = {layer["id"]: layer for layer in manifest["layers"]}
    planes = [Plane.from_json(p) for p in manifest.get("planes", [])]
    results = []
    for edit in edits:
        entry = objects[edit.id] if edit.target == "object" else layers[edit.id]
        if edit.visible is not None:
            entry["visible"] = edit.visible
        result = EditResult(edit.target, edit.id)
        if edit.target == "object":
            moved = edit.translation is not None or edit.rotation is not None or edit.scale is not None
            if edit.translation is not None:
                entry["transform"]["translation"] = list(edit.translation)
            if edit.rotation is not None:
                entry["transform"]["rotation"] = list(edit.rotation)
            if edit.scale is not None:
                entry["transform"]["scale"] = edit.scale
            support = None
            if moved:
                entry["transform"], support, result.clamped = place_object(entry, planes, config)
            result.transform = copy.deepcopy(entry["transform"])
            result.support = support
        results.append(result)
    manifest["revision"] = revision
    return Composition(manifest, results)


def shadow_file(entry: dict, config: ShadowConfig) -> str:
    """shadows/<object id>-<digest>.spz: the digest of everything the shadow depends on."""
    key = json.dumps({"file": entry["file"], "count": entry["splat_count"], "transform": entry["transform"],
                      "plane": entry["support_plane"], "shadow": asdict(config)}, sort_keys=True)
    return f"shadows/{entry['id']}-{hashlib.sha256(key.encode()).hexdigest()[:12]}.spz"


def world_points(local: Splats, transform: dict) -> np.ndarray:  # -> [N, 3] world metres
    rot = _matrix(transform["rotation"])
    return local.positions.astype(np.float64) @ rot.T * transform["scale"] + np.asarray(transform["translation"], np.float64)


def shadow_splats(local: Splats, entry: dict, config: ShadowConfig) -> Splats:
    """The contact shadow of the object ``entry`` describes. ``local`` goes through the SPZ encoding first,
    so a shadow made from the Gaussians in memory (at build time) is the one made from the file later."""
    local = as_stored(local)
    plane = entry["support_plane"]
    s = contact_shadow(world_points(local, entry["transform"]), np.asarray(plane["normal"]), plane["offset"], config)
    return Splats(s.positions, s.scales, s.rotations, s.colors, s.alphas)


def rebake_shadows(manifest: dict, folder: Path, config: ShadowConfig = ShadowConfig(),
                   local: dict[str, Splats] | None = None, base: dict | None = None) -> dict[str, Splats]:
    """Point each object's ``shadow`` at the file for where it stands now; -> the files that must be
    written (name -> splats). Objects without a ``shadow`` key, or without a support plane, get none.
    ``local``: object Gaussians already in memory (id -> local splats), read from ``folder`` otherwise.
    ``base``: the scene's first manifest; an object still where it was made (its base transform) keeps its
    base entry's shadow. A generated scene's is null: the panorama's pixels around the object already
    hold its real shadow (a second, added one would darken the capture view); it gets one once moved."""
    writes: dict[str, Splats] = {}
    unmoved = {o["id"]: o for o in base["objects"]} if base is not None else {}
    for entry in manifest["objects"]:
        if "shadow" not in entry:
            continue
        first = unmoved.get(entry["id"])
        if first is not None and first["transform"] == entry["transform"] and (first.get("shadow") is None or (folder / first["shadow"]["file"]).is_file()):
            entry["shadow"] = copy.deepcopy(first.get("shadow"))
            continue
        if entry["support_plane"] is None:
            entry["shadow"] = None
            continue
        name = shadow_file(entry, config)
        if entry["shadow"] is not None and entry["shadow"]["file"] == name and (folder / name).is_file():
            continue
        if (folder / name).is_file():  # made before (an undo, a move back): the same bytes
            count = read_splats(folder / name).count
        else:
            splats = local[entry["id"]] if local and entry["id"] in local else read_splats(folder / entry["file"])
            shadow = shadow_splats(splats, entry, config)
            writes[name] = shadow
            count = shadow.count
        entry["shadow"] = {"file": name, "splat_count": int(count)}
    return writes


def write_revision(folder: Path, manifest: dict, writes: dict[str, Splats], manifest_name: str = "scene.json") -> list[str]:
    """Shadow files first, scene.json last (atomic each); then shadow files no longer named by this
    revision or the one before are removed. -> the files written."""
    folder = Path(folder)
    data = dump_manifest(manifest)  # validated before anything is written
    previous: set[str] = set()
    try:
        previous = {o["shadow"]["file"] for o in read_manifest(folder / manifest_name)["objects"] if o.get("shadow")}
    except (OSError, BundleFormatError):  # no readable previous revision: keep every shadow file there is
        previous = {str(p.relative_to(folder)) for p in (folder / "shadows").glob("*.spz")}
    for name, splats in writes.items():
        write_bytes_atomic(folder / name, encode_splats(splats, "spz"))
    write_bytes_atomic(folder / manifest_name, data)
    keep = previous | {o["shadow"]["file"] for o in manifest["objects"] if o.get("shadow")}
    for path in sorted((folder / "shadows").glob("*.spz")):
        if str(path.relative_to(folder)) not in keep:
            path.unlink(missing_ok=True)
    return [*writes, manifest_name]


def edit_from_json(raw: dict) -> Edit:
    """Rebuild a stored (already validated) edit."""
    target = "object" if "object" in raw else "layer"
    t = raw.get("transform", {})
    return Edit(target, raw[target], tuple(t["translation"]) if "translation" in t else None,
                tuple(t["rotation"]) if "rotation" in t else None, t.get("scale"), raw.get("visible"))


# --- scene folders outside the server: `strata edit` keeps its own append-only log (edits.json) ---

EDIT_LOG = "edits.json"
EDIT_LOG_FORMAT = "strata.edits/1"
BASE_MANIFEST = "scene.base.json"


def read_edit_log(folder: Path) -> list[dict]:
    """The folder's log records, oldest first: {"edit": {...}} or {"undo": true}."""
    path = Path(folder) / EDIT_LOG
    if not path.is_file():
        return []
    raw = json.loads(path.read_text())
    if raw.get("format") != EDIT_LOG_FORMAT or not isinstance(raw.get("records"), list):
        raise EditError("edits.json", f"{path}: not a {EDIT_LOG_FORMAT} log")
    return raw["records"]


def active_edits(records: list[dict]) -> list[Edit]:
    """Replay the log: an undo takes back the newest edit still active."""
    stack: list[Edit] = []
    for record in records:
        if record.get("undo"):
            if stack:
                stack.pop()
        else:
            stack.append(edit_from_json(record["edit"]))
    return stack


def edit_folder(folder: Path, raw_edit: dict | None, config: ComposeConfig = ComposeConfig()) -> tuple[Composition, EditResult | None]:
    """Apply one edit (``None``: undo the newest) to a scene folder: validate (``EditError`` names the
    field and nothing is written), append to edits.json (atomically), recompose, write the revision."""
    folder = Path(folder)
    if not (folder / BASE_MANIFEST).is_file():
        if not (folder / "scene.json").is_file():
            raise EditError("scene", f"{folder}: no scene.json (run `strata generate` first)")
        write_bytes_atomic(folder / BASE_MANIFEST, (folder / "scene.json").read_bytes())
    base = read_manifest(folder / BASE_MANIFEST)
    records = read_edit_log(folder)
    active = active_edits(records)
    if raw_edit is None:
        if not active:
            raise EditError("undo", "there is no edit to undo")
        record: dict = {"undo": True}
    else:
        current = compose(base, active, base["revision"] + len(records), config).manifest
        record = {"edit": parse_edit(raw_edit, current).to_json()}
    records = [*records, record]
    log = {"format": EDIT_LOG_FORMAT, "base_revision": base["revision"], "records": records}
    write_bytes_atomic(folder / EDIT_LOG, (json.dumps(log, indent=1) + "\n").encode())
    edits = active_edits(records)
    composition = compose(base, edits, base["revision"] + len(records), config)
    write_revision(folder, composition.manifest, rebake_shadows(composition.manifest, folder, config.shadow, base=base))
    return composition, (composition.results[-1] if raw_edit is not None else None)
