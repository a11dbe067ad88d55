"""Contact shadows: a separate set of flat, dark, low-opacity Gaussians on an object's support plane.

The choice (stated in the README): a shadow is its own splat set per object, not baked into the
background's colours, so moving an object rewrites one small file and never touches a layer.

The shadow is ambient occlusion of the plane by the object, not a cast shadow of one light (the
offline scenes have several lamps; DreamAnywhere re-introduces contact shadows for the same
reason: the dilated masks erase the original ones). On a grid over the plane around the object:

    occupancy(cell) = max over the object's Gaussians above the cell of exp(-h / falloff)

(h: the Gaussian's height above the plane, so what touches the plane darkens most, a table top
0.7 m up little), blurred by a Gaussian of ``blur`` metres, and each cell whose opacity
``max_opacity * min(1, gain * blurred)`` exceeds ``min_opacity`` becomes one black Gaussian lying
in the plane, ``lift`` metres above it (in front of the floor's own Gaussians).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from .planes import rotation_between


@dataclass(frozen=True)
class ShadowConfig:
    cell: float = 0.04  # grid cell (and shadow Gaussian spacing), metres
    falloff: float = 0.25  # metres: occupancy of a Gaussian h above the plane is exp(-h / falloff)
    max_height: float = 1.0  # metres: Gaussians higher than this above the plane cast no contact shadow
    blur: float = 0.06  # metres: the penumbra's Gaussian sigma
    max_opacity: float = 0.55
    gain: float = 1.6  # blurred occupancy is scaled by this before the opacity is clipped
    min_opacity: float = 0.02  # cells fainter than this get no Gaussian
    lift: float = 0.004  # metres above the plane
    thickness: float = 0.001  # metres, sigma along the normal

    def validate(self) -> None:
        for name in ("cell", "falloff", "max_height", "blur", "max_opacity", "gain", "thickness"):
            if not getattr(self, name) > 0:
                raise ValueError(f"shadow.{name}: {getattr(self, name)} must be > 0")
        if not self.max_opacity < 1:
            raise ValueError(f"shadow.max_opacity: {self.max_opacity} must be < 1")


@dataclass
class ShadowSplats:
    positions: np.ndarray  # [M, 3] float32 world metres
    scales: np.ndarray  # [M, 3] float32 metres
    rotations: np.ndarray  # [M, 4] float32 xyzw
    colors: np.ndarray  # [M, 3] float32 (black)
    alphas: np.ndarray  # [M] float32 opacity


def contact_shadow(points: np.ndarray,  # [N, 3] float, world metres: the placed object's Gaussian centres
                   normal: np.ndarray,  # [3] unit, the support plane's normal (into free space)
                   offset: float,  # dot(normal, p) = offset on the plane
                   config: ShadowConfig = ShadowConfig()) -> ShadowSplats:
    config.validate()
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    pts = np.asarray(points, np.float64)
    h = pts @ n - offset
    near = (h > -config.max_height) & (h < config.max_height)
    basis = rotation_between(np.array([0.0, 0.0, 1.0]), n)  # columns: plane axis u, plane axis v, normal
    u_axis, v_axis = basis[:, 0], basis[:, 1]
    if not near.any():
        return _empty()
    p, hh = pts[near], np.maximum(h[near], 0.0)
    uv = np.stack([p @ u_axis, p @ v_axis], 1)
    pad = 3.0 * config.blur + config.cell
    # the grid is anchored to multiples of the cell, so the same placement gives the same Gaussians
    lo = np.floor((uv.min(0) - pad) / config.cell).astype(np.int64)
    hi = np.ceil((uv.max(0) + pad) / config.cell).astype(np.int64)
    size = hi - lo + 1
    cells = np.floor(uv / config.cell).astype(np.int64) - lo
    occupancy = np.zeros((size[1], size[0]), np.float64)
    np.maximum.at(occupancy, (cells[:, 1], cells[:, 0]), np.exp(-hh / config.falloff))
    sigma = config.blur / config.cell
    blurred = cv2.GaussianBlur(occupancy, (0, 0), sigmaX=sigma, sigmaY=sigma, borderType=cv2.BORDER_CONSTANT)
    opacity = config.max_opacity * np.minimum(1.0, config.gain * blurred)
    rows, cols = np.nonzero(opacity > config.min_opacity)
    if not len(rows):
        return _empty()
    cu = (cols + lo[0] + 0.5) * config.cell
    cv = (rows + lo[1] + 0.5) * config.cell
    centres = cu[:, None] * u_axis + cv[:, None] * v_axis + (offset + config.lift) * n
    m = len(rows)
    quat = Rotation.from_matrix(basis).as_quat()  # xyzw; the Gaussian's z axis is the plane normal
    side = 0.6 * config.cell  # neighbours overlap, so the shadow has no grid pattern
    return ShadowSplats(centres.astype(np.float32), np.tile([side, side, config.thickness], (m, 1)).astype(np.float32),
                        np.tile(quat, (m, 1)).astype(np.float32), np.zeros((m, 3), np.float32),
                        opacity[rows, cols].astype(np.float32))


def _empty() -> ShadowSplats:
    z = np.zeros((0, 3), np.float32)
    return ShadowSplats(z, z.copy(), np.zeros((0, 4), np.float32), z.copy(), np.zeros(0, np.float32))
