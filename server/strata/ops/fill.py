"""Harmonic (Laplace) fill of masked values on the ERP grid: columns wrap, rows stop at the poles.

``laplace_fill`` solves the discrete Laplace equation over the masked pixels with the unmasked
4-neighbours as fixed boundary values (``wrap=False`` for a crop: no neighbours past its sides).
Small problems are solved directly (sparse LU, every channel at once); large ones coarse-to-fine:
solved at half resolution (recursively), upsampled as the starting point, and finished with
conjugate gradients at full resolution, so memory stays bounded at 4096 x 2048.
``laplace_fill_reference`` is the slow, obvious Jacobi iteration the tests compare with.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

MAX_DIRECT = 250_000  # unknowns solved by sparse LU (about 1.5 s at 216k on 2 cores); above this, coarse-to-fine


def _neighbours(h: int, w: int, idx: np.ndarray, wrap: bool) -> list[np.ndarray]:
    r, c = np.divmod(idx, w)
    if wrap:
        right, left = r * w + (c + 1) % w, r * w + (c - 1) % w
    else:
        right = np.where(c < w - 1, idx + 1, -1)
        left = np.where(c > 0, idx - 1, -1)
    up = np.where(r > 0, idx - w, -1)
    down = np.where(r < h - 1, idx + w, -1)
    return [right, left, up, down]


def _system(values: np.ndarray, mask: np.ndarray, wrap: bool, ignore: np.ndarray | None = None,
            ) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    h, w = mask.shape
    flat_mask = mask.ravel()
    flat_ignore = None if ignore is None else (ignore & ~mask).ravel()
    idx = np.flatnonzero(flat_mask)
    pos = np.full(h * w, -1, np.int64)
    pos[idx] = np.arange(len(idx))
    flat_v = values.reshape(h * w, -1).astype(np.float64)
    rows, cols, data = [], [], []
    diag = np.zeros(len(idx))
    rhs = np.zeros((len(idx), flat_v.shape[1]))
    for nb in _neighbours(h, w, idx, wrap):
        exists = nb >= 0
        nbc = np.where(exists, nb, 0)
        if flat_ignore is not None:
            exists &= ~flat_ignore[nbc]
        unknown = exists & flat_mask[nbc]
        known = exists & ~flat_mask[nbc]
        diag += exists
        rows.append(np.flatnonzero(unknown))
        cols.append(pos[nbc[unknown]])
        data.append(-np.ones(unknown.sum()))
        rhs[known] += flat_v[nbc[known]]
    # a weak pull to the mean boundary value keeps pieces with no boundary (or no neighbour) well posed
    eps = 1e-8
    known_mean = flat_v[~flat_mask & (True if flat_ignore is None else ~flat_ignore)].mean(axis=0) if (~flat_mask).any() else 0.0
    diag = diag + eps
    rhs += eps * known_mean
    rows.append(np.arange(len(idx)))
    cols.append(np.arange(len(idx)))
    data.append(diag)
    a = sp.csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(len(idx), len(idx)))
    return a, rhs, idx


def laplace_fill(values: np.ndarray,  # [H, W] or [H, W, C] float
                 mask: np.ndarray,  # [H, W] bool, True = unknown
                 cg_iterations: int = 100, wrap: bool = True,
                 ignore: np.ndarray | None = None,  # [H, W] bool: neither unknown nor boundary (a barrier)
                 ) -> np.ndarray:
    mask = np.asarray(mask, bool)
    out = np.asarray(values, np.float64).copy()
    if not mask.any():
        return out
    if mask.all():
        raise ValueError("fill: every pixel is masked; there is no boundary to fill from")
    h, w = mask.shape
    a, rhs, idx = _system(out, mask, wrap, ignore)
    flat = out.reshape(h * w, -1)
    if len(idx) <= MAX_DIRECT or h < 8 or w < 16:
        solution = spla.splu(a.tocsc()).solve(rhs)
        flat[idx] = solution
        return flat.reshape(out.shape)
    # coarse-to-fine: a half-size pixel is known if any child is (their mean), else unknown if any
    # child is, else a barrier
    h2, w2 = h // 2, w // 2
    channels = flat.shape[1]
    crop = (slice(0, h2 * 2), slice(0, w2 * 2))
    m4 = mask[crop].reshape(h2, 2, w2, 2)
    ig = np.zeros((h, w), bool) if ignore is None else (ignore & ~mask)
    known4 = ~m4 & ~ig[crop].reshape(h2, 2, w2, 2)
    v = np.where(known4.reshape(h2 * 2, w2 * 2)[..., None], flat.reshape(h, w, channels)[crop], 0.0).reshape(h2, 2, w2, 2, channels)
    known = known4.sum(axis=(1, 3))
    coarse_mask = (known == 0) & m4.any(axis=(1, 3))
    coarse_ignore = (known == 0) & ~coarse_mask
    coarse_vals = np.where((known > 0)[..., None], v.sum(axis=(1, 3)) / np.maximum(known, 1)[..., None], 0.0)
    if not (known > 0).any():
        coarse_mask = coarse_mask.copy()
        coarse_mask[0, 0] = False
        coarse_vals[0, 0] = flat[~mask.ravel()].mean(axis=0)
    coarse = laplace_fill(coarse_vals, coarse_mask, cg_iterations, wrap,
                          coarse_ignore if coarse_ignore.any() else None).reshape(h2, w2, channels)
    m_inv = sp.diags(1.0 / a.diagonal())
    for c in range(channels):
        guess = cv2.resize(coarse[..., c].astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float64)
        x, _ = spla.cg(a, rhs[:, c], x0=guess.ravel()[idx], rtol=1e-7, maxiter=cg_iterations, M=m_inv)
        flat[idx, c] = x
    return flat.reshape(out.shape)


def laplace_fill_reference(values: np.ndarray, mask: np.ndarray, iterations: int = 20000, tol: float = 1e-10) -> np.ndarray:
    """Jacobi iteration of the same (wrapping) equation, neighbours by np.roll (slow; for tests)."""
    out = np.asarray(values, np.float64).copy()
    mask = np.asarray(mask, bool)
    out[mask] = out[~mask].mean()
    count = np.full(out.shape, 4.0)
    count[0] -= 1
    count[-1] -= 1
    for _ in range(iterations):
        s = np.roll(out, 1, axis=1) + np.roll(out, -1, axis=1)
        s[1:] += out[:-1]
        s[:-1] += out[1:]
        new = np.where(mask, s / count, out)
        if np.abs(new - out).max() < tol:
            return new
        out = new
    return out
