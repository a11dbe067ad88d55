"""The procedural panorama backend: vocabulary, determinism, exact geometry, removed-object renders."""

from __future__ import annotations

import numpy as np
import pytest

from strata.backends.procedural.assets import KINDS
from strata.backends.procedural.layout import build_scene
from strata.backends.procedural.render import Camera, render, render_erp
from strata.backends.procedural.scene import Lighting, Material, Primitive, SceneDescription, SceneObject
from strata.backends.procedural.vocabulary import SCENE_TYPES, STYLES, parse_prompt
from strata.ops.erp import erp_pixel_directions, erp_to_directions
from strata.pipeline.errors import StageError
from strata.pipeline.panorama import PanoramaConfig, generate_panorama

GREY = Material("plain", (0.5, 0.5, 0.5))


def lit() -> Lighting:
    return Lighting("noon", (0.0, 1.0, 0.0), (1.0, 1.0, 1.0), (0.2, 0.3, 0.6), (0.6, 0.7, 0.8), (0.3, 0.3, 0.3), 0.0, (0.5, 0.5, 0.5))


def scene_of(*prims: tuple[str, tuple, tuple, tuple]) -> SceneDescription:
    objects = [SceneObject(i + 1, shape, shape, False, (0.0, 0.0, 0.0), 0.0, 1.0, "none",
                           [Primitive(shape, center, size, GREY, rot)]) for i, (shape, center, size, rot) in enumerate(prims)]
    objects.append(SceneObject(len(objects) + 1, "sky", "sky", True, (0.0, 0.0, 0.0), 0.0, 1.0, "none",
                               [Primitive("dome", (0.0, 0.0, 0.0), (1000.0, 0.0, 0.0), GREY)]))
    return SceneDescription("test", 0, "test", False, [], "test", lit(), objects)


def ray_depth(desc: SceneDescription, direction) -> tuple[float, int]:
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    yaw = np.degrees(np.arctan2(d[0], -d[2]))
    pitch = np.degrees(np.arcsin(d[1]))
    r = render(desc, Camera((0.0, 0.0, 0.0), yaw, pitch, 0.5), 1, 1, erp=False, supersample=1)
    return float(r.depth[0, 0]), int(r.instance[0, 0])


def test_vocabulary_size() -> None:
    assert len(SCENE_TYPES) >= 8 and len(KINDS) >= 30 and len(STYLES) >= 6


def test_prompt_parsing_and_notes() -> None:
    p = parse_prompt("a cozy living room with a sofa, a coffee table and a glorbnax at sunset")
    assert p.scene_type == "living_room"
    assert p.objects == ["sofa", "coffee_table"] and set(p.styles) >= {"warm", "sunset"}
    assert p.notes == ["ignored words: glorbnax"]
    empty = parse_prompt("")
    assert empty.scene_type == "living_room" and "empty prompt" in empty.notes[0]
    assert parse_prompt("boats and palms").scene_type == "beach"
    assert parse_prompt("a city street at night").scene_type == "street"


def test_same_prompt_and_seed_same_bytes_other_seed_other_layout() -> None:
    cfg = PanoramaConfig(width=128, supersample=1)
    a = generate_panorama("a forest with a tent", 3, cfg)
    b = generate_panorama("a forest with a tent", 3, cfg)
    c = generate_panorama("a forest with a tent", 4, cfg)
    assert a.rgb.tobytes() == b.rgb.tobytes() and a.description.to_json() == b.description.to_json()
    assert a.description.to_json() != c.description.to_json() and a.rgb.tobytes() != c.rgb.tobytes()


@pytest.mark.parametrize("scene_type", sorted(SCENE_TYPES))
def test_every_scene_type_renders(scene_type: str) -> None:
    word = SCENE_TYPES[scene_type]["words"][0]
    desc = build_scene(f"a {word}", 1)
    assert desc.scene_type == scene_type
    r = render_erp(desc, 128, 1)
    assert np.isfinite(r.depth).all() and (r.depth > 0).all()
    assert r.rgb.std() > 5  # not a flat colour
    fg = {o.id for o in desc.objects if not o.background}
    assert len(fg & set(np.unique(r.instance))) >= 3, "several objects are visible from the capture point"
    depths = [np.median(r.depth[r.instance == i]) for i in fg & set(np.unique(r.instance))]
    assert max(depths) > 1.8 * min(depths), "objects stand at distinct depths"


