"""Equirectangular pixel <-> direction, exactly as shared-formats/SPEC.md section 1 defines them."""

from __future__ import annotations

import functools

import numpy as np


def erp_angles(u: np.ndarray,  # [...] float, column (pixel centre = integer)
               v: np.ndarray,  # [...] float, row from the top
               width: int, height: int,
               ) -> tuple[np.ndarray, np.ndarray]:  # longitude theta, latitude phi, radians
    theta = 2.0 * np.pi * (np.asarray(u, np.float64) + 0.5) / width - np.pi
    phi = np.pi / 2.0 - np.pi * (np.asarray(v, np.float64) + 0.5) / height
    return theta, phi


def erp_latitudes(height: int) -> np.ndarray:  # [H] latitude of each row's pixel centres, radians
    return np.pi / 2 - np.pi * (np.arange(height) + 0.5) / height


def erp_longitudes(width: int) -> np.ndarray:  # [W] longitude of each column's pixel centres, radians
    return 2 * np.pi * (np.arange(width) + 0.5) / width - np.pi


def edge_latitude(rows: np.ndarray, height: int) -> np.ndarray:
    """Latitude of the boundary above row ``rows`` (between rows r - 1 and r; r = height: the bottom)."""
    return np.pi / 2 - np.pi * np.asarray(rows) / height


def latitude_to_row(phi: np.ndarray, height: int) -> np.ndarray:
    """Fractional row (pixel centre = integer) at latitude ``phi``."""
    return (np.pi / 2 - np.asarray(phi)) / np.pi * height - 0.5


def erp_to_directions(u: np.ndarray, v: np.ndarray, width: int, height: int) -> np.ndarray:  # [..., 3] unit, RUB
    theta, phi = erp_angles(u, v, width, height)
    cos_phi = np.cos(phi)
    return np.stack([cos_phi * np.sin(theta), np.sin(phi), -cos_phi * np.cos(theta)], axis=-1)


@functools.lru_cache(maxsize=2)
def erp_pixel_directions(width: int, height: int) -> np.ndarray:  # [H, W, 3] float64, direction of every pixel centre
    """Computed once per size (a build asks for its panorama's grid a few dozen times: 50 MB and 0.6 CPU s
    at 2048 each, measured under load); read-only, so no caller can change what the next one gets."""
    v, u = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    out = erp_to_directions(u, v, width, height)
    out.setflags(write=False)
    return out


def directions_to_erp(d: np.ndarray,  # [..., 3] (need not be unit), RUB
                      width: int, height: int,
                      ) -> tuple[np.ndarray, np.ndarray]:  # u, v (fractional pixel coordinates)
    d = np.asarray(d, np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    theta = np.arctan2(d[..., 0], -d[..., 2])
    phi = np.arcsin(np.clip(d[..., 1], -1.0, 1.0))
    u = width * (theta + np.pi) / (2.0 * np.pi) - 0.5
    v = height * (np.pi / 2.0 - phi) / np.pi - 0.5
    return u, v


def seam_components(mask: np.ndarray, connectivity: int = 8) -> tuple[int, np.ndarray]:
    """Connected components of an ERP mask with the seam closed (column W-1 touches column 0, as on
    the sphere). -> (count including the background, [H, W] int32 labels: 0 outside the mask, pieces
    1..count-1)."""
    import cv2
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = np.asarray(mask, bool)
    h, w = m.shape
    count, comp = cv2.connectedComponents(m.astype(np.uint8), connectivity=connectivity)
    left, right = [], []
    for o in ((-1, 0, 1) if connectivity == 8 else (0,)):
        r = np.arange(max(0, -o), min(h, h - o))
        both = m[r, w - 1] & m[r + o, 0]
        right.append(comp[r[both], w - 1])
        left.append(comp[r[both] + o, 0])
    a, b = np.concatenate(right), np.concatenate(left)
    _, joined = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(count, count)), directed=False)
    pieces = np.unique(joined[1:])
    lut = np.zeros(int(joined.max()) + 1, np.int32)
    lut[pieces] = np.arange(1, len(pieces) + 1)
    return len(pieces) + 1, lut[joined][comp].astype(np.int32)


def column_directions(width: int) -> np.ndarray:  # [W, 2] unit horizontal (x, z) of each column's centre
    lon = erp_longitudes(width)
    return np.stack([np.sin(lon), -np.cos(lon)], axis=1)
