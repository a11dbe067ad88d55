"""Object kinds built from analytic primitives, in the object's frame (base centre at the origin, facing +Z).

Each builder takes (rng, palette) and returns (primitives, footprint radius in metres,
support kind). Sizes are real-world metres so scenes read at the right scale.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .scene import Material, Primitive

Palette = dict[str, Material]
HOUSE_DOOR_HEIGHTS = (1.95, 2.2)  # metres, a house's front door (real ones 1.98-2.13 m); was a fixed 1.9 m


def _box(c, s, m, rot=(0.0, 0.0, 0.0)) -> Primitive:
    return Primitive("box", tuple(map(float, c)), tuple(map(float, s)), m, tuple(map(float, rot)))


def _cyl(c, r, h, m, rot=(0.0, 0.0, 0.0), rz=None) -> Primitive:
    return Primitive("cylinder", tuple(map(float, c)), (float(r), float(h), float(rz if rz is not None else r)), m,
                     tuple(map(float, rot)))


def _sph(c, r, m, ry=None, rz=None) -> Primitive:
    return Primitive("sphere", tuple(map(float, c)), (float(r), float(ry or r), float(rz or r)), m)


def _cone(c, r, h, m) -> Primitive:
    return Primitive("cone", tuple(map(float, c)), (float(r), float(h), float(r)), m)


def _torus(c, big, small, m, rot=(0.0, 0.0, 0.0)) -> Primitive:
    return Primitive("torus", tuple(map(float, c)), (float(big), float(small), 0.0), m, tuple(map(float, rot)))


def _legs(w, d, h, r, m) -> list[Primitive]:
    return [_cyl((sx * w, h / 2, sz * d), r, h / 2, m) for sx in (-1, 1) for sz in (-1, 1)]


def sofa(rng, p):
    w, d = rng.uniform(0.9, 1.2), 0.45
    f = p["fabric"]
    return [_box((0, 0.25, 0), (w, 0.2, d), f), _box((0, 0.6, -d + 0.1), (w, 0.3, 0.1), f),
            _box((-w + 0.1, 0.5, 0), (0.1, 0.15, d), f), _box((w - 0.1, 0.5, 0), (0.1, 0.15, d), f),
            _box((0, 0.48, 0.05), (w - 0.2, 0.05, d - 0.1), p["fabric2"])], w + 0.1, "floor"


def armchair(rng, p):
    f = p["fabric2"]
    return [_box((0, 0.25, 0), (0.45, 0.2, 0.42), f), _box((0, 0.62, -0.34), (0.45, 0.3, 0.09), f),
            _box((-0.38, 0.5, 0), (0.08, 0.12, 0.42), f), _box((0.38, 0.5, 0), (0.08, 0.12, 0.42), f)], 0.55, "floor"


def chair(rng, p):
    m = p["wood"]
    return [*_legs(0.2, 0.2, 0.45, 0.025, m), _box((0, 0.47, 0), (0.23, 0.025, 0.23), m),
            _box((0, 0.75, -0.21), (0.23, 0.25, 0.02), m)], 0.32, "floor"


def table(rng, p):
    w, d, h = rng.uniform(0.6, 0.9), rng.uniform(0.4, 0.55), 0.74
    m = p["wood"]
    return [*_legs(w - 0.06, d - 0.06, h - 0.03, 0.035, m), _box((0, h - 0.02, 0), (w, 0.025, d), m)], w, "floor"


def coffee_table(rng, p):
    m = p["wood2"]
    return [*_legs(0.5, 0.26, 0.4, 0.03, m), _box((0, 0.42, 0), (0.55, 0.03, 0.3), m)], 0.6, "floor"


def desk(rng, p):
    m = p["wood"]
    return [_box((-0.6, 0.37, 0), (0.2, 0.37, 0.32), m), _box((0.6, 0.37, 0), (0.2, 0.37, 0.32), m),
            _box((0, 0.755, 0), (0.8, 0.025, 0.35), m), _box((0, 0.95, -0.15), (0.25, 0.17, 0.02), p["dark"])], 0.85, "floor"


def floor_lamp(rng, p):
    shade = Material("emissive", (1.0, 0.85, 0.6), scale=1.0, emission=2.5)
    return [_cyl((0, 0.02, 0), 0.16, 0.02, p["metal"]), _cyl((0, 0.8, 0), 0.015, 0.78, p["metal"]),
            _cone((0, 1.62, 0), 0.22, 0.16, shade)], 0.25, "floor"


def table_lamp(rng, p):
    shade = Material("emissive", (1.0, 0.8, 0.55), emission=2.0)
    return [_cyl((0, 0.12, 0), 0.07, 0.12, p["ceramic"]), _cone((0, 0.34, 0), 0.15, 0.1, shade)], 0.16, "table"


def bed(rng, p):
    return [_box((0, 0.2, 0), (0.8, 0.2, 1.0), p["wood"]), _box((0, 0.48, 0.05), (0.76, 0.09, 0.94), p["linen"]),
            _box((0, 0.65, -0.8), (0.55, 0.07, 0.13), p["linen2"]), _box((0, 0.55, -1.0), (0.82, 0.55, 0.04), p["wood"]),
            _box((0, 0.58, 0.35), (0.78, 0.03, 0.62), p["fabric"])], 1.1, "floor"


def nightstand(rng, p):
    return [_box((0, 0.28, 0), (0.24, 0.28, 0.2), p["wood2"]), _box((0, 0.35, 0.205), (0.2, 0.1, 0.01), p["dark"])], 0.3, "floor"


def bookshelf(rng, p):
    parts = [_box((0, 1.0, 0), (0.5, 1.0, 0.02), p["wood"]), _box((-0.5, 1.0, 0.15), (0.02, 1.0, 0.15), p["wood"]),
             _box((0.5, 1.0, 0.15), (0.02, 1.0, 0.15), p["wood"])]
    for i in range(5):
        y = 0.05 + i * 0.45
        parts.append(_box((0, y, 0.15), (0.5, 0.015, 0.15), p["wood"]))
        x = -0.45
        while x < 0.4:
            bw = rng.uniform(0.02, 0.05)
            col = Material("plain", tuple(rng.uniform(0.05, 0.6, 3)))
            parts.append(_box((x + bw, y + 0.015 + 0.15, 0.16), (bw, rng.uniform(0.1, 0.17), 0.11), col))
            x += 2 * bw + 0.01
    return parts, 0.55, "wall"


def wardrobe(rng, p):
    return [_box((0, 1.0, 0), (0.6, 1.0, 0.3), p["wood2"]), _box((0, 1.0, 0.305), (0.005, 0.95, 0.005), p["dark"]),
            _sph((-0.08, 1.0, 0.31), 0.02, p["metal"]), _sph((0.08, 1.0, 0.31), 0.02, p["metal"])], 0.65, "wall"


def potted_plant(rng, p):
    return [_cyl((0, 0.18, 0), 0.16, 0.18, p["ceramic"]), _sph((0, 0.62, 0), 0.3, p["leaves"], ry=0.35),
            _sph((0.12, 0.85, 0.05), 0.18, p["leaves"])], 0.3, "floor"


def tv(rng, p):
    return [_box((0, 0.25, 0), (0.8, 0.25, 0.22), p["wood2"]), _box((0, 0.95, 0.0), (0.7, 0.42, 0.03), p["dark"]),
            _box((0, 0.95, 0.031), (0.66, 0.38, 0.002), Material("emissive", (0.15, 0.25, 0.45), emission=0.6))], 0.85, "wall"


def rug(rng, p):
    return [_box((0, 0.008, 0), (rng.uniform(0.9, 1.4), 0.008, rng.uniform(0.6, 1.0)), p["rug"])], 1.2, "floor"


def counter(rng, p):
    return [_box((0, 0.44, 0), (1.2, 0.44, 0.3), p["cabinet"]), _box((0, 0.9, 0.02), (1.22, 0.025, 0.32), p["stone"]),
            *[_box((x, 0.45, 0.305), (0.28, 0.38, 0.005), p["cabinet2"]) for x in (-0.9, -0.3, 0.3, 0.9)]], 1.25, "wall"


def fridge(rng, p):
    return [_box((0, 0.9, 0), (0.36, 0.9, 0.34), p["appliance"]), _box((0.28, 1.2, 0.35), (0.015, 0.25, 0.015), p["metal"])], 0.45, "wall"


def stove(rng, p):
    return [_box((0, 0.45, 0), (0.3, 0.45, 0.3), p["appliance"]),
            *[_cyl((x, 0.905, z), 0.08, 0.005, p["dark"]) for x in (-0.14, 0.14) for z in (-0.12, 0.12)]], 0.4, "wall"


def stool(rng, p):
    return [_cyl((0, 0.33, 0), 0.03, 0.33, p["metal"]), _cyl((0, 0.67, 0), 0.18, 0.03, p["wood"]),
            _torus((0, 0.25, 0), 0.14, 0.012, p["metal"])], 0.2, "floor"


def vase(rng, p):
    return [_sph((0, 0.14, 0), 0.1, p["ceramic2"], ry=0.14), _cyl((0, 0.3, 0), 0.04, 0.05, p["ceramic2"])], 0.11, "table"


def painting(rng, p):
    art = Material("marble", tuple(rng.uniform(0.2, 0.9, 3)), tuple(rng.uniform(0.05, 0.6, 3)), scale=6.0)
    w, h = rng.uniform(0.3, 0.6), rng.uniform(0.25, 0.45)
    return [_box((0, 1.5, 0.015), (w + 0.03, h + 0.03, 0.015), p["wood2"]), _box((0, 1.5, 0.031), (w, h, 0.002), art)], w, "wall"


def pine_tree(rng, p):
    h = rng.uniform(4.0, 8.0)
    return [_cyl((0, h * 0.15, 0), 0.18 * h / 6, h * 0.15, p["bark"]), _cone((0, h * 0.45, 0), h * 0.22, h * 0.25, p["needles"]),
            _cone((0, h * 0.72, 0), h * 0.15, h * 0.2, p["needles"])], 0.25 * h, "ground"


def broadleaf_tree(rng, p):
    h = rng.uniform(4.0, 7.0)
    return [_cyl((0, h * 0.3, 0), 0.2, h * 0.3, p["bark"]), _sph((0, h * 0.7, 0), h * 0.3, p["leaves"], ry=h * 0.25),
            _sph((h * 0.15, h * 0.6, 0.2), h * 0.2, p["leaves"])], 0.3 * h, "ground"


def palm_tree(rng, p):
    h = rng.uniform(4.5, 7.0)
    fronds = [Primitive("sphere", (float(np.cos(a) * 0.9), h, float(np.sin(a) * 0.9)), (1.1, 0.08, 0.35), p["leaves"],
                        (0.0, float(-np.degrees(a)), -20.0)) for a in np.linspace(0, 2 * np.pi, 6, endpoint=False)]
    return [_cyl((0.2, h / 2, 0), 0.14, h / 2, p["bark"], rot=(0, 0, -4)), *fronds], 1.8, "ground"


def bush(rng, p):
    r = rng.uniform(0.4, 0.8)
    return [_sph((0, r * 0.7, 0), r, p["leaves"], ry=r * 0.75), _sph((r * 0.6, r * 0.5, 0.1), r * 0.6, p["leaves"])], r * 1.4, "ground"


def rock(rng, p):
    r = rng.uniform(0.3, 1.2)
    return [_sph((0, r * 0.35, 0), r, p["rock"], ry=r * 0.6, rz=r * 0.8), _sph((r * 0.5, r * 0.2, r * 0.3), r * 0.5, p["rock"])], r * 1.2, "ground"


def bench(rng, p):
    return [*[_box((x, 0.22, 0), (0.04, 0.22, 0.2), p["metal"]) for x in (-0.7, 0.7)],
            _box((0, 0.45, 0), (0.8, 0.025, 0.22), p["wood"]), _box((0, 0.72, -0.2), (0.8, 0.12, 0.02), p["wood"])], 0.85, "ground"


def car(rng, p):
    paint = Material("metal", tuple(rng.uniform(0.05, 0.7, 3)))
    glass = Material("glass", (0.05, 0.07, 0.09))
    wheels = [_cyl((x, 0.32, z), 0.32, 0.11, p["tire"], rot=(0, 0, 90)) for x in (-0.8, 0.8) for z in (-1.35, 1.35)]
    return [_box((0, 0.62, 0), (0.88, 0.32, 2.15), paint), _box((0, 1.12, -0.15), (0.8, 0.22, 1.1), glass),
            _box((0, 1.36, -0.15), (0.78, 0.03, 1.0), paint), *wheels], 2.3, "ground"


def house(rng, p):
    w, d, h = rng.uniform(3.5, 5.0), rng.uniform(3.5, 5.0), rng.uniform(2.6, 3.2)
    wall = p["house"]
    window = Material("emissive", (0.9, 0.75, 0.45), emission=p["window_glow"].emission) \
        if p["window_glow"].emission > 0 else Material("glass", (0.08, 0.1, 0.13))
    # the door's height from a child generator (spawning leaves this stream where it was, so every other draw is as
    # before): a door-height cue outdoors (strata.ops.facade_doors) reads no constant
    door = float(rng.spawn(1)[0].uniform(*HOUSE_DOOR_HEIGHTS))
    parts = [_box((0, h, 0), (w, h, d), wall), _cone((0, h * 2 + d * 0.45, 0), max(w, d) * 1.05, d * 0.45, p["roof"]),
             _box((0, door / 2, d + 0.01), (0.45, door / 2, 0.02), p["wood2"])]
    for x in (-w * 0.55, w * 0.55):
        parts.append(_box((x, h * 1.05, d + 0.01), (0.45, 0.5, 0.02), window))
    return parts, max(w, d) * 1.1, "ground"


def tower(rng, p):
    h = rng.uniform(12.0, 25.0)
    r = rng.uniform(1.5, 2.5)
    return [_cyl((0, h / 2, 0), r, h / 2, p["stone"]), _cone((0, h + r * 0.8, 0), r * 1.3, r * 0.8, p["roof"]),
            _torus((0, h * 0.7, 0), r, 0.12, p["stone"])], r * 1.3, "ground"


def fence(rng, p):
    n = int(rng.integers(5, 9))
    posts = [_box((x, 0.5, 0), (0.05, 0.5, 0.05), p["wood"]) for x in np.linspace(-n * 0.5, n * 0.5, n + 1)]
    return [*posts, _box((0, 0.75, 0), (n * 0.5, 0.04, 0.02), p["wood"]), _box((0, 0.35, 0), (n * 0.5, 0.04, 0.02), p["wood"])], n * 0.5, "ground"


def boat(rng, p):
    hull = Material("wood", (0.55, 0.25, 0.1), (0.35, 0.15, 0.06), scale=4.0)
    return [_sph((0, 0.3, 0), 0.9, hull, ry=0.45, rz=2.6), _cyl((0, 2.0, 0), 0.05, 1.8, p["wood"]),
            Primitive("cone", (0.0, 2.2, 0.5), (0.05, 1.4, 0.9), p["sail"])], 2.7, "water"


def street_lamp(rng, p):
    light = Material("emissive", (1.0, 0.85, 0.55), emission=max(p["window_glow"].emission, 0.3) * 2.0)
    return [_cyl((0, 2.2, 0), 0.07, 2.2, p["metal"]), _box((0, 4.45, 0.3), (0.08, 0.05, 0.35), p["metal"]),
            _sph((0, 4.35, 0.55), 0.14, light)], 0.4, "ground"


def hydrant(rng, p):
    red = Material("metal", (0.6, 0.05, 0.03))
    return [_cyl((0, 0.35, 0), 0.12, 0.35, red), _sph((0, 0.72, 0), 0.12, red), _cyl((0, 0.45, 0), 0.05, 0.18, red, rot=(90, 0, 0))], 0.2, "ground"


def trash_can(rng, p):
    return [_cyl((0, 0.45, 0), 0.28, 0.45, p["metal"]), _cyl((0, 0.92, 0), 0.3, 0.03, p["dark"])], 0.32, "ground"


def umbrella(rng, p):
    canvas = Material("fabric", tuple(rng.uniform(0.4, 0.95, 3)), (0.95, 0.95, 0.9), scale=6.0)
    return [_cyl((0, 1.1, 0), 0.025, 1.1, p["metal"]), _cone((0, 2.35, 0), 1.2, 0.25, canvas)], 1.2, "ground"


def cactus(rng, p):
    green = Material("leaves", (0.1, 0.3, 0.08), (0.05, 0.2, 0.05), scale=8.0)
    h = rng.uniform(1.5, 3.0)
    return [_cyl((0, h / 2, 0), 0.18, h / 2, green), _sph((0, h, 0), 0.18, green),
            _cyl((0.35, h * 0.6, 0), 0.1, h * 0.18, green), _cyl((0.22, h * 0.42, 0), 0.15, 0.08, green, rot=(0, 0, 90))], 0.5, "ground"


def snowman(rng, p):
    snow = p["snowball"]
    return [_sph((0, 0.4, 0), 0.42, snow), _sph((0, 1.0, 0), 0.3, snow), _sph((0, 1.45, 0), 0.2, snow),
            Primitive("cone", (0.0, 1.45, 0.27), (0.04, 0.1, 0.04), Material("plain", (0.8, 0.3, 0.05)), (90.0, 0.0, 0.0))], 0.45, "ground"


def tent(rng, p):
    canvas = Material("fabric", tuple(rng.uniform(0.2, 0.8, 3)), scale=5.0)
    return [Primitive("cone", (0.0, 0.8, 0.0), (1.2, 0.8, 1.2), canvas)], 1.25, "ground"


def barrel(rng, p):
    return [_cyl((0, 0.45, 0), 0.3, 0.45, p["wood2"]), _torus((0, 0.2, 0), 0.3, 0.02, p["metal"]),
            _torus((0, 0.7, 0), 0.3, 0.02, p["metal"])], 0.33, "ground"


def crate(rng, p):
    s = rng.uniform(0.3, 0.5)
    return [_box((0, s, 0), (s, s, s), p["wood2"])], s * 1.4, "ground"


def fountain(rng, p):
    water = Material("water", (0.1, 0.25, 0.35), (0.3, 0.5, 0.6), scale=3.0)
    return [_cyl((0, 0.25, 0), 2.0, 0.25, p["stone"]), _torus((0, 0.5, 0), 1.9, 0.15, p["stone"]),
            _cyl((0, 0.45, 0), 1.8, 0.02, water), _cyl((0, 1.0, 0), 0.25, 0.8, p["stone"]), _sph((0, 1.9, 0), 0.3, p["stone"])], 2.1, "ground"


def mailbox(rng, p):
    blue = Material("metal", (0.05, 0.1, 0.4))
    return [_box((0, 0.5, 0), (0.04, 0.5, 0.04), p["metal"]), _box((0, 1.1, 0), (0.2, 0.15, 0.25), blue)], 0.3, "ground"


def statue(rng, p):
    return [_box((0, 0.5, 0), (0.5, 0.5, 0.5), p["stone"]), _cyl((0, 1.5, 0), 0.25, 0.5, p["marble"]),
            _sph((0, 2.2, 0), 0.22, p["marble"])], 0.7, "ground"


KINDS: dict[str, Callable] = {
    "sofa": sofa, "armchair": armchair, "chair": chair, "table": table, "coffee_table": coffee_table, "desk": desk,
    "lamp": floor_lamp, "table_lamp": table_lamp, "bed": bed, "nightstand": nightstand, "shelf": bookshelf,
    "wardrobe": wardrobe, "plant": potted_plant, "tv": tv, "rug": rug, "counter": counter, "fridge": fridge,
    "stove": stove, "stool": stool, "vase": vase, "painting": painting, "tree": broadleaf_tree, "pine": pine_tree,
    "palm": palm_tree, "bush": bush, "rock": rock, "bench": bench, "car": car, "house": house, "tower": tower,
    "fence": fence, "boat": boat, "street_lamp": street_lamp, "hydrant": hydrant, "trash_can": trash_can,
    "umbrella": umbrella, "cactus": cactus, "snowman": snowman, "tent": tent, "barrel": barrel, "crate": crate,
    "fountain": fountain, "mailbox": mailbox, "statue": statue,
}


def local_bounds(prims: list[Primitive]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (min, max) of an object's primitives in its own frame (rotations included)."""
    from .render import _euler  # the renderer's rotation convention, one definition

    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    corners = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
    for p in prims:
        if p.shape in ("plane", "terrain", "dome"):
            continue
        half = np.array(p.size if p.shape != "torus" else (p.size[0] + p.size[1], p.size[1], p.size[0] + p.size[1]))
        pts = (corners * half) @ _euler(*p.rotation).T + np.asarray(p.center)
        lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
    return lo, hi
