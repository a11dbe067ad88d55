"""Prompt + seed -> SceneDescription: palette, lighting, background surfaces and object placement.

Layouts make the layered problem real: objects at several distinct depths, some
in front of others (a coffee table before the sofa, trees in bands), resting on
the floor or ground, some against walls. The capture varies so no estimator can
lean on one fixed setup: the camera height (1-2 m, or what the prompt's words ask),
the room's yaw, floor shape, ceiling and doorway (room.py), the outdoor ground's
tilt; ``SceneDescription.layout`` records what was drawn.
"""

from __future__ import annotations

import hashlib

import numpy as np

from . import assets
from .scene import Lighting, Material, Primitive, SceneDescription, SceneObject
from .room import Room, convex_overlap, edge_distance, make_room
from .room import edges as room_edges
from .room import inside as room_inside
from .scene import default_layout
from .terrain import TerrainParams, terrain_height
from .vocabulary import SCENE_TYPES, parse_prompt

SKY_RADIUS = 1500.0
DEPTH_BANDS = ((1.1, 1.8), (2.8, 9.0), (1.8, 2.8))  # metres from the camera, free-standing indoor objects
TABLE_LIKE = {"table": 0.765, "desk": 0.78, "nightstand": 0.56, "coffee_table": 0.45, "counter": 0.925}


