"""One object from its mask: the visible front lifted, the back completed, and its pose.

- The visible front: every one of the object's pixels lifted to one Gaussian (``strata.ops.lift``:
  pixel-tight Gaussians) from its layer's RGB-D; exactly those pixels leave the layer, so at
  revision 1 the object covers its own pixels and nothing else (the capture-point invariant).
- The back: ``object_completion`` (the configured assumption), kept where the capture point cannot see it.
- Pose: the local frame's up is the support plane's normal, its +Z faces the camera (horizontally),
  its origin is the base centre: the middle of the completed footprint, on the plane. The
  DreamAnywhere estimate (the mask centroid's ray at the object's 75th-percentile depth, dropped
  onto the plane) is kept in the report (``ray_translation``); bench/objects.py measures both.
  Scale is 1.

Segments whose visible points are farther than ``max_distance`` or span more than ``max_extent``
are not objects (a far skyline piece the segmentation called an asset). An object whose lowest
visible point is not within ``contact`` of an up-facing plane under it hangs (a TV on a wall): it
keeps ``support_plane: null``, gets no contact shadow and is not snapped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from ..bundle.splats import Splats
from ..ops.lift import quadtree_gaussians
from ..ops.planes import UP, Plane, support_under
from .object_completion import COMPLETIONS, FrontSurface, hidden_from_capture

if TYPE_CHECKING:
    from .objects import ObjectConfig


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


def make_object(row: dict, mask: np.ndarray, layer: int, rgb: np.ndarray, depth: np.ndarray, dirs: np.ndarray,
                 planes: list[Plane], config: ObjectConfig) -> SceneObjectAsset | None:
    h, w = mask.shape
    keep = mask & np.isfinite(depth) & (depth > 0)
    if keep.sum() < 8:
        return None
    # every pixel of the mask is lifted (no stretched-point removal: a pixel taken out of the layer and
    # not given to the object would be a hole at the capture point) as the layers are, smooth pixels merged
    # into blocks and runs (``config.lift``, the build's own LiftConfig); strays are handled below
    lift = config.lift
    g = quadtree_gaussians(rgb, depth, keep, color_tol=lift.detail, plane_tol=lift.plane_tol, max_level=lift.max_level)
    pixels = g.anchors  # a pixel each Gaussian stands on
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
    own_pixels = (g.owner >= 0) & inside[np.maximum(g.owner, 0)]  # the pixels the kept Gaussians stand for
    low = float(np.percentile(p[:, 1], 2))
    dist = float(np.linalg.norm(centre))
    support = support_under(planes, np.array([centre[0], low, centre[2]]), step_up=config.contact + 0.03 * dist)
    if support is not None and low - support.height_at(centre[0], centre[2]) > config.contact + 0.03 * dist:
        support = None  # hangs above it (a shelf on a wall, a TV)
    up = support.normal if support is not None else UP
    view = centre - (centre @ up) * up
    view /= max(np.linalg.norm(view), 1e-9)
    whole = COMPLETIONS[config.completion].complete(FrontSurface(front, pixels, view, up, h), config)
    whole = hidden_from_capture(whole, front.count, np.argwhere(own_pixels), depth)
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
