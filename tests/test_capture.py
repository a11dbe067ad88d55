"""The capture-point invariant: the compositing weights (fast path) against the rasteriser, the colour
solve, completion that the capture point never sees, and every scene type / real panorama built end to
end reproducing its own panorama from the capture point, stage by stage."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from strata.bundle.splats import Splats
from strata.eval.capture import CaptureConfig, capture_fidelity, capture_views
from strata.ops import raster_fast as rf
from strata.ops.lift import FOOTPRINT, erp_points, pixel_gaussians
from strata.ops.rasterize_reference import rasterize
from strata.ops.raster_weights import render_weights
from strata.ops.tangent import TangentView, view_rotation
from strata.pipeline.capture import (CaptureRefineConfig, CaptureSolveConfig, ScenePart, merged, quantised, refine_parts,
                                    refine_splats, solve_colors, solve_parts)
from strata.pipeline.errors import StageError
from strata.pipeline.object_completion import COMPLETIONS, FrontSurface, hidden_from_capture
from strata.pipeline.objects import ObjectConfig

PANORAMAS = Path(__file__).resolve().parents[2] / "shared" / "panoramas"


def _cloud(n: int, seed: int) -> rf.GaussianParams:
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * 0.5 + np.array([0.0, 0.0, -3.0])
    return rf.GaussianParams.from_linear(pos, np.exp(rng.normal(size=(n, 3)) * 0.5 - 3.5), rng.normal(size=(n, 4)),
                                         rng.uniform(size=(n, 3)), rng.uniform(0.1, 0.99, n))


def test_the_weights_reproduce_the_fast_rasteriser_and_the_reference() -> None:
    params = _cloud(2500, 0)
    cam = rf.RasterCamera.from_fov(view_rotation(TangentView(10, -5, 80)), np.array([0.05, 0.0, 0.1]), 80, 71, 53)
    weights, transmittance = render_weights(params, cam)
    fast = rf.render(params, cam)
    assert np.abs((weights @ params.colors).reshape(53, 71, 3) - fast.rgb).max() < 1e-12
    assert np.abs(1 - transmittance - fast.alpha).max() < 1e-12
    ref = rasterize(params.means, np.exp(params.log_scales), params.quats, params.colors, 1 / (1 + np.exp(-params.opacity_logits)),
                    None, cam.rotation, cam.position, 80, 71, 53)
    assert np.abs((weights @ params.colors).reshape(53, 71, 3) - ref.rgb).max() < 1e-6
    # linear in the colours: other colours through the same weights are the rasteriser's answer too
    other = dataclasses.replace(params, colors=np.random.default_rng(1).uniform(size=params.colors.shape))
    assert np.abs((weights @ other.colors).reshape(53, 71, 3) - rf.render(other, cam).rgb).max() < 1e-12


def test_capture_views_rendered_culled_equal_everything_rendered() -> None:
    from strata.eval.capture import render_views
    from strata.ops.tangent import cube_views
    rng = np.random.default_rng(4)
    n = 4000
    pos = rng.normal(size=(n, 3))
    pos = pos / np.linalg.norm(pos, axis=1, keepdims=True) * rng.uniform(1.0, 6.0, (n, 1))  # all around the capture point
    splats = Splats(pos.astype(np.float32), np.exp(rng.normal(-2.5, 0.5, (n, 3))).astype(np.float32),
                    rng.normal(size=(n, 4)).astype(np.float32), rng.uniform(size=(n, 3)).astype(np.float32),
                    rng.uniform(0.2, 0.99, n).astype(np.float32))
    params = rf.GaussianParams.from_linear(splats.positions, splats.scales, splats.rotations, splats.colors, splats.alphas)
    views = cube_views(96.0)
    for view, (img, alpha) in zip(views, render_views(splats, views, 40)):
        full = rf.render(params, rf.RasterCamera.from_fov(view_rotation(view), np.zeros(3), view.fov, 40, 40))
        assert np.abs(img.astype(int) - np.clip(full.rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)).max() <= 1
        assert np.abs(alpha - full.alpha).max() < 1e-6


def test_weights_under_a_floor_are_left_out_and_nothing_else_changes() -> None:
    params = _cloud(2500, 0)
    cam = rf.RasterCamera.from_fov(view_rotation(TangentView(10, -5, 80)), np.array([0.05, 0.0, 0.1]), 80, 71, 53)
    exact, t_exact = render_weights(params, cam)
    pruned, t_pruned = render_weights(params, cam, min_weight=1e-3)
    kept = exact.multiply(exact >= 1e-3).tocsr()
    kept.eliminate_zeros()
    assert pruned.nnz == kept.nnz < exact.nnz
    assert abs(pruned - kept).max() == 0.0  # the same weights, each where it was
    assert np.abs(t_pruned - t_exact).max() < 1e-12  # the transmittance still takes every alpha
    err = np.abs((pruned @ params.colors) - (exact @ params.colors))
    assert err.max() <= np.asarray(abs(exact - kept).sum(axis=1)).max() + 1e-12  # bounded by what was left out


def test_pixel_gaussians_cover_their_pixel_from_the_capture_point_whatever_the_tilt() -> None:
    """A tilted plane's surfels project back to the footprint a camera-facing disc would have."""
    h, w = 32, 64
    rows, cols = np.meshgrid(np.arange(10, 22), np.arange(20, 44), indexing="ij")
    rows, cols = rows.ravel(), cols.ravel()
    from strata.ops.erp import erp_pixel_directions
    dirs = erp_pixel_directions(w, h)
    for normal in (np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, 0.8]), np.array([0.0, 0.7, 0.71])):
        normal = normal / np.linalg.norm(normal)
        depth = 3.0 / np.abs(dirs @ -normal).clip(0.05)  # the plane n . p = -3
        pts = erp_points(depth)
        scales, quats = pixel_gaussians(pts, rows, cols, h, w)
        from scipy.spatial.transform import Rotation
        r = Rotation.from_quat(quats).as_matrix()
        cov = np.einsum("nij,nj,nkj->nik", r, scales**2, r)
        ray = dirs[rows, cols]
        proj = np.eye(3)[None] - ray[:, :, None] * ray[:, None, :]  # onto the plane facing the camera
        image_cov = np.einsum("nij,njk,nlk->nil", proj, cov, proj) / depth[rows, cols][:, None, None] ** 2
        # its two non-zero eigenvalues: the ERP pixel's angular sigmas (FOOTPRINT x pi / H high, 2 pi / W cos(lat) wide)
        ev = np.sort(np.linalg.eigvalsh(image_cov), axis=1)[:, 1:]
        lat = np.pi / 2 - np.pi * (rows + 0.5) / h
        width = np.maximum(2 * np.pi / w * np.cos(lat), np.pi / h)  # never narrower than high (no slivers at the poles)
        want = np.sort(np.stack([(FOOTPRINT * np.pi / h) ** 2 * np.ones_like(lat), (FOOTPRINT * width) ** 2], 1), axis=1)
        tilted = np.abs(ray @ normal) > 0.25  # past GRAZING the Gaussian faces the camera: the same footprint
        assert np.allclose(ev[tilted], want[tilted], rtol=0.05), normal


