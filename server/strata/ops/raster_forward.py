"""The fast rasteriser's forward pass (``strata.ops.raster_fast``): tile binning and compositing.

The visible Gaussians, sorted by distance from the camera (``rasterize_reference.SORT``), are gathered into depth order and binned into square
tiles (CSR lists, each front to back); tiles composite in parallel, Gaussian-major, keeping per
pixel the final transmittance and the last contributing list entry for the backward pass.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .raster_project import _A, _B, _BL, _C, _D, _G, _NP, _O, _P, _R, _U, _V, JIT
from .rasterize_reference import ALPHA_MAX, ALPHA_MIN, T_MIN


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


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _pair_alpha(dx, dy, ca, cb, cc, o, floor):
    """The alpha of one (Gaussian, pixel) pair at offset (dx, dy) from its image mean: min(ALPHA_MAX, o exp(power)),
    or 0 where the pair is dropped (power above 0 or under the floor, alpha under ALPHA_MIN)."""
    power = -0.5 * (ca * dx * dx + 2 * cb * dx * dy + cc * dy * dy)
    if power > 0 or power < floor:
        return 0.0
    a = min(ALPHA_MAX, o * np.exp(power))
    return a if a >= ALPHA_MIN else 0.0


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _tile_rect(t, tile, tiles_x, width, height):
    """Tile t's pixels: -> (tx0, ty0, tx1, ty1) inclusive, its width tw and its pixel count."""
    tx0 = (t % tiles_x) * tile
    ty0 = (t // tiles_x) * tile
    tx1 = min(tx0 + tile, width) - 1
    ty1 = min(ty0 + tile, height) - 1
    tw = tx1 - tx0 + 1
    return tx0, ty0, tx1, ty1, tw, tw * (ty1 - ty0 + 1)


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _entry(e, sbox, spacked, tx0, ty0, tx1, ty1):
    """List entry e in a tile: its pixel box clipped to the tile (x0, x1, y0, y1), then its image mean (u, v),
    conic (A, B, C), opacity and power floor."""
    return (max(sbox[e, 0], tx0), min(sbox[e, 1], tx1), max(sbox[e, 2], ty0), min(sbox[e, 3], ty1),
            spacked[e, _U], spacked[e, _V], spacked[e, _A], spacked[e, _B], spacked[e, _C], spacked[e, _O], spacked[e, _P])


@njit(**JIT)
def _forward(start, entries, spacked, sbox, tile, tiles_x, width, height, bg, active, rgb, acc, depth, t_final, last):
    # Gaussian-major inside a tile: each list entry visits only its box's pixels in the tile, so the cost is
    # the pairs the reference enumerates (not tile pixels x list length); a pixel is done once T < T_MIN.
    # ``active`` [tiles] bool: the tiles drawn (the others' pixels are left as the caller filled them)
    ntiles = start.shape[0] - 1
    for t in prange(ntiles):
        if not active[t]:
            continue
        tx0, ty0, tx1, ty1, tw, npix = _tile_rect(t, tile, tiles_x, width, height)
        tt = np.ones(npix)
        col = np.zeros((npix, 4))
        lk = np.full(npix, -1, np.int64)
        done = 0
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
