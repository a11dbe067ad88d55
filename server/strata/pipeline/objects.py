"""Stage "objects": segmentation instances -> movable 3D assets (Gaussians in a local frame + a pose).

1. Support planes (``strata.ops.planes.fit_planes``, RANSAC) on the background point cloud: layer 0's
   completed depth, every pixel.
2. Which instances become objects: non-background instances that are big enough (solid angle at
   least ``min_solid_angle`` of the sphere, at most ``max_solid_angle``) and a *closed depth region*:
   across at least ``closed_share`` of the mask's left, right and top edges the surroundings are
   farther by ``depth_step`` (relative), i.e. the object stands in front of what is behind it. The
   bottom edge is left out: that is where an object meets the floor. A rug or a painting is open
   (flush with its surface) and stays in its layer. The object's side of each edge pixel is read from
   the estimated depth, the outside from the *completed background* (layer 0): a neighbouring asset at
   the same depth (the armchair beside the sofa) does not make the sofa open. Before the test, the
   superpixel segmentation's fragments are joined (``group_fragments``): touching non-background
   instances of one layer whose depths agree along their shared boundary (``group_tolerance``). On 8
   procedural scenes (``bench/objects_detection.py``, estimated depth + segmentation) the two changes
   took the objects found from 15 (8 real) to 32 (21 real).
3. The visible front: every one of the object's pixels lifted to one Gaussian (``strata.ops.lift``:
   pixel-tight Gaussians) from its layer's RGB-D; exactly those pixels leave the layer, so at
   revision 1 the object covers its own pixels and nothing else (the capture-point invariant).
4. The unseen back, completed by a stated assumption (a ``CompletionBackend``; ``COMPLETIONS`` is the
   registry):
   - ``mirror``: mirror symmetry about the object's vertical mid-plane facing the camera: halfway between
     its nearest and farthest visible points along the horizontal viewing direction (percentiles
     ``100 - mirror_percentile`` and ``mirror_percentile``). Seen from above (the camera is at eye
     height, so a sofa, a table or a plant shows its top) that is the object's middle;
   - ``extrude`` (the default): the silhouette swept back to a thickness estimated from the footprint,
     max(visible depth extent, ``extrude_ratio`` x visible width), with a flat back face and side walls.
     bench/objects.py (8 scenes, true depth and instances, 49 objects both completions produced): it
     covers more of the true surface in every scene and places the base better for 36 of 49; the
     Chamfer distance is close to a tie (mirror is lower for 24 of 49; lower in the rooms);
   - ``front_only``: no completion (the ablation);
   - ``image_to_3d``: the slot for an image-to-3D model (multi-view diffusion + reconstruction); not
     bundled: it raises a clear error naming the setting.
   Whatever completion adds is kept only where the capture point cannot see it
   (``hidden_from_capture``: behind the visible surface along each ray).
5. Pose: the local frame's up is the support plane's normal, its +Z faces the camera (horizontally),
   its origin is the base centre: the middle of the completed footprint, on the plane. The
   DreamAnywhere estimate (the mask centroid's ray at the object's 75th-percentile depth, dropped
   onto the plane) is kept in the report (``ray_translation``); bench/objects.py measures both.
   Scale is 1.
6. The object's pixels are taken out of its layer's own mask, so its layer's Gaussians no longer
   hold it: the lower layers' completed background is what a moved object reveals.

Segments whose visible points are farther than ``max_distance`` or span more than ``max_extent``
stay in their layer (a far skyline piece the segmentation called an asset). An object whose lowest visible point is not within ``contact`` of an up-facing plane under it hangs
(a TV on a wall): it keeps ``support_plane: null``, gets no contact shadow and is not snapped.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial.transform import Rotation

from ..bundle.scene_bundle import write_layer_bundle
from ..bundle.splats import Splats
from ..ops.erp import directions_to_erp, erp_pixel_directions
from ..ops.lift import erp_points, quadtree_gaussians
from ..ops.planes import UP, Plane, PlaneFitConfig, fit_planes, support_under
from ..ops.shadows import ShadowConfig
from .errors import StageError
from .object_masks import MaskRefineConfig, MaskRefiner


class ObjectError(StageError):
    pass


@dataclass(frozen=True)
class ObjectConfig:
    enabled: bool = True  # False: no objects (every asset stays in its layer), planes are still fitted
    completion: str = "extrude"  # "extrude" | "mirror" | "front_only" | "image_to_3d" (COMPLETIONS; bench/objects.py)
    min_solid_angle: float = 1e-3  # an object covers at least this share of the sphere (a sofa 3 m away: ~1.5 %)
    max_solid_angle: float = 0.15  # ... and at most this (larger is structure, not a thing to move)
    closed_share: float = 0.5  # share of the left / right / top edge where the surroundings are farther
    depth_step: float = 0.05  # "farther": by this share of the object's depth
    group_tolerance: float = 0.1  # fragments of one layer that touch with depths this close (share) are one candidate; 0 = off (whole instances, e.g. the oracle's)
    group_boundary: int = 8  # ... along at least this many pixel pairs
    closed_against: str = "background"  # the edge's outside read from "background" (layer 0, completed) or "estimate" (the depth estimate; the ablation)
    contact: float = 0.15  # metres (+ 3 % of the distance): the lowest visible point this near a plane rests on it
    mirror_percentile: float = 98.0  # mirror plane: this percentile of the visible points' distance along the view
    extrude_ratio: float = 0.6  # extrusion thickness >= this share of the visible width
    max_distance: float = 60.0  # metres: farther (the median visible point) is scenery, not a thing to move
    max_extent: float = 20.0  # metres: a visible extent larger than this (2nd-98th percentile, any axis) is structure
    max_objects: int = 32  # the largest objects first
    opacity: float = 0.99
    planes: PlaneFitConfig = field(default_factory=PlaneFitConfig)
    shadow: ShadowConfig = field(default_factory=ShadowConfig)
    refine: MaskRefineConfig = field(default_factory=MaskRefineConfig)  # salient-object refinement of each candidate's mask (object_masks.py)

    def validate(self) -> None:
        if self.completion not in COMPLETIONS:
            raise ObjectError("objects.completion", f"unknown '{self.completion}' (available: {', '.join(COMPLETIONS)})")
        if self.completion in UNBUNDLED:  # refused before any stage runs, not after the layered panorama
            raise ObjectError("objects.completion", UNBUNDLED[self.completion])
        if not 0 <= self.min_solid_angle < self.max_solid_angle <= 1:
            raise ObjectError("objects.min_solid_angle", "need 0 <= min_solid_angle < max_solid_angle <= 1")
        if self.closed_against not in ("background", "estimate"):
            raise ObjectError("objects.closed_against", f"unknown '{self.closed_against}' (background | estimate)")
        if not 0 <= self.group_tolerance < 1:
            raise ObjectError("objects.group_tolerance", f"{self.group_tolerance} must be within [0, 1)")
        if self.group_boundary < 1:
            raise ObjectError("objects.group_boundary", f"{self.group_boundary} must be >= 1")
        if not 0 < self.closed_share <= 1:
            raise ObjectError("objects.closed_share", f"{self.closed_share} must be within (0, 1]")
        if not 0 < self.mirror_percentile <= 100:
            raise ObjectError("objects.mirror_percentile", f"{self.mirror_percentile} must be within (0, 100]")
        if not self.extrude_ratio > 0:
            raise ObjectError("objects.extrude_ratio", f"{self.extrude_ratio} must be > 0")
        self.planes.validate()
        self.shadow.validate()
        self.refine.validate()


@dataclass
class FrontSurface:
    """The visible part of one object, in world coordinates."""
    splats: Splats  # one Gaussian per visible pixel
    pixels: np.ndarray  # [N, 2] int (row, column) of each Gaussian's pixel
    view: np.ndarray  # [3] unit, horizontal direction from the camera to the object
    up: np.ndarray  # [3] unit, the support plane's normal (or +Y)
    height: int  # ERP height (pixel footprints)


class CompletionBackend(Protocol):
    """Front surface -> the whole object's Gaussians (front included), world coordinates."""
    def complete(self, front: FrontSurface, config: ObjectConfig) -> Splats: ...


