"""The keyframe stage (#19): disocclusions filled where a walker sees holes, behind what the view shows,
hidden from the capture point; the fast cull against rendering everything."""

from __future__ import annotations

import numpy as np
import pytest

from strata.eval.baseline import lift_erp_pixels
from strata.eval.capture import CaptureConfig, capture_fidelity
from strata.ops import keyframes as kf
from strata.ops import raster_fast as rf
from strata.ops.erp import erp_pixel_directions
from strata.pipeline.capture import ScenePart
from strata.pipeline.errors import StageError
from strata.pipeline.keyframes import KeyframeConfig, complete_keyframes

HALF = 3.0  # the room's walls at |x|, |z| = 3 m
CAM_H = 1.5  # floor at y = -1.5, ceiling at +1.5
PILLAR = (np.array([-0.3, -CAM_H, -1.5]), np.array([0.3, CAM_H, -1.0]))  # a pillar 1 m in front of the camera


def _slab(o: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    near = np.nanmax(np.minimum(t1, t2), axis=-1)
    far = np.nanmin(np.maximum(t1, t2), axis=-1)
    return np.where((far >= near) & (far > 0), np.maximum(near, 0), np.inf)


def room_panorama(width: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """A box room with a pillar, seen from its centre: (rgb uint8, radial depth) ERP, analytic."""
    d = erp_pixel_directions(width, width // 2)
    bounds = np.array([HALF, CAM_H, HALF])
    with np.errstate(divide="ignore"):
        t_room = np.min(np.where(np.abs(d) > 1e-9, bounds / np.abs(d), np.inf), axis=-1)
    t_pillar = _slab(np.zeros(3), d, *PILLAR)
    depth = np.minimum(t_room, t_pillar)
    p = d * depth[..., None]
    checker = ((np.floor(p[..., 0] * 2) + np.floor(p[..., 2] * 2)) % 2)[..., None]
    floor = np.array([90, 90, 100]) + 60 * checker
    wall = np.array([200, 180, 150]) - 30 * (np.floor(p[..., 1] * 2) % 2)[..., None]
    rgb = np.where((p[..., 1] < -CAM_H + 1e-3)[..., None], floor, wall)
    rgb = np.where((t_pillar <= t_room)[..., None], np.array([190, 40, 40]), rgb)
    return rgb.astype(np.uint8), depth.astype(np.float32)


@pytest.fixture(scope="module")
def room():
    rgb, depth = room_panorama()
    return rgb, depth, lift_erp_pixels(rgb, depth)


def _params(s):
    return rf.GaussianParams.from_linear(s.positions, np.maximum(s.scales, 1e-9), s.rotations, s.colors, s.alphas)


def test_cull_renders_what_everything_renders(room):
    _, _, splats = room
    params = _params(splats)
    cam = rf.RasterCamera.from_fov(kf.look_rotation(30.0, -20.0), np.array([0.8, 0.0, 0.4]), 90.0, 48, 48)
    sel = kf.view_cull(params, cam)
    assert 0 < len(sel) < params.count
    full, part = rf.render(params, cam), rf.render(kf.subset(params, sel), cam)
    np.testing.assert_allclose(part.rgb, full.rgb, atol=1e-6)
    np.testing.assert_allclose(part.alpha, full.alpha, atol=1e-6)


def test_hole_depth_takes_the_far_side_and_never_comes_forward():
    cam = rf.RasterCamera.from_fov(kf.look_rotation(0.0, 0.0), np.zeros(3), 90.0, 32, 32)
    cos = kf.pixel_rays(cam) @ np.array([0.0, 0.0, -1.0])
    z = np.where(np.arange(32)[None, :] < 14, 1.0, 3.0) * np.ones((32, 1))  # an edge at z 1 m, a wall at z 3 m
    holes = np.zeros((32, 32), bool)
    holes[:, 14:19] = True
    alpha = np.where(holes, 0.0, 1.0)
    depth = np.where(holes, np.nan, z / cos)
    alpha[5, 16], depth[5, 16] = 0.4, 5.0 / cos[5, 16]  # partial coverage farther than the wall
    radial, source = kf.hole_depth(cam, alpha, depth, holes, planes=[])
    view_z = radial * cos
    rows = np.arange(32) != 5
    assert np.all(np.abs(view_z[rows][:, 14:19] - 3.0) < 0.03), "the hole takes the wall behind the edge, not the edge"
    assert view_z[5, 16] >= 5.0 - 1e-9, "never in front of what the view shows"
    assert np.all(source[holes] == 1) and np.all(source[~holes] == 0)
    # a layout plane through the far rim is used exactly
    radial, source = kf.hole_depth(cam, alpha, depth, holes, planes=[(np.array([0.0, 0.0, 1.0]), -3.0, "wall")])
    assert np.all(source[holes] == 2)
    assert np.all(np.abs((radial * cos)[rows][:, 14:19] - 3.0) < 1e-6)


def test_stage_fills_holes_behind_the_pillar_and_keeps_the_capture_view(room):
    rgb, depth, splats = room
    config = KeyframeConfig(count=3, method="membrane", size=64, probe_size=32, iterations=2)
    parts, report = complete_keyframes([ScenePart(splats)], 1, rgb, depth, CAM_H, None, None, config)
    new = parts[0].splats
    added = new.count - splats.count
    assert added > 0 and report["added"] == added
    assert sum(n for _, _, n in report["layers"]["0"]) == added  # every new Gaussian's keyframe is recorded
    before, after = _params(splats), _params(new)
    for row in report["keyframes"]:
        if row["holes"] > 0.01:
            cam = rf.RasterCamera.from_fov(kf.look_rotation(row["yaw"], row["pitch"]), np.array(row["position"]), 90.0, 64, 64)
            was = float((rf.render(before, cam).alpha < kf.HOLE_ALPHA).mean())
            now = float((rf.render(after, cam).alpha < kf.HOLE_ALPHA).mean())
            assert now < 0.5 * was, f"keyframe {row['keyframe']}: holes {was:.4f} -> {now:.4f}"
    # nothing new in front of what the capture point sees
    behind, on_surface = kf.hidden_from_capture(new.positions[splats.count:], depth)
    assert np.all(behind | on_surface)
    # nothing under the floor; the floor behind the pillar (low, away from the walls) came from the floor plane
    fp = new.positions[splats.count:]
    assert np.all(fp[:, 1] >= -CAM_H - 1e-3)
    low = (fp[:, 1] < -CAM_H + 0.2) & (np.abs(fp[:, [0, 2]]).max(axis=1) < HALF - 0.3)
    assert low.sum() > 50 and np.mean(np.abs(fp[low, 1] + CAM_H) < 0.01) > 0.95
    check = CaptureConfig(lpips=False, max_size=128)
    assert capture_fidelity(new, rgb, check)["psnr"] >= capture_fidelity(splats, rgb, check)["psnr"] - 0.2


def test_stage_off_and_bad_config():
    with pytest.raises(StageError, match="keyframes.count"):
        KeyframeConfig(count=-2).validate()
    with pytest.raises(StageError, match="keyframes.method"):
        KeyframeConfig(method="paint").validate()
    rgb, depth = room_panorama(64)
    splats = lift_erp_pixels(rgb, depth)
    for config in (KeyframeConfig(count=0), KeyframeConfig()):  # automatic: off under 512 px
        parts, report = complete_keyframes([ScenePart(splats)], 1, rgb, depth, CAM_H, None, None, config)
        assert parts[0].splats is splats and report["added"] == 0
    assert KeyframeConfig().resolved(512) == 8 and KeyframeConfig().resolved(256) == 0 and KeyframeConfig(count=3).resolved(64) == 3


def test_mosaic_fill_equals_one_fill_per_view():
    from strata.ops.inpaint import inpaint_view

    rng = np.random.default_rng(3)
    images, masks = [], []
    for k in range(3):
        y, x = np.mgrid[0:40, 0:40]
        im = np.stack([x * 5 + 20 * k, y * 4, (x + y) * 2], -1).clip(0, 255).astype(np.uint8)
        im = (im + rng.integers(0, 6, im.shape)).astype(np.uint8)
        m = np.zeros((40, 40), bool)
        m[8 + 4 * k:16 + 4 * k, 10:22] = True  # interior holes: the membrane sees only their rims
        images.append(im)
        masks.append(m)
    membrane = lambda im, m: inpaint_view(im, m, "membrane")  # noqa: E731
    fast = kf.mosaic_fill(membrane, images, masks)
    for im, m, got in zip(images, masks, fast):
        slow = membrane(im, m)
        assert np.array_equal(got[~m], im[~m])
        assert np.abs(got.astype(int) - slow.astype(int)).max() <= 1
