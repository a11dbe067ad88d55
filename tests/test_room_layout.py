"""The room layout from floor and ceiling edges: walls at any angles, ceiling planes, the camera height.

Exact edges come from analytic rooms (a polygon extruded to planar ceilings); the same code on
ray-cast panoramas (procedural rooms at camera heights the old fixed prior could not handle)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from strata.ops import room_layout
from strata.ops.depth_prior import PriorParams, estimate_prior_depth
from strata.ops.erp import erp_pixel_directions


def polygon_distance(polygon: np.ndarray, width: int) -> np.ndarray:
    """[W] horizontal distance from the origin along each column to the polygon's boundary."""
    d = room_layout.column_directions(width)
    best = np.full(width, np.inf)
    for p, q in zip(polygon, np.roll(polygon, -1, axis=0)):
        e = q - p
        den = d[:, 0] * e[1] - d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (p[0] * e[1] - p[1] * e[0]) / den
            s = (p[0] * d[:, 1] - p[1] * d[:, 0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= -1e-9) & (s <= 1 + 1e-9)
        best = np.where(hit, np.minimum(best, t), best)
    return best


def edges(polygon: np.ndarray, planes: np.ndarray, height: float, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = polygon_distance(polygon, width)
    d = room_layout.column_directions(width)
    y = room_layout.envelope_height(planes, r * d[:, 0], r * d[:, 1])
    return -np.arctan(height / r), np.arctan(y / r), r


ROOMS = {
    "rectangle": np.array([[-2.0, -3.0], [3.0, -3.0], [3.0, 2.0], [-2.0, 2.0]]),
    "l_shape": np.array([[-2.5, -3.0], [3.0, -3.0], [3.0, 0.8], [0.9, 0.8], [0.9, 2.5], [-2.5, 2.5]]),
    "slanted": np.array([[-2.0, -3.2], [2.4, -2.4], [3.1, 1.5], [0.5, 2.8], [-2.6, 1.9]]),
}


def rotate(polygon: np.ndarray, degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return polygon @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])


@pytest.mark.parametrize("name", sorted(ROOMS))
@pytest.mark.parametrize("yaw", [0.0, 27.0])
def test_walls_of_any_shape_and_rotation(name, yaw):
    polygon = rotate(ROOMS[name], yaw)
    height, ceiling = 1.25, 1.55  # camera 1.25 m above the floor, ceiling 1.55 m above the camera: a 2.8 m room
    floor_lat, ceiling_lat, truth = edges(polygon, np.array([[ceiling, 0.0, 0.0]]), height, 720)
    room = room_layout.estimate_room(floor_lat, ceiling_lat, room_height=2.8, default_height=1.6)
    assert room is not None
    rel = np.abs(room.wall_r - truth) / truth
    assert np.quantile(rel, 0.98) < 0.03, (name, yaw, np.quantile(rel, [0.5, 0.98]))
    assert abs(room.camera_height - height) < 0.03
    assert room.ceiling_kind == "flat"
    assert any(c.get("decided") == "floor-ceiling ratio" for c in room.cues)


def test_furniture_in_front_of_a_wall_does_not_move_it():
    polygon = ROOMS["rectangle"]
    floor_lat, ceiling_lat, truth = edges(polygon, np.array([[1.2, 0.0, 0.0]]), 1.6, 720)
    hidden = floor_lat.copy()
    block = slice(300, 420)  # a long sofa 1.2 m in front of one wall: its base hides the floor line there
    hidden[block] = -np.arctan(1.6 / (truth[block] - 1.2))
    room = room_layout.estimate_room(hidden, ceiling_lat, room_height=2.8, default_height=1.6)
    rel = np.abs(room.wall_r - truth) / truth
    assert rel[block].max() < 0.03, rel[block].max()
    # without the ceiling edge nothing says the sofa is not a wall: that is what the ceiling term adds
    blind = room_layout.estimate_room(hidden, np.full(720, np.nan), room_height=2.8, default_height=1.6)
    assert (np.abs(blind.wall_r - truth) / truth)[block].max() > 0.1


@pytest.mark.parametrize("kind,planes", [
    ("sloped", np.array([[1.3, 0.18, 0.0]])),  # about 10 degrees, rising towards +x
    ("vaulted", np.array([[1.9, 0.25, 0.0], [1.9, -0.25, 0.0]])),  # a ridge along z above the camera
])
def test_ceiling_planes(kind, planes):
    polygon = rotate(ROOMS["rectangle"], 12.0)
    floor_lat, ceiling_lat, truth = edges(polygon, planes, 1.4, 720)
    room = room_layout.estimate_room(floor_lat, ceiling_lat, room_height=2.8, default_height=1.6, given_height=1.4)
    assert room.ceiling_kind == kind
    dirs = erp_pixel_directions(720, 360)
    got = room_layout.ceiling_distance(room.ceiling, dirs)
    want = room_layout.ceiling_distance(planes, dirs)
    up = dirs[..., 1] > 0.5
    assert np.median(np.abs(got[up] - want[up]) / want[up]) < 0.03


def test_a_vault_whose_gables_are_a_minority_of_the_edge():
    """A long room with the camera near one of the eaves' walls: the gables (the walls the ridge meets) hold
    a small share of the ceiling edge, so the eaves alone fit a flat ceiling at their height (what the depth
    prior read before: vaulted rooms -5 dB at 1 m); the ridge search finds the vault and the ceiling above."""
    polygon = rotate(np.array([[-4.5, -1.3], [4.5, -1.3], [4.5, 3.3], [-4.5, 3.3]]), 20.0)
    ridge_dir = rotate(np.array([[0.0, 1.0]]), 20.0)[0]  # across the ridge, which runs along the room's length
    off = rotate(np.array([[0.0, 1.0]]), 20.0)[0] @ ridge_dir  # the ridge over the room's middle line, 1 m from the camera
    pitch = 0.4
    planes = np.array([[1.8 - pitch * off, pitch * ridge_dir[0], pitch * ridge_dir[1]],
                       [1.8 + pitch * off, -pitch * ridge_dir[0], -pitch * ridge_dir[1]]])
    floor_lat, ceiling_lat, truth = edges(polygon, planes, 1.5, 720)
    eaves = room_layout.envelope_height(planes, truth * room_layout.column_directions(720)[:, 0], truth * room_layout.column_directions(720)[:, 1])
    assert np.mean(eaves < eaves.min() + 0.05) > 0.5  # most of the edge is the eaves'
    room = room_layout.estimate_room(floor_lat, ceiling_lat, room_height=2.8, default_height=1.6, given_height=1.5)
    assert room.ceiling_kind == "vaulted", room.cues
    assert np.quantile(np.abs(room.wall_r - truth) / truth, 0.95) < 0.03
    dirs = erp_pixel_directions(720, 360)
    up = dirs[..., 1] > 0.5
    got, want = room_layout.ceiling_distance(room.ceiling, dirs)[up], room_layout.ceiling_distance(planes, dirs)[up]
    assert np.median(np.abs(got - want) / want) < 0.03


def test_a_noisy_flat_ceiling_stays_flat():
    """The ridge search must not read noise or a few stray edge points (a lamp, a curtain rail) as a vault."""
    rng = np.random.default_rng(5)
    angle = np.linspace(-np.pi, np.pi, 512, endpoint=False)
    r = rng.uniform(1.5, 4.0, 512)
    y = 0.8 + rng.normal(0.0, 0.01, 512)
    y[rng.choice(512, 40, replace=False)] += rng.uniform(0.1, 0.6, 40)
    planes, kind, _ = room_layout.fit_ceiling(np.stack([r * np.sin(angle), y, -r * np.cos(angle)], axis=1))
    assert kind == "flat" and abs(planes[0, 0] - 0.8) < 0.01


def test_a_sloped_ceiling_over_walls_read_too_near_stays_one_plane():
    """The procedural bedroom's case (a 13 degree slope over six walls, furniture along the high side): where
    the furniture hides the floor line the wall is read at its front, the ceiling edge there too low, and
    those points lie on a plane falling away from the camera: with the edge rising beyond them, a ridge
    explains more of the edge than flat does (9275395 read a vault of 15 and 13 degrees; the fit before it,
    from a flat start, read flat). The best single plane, searched, explains more still: one plane."""
    polygon = rotate(np.array([[-2.3, -2.0], [1.3, -2.0], [2.0, -0.6], [2.0, 1.5], [0.2, 1.8], [-2.3, 1.2]]), 19.0)
    uphill = rotate(np.array([[-1.0, 0.0]]), 19.0)[0]
    pitch = np.tan(np.radians(13.0))
    _, ceiling_lat, r = edges(polygon, np.array([[0.7, pitch * uphill[0], pitch * uphill[1]]]), 1.0, 720)
    d = room_layout.column_directions(720)
    front = 0.4 * 2.3 / np.maximum(d @ uphill, 1e-9)  # the furniture's front, 40 % of the way to the high wall
    read = np.where((d @ uphill > np.cos(np.radians(60.0))) & (front < r), front, r)
    assert 0.3 < np.mean(read < r) < 0.35  # a third of the edge is read too near
    planes, kind, _ = room_layout.fit_ceiling(np.stack([read * d[:, 0], read * np.tan(ceiling_lat), read * d[:, 1]], axis=1))
    assert kind == "sloped", planes
    assert abs(np.degrees(np.arctan(np.hypot(planes[0, 1], planes[0, 2]))) - 13.0) < 0.5
    assert np.degrees(np.arccos(planes[0, 1:] @ uphill / np.hypot(planes[0, 1], planes[0, 2]))) < 2.0


def test_weak_cue_falls_back_in_words():
    polygon = ROOMS["rectangle"]
    floor_lat, _, _ = edges(polygon, np.array([[1.2, 0.0, 0.0]]), 1.3, 360)
    room = room_layout.estimate_room(floor_lat, np.full(360, np.nan), room_height=2.7, default_height=1.6)
    assert room.camera_height == 1.6
    notes = " ".join(c.get("note", "") for c in room.cues)
    assert "ceiling edge" in notes and "1.6 m" in notes
    assert room.cues[-1] == {"decided": "default", "camera_height": 1.6}


def test_given_height_wins():
    floor_lat, ceiling_lat, _ = edges(ROOMS["slanted"], np.array([[1.2, 0.0, 0.0]]), 1.0, 360)
    room = room_layout.estimate_room(floor_lat, ceiling_lat, room_height=2.7, default_height=1.6, given_height=1.7)
    assert room.camera_height == 1.7 and room.cues[-1]["decided"] == "given"


def test_layout_depth_is_the_room():
    polygon = rotate(ROOMS["l_shape"], 40.0)
    planes = np.array([[1.5, 0.0, 0.0]])
    floor_lat, ceiling_lat, truth = edges(polygon, planes, 1.3, 512)
    room = room_layout.estimate_room(floor_lat, ceiling_lat, room_height=2.8, default_height=1.6)
    dirs = erp_pixel_directions(512, 256)
    depth, surfaces = room_layout.layout_depth(room, dirs)
    horizontal = np.hypot(dirs[..., 0], dirs[..., 2])
    exact = np.minimum.reduce([np.where(dirs[..., 1] < 0, 1.3 / np.maximum(-dirs[..., 1], 1e-9), np.inf),
                               np.where(dirs[..., 1] > 0, 1.5 / np.maximum(dirs[..., 1], 1e-9), np.inf), truth[None, :] / horizontal])
    assert np.median(np.abs(depth - exact) / exact) < 0.01
    assert set(np.unique(surfaces)) >= {0, 1, 2}


@pytest.mark.parametrize("lift", [-0.5, 0.3])
def test_rendered_room_at_another_camera_height(lift):
    """A ray-cast room seen from 1.1 m and 1.9 m: the measured height follows the camera (with the
    room's true height as the prior, the ratio alone is tested), where the old fixed 1.6 m did not."""
    from strata.backends.procedural.layout import build_scene
    from strata.backends.procedural.render import render_erp
    from strata.eval.layered import depth_metrics

    from strata.backends.procedural.render import Camera, render

    for seed in range(7, 40):  # a flat-ceilinged room: its height is then one number
        desc = build_scene("a cozy living room with a sofa, a coffee table and a lamp", seed)
        if (getattr(desc, "layout", None) or {}).get("ceiling", "flat") == "flat":
            break
    above = float(render(desc, Camera(position=(0.0, lift, 0.0), pitch=90.0, fov_y=1.0), 1, 1, erp=False, supersample=1).depth[0, 0])
    room_height = above + desc.camera_height + lift
    true_height = desc.camera_height + lift
    r = render_erp(desc, 384, 2, position=(0.0, lift, 0.0))
    measured = estimate_prior_depth(r.rgb, PriorParams(default_room_height=room_height, door_cue=False))
    assert abs(measured.camera_height - true_height) / true_height < 0.05, (measured.camera_height, true_height, measured.cues)
    fixed = estimate_prior_depth(r.rgb, PriorParams(camera_height=1.6, walls="box"))
    assert depth_metrics(measured.depth, r.depth)["absrel"] < depth_metrics(fixed.depth, r.depth)["absrel"] - 0.05


def test_the_prompt_camera_words_set_the_default_where_the_image_measures_none():
    """Outdoors nothing measures the camera height: "from a balcony" in the prompt (the generator
    obeys the same words) sets the default, and the cue says so."""
    from strata.backends.procedural.layout import CAMERA_RANGES, build_scene
    from strata.backends.procedural.render import render_erp
    from strata.eval.layered import depth_metrics
    from strata.pipeline.build import BuildConfig, with_prompt_camera

    prompt = "a beach with palms seen from a balcony"
    config = with_prompt_camera(BuildConfig(), prompt)
    prior = config.layered.depth.prior
    assert prior.default_camera_height == sum(CAMERA_RANGES["elevated"]) / 2
    assert "from a balcony" in prior.default_camera_source
    assert with_prompt_camera(BuildConfig(), "a beach with palms").layered.depth.prior.default_camera_height == 1.6
    desc = build_scene(prompt, 3)
    assert desc.camera_height > 3.4
    r = render_erp(desc, 256, 1)
    hinted = estimate_prior_depth(r.rgb, prior)
    default = next(c for c in hinted.cues if c.get("cue") == "default")
    assert not hinted.indoor and hinted.cues[-1]["decided"] == "prompt" and "from a balcony" in default["note"]
    plain = estimate_prior_depth(r.rgb, PriorParams())
    assert depth_metrics(hinted.depth, r.depth)["absrel"] < depth_metrics(plain.depth, r.depth)["absrel"]


PANORAMAS = Path(__file__).resolve().parents[2] / "shared" / "panoramas"
KNOWN_MISREAD: dict[str, str] = {}  # name -> why, for a photo the prior is known to misread (at this test's 512 px)


@pytest.mark.parametrize("name", sorted(p.name for p in PANORAMAS.glob("*") if p.suffix in (".png", ".jpg")
                                        and p.name.split("-")[0] in ("indoor", "outdoor")) if PANORAMAS.is_dir() else [])
def test_real_photos_are_read_as_rooms_or_outdoors(name):
    if name in KNOWN_MISREAD:
        pytest.xfail(KNOWN_MISREAD[name])
    from PIL import Image

    with Image.open(PANORAMAS / name) as im:
        rgb = np.asarray(im.convert("RGB").resize((512, 256), Image.Resampling.BILINEAR))
    prior = estimate_prior_depth(rgb, PriorParams())
    assert prior.indoor == name.startswith("indoor"), prior.cues
    if prior.indoor:
        assert 0.8 <= prior.camera_height <= 3.0
        # nothing in a room one photographs stands at the camera (the master bedroom's misread walls did: 6 cm)
        assert np.percentile(prior.depth, 1) >= 0.3, prior.cues


def test_wall_assignment_is_the_minimum_cost_labelling():
    """The dynamic programme against brute force over every labelling of a small panorama."""
    import itertools

    rng = np.random.default_rng(3)
    w, n = 7, 3
    lines = np.array([[1.0, 0.0, 2.0], [0.0, 1.0, 1.5], [-0.7, 0.7, 2.5]])
    for trial in range(4):
        lines[:, :2] = rng.normal(size=(n, 2))
        lines[:, :2] /= np.linalg.norm(lines[:, :2], axis=1, keepdims=True)
        dist = np.where(rng.random((w, n)) < 0.15, np.inf, rng.uniform(1.0, 4.0, (w, n)))
        floor_r = np.where(rng.random(w) < 0.3, np.nan, rng.uniform(1.0, 4.0, w))
        ceiling_tan = np.where(rng.random(w) < 0.3, np.nan, rng.uniform(0.2, 1.0, w))
        planes = np.array([[1.1, 0.0, 0.0]])
        labels = room_layout.assign_walls(dist, floor_r, ceiling_tan, planes)
        unary, pair = room_layout.wall_costs(dist, floor_r, ceiling_tan, planes)

        def cost(lab):
            return sum(unary[c, lab[c]] for c in range(w)) + sum(pair[c, lab[c], lab[c - 1]] for c in range(1, w))

        best = min(itertools.product(range(n), repeat=w), key=cost)
        assert np.isclose(cost(labels), cost(best)), (trial, labels, best)


def test_floor_and_ceiling_read_as_caps_round_the_poles_are_no_room():
    """A patterned carpet and an unevenly lit ceiling can leave only small caps round the nadir and the
    zenith as floor and ceiling: walls placed from their edges would stand centimetres from the camera
    (the master-bedroom photo's walls stood a median 0.44 m away, some 6 cm). Such a layout is
    misread and says so."""
    rng = np.random.default_rng(5)
    w = 720
    floor_lat = -np.radians(rng.uniform(72.0, 88.0, w))
    ceiling_lat = np.radians(rng.uniform(70.0, 86.0, w))
    room = room_layout.estimate_room(floor_lat, ceiling_lat, room_height=2.7, default_height=1.6)
    assert room is None or (room.misread_size and not room.plausible)
    if room is not None:
        assert any(c.get("cue") == "room size" for c in room.cues) and "decided" in room.cues[-1]
    # a real room at the same camera is not
    floor_lat, ceiling_lat, _ = edges(ROOMS["rectangle"], np.array([[1.2, 0.0, 0.0]]), 1.6, w)
    real = room_layout.estimate_room(floor_lat, ceiling_lat, room_height=2.8, default_height=1.6)
    assert not real.misread_size and real.plausible


@pytest.mark.parametrize("name", sorted(p.name for p in PANORAMAS.glob("indoor-*")
                                        if p.suffix in (".png", ".jpg") and p.name not in KNOWN_MISREAD) if PANORAMAS.is_dir() else [])
def test_real_rooms_stand_away_from_the_camera_at_1024(name):
    """At 1024 px the master bedroom's carpet and ceiling read as small caps, and its walls stood 6 cm from
    the camera (holes at the capture point where SPZ's position steps outgrew the pixels)."""
    from PIL import Image

    with Image.open(PANORAMAS / name) as im:
        rgb = np.asarray(im.convert("RGB").resize((1024, 512), Image.Resampling.BOX))
    prior = estimate_prior_depth(rgb, PriorParams())
    assert prior.indoor, prior.cues
    assert np.percentile(prior.depth, 1) >= 0.3, prior.cues
