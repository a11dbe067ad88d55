"""The lift's Gaussian budget (``strata.ops.lift_merge``): each quad's choice against a one-quad-at-a-time
reference, a budget met where the noise allows it and nothing changed where the lift is within it, every
pixel still stood for once, nothing merged across a depth edge, and the merged Gaussians still covering
their pixels from the capture point."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter
from test_lift_backdrop import _splats

from strata.eval.capture import psnr, reference_views, render_views
from strata.ops import lift, lift_merge
from strata.ops.tangent import TangentView
from strata.pipeline.lift import LiftConfig, lift_layers


def _smooth_texture(h: int, w: int, seed: int = 5, blur: float = 1.2) -> np.ndarray:
    noise = np.random.default_rng(seed).normal(size=(h, w, 3))
    return np.clip(128 + 50 * gaussian_filter(noise, (blur, blur, 0)) / gaussian_filter(noise, (blur, blur, 0)).std(), 0, 255).astype(np.uint8)


def test_quad_choices_match_the_reference():
    h, w = 24, 48
    rng = np.random.default_rng(2)
    rgb = _smooth_texture(h, w)
    depth = np.full((h, w), 3.0)
    depth[:, 17:] = 3.3  # a depth step inside a quad (columns 16 | 17)
    candidate = rng.random((h, w)) > 0.15
    quads = lift_merge.QuadOptions(rgb, depth, candidate)
    for lam in (0.0, 5.0, 60.0, 400.0, 1e6):
        fast = dict(zip(zip(quads.rows.tolist(), quads.cols.tolist()), quads.choose(lam).tolist()))
        slow = lift_merge.quad_choice_reference(rgb, depth, candidate, lam)
        assert fast == slow, lam
    assert lift_merge.quad_choice_reference(rgb, depth, candidate, 1e6)[(0, 16)] in (0, 3, 4, 6)  # the columns, each one surface: never across the step


def test_a_budget_is_met_every_pixel_stood_for_once_and_no_depth_edge_crossed():
    h, w = 64, 128
    rgb = _smooth_texture(h, w, blur=2.0)
    depth = np.where(np.arange(w)[None, :] < 64, 3.0, 3.4) * np.ones((h, 1))
    depth[:, 63:65] = 3.2  # a column each side of the step at its own depth: the quads there cross it
    mask = np.ones((h, w), bool)
    g = lift.quadtree_gaussians(rgb, depth, mask, color_tol=3.0, max_level=3)
    quads = lift_merge.QuadOptions(rgb, depth, lift_merge.mergeable_singles(g, h))
    excess = len(g.positions) // 4
    lam = lift_merge.budget_lambda([quads], excess, cap=1e9)
    merged, saved = lift_merge.apply_merges(g, rgb, depth, quads, quads.choose(lam))
    assert saved >= excess and len(merged.positions) == len(g.positions) - saved
    assert lift_merge.budget_lambda([quads], excess, cap=lam / 2) == lam / 2  # a cap under what the budget needs binds
    assert merged.pixels.sum() == mask.sum() and np.all(merged.owner >= 0)
    counts = np.bincount(merged.owner.ravel(), minlength=len(merged.positions))
    assert np.array_equal(counts, merged.pixels.astype(np.int64))  # each Gaussian stands for exactly its pixels
    for k in np.flatnonzero(merged.pixels > 1):
        rows, cols = np.nonzero(merged.owner == k)
        assert np.ptp(depth[rows, cols]) == 0.0  # one surface
    assert np.allclose(np.linalg.norm(merged.positions, axis=1)[merged.pixels > 1], depth.max(), rtol=0.12)


def test_within_the_budget_the_lift_is_unchanged():
    h, w = 64, 128
    rgb, depth, own = _smooth_texture(h, w), np.full((h, w), 3.0), np.ones((h, w), bool)
    free = lift_layers([rgb], [depth], [own], LiftConfig(budget=0.0))[0]
    loose = lift_layers([rgb], [depth], [own], LiftConfig(budget=5.0))[0]
    for key in ("positions", "scales", "rotations", "colors"):
        assert np.array_equal(getattr(free.splats, key), getattr(loose.splats, key))
    tight = lift_layers([rgb], [depth], [own], LiftConfig(budget=0.3))[0]
    assert tight.splats.count < free.splats.count and tight.report["budget_merged"]["saved"] > 0


def test_merged_texture_still_covers_its_pixels_from_the_capture_point():
    h, w = 128, 256
    rgb = _smooth_texture(h, w, seed=9, blur=2.5)  # texture smooth over a few pixels: cheap pairs exist
    depth, mask = np.full((h, w), 4.0), np.ones((h, w), bool)
    g = lift.quadtree_gaussians(rgb, depth, mask, color_tol=1.0, max_level=3)
    quads = lift_merge.QuadOptions(rgb, depth, lift_merge.mergeable_singles(g, h))
    lam = lift_merge.budget_lambda([quads], len(g.positions) // 3, cap=1e9)
    merged, saved = lift_merge.apply_merges(g, rgb, depth, quads, quads.choose(lam))
    assert saved >= len(g.positions) // 3
    views = [TangentView(0.0, 0.0, 60.0), TangentView(90.0, 30.0, 60.0)]
    refs = reference_views(rgb, views, 64)
    for (img0, a0), (img1, a1), ref in zip(render_views(_splats(g), views, 64), render_views(_splats(merged), views, 64), refs):
        # no cracks between pairs, quads and singles (their edges ~0.6 covered, as a single pixel's; the lift's
        # backdrop lies behind both), and the picture kept, before any colour solve, at a third fewer Gaussians
        assert a1.min() > a0.min() - 0.1 and a1.mean() > a0.mean() - 0.02
        assert psnr(ref, img1) > psnr(ref, img0) - 3.0


def test_free_merges_end_the_bisection_with_a_positive_lambda():
    """Flat colour: every merge costs nothing, so the budget is met at any lambda > 0 and none at 0; the
    bisection must stop (it once halved towards 0 for ever: 1e-3 hi underflowed) at a small positive lambda."""
    h, w = 16, 32
    rgb = np.full((h, w, 3), 120, np.uint8)
    depth = np.full((h, w), 3.0)
    quads = lift_merge.QuadOptions(rgb, depth, np.ones((h, w), bool))
    lam = lift_merge.budget_lambda([quads], 100, cap=6.5)
    assert 0 < lam < 1e-12 and quads.saved(lam) >= 100
