"""Area-weighted sampling of an equirectangular image: what a camera pixel sees, not one point of it.

A perspective view of the panorama drawn by point samples (``strata.ops.tangent.sample_erp``, bilinear)
is right wherever a view pixel spans at most one ERP pixel. Towards the poles it does not: a row at
latitude phi holds W samples round a circle cos(phi) long, so a view pixel there spans 1 / cos(phi) ERP
columns (2x at 60 degrees, ~100x a few pixels from the nadir) and a bilinear sample keeps an aliased grain
of them -- a reference no scene drawn from Gaussians (which average) can or should match.

``sample_erp_area``: each sample is the mean of the ERP (pixels as constant squares) over its footprint,
a disc of the given angular radius taken as its bounding box in (longitude, latitude): half-widths
asin(sin(r) / cos(phi)) (the whole row where the disc holds the pole) and r, at least one ERP pixel wide
each way. A box exactly one pixel wide on each axis averages the same four pixels with the same weights
as bilinear interpolation, so the two agree wherever a footprint is no larger than a pixel, and there the
samples are ``sample_erp``'s, bit for bit; only the larger footprints are integrated, by a summed-area
table (float64) wrapped round the seam (compiled, both cores). ``sample_erp_area_reference`` is the slow reference: each ERP
pixel's overlap with the box, summed pixel by pixel.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .erp import directions_to_erp
from .tangent import TangentView, focal, sample_erp, view_directions

JIT = dict(cache=True, error_model="numpy", fastmath=False)


def pinhole_pixel_radius(f: float, width: int, height: int) -> np.ndarray:  # [height, width] radians
    """Half the angular side of each pixel of a pinhole camera (focal ``f`` pixels, centred): a pixel theta
    off the axis spans cos^2(theta) / f radially and cos(theta) / f across; their geometric mean is the side."""
    x, y = np.meshgrid((np.arange(width) + 0.5 - width / 2.0) / f, (np.arange(height) + 0.5 - height / 2.0) / f)
    cos_t = 1.0 / np.sqrt(1.0 + x * x + y * y)
    return 0.5 * cos_t**1.5 / f


def view_pixel_radius(view: TangentView, size: int) -> np.ndarray:  # [size, size] radians
    return pinhole_pixel_radius(focal(view, size), size, size)


def footprint_box(directions: np.ndarray, radius: np.ndarray, width: int, height: int,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """-> (u, v, du, dv): each footprint's centre in ERP pixel coordinates (``directions_to_erp``: pixel
    centres at integers) and its box's width and height in ERP pixels (at least 1, du at most the width)."""
    u, v = directions_to_erp(directions, width, height)
    d = np.asarray(directions, np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    cos_lat = np.sqrt(np.maximum(0.0, 1.0 - np.clip(d[..., 1], -1.0, 1.0) ** 2))
    r = np.asarray(radius, np.float64)
    ratio = np.sin(r) / np.maximum(cos_lat, 1e-12)
    half_lon = np.where(ratio >= 1.0, np.pi, np.arcsin(np.minimum(ratio, 1.0)))
    du = np.clip(half_lon * width / np.pi, 1.0, float(width))
    dv = np.maximum(2.0 * r * height / np.pi, 1.0)
    return u, v, du, dv


def summed_area(erp: np.ndarray) -> np.ndarray:  # [H, W, C] -> [H + 1, W + 1, C] float64
    h, w, ch = erp.shape
    s = np.zeros((h + 1, w + 1, ch), np.float64)
    s[1:, 1:] = np.cumsum(np.cumsum(erp.astype(np.float64), axis=0), axis=1)
    return s


@njit(**JIT)
def _integral(s: np.ndarray, x: float, y: float, c: int) -> float:
    """The ERP's integral over [0, x] x [0, y] in channel c (pixel (r, c) the unit square [c, c + 1] x
    [r, r + 1]): bilinear in the summed-area table, x wrapped round the seam (each turn a whole row span)."""
    h, w = s.shape[0] - 1, s.shape[1] - 1
    turns = np.floor(x / w)
    xr = x - turns * w
    i = min(int(np.floor(xr)), w - 1)
    fu = xr - i
    j = min(int(np.floor(y)), h - 1)
    fv = y - j
    top = (1 - fu) * s[j, i, c] + fu * s[j, i + 1, c]
    bottom = (1 - fu) * s[j + 1, i, c] + fu * s[j + 1, i + 1, c]
    whole = (1 - fv) * s[j, w, c] + fv * s[j + 1, w, c]
    return (1 - fv) * top + fv * bottom + turns * whole


@njit(parallel=True, **JIT)
def _box_means(s: np.ndarray, u: np.ndarray, v: np.ndarray, du: np.ndarray, dv: np.ndarray, out: np.ndarray) -> None:
    h = s.shape[0] - 1
    for n in prange(len(u)):
        x0, x1 = u[n] + 0.5 - du[n] / 2, u[n] + 0.5 + du[n] / 2
        y0 = min(max(v[n] + 0.5 - dv[n] / 2, 0.0), h)
        y1 = min(max(v[n] + 0.5 + dv[n] / 2, 0.0), h)
        area = (x1 - x0) * (y1 - y0)
        for c in range(s.shape[2]):
            out[n, c] = (_integral(s, x1, y1, c) - _integral(s, x0, y1, c) - _integral(s, x1, y0, c)
                         + _integral(s, x0, y0, c)) / area


def _box_mean(s: np.ndarray, u: np.ndarray, v: np.ndarray, du: np.ndarray, dv: np.ndarray) -> np.ndarray:  # -> [N, C]
    out = np.empty((len(u), s.shape[2]), np.float64)
    _box_means(np.ascontiguousarray(s, np.float64), *(np.ascontiguousarray(a, np.float64).ravel() for a in (u, v, du, dv)), out)
    return out


def sample_erp_area(erp: np.ndarray,  # [H, W] or [H, W, C]
                    directions: np.ndarray,  # [..., 3]
                    radius: np.ndarray,  # [...] each sample's angular footprint radius, radians
                    table: np.ndarray | None = None,  # ``summed_area(erp)``, made once for many calls
                    ) -> np.ndarray:  # [..., C] (or [...]) float32
    """The ERP averaged over each sample's footprint (module docstring); ``sample_erp`` where it is a pixel."""
    erp = np.asarray(erp)
    flat = erp[..., None] if erp.ndim == 2 else erp
    out = sample_erp(flat.astype(np.float32), directions).reshape(directions.shape[:-1] + flat.shape[2:])
    h, w = flat.shape[:2]
    u, v, du, dv = footprint_box(directions, np.broadcast_to(radius, directions.shape[:-1]), w, h)
    wide = (du > 1.0) | (dv > 1.0)
    if wide.any():
        out[wide] = _box_mean((table if table is not None else summed_area(flat)), u[wide], v[wide], du[wide], dv[wide]).astype(np.float32)
    return out[..., 0] if erp.ndim == 2 else out


def erp_to_view_area(erp: np.ndarray, view: TangentView, size: int, table: np.ndarray | None = None) -> np.ndarray:
    """``strata.ops.tangent.erp_to_view`` with every pixel the mean of what it spans (``sample_erp_area``)."""
    return sample_erp_area(erp, view_directions(view, size), view_pixel_radius(view, size), table)


def sample_erp_area_reference(erp: np.ndarray,  # [H, W, C]
                              directions: np.ndarray,  # [N, 3]
                              radius: np.ndarray) -> np.ndarray:  # [N] -> [N, C] float64
    """The slow reference for the boxes ``sample_erp_area`` integrates: per sample, every ERP pixel's overlap
    with its box (columns taken modulo the width), summed one pixel at a time."""
    h, w = erp.shape[:2]
    u, v, du, dv = footprint_box(directions, radius, w, h)
    out = np.zeros((len(u), erp.shape[2]))
    for n in range(len(u)):
        x0, x1 = u[n] + 0.5 - du[n] / 2, u[n] + 0.5 + du[n] / 2
        y0, y1 = max(0.0, v[n] + 0.5 - dv[n] / 2), min(float(h), v[n] + 0.5 + dv[n] / 2)
        acc, area = np.zeros(erp.shape[2]), 0.0
        for r in range(int(np.floor(y0)), int(np.ceil(y1))):
            oy = min(y1, r + 1) - max(y0, r)
            for c in range(int(np.floor(x0)), int(np.ceil(x1))):
                ox = min(x1, c + 1) - max(x0, c)
                if ox > 0 and oy > 0:
                    acc += ox * oy * erp[min(r, h - 1), c % w]
                    area += ox * oy
        out[n] = acc / area
    return out
