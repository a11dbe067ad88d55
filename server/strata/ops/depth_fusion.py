"""Fusing per-view monocular depth into one equirectangular map (the 360MonoDepth idea).

A monocular model predicts each tangent view up to an unknown affine map of disparity (inverse
depth): d_i^-1 ~ s_i p_i + t_i. The scales and shifts of all views are solved together, by linear
least squares over the pixels where views overlap (they must agree) and, when a metric reference
is given, where each view meets it (weight ``reference_weight``); the aligned views are then blended
with weights that fall to zero at each view's edge, so no seam is left where views meet.
"""

from __future__ import annotations

import numpy as np


def solve_view_alignment(preds: list[np.ndarray],  # per view [H, W] ERP-resampled prediction (disparity-like)
                         weights: list[np.ndarray],  # per view [H, W] blend weight (0 outside the view)
                         reference: np.ndarray | None = None,  # [H, W] metric disparity, or None
                         reference_weight: float = 1.0, stride: int = 2,
                         ) -> tuple[np.ndarray, np.ndarray]:  # scales [V], shifts [V]
    """Least squares for (s_i, t_i): overlaps (s_i p_i + t_i - s_j p_j - t_j)^2 and, with a reference,
    (s_i p_i + t_i - r)^2; without one, view 0 is held at s = 1, t = 0 (a relative result)."""
    v = len(preds)
    rows_a: list[np.ndarray] = []
    rows_b: list[np.ndarray] = []
    sub = (slice(None, None, stride), slice(None, None, stride))
    p = [x[sub].astype(np.float64) for x in preds]
    wts = [x[sub].astype(np.float64) for x in weights]

    def block(i: int, coef_p: np.ndarray, sign: float) -> np.ndarray:
        a = np.zeros((len(coef_p), 2 * v))
        a[:, 2 * i] = sign * coef_p
        a[:, 2 * i + 1] = sign
        return a

    for i in range(v):
        for j in range(i + 1, v):
            both = (wts[i] > 0) & (wts[j] > 0)
            if both.sum() < 8:
                continue
            w = np.sqrt(np.minimum(wts[i][both], wts[j][both]))[:, None]
            a = block(i, p[i][both], 1.0) + block(j, p[j][both], -1.0)
            rows_a.append(a * w)
            rows_b.append(np.zeros(len(a)))
        if reference is not None:
            ref = reference[sub].astype(np.float64)
            m = (wts[i] > 0) & np.isfinite(ref)
            w = np.sqrt(reference_weight * wts[i][m])[:, None]
            rows_a.append(block(i, p[i][m], 1.0) * w)
            rows_b.append(ref[m] * w[:, 0])
    if reference is None:  # gauge: view 0 fixed
        anchor = np.zeros((2, 2 * v))
        anchor[0, 0] = anchor[1, 1] = 1e3
        rows_a.append(anchor)
        rows_b.append(np.array([1e3, 0.0]))
    a = np.concatenate(rows_a)
    b = np.concatenate(rows_b)
    x, *_ = np.linalg.lstsq(a, b, rcond=None)
    return x[0::2], x[1::2]


def blend_views(preds: list[np.ndarray], weights: list[np.ndarray], scales: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    num = np.zeros(preds[0].shape, np.float64)
    den = np.zeros(preds[0].shape, np.float64)
    for p, w, s, t in zip(preds, weights, scales, shifts):
        num += w * (s * p + t)
        den += w
    if (den <= 0).any():
        raise ValueError("views: the tangent views do not cover the whole sphere")
    return num / den