def _rng(prompt: str, seed: int) -> np.random.Generator:
    digest = hashlib.sha256(f"{seed}\x00{prompt.strip().lower()}".encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def _jitter(rng, c, amount=0.08):
    return tuple(float(v) for v in np.clip(np.asarray(c) * (1 + rng.uniform(-amount, amount, 3)), 0, 4))


def make_palette(rng: np.random.Generator, styles: list[str], night: bool) -> tuple[str, dict[str, Material]]:
    warm = "warm" in styles
    modern = "modern" in styles
    name = "warm" if warm else "modern" if modern else "neutral"
    wood = (0.45, 0.25, 0.1) if warm else (0.6, 0.45, 0.3) if modern else (0.5, 0.32, 0.16)
    fabric = tuple(rng.choice([[0.5, 0.12, 0.08], [0.15, 0.25, 0.45], [0.35, 0.4, 0.25], [0.55, 0.5, 0.45], [0.25, 0.2, 0.3]]))
    m = lambda tex, c, c2=None, s=1.0, e=0.0: Material(tex, _jitter(rng, c), None if c2 is None else _jitter(rng, c2), s, e)  # noqa: E731
    palette = {
        "wood": m("wood", wood, np.asarray(wood) * 0.6, 5.0), "wood2": m("wood", np.asarray(wood) * 0.75, np.asarray(wood) * 0.45, 7.0),
        "fabric": m("fabric", fabric, np.asarray(fabric) * 0.7, 40.0), "fabric2": m("fabric", np.asarray(fabric)[::-1], np.asarray(fabric)[::-1] * 0.7, 40.0),
        "linen": m("fabric", (0.8, 0.78, 0.72), (0.7, 0.68, 0.62), 30.0), "linen2": m("fabric", (0.9, 0.9, 0.88), (0.8, 0.8, 0.78), 30.0),
        "rug": m("fabric", np.asarray(fabric) * 0.8, (0.7, 0.6, 0.4), 3.0), "metal": m("metal", (0.35, 0.35, 0.37)),
        "dark": m("plain", (0.03, 0.03, 0.035)), "ceramic": m("plain", (0.75, 0.72, 0.68)), "ceramic2": m("marble", (0.2, 0.35, 0.6), (0.8, 0.8, 0.85), 8.0),
        "leaves": m("leaves", (0.12, 0.35, 0.08), (0.05, 0.18, 0.04), 6.0), "needles": m("leaves", (0.05, 0.22, 0.08), (0.02, 0.12, 0.04), 9.0),
        "bark": m("bark", (0.25, 0.16, 0.1), (0.12, 0.08, 0.05), 6.0), "rock": m("rock", (0.4, 0.38, 0.35), (0.25, 0.24, 0.22), 2.0),
        "stone": m("brick", (0.55, 0.5, 0.45), (0.35, 0.32, 0.3), 2.0), "marble": m("marble", (0.85, 0.85, 0.82), (0.5, 0.5, 0.52), 3.0),
        "cabinet": m("wood", (0.8, 0.8, 0.78) if modern else wood, (0.7, 0.7, 0.68), 2.0), "cabinet2": m("plain", (0.85, 0.85, 0.83) if modern else np.asarray(wood) * 0.9),
        "appliance": m("metal", (0.75, 0.76, 0.78)), "tire": m("plain", (0.03, 0.03, 0.03)),
        "house": m("brick", tuple(rng.choice([[0.6, 0.3, 0.2], [0.8, 0.75, 0.6], [0.6, 0.62, 0.65], [0.75, 0.55, 0.4]])), (0.5, 0.45, 0.4), 3.0),
        "roof": m("tiles", (0.35, 0.12, 0.08), (0.2, 0.08, 0.05), 3.0), "sail": m("fabric", (0.92, 0.9, 0.85), (0.8, 0.8, 0.75), 4.0),
        "snowball": m("snow", (0.92, 0.94, 0.98), (0.8, 0.84, 0.9), 3.0),
        "window_glow": Material("emissive", (0.9, 0.75, 0.45), emission=1.6 if night else 0.0),
    }
    return name, palette


def make_lighting(rng: np.random.Generator, styles: list[str], indoor: bool) -> Lighting:
    time = next((s for s in styles if s in ("noon", "morning", "sunset", "night", "overcast")), None)
    if time is None:
        time = "night" if "neon" in styles else "overcast" if "snowy" in styles or "foggy" in styles else "noon"
    elevation, sun, zenith, horizon = {
        "noon": (62, (2.2, 2.05, 1.9), (0.18, 0.36, 0.75), (0.6, 0.72, 0.85)),
        "morning": (16, (2.0, 1.6, 1.2), (0.25, 0.4, 0.7), (0.85, 0.7, 0.55)),
        "sunset": (5, (2.0, 1.0, 0.45), (0.18, 0.2, 0.45), (1.0, 0.5, 0.25)),
        "night": (35, (0.12, 0.14, 0.22), (0.005, 0.008, 0.02), (0.02, 0.03, 0.06)),
        "overcast": (50, (0.9, 0.9, 0.92), (0.5, 0.53, 0.57), (0.68, 0.7, 0.72)),
    }[time]
    azimuth = np.radians(rng.uniform(0, 360))
    el = np.radians(elevation + rng.uniform(-3, 3))
    direction = (float(np.cos(el) * np.sin(azimuth)), float(np.sin(el)), float(-np.cos(el) * np.cos(azimuth)))
    ambient = tuple(float(v) for v in np.asarray(zenith) * 0.35 + np.asarray(horizon) * 0.25)
    fog = 0.0
    fog_color = horizon
    if "foggy" in styles:
        fog, fog_color = (0.012 if indoor else 0.035), (0.62, 0.64, 0.66)
    elif "snowy" in styles and not indoor:
        fog, fog_color = 0.006, (0.75, 0.78, 0.82)
    elif not indoor:
        fog = 0.0007  # aerial perspective
    if indoor:
        sun = (0.0, 0.0, 0.0)
        ambient = (0.11, 0.1, 0.09) if time != "night" else (0.03, 0.03, 0.045)
    exposure = 1.6 if time == "night" else 0.9 if indoor else 0.75
    return Lighting(time, direction, sun, zenith, horizon, ambient, fog, tuple(fog_color), exposure)


def _background(id_: int, kind: str, label: str, prims: list[Primitive]) -> SceneObject:
    return SceneObject(id_, kind, label, True, (0.0, 0.0, 0.0), 0.0, 1.0, "none", prims)


def _sky(lighting: Lighting, id_: int) -> SceneObject:
    tex = "stars" if lighting.time_of_day == "night" else "plain"
    return _background(id_, "sky", "sky", [Primitive("dome", (0.0, 0.0, 0.0), (SKY_RADIUS, 0.0, 0.0), Material(tex, lighting.sky_zenith))])


class _Placer:
    """Keeps footprints (x, z, radius) apart and away from the camera."""

    def __init__(self, rng: np.random.Generator, camera_clearance: float):
        self.rng = rng
        self.taken: list[tuple[float, float, float]] = [(0.0, 0.0, camera_clearance)]

    def free(self, x: float, z: float, r: float) -> bool:
        return all((x - tx) ** 2 + (z - tz) ** 2 >= (r + tr) ** 2 for tx, tz, tr in self.taken)

    def take(self, x: float, z: float, r: float) -> None:
        self.taken.append((x, z, r))


# camera height ranges (metres above the floor / ground) by the prompt's camera class (vocabulary.CAMERA_PHRASES)
CAMERA_RANGES = {None: (1.0, 2.0), "low": (0.9, 1.2), "standing": (1.55, 1.75), "elevated": (3.5, 6.0)}
INDOOR_ELEVATED = (2.0, 2.2)  # indoors "elevated" is as high as a room allows (the ceiling >= 0.4 m above)
CAMERA_CLEARANCE = 0.9  # metres: no indoor object's footprint comes nearer the camera


def sample_camera_height(rng: np.random.Generator, camera: str | None, indoor: bool) -> float:
    lo, hi = INDOOR_ELEVATED if indoor and camera == "elevated" else CAMERA_RANGES[camera]
    return float(rng.uniform(lo, hi))


def build_scene(prompt: str, seed: int) -> SceneDescription:
    parsed = parse_prompt(prompt)
    rng = _rng(prompt, seed)
    spec = SCENE_TYPES[parsed.scene_type]
    styles = list(parsed.styles)
    if parsed.scene_type == "snowy_village" and "snowy" not in styles:
        styles.append("snowy")
    lighting = make_lighting(rng, styles, spec["indoor"])
    palette_name, palette = make_palette(rng, styles, lighting.time_of_day == "night")
    camera_height = sample_camera_height(rng, parsed.camera, spec["indoor"])
    kinds, added, why = _composition(rng, parsed, spec)
    notes = list(parsed.notes)
    if added:
        notes.append(f"added ({why}): " + ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in _tally(added)))
    layout = default_layout(camera_height, spec["indoor"])
    layout["camera_word"] = parsed.camera
    if spec["indoor"]:
        objects = _indoor(rng, kinds, palette, styles, lighting, notes, camera_height, layout)
    else:
        objects = _outdoor(rng, parsed.scene_type, kinds, palette, styles, lighting, notes, camera_height, layout, parsed.ground)
    built = [o.kind for o in objects if not o.background]
    interpretation = {**parsed.interpretation(), "added": [{"kind": k, "count": n} for k, n in _tally(added)], "added_why": why,
                      "built": [{"kind": k, "count": n} for k, n in _tally(built)], "notes": notes}
    return SceneDescription(prompt=prompt, seed=seed, scene_type=parsed.scene_type, indoor=spec["indoor"], styles=styles,
                            palette=palette_name, lighting=lighting, objects=objects, camera_height=camera_height, notes=notes,
                            layout=layout, interpretation=interpretation)


