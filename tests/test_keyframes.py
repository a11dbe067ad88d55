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
from strata.pipeline.keyframes import KeyframeConfig, complete_keyframes, positions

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
    assert np.array_equal(sel, kf.view_cull_reference(params, cam))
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
            was = float((rf.render(before, cam).alpha < kf.FILL_ALPHA).mean())
            now = float((rf.render(after, cam).alpha < kf.FILL_ALPHA).mean())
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
    with pytest.raises(StageError, match="keyframes.probe_rings"):
        KeyframeConfig(probe_rings=-1).validate()
    with pytest.raises(StageError, match="keyframes.stretch_weight"):
        KeyframeConfig(stretch_weight=-0.1).validate()
    rgb, depth = room_panorama(64)
    splats = lift_erp_pixels(rgb, depth)
    for config in (KeyframeConfig(count=0), KeyframeConfig()):  # automatic: off under 512 px
        parts, report = complete_keyframes([ScenePart(splats)], 1, rgb, depth, CAM_H, None, None, config)
        assert parts[0].splats is splats and report["added"] == 0
    every, farthest = positions(depth, None, KeyframeConfig(probe_rings=0)), positions(depth, None, KeyframeConfig())
    assert len(farthest) == KeyframeConfig().paths < len(every)
    for p in farthest:  # the farthest point of its path (the pillar's path stops at 0.5 m)
        same = [q for q in every if np.allclose(q / np.linalg.norm(q), p / np.linalg.norm(p))]
        assert max(np.linalg.norm(q) for q in same) == pytest.approx(np.linalg.norm(p))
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


def _along_rays(points: np.ndarray, long: float, across: float) -> rf.GaussianParams:
    """Gaussians at ``points`` long along the capture point's ray through each (what the capture point saw edge-on)."""
    from scipy.spatial.transform import Rotation

    d = points / np.linalg.norm(points, axis=1, keepdims=True)
    axis = np.cross(np.array([0.0, 0.0, 1.0]), d)
    angle = np.arccos(np.clip(d[:, 2], -1, 1))
    quats = Rotation.from_rotvec(axis / np.linalg.norm(axis, axis=1, keepdims=True) * angle[:, None]).as_quat()
    n = len(points)
    return rf.GaussianParams(points, np.log(np.tile([across, across, long], (n, 1))), quats, np.full((n, 3), 0.5), np.full(n, 4.0))


def test_probe_maps_equal_two_renders(room):
    from strata.ops import keyframe_probe as kp

    _, _, splats = room
    xs, zs = np.meshgrid(np.linspace(-0.3, 0.3, 21), np.linspace(-2.8, -1.6, 13))
    edge_on = _along_rays(np.stack([xs.ravel(), np.full(xs.size, -CAM_H + 0.02), zs.ravel()], 1), 0.15, 0.02)
    base = _params(splats)
    params = rf.GaussianParams(*(np.concatenate([getattr(base, k), getattr(edge_on, k)])
                                 for k in ("means", "log_scales", "quats", "colors", "opacity_logits")))
    scene = kp.ProbeScene.of(params)
    np.testing.assert_allclose(scene.capture_extent, kp.capture_extents_reference(params), rtol=1e-9, atol=1e-15)
    cam = rf.RasterCamera.from_fov(kf.look_rotation(10.0, -30.0), np.array([0.9, 0.0, -0.4]), 90.0, 48, 48)
    shares = {}
    for ratio in (2.0, 50.0):
        holes, stretched = kp.probe_maps(scene, cam, ratio, 0.5)
        ref_holes, ref_stretched = kp.probe_maps_reference(scene, cam, ratio, 0.5)
        assert np.array_equal(holes, ref_holes) and np.array_equal(stretched, ref_stretched)
        shares[ratio] = stretched.mean()
    cams = [rf.RasterCamera.from_fov(kf.look_rotation(yaw, -20.0), np.array([x, 0.0, -0.4]), 90.0, 48, 48)
            for yaw in (0.0, 90.0, 200.0) for x in (0.0, 0.9)]
    many = kp.probe_maps_many(scene, cams, 2.0, 0.5)  # the probes spread over the threads: each one's own maps
    for c, (holes, stretched) in zip(cams, many):
        one_holes, one_stretched = kp.probe_maps(scene, c, 2.0, 0.5)
        assert np.array_equal(holes, one_holes) and np.array_equal(stretched, one_stretched)
    assert any(h.any() for h, _ in many) and any(st.any() for _, st in many)
    flags = kp.stretched_flags(scene, cam, 2.0, 0.5)
    assert flags[base.count:].mean() > 0.5 and flags[:base.count].mean() < 0.01, "edge-on Gaussians are stretched, the lift's are not"
    assert shares[2.0] > 0.002 and shares[50.0] == 0