def test_objects_rest_on_their_support() -> None:
    desc = build_scene("a living room with a sofa, a table and a lamp", 2)
    floor_y = -desc.camera_height
    for obj in desc.objects:
        if obj.support == "floor":
            assert abs(obj.position[1] - floor_y) < 1e-9, obj.kind


@pytest.mark.parametrize("shape,center,size,rot,direction,expected", [
    ("sphere", (0, 0, -5), (1, 1, 1), (0, 0, 0), (0, 0, -1), 4.0),
    ("sphere", (3, 0, 0), (0.5, 2, 0.5), (0, 0, 0), (1, 0, 0), 2.5),
    ("box", (0, 0, -4), (1, 1, 0.5), (0, 0, 0), (0, 0, -1), 3.5),
    ("box", (0, 0, -4), (1, 1, 1), (0, 45, 0), (0, 0, -1), 4.0 - np.sqrt(2)),
    ("cylinder", (0, 0, -6), (1, 2, 1), (0, 0, 0), (0, 0, -1), 5.0),
    ("cylinder", (0, -3, 0), (1, 1, 1), (0, 0, 0), (0, -1, 0), 2.0),
    ("cone", (0, 0, -6), (2, 1, 2), (0, 0, 0), (0, 0, -1), 5.0),
    ("torus", (0, 0, -7), (2, 0.5, 0), (90, 0, 0), (0, 1, -3.5), None),
    ("plane", (0, -1.6, 0), (0, 0, 0), (0, 0, 0), (1, -1, 0), 1.6 * np.sqrt(2)),
])
def test_exact_depth_of_primitives(shape, center, size, rot, direction, expected) -> None:
    desc = scene_of((shape, center, size, rot))
    depth, inst = ray_depth(desc, direction)
    assert inst == 1, f"{shape} missed"
    if expected is None:  # torus ring in the XY plane, radius 2 around (0, 0, -7): the ray hits its top tube
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        p = d * depth - np.array(center)
        q = np.hypot(p[0], p[1]) - size[0]
        assert abs(np.hypot(q, p[2]) - size[1]) < 1e-4
    else:
        assert abs(depth - expected) < 1e-4


def test_perspective_and_erp_agree_on_the_same_ray() -> None:
    desc = build_scene("an office", 5)
    erp = render_erp(desc, 256, 1)
    rng = np.random.default_rng(0)
    for _ in range(12):
        u, v = int(rng.integers(0, 256)), int(rng.integers(20, 108))
        depth, inst = ray_depth(desc, erp_to_directions(u, v, 256, 128))
        assert abs(depth - erp.depth[v, u]) < 1e-4 * max(1.0, depth) and inst == erp.instance[v, u]