# what a scene type needs to look like itself when the prompt names other objects: (kinds that count, at least, the kind added)
ESSENTIALS: dict[str, list[tuple[tuple[str, ...], int, str]]] = {
    "living_room": [(("sofa", "armchair"), 1, "sofa")], "bedroom": [(("bed",), 1, "bed")],
    "kitchen": [(("counter", "stove", "fridge"), 1, "counter")], "office": [(("desk", "table"), 1, "desk")],
    "street": [(("house", "tower"), 4, "house"), (("street_lamp",), 2, "street_lamp")],
    "forest": [(("tree", "pine"), 8, "pine")], "snowy_village": [(("house",), 3, "house"), (("pine", "tree"), 2, "pine")],
    "terrace": [(("house",), 1, "house")],
}
ESSENTIAL_WHY = {"living_room": "a living room has a sofa", "bedroom": "a bedroom has a bed", "kitchen": "a kitchen has a counter",
                 "office": "an office has a desk", "street": "a street has houses and street lamps", "forest": "a forest is trees",
                 "snowy_village": "a village has houses", "terrace": "a terrace adjoins a house"}


def _tally(kinds: list[str]) -> list[tuple[str, int]]:
    out: dict[str, int] = {}
    for k in kinds:
        out[k] = out.get(k, 0) + 1
    return list(out.items())


