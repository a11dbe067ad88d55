"""Towards the poles an ERP row's pixels crowd together, and ``strata.ops.lift.polar_runs`` merges the single
pixels the quadtree leaves there into runs no wider than a pixel is high: fewer Gaussians, every pixel
still stood for once, nothing merged across a depth edge, and the capture point's polar view as close to
the panorama as with one Gaussian a pixel."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter
from test_lift_backdrop import _splats

from strata.eval.capture import psnr, reference_views, render_views
from strata.ops import lift
from strata.ops.erp import erp_latitudes
from strata.ops.tangent import TangentView


def test_runs_are_no_wider_than_a_pixel_is_high_and_only_towards_the_poles():
    for h in (64, 257, 512):
        w = 2 * h
        k = lift.polar_run_length(h, w)
        lat = np.degrees(np.abs(erp_latitudes(h)))
        width = k * 2 * np.pi / w * np.cos(np.radians(lat))
        assert np.all(width <= lift.MIN_ASPECT * np.pi / h * (1 + 1e-9))
        assert np.all(k[lat < 59.9] == 1) and np.all(k[lat > 60.1] >= 2)
        longer = (k + 1) * 2 * np.pi / w * np.cos(np.radians(lat))
        assert np.all(longer > lift.MIN_ASPECT * np.pi / h)  # as long as allowed
        rows, starts, lens = lift.polar_runs(np.ones((h, w)), np.ones((h, w), bool))
        assert np.all(lens <= k[rows]) and np.all(lens >= 2) and np.all(starts + lens <= w)
        per_row = np.bincount(rows, weights=lens, minlength=h)
        assert np.all(per_row[k > 1] == w)  # every pixel of those rows in a run: none left over at a row's end


def _textured(h: int, w: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3)).astype(np.uint8)


def test_every_pixel_is_stood_for_once_with_fewer_gaussians():
    h, w = 128, 256
    rgb, depth = _textured(h, w), np.full((h, w), 3.0)
    mask = np.ones((h, w), bool)
    mask[5, 10:14] = False  # a hole: its group's other pixels stay single
    bare = lift.quadtree_gaussians(rgb, depth, mask, color_tol=3.0, max_level=3, polar=False)
    runs = lift.quadtree_gaussians(rgb, depth, mask, color_tol=3.0, max_level=3)
    assert bare.pixels.sum() == runs.pixels.sum() == mask.sum()
    k = lift.polar_run_length(h, w)
    expected = (mask / k[:, None]).sum()  # roughly: every row's pixels in runs of its length
    assert abs(len(runs.positions) - expected) < 0.02 * mask.sum()
    assert len(runs.positions) < 0.8 * len(bare.positions)
    lat = np.degrees(np.arcsin(runs.positions[:, 1] / np.linalg.norm(runs.positions, axis=1)))
    assert np.all(np.abs(lat[runs.pixels > 1]) > 59.0)  # runs only towards the poles
    assert np.allclose(np.linalg.norm(runs.positions, axis=1), 3.0, rtol=1e-3)  # on the sphere they came from
    tight = lift.quadtree_gaussians(rgb, depth, mask, color_tol=0.0)  # pixel-tight mode: one a pixel, unchanged
    assert len(tight.positions) == mask.sum()


def test_no_run_crosses_a_depth_edge():
    h, w = 64, 128
    rgb = _textured(h, w)
    depth = np.where(np.arange(w)[None, :] % 2 == 0, 3.0, 3.2) * np.ones((h, 1))  # every other column 7 % farther
    bare = lift.quadtree_gaussians(rgb, depth, np.ones((h, w), bool), color_tol=3.0, max_level=3, polar=False)
    runs = lift.quadtree_gaussians(rgb, depth, np.ones((h, w), bool), color_tol=3.0, max_level=3)
    assert len(runs.positions) == len(bare.positions)


def test_the_zenith_seen_from_the_capture_point_keeps_its_detail():
    h, w = 128, 256
    # texture at the panorama's vertical resolution (a few pixels), the detail a capture view can show
    rgb = np.clip(128 + 60 * gaussian_filter(np.random.default_rng(8).normal(size=(h, w, 3)), (1.5, 1.5, 0)) / 0.19, 0, 255).astype(np.uint8)
    depth, mask = np.full((h, w), 4.0), np.ones((h, w), bool)
    view = TangentView(0.0, 75.0, 60.0)
    ref, = reference_views(rgb, [view], 64)
    scores = []
    for polar in (False, True):
        g = lift.quadtree_gaussians(rgb, depth, mask, color_tol=3.0, max_level=3, polar=polar)
        (img, alpha), = render_views(_splats(g), [view], 64)
        assert alpha.min() > 0.9
        scores.append(psnr(ref, img))
    assert scores[1] > scores[0] - 0.25, scores  # no worse than a Gaussian a pixel (here better: those overlap)


def test_no_block_is_a_sliver_at_the_poles():
    """A square ERP block within ~14.5 degrees of a pole is under a quarter as wide as long (a radial sliver):
    those slivers meeting at the pole made the colour solve ill-posed there (a starburst at the nadir)."""
    h, w = 128, 256
    rgb, depth = np.full((h, w, 3), 120, np.uint8), np.full((h, w), 3.0)
    g = lift.quadtree_gaussians(rgb, depth, np.ones((h, w), bool), color_tol=3.0, max_level=3, polar=False)
    lat = np.degrees(np.abs(np.arcsin(g.positions[:, 1] / np.linalg.norm(g.positions, axis=1))))
    rows_allowed = np.degrees(np.abs(erp_latitudes(h)))[lift.polar_run_length(h, w) <= lift.BLOCK_MAX_RUN].max()
    assert (g.pixels > 1).any() and lat[g.pixels > 1].max() <= rows_allowed
    assert np.all(g.pixels[lat > rows_allowed + 1] == 1)  # beyond: single pixels (here polar=False), else runs


def test_the_owner_map_names_the_one_gaussian_each_pixel_is_stood_for_by():
    """Blocks, runs and single pixels (a smooth wall beside a textured patch, a mask with a hole and ragged
    edges): each masked pixel has exactly one owner, the owners' pixel counts are the Gaussians' ``pixels``,
    and each Gaussian's anchor is one of its own pixels (what objects use to keep their pixels)."""
    h, w = 128, 256
    rgb = np.full((h, w, 3), 120, np.uint8)
    rgb[40:90, 100:180] = _textured(50, 80)
    depth = np.full((h, w), 4.0)
    mask = np.ones((h, w), bool)
    mask[60:70, 20:37] = False
    mask[np.random.default_rng(1).random((h, w)) < 0.02] = False
    for tol in (0.0, 3.0):
        g = lift.quadtree_gaussians(rgb, depth, mask, color_tol=tol)
        n = len(g.positions)
        assert g.owner.shape == (h, w) and np.all((g.owner >= 0) == mask)
        assert np.array_equal(np.bincount(g.owner[mask], minlength=n), g.pixels)
        assert np.array_equal(g.owner[g.anchors[:, 0], g.anchors[:, 1]], np.arange(n))
        if tol == 0:
            assert n == mask.sum()
        else:
            assert n < 0.5 * mask.sum() and g.pixels.max() >= 16  # blocks on the smooth wall
