"""The unseen back of an object, completed by a stated assumption (a ``CompletionBackend``; ``COMPLETIONS``
is the registry the objects stage picks from with ``ObjectConfig.completion``):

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
  bundled: ``ObjectConfig.validate`` refuses it, naming the setting.

Whatever completion adds is kept only where the capture point cannot see it (``hidden_from_capture``:
behind the visible surface along each ray). World coordinates in, world coordinates out; the pose
(``object_pose``) comes after.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from ..bundle.splats import Splats
from ..ops.erp import directions_to_erp
from .errors import ObjectError

if TYPE_CHECKING:
    from .objects import ObjectConfig


@dataclass
class FrontSurface:
    """The visible part of one object, in world coordinates."""
    splats: Splats  # the visible surface: one Gaussian per pixel, or per block / run of smooth pixels (``ops.lift``)
    pixels: np.ndarray  # [N, 2] int (row, column): a pixel each Gaussian stands on (a block's middle)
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


def hidden_from_capture(whole: Splats, front_count: int, pixels: np.ndarray,  # [P, 2] (row, column): every pixel the front stands for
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
