"""Stage "objects": segmentation instances -> movable 3D assets (Gaussians in a local frame + a pose).

This module is the detection and the stage's order; the parts are their own modules, data flowing one
way: detection (here) -> ``object_pose.make_object`` (the visible front lifted, the back completed by
``object_completion``, the pose) -> ``scene_writer.write_scene_bundle`` (the bundle).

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
   took the objects found from 15 (8 real) to 32 (21 real). Each candidate's mask is then refined
   (``object_masks``), and ``object_pose.make_object`` makes the asset or says it is none.
3. The object's pixels are taken out of its layer's own mask, so its layer's Gaussians no longer
   hold it: the lower layers' completed background is what a moved object reveals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..ops.erp import erp_latitudes, erp_pixel_directions
from ..ops.lift import erp_points
from ..ops.planes import Plane, PlaneFitConfig, fit_planes
from ..ops.shadows import ShadowConfig
from .errors import ObjectError
from .lift import LiftConfig
from .object_completion import COMPLETIONS, UNBUNDLED
from .object_masks import MaskRefineConfig, MaskRefiner
from .object_pose import SceneObjectAsset, make_object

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
    lift: LiftConfig = field(default_factory=LiftConfig)  # how the visible surface is lifted (its detail, blocks): the build passes its own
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
        self.lift.validate()
        self.planes.validate()
        self.shadow.validate()
        self.refine.validate()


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


def _solid_angle_weights(h: int) -> np.ndarray:  # [H] share of the sphere of one pixel per row (times W)
    lat = erp_latitudes(h)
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
        obj = make_object(row, mask & own[layer], layer, rgb[layer], depth[layer], dirs, planes, config)
        if obj is None:
            continue
        objects.append(obj)
        own[layer] &= ~obj.mask  # exactly the pixels the object's Gaussians stand on: nothing else leaves the layer
    return Extraction(planes, objects, own, candidates, round(time.perf_counter() - start, 3))