class MirrorCompletion:
    def complete(self, front: FrontSurface, config: ObjectConfig) -> Splats:
        s = front.splats
        along = s.positions.astype(np.float64) @ front.view
        lo, hi = np.percentile(along, [100 - config.mirror_percentile, config.mirror_percentile])
        mid = float(0.5 * (lo + hi))
        back = along < mid
        d = front.view
        mirror = np.eye(3) - 2 * np.outer(d, d)
        pos = s.positions[back].astype(np.float64) + 2 * (mid - along[back])[:, None] * d
        # a reflected Gaussian: M R with one axis flipped again is a rotation with the same covariance
        rot = Rotation.from_quat(s.rotations[back].astype(np.float64)).as_matrix()
        rot = mirror @ rot @ np.diag([-1.0, 1.0, 1.0])
        mirrored = Splats(pos, s.scales[back], Rotation.from_matrix(rot).as_quat(), s.colors[back], s.alphas[back])
        return Splats.concat([s, mirrored])


class ExtrudeCompletion:
    def complete(self, front: FrontSurface, config: ObjectConfig) -> Splats:
        s = front.splats
        p = s.positions.astype(np.float64)
        d = front.view
        side = np.cross(front.up, d)
        along = p @ d
        across = p @ side
        width = float(np.percentile(across, 98) - np.percentile(across, 2))
        near = float(np.percentile(along, 2))
        thickness = max(float(np.percentile(along, 98)) - near, config.extrude_ratio * width)
        back_at = near + thickness
        behind = along < back_at
        parts = [s, Splats(p[behind] + (back_at - along[behind])[:, None] * d, s.scales[behind], s.rotations[behind],
                           s.colors[behind], s.alphas[behind])]
        # side walls: each row's leftmost and rightmost visible pixel swept from its depth to the back face
        rows = front.pixels[:, 0]
        order = np.lexsort((across, rows))
        first = np.r_[True, rows[order][1:] != rows[order][:-1]]
        last = np.r_[rows[order][1:] != rows[order][:-1], True]
        for k in np.concatenate([order[first], order[last]]):
            gap = back_at - along[k]
            step = max(float(np.median(s.scales[:, :2])) * 1.5, 1e-3)
            n = int(min(gap / step, 64))
            if n < 1:
                continue
            t = (np.arange(1, n + 1) / (n + 1) * gap)[:, None]
            parts.append(Splats(p[k] + t * d, np.tile(s.scales[k], (n, 1)), np.tile(s.rotations[k], (n, 1)),
                                np.tile(s.colors[k], (n, 1)), np.full(n, s.alphas[k])))
        return Splats.concat(parts)


