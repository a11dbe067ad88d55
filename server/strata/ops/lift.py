"""Lifting an ERP RGB-D layer to initial 3D Gaussians.

- ``erp_points``: every pixel's 3D point (SPEC convention: direction times radial depth).
- ``stretched_points``: LayerPano3D's two outlier filters, made depth-relative because ERP point
  spacing grows with distance: (1) the nearest neighbour (a scipy KD-tree) farther than
  ``beta1`` pixel footprints; (2) fewer than ``beta2`` points in the point's cell of a grid in
  (column, row, log depth) -- a cell is 2 x 2 pixels and one pixel footprint deep at every distance.
- ``quadtree_gaussians``: the adaptive initialisation. Square blocks of 2^k pixels (k from
  ``max_level`` down to 0) become one Gaussian when every pixel is in the layer, the colours vary
  less than ``color_tol`` and the points lie on a plane within ``plane_tol`` (relative to depth);
  the Gaussian sits at the block's mean point, its axes and extents from the block's point
  covariance (flat along the surface, normal from the plane fit), its colour the block's mean.
  ``color_tol = 0`` keeps one Gaussian per pixel ("pixel-tight"): each then spans its own pixel's
  footprint on the surface, oriented by the depth gradient, so the capture view is already
  nearly exact before any fitting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .erp import erp_pixel_directions

FOOTPRINT = 0.6  # tangential sigma per pixel width: neighbours overlap, so the capture view has no cracks
THICKNESS = 0.15  # sigma along the normal, relative to the smaller tangential sigma
BLOCK_SIGMA = FOOTPRINT * np.sqrt(12.0)  # a uniform square's std is side / sqrt(12): the same overlap for blocks
GRAZING = 4.0  # a pixel's footprint on a grazing surface is capped at this many camera-facing footprints


def erp_points(depth: np.ndarray) -> np.ndarray:  # [H, W] metres -> [H, W, 3]
    h, w = depth.shape
    return erp_pixel_directions(w, h) * depth[..., None].astype(np.float64)


def pixel_angle(height: int) -> float:
    return np.pi / height


@dataclass
class FilterReport:
    input: int
    nearest_neighbour: int  # removed by filter 1
    sparse_cell: int  # removed by filter 2 (of those left by filter 1)


def stretched_points(depth: np.ndarray, mask: np.ndarray, beta1: float = 4.0, beta2: int = 2) -> tuple[np.ndarray, FilterReport]:
    """-> (mask of the pixels that survive both filters, what each filter removed)."""
    h, w = depth.shape
    idx = np.flatnonzero(mask)
    if len(idx) < 2:
        return mask.copy(), FilterReport(len(idx), 0, 0)
    pts = erp_points(depth).reshape(-1, 3)[idx]
    d = depth.ravel()[idx].astype(np.float64)
    r, c = np.divmod(idx, w)
    lat = np.pi / 2 - np.pi * (r + 0.5) / h
    foot = d * pixel_angle(h) * np.maximum(np.cos(lat), 1.0 / h)  # the smaller side of the pixel's footprint
    tree = cKDTree(pts)
    dist, _ = tree.query(pts, k=2, workers=-1)
    keep1 = dist[:, 1] <= beta1 * np.maximum(foot, d * pixel_angle(h) * 0.05)
    # filter 2 on the survivors: a grid in (column / 2, row / 2, log depth / footprint angle)
    cells = np.stack([c // 2, r // 2, np.floor(np.log(d) / (2 * pixel_angle(h))).astype(np.int64)], 1)[keep1]
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    keep2 = counts[inverse.ravel()] >= beta2
    survivors = idx[keep1][keep2]
    out = np.zeros(h * w, bool)
    out[survivors] = True
    return out.reshape(h, w), FilterReport(len(idx), int((~keep1).sum()), int((~keep2).sum()))


def _frame_quaternions(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Rotation with columns x, y, z (orthonormal, right-handed) -> xyzw quaternions."""
    from ..eval.baseline import _matrix_to_quat

    return _matrix_to_quat(np.stack([x, y, z], axis=-1))


def _orthonormal_frame(normal: np.ndarray, hint: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
    x = hint - (hint * n).sum(-1, keepdims=True) * n
    bad = np.linalg.norm(x, axis=-1) < 1e-6
    if bad.any():
        alt = np.where(np.abs(n[bad, 1:2]) < 0.9, np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]))
        x[bad] = alt - (alt * n[bad]).sum(-1, keepdims=True) * n[bad]
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(n, x)
    return x, y, n


@dataclass
class InitGaussians:
    positions: np.ndarray  # [N, 3]
    scales: np.ndarray  # [N, 3] linear sigmas
    rotations: np.ndarray  # [N, 4] xyzw
    colors: np.ndarray  # [N, 3] 0..1
    pixels: np.ndarray  # [N] pixels each Gaussian stands for