def _room_panorama(h: int, w: int) -> np.ndarray:
    """Smooth shading (walls lit by a lamp) with sharp-edged things on it: what merged blocks blur."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    base = 150 + 60 * np.cos(2 * np.pi * u / w) * np.sin(np.pi * v / h)
    img = np.stack([base, base * 0.95, base * 0.85], -1)
    for r0, c0, size, colour in ((40, 30, 14, (200, 60, 40)), (70, 150, 20, (40, 90, 200)), (20, 200, 10, (30, 30, 30))):
        img[r0:r0 + size, c0:c0 + size] = colour
    return np.clip(img, 0, 255).astype(np.uint8)


def test_the_colour_solve_sharpens_merged_gaussians() -> None:
    from strata.ops.lift import quadtree_gaussians

    h, w = 128, 256
    pano = _room_panorama(h, w)
    depth = np.full((h, w), 4.0)
    g = quadtree_gaussians(pano, depth, np.ones((h, w), bool), color_tol=3.0)  # flat places merged into blocks
    front = Splats(g.positions, g.scales, g.rotations, g.colors, np.full(len(g.positions), 0.99))
    from strata.eval.baseline import lift_erp_pixels
    hidden = lift_erp_pixels(np.full_like(pano, 255), np.full((h, w), 8.0))  # a white layer behind, seen through the blocks' soft edges
    scene = quantised(Splats(*(np.concatenate([getattr(front, k), getattr(hidden, k)]) for k in ("positions", "scales", "rotations", "colors", "alphas"))))
    before = capture_fidelity(scene, pano, CaptureConfig(lpips=False))
    colors, report = solve_colors(scene, pano, CaptureSolveConfig())
    after = capture_fidelity(dataclasses.replace(scene, colors=colors), pano, CaptureConfig(lpips=False))
    assert after["psnr"] > before["psnr"] + 0.3 and after["psnr_min"] > before["psnr_min"]
    assert report["rms_after"] < report["rms_before"] and report["held_out_rms_after"] < report["held_out_rms_before"]
    assert report["step"] > 0.2
    assert colors.min() >= 0 and colors.max() <= 1


def test_the_colour_solve_never_makes_the_capture_view_worse() -> None:
    """One camera-facing Gaussian per pixel at one depth is already near the best these Gaussians can do; a
    solution that only fits the solve's own views is refused by the held-out views (step 0)."""
    rng = np.random.default_rng(3)
    h, w = 128, 256
    pano = np.clip(rng.normal(128, 60, (h // 4, w // 4, 3)), 0, 255).astype(np.uint8)
    pano = np.asarray(Image.fromarray(pano).resize((w, h), Image.Resampling.BICUBIC))
    from strata.eval.baseline import lift_erp_pixels
    scene = quantised(lift_erp_pixels(pano, np.full((h, w), 4.0)))
    before = capture_fidelity(scene, pano, CaptureConfig(lpips=False))
    colors, report = solve_colors(scene, pano, CaptureSolveConfig())
    after = capture_fidelity(dataclasses.replace(scene, colors=colors), pano, CaptureConfig(lpips=False))
    assert report["held_out_rms_after"] <= report["held_out_rms_before"]
    assert after["psnr"] >= before["psnr"] - 0.1


def test_solve_parts_keeps_objects_in_their_frame() -> None:
    rng = np.random.default_rng(5)
    n = 400
    local = Splats(rng.normal(size=(n, 3)) * 0.2, np.full((n, 3), 0.02), np.tile([0, 0, 0, 1.0], (n, 1)), rng.uniform(size=(n, 3)), np.full(n, 0.9))
    t = {"translation": [0.0, -1.0, -3.0], "rotation": [0.0, 0.38268343, 0.0, 0.92387953], "scale": 1.0}
    pano = np.full((32, 64, 3), 100, np.uint8)
    parts, _ = solve_parts([ScenePart(local, t)], pano, CaptureSolveConfig(iterations=5))
    assert parts[0].transform == t
    assert np.abs(parts[0].splats.positions - local.positions).max() < 1e-3, "geometry as stored (quantised), still local"
    world = merged(parts)
    assert np.abs(world.positions.mean(0) - (np.asarray(t["translation"]) + 0)).max() < 0.1


def _textured_panorama(h: int, w: int, seed: int = 3) -> np.ndarray:
    """Texture at every scale (noise upsampled from a quarter, an eighth and full resolution): what one opaque
    Gaussian per pixel cannot reproduce by its colours alone."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3))
    for k, amp in ((8, 50.0), (4, 35.0), (1, 20.0)):
        noise = rng.normal(0, amp, (h // k, w // k, 3))
        img += np.asarray(Image.fromarray(np.clip(noise + 128, 0, 255).astype(np.uint8)).resize((w, h), Image.Resampling.BICUBIC), np.float64) - 128
    return np.clip(img + 128, 0, 255).astype(np.uint8)


def test_the_capture_refinement_goes_past_the_colour_solve_and_keeps_every_gaussian_on_its_ray() -> None:
    """Colours alone cannot change how much of its pixel each opaque Gaussian covers; with opacities and
    sizes refined too the capture view gets closer than the solve's bound, on views never fitted (the
    evaluation's), through the SPZ round trip; means and rotations are exactly the lifted ones."""
    from strata.eval.baseline import lift_erp_pixels

    h, w = 128, 256
    pano = _textured_panorama(h, w)
    scene = quantised(lift_erp_pixels(pano, np.full((h, w), 4.0)))
    colors, _ = solve_colors(scene, pano, CaptureSolveConfig())
    solved = quantised(dataclasses.replace(scene, colors=colors))
    base = capture_fidelity(solved, pano, CaptureConfig(lpips=False))
    refined, report = refine_splats(solved, pano, CaptureRefineConfig(), iterations=20, backend="cpu")
    after = capture_fidelity(quantised(refined), pano, CaptureConfig(lpips=False))
    # 20 iterations here: 26.93 -> 27.77 dB (2a0156c's rates: 27.34); with the depth order by distance 30.28 -> 32.82
    assert after["psnr"] > base["psnr"] + 0.6, (base["psnr"], after["psnr"])
    assert after["holes"] <= 1e-4  # a pixel or two of the 14 views may fall under alpha 0.5 (here 3e-5)
    assert report["backend"] == "cpu" and report["iterations"] == 20 and report["psnr_last"] > report["psnr_first"]
    assert np.array_equal(refined.positions, solved.positions) and np.array_equal(refined.rotations, solved.rotations)
    assert refined.alphas.min() >= 0.02 - 1e-6 and refined.alphas.max() <= 0.995 + 1e-6
    assert refined.colors.min() >= 0 and refined.colors.max() <= 1


def test_refine_parts_gives_each_object_its_own_in_its_frame() -> None:
    """An object's refined scales are its local ones times the factor its world ones moved by: merged
    back to the world, the parts are the whole scene refined at once."""
    from strata.eval.baseline import lift_erp_pixels

    h, w = 32, 64
    pano = _textured_panorama(h, w, seed=4)
    layer = quantised(lift_erp_pixels(pano, np.full((h, w), 4.0)))
    rng = np.random.default_rng(5)
    n = 200
    local = Splats(rng.normal(size=(n, 3)) * 0.2, np.full((n, 3), 0.03), np.tile([0, 0, 0, 1.0], (n, 1)), rng.uniform(size=(n, 3)), np.full(n, 0.9))
    t = {"translation": [0.0, -1.0, -3.0], "rotation": [0.0, 0.38268343, 0.0, 0.92387953], "scale": 1.5}
    parts = [ScenePart(layer), ScenePart(local, t)]
    out, report = refine_parts(parts, pano, CaptureRefineConfig(), iterations=3)
    assert report["iterations"] == 3 and out[1].transform == t
    whole, _ = refine_splats(merged([ScenePart(quantised(layer)), ScenePart(quantised(local), t)]), pano, CaptureRefineConfig(),
                             iterations=3, backend="cpu")
    back = merged(out)
    # colours at white / black are given back as the SPZ level just past them (stored_past_the_bounds)
    from strata.pipeline.capture import stored_past_the_bounds
    assert np.allclose(back.scales, whole.scales, rtol=1e-4) and np.allclose(back.colors, stored_past_the_bounds(whole.colors), atol=1e-6)
    assert np.allclose(out[1].splats.positions, quantised(local).positions)


def test_the_culled_refinement_step_is_the_full_one() -> None:
    """The CPU refinement renders each view with only the Gaussians that can reach it: the loss and every
    gradient equal those of rendering all of them (the reference)."""
    from strata.eval.baseline import lift_erp_pixels
    from strata.pipeline.capture import cpu_views_grads, refine_cameras

    h, w = 64, 128
    pano = _textured_panorama(h, w, seed=6)
    s = quantised(lift_erp_pixels(pano, np.full((h, w), 4.0)))
    params = rf.GaussianParams.from_linear(s.positions, s.scales, s.rotations, s.colors, np.full(s.count, 0.9))
    cams = refine_cameras(w, CaptureRefineConfig(), np.random.default_rng(2))
    loss_c, g_c = cpu_views_grads(params, cams, pano.astype(np.float32) / 255.0, cull=True)
    loss_f, g_f = cpu_views_grads(params, cams, pano.astype(np.float32) / 255.0, cull=False)
    assert loss_c == pytest.approx(loss_f, rel=1e-9)
    for k in g_f:
        assert np.allclose(g_c[k], g_f[k], rtol=1e-7, atol=1e-12), k
    assert np.abs(g_f["colors"]).sum() > 0
    # the refinement's own groups only (the backward pass without the means' and rotations' chain): the same
    from strata.pipeline.capture import REFINED
    loss_r, g_r = cpu_views_grads(params, cams, pano.astype(np.float32) / 255.0, cull=True, groups=REFINED)
    assert loss_r == loss_c and sorted(g_r) == sorted(REFINED)
    for k in REFINED:
        assert np.array_equal(g_r[k], g_c[k]), k


def test_adam_on_every_row_is_the_row_indexed_step() -> None:
    """The refinement's step (every row through a slice, groups with learning rate 0 skipped: no gradient needed)
    equals the fit's row-indexed step (the reference) over several steps; the frozen groups never move."""
    from strata.pipeline.fit import Adam

    rng = np.random.default_rng(9)
    n = 50
    base = rf.GaussianParams(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 4)), rng.uniform(size=(n, 3)),
                             rng.normal(size=n))
    lrs = {"means": 0.0, "quats": 0.0, "colors": 0.02, "opacity_logits": 0.1, "log_scales": np.linspace(0.01, 0.03, n)}
    a, b = (dataclasses.replace(base, **{k: getattr(base, k).copy() for k in ("means", "log_scales", "quats", "colors", "opacity_logits")})
            for _ in range(2))
    adam_a, adam_b = Adam(a, lrs), Adam(b, lrs)
    for _ in range(4):
        full = {k: rng.normal(size=getattr(base, k).shape) for k in ("means", "log_scales", "quats", "colors", "opacity_logits")}
        adam_a.step(a, full, np.arange(n))
        adam_b.step(b, {k: full[k] for k in ("log_scales", "colors", "opacity_logits")}, None)
    for k in ("log_scales", "colors", "opacity_logits"):
        assert np.allclose(getattr(a, k), getattr(b, k), rtol=1e-12, atol=1e-15), k
        assert not np.allclose(getattr(b, k), getattr(base, k)), k
    assert np.array_equal(b.means, base.means) and np.array_equal(b.quats, base.quats)


@pytest.mark.skipif(not __import__("strata.pipeline.fit", fromlist=["gsplat_available"]).gsplat_available(), reason="needs CUDA and gsplat")
def test_the_gsplat_refinement_step_matches_the_cpu_one() -> None:
    from strata.eval.baseline import lift_erp_pixels
    from strata.pipeline.capture import cpu_views_grads, refine_cameras, view_targets
    from strata.pipeline.fit import gsplat_step, mse

    h, w = 64, 128
    pano = _textured_panorama(h, w, seed=6).astype(np.float32) / 255.0
    s = lift_erp_pixels((pano * 255).astype(np.uint8), np.full((h, w), 4.0))
    params = rf.GaussianParams.from_linear(s.positions, s.scales, s.rotations, s.colors, np.full(s.count, 0.9))
    cam = refine_cameras(w, CaptureRefineConfig(), np.random.default_rng(2))[0]
    loss, grads = cpu_views_grads(params, [cam], pano)
    res = gsplat_step(params, cam, view_targets(pano, cam), 0.0, None, mse)
    assert res.loss == pytest.approx(loss, rel=0.02)
    assert np.corrcoef(res.grads.colors.ravel(), grads["colors"].ravel())[0, 1] > 0.95


def test_the_capture_refinements_automatic_count_and_its_fields() -> None:
    from strata.pipeline.capture import REFINE_CPU_ITERATIONS, REFINE_CPU_MAX_WIDTH
    from strata.pipeline.fit import gsplat_available

    iterations, backend = CaptureRefineConfig().resolved(REFINE_CPU_MAX_WIDTH)
    assert REFINE_CPU_ITERATIONS > 0 and (iterations, backend) == ((300, "gsplat") if gsplat_available() else (REFINE_CPU_ITERATIONS, "cpu"))
    if not gsplat_available():  # past its width the CPU runs none automatically (a count asked for runs at any width)
        assert CaptureRefineConfig().resolved(2 * REFINE_CPU_MAX_WIDTH)[0] == 0
        assert CaptureRefineConfig(iterations=2).resolved(2 * REFINE_CPU_MAX_WIDTH)[0] == 2
    assert CaptureRefineConfig(iterations=0).resolved()[0] == 0 and CaptureRefineConfig(iterations=7).resolved()[0] == 7
    for bad, field in ((dict(iterations=-2), "refine.iterations"), (dict(scale=0.0), "refine.scale"),
                       (dict(lr_opacity=-1.0), "refine.lr_opacity"), (dict(backend="tpu"), "refine.backend")):
        with pytest.raises(StageError, match=field):
            CaptureRefineConfig(**bad).validate()


def test_completion_is_only_kept_where_the_capture_point_cannot_see_it() -> None:
    """The extruded box's back face, sides and top (seen from eye height the extrusion pokes out above
    the front's silhouette) never show at the capture point: the render equals the front alone."""
    h, w = 128, 256
    depth = np.full((h, w), np.inf)
    rows, cols = np.meshgrid(np.arange(70, 90), np.arange(118, 138), indexing="ij")
    depth[rows, cols] = 3.0
    pts = erp_points(np.where(np.isfinite(depth), depth, 1.0))
    scales, quats = pixel_gaussians(pts, rows.ravel(), cols.ravel(), h, w)
    n = rows.size
    front = Splats(pts[rows, cols].reshape(-1, 3), scales, quats, np.full((n, 3), 0.8), np.full(n, 0.99))
    pixels = np.stack([rows.ravel(), cols.ravel()], 1)
    surface = FrontSurface(front, pixels, np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]), h)
    whole = COMPLETIONS["extrude"].complete(surface, ObjectConfig())
    dark = Splats(whole.positions, whole.scales, whole.rotations, np.concatenate([front.colors, np.zeros((whole.count - n, 3))]), whole.alphas)
    kept = hidden_from_capture(dark, n, pixels, depth)
    assert whole.count > kept.count > n, "some of the completion is hidden and stays, the rest goes"
    view = TangentView(0, -20, 60)
    def draw(s):
        return rf.render(rf.GaussianParams.from_linear(s.positions, s.scales, s.rotations, s.colors, s.alphas),
                         rf.RasterCamera.from_fov(view_rotation(view), np.zeros(3), 60, 96, 96)).rgb
    assert np.abs(draw(kept) - draw(front)).max() < 0.02

    from strata.ops.erp import directions_to_erp

    def outside_the_mask(s: Splats) -> int:  # added Gaussians whose ray misses the object's pixels
        u, v = directions_to_erp(s.positions[n:].astype(np.float64), w, h)
        r, c = np.clip(np.floor(v + 0.5).astype(int), 0, h - 1), np.floor(u + 0.5).astype(int) % w
        return int((~np.isfinite(depth[r, c])).sum())
    assert outside_the_mask(whole) > 0, "unfiltered, the extrusion pokes out past the silhouette (the TV's top face)"
    assert outside_the_mask(kept) == 0


