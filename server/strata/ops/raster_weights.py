"""The compositing weights of a view: which Gaussians make each pixel, and how much.

For fixed geometry and opacities the rasterised colour is linear in the Gaussians' colours:
C(x) = sum_i w_i(x) c_i with w_i(x) = T_i(x) alpha_i(x) (front to back, ``strata.ops.raster_fast``'s
traversal exactly: the same projection, pixel boxes, alpha cut-offs and T < 1e-4 stop). This module
returns those weights as a sparse matrix (rows: pixels, row-major; columns: Gaussians), so a
colour fit is a linear least-squares problem (``strata.pipeline.capture``) instead of an iterative
non-linear one. Colours are clamped at 0 when rendered; the weights are those of unclamped colours,
so callers keep colours non-negative. Checked against ``raster_fast.render`` by the tests.

How it runs: each view renders only what can reach it (``ops.keyframes.view_cull``); one walk per tile
stores its pairs in an arena (``capacity`` a pixel), then they are placed straight into their CSR rows
(no COO sort); a tile that met more walks a second time into its rows. The products the colour solve
takes (``WeightProducts``: W^T W x in one sweep, no stored transpose, float32 weights, float64 sums)
are compiled and parallel; ``ScipyWeightProducts`` is their reference.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from .raster_fast import GaussianParams, RasterCamera, _checked
from .raster_forward import _bin, _entry, _gather, _pair_alpha, _row_span, _tile_rect
from .raster_project import _NP, NEAR, TILE, _project
from .keyframes import subset as view_subset
from .keyframes import view_cull
from .rasterize_reference import T_MIN

JIT = dict(parallel=True, cache=True, error_model="numpy", fastmath=False)
ARENA_PAIRS = 1 << 24  # the one-walk arena holds at most this many pairs a view (~200 MB float32; a 640 px view: 13 M)


@njit(**JIT)
def _walk(start, entries, spacked, sbox, tile, tiles_x, width, height, cols, min_w, arena, cap, arena_pix, arena_col,
          arena_w, tile_n, rowptr, out_col, out_w, out_t, values, single, sums):
    """One traversal per tile (as ``raster_forward._forward``), storing every pair whose weight reaches ``min_w``
    (the transmittance still takes every alpha) -- with ``arena`` into the tile's ``cap`` slots from
    ``t * cap`` (its local pixel, column ``cols[entry]``, weight; ``tile_n[t]``: how many it met, more than
    ``cap``: not all stored), each pixel's count into ``rowptr[pixel + 1]`` and its final transmittance into
    ``out_t``; without, straight into the CSR rows from ``rowptr[pixel]`` on, only the tiles whose
    ``tile_n`` is over ``cap`` (the tiles the arena could not hold). A pixel's pairs are front to back.
    With ``values`` [N, K], K > 0, nothing is stored: ``sums[pixel] += w values[cols[entry]]`` (float64 sums,
    front to back; ``single``: w rounded to float32 first, as a float32 matrix stores it), every tile."""
    ntiles = start.shape[0] - 1
    summing = values.shape[1] > 0
    for t in prange(ntiles):
        if not summing and not arena and tile_n[t] <= cap:
            continue
        tx0, ty0, tx1, ty1, tw, npix = _tile_rect(t, tile, tiles_x, width, height)
        tt = np.ones(npix)
        cursor = np.zeros(npix, np.int64)
        if not summing and not arena:
            for li in range(npix):
                cursor[li] = rowptr[(ty0 + li // tw) * width + tx0 + li % tw]
        done = 0
        n = 0
        base = t * cap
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
                        if summing:
                            w = np.float64(np.float32(T * a)) if single else T * a
                            pixel = py * width + px
                            for c in range(values.shape[1]):
                                sums[pixel, c] += w * values[cols[e], c]
                        elif not arena:
                            out_col[cursor[li]] = cols[e]
                            out_w[cursor[li]] = T * a
                        elif n < cap:
                            arena_pix[base + n] = li
                            arena_col[base + n] = cols[e]
                            arena_w[base + n] = T * a
                        cursor[li] += 1
                        n += 1
                    T *= 1.0 - a
                    tt[li] = T
                    if T < T_MIN:
                        done += 1
            if done == npix:
                break
        if arena and not summing:
            tile_n[t] = n
            for li in range(npix):
                pixel = (ty0 + li // tw) * width + tx0 + li % tw
                rowptr[pixel + 1] = cursor[li]
                out_t[pixel] = tt[li]


@njit(**JIT)
def _place(tile, tiles_x, width, height, cap, arena_pix, arena_col, arena_w, tile_n, rowptr, out_col, out_w):
    """The arena's pairs into their CSR rows, tile by tile (the tiles it held whole), in the order they were met."""
    for t in prange(tile_n.shape[0]):
        if tile_n[t] > cap:
            continue
        tx0, ty0, _, _, tw, npix = _tile_rect(t, tile, tiles_x, width, height)
        cursor = np.empty(npix, np.int64)
        for li in range(npix):
            cursor[li] = rowptr[(ty0 + li // tw) * width + tx0 + li % tw]
        for m in range(t * cap, t * cap + tile_n[t]):
            li = arena_pix[m]
            out_col[cursor[li]] = arena_col[m]
            out_w[cursor[li]] = arena_w[m]
            cursor[li] += 1


def _view_lists(p: GaussianParams, camera: RasterCamera, tile: int):
    """A view's tile lists, as ``raster_fast.render`` builds them from what can reach it -> (the list entries'
    Gaussians (indices into ``p``, depth order), tile starts, entries, packed 2D data, pixel boxes, tiles a row)."""
    index = view_cull(p, camera)  # conservative: what it leaves out projects outside the image anyway
    q = view_subset(p, index)
    n = q.count
    w, h = camera.width, camera.height
    wc = np.ascontiguousarray(camera.rotation.T, np.float64)
    campos = np.ascontiguousarray(camera.position, np.float64)
    packed = np.zeros((n, _NP))
    box = np.zeros((n, 4), np.int64)
    visible = np.zeros(n, np.bool_)
    z = np.zeros(n)
    _project(q.means, q.log_scales, q.quats, q.colors, q.opacity_logits, wc, campos, camera.focal, w, h, NEAR, packed, box, visible, z)
    vis = np.flatnonzero(visible)
    order = vis[np.argsort(z[vis], kind="stable")].astype(np.int64)  # the subset keeps the whole set's order
    tiles_x, tiles_y = (w + tile - 1) // tile, (h + tile - 1) // tile
    spacked = np.empty((len(order), _NP))
    sbox = np.empty((len(order), 4), np.int64)
    _gather(order, packed, box, spacked, sbox)
    start, entries = _bin(np.arange(len(order), dtype=np.int64), sbox, tile, tiles_x, tiles_y)
    return index[order], start, entries, spacked, sbox, tiles_x


def _view_weights(p: GaussianParams, camera: RasterCamera, tile: int, min_weight: float, dtype, index_dtype,
                  capacity: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One view's weights -> (rowptr [H*W + 1] int64, columns, weights, T [H, W]): a walk into an arena of
    ``capacity`` pairs a pixel (a tile's share), then the pairs placed in their rows; the tiles that met
    more walk a second time, straight into their rows."""
    index, start, entries, spacked, sbox, tiles_x = _view_lists(p, camera, tile)
    w, h = camera.width, camera.height
    cols = index.astype(index_dtype)  # list entry -> the Gaussian's index in ``p``
    ntiles = tiles_x * ((h + tile - 1) // tile)
    cap = min(capacity * tile * tile, ARENA_PAIRS // max(ntiles, 1))  # a huge view: fewer a tile, more walk twice
    arena_pix = np.empty(ntiles * cap, np.int32)
    arena_col = np.empty(ntiles * cap, index_dtype)
    arena_w = np.empty(ntiles * cap, dtype)
    tile_n = np.zeros(ntiles, np.int64)
    rowptr = np.zeros(h * w + 1, np.int64)
    t_final = np.ones(h * w)
    args = (start, entries, spacked, sbox, tile, tiles_x, w, h, cols, min_weight)
    none = (np.zeros((0, 0)), False, np.zeros((0, 0)))  # not summing
    _walk(*args, True, cap, arena_pix, arena_col, arena_w, tile_n, rowptr, arena_col[:0], arena_w[:0], t_final, *none)
    np.cumsum(rowptr, out=rowptr)
    out_col = np.empty(int(rowptr[-1]), index_dtype)
    out_w = np.empty(int(rowptr[-1]), dtype)
    _place(tile, tiles_x, w, h, cap, arena_pix, arena_col, arena_w, tile_n, rowptr, out_col, out_w)
    if np.any(tile_n > cap):
        _walk(*args, False, cap, arena_pix, arena_col, arena_w, tile_n, rowptr, out_col, out_w, t_final, *none)
    return rowptr, out_col, out_w, t_final.reshape(h, w)


def render_weights_views(params: GaussianParams, cameras: list[RasterCamera], tile: int = TILE, min_weight: float = 0.0,
                         dtype=np.float64, capacity: int = 32) -> tuple[sp.csr_matrix, list[np.ndarray]]:
    """-> (W [sum of the views' H*W pixels, N Gaussians] CSR of ``dtype``: every view's compositing weights,
    the views' pixel rows one after the other, row-major; each view's final transmittance T [H, W], what the
    background gets). ``W @ colors`` is ``raster_fast.render(...).rgb`` of each view on a black background,
    for colours >= 0. ``min_weight`` > 0 leaves out the weights under it (a Gaussian all but hidden behind
    others: at 1e-3 about 40 % of a solve view's weights, 0.4 % of a pixel's colour on average); T is exact
    either way. Within a row the columns are in depth order, not sorted (``sort_indices`` sorts them).
    ``capacity``: pairs a pixel the one-walk arena holds (a tile that meets more walks twice: same result)."""
    p = _checked(params)
    n = p.count
    index_dtype = np.int32 if n < np.iinfo(np.int32).max else np.int64
    parts = [_view_weights(p, cam, tile, min_weight, dtype, index_dtype, capacity) for cam in cameras]
    nnz = sum(len(c) for _, c, _, _ in parts)
    if nnz >= np.iinfo(index_dtype).max:
        index_dtype = np.int64
    rowptr = np.zeros(sum(len(r) - 1 for r, _, _, _ in parts) + 1, index_dtype)
    at = 0
    for rows, _, _, _ in parts:
        rowptr[at + 1:at + len(rows)] = rows[1:] + rowptr[at]
        at += len(rows) - 1
    matrix = sp.csr_matrix((np.concatenate([w for _, _, w, _ in parts]), np.concatenate([c for _, c, _, _ in parts]).astype(index_dtype, copy=False),
                            rowptr), shape=(len(rowptr) - 1, n))
    matrix.has_sorted_indices = False
    return matrix, [t for _, _, _, t in parts]


def render_weights(params: GaussianParams, camera: RasterCamera, tile: int = TILE,
                   min_weight: float = 0.0) -> tuple[sp.csr_matrix, np.ndarray]:
    """One view's ``render_weights_views``: -> (W [H*W pixels, N Gaussians] float64 CSR, T [H, W])."""
    matrix, (t_final,) = render_weights_views(params, [camera], tile, min_weight)
    return matrix, t_final



# ---------------------------------------------------------------- products with W (the colour solve's)

def _chunks(indptr: np.ndarray, parts: int) -> np.ndarray:
    """Row bounds [parts + 1] splitting a CSR matrix into ``parts`` runs of about equal stored entries."""
    bounds = np.unique(np.searchsorted(indptr, np.linspace(0, indptr[-1], parts + 1), side="left").clip(0, len(indptr) - 1))
    return bounds if len(bounds) > 1 else np.array([0, len(indptr) - 1])  # nothing stored: one (empty) run


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _row_dot(indptr, indices, data, x, r):
    """Row r of W times x [N, 3] -> its three channels (float64 sums)."""
    s0 = s1 = s2 = 0.0
    for j in range(indptr[r], indptr[r + 1]):
        w = np.float64(data[j])
        col = indices[j]
        s0 += w * x[col, 0]
        s1 += w * x[col, 1]
        s2 += w * x[col, 2]
    return s0, s1, s2


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _row_scatter(indptr, indices, data, r, s0, s1, s2, out):
    """out[col] += w (s0, s1, s2) for every stored (r, col, w) of row r."""
    for j in range(indptr[r], indptr[r + 1]):
        w = np.float64(data[j])
        col = indices[j]
        out[col, 0] += w * s0
        out[col, 1] += w * s1
        out[col, 2] += w * s2


@njit(**JIT)
def _normal_products(indptr, indices, data, x, bounds, acc):
    """acc[c] = the part of W^T (W x) from rows bounds[c]..bounds[c + 1] (x, acc[c]: [N, 3]): one sweep of W,
    each row's dot product then its scatter (no transpose stored; one accumulator a chunk, no atomics)."""
    for c in prange(len(bounds) - 1):
        out = acc[c]
        out[:] = 0.0
        for r in range(bounds[c], bounds[c + 1]):
            s0, s1, s2 = _row_dot(indptr, indices, data, x, r)
            _row_scatter(indptr, indices, data, r, s0, s1, s2, out)


@njit(**JIT)
def _column_sums(indptr, indices, data, bounds, acc):
    """acc[c, :, 0] / acc[c, :, 1]: the sums of w / w^2 of each column over rows bounds[c]..bounds[c + 1]."""
    for c in prange(len(bounds) - 1):
        out = acc[c]
        out[:] = 0.0
        for j in range(indptr[bounds[c]], indptr[bounds[c + 1]]):
            w = np.float64(data[j])
            out[indices[j], 0] += w
            out[indices[j], 1] += w * w


@njit(**JIT)
def _transpose_products(indptr, indices, data, y, bounds, acc):
    """acc[c] = the part of W^T y from rows bounds[c]..bounds[c + 1] (y [M, 3], acc[c] [N, 3])."""
    for c in prange(len(bounds) - 1):
        out = acc[c]
        out[:] = 0.0
        for r in range(bounds[c], bounds[c + 1]):
            _row_scatter(indptr, indices, data, r, y[r, 0], y[r, 1], y[r, 2], out)


@njit(**JIT)
def _products(indptr, indices, data, x, out):
    """out = W x (x [N, 3], out [M, 3]), rows in parallel."""
    for r in prange(len(indptr) - 1):
        out[r, 0], out[r, 1], out[r, 2] = _row_dot(indptr, indices, data, x, r)


@njit(cache=True, error_model="numpy", fastmath=False)
def _first_seen(indices, n, renumber):
    """renumber[g] = the order in which the stored entries first meet column g (-1: never); -> how many met."""
    renumber[:] = -1
    k = 0
    for j in range(indices.shape[0]):
        g = indices[j]
        if renumber[g] < 0:
            renumber[g] = k
            k += 1
    return k


def seen_columns(matrix: sp.csr_matrix) -> tuple[sp.csr_matrix, np.ndarray]:
    """-> (``matrix`` with only the columns some row stores, numbered in the order the rows first meet them,
    their old indices [K]). Pixel by pixel a view meets its Gaussians in about that order, so products
    with the renumbered matrix read and write memory nearly in sequence (1.7x faster than the lift's order on the living room at 1024)."""
    renumber = np.empty(matrix.shape[1], matrix.indices.dtype)
    k = _first_seen(matrix.indices, matrix.shape[1], renumber)
    columns = np.empty(k, np.int64)
    columns[renumber[renumber >= 0]] = np.flatnonzero(renumber >= 0)
    out = sp.csr_matrix((matrix.data, renumber[matrix.indices], matrix.indptr), shape=(matrix.shape[0], k))
    out.has_sorted_indices = False
    return out, columns


class WeightProducts:
    """The products the colour solve takes with a weights matrix W (CSR, float32 or float64), compiled and
    spread over the cores, for three colour channels: ``normal(x)`` = W^T W x in one sweep of W (no
    transpose stored), ``transpose(y)`` = W^T y, ``column_sums()`` = (sum_i w_ij, sum_i w_ij^2), ``W @ x``.
    Accumulation in float64 whatever W's dtype. The reference is scipy's ``ScipyWeightProducts``."""

    def __init__(self, matrix: sp.csr_matrix, parts: int | None = None):
        import numba

        self.matrix = matrix
        self.shape = matrix.shape
        self.bounds = _chunks(matrix.indptr, parts or max(1, numba.get_num_threads()))
        self._acc3: np.ndarray | None = None

    def _acc(self, k: int) -> np.ndarray:
        if k != 3:
            return np.empty((len(self.bounds) - 1, self.shape[1], k))
        if self._acc3 is None:  # one set of accumulators, reused: the solve calls ``normal`` every iteration
            self._acc3 = np.empty((len(self.bounds) - 1, self.shape[1], 3))
        return self._acc3

    def _total(self, acc: np.ndarray) -> np.ndarray:
        out = acc[0].copy()
        for part in acc[1:]:
            out += part
        return out

    def normal(self, x: np.ndarray) -> np.ndarray:  # [N, 3] -> [N, 3]
        m = self.matrix
        acc = self._acc(3)
        _normal_products(m.indptr, m.indices, m.data, np.ascontiguousarray(x, np.float64), self.bounds, acc)
        return self._total(acc)

    def transpose(self, y: np.ndarray) -> np.ndarray:  # [M, 3] -> [N, 3]
        m = self.matrix
        acc = self._acc(3)
        _transpose_products(m.indptr, m.indices, m.data, np.ascontiguousarray(y, np.float64), self.bounds, acc)
        return self._total(acc)

    def column_sums(self) -> tuple[np.ndarray, np.ndarray]:  # -> (sum w [N], sum w^2 [N])
        m = self.matrix
        acc = self._acc(2)
        _column_sums(m.indptr, m.indices, m.data, self.bounds, acc)
        total = acc.sum(0)
        return total[:, 0], total[:, 1]

    def __matmul__(self, x: np.ndarray) -> np.ndarray:  # [N, 3] -> [M, 3]
        m = self.matrix
        out = np.empty((self.shape[0], 3))
        _products(m.indptr, m.indices, m.data, np.ascontiguousarray(x, np.float64), out)
        return out


class ScipyWeightProducts:
    """``WeightProducts`` through scipy's single-threaded CSR products on float64 (the transpose stored): the
    reference."""

    def __init__(self, matrix: sp.csr_matrix):
        self.matrix = matrix.astype(np.float64)
        self.shape = matrix.shape
        self.t = self.matrix.T.tocsr()

    def normal(self, x: np.ndarray) -> np.ndarray:
        return self.t @ (self.matrix @ x)

    def transpose(self, y: np.ndarray) -> np.ndarray:
        return self.t @ y

    def column_sums(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.matrix
        return (np.bincount(m.indices, weights=m.data, minlength=self.shape[1]),
                np.bincount(m.indices, weights=m.data * m.data, minlength=self.shape[1]))

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.matrix @ x


# ---------------------------------------------------------------- the solve's conjugate-gradient vector steps, fused

@njit(**JIT)
def _apply_total(acc, lam, p, ap):
    """ap = sum_c acc[c] + lam p (the normal operator's result); -> per channel p . ap."""
    d0 = d1 = d2 = 0.0
    for i in prange(p.shape[0]):
        a0, a1, a2 = lam[i] * p[i, 0], lam[i] * p[i, 1], lam[i] * p[i, 2]
        for c in range(acc.shape[0]):
            a0 += acc[c, i, 0]
            a1 += acc[c, i, 1]
            a2 += acc[c, i, 2]
        ap[i, 0], ap[i, 1], ap[i, 2] = a0, a1, a2
        d0 += p[i, 0] * a0
        d1 += p[i, 1] * a1
        d2 += p[i, 2] * a2
    return np.array([d0, d1, d2])


@njit(**JIT)
def _step(x, r, p, ap, alpha, precond, z):
    """x += alpha p, r -= alpha ap, z = precond r (alpha per channel); -> (per channel r . r, r . z)."""
    rr0 = rr1 = rr2 = 0.0
    rz0 = rz1 = rz2 = 0.0
    for i in prange(x.shape[0]):
        r0 = r[i, 0] - alpha[0] * ap[i, 0]
        r1 = r[i, 1] - alpha[1] * ap[i, 1]
        r2 = r[i, 2] - alpha[2] * ap[i, 2]
        x[i, 0] += alpha[0] * p[i, 0]
        x[i, 1] += alpha[1] * p[i, 1]
        x[i, 2] += alpha[2] * p[i, 2]
        r[i, 0], r[i, 1], r[i, 2] = r0, r1, r2
        z0, z1, z2 = precond[i] * r0, precond[i] * r1, precond[i] * r2
        z[i, 0], z[i, 1], z[i, 2] = z0, z1, z2
        rr0 += r0 * r0
        rr1 += r1 * r1
        rr2 += r2 * r2
        rz0 += r0 * z0
        rz1 += r1 * z1
        rz2 += r2 * z2
    return np.array([rr0, rr1, rr2]), np.array([rz0, rz1, rz2])


@njit(**JIT)
def _direction(p, z, beta):
    """p = z + beta p (beta per channel)."""
    for i in prange(p.shape[0]):
        p[i, 0] = z[i, 0] + beta[0] * p[i, 0]
        p[i, 1] = z[i, 1] + beta[1] * p[i, 1]
        p[i, 2] = z[i, 2] + beta[2] * p[i, 2]


def conjugate_gradients(a: WeightProducts, lam: np.ndarray, precond: np.ndarray, b: np.ndarray, x: np.ndarray,
                        iterations: int, tolerance: float) -> tuple[np.ndarray, int]:
    """Jacobi-preconditioned CG on (W^T W + diag(lam)) x = b, the three channels at once, each vector step one
    compiled pass (``ops`` of the numpy loop in ``strata.pipeline.capture._conjugate_gradients_reference``,
    which the tests compare): -> (x, iterations run). ``x``: the start, updated in place."""
    m = a.matrix
    lam = np.ascontiguousarray(lam, np.float64)
    precond = np.ascontiguousarray(precond, np.float64)
    acc = a._acc(3)
    ap = np.empty_like(x)
    _normal_products(m.indptr, m.indices, m.data, x, a.bounds, acc)
    _apply_total(acc, lam, x, ap)
    r = b - ap
    z = precond[:, None] * r
    p = z.copy()
    rz = (r * z).sum(0)
    bnorm = np.maximum(np.linalg.norm(b, axis=0), 1e-30)
    it = 0
    for it in range(1, iterations + 1):
        _normal_products(m.indptr, m.indices, m.data, p, a.bounds, acc)
        pap = _apply_total(acc, lam, p, ap)
        alpha = rz / np.maximum(pap, 1e-30)
        rr, rz_new = _step(x, r, p, ap, alpha, precond, z)
        if np.all(np.sqrt(rr) <= tolerance * bnorm):
            break
        _direction(p, z, rz_new / np.maximum(rz, 1e-30))
        rz = rz_new
    return x, it