class FrontOnly:
    """No completion (the ablation the two assumptions are measured against): the visible surface only."""
    def complete(self, front: FrontSurface, config: ObjectConfig) -> Splats:
        return front.splats


UNBUNDLED = {"image_to_3d": "'image_to_3d' needs an image-to-3D model (multi-view diffusion + reconstruction), which "
                            "this build does not bundle; use 'extrude' or 'mirror'"}


class ImageTo3DCompletion:
    """The slot for an image-to-3D model behind the CompletionBackend interface; no such weights install
    from the registries, so ``ObjectConfig.validate`` refuses it up front."""
    def complete(self, front: FrontSurface, config: ObjectConfig) -> Splats:
        raise ObjectError("objects.completion", UNBUNDLED["image_to_3d"])


COMPLETIONS: dict[str, CompletionBackend] = {"mirror": MirrorCompletion(), "extrude": ExtrudeCompletion(),
                                             "front_only": FrontOnly(), "image_to_3d": ImageTo3DCompletion()}


@dataclass
class SceneObjectAsset:
    id: str  # "obj-<instance id>"
    instance: int
    label: str
    layer: int  # the depth layer it was cut from
    mask: np.ndarray  # [H, W] bool, its pixels
    splats: Splats  # local frame
    transform: dict  # translation, rotation (xyzw), scale
    support: Plane | None
    ray_translation: list[float]  # DreamAnywhere's estimate (mask centroid ray at the object's depth), for the bench
    report: dict


