"""The fast rasteriser's backward pass (``strata.ops.raster_fast``): gradients of the composited RGB.

Each pixel's list is walked back to front (T_i = T_{i+1} / (1 - a_i)), tiles dealt round-robin to
one gradient buffer per worker (no atomics), giving d loss / d (image mean, conic, colour, opacity)
per Gaussian; one parallel pass then chains those back through the projection to means,
log-scales, quaternions (xyzw, unnormalised), colours and opacity logits; with ``geometry`` False only to
log-scales, colours and opacity logits (means and quaternions left zero: the capture refinement never
steps them).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .raster_forward import _entry, _row_span, _tile_rect
from .raster_project import _BL, _G, _NG, _R, JIT, _camera_covariance, _cov2d, _to_camera
from .rasterize_reference import ALPHA_MAX, ALPHA_MIN, FRUSTUM_CLAMP


@njit(**JIT)
def _backward_pixels(start, entries, spacked, sbox, tile, tiles_x, width, height, bg, t_final, last, grad_rgb, nchunks, buf):
    # tiles dealt round-robin to nchunks workers, each with its own gradient buffer; inside a tile the
    # entries are walked back to front, each pixel from its last contributor (T recovered by division)
    ntiles = start.shape[0] - 1
    for chunk in prange(nchunks):
        for t in range(chunk, ntiles, nchunks):
            tx0, ty0, tx1, ty1, tw, npix = _tile_rect(t, tile, tiles_x, width, height)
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
                x0, x1, y0, y1, u, v, ca, cb, cc, o, floor = _entry(e, sbox, spacked, tx0, ty0, tx1, ty1)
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
def _backward_project(order, buf, means, log_scales, quats, colors, logits, wc, campos, focal, width, height, geometry,
                      g_means, g_logs, g_quats, g_colors, g_logits, g_mean2):
    lim_x = FRUSTUM_CLAMP * (width / 2) / focal
    lim_y = FRUSTUM_CLAMP * (height / 2) / focal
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
            _, _, _, p0, p1, p2 = _to_camera(i, means, campos, wc)
            z = -p2
            _camera_covariance(i, log_scales, quats, wc, rot, m, sig, tmp, sigc)
            rx = p0 / z
            ry = p1 / z
            clip_x = rx < -lim_x or rx > lim_x
            clip_y = ry < -lim_y or ry > lim_y
            c00, c01, c11, j00, j02, j11, j12 = _cov2d(p0, p1, z, focal, lim_x, lim_y, sigc)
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
            if geometry:  # the means' gradient: J's and the image mean's dependence on the camera-space centre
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
                    gR[r, c] = gm[r, c] * sc  # for the quaternions
                g_logs[i, c] = s * sc
            if geometry:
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
