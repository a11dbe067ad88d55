"""Ray intersection with the procedural backend's analytic primitives (numba).

Shapes live in a unit space (box [-1, 1]^3, sphere |p| = 1, cylinder x^2 + z^2 = 1 with |y| <= 1,
cone apex at y = +1 with base radius 1 at y = -1) reached by rotation + per-axis scale; the ray
parameter t is preserved by that affine map, so depth is exact. Tori are sphere-traced in their
local frame and the terrain is marched over its height field (``terrain.height``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .terrain import RELIEF_END, height

SHAPE_BOX, SHAPE_SPHERE, SHAPE_CYLINDER, SHAPE_CONE, SHAPE_TORUS, SHAPE_PLANE, SHAPE_TERRAIN, SHAPE_DOME = range(8)
T_MAX = 1.0e5
JIT = dict(cache=True, error_model="numpy", fastmath=False)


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