def test_the_capture_views_cover_the_sphere() -> None:
    from strata.ops.erp import erp_pixel_directions

    dirs = erp_pixel_directions(64, 32).reshape(-1, 3)
    seen = np.zeros(len(dirs), bool)
    for v in capture_views():
        local = dirs @ view_rotation(v)  # camera coordinates: the view looks down -Z
        seen |= (local[:, 2] < 0) & (np.abs(local[:, 0] / -local[:, 2]) <= 1) & (np.abs(local[:, 1] / -local[:, 2]) <= 1)
    assert seen.all(), "poles and seam included"


SCENES = [("living_room", "a cozy living room with a sofa and a lamp"), ("bedroom", "a bedroom with a bed and a wardrobe"),
          ("kitchen", "a kitchen with a fridge and a table"), ("office", "an office with a desk and a shelf"),
          ("street", "a city street with cars"), ("forest", "a forest with trees and rocks"), ("beach", "a beach with palms"),
          ("mountains", "mountains with pines"), ("desert", "a desert with cacti"), ("snowy_village", "a snowy village with houses")]


def _build(tmp_path: Path, rgb: np.ndarray, prompt: str) -> dict:
    from strata.bundle.manifest import read_manifest
    from strata.pipeline.build import BuildConfig, build_scene
    from strata.pipeline.fit import FitConfig

    folder = tmp_path / "scene"
    folder.mkdir(parents=True)
    Image.fromarray(rgb).save(folder / "panorama.png")
    build_scene(folder, rgb, "scene", prompt, {}, BuildConfig(fit=FitConfig(iterations=6)))
    return read_manifest(folder / "scene.json")["metrics"]