def _composition(rng: np.random.Generator, parsed, spec: dict) -> tuple[list[str], list[str], str]:
    """The kinds to place: the prompt's (with their counts), and what is added -- nothing for an empty place,
    the scene type's essentials when the prompt names objects, its usual furnishing when it names none
    (a category word, e.g. "furniture", narrows that to its kinds); negated kinds never. -> (kinds, added, why)."""
    kinds = list(parsed.objects)
    want = int(rng.integers(7, 11)) if spec["indoor"] else int(rng.integers(12, 20))  # drawn always: the same seed, the same room
    defaults = list(spec["defaults"])
    rng.shuffle(defaults)
    banned = set(parsed.excluded)
    if parsed.empty:
        return kinds, [], "nothing: the prompt says empty"
    added: list[str] = []
    if kinds:
        for counted, least, kind in ESSENTIALS.get(parsed.scene_type, []):
            if banned & set(counted):  # "a forest without trees" gets none
                continue
            have = sum(k in counted for k in kinds + added)
            added += [kind] * max(0, least - have)
        return kinds + added, added, ESSENTIAL_WHY.get(parsed.scene_type, "")
    pool = [k for k in defaults if k not in banned and (not parsed.categories or k in parsed.categories)]
    if not pool and parsed.categories:  # a category this scene type has no usual kinds of ("a beach with furniture")
        pool = [k for k in parsed.categories if k not in banned]
    for kind in pool:
        if len(added) >= want:
            break
        if kind not in added:
            added.append(kind)
    while pool and len(added) < want and not spec["indoor"]:  # outdoor scenes repeat their vegetation / props
        added.append(str(rng.choice(pool)))
    return added, added, f"the usual {'furnishing' if spec['indoor'] else 'things'} of a {parsed.scene_type.replace('_', ' ')}"


def _footprint(bounds, x: float, z: float, yaw: float) -> np.ndarray:
    """[4, 2] corners of an object's local bounds' footprint, posed at (x, z) with yaw (degrees), room frame."""
    lo, hi = bounds
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    pts = np.array([(lo[0], lo[2]), (hi[0], lo[2]), (hi[0], hi[2]), (lo[0], hi[2])])
    return np.stack([pts[:, 0] * c + pts[:, 1] * s + x, -pts[:, 0] * s + pts[:, 1] * c + z], axis=1)


def _fits(room: Room, foot: np.ndarray, margin: float, flat: bool) -> bool:
    """Inside the floor polygon (no L cut-out, no slanted wall crossed), clear of the camera and the doorway."""
    if not all(room_inside(room.polygon, p, margin) for p in foot):
        return False
    if any(room_inside(foot, v, 1e-6) for v in room.polygon):  # a reflex corner poking into the footprint
        return False
    if flat:  # a rug blocks neither the camera nor the doorway
        return True
    if room_inside(foot, (0.0, 0.0)) or edge_distance(foot, (0.0, 0.0)) < CAMERA_CLEARANCE:
        return False
    return not any(convex_overlap(foot, k) for k in room.keep_out)


