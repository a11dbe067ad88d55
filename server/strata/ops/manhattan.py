"""A Manhattan box room around the camera: fitted to floor-contact points seen from above, and the
distances from the camera to its faces. The depth prior's fallback when the room layout
(``strata.ops.room_layout``, walls at any angles) is off or finds nothing."""

from __future__ import annotations

import numpy as np


def fit_room(x: np.ndarray, z: np.ndarray, min_support: float = 0.015) -> tuple[float, float, float, float, float] | None:
    """Manhattan box around the camera from floor-contact points seen from above.
    -> (x0, x1, z0, z1, angle) in the frame rotated by ``angle`` (radians), or None if too few points."""
    if len(x) < 16:
        return None
    best = (-1.0, 0.0)
    bin_size = 0.05
    for angle in np.radians(np.arange(0.0, 90.0, 0.5)):
        c, s = np.cos(angle), np.sin(angle)
        xr, zr = c * x + s * z, -s * x + c * z
        score = 0.0
        for coord in (xr, zr):
            hist = np.bincount(((coord - coord.min()) / bin_size).astype(np.int64))
            score += float((hist.astype(np.float64) ** 2).sum())
        if score > best[0]:
            best = (score, angle)
    angle = best[1]
    c, s = np.cos(angle), np.sin(angle)
    xr, zr = c * x + s * z, -s * x + c * z
    need = max(3, int(min_support * len(x)))

    def extreme(coord: np.ndarray, sign: float) -> float | None:
        side = coord[coord * sign > 0] * sign
        if len(side) < need:
            return None
        hist = np.bincount((side / bin_size).astype(np.int64))
        supported = np.flatnonzero(hist >= need)
        if len(supported) == 0:
            return None
        return sign * (supported.max() + 0.5) * bin_size

    walls = [extreme(xr, -1.0), extreme(xr, 1.0), extreme(zr, -1.0), extreme(zr, 1.0)]
    if any(w is None for w in walls):
        return None
    return (*walls, angle)  # type: ignore[return-value]


def _box_exits(directions: np.ndarray, room: tuple[float, float, float, float, float], floor_y: float,
               ceiling_y: float) -> np.ndarray:
    """[6, ...] distance along each ray to the floor, ceiling and walls x0, x1, z0, z1 (1e9 where parallel or behind)."""
    x0, x1, z0, z1, angle = room
    c, s = np.cos(angle), np.sin(angle)
    dx = c * directions[..., 0] + s * directions[..., 2]
    dz = -s * directions[..., 0] + c * directions[..., 2]
    dy = directions[..., 1]
    big = np.float64(1e9)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([np.where(dy < 0, floor_y / dy, big), np.where(dy > 0, ceiling_y / dy, big),
                         np.where(dx < 0, x0 / dx, big), np.where(dx > 0, x1 / dx, big),
                         np.where(dz < 0, z0 / dz, big), np.where(dz > 0, z1 / dz, big)])


def box_lines(box: tuple[float, float, float, float, float], cam_h: float) -> np.ndarray:
    """The box's four walls as room_layout lines (nx, nz, rho) in camera heights."""
    x0, x1, z0, z1, angle = box
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[-c, -s, -x0], [c, s, x1], [s, -c, -z0], [-s, c, z1]]) / np.array([1.0, 1.0, cam_h])


def box_depth(directions: np.ndarray, room: tuple[float, float, float, float, float], floor_y: float, ceiling_y: float) -> np.ndarray:
    """Exit distance of rays from the origin through the room box (origin inside)."""
    return _box_exits(directions, room, floor_y, ceiling_y).min(axis=0)


def box_surface(directions: np.ndarray, room: tuple[float, float, float, float, float], floor_y: float, ceiling_y: float) -> np.ndarray:
    """Which face of the room box each ray leaves through: 0 floor, 1 ceiling, 2..5 walls x0, x1, z0, z1."""
    return np.argmin(_box_exits(directions, room, floor_y, ceiling_y), axis=0).astype(np.uint8)