def _assert_invariant(m: dict, floor: float, max_per_pixel: float = 1.2) -> None:
    stages = ("lift", "fit", "capture", "bundle")
    assert all(f"capture.{s}.psnr" in m for s in stages), "every stage is checked"
    assert m["capture.bundle.holes"] < 0.01, "no sector of the sphere comes out empty"
    kept_fit = m["capture.fit.psnr"] if not m.get("capture.fit.reverted") else m["capture.lift.psnr"]
    assert kept_fit >= m["capture.lift.psnr"] - 0.05, "a fit that breaks the invariant is undone"
    kept = kept_fit if m.get("capture.capture.reverted") else m["capture.capture.psnr"]
    assert kept >= kept_fit - 0.1, "a colour solve that breaks the invariant is undone"
    if not m.get("capture.capture.reverted"):  # the solve works on the quantised geometry: the file costs little
        # (only the colours' 8 bits are rounded then, to half a step of 0.0074; with the depth order by distance
        # the solve fits closer and the rounding costs more of it: house stairs at 256 px 35.40 -> 35.10 dB)
        assert m["capture.bundle.psnr"] >= kept - 0.4, "the bundle's quantisation costs little"
    assert m["capture.bundle.psnr"] >= floor and m["capture.bundle.psnr_min"] >= floor - 8
    assert m["capture.bundle.gaussians_per_pixel"] <= max_per_pixel


