"""The compositing weights of a view: which Gaussians make each pixel, and how much.

For fixed geometry and opacities the rasterised colour is linear in the Gaussians' colours:
C(x) = sum_i w_i(x) c_i with w_i(x) = T_i(x) alpha_i(x) (front to back, ``strata.ops.raster_fast``'s
traversal exactly: the same projection, pixel boxes, alpha cut-offs and T < 1e-4 stop). This module
returns those weights as a sparse matrix (rows: pixels, row-major; columns: Gaussians), so a
colour fit is a linear least-squares problem (``strata.pipeline.capture``) instead of an iterative
non-linear one. Colours are clamped at 0 when rendered; the weights are those of unclamped colours,
so callers keep colours non-negative. Checked against ``raster_fast.render`` by the tests.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from .raster_fast import GaussianParams, RasterCamera, _checked
from .raster_forward import _bin, _entry, _gather, _pair_alpha, _row_span, _tile_rect
from .raster_project import _NP, NEAR, TILE, _project
from .rasterize_reference import T_MIN

JIT = dict(parallel=True, cache=True, error_model="numpy", fastmath=False)


@njit(**JIT)
def _walk(start, entries, spacked, sbox, tile, tiles_x, width, height, counts, offsets, out_pix, out_entry, out_w, write, min_w, out_t):
    """One traversal per tile (as ``raster_forward._forward``): with ``write`` False it only counts the
    pairs of each tile into ``counts``; with ``write`` True it stores them from ``offsets[tile]`` on.
    Weights under ``min_w`` are not stored (the transmittance still takes their alpha); with ``write`` the
    final transmittance of every pixel goes to ``out_t``."""
    ntiles = start.shape[0] - 1
    for t in prange(ntiles):
        tx0, ty0, tx1, ty1, tw, npix = _tile_rect(t, tile, tiles_x, width, height)
        tt = np.ones(npix)
        done = 0
        n = 0
        base = offsets[t] if write else 0
        for k in range(start[t], start[t + 1]):
            e = entries[k]
            x0, x1, y0, y1, u, v, ca, cb, cc, o, floor = _entry(e, sbox, spacked, tx0, ty0, tx1, ty1)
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
                    if T * a >= min_w:
                        if write:
                            out_pix[base + n] = py * width + px
                            out_entry[base + n] = e
                            out_w[base + n] = T * a
                        n += 1
                    T *= 1.0 - a
                    tt[li] = T
                    if T < T_MIN:
                        done += 1
            if done == npix:
                break
        counts[t] = n
        if write:
            for li in range(npix):
                out_t[(ty0 + li // tw) * width + tx0 + li % tw] = tt[li]


def render_weights(params: GaussianParams, camera: RasterCamera, tile: int = TILE,
                   min_weight: float = 0.0) -> tuple[sp.csr_matrix, np.ndarray]:
    """-> (W [H*W pixels, N Gaussians] float64 CSR: the compositing weights; T [H, W] the final
    transmittance, what the background gets). ``W @ colors`` is ``raster_fast.render(...).rgb`` on
    a black background, for colours >= 0. ``min_weight`` > 0 leaves out the weights under it (a
    Gaussian all but hidden behind others: at 1e-3 about 40 % of a solve view's weights, 0.4 % of a
    pixel's colour on average); T is exact either way."""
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
    ntiles = tiles_x * tiles_y
    counts = np.zeros(ntiles, np.int64)
    none_i = np.zeros(0, np.int64)
    none_f = np.zeros(0)
    _walk(start, entries, spacked, sbox, tile, tiles_x, w, h, counts, counts, none_i, none_i, none_f, False, min_weight, none_f)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    total = int(offsets[-1])
    pix = np.empty(total, np.int64)
    ent = np.empty(total, np.int64)
    wts = np.empty(total)
    t_final = np.ones(h * w)
    _walk(start, entries, spacked, sbox, tile, tiles_x, w, h, counts, offsets, pix, ent, wts, True, min_weight, t_final)
    matrix = sp.csr_matrix((wts, (pix, order[ent])), shape=(h * w, n))
    return matrix, t_final.reshape(h, w)