@dataclass
class Extraction:
    planes: list[Plane]
    objects: list[SceneObjectAsset]
    own: list[np.ndarray]  # the layers' own masks with the objects' pixels taken out
    candidates: list[dict]  # every asset instance and why it was or was not made an object
    seconds: float


def background_points(depth0: np.ndarray) -> np.ndarray:  # [H, W] metres (layer 0) -> [M, 3]
    pts = erp_points(depth0).reshape(-1, 3)
    return pts[np.isfinite(pts).all(1) & (np.linalg.norm(pts, axis=1) > 0)]


def closed_share(mask: np.ndarray, depth: np.ndarray, step: float, outside: np.ndarray | None = None) -> float:
    """Share of the mask's left / right / top boundary pixels whose outside neighbour is farther by ``step``
    (columns wrap: the ERP seam). ``outside``: the depth the neighbours are read from (default ``depth``;
    extraction passes the completed background, so a neighbouring asset does not hide what is behind)."""
    outside = depth if outside is None else outside
    pairs = closed = 0
    for dr, dc in ((0, 1), (0, -1), (-1, 0)):
        neighbour = np.roll(mask, (-dr, -dc), axis=(0, 1))  # neighbour[r, c] = mask[r + dr, c + dc]
        nd = np.roll(outside, (-dr, -dc), axis=(0, 1))
        edge = mask & ~neighbour
        if dr == -1:
            edge[0] = False  # no row above the top one
        pairs += int(edge.sum())
        closed += int((edge & (nd > depth * (1 + step))).sum())
    return closed / pairs if pairs else 0.0


def group_fragments(ids: np.ndarray, depth: np.ndarray, instances: list[dict], tolerance: float,
                    min_boundary: int) -> tuple[np.ndarray, list[dict]]:
    """Superpixel segmentation splits a sofa into cushions, arms and shadowed sides: non-background instances
    of one layer that touch (4-neighbours, across the seam) along >= ``min_boundary`` pixel pairs whose depths
    differ by <= ``tolerance`` of the nearer are joined into one candidate (union-find over the pairs).
    -> (ids with each group relabelled to its smallest id, the instance rows of the groups' representatives)."""
    n = int(ids.max()) + 1
    layer_of = np.full(n, -1, np.int64)
    for row in instances:
        if not row["background"] and row.get("layer") and row["id"] < n:
            layer_of[row["id"]] = int(row["layer"])
    pairs = []
    for a, b, da, db in ((ids[:, :], np.roll(ids, -1, axis=1), depth, np.roll(depth, -1, axis=1)),  # right (wraps)
                         (ids[:-1], ids[1:], depth[:-1], depth[1:])):  # down
        touch = (a != b) & (layer_of[a] >= 1) & (layer_of[a] == layer_of[b])
        touch &= np.abs(da - db) <= tolerance * np.minimum(da, db)
        pairs.append(np.stack([np.minimum(a[touch], b[touch]), np.maximum(a[touch], b[touch])], 1))
    pairs = np.concatenate(pairs)
    parent = np.arange(n)
    if len(pairs):
        unique, counts = np.unique(pairs, axis=0, return_counts=True)
        graph = coo_matrix((np.ones(int((counts >= min_boundary).sum())), tuple(unique[counts >= min_boundary].T)), shape=(n, n))
        _, component = connected_components(graph, directed=False)
        first = np.full(n, n, np.int64)
        np.minimum.at(first, component, np.arange(n))  # the smallest id of each component
        parent = np.where(layer_of >= 1, first[component], np.arange(n))
    keep = [row for row in instances if row["id"] >= n or parent[row["id"]] == row["id"]]
    return parent[ids], keep


