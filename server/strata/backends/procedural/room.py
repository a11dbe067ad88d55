"""Indoor room geometry: a floor polygon in the room's own frame, walls, ceiling, and an optional doorway.

The room frame is the world rotated by the room's yaw about +Y (the camera at the origin of both);
every room primitive lives in one object per surface whose yaw is the room's, so the ray caster
applies the rotation. Polygons are counter-clockwise in (x, z); an edge p -> q with direction u has
outward normal (u_z, -u_x). Walls are boxes 2 * WALL_T thick on the outer side of each edge, so the
room's inner faces are exactly the polygon: a ray leaving the polygon crosses some edge segment and
hits that edge's box (boxes run on past convex corners, so corners are solid too).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .scene import Material, Primitive, SceneObject

ROOM_SHAPES = ("rectangle", "l_shape", "polygon")
CEILINGS = ("flat", "sloped", "vaulted")
WALL_T = 0.1  # half wall thickness, metres
DOOR_W = 0.9  # doorway opening's width, metres
DOOR_HEIGHTS = (1.95, 2.2)  # metres: the opening's height is drawn from this range (real doors 1.98-2.13), so a door-height cue reads no constant
CAMERA_WALL_CLEARANCE = 1.2  # the camera stands at least this far from every wall


@dataclass
class Door:
    edge: int  # polygon edge index (from vertex edge to edge + 1)
    s0: float  # opening along the edge, metres from its start
    s1: float
    beyond: str  # "room" or "corridor"
    height: float = 2.05  # metres, floor to lintel


@dataclass
class Room:
    shape: str
    polygon: np.ndarray  # [N, 2] floor polygon (x, z) in the room frame, counter-clockwise
    yaw: float  # degrees: room frame -> world about +Y
    floor_y: float
    ceiling: str
    planes: list[tuple[float, float, float, float, float]]  # (x, y, z on the plane, dy/dx, dy/dz); height = min of them
    door: Door | None
    objects: list[SceneObject] = field(default_factory=list)
    lamps: list[tuple] = field(default_factory=list)  # room frame: x, y, z, r, g, b, radius
    keep_out: list[np.ndarray] = field(default_factory=list)  # convex polygons (room frame) nothing may stand on

    def ceiling_y(self, x: float, z: float) -> float:
        return min(py + gx * (x - px) + gz * (z - pz) for px, py, pz, gx, gz in self.planes)

    def ceiling_range(self) -> tuple[float, float]:
        """Lowest and highest ceiling above the floor over the polygon (extremes sit on vertices or the ridge)."""
        pts = list(self.polygon)
        if self.ceiling == "vaulted":  # the ridge crosses the polygon (it spans the bounding box)
            px, _, pz, gx, _ = self.planes[0]
            lo, hi = self.polygon.min(0), self.polygon.max(0)
            pts += [(px, z) for z in np.linspace(lo[1], hi[1], 50)] if gx else [(x, pz) for x in np.linspace(lo[0], hi[0], 50)]
            pts = [p for p in pts if inside(self.polygon, p, -1e-9)]
        h = [self.ceiling_y(x, z) - self.floor_y for x, z in pts]
        return float(min(h)), float(max(h))

    def to_world(self, x: float, z: float) -> tuple[float, float]:
        return world_xz(self.yaw, x, z)


def world_xz(yaw: float, x: float, z: float) -> tuple[float, float]:
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    return float(x * c + z * s), float(-x * s + z * c)  # render._euler's rotation about +Y


def edges(poly: np.ndarray):
    """(start, unit direction, outward normal, length) per edge."""
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        length = float(np.hypot(*(q - p)))
        u = (q - p) / length
        yield p, u, np.array([u[1], -u[0]]), length


def edge_distance(poly: np.ndarray, pt) -> float:
    """Distance from a point to the polygon's boundary."""
    best = np.inf
    for p, u, _, length in edges(poly):
        s = np.clip(np.dot(np.asarray(pt) - p, u), 0.0, length)
        best = min(best, float(np.hypot(*(np.asarray(pt) - p - s * u))))
    return best


