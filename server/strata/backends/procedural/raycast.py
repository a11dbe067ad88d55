"""Ray casting of the procedural backend's scenes (numba, parallel over image rows).

Stateless numerics: the scene arrives as flat arrays (see ``SceneArrays`` in
``strata.backends.procedural.render``), images leave as arrays. Intersection is in ``intersect``,
lighting and tone mapping in ``shading``; this module makes the camera rays and runs the kernel.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .intersect import JIT, T_MAX, intersect
from .shading import _hash, _shade, _srgb, _tonemap

CAM_ERP, CAM_PERSPECTIVE = 0, 1


@njit(**JIT)
def pixel_ray(cam_type, cam, width, height, u, v):
    """Camera ray for fractional pixel (u, v) (pixel centre = integer); cam = [pos(3), rot(9, row-major cam->world), fov_y]."""
    if cam_type == CAM_ERP:
        theta = 2 * np.pi * (u + 0.5) / width - np.pi
        phi = np.pi / 2 - np.pi * (v + 0.5) / height
        x, y, z = np.cos(phi) * np.sin(theta), np.sin(phi), -np.cos(phi) * np.cos(theta)
    else:
        tan_half = np.tan(cam[12] / 2)
        x = (2 * (u + 0.5) / width - 1) * tan_half * width / height
        y = (1 - 2 * (v + 0.5) / height) * tan_half
        z = -1.0
        n = np.sqrt(x * x + y * y + 1)
        x, y, z = x / n, y / n, z / n
    wx = cam[3] * x + cam[4] * y + cam[5] * z
    wy = cam[6] * x + cam[7] * y + cam[8] * z
    wz = cam[9] * x + cam[10] * y + cam[11] * z
    return wx, wy, wz


@njit(parallel=True, **JIT)
def render_kernel(cam_type, cam, width, height, ss, scene, light, lamps, excluded, ao_range, salt, rgb, depth, instance):
    """RGB (ss x ss stratified, tone-mapped, sRGB uint8), radial depth and instance id of the pixel-centre ray."""
    shape, rot, center, size, bound, params, inst = scene[0], scene[1], scene[2], scene[3], scene[4], scene[5], scene[6]
    n_chunks = 64
    ox, oy, oz = cam[0], cam[1], cam[2]
    fog, exposure = light[15], light[19]
    for chunk in prange(n_chunks):
        for row in range(chunk, height, n_chunks):  # round-robin rows: sky rows are cheap, ground rows are not
            for col in range(width):
                dx, dy, dz = pixel_ray(cam_type, cam, width, height, float(col), float(row))
                t, i, _, _, _ = intersect(ox, oy, oz, dx, dy, dz, shape, rot, center, size, bound, params, excluded, inst, T_MAX, False, False)
                depth[row, col] = t if i >= 0 else np.inf
                instance[row, col] = inst[i] if i >= 0 else 0
                acc_r, acc_g, acc_b = 0.0, 0.0, 0.0
                for sy in range(ss):
                    for sx in range(ss):
                        key = ((row * width + col) * ss + sy) * ss + sx + salt
                        ju = (sx + _hash(key, 1, 1)) / ss - 0.5
                        jv = (sy + _hash(key, 2, 2)) / ss - 0.5
                        ex, ey, ez = pixel_ray(cam_type, cam, width, height, col + ju, row + jv)
                        ts, si, nx, ny, nz = intersect(ox, oy, oz, ex, ey, ez, shape, rot, center, size, bound, params, excluded, inst, T_MAX, False, False)
                        r, g, b = _shade(ox, oy, oz, ex, ey, ez, ts, si, nx, ny, nz, scene, light, lamps, excluded, ao_range)
                        if fog > 0 and si >= 0:
                            f = 1.0 - np.exp(-fog * min(ts, 2000.0))
                            r = r * (1 - f) + light[16] * f
                            g = g * (1 - f) + light[17] * f
                            b = b * (1 - f) + light[18] * f
                        acc_r += _tonemap(r, exposure)
                        acc_g += _tonemap(g, exposure)
                        acc_b += _tonemap(b, exposure)
                inv = 1.0 / (ss * ss)
                rgb[row, col, 0] = np.uint8(min(255.0, _srgb(acc_r * inv) * 255.0 + 0.5))
                rgb[row, col, 1] = np.uint8(min(255.0, _srgb(acc_g * inv) * 255.0 + 0.5))
                rgb[row, col, 2] = np.uint8(min(255.0, _srgb(acc_b * inv) * 255.0 + 0.5))


__all__ = ["render_kernel", "intersect", "pixel_ray"]