def hidden_from_capture(whole: Splats, front_count: int, pixels: np.ndarray,  # [F, 2] (row, column) of the front's Gaussians
                        depth: np.ndarray,  # [H, W] the layer's depth, metres
                        ) -> Splats:
    """The completed object less every added Gaussian the capture point could see: the first
    ``front_count`` Gaussians (the visible surface) stay; an added one is kept only where its centre's
    ray meets one of the object's own pixels and it lies behind that pixel's surface by more than its own
    3-sigma extent (+ 2 % of the depth). Completion then never shows at revision 1 (an extruded TV has no
    top face from where the panorama was taken); it is what a moved or walked-around object reveals."""
    h, w = depth.shape
    if whole.count <= front_count:
        return whole
    front_depth = np.full((h, w), np.nan)
    front_depth[pixels[:, 0], pixels[:, 1]] = depth[pixels[:, 0], pixels[:, 1]]
    added = whole.positions[front_count:].astype(np.float64)
    dist = np.linalg.norm(added, axis=1)
    u, v = directions_to_erp(added, w, h)
    col = np.floor(u + 0.5).astype(np.int64) % w
    row = np.clip(np.floor(v + 0.5).astype(np.int64), 0, h - 1)
    surface = front_depth[row, col]
    margin = 3.0 * whole.scales[front_count:].max(axis=1) + 0.02 * dist
    keep = np.concatenate([np.ones(front_count, bool), np.isfinite(surface) & (dist > surface + margin)])
    return Splats(whole.positions[keep], whole.scales[keep], whole.rotations[keep], whole.colors[keep], whole.alphas[keep])


def _solid_angle_weights(h: int) -> np.ndarray:  # [H] share of the sphere of one pixel per row (times W)
    lat = np.pi / 2 - np.pi * (np.arange(h) + 0.5) / h
    return np.cos(lat) / (np.cos(lat).sum())


def extract_objects(rgb: list[np.ndarray], depth: list[np.ndarray], own: list[np.ndarray], ids: np.ndarray,
                    instances: list[dict], reference_depth: np.ndarray, config: ObjectConfig = ObjectConfig(),
                    indoor: bool = True) -> Extraction:
    """``rgb`` / ``depth`` / ``own``: the layered panorama (layer 0 = completed background); ``ids``: [H, W]
    instance ids; ``instances``: layers.json's instance rows (id, label, background, layer, depth_m)."""
    config.validate()
    start = time.perf_counter()
    h, w = ids.shape
    plane_config = config.planes if indoor else PlaneFitConfig(**{**config.planes.__dict__, "outdoor": True})
    planes = fit_planes(background_points(depth[0]), plane_config)
    own = [m.copy() for m in own]
    if config.group_tolerance > 0:
        ids, instances = group_fragments(ids, reference_depth, instances, config.group_tolerance, config.group_boundary)
    row_share = _solid_angle_weights(h) / w
    dirs = erp_pixel_directions(w, h)
    candidates, found = [], []
    shares = np.bincount(ids.ravel(), weights=np.repeat(row_share, w), minlength=int(ids.max()) + 1)
    for row in instances:
        if row["background"] or not row.get("layer"):
            continue
        share = float(shares[row["id"]]) if row["id"] < len(shares) else 0.0
        if not config.min_solid_angle <= share <= config.max_solid_angle:
            candidates.append({"instance": int(row["id"]), "solid_angle": round(share, 5), "closed": None, "object": False})
            continue
        mask = ids == row["id"]
        rows_in = np.flatnonzero(mask.any(axis=1))
        r0, r1 = max(int(rows_in[0]) - 1, 0), min(int(rows_in[-1]) + 2, h)  # its rows (and one either side): all columns, so the seam wraps
        outside = depth[0] if config.closed_against == "background" else reference_depth
        closed = closed_share(mask[r0:r1], reference_depth[r0:r1], config.depth_step, outside[r0:r1])
        ok = closed >= config.closed_share
        candidates.append({"instance": int(row["id"]), "solid_angle": round(share, 5), "closed": round(closed, 3), "object": ok})
        if ok:
            found.append((share, row, mask))
    found.sort(key=lambda x: -x[0])
    objects = []
    refiner = MaskRefiner(config.refine)
    records = {c["instance"]: c for c in candidates}
    for share, row, mask in found[:config.max_objects]:
        layer = int(row["layer"])
        mask, note = refiner.refine(rgb[layer], mask, dirs)
        records[int(row["id"])].update(note)
        if mask is None:  # the network sees no object there (a floor patch, a shelf board)
            records[int(row["id"])]["object"] = False
            continue
        obj = _make_object(row, mask & own[layer], layer, rgb[layer], depth[layer], dirs, planes, config)
        if obj is None:
            continue
        objects.append(obj)
        own[layer] &= ~obj.mask  # exactly the pixels the object's Gaussians stand on: nothing else leaves the layer
    return Extraction(planes, objects, own, candidates, round(time.perf_counter() - start, 3))