def _indoor(rng, kinds, palette, styles, lighting, notes, camera_height, layout) -> list[SceneObject]:
    floor_tex = Material("tiles", (0.7, 0.68, 0.64), (0.5, 0.48, 0.45), 1.5) if "modern" in styles or rng.random() < 0.3 else \
        Material("wood", (0.55, 0.36, 0.2), (0.35, 0.22, 0.12), 3.0)
    wall_color = tuple(rng.choice([[0.8, 0.78, 0.72], [0.72, 0.75, 0.7], [0.78, 0.7, 0.62], [0.65, 0.7, 0.78]]))
    wall = Material("brick" if "warm" in styles and rng.random() < 0.5 else "plaster", wall_color, tuple(np.asarray(wall_color) * 0.8), 3.0)
    room = make_room(rng, camera_height, wall, floor_tex)
    floor_y, poly = room.floor_y, room.polygon
    objects = list(room.objects)
    for lx, ly, lz, *rest in room.lamps:
        wx, wz = room.to_world(lx, lz)
        lighting.lamps.append((wx, ly, wz, *rest))
    lo_ceil, hi_ceil = room.ceiling_range()
    layout.update({"room_yaw_deg": round(room.yaw, 4), "room_shape": room.shape, "ceiling": room.ceiling,
                   "room_polygon": [[round(c, 4) for c in room.to_world(x, z)] for x, z in poly],
                   "ceiling_height_range": [round(lo_ceil, 4), round(hi_ceil, 4)], "doorway": room.door is not None,
                   "door_height": None if room.door is None else round(room.door.height, 4)})
    if room.door is not None:  # the opening's two jambs on the wall's inner face, world (x, z)
        p, u, _, _ = list(room_edges(poly))[room.door.edge]
        layout["doorway_jambs"] = [[round(c, 4) for c in room.to_world(*(p + u * s))] for s in (room.door.s0, room.door.s1)]
    walls = [(i, p, u, n, length) for i, (p, u, n, length) in enumerate(room_edges(poly))]
    lo, hi = poly.min(0), poly.max(0)
    placer = _Placer(rng, CAMERA_CLEARANCE)
    placed: dict[str, list[SceneObject]] = {}
    order = sorted(kinds, key=lambda k: {"wall": 0, "floor": 1, "table": 2}[_support_of(k)])
    next_id = max(o.id for o in objects) + 1
    band = int(rng.integers(3))
    lengths = np.array([w[4] for w in walls])
    for kind in order:
        prims, radius, support = assets.KINDS[kind](rng, palette)
        bounds = assets.local_bounds(prims)
        support = "floor" if support == "ground" else support  # crates and the like stand on the floor indoors
        pose = None
        if support == "table":
            hosts = [o for k, os in placed.items() if k in TABLE_LIKE for o in os]
            if hosts:
                host = hosts[int(rng.integers(len(hosts)))]
                yaw = np.radians(host.yaw)
                off = rng.uniform(-0.25, 0.25)
                pose = (host.position[0] + off * np.cos(yaw), floor_y + TABLE_LIKE[host.kind], host.position[2] - off * np.sin(yaw), host.yaw, "table")
            else:
                support = "floor"
        if support == "wall":
            half_w = max(-bounds[0][0], bounds[1][0])
            for _ in range(40):
                i, p, u, n, length = walls[int(rng.choice(len(walls), p=lengths / lengths.sum()))]
                if length < 2 * half_w + 0.1:
                    continue
                s = rng.uniform(half_w + 0.05, length - half_w - 0.05)
                if room.door is not None and room.door.edge == i and s + half_w > room.door.s0 - 0.15 and s - half_w < room.door.s1 + 0.15:
                    continue
                inward = -n
                x, z = p + u * s + inward * (0.003 - bounds[0][2])  # the object's back flush against the wall
                yaw = float(np.degrees(np.arctan2(inward[0], inward[1])))
                if not _fits(room, _footprint(bounds, x, z, yaw), 0.0, False):
                    continue
                if kind == "painting" or placer.free(x, z, radius * 0.6):
                    if kind != "painting":
                        placer.take(x, z, radius * 0.6)
                    pose = (x, floor_y, z, yaw, "wall")
                    break
        if support == "floor":
            band += 1
            front_of = [o for k in ("sofa", "bed", "desk", "tv") for o in placed.get(k, [])]
            for attempt in range(100):
                if kind in ("coffee_table", "rug", "chair", "armchair") and front_of and attempt < 20:
                    host = front_of[int(rng.integers(len(front_of)))]
                    to_cam = -np.asarray(host.position)[[0, 2]]
                    to_cam /= np.linalg.norm(to_cam) + 1e-9
                    dist = rng.uniform(0.9, 1.6)
                    x, z = host.position[0] + to_cam[0] * dist, host.position[2] + to_cam[1] * dist
                    yaw = host.yaw
                elif attempt < 60:  # spread free-standing objects over near, middle and far bands
                    dist, ang = rng.uniform(*DEPTH_BANDS[band % len(DEPTH_BANDS)]), rng.uniform(0, 2 * np.pi)
                    x, z = dist * np.sin(ang), -dist * np.cos(ang)
                    yaw = float(np.degrees(np.arctan2(-x, -z)) + rng.uniform(-30, 30))  # roughly face the camera
                else:
                    x, z = rng.uniform(lo[0] + radius + 0.2, hi[0] - radius - 0.2), rng.uniform(lo[1] + radius + 0.2, hi[1] - radius - 0.2)
                    yaw = float(np.degrees(np.arctan2(-x, -z)) + rng.uniform(-30, 30))  # roughly face the camera
                if not _fits(room, _footprint(bounds, x, z, yaw), 0.05, kind == "rug"):
                    continue
                r_eff = radius * (0.3 if kind == "rug" else 0.8)
                if kind == "rug" or placer.free(x, z, r_eff):
                    if kind != "rug":
                        placer.take(x, z, r_eff)
                    pose = (x, floor_y, z, yaw, "floor")
                    break
        if pose is None:
            notes.append(f"no room left for a {kind}")
            continue
        x, y, z, yaw, support = pose
        obj = SceneObject(next_id, kind, kind.replace("_", " "), False, (float(x), float(y), float(z)), float(yaw), 1.0, support, prims)
        placed.setdefault(kind, []).append(obj)
        objects.append(obj)
        next_id += 1
    for obj in objects:  # room frame -> world: the poses rotate with the room
        if not obj.background:
            wx, wz = room.to_world(obj.position[0], obj.position[2])
            obj.position = (wx, obj.position[1], wz)
            obj.yaw = float(obj.yaw + room.yaw)
            _add_lamp_light(obj, lighting)
    return objects


