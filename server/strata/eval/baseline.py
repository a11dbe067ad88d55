"""The single-layer baseline: one Gaussian per panorama pixel at its depth (what WorldGen-style lifting gives)."""

from __future__ import annotations

import numpy as np

from ..bundle.splats import Splats
from ..ops.erp import erp_pixel_directions

FOOTPRINT = 0.6  # tangential sigma in pixel widths: neighbours overlap, so the capture view has no cracks
THICKNESS = 0.1  # sigma along the ray, relative to the tangential one (a disc facing the camera)


def lift_erp_pixels(rgb: np.ndarray,  # [H, W, 3] uint8 sRGB
                    depth: np.ndarray,  # [H, W] float radial metres (non-finite pixels are skipped)
                    ) -> Splats:
    h, w = depth.shape
    d = erp_pixel_directions(w, h)  # [H, W, 3]
    v = (np.arange(h) + 0.5) / h
    lat = np.pi / 2 - np.pi * v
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
        rotations=_matrix_to_quat(rot),
        colors=rgb[keep].astype(np.float64) / 255.0,
        alphas=np.full(len(r), 0.99),
    )


def _matrix_to_quat(m: np.ndarray) -> np.ndarray:  # [N, 3, 3] rotations -> [N, 4] xyzw
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    q = np.zeros((len(m), 4))
    # the numerically safest branch per row (Shepperd's method)
    cases = np.argmax(np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], 1), axis=1)
    for c in range(4):
        s = cases == c
        mm = m[s]
        if c == 0:
            t = np.sqrt(1 + tr[s]) * 2
            q[s] = np.stack([(mm[:, 2, 1] - mm[:, 1, 2]) / t, (mm[:, 0, 2] - mm[:, 2, 0]) / t, (mm[:, 1, 0] - mm[:, 0, 1]) / t, t / 4], 1)
        elif c == 1:
            t = np.sqrt(1 + mm[:, 0, 0] - mm[:, 1, 1] - mm[:, 2, 2]) * 2
            q[s] = np.stack([t / 4, (mm[:, 0, 1] + mm[:, 1, 0]) / t, (mm[:, 0, 2] + mm[:, 2, 0]) / t, (mm[:, 2, 1] - mm[:, 1, 2]) / t], 1)
        elif c == 2:
            t = np.sqrt(1 + mm[:, 1, 1] - mm[:, 0, 0] - mm[:, 2, 2]) * 2
            q[s] = np.stack([(mm[:, 0, 1] + mm[:, 1, 0]) / t, t / 4, (mm[:, 1, 2] + mm[:, 2, 1]) / t, (mm[:, 0, 2] - mm[:, 2, 0]) / t], 1)
        else:
            t = np.sqrt(1 + mm[:, 2, 2] - mm[:, 0, 0] - mm[:, 1, 1]) * 2
            q[s] = np.stack([(mm[:, 0, 2] + mm[:, 2, 0]) / t, (mm[:, 1, 2] + mm[:, 2, 1]) / t, t / 4, (mm[:, 1, 0] - mm[:, 0, 1]) / t], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)