@pytest.mark.parametrize("kind,prompt", SCENES, ids=[k for k, _ in SCENES])
def test_every_procedural_scene_type_reproduces_its_panorama(tmp_path: Path, kind: str, prompt: str) -> None:
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    result = generate_panorama(prompt, 3, PanoramaConfig(width=256))
    assert result.description.scene_type == kind
    m = _build(tmp_path, result.rgb, prompt)
    _assert_invariant(m, floor=24.0)
    # scene.json says what set the scale: the camera height and the cue that decided it
    assert 0.3 <= m["depth.camera_height"] <= 10 and m["depth.camera_height_from"] in ("floor-ceiling ratio", "door height", "default", "given")


@pytest.mark.parametrize("name", sorted(p.name for p in PANORAMAS.glob("*") if p.suffix in (".png", ".jpg") and ".depth." not in p.name)
                         if PANORAMAS.is_dir() else [])
def test_every_real_panorama_reproduces_itself(tmp_path: Path, name: str) -> None:
    with Image.open(PANORAMAS / name) as im:
        rgb = np.asarray(im.convert("RGB").resize((256, 128), Image.Resampling.BOX))
    # at 256 px an object's hidden sides, sampled at its pixel footprint along its depth, add Gaussians in
    # proportion to its size in metres, not to its pixels: the master bedroom read at its real size (a
    # 14-wall room since 4b08d3d, not a box of walls 0.44 m away) has a 2 m bed and a 3 m canopy, 1.37 per pixel
    _assert_invariant(_build(tmp_path, rgb, name), floor=21.0, max_per_pixel=1.5)