def inside(poly: np.ndarray, pt, margin: float = 0.0) -> bool:
    """Point strictly inside the polygon (crossing test), at least ``margin`` from its boundary."""
    x, z = float(pt[0]), float(pt[1])
    crossings = False
    for i in range(len(poly)):
        (x1, z1), (x2, z2) = poly[i], poly[(i + 1) % len(poly)]
        if (z1 > z) != (z2 > z) and x < x1 + (z - z1) * (x2 - x1) / (z2 - z1):
            crossings = not crossings
    return crossings and edge_distance(poly, pt) >= margin


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Two convex polygons overlap (separating-axis test on both polygons' edge normals)."""
    for poly in (a, b):
        for _, _, n, _ in edges(poly):
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return False
    return True


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _ccw(poly) -> np.ndarray:
    poly = np.asarray(poly, np.float64)
    area = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    return poly if area > 0 else poly[::-1].copy()


def _outline(rng: np.random.Generator, shape: str) -> np.ndarray:
    if shape == "rectangle":
        w, d = rng.uniform(5.0, 7.5), rng.uniform(5.0, 7.5)
    else:
        w, d = rng.uniform(6.0, 8.5), rng.uniform(6.0, 8.5)
    ox, oz = rng.uniform(-w / 6, w / 6), rng.uniform(-d / 6, d / 6)
    x0, x1, z0, z1 = ox - w / 2, ox + w / 2, oz - d / 2, oz + d / 2
    rect = np.array([(x0, z0), (x1, z0), (x1, z1), (x0, z1)])
    if shape == "rectangle":
        return rect
    if shape == "l_shape":  # cut the (+x, +z) block, then mirror to pick the corner
        cw, cd = rng.uniform(0.3, 0.5) * w, rng.uniform(0.3, 0.5) * d
        l_poly = np.array([(x0, z0), (x1, z0), (x1, z1 - cd), (x1 - cw, z1 - cd), (x1 - cw, z1), (x0, z1)])
        sx, sz = rng.choice([-1.0, 1.0], 2)
        centre = np.array([ox, oz])
        return _ccw((l_poly - centre) * [sx, sz] + centre)
    # polygon: maybe one slanted wall (a corner slid along an edge), and 1-3 other corners chamfered
    pts = [p.copy() for p in rect]
    slid = int(rng.integers(4)) if rng.random() < 0.7 else -1
    if slid >= 0:
        towards = (slid + (1 if rng.random() < 0.5 else -1)) % 4
        v = pts[towards] - pts[slid]
        pts[slid] = pts[slid] + v / np.linalg.norm(v) * rng.uniform(0.8, 0.35 * np.linalg.norm(v))
    others = [k for k in range(4) if k != slid]
    chamfer = set(rng.choice(others, int(rng.integers(1, min(3, len(others)) + 1)), replace=False).tolist())
    out = []
    for k in range(4):
        if k not in chamfer:
            out.append(pts[k])
            continue
        prev, nxt = pts[(k - 1) % 4], pts[(k + 1) % 4]
        a = min(rng.uniform(0.6, 1.8), 0.4 * np.linalg.norm(prev - pts[k]))
        b = min(rng.uniform(0.6, 1.8), 0.4 * np.linalg.norm(nxt - pts[k]))
        out.append(pts[k] + (prev - pts[k]) / np.linalg.norm(prev - pts[k]) * a)
        out.append(pts[k] + (nxt - pts[k]) / np.linalg.norm(nxt - pts[k]) * b)
    return _ccw(out)


def _box(center, half, mat, rot=(0.0, 0.0, 0.0)) -> Primitive:
    return Primitive("box", tuple(map(float, center)), tuple(map(float, half)), mat, tuple(map(float, rot)))


def _slab(p, u, n, a: float, b: float, n0: float, n1: float, y0: float, y1: float, mat: Material) -> Primitive:
    """A box spanning [a, b] along an edge (start p, direction u), [n0, n1] along its outward normal, [y0, y1] up."""
    c = p + u * (a + b) / 2 + n * (n0 + n1) / 2
    yaw = np.degrees(np.arctan2(-u[1], u[0]))  # box +X along u
    return _box((c[0], (y0 + y1) / 2, c[1]), ((b - a) / 2, (y1 - y0) / 2, (n1 - n0) / 2), mat, (0.0, yaw, 0.0))


def _ceiling_box(x0, x1, z0, z1, plane, mat) -> Primitive:
    """A thin box whose underside is the plane over the horizontal rectangle (the slope along x or z only)."""
    px, py, pz, gx, gz = plane
    cx, cz = (x0 + x1) / 2, (z0 + z1) / 2
    cy = py + gx * (cx - px) + gz * (cz - pz)
    if gz:  # tilt about X: the box's +Z climbs gz per metre
        a = np.arctan(gz)
        up = np.array([0.0, np.cos(a), -np.sin(a)])
        half, rot = ((x1 - x0) / 2, WALL_T, (z1 - z0) / 2 / np.cos(a)), (-np.degrees(a), 0.0, 0.0)
    else:  # tilt about Z: the box's +X climbs gx per metre
        a = np.arctan(gx)
        up = np.array([-np.sin(a), np.cos(a), 0.0])
        half, rot = ((x1 - x0) / 2 / np.cos(a), WALL_T, (z1 - z0) / 2), (0.0, 0.0, np.degrees(a))
    return _box(np.array([cx, cy, cz]) + up * WALL_T, half, mat, rot)


def _ceiling(rng, shape_poly: np.ndarray, floor_y: float, h_min: float, kind: str):
    lo, hi = shape_poly.min(0), shape_poly.max(0)
    if kind == "flat":
        return [(0.0, floor_y + rng.uniform(max(2.6, h_min), max(3.1, h_min + 0.3)), 0.0, 0.0, 0.0)]
    axis = int(rng.integers(2))  # 0: the slope runs along x, 1: along z
    if kind == "sloped":
        g = np.tan(np.radians(rng.uniform(5.0, 15.0))) * (1 if rng.random() < 0.5 else -1)
        low_end = lo if g > 0 else hi  # the ceiling's lowest line lies on the bounding box's side
        y = floor_y + rng.uniform(h_min, h_min + 0.3)
        return [(low_end[0], y, low_end[1], g, 0.0) if axis == 0 else (low_end[0], y, low_end[1], 0.0, g)]
    half_span = (hi[axis] - lo[axis]) / 2
    g = min(np.tan(np.radians(rng.uniform(12.0, 30.0))), 1.5 / half_span)  # the ridge at most 1.5 m above the eaves
    ridge = (lo + hi) / 2
    y = floor_y + rng.uniform(h_min, h_min + 0.2) + g * half_span
    if axis == 0:
        return [(ridge[0], y, ridge[1], g, 0.0), (ridge[0], y, ridge[1], -g, 0.0)]
    return [(ridge[0], y, ridge[1], 0.0, g), (ridge[0], y, ridge[1], 0.0, -g)]


def make_room(rng: np.random.Generator, camera_height: float, wall: Material, floor: Material, first_id: int = 1) -> Room:
    """Sample shape, yaw, ceiling and doorway; build floor (id first_id), ceiling, walls (one instance per edge)."""
    floor_y = -camera_height
    shape = ROOM_SHAPES[int(rng.choice(3, p=[0.4, 0.3, 0.3]))]
    for _ in range(40):
        poly = _outline(rng, shape)
        if inside(poly, (0.0, 0.0), CAMERA_WALL_CLEARANCE):
            break
    else:  # no outline kept the camera clear of the walls: the plain centred rectangle always does
        shape, poly = "rectangle", _ccw([(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)])
    yaw = float(rng.uniform(0.0, 90.0))
    ceiling = CEILINGS[int(rng.choice(3, p=[0.5, 0.25, 0.25]))]
    h_min = max(2.4, camera_height + 0.4)
    planes = _ceiling(rng, poly, floor_y, h_min, ceiling)
    room = Room(shape, poly, yaw, floor_y, ceiling, planes, None)
    lo, hi = poly.min(0) - 2 * WALL_T, poly.max(0) + 2 * WALL_T
    # walls reach past the highest ceiling point over the ceiling boxes (a corner, or the ridge)
    top = max([room.ceiling_y(x, z) for x in (lo[0], hi[0]) for z in (lo[1], hi[1])] + [planes[0][1]]) + 0.4

    ceil_mat = Material("plaster", (0.85, 0.85, 0.83), (0.75, 0.75, 0.73), 2.0)
    if ceiling == "vaulted":  # each half runs a little past the ridge, where the other half is lower
        px, _, pz, gx, _ = planes[0]
        if gx:
            ceil_prims = [_ceiling_box(lo[0], px + 0.3, lo[1], hi[1], planes[0], ceil_mat),
                          _ceiling_box(px - 0.3, hi[0], lo[1], hi[1], planes[1], ceil_mat)]
        else:
            ceil_prims = [_ceiling_box(lo[0], hi[0], lo[1], pz + 0.3, planes[0], ceil_mat),
                          _ceiling_box(lo[0], hi[0], pz - 0.3, hi[1], planes[1], ceil_mat)]
    else:
        ceil_prims = [_ceiling_box(lo[0], hi[0], lo[1], hi[1], planes[0], ceil_mat)]
    floor_prims = [_box(((lo[0] + hi[0]) / 2, floor_y - WALL_T, (lo[1] + hi[1]) / 2), ((hi[0] - lo[0]) / 2, WALL_T, (hi[1] - lo[1]) / 2), floor)]

    door = _pick_door(rng, poly) if rng.random() < 0.3 else None
    room.door = door
    n_edges = len(poly)
    e = list(edges(poly))
    walls: list[list[Primitive]] = []
    y0, y1 = floor_y - 2 * WALL_T, top
    for i, (p, u, n, length) in enumerate(e):
        # run on past convex corners (solid outer corner); stop at reflex ones (the run-on would poke into the room)
        u_prev, u_next = e[i - 1][1], e[(i + 1) % n_edges][1]
        a = -2 * WALL_T if _cross(u_prev, u) > 0 else -1e-3
        b = length + (2 * WALL_T if _cross(u, u_next) > 0 else 1e-3)
        if door is not None and door.edge == i:
            walls.append([_slab(p, u, n, a, door.s0, 0.0, 2 * WALL_T, y0, y1, wall),
                          _slab(p, u, n, door.s1, b, 0.0, 2 * WALL_T, y0, y1, wall),
                          _slab(p, u, n, door.s0 - 0.01, door.s1 + 0.01, 0.0, 2 * WALL_T, floor_y + door.height, y1, wall)])
        else:
            walls.append([_slab(p, u, n, a, b, 0.0, 2 * WALL_T, y0, y1, wall)])

    bg = lambda id_, kind, prims: SceneObject(id_, kind, kind, True, (0.0, 0.0, 0.0), yaw, 1.0, "none", prims)  # noqa: E731
    next_id = first_id
    room.objects.append(bg(next_id, "floor", floor_prims))
    room.objects.append(bg(next_id + 1, "ceiling", ceil_prims))
    next_id += 2
    for prims in walls:
        room.objects.append(bg(next_id, "wall", prims))
        next_id += 1
    centre = poly.mean(0)
    if not inside(poly, centre, 0.3):
        centre = np.zeros(2)
    room.lamps.append((float(centre[0]), room.ceiling_y(*centre) - 0.25, float(centre[1]), 2.4, 2.2, 1.9, 0.0))
    if door is not None:
        _beyond_door(rng, room, door, e[door.edge], wall, floor_prims, next_id, bg)
    return room


def _pick_door(rng, poly: np.ndarray) -> Door | None:
    """A door in a wall on the bounding box (the space behind it is then outside every other wall and surface)."""
    lo, hi = poly.min(0), poly.max(0)
    cands = []
    for i, (p, u, n, length) in enumerate(edges(poly)):
        on_box = (abs(u[0]) > 1 - 1e-9 and min(abs(p[1] - lo[1]), abs(p[1] - hi[1])) < 1e-9) or \
                 (abs(u[1]) > 1 - 1e-9 and min(abs(p[0] - lo[0]), abs(p[0] - hi[0])) < 1e-9)
        if on_box and length >= 2.6:
            cands.append((i, length))
    if not cands:
        return None
    i, length = cands[int(rng.integers(len(cands)))]
    mid = rng.uniform(0.35 + 0.75, length - 0.35 - 0.75)
    beyond = "corridor" if rng.random() < 0.35 else "room"
    # from a child generator: spawning leaves the room's own stream where it was, so every other draw is as before
    height = float(rng.spawn(1)[0].uniform(*DOOR_HEIGHTS))
    return Door(i, mid - DOOR_W / 2, mid + DOOR_W / 2, beyond, height)


def _beyond_door(rng, room: Room, door: Door, edge, wall: Material, floor_prims: list, next_id: int, bg) -> None:
    """A lit room or corridor behind the doorway: it lies in the door wall's outer slab, inside the edge's span."""
    p, u, n, length = edge
    mid = (door.s0 + door.s1) / 2
    if door.beyond == "corridor":
        a0, a1, depth = 0.35, length - 0.35, rng.uniform(1.2, 1.7)
    else:
        a0 = rng.uniform(max(0.35, mid - 2.2), max(0.35, door.s0 - 0.3))
        a1 = rng.uniform(min(length - 0.35, door.s1 + 0.3), min(length - 0.35, mid + 2.2))
        depth = rng.uniform(2.2, 4.5)
    f = room.floor_y
    edge_ceiling = min(room.ceiling_y(*(p + u * s + n * 2 * WALL_T)) for s in (a0, a1)) - f
    h2 = min(rng.uniform(2.3, 2.6), edge_ceiling - 0.15)
    n_far = 2 * WALL_T + depth
    other = Material(wall.texture, tuple(float(c) * 0.92 for c in wall.color), wall.color2, wall.scale)
    floor_prims.append(_slab(p, u, n, a0 - 2 * WALL_T, a1 + 2 * WALL_T, 2 * WALL_T - 0.01, n_far + 2 * WALL_T, f - 2 * WALL_T, f, floor_prims[0].material))
    walls = [_slab(p, u, n, a0 - 2 * WALL_T, a1 + 2 * WALL_T, n_far, n_far + 2 * WALL_T, f - 2 * WALL_T, f + h2 + 0.3, other),
             _slab(p, u, n, a0 - 2 * WALL_T, a0, 0.0, n_far + 2 * WALL_T, f - 2 * WALL_T, f + h2 + 0.3, other),
             _slab(p, u, n, a1, a1 + 2 * WALL_T, 0.0, n_far + 2 * WALL_T, f - 2 * WALL_T, f + h2 + 0.3, other)]
    ceiling = [_slab(p, u, n, a0 - 2 * WALL_T, a1 + 2 * WALL_T, 2 * WALL_T - 0.01, n_far + 2 * WALL_T, f + h2, f + h2 + 2 * WALL_T,
                     Material("plaster", (0.8, 0.8, 0.78), (0.7, 0.7, 0.68), 2.0))]
    room.objects.append(bg(next_id, "wall", walls))
    room.objects.append(bg(next_id + 1, "ceiling", ceiling))
    # its own shadowed light (walls keep it out of the main room except through the doorway)
    along = mid if door.beyond == "corridor" else (a0 + a1) / 2
    c = p + u * along + n * (2 * WALL_T + depth / 2)
    room.lamps.append((float(c[0]), f + h2 - 0.35, float(c[1]), 1.4, 1.3, 1.15, 0.0))
    # the doorway's apron and the camera's line of sight through it stay free
    jamb0, jamb1 = p + u * door.s0, p + u * door.s1
    room.keep_out.append(np.array([jamb0 + u * -0.15, jamb1 + u * 0.15, jamb1 + u * 0.15 - n * 1.1, jamb0 - u * 0.15 - n * 1.1]))
    room.keep_out.append(_ccw([(0.0, 0.0), jamb0, jamb1]))
