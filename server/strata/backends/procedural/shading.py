"""Procedural shading for the ray caster: value noise, the sky, texture albedos, lights and shadows.

``_shade`` lights one hit (sun and lamps with shadow rays through ``intersect``, ambient occlusion,
fog, Fresnel reflection of the sky or the room's ambient); ``_tonemap`` / ``_srgb`` turn linear
radiance into display values.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .intersect import JIT, SHAPE_DOME, T_MAX, intersect

(TEX_PLAIN, TEX_WOOD, TEX_BRICK, TEX_GRASS, TEX_WATER, TEX_FABRIC, TEX_MARBLE, TEX_TILES, TEX_SAND, TEX_SNOW,
 TEX_ROCK, TEX_METAL, TEX_LEAVES, TEX_BARK, TEX_ASPHALT, TEX_PLASTER, TEX_EMISSIVE, TEX_GLASS, TEX_STARS) = range(19)


@njit(**JIT)
def _hash(a: int, b: int, c: int) -> float:
    h = (a * 73856093 ^ b * 19349663 ^ c * 83492791) & 0xFFFFFFFF
    h = ((h ^ (h >> 16)) * 0x45D9F3B) & 0xFFFFFFFF
    h = ((h ^ (h >> 16)) * 0x45D9F3B) & 0xFFFFFFFF
    return ((h ^ (h >> 16)) & 0xFFFFFF) / 16777216.0


@njit(**JIT)
def _noise3(x: float, y: float, z: float) -> float:
    ix, iy, iz = int(np.floor(x)), int(np.floor(y)), int(np.floor(z))
    fx, fy, fz = x - ix, y - iy, z - iz
    ux, uy, uz = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy), fz * fz * (3 - 2 * fz)
    out = 0.0
    for dz in range(2):
        for dy in range(2):
            for dx in range(2):
                w = (ux if dx else 1 - ux) * (uy if dy else 1 - uy) * (uz if dz else 1 - uz)
                out += w * _hash(ix + dx, iy + dy, iz + dz)
    return out


@njit(**JIT)
def _fbm3(x: float, y: float, z: float, octaves: int) -> float:
    s, a, f = 0.0, 0.5, 1.0
    for _ in range(octaves):
        s += a * _noise3(x * f, y * f, z * f)
        a *= 0.5
        f *= 2.03
    return s


@njit(**JIT)
def _sky(dx, dy, dz, light):
    zen, hor = light[3:6], light[6:9]
    sun = light[0:3]
    up = max(dy, 0.0)
    w = np.sqrt(up)
    r = hor[0] * (1 - w) + zen[0] * w
    g = hor[1] * (1 - w) + zen[1] * w
    b = hor[2] * (1 - w) + zen[2] * w
    if dy < 0:
        f = min(-dy * 4, 1.0)
        r, g, b = r * (1 - 0.35 * f), g * (1 - 0.35 * f), b * (1 - 0.35 * f)
    cs = dx * sun[0] + dy * sun[1] + dz * sun[2]
    if cs > 0:
        glow = cs ** 48 * 0.45 + cs ** 6 * 0.08
        r += light[9] * glow
        g += light[10] * glow
        b += light[11] * glow
        if cs > 0.99995:
            r, g, b = r + light[9] * 12, g + light[10] * 12, b + light[11] * 12
    return r, g, b


@njit(**JIT)
def _albedo(tex, c1, c2, scale, x, y, z, nx, ny, nz):
    f = scale
    m = 0.0
    if tex == TEX_WOOD:
        ring = np.sin((x * 0.4 + z * 0.9 + 0.3 * _fbm3(x * f, y * f * 0.2, z * f, 3)) * f * 6.0)
        m = 0.5 + 0.5 * ring
        m = m * m
    elif tex == TEX_BRICK:
        bx = (x + z) * f * 2.0
        by = y * f * 5.0
        row = np.floor(by)
        bxx = bx + 0.5 * (row % 2)
        mortar = min(abs(by - np.round(by)), abs(bxx - np.round(bxx)) * 0.5)
        m = 1.0 if mortar < 0.06 else 0.15 * _noise3(bxx * 3, by * 3, 0.0)
    elif tex == TEX_TILES:
        u, v = x * f, z * f
        if abs(ny) < 0.5:
            u, v = (x + z) * f, y * f
        gl = min(abs(u - np.round(u)), abs(v - np.round(v)))
        m = 1.0 if gl < 0.025 else 0.25 * _hash(int(np.floor(u)), int(np.floor(v)), 7)
    elif tex == TEX_MARBLE:
        m = 0.5 + 0.5 * np.sin((x + y * 0.7) * f * 3 + 6 * _fbm3(x * f, y * f, z * f, 4))
        m = m ** 3
    elif tex == TEX_FABRIC:
        m = 0.5 + 0.25 * (np.sin(x * f * 30) * np.sin(z * f * 30 + y * f * 30)) + 0.3 * _noise3(x * f * 3, y * f * 3, z * f * 3)
    elif tex == TEX_PLAIN or tex == TEX_METAL or tex == TEX_GLASS or tex == TEX_EMISSIVE or tex == TEX_PLASTER:
        m = 0.08 * _fbm3(x * 4 * f, y * 4 * f, z * 4 * f, 2)
        if tex == TEX_PLASTER:
            m = 0.5 * _fbm3(x * 2 * f, y * 2 * f, z * 2 * f, 4)
    else:  # natural surfaces: grass, sand, snow, rock, leaves, bark, asphalt, water
        oct = 5 if tex != TEX_ASPHALT else 3
        m = _fbm3(x * f, y * f * (4.0 if tex == TEX_BARK else 1.0), z * f, oct)
        if tex == TEX_GRASS or tex == TEX_LEAVES:
            m = m * 0.7 + 0.5 * _noise3(x * f * 9, y * f * 9, z * f * 9) * 0.6
        elif tex == TEX_SAND:
            m = 0.6 * m + 0.4 * (0.5 + 0.5 * np.sin((x + 0.6 * z) * f * 4 + 3 * m))
        elif tex == TEX_ROCK:
            m = min(max((m - 0.3) * 1.8, 0.0), 1.0)
            if ny > 0.8 and c2[2] > 0.8:  # snow caps on the upward faces of far mountains
                m = 1.0
        elif tex == TEX_ASPHALT:
            m = 0.3 * m
            if abs(x) < 0.08 and (np.floor(z * 0.5) % 2 == 0):  # the centre line
                m = 1.0
        elif tex == TEX_WATER:
            m = 0.5 + 0.5 * np.sin(x * f * 2 + 2 * _noise3(x * f, 0.0, z * f)) * np.sin(z * f * 1.7)
    m = min(max(m, 0.0), 1.0)
    return c1[0] * (1 - m) + c2[0] * m, c1[1] * (1 - m) + c2[1] * m, c1[2] * (1 - m) + c2[2] * m


@njit(**JIT)
def _shade(ox, oy, oz, dx, dy, dz, t, i, nx, ny, nz, scene, light, lamps, excluded, ao_range):
    shape, rot, center, size, bound, params, inst, mat, tex, c1, c2, scale, emit = scene
    if i < 0:
        return _sky(dx, dy, dz, light)
    if shape[i] == SHAPE_DOME:
        r, g, b = _sky(dx, dy, dz, light)
        if tex[mat[i]] == TEX_STARS and dy > 0:
            cell = 300.0
            sx_, sy_, sz_ = int(np.floor(dx * cell)), int(np.floor(dy * cell)), int(np.floor(dz * cell))
            if _hash(sx_, sy_, sz_) > 0.9985:
                r, g, b = r + 0.8, g + 0.8, b + 0.9
        return r, g, b
    if nx * dx + ny * dy + nz * dz > 0:
        nx, ny, nz = -nx, -ny, -nz
    px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
    eps = 1e-4 * (1.0 + t)
    qx, qy, qz = px + nx * eps, py + ny * eps, pz + nz * eps
    m = mat[i]
    ar, ag, ab = _albedo(tex[m], c1[m], c2[m], scale[m], px, py, pz, nx, ny, nz)
    # the light / occlusion samples are keyed by the surface point (2 mm cells), not by the pixel: the
    # residual noise then belongs to the surface like a texture, identical from every camera, so two
    # renders of one scene from different viewpoints agree (the ground truth must be view-consistent)
    kx, ky, kz = int(np.floor(px * 500.0)), int(np.floor(py * 500.0)), int(np.floor(pz * 500.0))
    r1 = _hash(kx, ky, kz * 3 + 1)
    r2 = _hash(ky, kz, kx * 3 + 2)
    r3 = _hash(kz, kx, ky * 3 + 5)
    lr, lg, lb = 0.0, 0.0, 0.0
    # key light: the sun (directional) with a soft shadow from a jittered direction
    if light[9] + light[10] + light[11] > 0:
        sx, sy, sz = light[0] + (r1 - 0.5) * 0.03, light[1] + (r2 - 0.5) * 0.03, light[2] + (r3 - 0.5) * 0.03
        sn = np.sqrt(sx * sx + sy * sy + sz * sz)
        sx, sy, sz = sx / sn, sy / sn, sz / sn
        ndl = nx * sx + ny * sy + nz * sz
        if ndl > 0:
            th, _, _, _, _ = intersect(qx, qy, qz, sx, sy, sz, shape, rot, center, size, bound, params, excluded, inst, T_MAX, True, True)
            if th >= T_MAX:
                lr, lg, lb = light[9] * ndl, light[10] * ndl, light[11] * ndl
    # point lights; the first with radius 0 is the shadowed key light of a room
    for k in range(len(lamps)):
        lx, ly, lz = lamps[k, 0], lamps[k, 1], lamps[k, 2]
        if lamps[k, 6] == 0.0:
            lx, lz = lx + (r1 - 0.5) * 0.6, lz + (r2 - 0.5) * 0.6
        vx, vy, vz = lx - px, ly - py, lz - pz
        dist2 = vx * vx + vy * vy + vz * vz
        dist = np.sqrt(dist2)
        vx, vy, vz = vx / dist, vy / dist, vz / dist
        ndl = nx * vx + ny * vy + nz * vz
        if ndl <= 0:
            continue
        if lamps[k, 6] == 0.0:
            th, _, _, _, _ = intersect(qx, qy, qz, vx, vy, vz, shape, rot, center, size, bound, params, excluded, inst, dist - 0.05, True, True)
            if th < dist - 0.05:
                continue
            fall = ndl / (1.0 + 0.08 * dist2)
        else:
            if dist > lamps[k, 6]:
                continue
            edge = 1.0 - dist / lamps[k, 6]
            fall = ndl * edge * edge / (0.3 + dist2)
        lr += lamps[k, 3] * fall
        lg += lamps[k, 4] * fall
        lb += lamps[k, 5] * fall
    # ambient with one ambient-occlusion ray in the cosine hemisphere
    phi = 2 * np.pi * r1
    sr = np.sqrt(r2)
    tx, ty, tz = (1.0, 0.0, 0.0) if abs(nx) < 0.9 else (0.0, 1.0, 0.0)
    bx, by, bz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
    bn = np.sqrt(bx * bx + by * by + bz * bz)
    bx, by, bz = bx / bn, by / bn, bz / bn
    cx, cy, cz = ny * bz - nz * by, nz * bx - nx * bz, nx * by - ny * bx
    hz = np.sqrt(max(0.0, 1 - r2))
    ax = bx * sr * np.cos(phi) + cx * sr * np.sin(phi) + nx * hz
    ay = by * sr * np.cos(phi) + cy * sr * np.sin(phi) + ny * hz
    az = bz * sr * np.cos(phi) + cz * sr * np.sin(phi) + nz * hz
    ta, _, _, _, _ = intersect(qx, qy, qz, ax, ay, az, shape, rot, center, size, bound, params, excluded, inst, ao_range, True, True)
    occl = 0.35 if ta < ao_range else 1.0
    sky_w = (0.6 + 0.4 * ny) * occl
    lr += light[12] * sky_w
    lg += light[13] * sky_w
    lb += light[14] * sky_w
    r, g, b = ar * lr, ag * lg, ab * lb
    tx_ = tex[m]
    if tx_ == TEX_EMISSIVE:
        r, g, b = r + c1[m][0] * emit[m], g + c1[m][1] * emit[m], b + c1[m][2] * emit[m]
    if tx_ == TEX_METAL or tx_ == TEX_WATER or tx_ == TEX_GLASS or tx_ == TEX_SNOW:
        cosi = -(dx * nx + dy * ny + dz * nz)
        fres = (0.04 if tx_ != TEX_METAL else 0.25) + 0.6 * (1 - cosi) ** 5
        if tx_ == TEX_SNOW:
            fres *= 0.3
        rx, ry, rz = dx + 2 * cosi * nx, dy + 2 * cosi * ny, dz + 2 * cosi * nz
        sr_, sg_, sb_ = _sky(rx, ry, rz, light)
        if light[9] + light[10] + light[11] == 0:  # indoors: reflect the room's ambient instead of a sky
            sr_, sg_, sb_ = light[12] * 1.5, light[13] * 1.5, light[14] * 1.5
        r, g, b = r * (1 - fres) + sr_ * fres * occl, g * (1 - fres) + sg_ * fres * occl, b * (1 - fres) + sb_ * fres * occl
    return r, g, b


@njit(**JIT)
def _tonemap(v, exposure):
    v = max(v * exposure, 0.0)
    v = (v * (2.51 * v + 0.03)) / (v * (2.43 * v + 0.59) + 0.14)  # ACES fit (Narkowicz 2015)
    return min(max(v, 0.0), 1.0)


@njit(**JIT)
def _srgb(v):
    return 12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055