def test_degenerate_panoramas_keep_the_invariant(tmp_path: Path) -> None:
    """A flat grey sphere, a black night sky over a lit ground: nothing comes out empty."""
    flat = np.full((128, 256, 3), 128, np.uint8)
    m = _build(tmp_path / "flat", flat, "flat")
    assert m["capture.bundle.psnr"] > 35 and m["capture.bundle.holes"] < 0.002
    night = np.zeros((128, 256, 3), np.uint8)
    night[80:] = np.linspace(20, 90, 48)[:, None, None].astype(np.uint8)
    night[20:22, ::17] = 255  # stars
    m = _build(tmp_path / "night", night, "night")
    assert m["capture.bundle.holes"] < 0.002, "a dark sky keeps its Gaussians"
    assert m["capture.bundle.psnr"] > 25



def test_white_and_black_are_stored_as_the_levels_past_them() -> None:
    """SPZ rounds a colour of exactly 1.0 to 0.9978 (half a display level dark) and 0.0 to +0.0022; a colour the
    solve holds at a bound is stored as the first level past it, which the clamps show as the bound itself."""
    from strata.pipeline.capture import STORED_BLACK, STORED_WHITE, stored_past_the_bounds

    c = np.array([[1.0, 0.0, 0.5], [1.2, -0.1, 0.999]])
    out = stored_past_the_bounds(c)
    assert np.array_equal(out, [[STORED_WHITE, STORED_BLACK, 0.5], [STORED_WHITE, STORED_BLACK, 0.999]])
    n = len(c)
    s = Splats(np.zeros((n, 3)), np.full((n, 3), 0.01), np.tile([0, 0, 0, 1.0], (n, 1)), out, np.full(n, 0.9))
    stored = quantised(s).colors
    assert np.allclose(stored[:, :2], out[:, :2], atol=1e-6)  # the levels themselves: the round trip keeps them
    assert 1.0 < STORED_WHITE < 1.0 + 0.0075 and -0.0075 < STORED_BLACK < 0.0
    assert np.all(np.clip(stored[:, :2], 0, 1) == [1.0, 0.0])  # shown at the bound
    plain = quantised(dataclasses.replace(s, colors=c.clip(0, 1))).colors
    assert plain[0, 0] < 0.998 and plain[0, 1] > 0.002  # what round-to-nearest would store
