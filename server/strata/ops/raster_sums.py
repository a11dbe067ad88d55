"""The colour solve's products with a view's compositing weights, without the matrix: W values in one traversal.

``strata.ops.raster_weights`` builds W (pixels x Gaussians) for the solve's conjugate gradients, which take
W^T W x many times. Where only a few products W v are wanted (the held-out step of
``strata.pipeline.capture.solve_colors`` takes two), storing W costs more than it saves:
``weighted_sums_views`` runs the same walk (``raster_weights._walk``) adding each pair's weight times its
Gaussian's values straight into the pixel's sums, in the order the products read the stored rows (so the
same floating-point result).
"""

from __future__ import annotations

import numpy as np

from .raster_fast import GaussianParams, RasterCamera, _checked
from .raster_project import TILE
from .raster_weights import _view_lists, _walk


def weighted_sums_views(params: GaussianParams, cameras: list[RasterCamera], values: np.ndarray, tile: int = TILE,
                        min_weight: float = 0.0, dtype=np.float64) -> np.ndarray:
    """``render_weights_views(params, cameras, tile, min_weight, dtype)[0] @ values`` ([N, K] -> [pixels, K]
    float64) without building the matrix: one walk a view, each pair's weight times its Gaussian's row (the
    same sums in the same order as ``WeightProducts``' products, so the same result to the bit)."""
    p = _checked(params)
    values = np.ascontiguousarray(values, np.float64)
    if values.ndim != 2 or values.shape[0] != p.count or values.shape[1] == 0:
        raise ValueError(f"weighted_sums_views: values has shape {values.shape}, expected ({p.count}, K > 0)")
    single = np.dtype(dtype) == np.float32
    out = []
    for camera in cameras:
        index, start, entries, spacked, sbox, tiles_x = _view_lists(p, camera, tile)
        w, h = camera.width, camera.height
        sums = np.zeros((w * h, values.shape[1]))
        none_i, none_f = np.zeros(0, np.int64), np.zeros(0)
        _walk(start, entries, spacked, sbox, tile, tiles_x, w, h, index, min_weight, False, 0, np.zeros(0, np.int32), none_i, none_f,
              np.zeros(start.shape[0] - 1, np.int64), none_i, none_i, none_f, np.ones(w * h), values, single, sums)
        out.append(sums)
    return np.concatenate(out) if out else np.zeros((0, values.shape[1]))
