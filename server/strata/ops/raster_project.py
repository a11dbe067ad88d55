"""The fast rasteriser's projection (``strata.ops.raster_fast``): each Gaussian's EWA footprint on the image.

One parallel pass turns the optimised parameters (means, log-scales, quaternions, colours, opacity
logits) into packed 2D data per Gaussian: the image mean, the conic (inverse 2D covariance, the
Jacobian clamped to FRUSTUM_CLAMP = 1.3x the frustum, plus LOW_PASS (0.1) px^2, both from
``rasterize_reference``), opacity, clamped colour, radial depth and the pixel box the reference rasteriser enumerates;
and the depth order's key (``z_out``): the centre's distance from the camera (``rasterize_reference.SORT``). Also the packed layout's slot indices
and the shared numba settings, which the forward, backward and weights passes read.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .rasterize_reference import ALPHA_MIN, FRUSTUM_CLAMP, LOW_PASS, MAX_RADIUS, SMALL_RADIUS

TILE = 16
NEAR = 0.05
JIT = dict(parallel=True, cache=True, error_model="numpy", fastmath=False)
# per-Gaussian packed 2D data: u, v, conic A, B, C, opacity, r, g, b, radial depth, and the power below which
# alpha < 1/255 (less a margin: exp is then skipped only where the exact test would drop the pair anyway)
_U, _V, _A, _B, _C, _O, _R, _G, _BL, _D, _P = range(11)
_NP = 11
# per-Gaussian 2D gradient slots: u, v, A, B, C, r, g, b, opacity
_NG = 9


@njit(cache=True, error_model="numpy", fastmath=False)
def _rotation(qx, qy, qz, qw, out):  # normalised quaternion -> out [3, 3]
    out[0, 0] = 1 - 2 * (qy * qy + qz * qz)
    out[0, 1] = 2 * (qx * qy - qw * qz)
    out[0, 2] = 2 * (qx * qz + qw * qy)
    out[1, 0] = 2 * (qx * qy + qw * qz)
    out[1, 1] = 1 - 2 * (qx * qx + qz * qz)
    out[1, 2] = 2 * (qy * qz - qw * qx)
    out[2, 0] = 2 * (qx * qz - qw * qy)
    out[2, 1] = 2 * (qy * qz + qw * qx)
    out[2, 2] = 1 - 2 * (qx * qx + qy * qy)


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _mul_abt(a, b, out):  # out = a b^T, all [3, 3]
    for r in range(3):
        for c in range(3):
            s = 0.0
            for k in range(3):
                s += a[r, k] * b[c, k]
            out[r, c] = s


@njit(cache=True, error_model="numpy", fastmath=False)
def _camera_covariance(i, log_scales, quats, wc, rot, m, sig, tmp, sigc):
    """Sigma_cam = Wc R S S^T R^T Wc^T for Gaussian i into sigc (rot, m, sig, tmp: scratch)."""
    qx, qy, qz, qw = quats[i, 0], quats[i, 1], quats[i, 2], quats[i, 3]
    n = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    _rotation(qx / n, qy / n, qz / n, qw / n, rot)
    for r in range(3):
        for c in range(3):
            m[r, c] = rot[r, c] * np.exp(log_scales[i, c])
    _mul_abt(m, m, sig)  # Sigma = M M^T (exactly symmetric: the same products in the same order)
    _mul_abt(wc, sig, tmp)  # Wc Sigma = Wc Sigma^T
    _mul_abt(tmp, wc, sigc)


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _to_camera(i, means, campos, wc):
    """Gaussian i's offset from the camera (d0, d1, d2, world) and its camera-space centre (p0, p1, p2)."""
    d0 = means[i, 0] - campos[0]
    d1 = means[i, 1] - campos[1]
    d2 = means[i, 2] - campos[2]
    return (d0, d1, d2, wc[0, 0] * d0 + wc[0, 1] * d1 + wc[0, 2] * d2, wc[1, 0] * d0 + wc[1, 1] * d1 + wc[1, 2] * d2,
            wc[2, 0] * d0 + wc[2, 1] * d1 + wc[2, 2] * d2)


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _cov2d(p0, p1, z, focal, lim_x, lim_y, sigc):
    """EWA: cov2 = J Sigma_c J^T + LOW_PASS I, the Jacobian J = [[j00, 0, j02], [0, j11, j12]] taken at the
    camera-space centre (p0, p1, -z) clamped to (lim_x, lim_y) -> (c00, c01, c11, j00, j02, j11, j12)."""
    tx = min(max(p0 / z, -lim_x), lim_x) * z
    ty = min(max(p1 / z, -lim_y), lim_y) * z
    j00 = focal / z
    j02 = focal * tx / (z * z)
    j11 = -focal / z
    j12 = -focal * ty / (z * z)
    c00 = j00 * j00 * sigc[0, 0] + 2 * j00 * j02 * sigc[0, 2] + j02 * j02 * sigc[2, 2] + LOW_PASS
    c01 = j00 * j11 * sigc[0, 1] + j00 * j12 * sigc[0, 2] + j02 * j11 * sigc[2, 1] + j02 * j12 * sigc[2, 2]
    c11 = j11 * j11 * sigc[1, 1] + 2 * j11 * j12 * sigc[1, 2] + j12 * j12 * sigc[2, 2] + LOW_PASS
    return c00, c01, c11, j00, j02, j11, j12