def test_joint_membrane_equals_one_solve_per_component():
    cam = rf.RasterCamera.from_fov(kf.look_rotation(0.0, 0.0), np.zeros(3), 90.0, 40, 40)
    cos = kf.pixel_rays(cam) @ np.array([0.0, 0.0, -1.0])
    cols = np.arange(40)[None, :] * np.ones((40, 1))
    z = np.where(cols < 12, 1.0, 3.0 + 0.05 * np.arange(40)[:, None])  # a near edge, a sloping far wall
    holes = np.zeros((40, 40), bool)
    holes[5:30, 12:16] = True  # behind the edge
    holes[10:14, 17:20] = True  # one known column from the first: its rim pixel belongs to both
    holes[33:36, 30:34] = True
    holes[2, 25] = True
    depth = np.where(holes, np.nan, z / cos)
    alpha = np.where(holes, 0.0, 1.0)
    planes = kf.layout_planes(1.0, None)
    joint, src_joint = kf.hole_depth(cam, alpha, depth, holes, planes)
    solo, src_solo = kf.hole_depth(cam, alpha, depth, holes, planes, joint=False)
    assert np.array_equal(np.isfinite(joint), np.isfinite(solo)) and np.isfinite(joint[holes]).all()
    np.testing.assert_allclose(joint[holes], solo[holes], rtol=1e-9)
    assert np.array_equal(src_joint, src_solo)


def test_refinement_subset_keeps_the_new_gaussians_gradients(room):
    from strata.ops.keyframe_probe import reaching_new

    _, _, splats = room
    params = _params(splats)
    rng = np.random.default_rng(5)
    m = 60
    new = rf.GaussianParams(rng.uniform([-1.0, -1.4, -2.9], [1.0, 0.5, -2.0], (m, 3)), np.log(rng.uniform(0.01, 0.05, (m, 3))),
                            rng.normal(size=(m, 4)), rng.uniform(0, 1, (m, 3)), rng.normal(1.0, 1.0, m))
    both = rf.GaussianParams(*(np.concatenate([getattr(params, k), getattr(new, k)])
                               for k in ("means", "log_scales", "quats", "colors", "opacity_logits")))
    cam = rf.RasterCamera.from_fov(kf.look_rotation(0.0, -10.0), np.array([0.2, 0.0, -0.3]), 90.0, 64, 64)
    index, mask = reaching_new(both, params.count, cam, grow=0.0)
    assert len(index) < params.count and 0 < mask.mean() < 1
    target = rng.uniform(0, 1, (64, 64, 3))
    full = rf.render(both, cam)
    part = rf.render(kf.subset(both, index), cam)
    np.testing.assert_allclose(part.rgb[mask], full.rgb[mask], atol=1e-12)
    g_full = rf.render_backward(full, np.where(mask[..., None], full.rgb - target, 0.0))
    g_part = rf.render_backward(part, np.where(mask[..., None], part.rgb - target, 0.0))
    g_all = rf.render_backward(full, full.rgb - target)
    for key in ("colors", "log_scales", "opacity_logits"):
        want = getattr(g_all, key)[params.count:]
        assert np.abs(want).max() > 0
        np.testing.assert_allclose(getattr(g_part, key)[-m:], want, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(getattr(g_full, key)[params.count:], want, rtol=1e-9, atol=1e-12)