def _make_object(row: dict, mask: np.ndarray, layer: int, rgb: np.ndarray, depth: np.ndarray, dirs: np.ndarray,
                 planes: list[Plane], config: ObjectConfig) -> SceneObjectAsset | None:
    h, w = mask.shape
    keep = mask & np.isfinite(depth) & (depth > 0)
    if keep.sum() < 8:
        return None
    # every pixel of the mask is lifted (no stretched-point removal: a pixel taken out of the layer and
    # not given to the object would be a hole at the capture point); strays are handled below
    g = quadtree_gaussians(rgb, depth, keep, color_tol=0.0)  # one per pixel, in row-major order of ``keep``
    pixels = np.argwhere(keep)
    p = g.positions.astype(np.float64)
    lo, hi = np.percentile(p, 2, axis=0), np.percentile(p, 98, axis=0)
    extent = hi - lo
    # stray pixels of the mask at another depth (a sliver of the far background) are not the object
    inside = np.all((p >= lo - 0.1 * extent - 0.02) & (p <= hi + 0.1 * extent + 0.02), axis=1)
    centre = np.median(p, axis=0)
    if np.linalg.norm(centre) > config.max_distance or extent.max() > config.max_extent or inside.sum() < 8:
        return None
    front = Splats(g.positions[inside], g.scales[inside], g.rotations[inside], g.colors[inside], np.full(int(inside.sum()), config.opacity))
    pixels, p = pixels[inside], p[inside]
    low = float(np.percentile(p[:, 1], 2))
    dist = float(np.linalg.norm(centre))
    support = support_under(planes, np.array([centre[0], low, centre[2]]), step_up=config.contact + 0.03 * dist)
    if support is not None and low - support.height_at(centre[0], centre[2]) > config.contact + 0.03 * dist:
        support = None  # hangs above it (a shelf on a wall, a TV)
    up = support.normal if support is not None else UP
    view = centre - (centre @ up) * up
    view /= max(np.linalg.norm(view), 1e-9)
    whole = COMPLETIONS[config.completion].complete(FrontSurface(front, pixels, view, up, h), config)
    whole = hidden_from_capture(whole, front.count, pixels, depth)
    own_pixels = np.zeros(mask.shape, bool)
    own_pixels[pixels[:, 0], pixels[:, 1]] = True
    # local frame: y = up, z towards the camera, x = y cross z; origin at the footprint's middle, on the plane
    z_axis = -view
    x_axis = np.cross(up, z_axis)
    rot = np.stack([x_axis, up, z_axis], axis=1)
    q = whole.positions.astype(np.float64)
    lo, hi = np.percentile(q @ rot, 1, axis=0), np.percentile(q @ rot, 99, axis=0)
    mid = 0.5 * (lo + hi)
    origin = mid[0] * x_axis + mid[2] * z_axis
    if support is not None:
        origin = origin + (support.offset - origin @ up) * up  # on the plane
    else:
        origin = origin + float(np.percentile(q @ up, 2)) * up  # its lowest points (robust to a few stray depths)
    local_pos = (q - origin) @ rot
    local_rot = (Rotation.from_matrix(rot).inv() * Rotation.from_quat(whole.rotations.astype(np.float64))).as_quat()
    local = Splats(local_pos, whole.scales, local_rot, whole.colors, whole.alphas)
    quat = Rotation.from_matrix(rot).as_quat()
    if quat[3] < 0:
        quat = -quat
    # DreamAnywhere: the mask centroid's ray (mean direction) at the object's depth, dropped onto the plane
    ray = dirs[mask].mean(axis=0)
    ray /= np.linalg.norm(ray)
    ray_point = ray * float(row.get("depth_m") or dist)
    if support is not None:
        ray_point = ray_point + (support.offset - ray_point @ up) * up
    transform = {"translation": [float(round(v, 6)) for v in origin], "rotation": [float(round(v, 9)) for v in quat], "scale": 1.0}
    # what the geometry says, for naming (pipeline/naming.py): its size in its own frame (x across the view, y up,
    # z towards the camera), its support's kind and how high its base stands above the floor / ground under it
    floor = support_under(planes, np.array([centre[0], low, centre[2]]), step_up=0.05, lowest=True)
    base = float(np.percentile(q @ up, 2))
    return SceneObjectAsset(f"obj-{int(row['id'])}", int(row["id"]), str(row.get("label", "object")), layer, own_pixels, local,
                            transform, support, [float(v) for v in ray_point],
                            {"front": int(front.count), "completed": int(local.count), "support": support.id if support else None,
                             "size": [round(float(v), 3) for v in (hi - lo)], "support_kind": support.kind if support else None,
                             "above_floor": round(base - floor.height_at(centre[0], centre[2]), 3) if floor is not None else None})


