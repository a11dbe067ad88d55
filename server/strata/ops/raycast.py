"""Ray casting of analytic primitives with procedural shading (numba, parallel over image rows).

Stateless numerics: the scene arrives as flat arrays (see ``SceneArrays`` in
``strata.backends.procedural.render``), images leave as arrays. Shapes live in
a unit space (box [-1, 1]^3, sphere |p| = 1, cylinder x^2 + z^2 = 1 with |y| <= 1,
cone apex at y = +1 with base radius 1 at y = -1) reached by rotation + per-axis
scale; the ray parameter t is preserved by that affine map, so depth is exact.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..backends.procedural.terrain import RELIEF_END, height

SHAPE_BOX, SHAPE_SPHERE, SHAPE_CYLINDER, SHAPE_CONE, SHAPE_TORUS, SHAPE_PLANE, SHAPE_TERRAIN, SHAPE_DOME = range(8)
(TEX_PLAIN, TEX_WOOD, TEX_BRICK, TEX_GRASS, TEX_WATER, TEX_FABRIC, TEX_MARBLE, TEX_TILES, TEX_SAND, TEX_SNOW,
 TEX_ROCK, TEX_METAL, TEX_LEAVES, TEX_BARK, TEX_ASPHALT, TEX_PLASTER, TEX_EMISSIVE, TEX_GLASS, TEX_STARS) = range(19)
CAM_ERP, CAM_PERSPECTIVE = 0, 1
T_MAX = 1.0e5
JIT = dict(cache=True, error_model="numpy", fastmath=False)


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


# ---------------------------------------------------------------------------------------------- shapes


@njit(**JIT)
def _box_unit(ox, oy, oz, dx, dy, dz, tmax):
    t0, t1 = -T_MAX, T_MAX
    axis0, sign0, axis1, sign1 = -1, 0.0, -1, 0.0
    for a in range(3):
        o = ox if a == 0 else (oy if a == 1 else oz)
        d = dx if a == 0 else (dy if a == 1 else dz)
        if abs(d) < 1e-15:
            if o < -1.0 or o > 1.0:
                return -1.0, 0.0, 0.0, 0.0
            continue
        ta, tb = (-1.0 - o) / d, (1.0 - o) / d
        sa = -1.0
        if ta > tb:
            ta, tb, sa = tb, ta, 1.0
        if ta > t0:
            t0, axis0, sign0 = ta, a, sa
        if tb < t1:
            t1, axis1, sign1 = tb, a, -sa
        if t0 > t1:
            return -1.0, 0.0, 0.0, 0.0
    t, axis, sign = t0, axis0, sign0
    if t < 1e-9:  # ray starts inside: the exit face
        t, axis, sign = t1, axis1, sign1
    if t < 1e-9 or t > tmax or axis < 0:
        return -1.0, 0.0, 0.0, 0.0
    return t, (sign if axis == 0 else 0.0), (sign if axis == 1 else 0.0), (sign if axis == 2 else 0.0)


@njit(**JIT)
def _quadratic(a, b, c):
    """Smallest and largest real roots of a t^2 + b t + c (nan when none)."""
    if abs(a) < 1e-15:
        if abs(b) < 1e-15:
            return np.nan, np.nan
        r = -c / b
        return r, r
    disc = b * b - 4 * a * c
    if disc < 0:
        return np.nan, np.nan
    sq = np.sqrt(disc)
    q = -0.5 * (b + sq) if b >= 0 else -0.5 * (b - sq)  # numerically stable pair
    r0, r1 = q / a, (c / q if q != 0 else q / a)
    return (r0, r1) if r0 <= r1 else (r1, r0)


@njit(**JIT)
def _sphere_unit(ox, oy, oz, dx, dy, dz, tmax):
    t0, t1 = _quadratic(dx * dx + dy * dy + dz * dz, 2 * (ox * dx + oy * dy + oz * dz), ox * ox + oy * oy + oz * oz - 1)
    if np.isnan(t0):
        return -1.0, 0.0, 0.0, 0.0
    t = t0 if t0 > 1e-9 else t1
    if t < 1e-9 or t > tmax:
        return -1.0, 0.0, 0.0, 0.0
    return t, ox + t * dx, oy + t * dy, oz + t * dz


@njit(**JIT)
def _caps(ox, oy, oz, dx, dy, dz, best, ys, radius_at):
    """Disc caps of cylinder / cone at y in ys with radius_at(y); returns (t, ny)."""
    bt, bn = best, 0.0
    for k in range(len(ys)):
        y = ys[k]
        if abs(dy) < 1e-15:
            continue
        t = (y - oy) / dy
        if t > 1e-9 and t < bt:
            x, z = ox + t * dx, oz + t * dz
            if x * x + z * z <= radius_at[k] * radius_at[k]:
                bt, bn = t, (1.0 if y > 0 else -1.0)
    return bt, bn


@njit(**JIT)
def _cylinder_unit(ox, oy, oz, dx, dy, dz, tmax):
    best, nx, ny, nz = T_MAX, 0.0, 0.0, 0.0
    t0, t1 = _quadratic(dx * dx + dz * dz, 2 * (ox * dx + oz * dz), ox * ox + oz * oz - 1)
    if not np.isnan(t0):
        for t in (t0, t1):
            if t > 1e-9 and t < best and abs(oy + t * dy) <= 1.0:
                best, nx, ny, nz = t, ox + t * dx, 0.0, oz + t * dz
    tc, nyc = _caps(ox, oy, oz, dx, dy, dz, best, (-1.0, 1.0), (1.0, 1.0))
    if tc < best:
        best, nx, ny, nz = tc, 0.0, nyc, 0.0
    if best > tmax or best >= T_MAX:
        return -1.0, 0.0, 0.0, 0.0
    return best, nx, ny, nz


@njit(**JIT)
def _cone_unit(ox, oy, oz, dx, dy, dz, tmax):
    best, nx, ny, nz = T_MAX, 0.0, 0.0, 0.0
    k = 1.0 - oy
    t0, t1 = _quadratic(dx * dx + dz * dz - dy * dy / 4, 2 * (ox * dx + oz * dz) + k * dy / 2, ox * ox + oz * oz - k * k / 4)
    if not np.isnan(t0):
        for t in (t0, t1):
            y = oy + t * dy
            if t > 1e-9 and t < best and -1.0 <= y <= 1.0:
                best, nx, ny, nz = t, 2 * (ox + t * dx), (1 - y) / 2, 2 * (oz + t * dz)
    tc, nyc = _caps(ox, oy, oz, dx, dy, dz, best, (-1.0,), (1.0,))
    if tc < best:
        best, nx, ny, nz = tc, 0.0, -1.0, 0.0
    if best > tmax or best >= T_MAX:
        return -1.0, 0.0, 0.0, 0.0
    return best, nx, ny, nz


@njit(**JIT)
def _torus_sdf(x, y, z, big, small):
    q = np.sqrt(x * x + z * z) - big
    return np.sqrt(q * q + y * y) - small


@njit(**JIT)
def _torus_local(ox, oy, oz, dx, dy, dz, big, small, tmax):
    """Sphere tracing inside the bounding sphere (d is unit here)."""
    rb = big + small
    b = ox * dx + oy * dy + oz * dz
    c = ox * ox + oy * oy + oz * oz - rb * rb
    disc = b * b - c
    if disc < 0:
        return -1.0, 0.0, 0.0, 0.0
    t = max(-b - np.sqrt(disc), 0.0)
    t_end = min(-b + np.sqrt(disc), tmax)
    for _ in range(160):
        x, y, z = ox + t * dx, oy + t * dy, oz + t * dz
        dist = _torus_sdf(x, y, z, big, small)
        if dist < 1e-7 * (1 + t):
            q = np.sqrt(x * x + z * z)
            s = (q - big) / max(q, 1e-12)
            return t, x * s, y, z * s
        t += dist
        if t > t_end:
            break
    return -1.0, 0.0, 0.0, 0.0


@njit(**JIT)
def _refine_crossing(ox, oy, oz, dx, dy, dz, base_y, amp, wavelength, flat, sx, sz, lo, g_lo, hi, g_hi):
    """The root of gap(t) in [lo, hi] (gap(lo) > 0 > gap(hi)) by the Illinois variant of regula falsi:
    it keeps the bracket like bisection but converges superlinearly on the smooth height field."""
    side = 0
    for _ in range(60):
        t = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        g = oy + t * dy - (base_y + height(ox + t * dx, oz + t * dz, amp, wavelength, flat, sx, sz))
        if g < 0:
            hi, g_hi = t, g
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            lo, g_lo = t, g
            if side == 1:
                g_hi *= 0.5
            side = 1
        if hi - lo < 1e-9 * (1.0 + hi) or abs(g) < 1e-10:
            break
    return t


@njit(**JIT)
def _terrain(ox, oy, oz, dx, dy, dz, base_y, amp, wavelength, flat, sx, sz, tmax, any_hit):
    """March the height field, then refine the crossing (occlusion queries only need to know there is one)."""
    # the relief above the tilted base plane is at most 1.43 amplitude (see terrain.height): a ray
    # above that and rising relative to the tilt never comes back down to the ground
    top = 1.45 * amp + 0.5
    rise = dy - sx * dx - sz * dz
    # beyond RELIEF_END from the origin the ground is its base plane: analytic there, marched inside
    a = dx * dx + dz * dz
    b = ox * dx + oz * dz
    c = ox * ox + oz * oz - RELIEF_END * RELIEF_END
    disc = b * b - a * c
    t_disc = (-b + np.sqrt(disc)) / a if a > 1e-12 and disc > 0 else T_MAX
    t_plane = T_MAX
    if rise < -1e-12:
        tp = (base_y + sx * ox + sz * oz - oy) / rise
        if tp > t_disc:
            t_plane = tp
    t = 0.0
    t_end = min(tmax, t_disc)
    min_step = max(0.02, t_end / 50.0) if t_end < 50.0 else 0.02  # short occlusion rays: at most ~50 steps
    prev_t = 0.0
    prev_gap = oy - (base_y + height(ox, oz, amp, wavelength, flat, sx, sz))
    if prev_gap < 0:
        return -1.0, 0.0, 0.0, 0.0
    for _ in range(2000):
        step = max(min_step, 0.45 * prev_gap / max(abs(dy) + 0.3, 0.3), 0.012 * t)
        t += step
        if t > t_end:
            break
        x, y, z = ox + t * dx, oy + t * dy, oz + t * dz
        if rise > 0 and y - base_y - sx * x - sz * z > top:
            return -1.0, 0.0, 0.0, 0.0
        gap = y - (base_y + height(x, z, amp, wavelength, flat, sx, sz))
        if gap < 0:
            if any_hit:
                return t, 0.0, 1.0, 0.0
            t = _refine_crossing(ox, oy, oz, dx, dy, dz, base_y, amp, wavelength, flat, sx, sz, prev_t, prev_gap, t, gap)
            x, z = ox + t * dx, oz + t * dz
            e = 0.05
            hx = height(x + e, z, amp, wavelength, flat, sx, sz) - height(x - e, z, amp, wavelength, flat, sx, sz)
            hz = height(x, z + e, amp, wavelength, flat, sx, sz) - height(x, z - e, amp, wavelength, flat, sx, sz)
            return t, -hx, 2 * e, -hz
        prev_t, prev_gap = t, gap
    if t_plane < tmax:
        return t_plane, -sx, 1.0, -sz
    return -1.0, 0.0, 0.0, 0.0


@njit(**JIT)
def intersect(ox, oy, oz, dx, dy, dz, shape, rot, center, size, bound, params, excluded, inst, tmax, any_hit, skip_dome):
    """Nearest hit -> (t, primitive index, world normal). d must be unit."""
    best_t, best_i = tmax, -1
    bnx, bny, bnz = 0.0, 0.0, 0.0
    for i in range(len(shape)):
        if excluded[inst[i]] or (skip_dome and shape[i] == SHAPE_DOME):
            continue
        if bound[i, 3] > 0:  # bounding sphere reject
            cx, cy, cz = ox - bound[i, 0], oy - bound[i, 1], oz - bound[i, 2]
            b = cx * dx + cy * dy + cz * dz
            c = cx * cx + cy * cy + cz * cz - bound[i, 3] * bound[i, 3]
            if c > 0 and b > 0:
                continue
            disc = b * b - c
            if disc < 0 or -b - np.sqrt(disc) > best_t:
                continue
        s = shape[i]
        # world -> local (rotation transpose), relative to the primitive centre
        px, py, pz = ox - center[i, 0], oy - center[i, 1], oz - center[i, 2]
        lx = rot[i, 0, 0] * px + rot[i, 1, 0] * py + rot[i, 2, 0] * pz
        ly = rot[i, 0, 1] * px + rot[i, 1, 1] * py + rot[i, 2, 1] * pz
        lz = rot[i, 0, 2] * px + rot[i, 1, 2] * py + rot[i, 2, 2] * pz
        ex = rot[i, 0, 0] * dx + rot[i, 1, 0] * dy + rot[i, 2, 0] * dz
        ey = rot[i, 0, 1] * dx + rot[i, 1, 1] * dy + rot[i, 2, 1] * dz
        ez = rot[i, 0, 2] * dx + rot[i, 1, 2] * dy + rot[i, 2, 2] * dz
        t, nx, ny, nz = -1.0, 0.0, 0.0, 0.0
        if s <= SHAPE_CONE:
            sx, sy, sz = size[i, 0], size[i, 1], size[i, 2]
            ux, uy, uz, vx, vy, vz = lx / sx, ly / sy, lz / sz, ex / sx, ey / sy, ez / sz
            if s == SHAPE_BOX:
                t, nx, ny, nz = _box_unit(ux, uy, uz, vx, vy, vz, best_t)
            elif s == SHAPE_SPHERE:
                t, nx, ny, nz = _sphere_unit(ux, uy, uz, vx, vy, vz, best_t)
            elif s == SHAPE_CYLINDER:
                t, nx, ny, nz = _cylinder_unit(ux, uy, uz, vx, vy, vz, best_t)
            else:
                t, nx, ny, nz = _cone_unit(ux, uy, uz, vx, vy, vz, best_t)
            nx, ny, nz = nx / sx, ny / sy, nz / sz  # inverse-transpose of the scale
        elif s == SHAPE_TORUS:
            t, nx, ny, nz = _torus_local(lx, ly, lz, ex, ey, ez, size[i, 0], size[i, 1], best_t)
        elif s == SHAPE_PLANE:
            if abs(ey) > 1e-12:
                tp = -ly / ey
                if 1e-9 < tp < best_t:
                    t, nx, ny, nz = tp, 0.0, 1.0, 0.0
        elif s == SHAPE_TERRAIN:
            t, nx, ny, nz = _terrain(ox, oy, oz, dx, dy, dz, center[i, 1], size[i, 1], size[i, 0], size[i, 2],
                                     params[i, 0], params[i, 1], best_t, any_hit)
            if t > 0:
                best_t, best_i = t, i
                n = np.sqrt(nx * nx + ny * ny + nz * nz)
                bnx, bny, bnz = nx / n, ny / n, nz / n
                if any_hit:
                    return best_t, best_i, bnx, bny, bnz
            continue
        else:  # dome, seen from inside
            r = size[i, 0]
            b = lx * ex + ly * ey + lz * ez
            c = lx * lx + ly * ly + lz * lz - r * r
            disc = b * b - c
            if disc >= 0:
                tp = -b + np.sqrt(disc)
                if 1e-9 < tp < best_t:
                    t, nx, ny, nz = tp, -lx - tp * ex, -ly - tp * ey, -lz - tp * ez
        if t > 0 and t < best_t:
            best_t, best_i = t, i
            # local -> world normal
            wx = rot[i, 0, 0] * nx + rot[i, 0, 1] * ny + rot[i, 0, 2] * nz
            wy = rot[i, 1, 0] * nx + rot[i, 1, 1] * ny + rot[i, 1, 2] * nz
            wz = rot[i, 2, 0] * nx + rot[i, 2, 1] * ny + rot[i, 2, 2] * nz
            n = np.sqrt(wx * wx + wy * wy + wz * wz) + 1e-30
            bnx, bny, bnz = wx / n, wy / n, wz / n
            if any_hit:
                return best_t, best_i, bnx, bny, bnz
    return best_t, best_i, bnx, bny, bnz


# ---------------------------------------------------------------------------------------------- shading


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
