"""The fast CPU Gaussian rasteriser: compiled (numba), tile-based, forward and backward.

The same maths as ``strata.ops.rasterize_reference`` (EWA projection with the Jacobian clamped to
1.3x the frustum, the 0.3 px^2 low-pass, alpha = min(0.99, o exp(power)) dropped below 1/255, each
Gaussian's pixel box as the reference enumerates it, front-to-back compositing that stops once T
falls below 1e-4; camera looks down -Z, +Y up), view-independent colour (SH DC only:
colour = 0.5 + C0 f_dc is linear, so d/d f_dc = C0 d/d colour), and the gradients of the
composited RGB with respect to means, log-scales, quaternions (xyzw, unnormalised), colours and
opacity logits.

How it runs: one parallel pass projects every Gaussian; the visible ones are sorted by view depth
and binned into 16x16-pixel tiles (each tile's list is front to back); the forward pass runs tiles
in parallel and keeps, per pixel, the final transmittance and the last contributing list entry;
the backward pass walks each pixel's list back to front (recovering T_i = T_{i+1} / (1 - a_i)),
tiles dealt round-robin to one gradient buffer per thread (no atomics), then one parallel pass
chains the 2D gradients back through the projection. float64 throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

from .rasterize_reference import ALPHA_MAX, ALPHA_MIN, LOW_PASS, MAX_RADIUS, SMALL_RADIUS, T_MIN

TILE = 16
NEAR = 0.05
JIT = dict(parallel=True, cache=True, error_model="numpy", fastmath=False)
# per-Gaussian packed 2D data: u, v, conic A, B, C, opacity, r, g, b, radial depth, and the power below which
# alpha < 1/255 (less a margin: exp is then skipped only where the exact test would drop the pair anyway)
_U, _V, _A, _B, _C, _O, _R, _G, _BL, _D, _P = range(11)
_NP = 11
# per-Gaussian 2D gradient slots: u, v, A, B, C, r, g, b, opacity
_NG = 9


@dataclass(frozen=True)
class RasterCamera:
    rotation: np.ndarray  # [3, 3] camera -> world (columns right, up, back)
    position: np.ndarray  # [3] metres
    focal: float  # pixels
    width: int
    height: int

    @staticmethod
    def from_fov(rotation: np.ndarray, position: np.ndarray, fov_y_deg: float, width: int, height: int) -> "RasterCamera":
        return RasterCamera(np.asarray(rotation, np.float64), np.asarray(position, np.float64),
                            float(height / 2 / np.tan(np.radians(fov_y_deg) / 2)), int(width), int(height))


@dataclass
class GaussianParams:
    """The optimised parameterisation (float64, C-contiguous)."""
    means: np.ndarray  # [N, 3] world metres
    log_scales: np.ndarray  # [N, 3] log sigma (metres)
    quats: np.ndarray  # [N, 4] xyzw, any length > 0
    colors: np.ndarray  # [N, 3] base colour 0.5 + C0 f_dc (clamped at 0 when rendered)
    opacity_logits: np.ndarray  # [N] logit of opacity

    @property
    def count(self) -> int:
        return len(self.means)

    @staticmethod
    def from_linear(positions, scales, rotations, colors, alphas) -> "GaussianParams":
        a = np.clip(np.asarray(alphas, np.float64), 1e-6, 1 - 1e-6)
        return GaussianParams(np.ascontiguousarray(positions, np.float64), np.ascontiguousarray(np.log(np.asarray(scales, np.float64))),
                              np.ascontiguousarray(rotations, np.float64), np.ascontiguousarray(colors, np.float64),
                              np.ascontiguousarray(np.log(a / (1 - a))))


@dataclass
class RasterResult:
    rgb: np.ndarray  # [H, W, 3]
    alpha: np.ndarray  # [H, W]
    depth: np.ndarray  # [H, W] alpha-weighted radial depth (nan where alpha == 0)
    state: tuple  # what the backward pass needs


@dataclass
class GaussianGrads:
    means: np.ndarray
    log_scales: np.ndarray
    quats: np.ndarray
    colors: np.ndarray
    opacity_logits: np.ndarray
    mean2d: np.ndarray  # [N, 2] d loss / d image mean (pixels): what densification accumulates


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


@njit(**JIT)
def _project(means, log_scales, quats, colors, logits, wc, campos, focal, width, height, near,
             packed, box, visible, z_out):
    n = means.shape[0]
    lim_x = 1.3 * (width / 2) / focal
    lim_y = 1.3 * (height / 2) / focal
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


@njit(cache=True, error_model="numpy", fastmath=False)
def _project_one(i, means, log_scales, quats, colors, logits, wc, campos, focal, width, height, near,
             lim_x, lim_y, packed, box, visible, z_out, rot, m, sig, tmp, sigc):
    visible[i] = False
    d0 = means[i, 0] - campos[0]
    d1 = means[i, 1] - campos[1]
    d2 = means[i, 2] - campos[2]
    p0 = wc[0, 0] * d0 + wc[0, 1] * d1 + wc[0, 2] * d2
    p1 = wc[1, 0] * d0 + wc[1, 1] * d1 + wc[1, 2] * d2
    p2 = wc[2, 0] * d0 + wc[2, 1] * d1 + wc[2, 2] * d2
    z = -p2
    z_out[i] = z
    if not z > near:
        return
    u = width / 2 + focal * p0 / z
    v = height / 2 - focal * p1 / z
    _camera_covariance(i, log_scales, quats, wc, rot, m, sig, tmp, sigc)
    tx = min(max(p0 / z, -lim_x), lim_x) * z
    ty = min(max(p1 / z, -lim_y), lim_y) * z
    j00 = focal / z
    j02 = focal * tx / (z * z)
    j11 = -focal / z
    j12 = -focal * ty / (z * z)
    # cov2 = J Sigma_c J^T with J = [[j00, 0, j02], [0, j11, j12]]
    c00 = j00 * j00 * sigc[0, 0] + 2 * j00 * j02 * sigc[0, 2] + j02 * j02 * sigc[2, 2] + LOW_PASS
    c01 = j00 * j11 * sigc[0, 1] + j00 * j12 * sigc[0, 2] + j02 * j11 * sigc[2, 1] + j02 * j12 * sigc[2, 2]
    c11 = j11 * j11 * sigc[1, 1] + 2 * j11 * j12 * sigc[1, 2] + j12 * j12 * sigc[2, 2] + LOW_PASS
    det = c00 * c11 - c01 * c01
    if not det > 1e-12:
        return
    lam = 0.5 * (c00 + c11) + np.sqrt(max(0.25 * (c00 - c11) ** 2 + c01 * c01, 0.0))
    radius = np.ceil(3.0 * np.sqrt(max(lam, 0.0)))
    if not (u + radius > 0 and u - radius < width and v + radius > 0 and v - radius < height):
        return
    o = 1.0 / (1.0 + np.exp(-logits[i]))
    if not o > ALPHA_MIN:
        return
    ex = min(np.ceil(3.0 * np.sqrt(c00)), MAX_RADIUS)
    ey = min(np.ceil(3.0 * np.sqrt(c11)), MAX_RADIUS)
    if max(ex, ey) <= SMALL_RADIUS:  # the reference splats small footprints over a square of their larger extent
        ex = max(ex, ey)
        ey = ex
    bx = np.floor(u)
    by = np.floor(v)
    x0 = max(bx - ex, 0.0)
    x1 = min(bx + ex, width - 1.0)
    y0 = max(by - ey, 0.0)
    y1 = min(by + ey, height - 1.0)
    if x0 > x1 or y0 > y1:
        return
    box[i, 0] = int(x0)
    box[i, 1] = int(x1)
    box[i, 2] = int(y0)
    box[i, 3] = int(y1)
    packed[i, _U] = u
    packed[i, _V] = v
    packed[i, _A] = c11 / det
    packed[i, _B] = -c01 / det
    packed[i, _C] = c00 / det
    packed[i, _O] = o
    packed[i, _R] = max(colors[i, 0], 0.0)
    packed[i, _G] = max(colors[i, 1], 0.0)
    packed[i, _BL] = max(colors[i, 2], 0.0)
    packed[i, _D] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    packed[i, _P] = np.log(ALPHA_MIN / o) - 1e-9
    visible[i] = True


@njit(cache=True, error_model="numpy", fastmath=False)
def _bin(order, box, tile, tiles_x, tiles_y):
    """Visible Gaussians in depth order -> per-tile lists (CSR: start [tiles + 1], entries [M] of order positions)."""
    ntiles = tiles_x * tiles_y
    count = np.zeros(ntiles + 1, np.int64)
    for k in range(order.shape[0]):
        g = order[k]
        for ty in range(box[g, 2] // tile, box[g, 3] // tile + 1):
            for tx in range(box[g, 0] // tile, box[g, 1] // tile + 1):
                count[ty * tiles_x + tx + 1] += 1
    for t in range(ntiles):
        count[t + 1] += count[t]
    cursor = count[:ntiles].copy()
    entries = np.empty(count[ntiles], np.int32)
    for k in range(order.shape[0]):
        g = order[k]
        for ty in range(box[g, 2] // tile, box[g, 3] // tile + 1):
            for tx in range(box[g, 0] // tile, box[g, 1] // tile + 1):
                t = ty * tiles_x + tx
                entries[cursor[t]] = k
                cursor[t] += 1
    return count, entries


@njit(**JIT)
def _gather(order, packed, box, spacked, sbox):
    for k in prange(order.shape[0]):
        g = order[k]
        for c in range(_NP):
            spacked[k, c] = packed[g, c]
        for c in range(4):
            sbox[k, c] = box[g, c]


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _row_span(dy, u, ca, cb, cc, floor, x0, x1):
    """The columns of one box row where power can reach ``floor`` (the ellipse's chord, a pixel wider each
    side; the exact per-pixel test still decides), clipped to [x0, x1]; empty when xa > xb."""
    k = -2.0 * floor  # power >= floor  <=>  A dx^2 + 2 B dy dx + C dy^2 <= k
    disc = cb * cb * dy * dy - ca * (cc * dy * dy - k)
    if disc < 0:
        return x0, x0 - 1
    r = np.sqrt(disc)
    lo = u - 0.5 + (-cb * dy - r) / ca
    hi = u - 0.5 + (-cb * dy + r) / ca
    xa = x0
    xb = x1
    if lo - 1.0 > x0:
        xa = int(lo) - 1
    if hi + 1.0 < x1:
        xb = int(hi) + 1
    return max(xa, x0), min(xb, x1)


@njit(**JIT)
def _forward(start, entries, spacked, sbox, tile, tiles_x, width, height, bg, rgb, acc, depth, t_final, last):
    # Gaussian-major inside a tile: each list entry visits only its box's pixels in the tile, so the cost is
    # the pairs the reference enumerates (not tile pixels x list length); a pixel is done once T < T_MIN
    ntiles = start.shape[0] - 1
    for t in prange(ntiles):
        tx0 = (t % tiles_x) * tile
        ty0 = (t // tiles_x) * tile
        tx1 = min(tx0 + tile, width) - 1
        ty1 = min(ty0 + tile, height) - 1
        tw = tx1 - tx0 + 1
        npix = tw * (ty1 - ty0 + 1)
        tt = np.ones(npix)
        col = np.zeros((npix, 4))
        lk = np.full(npix, -1, np.int64)
        done = 0
        for k in range(start[t], start[t + 1]):
            e = entries[k]
            x0 = max(sbox[e, 0], tx0)
            x1 = min(sbox[e, 1], tx1)
            y0 = max(sbox[e, 2], ty0)
            y1 = min(sbox[e, 3], ty1)
            u = spacked[e, _U]
            v = spacked[e, _V]
            ca = spacked[e, _A]
            cb = spacked[e, _B]
            cc = spacked[e, _C]
            o = spacked[e, _O]
            floor = spacked[e, _P]
            for py in range(y0, y1 + 1):
                dy = py + 0.5 - v
                row = (py - ty0) * tw - tx0
                xa, xb = _row_span(dy, u, ca, cb, cc, floor, x0, x1)
                for px in range(xa, xb + 1):
                    li = row + px
                    T = tt[li]
                    if T < T_MIN:
                        continue
                    dx = px + 0.5 - u
                    power = -0.5 * (ca * dx * dx + 2 * cb * dx * dy + cc * dy * dy)
                    if power > 0 or power < floor:
                        continue
                    a = min(ALPHA_MAX, o * np.exp(power))
                    if a < ALPHA_MIN:
                        continue
                    w = T * a
                    col[li, 0] += w * spacked[e, _R]
                    col[li, 1] += w * spacked[e, _G]
                    col[li, 2] += w * spacked[e, _BL]
                    col[li, 3] += w * spacked[e, _D]
                    T *= 1.0 - a
                    tt[li] = T
                    lk[li] = k
                    if T < T_MIN:
                        done += 1
            if done == npix:
                break
        for py in range(ty0, ty1 + 1):
            for px in range(tx0, tx1 + 1):
                li = (py - ty0) * tw + px - tx0
                T = tt[li]
                rgb[py, px, 0] = col[li, 0] + T * bg[0]
                rgb[py, px, 1] = col[li, 1] + T * bg[1]
                rgb[py, px, 2] = col[li, 2] + T * bg[2]
                acc[py, px] = 1.0 - T
                depth[py, px] = col[li, 3] / (1.0 - T) if T < 1.0 else np.nan
                t_final[py, px] = T
                last[py, px] = lk[li]


@njit(**JIT)
def _backward_pixels(start, entries, spacked, sbox, tile, tiles_x, width, height, bg, t_final, last, grad_rgb, nchunks, buf):
    # tiles dealt round-robin to nchunks workers, each with its own gradient buffer; inside a tile the
    # entries are walked back to front, each pixel from its last contributor (T recovered by division)
    ntiles = start.shape[0] - 1
    for chunk in prange(nchunks):
        for t in range(chunk, ntiles, nchunks):
            tx0 = (t % tiles_x) * tile
            ty0 = (t // tiles_x) * tile
            tx1 = min(tx0 + tile, width) - 1
            ty1 = min(ty0 + tile, height) - 1
            tw = tx1 - tx0 + 1
            npix = tw * (ty1 - ty0 + 1)
            tt = np.empty(npix)
            lk = np.empty(npix, np.int64)
            gs = np.empty((npix, 3))
            ss = np.empty((npix, 3))
            kmax = -1
            for py in range(ty0, ty1 + 1):
                for px in range(tx0, tx1 + 1):
                    li = (py - ty0) * tw + px - tx0
                    T = t_final[py, px]
                    tt[li] = T
                    lk[li] = last[py, px]
                    kmax = max(kmax, last[py, px])
                    for c in range(3):
                        gs[li, c] = grad_rgb[py, px, c]
                        ss[li, c] = T * bg[c]
            for k in range(kmax, start[t] - 1, -1):
                e = entries[k]
                x0 = max(sbox[e, 0], tx0)
                x1 = min(sbox[e, 1], tx1)
                y0 = max(sbox[e, 2], ty0)
                y1 = min(sbox[e, 3], ty1)
                u = spacked[e, _U]
                v = spacked[e, _V]
                ca = spacked[e, _A]
                cb = spacked[e, _B]
                cc = spacked[e, _C]
                o = spacked[e, _O]
                floor = spacked[e, _P]
                r = spacked[e, _R]
                g = spacked[e, _G]
                b = spacked[e, _BL]
                acc_u = 0.0
                acc_v = 0.0
                acc_a = 0.0
                acc_b = 0.0
                acc_c = 0.0
                acc_r = 0.0
                acc_g = 0.0
                acc_bl = 0.0
                acc_o = 0.0
                for py in range(y0, y1 + 1):
                    dy = py + 0.5 - v
                    row = (py - ty0) * tw - tx0
                    xa, xb = _row_span(dy, u, ca, cb, cc, floor, x0, x1)
                    for px in range(xa, xb + 1):
                        li = row + px
                        if k > lk[li]:
                            continue
                        dx = px + 0.5 - u
                        power = -0.5 * (ca * dx * dx + 2 * cb * dx * dy + cc * dy * dy)
                        if power > 0 or power < floor:
                            continue
                        gauss = np.exp(power)
                        raw = o * gauss
                        a = min(ALPHA_MAX, raw)
                        if a < ALPHA_MIN:
                            continue
                        inv = 1.0 / (1.0 - a)
                        T = tt[li] * inv
                        tt[li] = T
                        w = T * a
                        g0 = gs[li, 0]
                        g1 = gs[li, 1]
                        g2 = gs[li, 2]
                        acc_r += w * g0
                        acc_g += w * g1
                        acc_bl += w * g2
                        d_a = g0 * (T * r - ss[li, 0] * inv) + g1 * (T * g - ss[li, 1] * inv) + g2 * (T * b - ss[li, 2] * inv)
                        ss[li, 0] += w * r
                        ss[li, 1] += w * g
                        ss[li, 2] += w * b
                        if raw < ALPHA_MAX:  # the clamp passes no gradient
                            acc_o += d_a * gauss
                            d_p = d_a * a
                            acc_u += d_p * (ca * dx + cb * dy)
                            acc_v += d_p * (cb * dx + cc * dy)
                            acc_a += d_p * (-0.5 * dx * dx)
                            acc_b += d_p * (-dx * dy)
                            acc_c += d_p * (-0.5 * dy * dy)
                buf[chunk, e, 0] += acc_u
                buf[chunk, e, 1] += acc_v
                buf[chunk, e, 2] += acc_a
                buf[chunk, e, 3] += acc_b
                buf[chunk, e, 4] += acc_c
                buf[chunk, e, 5] += acc_r
                buf[chunk, e, 6] += acc_g
                buf[chunk, e, 7] += acc_bl
                buf[chunk, e, 8] += acc_o


@njit(**JIT)
def _backward_project(order, buf, means, log_scales, quats, colors, logits, wc, campos, focal, width, height,
                      g_means, g_logs, g_quats, g_colors, g_logits, g_mean2):
    lim_x = 1.3 * (width / 2) / focal
    lim_y = 1.3 * (height / 2) / focal
    nchunks = buf.shape[0]
    nvis = order.shape[0]
    nch = min(nvis, 64)
    size = (nvis + nch - 1) // max(nch, 1)
    for chunk in prange(nch):
        gr = np.zeros(_NG)
        rot = np.zeros((3, 3))
        m = np.zeros((3, 3))
        sig = np.zeros((3, 3))
        tmp = np.zeros((3, 3))
        sigc = np.zeros((3, 3))
        J = np.zeros((2, 3))
        Gm = np.zeros((2, 2))
        gsc = np.zeros((3, 3))
        gJ = np.zeros((2, 3))
        gs = np.zeros((3, 3))
        gm = np.zeros((3, 3))
        gR = np.zeros((3, 3))
        for k in range(chunk * size, min(nvis, (chunk + 1) * size)):
            i = order[k]
            gr[:] = 0.0
            J[:] = 0.0
            for c in range(nchunks):
                for s in range(_NG):
                    gr[s] += buf[c, k, s]
            touched = False
            for s in range(_NG):
                touched = touched or gr[s] != 0.0
            if not touched:  # occluded or outside every pixel's reach: the outputs stay zero
                continue
            for c in range(3):
                g_colors[i, c] = gr[5 + c] if colors[i, c] > 0 else 0.0
            o = 1.0 / (1.0 + np.exp(-logits[i]))
            g_logits[i] = gr[8] * o * (1.0 - o)
            g_mean2[i, 0] = gr[0]
            g_mean2[i, 1] = gr[1]
            d0 = means[i, 0] - campos[0]
            d1 = means[i, 1] - campos[1]
            d2 = means[i, 2] - campos[2]
            p0 = wc[0, 0] * d0 + wc[0, 1] * d1 + wc[0, 2] * d2
            p1 = wc[1, 0] * d0 + wc[1, 1] * d1 + wc[1, 2] * d2
            p2 = wc[2, 0] * d0 + wc[2, 1] * d1 + wc[2, 2] * d2
            z = -p2
            _camera_covariance(i, log_scales, quats, wc, rot, m, sig, tmp, sigc)
            rx = p0 / z
            ry = p1 / z
            clip_x = rx < -lim_x or rx > lim_x
            clip_y = ry < -lim_y or ry > lim_y
            tx = min(max(rx, -lim_x), lim_x) * z
            ty = min(max(ry, -lim_y), lim_y) * z
            j00 = focal / z
            j02 = focal * tx / (z * z)
            j11 = -focal / z
            j12 = -focal * ty / (z * z)
            c00 = j00 * j00 * sigc[0, 0] + 2 * j00 * j02 * sigc[0, 2] + j02 * j02 * sigc[2, 2] + LOW_PASS
            c01 = j00 * j11 * sigc[0, 1] + j00 * j12 * sigc[0, 2] + j02 * j11 * sigc[2, 1] + j02 * j12 * sigc[2, 2]
            c11 = j11 * j11 * sigc[1, 1] + 2 * j11 * j12 * sigc[1, 2] + j12 * j12 * sigc[2, 2] + LOW_PASS
            det = c00 * c11 - c01 * c01
            d2_ = det * det
            gA, gB, gC = gr[2], gr[3], gr[4]
            # conic (A, B, C) = (c11, -c01, c00) / det
            gc00 = gA * (-c11 * c11 / d2_) + gB * (c01 * c11 / d2_) + gC * (1.0 / det - c00 * c11 / d2_)
            gc11 = gA * (1.0 / det - c11 * c00 / d2_) + gB * (c01 * c00 / d2_) + gC * (-c00 * c00 / d2_)
            gc01 = gA * (2 * c01 * c11 / d2_) + gB * (-1.0 / det - 2 * c01 * c01 / d2_) + gC * (2 * c00 * c01 / d2_)
            # symmetric matrix gradient of cov2
            G00, G01, G11 = gc00, 0.5 * gc01, gc11
            J[0, 0] = j00
            J[0, 2] = j02
            J[1, 1] = j11
            J[1, 2] = j12
            Gm[0, 0] = G00
            Gm[0, 1] = G01
            Gm[1, 0] = G01
            Gm[1, 1] = G11
            # d Sigma_c = J^T Gm J ; dJ = 2 Gm J Sigma_c
            for r in range(3):
                for c in range(3):
                    s = 0.0
                    for a in range(2):
                        for b in range(2):
                            s += J[a, r] * Gm[a, b] * J[b, c]
                    gsc[r, c] = s
            for a in range(2):
                for c in range(3):
                    s = 0.0
                    for b in range(2):
                        for q in range(3):
                            s += Gm[a, b] * J[b, q] * sigc[q, c]
                    gJ[a, c] = 2.0 * s
            # J's dependence on the camera-space centre
            gp0 = 0.0
            gp1 = 0.0
            gz = 0.0
            gz += gJ[0, 0] * (-focal / (z * z)) + gJ[1, 1] * (focal / (z * z))
            if clip_x:
                lx = min(max(rx, -lim_x), lim_x)
                gz += gJ[0, 2] * (-focal * lx / (z * z))
            else:
                gp0 += gJ[0, 2] * focal / (z * z)
                gz += gJ[0, 2] * (-2.0 * focal * p0 / (z * z * z))
            if clip_y:
                ly = min(max(ry, -lim_y), lim_y)
                gz += gJ[1, 2] * (focal * ly / (z * z))
            else:
                gp1 += gJ[1, 2] * (-focal / (z * z))
                gz += gJ[1, 2] * (2.0 * focal * p1 / (z * z * z))
            # the image mean
            gp0 += gr[0] * focal / z
            gz += gr[0] * (-focal * p0 / (z * z))
            gp1 += gr[1] * (-focal / z)
            gz += gr[1] * (focal * p1 / (z * z))
            gp2 = -gz
            for r in range(3):
                g_means[i, r] = wc[0, r] * gp0 + wc[1, r] * gp1 + wc[2, r] * gp2
            # Sigma_c = Wc Sigma Wc^T -> d Sigma = Wc^T gsc Wc
            for r in range(3):
                for c in range(3):
                    s = 0.0
                    for a in range(3):
                        for b in range(3):
                            s += wc[a, r] * gsc[a, b] * wc[b, c]
                    gs[r, c] = s
            # Sigma = M M^T -> dM = 2 gs M (gs symmetric)
            for r in range(3):
                for c in range(3):
                    s = 0.0
                    for q in range(3):
                        s += (gs[r, q] + gs[q, r]) * m[q, c]
                    gm[r, c] = s
            for c in range(3):
                sc = np.exp(log_scales[i, c])
                s = 0.0
                for r in range(3):
                    s += gm[r, c] * rot[r, c]
                    gR[r, c] = gm[r, c] * sc
                g_logs[i, c] = s * sc
            qx, qy, qz, qw = quats[i, 0], quats[i, 1], quats[i, 2], quats[i, 3]
            nq = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
            x, y, zq, w = qx / nq, qy / nq, qz / nq, qw / nq
            gx = 2 * y * (gR[0, 1] + gR[1, 0]) + 2 * zq * (gR[0, 2] + gR[2, 0]) - 4 * x * (gR[1, 1] + gR[2, 2]) + 2 * w * (gR[2, 1] - gR[1, 2])
            gy = -4 * y * (gR[0, 0] + gR[2, 2]) + 2 * x * (gR[0, 1] + gR[1, 0]) + 2 * w * (gR[0, 2] - gR[2, 0]) + 2 * zq * (gR[1, 2] + gR[2, 1])
            gzq = -4 * zq * (gR[0, 0] + gR[1, 1]) + 2 * w * (gR[1, 0] - gR[0, 1]) + 2 * x * (gR[0, 2] + gR[2, 0]) + 2 * y * (gR[1, 2] + gR[2, 1])
            gw = 2 * zq * (gR[1, 0] - gR[0, 1]) + 2 * y * (gR[0, 2] - gR[2, 0]) + 2 * x * (gR[2, 1] - gR[1, 2])
            dot = x * gx + y * gy + zq * gzq + w * gw
            g_quats[i, 0] = (gx - x * dot) / nq
            g_quats[i, 1] = (gy - y * dot) / nq
            g_quats[i, 2] = (gzq - zq * dot) / nq
            g_quats[i, 3] = (gw - w * dot) / nq


def _checked(params: GaussianParams) -> GaussianParams:
    n = len(params.means)
    arrays = {}
    for name, shape in (("means", (n, 3)), ("log_scales", (n, 3)), ("quats", (n, 4)), ("colors", (n, 3)), ("opacity_logits", (n,))):
        a = np.ascontiguousarray(getattr(params, name), np.float64)
        if a.shape != shape:
            raise ValueError(f"raster_fast: {name} has shape {a.shape}, expected {shape}")
        arrays[name] = a
    return GaussianParams(**arrays)


def render(params: GaussianParams, camera: RasterCamera, background=(0.0, 0.0, 0.0), tile: int = TILE) -> RasterResult:
    p = _checked(params)
    n = p.count
    w, h = camera.width, camera.height
    wc = np.ascontiguousarray(camera.rotation.T, np.float64)
    campos = np.ascontiguousarray(camera.position, np.float64)
    packed = np.zeros((n, _NP))
    box = np.zeros((n, 4), np.int64)
    visible = np.zeros(n, np.bool_)
    z = np.zeros(n)
    _project(p.means, p.log_scales, p.quats, p.colors, p.opacity_logits, wc, campos, camera.focal, w, h, NEAR, packed, box, visible, z)
    vis = np.flatnonzero(visible)
    order = vis[np.argsort(z[vis], kind="stable")].astype(np.int64)
    tiles_x, tiles_y = (w + tile - 1) // tile, (h + tile - 1) // tile
    spacked = np.empty((len(order), _NP))
    sbox = np.empty((len(order), 4), np.int64)
    _gather(order, packed, box, spacked, sbox)
    start, entries = _bin(np.arange(len(order), dtype=np.int64), sbox, tile, tiles_x, tiles_y)
    bg = np.asarray(background, np.float64)
    rgb = np.empty((h, w, 3))
    acc = np.empty((h, w))
    depth = np.empty((h, w))
    t_final = np.empty((h, w))
    last = np.empty((h, w), np.int64)
    _forward(start, entries, spacked, sbox, tile, tiles_x, w, h, bg, rgb, acc, depth, t_final, last)
    return RasterResult(rgb, acc, depth, (p, camera, bg, tile, tiles_x, order, start, entries, spacked, sbox, t_final, last))


def render_backward(result: RasterResult, grad_rgb: np.ndarray) -> GaussianGrads:
    """d loss / d parameters from d loss / d rgb ([H, W, 3])."""
    p, camera, bg, tile, tiles_x, order, start, entries, spacked, sbox, t_final, last = result.state
    w, h = camera.width, camera.height
    grad_rgb = np.ascontiguousarray(grad_rgb, np.float64)
    if grad_rgb.shape != (h, w, 3):
        raise ValueError(f"raster_fast: grad_rgb has shape {grad_rgb.shape}, expected {(h, w, 3)}")
    nchunks = max(1, numba.get_num_threads())
    buf = np.zeros((nchunks, len(order), _NG))
    _backward_pixels(start, entries, spacked, sbox, tile, tiles_x, w, h, bg, t_final, last, grad_rgb, nchunks, buf)
    n = p.count
    out = GaussianGrads(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 3)), np.zeros(n), np.zeros((n, 2)))
    wc = np.ascontiguousarray(camera.rotation.T, np.float64)
    _backward_project(order, buf, p.means, p.log_scales, p.quats, p.colors, p.opacity_logits, wc,
                      np.ascontiguousarray(camera.position, np.float64), camera.focal, w, h,
                      out.means, out.log_scales, out.quats, out.colors, out.opacity_logits, out.mean2d)
    return out


def rasterize(positions, scales, rotations, colors, alphas, cam_rotation, cam_position, fov_y_deg, width, height,
              background=(0.0, 0.0, 0.0)) -> RasterResult:
    """The reference's signature (linear scales, opacities; no higher SH)."""
    return render(GaussianParams.from_linear(positions, scales, rotations, colors, alphas),
                  RasterCamera.from_fov(cam_rotation, cam_position, fov_y_deg, width, height), background)
