"""The single-layer baseline: one Gaussian per panorama pixel at its depth (what WorldGen-style lifting gives)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..bundle.splats import Splats
from ..ops.erp import erp_latitudes, erp_pixel_directions
from ..ops.lift import FOOTPRINT, THICKNESS  # the lift's own pixel footprint: one convention


def lift_erp_pixels(rgb: np.ndarray,  # [H, W, 3] uint8 sRGB
                    depth: np.ndarray,  # [H, W] float radial metres (non-finite pixels are skipped)
                    ) -> Splats:
    h, w = depth.shape
    d = erp_pixel_directions(w, h)  # [H, W, 3]
    lat = erp_latitudes(h)
    east = np.stack([np.cos(np.linspace(-np.pi, np.pi, w, endpoint=False) + np.pi / w), np.zeros(w),
                     np.sin(np.linspace(-np.pi, np.pi, w, endpoint=False) + np.pi / w)], -1)  # d(theta) direction
    east = np.broadcast_to(east[None], (h, w, 3))
    down = np.cross(d, east)  # along increasing v (image rows)
    down /= np.linalg.norm(down, axis=-1, keepdims=True)
    east = np.cross(down, d)
    keep = np.isfinite(depth) & (depth > 0)
    r = depth[keep].astype(np.float64)
    pix = np.pi / h  # angular pixel height
    sig_v = r * pix * FOOTPRINT
    sig_h = np.maximum(r * pix * np.cos(np.broadcast_to(lat[:, None], (h, w))[keep]), r * pix * 0.05) * FOOTPRINT
    rot = np.stack([east[keep], down[keep], d[keep]], axis=-1)  # columns: local x, y, z (a proper rotation)
    return Splats(
        positions=d[keep] * r[:, None],
        scales=np.stack([sig_h, sig_v, np.minimum(sig_h, sig_v) * THICKNESS], 1),
        rotations=Rotation.from_matrix(rot).as_quat(),
        colors=rgb[keep].astype(np.float64) / 255.0,
        alphas=np.full(len(r), 0.99),
    )