@njit(**JIT)
def _project(means, log_scales, quats, colors, logits, wc, campos, focal, width, height, near,
             packed, box, visible, z_out):
    n = means.shape[0]
    lim_x = FRUSTUM_CLAMP * (width / 2) / focal
    lim_y = FRUSTUM_CLAMP * (height / 2) / focal
    nchunks = min(n, 64)
    size = (n + nchunks - 1) // max(nchunks, 1)
    for chunk in prange(nchunks):
        rot = np.empty((3, 3))  # scratch, once per chunk
        m = np.empty((3, 3))
        sig = np.empty((3, 3))
        tmp = np.empty((3, 3))
        sigc = np.empty((3, 3))
        for i in range(chunk * size, min(n, (chunk + 1) * size)):
            _project_one(i, means, log_scales, quats, colors, logits, wc, campos, focal, width, height, near,
                         lim_x, lim_y, packed, box, visible, z_out, rot, m, sig, tmp, sigc)


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _footprint(i, means, log_scales, quats, logits, wc, campos, focal, width, height, near, lim_x, lim_y, opacity_test,
               rot, m, sig, tmp, sigc):
    """Gaussian i's footprint on the image -> (reaches the image, u, v, conic A, B, C, opacity, pixel box
    x0, x1, y0, y1 (the reference's enumeration), view depth z); ``sig`` holds its world covariance after
    the call. ``opacity_test``: False ignores the opacity (a box of a Gaussian whose opacity will be optimised)."""
    _, _, _, p0, p1, p2 = _to_camera(i, means, campos, wc)
    z = -p2
    nothing = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, -1, 0, -1, z)
    if not z > near:
        return nothing
    o = 1.0 / (1.0 + np.exp(-logits[i]))
    if opacity_test and not o > ALPHA_MIN:
        return nothing
    u = width / 2 + focal * p0 / z
    v = height / 2 - focal * p1 / z
    _camera_covariance(i, log_scales, quats, wc, rot, m, sig, tmp, sigc)
    c00, c01, c11, _, _, _, _ = _cov2d(p0, p1, z, focal, lim_x, lim_y, sigc)
    det = c00 * c11 - c01 * c01
    if not det > 1e-12:
        return nothing
    lam = 0.5 * (c00 + c11) + np.sqrt(max(0.25 * (c00 - c11) ** 2 + c01 * c01, 0.0))
    rad = np.ceil(3.0 * np.sqrt(max(lam, 0.0)))
    if not (u + rad > 0 and u - rad < width and v + rad > 0 and v - rad < height):
        return nothing
    ex = min(np.ceil(3.0 * np.sqrt(c00)), MAX_RADIUS)
    ey = min(np.ceil(3.0 * np.sqrt(c11)), MAX_RADIUS)
    if max(ex, ey) <= SMALL_RADIUS:  # the reference splats small footprints over a square of their larger extent
        ex = max(ex, ey)
        ey = ex
    x0, x1 = int(max(np.floor(u) - ex, 0.0)), int(min(np.floor(u) + ex, width - 1.0))
    y0, y1 = int(max(np.floor(v) - ey, 0.0)), int(min(np.floor(v) + ey, height - 1.0))
    if x0 > x1 or y0 > y1:
        return nothing
    return True, u, v, c11 / det, -c01 / det, c00 / det, o, x0, x1, y0, y1, z


@njit(cache=True, error_model="numpy", fastmath=False)
def _project_one(i, means, log_scales, quats, colors, logits, wc, campos, focal, width, height, near,
             lim_x, lim_y, packed, box, visible, z_out, rot, m, sig, tmp, sigc):
    visible[i] = False
    ok, u, v, ca, cb, cc, o, x0, x1, y0, y1, z = _footprint(i, means, log_scales, quats, logits, wc, campos, focal, width,
                                                            height, near, lim_x, lim_y, True, rot, m, sig, tmp, sigc)
    d0 = means[i, 0] - campos[0]
    d1 = means[i, 1] - campos[1]
    d2 = means[i, 2] - campos[2]
    dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    z_out[i] = dist  # the sort key: distance, not view z (rasterize_reference.SORT)
    if not ok:
        return
    box[i, 0] = x0
    box[i, 1] = x1
    box[i, 2] = y0
    box[i, 3] = y1
    packed[i, _U] = u
    packed[i, _V] = v
    packed[i, _A] = ca
    packed[i, _B] = cb
    packed[i, _C] = cc
    packed[i, _O] = o
    packed[i, _R] = max(colors[i, 0], 0.0)
    packed[i, _G] = max(colors[i, 1], 0.0)
    packed[i, _BL] = max(colors[i, 2], 0.0)
    packed[i, _D] = dist
    packed[i, _P] = np.log(ALPHA_MIN / o) - 1e-9
    visible[i] = True
