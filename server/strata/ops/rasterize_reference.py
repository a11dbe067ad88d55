"""The reference Gaussian rasteriser: plain, vectorised numpy, CPU. Slow on purpose; fast paths are checked against it.

Per Gaussian: 3D covariance Sigma = R S S^T R^T; EWA projection Sigma' = J W Sigma W^T J^T
(W world -> camera, J the Jacobian of the perspective map at the centre) plus the
LOW_PASS px^2 low-pass (0.1: Mip-Splatting's 2D filter; 3DGS dilates by 0.3); alpha_i(x) = min(0.99, o_i exp(-1/2 d^T Sigma'^-1 d)),
dropped below 1/255; every (pixel, Gaussian) pair is sorted by the Gaussian centre's distance from
the camera (``SORT``) and composited front to back, C = sum_i T_i alpha_i c_i with T_i = prod_{j<i} (1 - alpha_j),
stopping where T falls below 1e-4 (as 3DGS does).

Pixel (col, row) has its centre at image coordinates (col + 0.5, row + 0.5); the camera
looks down its -Z with +Y up, as ``strata.backends.procedural.render.Camera`` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .sh import eval_sh

LOW_PASS = 0.1  # px^2 added to the 2D covariance (Mip-Splatting's 2D filter, about one pixel's box; 3DGS's 0.3 blurred every
# capture view beyond what the colour solve could undo: 1024 px, living room 37.97 -> 39.58 dB, granite lake 31.89 -> 34.04)
FRUSTUM_CLAMP = 1.3  # the projection's Jacobian is taken at the centre clamped to this many half-frusta (as 3DGS)
ALPHA_MIN = 1.0 / 255.0
ALPHA_MAX = 0.99
T_MIN = 1e-4
MAX_RADIUS = 4096  # px; footprints are clipped to the image anyway
SMALL_RADIUS = 12  # px; larger footprints are splatted one by one over their clipped box
# The depth order is the Gaussian centres' distance from the camera, not their view z (3DGS's). The two agree
# but for Gaussians at nearly one depth, which on a surface lifted one Gaussian a pixel is every neighbour
# pair: by view z their order changes with the view's direction, so colours solved on one set of views
# from the capture point composite differently in every other (the blend of two overlapping neighbours
# flips), while by distance the order is the same in every direction from a point. 1024 px, colour solve:
# granite lake photo 34.05 -> 37.18 dB (worst view 25.5 -> 31.1), living room 39.59 -> 41.82 (37.3 -> 40.0).
SORT = "distance"


@dataclass
class RasterOutput:
    rgb: np.ndarray  # [H, W, 3] float64 in [0, 1] (the Gaussians' colour space: sRGB)
    alpha: np.ndarray  # [H, W] accumulated opacity
    depth: np.ndarray  # [H, W] alpha-weighted radial depth of the Gaussian centres (nan where alpha == 0)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:  # [N, 4] xyzw (any length) -> [N, 3, 3]
    return Rotation.from_quat(q).as_matrix()


def project(positions: np.ndarray,  # [N, 3] world metres
            scales: np.ndarray,  # [N, 3] metres
            rotations: np.ndarray,  # [N, 4] xyzw
            cam_rotation: np.ndarray,  # [3, 3] camera -> world
            cam_position: np.ndarray,  # [3]
            focal: float, width: int, height: int, near: float = 0.05,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """-> visible mask [N], image means [N, 2], 2D covariances [N, 2, 2], view depth z [N] (> 0 in front)."""
    world_to_cam = cam_rotation.T
    pc = (positions.astype(np.float64) - cam_position) @ world_to_cam.T
    z = -pc[:, 2]
    visible = z > near
    zs = np.where(visible, z, 1.0)
    u = width / 2 + focal * pc[:, 0] / zs
    v = height / 2 - focal * pc[:, 1] / zs
    rot = quaternion_to_matrix(rotations.astype(np.float64))
    m = rot * scales.astype(np.float64)[:, None, :]  # R S
    cov_world = m @ m.transpose(0, 2, 1)
    cov_cam = world_to_cam @ cov_world @ world_to_cam.T
    # the Jacobian is taken at the centre clamped to FRUSTUM_CLAMP x the frustum (as 3DGS does): a Gaussian far
    # outside the view at a grazing angle would otherwise project to an unbounded ellipse
    lim_x, lim_y = FRUSTUM_CLAMP * (width / 2) / focal, FRUSTUM_CLAMP * (height / 2) / focal
    tx = np.clip(pc[:, 0] / zs, -lim_x, lim_x) * zs
    ty = np.clip(pc[:, 1] / zs, -lim_y, lim_y) * zs
    j = np.zeros((len(positions), 2, 3))
    j[:, 0, 0] = focal / zs
    j[:, 0, 2] = focal * tx / zs**2
    j[:, 1, 1] = -focal / zs
    j[:, 1, 2] = -focal * ty / zs**2
    cov2 = j @ cov_cam @ j.transpose(0, 2, 1)
    cov2[:, 0, 0] += LOW_PASS
    cov2[:, 1, 1] += LOW_PASS
    return visible, np.stack([u, v], 1), cov2, z


def rasterize(positions: np.ndarray, scales: np.ndarray, rotations: np.ndarray,
              colors: np.ndarray,  # [N, 3] base colour (0.5 + C0 f_dc)
              alphas: np.ndarray,  # [N]
              sh: np.ndarray | None,  # [N, K, 3] or None
              cam_rotation: np.ndarray, cam_position: np.ndarray, fov_y_deg: float, width: int, height: int,
              background: tuple[float, float, float] = (0.0, 0.0, 0.0),
              max_pairs: int = 40_000_000) -> RasterOutput:
    focal = height / 2 / np.tan(np.radians(fov_y_deg) / 2)
    visible, mean2, cov2, z = project(positions, scales, rotations, cam_rotation, cam_position, focal, width, height)
    det = cov2[:, 0, 0] * cov2[:, 1, 1] - cov2[:, 0, 1] ** 2
    visible &= det > 1e-12
    lam = 0.5 * (cov2[:, 0, 0] + cov2[:, 1, 1]) + np.sqrt(np.maximum(0.25 * (cov2[:, 0, 0] - cov2[:, 1, 1]) ** 2 + cov2[:, 0, 1] ** 2, 0))
    radius = np.ceil(3.0 * np.sqrt(np.maximum(lam, 0)))
    visible &= (mean2[:, 0] + radius > 0) & (mean2[:, 0] - radius < width) & (mean2[:, 1] + radius > 0) & (mean2[:, 1] - radius < height)
    visible &= alphas > ALPHA_MIN
    idx = np.nonzero(visible)[0]
    inv_det = 1.0 / det[idx]
    conic = np.stack([cov2[idx, 1, 1] * inv_det, -cov2[idx, 0, 1] * inv_det, cov2[idx, 0, 0] * inv_det], 1)
    cam_dir = positions[idx] - cam_position
    cam_dir /= np.linalg.norm(cam_dir, axis=1, keepdims=True) + 1e-30
    rgb = np.maximum(eval_sh(colors[idx].astype(np.float64), None if sh is None else sh[idx], cam_dir), 0.0)
    radial = np.linalg.norm(positions[idx] - cam_position, axis=1)

    # 3-sigma half extents of each ellipse's bounding box, in pixels
    ext = np.ceil(3.0 * np.sqrt(np.stack([cov2[idx, 0, 0], cov2[idx, 1, 1]], 1))).astype(np.int64)
    ext = np.minimum(ext, MAX_RADIUS)
    pixels, pair_alpha, owners = [], [], []

    def splat(g: np.ndarray, px: np.ndarray, py: np.ndarray) -> None:  # g [n], px / py [n, m] candidate pixels
        ddx = px + 0.5 - mean2[idx[g], 0:1]
        ddy = py + 0.5 - mean2[idx[g], 1:2]
        power = -0.5 * (conic[g, 0:1] * ddx * ddx + 2 * conic[g, 1:2] * ddx * ddy + conic[g, 2:3] * ddy * ddy)
        a = np.minimum(ALPHA_MAX, alphas[idx[g], None] * np.exp(np.minimum(power, 0.0)))
        keep = (a >= ALPHA_MIN) & (power <= 0) & (px >= 0) & (px < width) & (py >= 0) & (py < height)
        pixels.append((py * width + px)[keep])
        pair_alpha.append(a[keep])
        owners.append(np.broadcast_to(g[:, None], keep.shape)[keep])
        if sum(len(p) for p in pixels) > max_pairs:
            raise MemoryError(f"more than {max_pairs} pixel-Gaussian pairs; render smaller views")

    base_x = np.floor(mean2[idx, 0]).astype(np.int64)
    base_y = np.floor(mean2[idx, 1]).astype(np.int64)
    small = np.max(ext, axis=1) <= SMALL_RADIUS
    radius = np.max(ext, axis=1)
    for r in np.unique(radius[small]):  # small footprints: one offset grid per radius, all Gaussians at once
        sel = np.nonzero(small & (radius == r))[0]
        span = np.arange(-r, r + 1)
        dx, dy = np.meshgrid(span, span, indexing="xy")
        for chunk in np.array_split(sel, max(1, len(sel) * dx.size // 4_000_000 + 1)):
            splat(chunk, base_x[chunk, None] + dx.ravel()[None, :], base_y[chunk, None] + dy.ravel()[None, :])
    for g in np.nonzero(~small)[0]:  # large footprints: their own box, clipped to the image
        x0, x1 = max(base_x[g] - ext[g, 0], 0), min(base_x[g] + ext[g, 0], width - 1)
        y0, y1 = max(base_y[g] - ext[g, 1], 0), min(base_y[g] + ext[g, 1], height - 1)
        if x0 > x1 or y0 > y1:
            continue
        gy, gx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
        splat(np.array([g]), gx.reshape(1, -1), gy.reshape(1, -1))
    out_rgb = np.tile(np.asarray(background, np.float64), (height * width, 1))
    out_alpha = np.zeros(height * width)
    out_depth = np.full(height * width, np.nan)
    if not pixels or not sum(len(p) for p in pixels):
        return RasterOutput(out_rgb.reshape(height, width, 3), out_alpha.reshape(height, width), out_depth.reshape(height, width))
    pixel = np.concatenate(pixels)
    alpha = np.concatenate(pair_alpha)
    owner = np.concatenate(owners)
    order = np.lexsort((radial[owner], pixel))  # by pixel, then front to back (``SORT``)
    pixel, alpha, owner = pixel[order], alpha[order], owner[order]
    # transmittance before each pair: exclusive cumulative product of (1 - alpha) within each pixel
    log_keep = np.log1p(-alpha)
    csum = np.cumsum(log_keep)
    starts = np.r_[0, np.nonzero(np.diff(pixel))[0] + 1]
    seg_start = np.repeat(starts, np.diff(np.r_[starts, len(pixel)]))
    before = csum - log_keep - np.where(seg_start > 0, csum[seg_start - 1], 0.0)
    trans = np.exp(before)
    weight = np.where(trans >= T_MIN, trans * alpha, 0.0)
    acc = np.bincount(pixel, weight, height * width)
    color = np.stack([np.bincount(pixel, weight * rgb[owner, c], height * width) for c in range(3)], 1)
    dsum = np.bincount(pixel, weight * radial[owner], height * width)
    out_rgb = color + (1 - acc)[:, None] * np.asarray(background, np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        out_depth = np.where(acc > 0, dsum / acc, np.nan)
    return RasterOutput(out_rgb.reshape(height, width, 3), acc.reshape(height, width), out_depth.reshape(height, width))