def quadtree_gaussians(rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, color_tol: float = 6.0,
                       plane_tol: float = 0.004, max_level: int = 5) -> InitGaussians:
    """Adaptive Gaussians for the pixels in ``mask`` (see the module docstring)."""
    h, w = depth.shape
    pts = erp_points(depth)
    col = rgb.astype(np.float64)
    covered = ~mask.copy()
    out: list[tuple] = []
    levels = range(max_level, -1, -1) if color_tol > 0 else [0]
    for level in levels:
        s = 2 ** level
        hs, ws = h // s, w // s
        if hs == 0 or ws == 0:
            continue
        crop = (slice(0, hs * s), slice(0, ws * s))

        def blocks(a: np.ndarray) -> np.ndarray:  # [H, W, ...] -> [hs, ws, s*s, ...]
            a = a[crop]
            tail = a.shape[2:]
            return a.reshape(hs, s, ws, s, *tail).swapaxes(1, 2).reshape(hs, ws, s * s, *tail)
        free = blocks(~covered).all(axis=2)
        if level == 0:
            ok = free
        else:
            c = blocks(col)
            p = blocks(pts)
            cstd = c.std(axis=2).max(axis=-1)
            mean_p = p.mean(axis=2, keepdims=True)
            q = p - mean_p
            cov = np.einsum("abki,abkj->abij", q, q) / (s * s)
            evals = np.linalg.eigvalsh(cov)
            dist = np.linalg.norm(mean_p[:, :, 0], axis=-1)
            planar = np.sqrt(np.maximum(evals[..., 0], 0)) <= plane_tol * dist
            cdev = np.abs(c - c.mean(axis=2, keepdims=True)).max(axis=(2, 3))  # one odd pixel (a road marking) keeps a block apart
            ok = free & (cstd <= color_tol) & (cdev <= 4.0 * color_tol) & planar
        if not ok.any():
            continue
        bi, bj = np.nonzero(ok)
        cells_p = blocks(pts)[bi, bj]  # [M, s*s, 3]
        cells_c = blocks(col)[bi, bj]
        centre = cells_p.mean(axis=1)
        colour = cells_c.mean(axis=1) / 255.0
        if level == 0:
            # one pixel: its footprint on the surface. The one-sided differences to the neighbours
            # (the smaller of forward / backward, so a depth edge does not tilt it) are the pixel's
            # sides on the surface; the normal is their cross product.
            rr, cc = bi, bj

            def side(a: np.ndarray, b: np.ndarray) -> np.ndarray:
                fwd, back = a - centre, centre - b
                return np.where((np.linalg.norm(fwd, axis=1) < np.linalg.norm(back, axis=1))[:, None], fwd, back)
            pu = side(pts[rr, (cc + 1) % w], pts[rr, (cc - 1) % w])
            pv = side(pts[np.minimum(rr + 1, h - 1), cc], pts[np.maximum(rr - 1, 0), cc])
            d = np.linalg.norm(centre, axis=1)
            ray = centre / np.maximum(d, 1e-9)[:, None]
            lat = np.pi / 2 - np.pi * (rr + 0.5) / h
            facing = d * pixel_angle(h)  # camera-facing pixel height; width is facing * cos(lat)
            normal = np.cross(pv, pu)
            nlen = np.linalg.norm(normal, axis=1)
            cosang = np.abs((normal * ray).sum(1)) / np.maximum(nlen, 1e-12)
            use = (nlen > 0) & (cosang > 1.0 / GRAZING)  # past the cap (a depth edge, a grazing view): face the camera
            x_hint = np.where(use[:, None], pu, np.cross(np.array([0.0, 1.0, 0.0]), ray) + 1e-9)
            x, y, n = _orthonormal_frame(np.where(use[:, None], normal, -ray), x_hint)
            width = np.maximum(facing * np.cos(lat), facing * 0.05)
            sx = np.where(use, np.linalg.norm(pu, axis=1), width)
            sy = np.where(use, np.abs((pv * y).sum(1)), facing)
            cap = GRAZING * facing
            sx = FOOTPRINT * np.clip(sx, 0.05 * facing, cap)
            sy = FOOTPRINT * np.clip(sy, 0.05 * facing, cap)
            sz = THICKNESS * np.minimum(sx, sy)
            out.append((centre, np.stack([sx, sy, sz], 1), _frame_quaternions(x, y, n), colour, np.ones(len(bi))))
        else:
            q = cells_p - centre[:, None]
            cov = np.einsum("mki,mkj->mij", q, q) / (s * s)
            evals, evecs = np.linalg.eigh(cov)  # ascending: normal first
            n, y, x = evecs[:, :, 0], evecs[:, :, 1], evecs[:, :, 2]
            x = x * np.sign(np.einsum("mi,mi->m", np.cross(y, n), x))[:, None]  # right-handed (x = y cross n)
            sx = BLOCK_SIGMA * np.sqrt(np.maximum(evals[:, 2], 0))
            sy = BLOCK_SIGMA * np.sqrt(np.maximum(evals[:, 1], 0))
            floor = 1e-4 * np.linalg.norm(centre, axis=1)
            sx, sy = np.maximum(sx, floor), np.maximum(sy, floor)
            sz = np.maximum(THICKNESS * np.minimum(sx, sy), np.sqrt(np.maximum(evals[:, 0], 0)))
            out.append((centre, np.stack([sx, sy, sz], 1), _frame_quaternions(x, y, n), colour, np.full(len(bi), s * s)))
        mark = np.zeros((hs, ws), bool)
        mark[bi, bj] = True
        covered[crop] |= np.repeat(np.repeat(mark, s, axis=0), s, axis=1)
    # pixels past the last full block row / column (sizes not divisible by 2^max_level) are single pixels
    if (~covered).any():
        rest = ~covered
        sub = quadtree_gaussians(rgb, depth, rest, color_tol=0.0)
        out.append((sub.positions, sub.scales, sub.rotations, sub.colors, sub.pixels))
    if not out:
        z = np.zeros((0, 3))
        return InitGaussians(z, z, np.zeros((0, 4)), z, np.zeros(0))
    return InitGaussians(*(np.concatenate([o[k] for o in out]) for k in range(5)))
