"""LayerPano3D's Gaussian selector: which already-fitted Gaussians block a new layer's points.

An earlier Gaussian g blocks the new layer where it lies on the same rays as the layer's points and
reaches nearer than them: d_g - max(s_g) < d_p (this contains the plain "nearer" case d_g < d_p).
Such Gaussians are re-activated when the new layer is fitted, so they can be optimised away.

"The same rays" is a hashed grid of directions: the ERP pixel grid of the layer with a pyramid of
wrap-aware max filters over the layer's point depths, window radii growing geometrically (by
sqrt 2). A Gaussian looks up the first level that covers its angular footprint (3 sigma), a level
index logarithmic in its size -- the paper's f(p) = ceil(beta3 * log(p + 1)) hashing: one lookup
per Gaussian, whatever its size. ``blocking_reference`` is the brute-force test over every (Gaussian, point) pair.
"""

from __future__ import annotations

import cv2
import numpy as np

from .erp import directions_to_erp, erp_latitudes, erp_pixel_directions


RATIO = 2 ** 0.5  # window radii grow by this factor from level to level (a window overshoots a footprint by < 41 %)


def level_radii(max_radius: float) -> np.ndarray:
    radii = [0]
    while radii[-1] < max_radius:
        radii.append(max(radii[-1] + 1, int(np.ceil(RATIO ** len(radii)))))
    return np.array(radii)


def _max_pyramid(values: np.ndarray, radii: np.ndarray) -> list[np.ndarray]:
    """Per radius r, the max over the (2r + 1)^2 window (columns wrap, rows clamp at the poles). Each level
    dilates the previous one by the difference of radii (a square window of r1 then one of r2 is one of
    r1 + r2), row and column passes apart: the cost grows with the radius steps, not the radii."""
    h, w = values.shape
    out = []
    current = values.astype(np.float32)
    done = 0
    for r in radii:
        step = int(r) - done
        if step > 0:
            pad = min(step, w)
            wrapped = np.concatenate([current[:, w - pad:], current, current[:, :pad]], axis=1)
            wrapped = cv2.dilate(wrapped, np.ones((1, 2 * step + 1), np.uint8))[:, pad:pad + w]
            current = cv2.dilate(wrapped, np.ones((2 * step + 1, 1), np.uint8))
            done = int(r)
        out.append(current)
    return out


def _max_pyramid_reference(values: np.ndarray, radii: np.ndarray) -> list[np.ndarray]:
    """The same windows, each dilated from the values directly (the slow reference of ``_max_pyramid``)."""
    h, w = values.shape
    out = []
    for r in radii:
        if r == 0:
            out.append(values.astype(np.float32))
            continue
        pad = min(int(r), w)
        wrapped = np.concatenate([values[:, w - pad:], values, values[:, :pad]], axis=1).astype(np.float32)
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * int(r) + 1, 2 * int(r) + 1))
        out.append(cv2.dilate(wrapped, kernel)[:, pad:pad + w])
    return out


def blocking_gaussians(positions: np.ndarray,  # [N, 3] earlier layers' Gaussians, world
                       scales: np.ndarray,  # [N, 3] sigmas
                       depth: np.ndarray,  # [H, W] the new layer's radial depth
                       mask: np.ndarray,  # [H, W] bool: the new layer's points
                       refine: bool = True,  # exact test of the pyramid's candidates (False: the coarse superset)
                       ) -> np.ndarray:  # [N] bool
    h, w = depth.shape
    if not mask.any() or len(positions) == 0:
        return np.zeros(len(positions), bool)
    far = np.where(mask, depth, 0.0).astype(np.float32)  # the farthest new point near each ray (0: none)
    d_g = np.linalg.norm(positions, axis=1)
    u, v = directions_to_erp(positions, w, h)
    col = np.mod(np.round(u).astype(np.int64), w)
    row = np.clip(np.round(v).astype(np.int64), 0, h - 1)
    lat = erp_latitudes(h)[row]
    s_max = scales.max(axis=1)
    radius = 3.0 * s_max / np.maximum(d_g, 1e-9) / (np.pi / h) / np.maximum(np.cos(lat), 1.0 / h)  # pixels
    radius = np.minimum(radius, w / 2)
    radii = level_radii(float(radius.max()) + 1.0)
    pyramid = _max_pyramid(far, radii)
    level = np.searchsorted(radii, np.ceil(radius))  # the first window at least as wide as the footprint
    deepest = np.empty(len(positions), np.float32)
    for k in range(len(radii)):
        sel = level == k
        deepest[sel] = pyramid[k][row[sel], col[sel]]
    candidates = (deepest > 0) & (d_g - s_max < deepest)
    if not refine:
        return candidates
    # the pyramid's square windows hold the footprint with room to spare (more so far from the
    # equator): test each candidate exactly against the points in its window
    dirs = erp_pixel_directions(w, h)
    out = np.zeros(len(positions), bool)
    for i in np.flatnonzero(candidates):
        ry = int(np.ceil(3.0 * s_max[i] / d_g[i] / (np.pi / h))) + 1
        rx = int(min(np.ceil(radius[i]) + 1, w // 2))
        rows = np.arange(max(0, row[i] - ry), min(h, row[i] + ry + 1))
        cols = np.mod(np.arange(col[i] - rx, col[i] + rx + 1), w)
        m = mask[np.ix_(rows, cols)]
        if not m.any():
            continue
        ang = np.arccos(np.clip(dirs[np.ix_(rows, cols)] @ (positions[i] / d_g[i]), -1, 1))
        hit = m & (ang <= 3.0 * s_max[i] / d_g[i]) & (depth[np.ix_(rows, cols)] > d_g[i] - s_max[i])
        out[i] = bool(hit.any())
    return out


def blocking_reference(positions: np.ndarray, scales: np.ndarray, depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Every pair: g blocks if some point p lies inside g's 3-sigma angular footprint with d_g - max(s_g) < d_p."""
    h, w = depth.shape
    dirs = erp_pixel_directions(w, h)[mask]
    d_p = depth[mask].astype(np.float64)
    out = np.zeros(len(positions), bool)
    for i, (p, s) in enumerate(zip(positions.astype(np.float64), scales.astype(np.float64))):
        d_g = np.linalg.norm(p)
        ang = np.arccos(np.clip(dirs @ (p / d_g), -1, 1))
        near = ang <= 3.0 * s.max() / d_g
        out[i] = bool(np.any(d_g - s.max() < d_p[near]))
    return out
