"""The procedural panorama backend: vocabulary, determinism, exact geometry, removed-object renders."""

from __future__ import annotations

import numpy as np
import pytest

from strata.backends.procedural.assets import KINDS
from strata.backends.procedural.layout import build_scene
from strata.backends.procedural.render import Camera, render, render_erp
from strata.backends.procedural.scene import Lighting, Material, Primitive, SceneDescription, SceneObject
from strata.backends.procedural.vocabulary import SCENE_TYPES, STYLES, parse_prompt
from strata.ops.erp import erp_to_directions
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
    with pytest.raises(ValueError, match="width"):
        generate_panorama("x", 0, PanoramaConfig(width=5000))
    with pytest.raises(ValueError, match="backend"):
        generate_panorama("x", 0, PanoramaConfig(backend="magic"))
    with pytest.raises(ValueError, match="seed"):
        generate_panorama("x", -1, PanoramaConfig(width=64))


def test_semantic_labels_and_background_flags() -> None:
    from strata.backends.procedural.render import semantic_map

    desc = build_scene("a kitchen with a fridge", 2)
    r = render_erp(desc, 128, 1)
    names, labels, background = semantic_map(desc, r.instance)
    assert {"floor", "wall", "ceiling", "fridge"} <= set(names[i] for i in np.unique(labels))
    floor = names.index("floor")
    assert background[labels == floor].all() and not background[labels == names.index("fridge")].any()