def _support_of(kind: str) -> str:
    return {"table_lamp": "table", "vase": "table", "painting": "wall", "shelf": "wall", "wardrobe": "wall",
            "tv": "wall", "counter": "wall", "fridge": "wall", "stove": "wall"}.get(kind, "floor")


def _add_lamp_light(obj: SceneObject, lighting: Lighting) -> None:
    for p in obj.primitives:
        if p.material.texture == "emissive" and p.material.emission >= 1.0 and obj.kind in ("lamp", "table_lamp", "street_lamp"):
            yaw = np.radians(obj.yaw)
            lx = obj.position[0] + p.center[0] * np.cos(yaw) + p.center[2] * np.sin(yaw)
            lz = obj.position[2] - p.center[0] * np.sin(yaw) + p.center[2] * np.cos(yaw)
            c = np.asarray(p.material.color) * p.material.emission * 0.5
            lighting.lamps.append((float(lx), float(obj.position[1] + p.center[1]), float(lz), *map(float, c), 6.0))


GROUND = {
    "street": ("plane", Material("asphalt", (0.12, 0.12, 0.13), (0.3, 0.3, 0.3), 1.0), TerrainParams(0, 1, 1, 0, 0)),
    "forest": ("terrain", Material("grass", (0.18, 0.32, 0.08), (0.3, 0.25, 0.1), 1.5), TerrainParams(1.5, 18.0, 10.0, 0.0, 0.0)),
    "beach": ("terrain", Material("sand", (0.76, 0.66, 0.48), (0.6, 0.52, 0.38), 2.0), TerrainParams(0.5, 14.0, 6.0, 0.0, -0.09)),
    "mountains": ("terrain", Material("grass", (0.25, 0.33, 0.12), (0.4, 0.36, 0.3), 1.0), TerrainParams(35.0, 70.0, 35.0, 0.0, 0.0)),
    "desert": ("terrain", Material("sand", (0.8, 0.6, 0.35), (0.65, 0.45, 0.25), 1.0), TerrainParams(3.0, 22.0, 8.0, 0.0, 0.0)),
    "snowy_village": ("terrain", Material("snow", (0.9, 0.92, 0.96), (0.75, 0.8, 0.88), 1.0), TerrainParams(2.0, 30.0, 14.0, 0.0, 0.0)),
    "terrace": ("plane", Material("tiles", (0.3, 0.22, 0.17), (0.2, 0.15, 0.12), 1.2), TerrainParams(0, 1, 1, 0, 0)),
    "plain": ("terrain", Material("grass", (0.3, 0.36, 0.12), (0.42, 0.38, 0.2), 1.0), TerrainParams(0.4, 40.0, 12.0, 0.0, 0.0)),
}
GROUND_VARIANTS = {"salt": Material("sand", (0.86, 0.85, 0.82), (0.74, 0.73, 0.7), 0.7)}  # parsed.ground -> the ground's material