def test_removed_object_changes_exactly_its_pixels() -> None:
    desc = build_scene("a living room with a sofa", 1)
    full = render_erp(desc, 256, 1)
    sofa = next(o.id for o in desc.objects if o.kind == "sofa")
    gone = render_erp(desc, 256, 1, exclude={sofa})
    was = full.instance == sofa
    assert was.sum() > 50
    assert not (gone.instance == sofa).any()
    changed = ~np.isclose(full.depth, gone.depth, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(changed, was)
    assert (gone.depth[was] > full.depth[was]).all(), "what was behind the sofa is farther than the sofa"
    assert (full.rgb[~was & ~changed] != gone.rgb[~was & ~changed]).any(axis=-1).mean() < 0.2  # only shadows elsewhere


def test_panorama_config_validation() -> None:
    for prompt, seed, config, field in (("x", 0, PanoramaConfig(width=5000), "width"), ("x", 0, PanoramaConfig(backend="magic"), "backend"),
                                        ("x", 0, PanoramaConfig(supersample=5), "supersample"), ("x", -1, PanoramaConfig(width=64), "seed"),
                                        ("x" * 2001, 0, PanoramaConfig(width=64), "prompt")):
        with pytest.raises(StageError, match=f"^{field}: ") as err:
            generate_panorama(prompt, seed, config)
        assert err.value.field == field


def test_semantic_labels_and_background_flags() -> None:
    from strata.backends.procedural.render import semantic_map

    desc = build_scene("a kitchen with a fridge", 2)
    r = render_erp(desc, 128, 1)
    names, labels, background = semantic_map(desc, r.instance)
    assert {"floor", "wall", "ceiling", "fridge"} <= set(names[i] for i in np.unique(labels))
    floor = names.index("floor")
    assert background[labels == floor].all() and not background[labels == names.index("fridge")].any()


# ---------------------------------------------------------------------------------------------- layout variety

import json  # noqa: E402
from functools import lru_cache  # noqa: E402

from strata.backends.procedural.assets import local_bounds  # noqa: E402
from strata.backends.procedural.render import pack_scene  # noqa: E402
from strata.backends.procedural.room import edge_distance, inside  # noqa: E402
from strata.backends.procedural.terrain import terrain_height  # noqa: E402

ROOM_PROMPTS = ("a living room", "a bedroom", "a kitchen", "an office")


@lru_cache(maxsize=None)
def scenes(prompt: str, n: int = 60) -> tuple[SceneDescription, ...]:
    return tuple(build_scene(prompt, s) for s in range(n))


def find_room(shape: str | None = None, ceiling: str | None = None, doorway: bool | None = None) -> SceneDescription:
    for prompt in ROOM_PROMPTS:
        for d in scenes(prompt):
            lay = d.layout
            if (shape in (None, lay["room_shape"]) and ceiling in (None, lay["ceiling"])
                    and doorway in (None, lay["doorway"])):
                return d
    raise AssertionError(f"no seed gives a {shape} room with a {ceiling} ceiling, doorway={doorway}")


def straight_down(desc: SceneDescription, exclude=()) -> float:
    r = render(desc, Camera((0.0, 0.0, 0.0), 0.0, -90.0, 0.5), 1, 1, erp=False, supersample=1, exclude=exclude)
    return float(r.depth[0, 0])


def test_camera_phrases_parse_and_are_not_ignored_words() -> None:
    cases = {"a bedroom from a low angle": ("low", "low angle"), "a child's view of a kitchen": ("low", "child's view"),
             "an office from the floor": ("low", "from the floor"), "a living room at eye level": ("standing", "eye level"),
             "a beach from a balcony": ("elevated", "from a balcony"), "a bird's eye view of a forest": ("elevated", "bird's eye"),
             "a street from above": ("elevated", "from above"), "a cozy living room": (None, None)}
    for prompt, (camera, phrase) in cases.items():
        p = parse_prompt(prompt)
        assert (p.camera, p.camera_phrase) == (camera, phrase), prompt
        assert not any(n.startswith("ignored words") for n in p.notes), (prompt, p.notes)
        assert any("camera height" in n for n in p.notes) == (camera is not None)
    assert parse_prompt("a sitting room").camera is None  # "sitting" is a living-room word, not a camera word


def test_camera_height_is_sampled_and_words_change_it() -> None:
    default = [d.camera_height for d in scenes("a living room")] + [d.camera_height for d in scenes("a forest", 30)]
    assert 1.0 <= min(default) and max(default) <= 2.0 and np.ptp(default) > 0.6
    ranges = {"a bedroom from a low angle": (0.9, 1.2), "a forest from a low angle": (0.9, 1.2),
              "a kitchen at eye level": (1.55, 1.75), "a street, standing": (1.55, 1.75),
              "a beach from a balcony": (3.5, 6.0), "a living room from above": (2.0, 2.2)}
    for prompt, (lo, hi) in ranges.items():
        for seed in range(8):
            d = build_scene(prompt, seed)
            assert lo <= d.camera_height <= hi, (prompt, seed, d.camera_height)
            assert d.layout["camera_height"] == d.camera_height and d.layout["camera_word"] is not None
            assert any("camera height" in n for n in d.notes)
            if d.indoor:  # the ceiling stays at least 0.4 m above the camera everywhere
                assert d.layout["ceiling_height_range"][0] >= d.camera_height + 0.4 - 1e-9


@pytest.mark.parametrize("prompt", ["a living room", "a forest", "a beach", "a city street", "a mountain valley from above"])
def test_floor_and_ground_sit_camera_height_below(prompt: str) -> None:
    for seed in range(3):
        d = build_scene(prompt, seed)
        fg = tuple(o.id for o in d.objects if not o.background)
        if "street" not in prompt:  # a street's camera may stand over a car; a room's never over furniture
            assert abs(straight_down(d, exclude=fg) - d.camera_height) < 2e-3, (prompt, seed)
        for obj in d.objects:
            if obj.support == "floor":
                assert obj.position[1] == -d.camera_height
        for kind in ("water", "sidewalk"):
            for obj in d.objects:
                if obj.kind == kind:
                    y = obj.primitives[0].center[1]
                    assert -d.camera_height - 0.5 < y < -d.camera_height + 0.2


@pytest.mark.parametrize("shape", ["rectangle", "l_shape", "polygon"])
@pytest.mark.parametrize("ceiling", ["flat", "sloped", "vaulted"])
def test_room_has_no_cracks(shape: str, ceiling: str) -> None:
    d = find_room(shape, ceiling, doorway=False)
    r = render_erp(d, 256, 1)
    poly = np.asarray(d.layout["room_polygon"])
    h, top = d.camera_height, d.layout["ceiling_height_range"][1]
    farthest = np.sqrt((poly ** 2).sum(1).max() + max(h, top - h) ** 2)
    assert (r.instance > 0).all() and np.isfinite(r.depth).all(), "a ray escaped the room"
    assert r.depth.max() <= farthest + 1e-3
    assert len(poly) == {"rectangle": 4, "l_shape": 6}.get(shape, len(poly)) and (shape != "polygon" or 5 <= len(poly) <= 7)
    lo, hi = d.layout["ceiling_height_range"]
    assert (hi - lo > 0.2) == (ceiling != "flat")
    ceiling_ids = {o.id for o in d.objects if o.kind == "ceiling"}
    assert np.isin(r.instance[:5], list(ceiling_ids)).all(), "looking up sees the ceiling"


def test_room_shapes_ceilings_and_doorways_all_occur() -> None:
    layouts = [d.layout for p in ROOM_PROMPTS for d in scenes(p)]
    share = lambda key, value: np.mean([lay[key] == value for lay in layouts])  # noqa: E731
    assert 0.25 < share("room_shape", "rectangle") < 0.55 and share("room_shape", "l_shape") > 0.15 and share("room_shape", "polygon") > 0.15
    assert 0.35 < share("ceiling", "flat") < 0.65 and share("ceiling", "sloped") > 0.1 and share("ceiling", "vaulted") > 0.1
    assert 0.15 < share("doorway", True) < 0.45
    yaws = [lay["room_yaw_deg"] for lay in layouts]
    assert 0 <= min(yaws) and max(yaws) < 90 and np.ptp(yaws) > 60
    for lay in layouts:
        poly = np.asarray(lay["room_polygon"])
        corners = [np.degrees(np.arccos(np.clip(np.dot(a - b, c - b) / np.linalg.norm(a - b) / np.linalg.norm(c - b), -1, 1)))
                   for a, b, c in zip(np.roll(poly, 1, 0), poly, np.roll(poly, -1, 0))]
        if lay["room_shape"] == "polygon":
            assert any(abs(a - 90) > 3 for a in corners)
        else:
            assert all(abs(a - 90) < 0.05 for a in corners)  # (the layout rounds to 0.1 mm)


def test_room_yaw_is_applied_to_walls() -> None:
    d = next(d for d in scenes("a living room") if 20 < d.layout["room_yaw_deg"] < 70 and d.layout["room_shape"] != "l_shape")
    arrays = pack_scene(d)
    walls = [i for i, inst in enumerate(arrays.inst) if d.instance(int(inst)).kind == "wall"]
    for i in walls:  # no wall box runs along a world axis
        axis = arrays.rot[i][:, 0]
        assert min(abs(axis[0]), abs(axis[2])) > 0.2
    poly = np.asarray(d.layout["room_polygon"])
    fg = tuple(o.id for o in d.objects if not o.background)
    for a, b in zip(poly, np.roll(poly, -1, 0)):  # the inner face of each wall lies on its polygon edge
        mid = (a + b) / 2
        direction = (mid[0], 0.0, mid[1])
        yaw = np.degrees(np.arctan2(direction[0], -direction[2]))
        r = render(d, Camera((0.0, 0.0, 0.0), yaw, 0.0, 0.5), 1, 1, erp=False, supersample=1, exclude=fg)
        assert d.instance(int(r.instance[0, 0])).kind == "wall"
        assert abs(r.depth[0, 0] - np.linalg.norm(mid)) < 1e-3


def footprint(obj) -> np.ndarray:
    lo, hi = local_bounds(obj.primitives)
    c, s = np.cos(np.radians(obj.yaw)), np.sin(np.radians(obj.yaw))
    pts = np.array([(lo[0], lo[2]), (hi[0], lo[2]), (hi[0], hi[2]), (lo[0], hi[2])])
    return np.stack([pts[:, 0] * c + pts[:, 1] * s + obj.position[0], -pts[:, 0] * s + pts[:, 1] * c + obj.position[2]], 1)


def test_objects_stay_inside_the_room_and_clear_of_camera_and_doorway() -> None:
    walls_checked = 0
    for prompt in ROOM_PROMPTS:
        for d in scenes(prompt)[:25]:
            poly = np.asarray(d.layout["room_polygon"])
            jambs = np.asarray(d.layout["doorway_jambs"]) if d.layout["doorway"] else None
            for obj in d.objects:
                if obj.background:
                    continue
                foot = footprint(obj)
                for p in foot:
                    assert inside(poly, p, -1e-6), (prompt, d.seed, obj.kind)
                assert not any(inside(foot, v, 1e-6) for v in poly), "a corner of the room pokes into an object"
                if obj.kind != "rug" and obj.support != "table":
                    assert edge_distance(foot, (0.0, 0.0)) >= 0.9 - 1e-9 and not inside(foot, (0.0, 0.0))
                if jambs is not None and obj.kind != "rug":  # nothing stands in the camera's view of the doorway
                    tri = np.array([(0.0, 0.0), *jambs])
                    assert not any(inside(tri, p, 1e-6) for p in foot) and not any(inside(foot, p, 1e-6) for p in tri)
                if obj.support == "wall":  # its back touches one wall
                    walls_checked += 1
                    assert min(edge_distance(poly, p) for p in foot) < 0.01, (prompt, d.seed, obj.kind)
    assert walls_checked > 50


def test_doorway_shows_depth_beyond_its_wall() -> None:
    for shape in ("rectangle", "l_shape", "polygon"):
        d = find_room(shape, doorway=True)
        jambs = np.asarray(d.layout["doorway_jambs"])
        mid = jambs.mean(0)
        target = np.array([mid[0], -d.camera_height + 1.0, mid[1]])
        yaw = np.degrees(np.arctan2(target[0], -target[2]))
        pitch = np.degrees(np.arctan2(target[1], np.hypot(target[0], target[2])))
        r = render(d, Camera((0.0, 0.0, 0.0), yaw, pitch, 0.5), 1, 1, erp=False, supersample=1)
        assert r.depth[0, 0] > np.linalg.norm(target) + 1.0, shape  # past the wall by more than a metre
        assert d.instance(int(r.instance[0, 0])).background
        full = render_erp(d, 256, 1)
        assert (full.instance > 0).all(), "the room behind the door is closed too"
        # pixels whose ray ends more than 0.5 m behind the door wall's inner face: seen through the doorway
        dirs = erp_pixel_directions(256, 128)
        normal = np.array([jambs[1][1] - jambs[0][1], jambs[0][0] - jambs[1][0]])
        normal *= np.sign(normal @ jambs[0])  # away from the camera
        toward = dirs[..., 0] * normal[0] + dirs[..., 2] * normal[1]
        t_wall = np.where(toward > 1e-6, (normal @ jambs[0]) / np.maximum(toward, 1e-6), np.inf)
        beyond = full.depth > t_wall + 0.5
        assert beyond.sum() > 20 and full.rgb[beyond].mean() > 40, "the room behind the door is seen and lit"


def test_outdoor_ground_tilts_for_some_seeds() -> None:
    slopes = {t: [d.layout["ground_slope_deg"] for d in scenes(f"a {SCENE_TYPES[t]['words'][0]}", 16)]
              for t in ("forest", "mountains", "desert", "beach", "street")}
    assert all(s == 0 for s in slopes["street"])
    assert all(s > 2 for s in slopes["beach"])
    for t in ("forest", "mountains", "desert"):
        assert any(s == 0 for s in slopes[t]) and any(s > 1 for s in slopes[t]), t
    assert max(max(v) for v in slopes.values()) <= np.degrees(np.arctan(0.1)) + 1e-9
    d = next(d for d in scenes("a forest", 16) if d.layout["ground_slope_deg"] > 2)
    ground = next(o for o in d.objects if o.kind == "terrain").primitives[0]
    from strata.backends.procedural.terrain import TerrainParams
    params = TerrainParams(ground.size[1], ground.size[0], ground.size[2], ground.rotation[0], ground.rotation[2])
    for obj in d.objects:
        if obj.support == "ground":  # resting on the tilted ground (sunk 5 cm)
            y = ground.center[1] + terrain_height(obj.position[0], obj.position[2], params)
            assert abs(obj.position[1] - (y - 0.05)) < 1e-9


def test_layout_round_trips_and_is_deterministic() -> None:
    for prompt in ("a living room", "a beach from a balcony"):
        a, b, c = build_scene(prompt, 7), build_scene(prompt, 7), build_scene(prompt, 8)
        assert a.to_json() == b.to_json() and a.layout != c.layout
        json.dumps(a.layout)
        back = SceneDescription.from_json(a.to_json())
        assert back.layout == json.loads(json.dumps(a.layout)) and back.to_json() == a.to_json()


def test_version_1_description_reads_with_its_fixed_layout() -> None:
    raw = json.loads(build_scene("a bedroom", 3).to_json())
    del raw["layout"]
    raw["version"], raw["camera_height"] = 1, 1.6
    t = 0.1  # a version-1 room: a 6 x 5 m box, 2.8 m high, around (0.5, -0.3)
    floor = next(o for o in raw["objects"] if o["kind"] == "floor")
    floor["primitives"] = [{**floor["primitives"][0], "center": [0.5, -1.6 - t, -0.3], "size": [3 + t, t, 2.5 + t], "rotation": [0, 0, 0]}]
    ceiling = next(o for o in raw["objects"] if o["kind"] == "ceiling")
    ceiling["primitives"] = [{**ceiling["primitives"][0], "center": [0.5, 1.2 + t, -0.3], "size": [3 + t, t, 2.5 + t], "rotation": [0, 0, 0]}]
    d = SceneDescription.from_json(json.dumps(raw))
    assert d.version == 1 and d.layout["room_shape"] == "rectangle" and d.layout["ceiling"] == "flat"
    assert d.layout["camera_height"] == 1.6 and d.layout["room_yaw_deg"] == 0.0 and d.layout["doorway"] is False
    np.testing.assert_allclose(d.layout["room_polygon"], [[-2.5, -2.8], [3.5, -2.8], [3.5, 2.2], [-2.5, 2.2]])
    np.testing.assert_allclose(d.layout["ceiling_height_range"], [2.8, 2.8])
    beach = json.loads(build_scene("a beach", 1).to_json())
    del beach["layout"]
    beach["version"] = 1
    ground = next(o for o in beach["objects"] if o["kind"] == "terrain")
    ground["primitives"][0]["rotation"] = [0.0, 0.0, -0.09]
    assert abs(SceneDescription.from_json(json.dumps(beach)).layout["ground_slope_deg"] - np.degrees(np.arctan(0.09))) < 1e-9
    beach["version"] = 99
    with pytest.raises(ValueError, match="version"):
        SceneDescription.from_json(json.dumps(beach))