def write_scene_bundle(folder: Path, scene_id: str, prompt: str, settings: dict, lifted: list, extraction: Extraction | None,
                       config: ObjectConfig = ObjectConfig()) -> dict:
    """The bundle: the lifted layers (empty ones left out), the objects (their layer ids follow the kept
    layers; an object whose layer became empty names the nearest kept layer below) and the planes.
    Contact shadows come with the first move (``strata.pipeline.compose.rebake_shadows``)."""
    kept = [k for k, x in enumerate(lifted) if x.splats.count]
    layer_id = {k: f"layer-{order}" for order, k in enumerate(kept)}
    objects = []
    for obj in (extraction.objects if extraction else []):
        below = max(k for k in kept if k <= obj.layer) if any(k <= obj.layer for k in kept) else kept[0]
        # "shadow": null until the object is moved (``compose.rebake_shadows``): at revision 1 the
        # panorama's pixels around it already hold its real shadow
        entry = {"id": obj.id, "label": obj.label, "layer": layer_id[below], "splats": obj.splats,
                 "transform": obj.transform, "support_plane": obj.support.support_json() if obj.support else None,
                 "shadow": None}
        objects.append(entry)
    metrics = {"gaussians": int(sum(x.splats.count for x in lifted)),
               "lift_seconds": round(sum(x.report["seconds"] for x in lifted), 3),
               "removed_stretched": int(sum(x.report.get("removed_nearest_neighbour", 0) + x.report.get("removed_sparse_cell", 0)
                                            for x in lifted))}
    if extraction is not None:
        metrics.update({"objects": len(objects), "planes": len(extraction.planes), "objects_seconds": extraction.seconds,
                        "object_gaussians": int(sum(o["splats"].count for o in objects))})
    return write_layer_bundle(folder, scene_id, prompt, settings, [(lifted[k].name, lifted[k].splats, lifted[k].depth_range) for k in kept],
                              metrics=metrics, objects=objects,
                              planes=[p.to_json() for p in extraction.planes] if extraction is not None else None)