def _ground_slope(rng: np.random.Generator, scene_type: str, params: TerrainParams) -> TerrainParams:
    """Tilt the ground for part of the seeds (beaches always: they slope into the water), in any direction."""
    if GROUND[scene_type][0] != "terrain":
        return params
    if scene_type == "beach":
        grade = rng.uniform(0.05, 0.1)
    elif rng.random() < 0.5:
        grade = rng.uniform(0.02, 0.1)  # up to ~5.7 degrees
    else:
        return params
    azimuth = rng.uniform(0.0, 2 * np.pi)
    return params._replace(slope_x=float(grade * np.sin(azimuth)), slope_z=float(grade * np.cos(azimuth)))


def _outdoor(rng, scene_type, kinds, palette, styles, lighting, notes, camera_height, layout, ground=None) -> list[SceneObject]:
    shape, ground_mat, params = GROUND[scene_type]
    if ground in GROUND_VARIANTS:
        ground_mat = GROUND_VARIANTS[ground]
        params = params._replace(amplitude=params.amplitude * 0.1)  # a salt flat is flat
    params = _ground_slope(rng, scene_type, params)
    grade = float(np.hypot(params.slope_x, params.slope_z))
    # the height field is relative to a plane through the camera's feet; its relief there is not zero,
    # so the plane drops by it and the ground under the camera is exactly camera_height below it
    base_y = -camera_height - (terrain_height(0.0, 0.0, params) if shape == "terrain" else 0.0)
    layout["ground_slope_deg"] = round(float(np.degrees(np.arctan(grade))), 4)
    if "snowy" in styles and scene_type != "street":
        ground_mat = GROUND["snowy_village"][1]
    ground_prims = [Primitive("plane" if shape == "plane" else "terrain", (0.0, base_y, 0.0),
                              (params.wavelength, params.amplitude, params.flat_radius) if shape == "terrain" else (0.0, 0.0, 0.0),
                              ground_mat, (params.slope_x, 0.0, params.slope_z))]
    objects = [_background(1, "terrain" if shape == "terrain" else "road", "terrain" if shape == "terrain" else "road", ground_prims),
               _sky(lighting, 2)]
    next_id = 3
    if scene_type == "beach":
        water = Material("water", (0.03, 0.12, 0.2), (0.1, 0.3, 0.4), 0.6)
        objects.append(_background(next_id, "water", "water", [Primitive("plane", (0.0, -camera_height - 0.35, 0.0), (0.0, 0.0, 0.0), water)]))
        next_id += 1
    if scene_type in ("mountains", "desert", "snowy_village", "forest", "plain"):  # far ranges on the horizon
        for a in np.linspace(0, 2 * np.pi, int(rng.integers(5, 9)), endpoint=False):
            a += rng.uniform(-0.3, 0.3)
            dist = rng.uniform(450, 900)
            height = rng.uniform(120, 320) * (0.5 if scene_type == "desert" else 1.0)
            mat = Material("rock", (0.32, 0.3, 0.32), (0.9, 0.92, 0.95) if scene_type != "desert" else (0.6, 0.42, 0.3), 0.01)
            # base radii below the distance, so the camera never stands inside a mountain
            rx, rz = (min(height * rng.uniform(1.2, 2.0), 0.7 * dist) for _ in range(2))
            mx, mz = float(np.sin(a) * dist), float(-np.cos(a) * dist)
            # sunk into the tilted ground far enough that its downhill base has no gap
            base = params.slope_x * mx + params.slope_z * mz - grade * max(rx, rz) - 20
            prim = Primitive("cone", (mx, float(height + base_y + base), mz),
                             (float(rx), float(height), float(rz)), mat)
            objects.append(_background(next_id, "mountain", "mountain", [prim]))
            next_id += 1
    if scene_type == "street":  # sidewalks either side of the road, houses beyond
        for side in (-1, 1):
            objects.append(_background(next_id, "sidewalk", "sidewalk", [Primitive("box", (side * 6.5, -camera_height + 0.06, 0.0), (2.5, 0.06, 200.0),
                                                                                     Material("tiles", (0.45, 0.44, 0.42), (0.3, 0.3, 0.3), 1.0))]))
            next_id += 1
    placer = _Placer(rng, 1.6)
    bands = {"house": (12, 40), "tower": (25, 70), "tree": (5, 45), "pine": (5, 50), "palm": (4, 25), "boat": (14, 40),
             "fountain": (6, 14), "car": (4, 16), "tent": (4, 12)}
    for kind in kinds:
        prims, radius, support = assets.KINDS[kind](rng, palette)
        support = "ground" if support in ("floor", "table", "wall") else support  # a table or chair outdoors stands on the ground
        lo, hi = bands.get(kind, (2.5, 12.0))
        if scene_type == "terrace":  # a patio: its house near, the furniture around the camera
            lo, hi = (7.0, 11.0) if kind in ("house", "tower") else (min(lo, 2.0), min(hi, 7.0))
        pose = None
        for _ in range(60):
            dist, ang = rng.uniform(lo, hi), rng.uniform(0, 2 * np.pi)
            x, z = float(np.sin(ang) * dist), float(-np.cos(ang) * dist)
            if scene_type == "street":
                if kind in ("house", "tower"):
                    x = float(np.sign(x or 1) * rng.uniform(10.5, 14.0))
                elif kind in ("street_lamp", "bench", "hydrant", "trash_can", "mailbox"):
                    x = float(np.sign(x or 1) * rng.uniform(4.6, 5.4))
                elif kind == "car":
                    x = float(np.sign(x or 1) * 2.0)
            if scene_type == "beach":
                y_ground = float(terrain_height(x, z, params)) + base_y
                water_y = -camera_height - 0.35
                if (kind == "boat") != (y_ground < water_y):
                    continue
            if placer.free(x, z, radius * 0.9):
                placer.take(x, z, radius * 0.9)
                pose = (x, z)
                break
        if pose is None:
            notes.append(f"no room left for a {kind}")
            continue
        x, z = pose
        if kind == "boat":
            y, support = -camera_height - 0.35 - 0.1, "water"
        elif shape == "terrain":
            y = float(terrain_height(x, z, params)) + base_y - 0.05  # sink slightly: no gap on slopes
        else:
            y = -camera_height + (0.12 if scene_type == "street" and abs(x) > 4.0 else 0.0)
        yaw = float(np.degrees(np.arctan2(-x, -z)) + rng.uniform(-40, 40))
        if scene_type == "street" and kind in ("house", "tower"):
            yaw = -90.0 if x > 0 else 90.0
        obj = SceneObject(next_id, kind, kind.replace("_", " "), False, (x, y, z), yaw, 1.0, support, prims)
        objects.append(obj)
        next_id += 1
        _add_lamp_light(obj, lighting)
    return objects
