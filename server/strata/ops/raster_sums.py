"""The colour solve's products with a view's compositing weights, without the matrix: W values in one traversal.

``strata.ops.raster_weights`` builds W (pixels x Gaussians) for the solve's conjugate gradients, which take
W^T W x many times. Where only a few products W v are wanted (the held-out step of
``strata.pipeline.capture.solve_colors`` takes two), storing W costs more than it saves:
``weighted_sums_views`` walks each view's tiles as ``raster_weights._walk`` does and adds each pair's
weight times its Gaussian's values straight into the pixel's sums, in the same order as the products read
the stored rows (so the same floating-point result).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .raster_fast import GaussianParams, RasterCamera, _checked
from .raster_forward import _entry, _pair_alpha, _row_span, _tile_rect
from .raster_project import TILE
from .raster_weights import JIT, _view_lists
from .rasterize_reference import T_MIN


@njit(**JIT)
def _weighted_sums(start, entries, spacked, sbox, tile, tiles_x, width, height, cols, min_w, single, values, out):
    """out[pixel] = sum over the pixel's pairs whose weight reaches ``min_w`` of w values[cols[entry]] (front to
    back, float64 sums; ``single``: each w rounded to float32 first, as the float32 matrix stores it): W values
    in ``_walk``'s traversal, nothing stored."""
    ntiles = start.shape[0] - 1
    k_dim = values.shape[1]
    for t in prange(ntiles):
        tx0, ty0, tx1, ty1, tw, npix = _tile_rect(t, tile, tiles_x, width, height)
        tt = np.ones(npix)
        done = 0
        for k in range(start[t], start[t + 1]):
            e = entries[k]
            x0, x1, y0, y1, u, v, ca, cb, cc, o, floor = _entry(e, sbox, spacked, tx0, ty0, tx1, ty1)
            col = cols[e]
            for py in range(y0, y1 + 1):
                dy = py + 0.5 - v
                row = (py - ty0) * tw - tx0
                xa, xb = _row_span(dy, u, ca, cb, cc, floor, x0, x1)
                for px in range(xa, xb + 1):
                    li = row + px
                    T = tt[li]
                    if T < T_MIN:
                        continue
                    a = _pair_alpha(px + 0.5 - u, dy, ca, cb, cc, o, floor)
                    if a == 0.0:
                        continue
                    w = T * a
                    if w >= min_w:
                        if single:
                            w = np.float64(np.float32(w))
                        pixel = py * width + px
                        for c in range(k_dim):
                            out[pixel, c] += w * values[col, c]
                    T *= 1.0 - a
                    tt[li] = T
                    if T < T_MIN:
                        done += 1
            if done == npix:
                break


def weighted_sums_views(params: GaussianParams, cameras: list[RasterCamera], values: np.ndarray, tile: int = TILE,
                        min_weight: float = 0.0, dtype=np.float64) -> np.ndarray:
    """``render_weights_views(params, cameras, tile, min_weight, dtype)[0] @ values`` ([N, K] -> [pixels, K]
    float64) without building the matrix: one traversal a view, each pair's weight times its Gaussian's row
    (the same sums in the same order as ``WeightProducts``' products, so the same result to the bit)."""
    p = _checked(params)
    values = np.ascontiguousarray(values, np.float64)
    if values.ndim != 2 or values.shape[0] != p.count:
        raise ValueError(f"weighted_sums_views: values has shape {values.shape}, expected ({p.count}, K)")
    single = np.dtype(dtype) == np.float32
    out = []
    for camera in cameras:
        index, start, entries, spacked, sbox, tiles_x = _view_lists(p, camera, tile)
        w, h = camera.width, camera.height
        sums = np.zeros((w * h, values.shape[1]))
        _weighted_sums(start, entries, spacked, sbox, tile, tiles_x, w, h, index, min_weight, single, values, sums)
        out.append(sums)
    return np.concatenate(out) if out else np.zeros((0, values.shape[1]))
