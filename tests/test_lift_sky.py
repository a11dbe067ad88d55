"""A flat sky drawn from the capture point is flat: at the pixel Gaussians' overlap (0.6 of a side) four
quadtree blocks leave part of the view uncovered at their shared corner, a cellular pattern across every
sky, unless something lies behind them. The backdrop (``strata.ops.lift.backdrop_gaussians``) does, so the
sky's blocks keep the pixels' overlap (wider ones blurred the photos' clouds)."""

from __future__ import annotations

import numpy as np
import pytest
from test_lift_backdrop import _splats

from strata.bundle.splats import Splats
from strata.eval.capture import render_views
from strata.ops import lift
from strata.ops.tangent import TangentView


def _render(distance: float, backdrop: bool) -> tuple[np.ndarray, np.ndarray]:
    h, w = 128, 256
    rgb = np.full((h, w, 3), 180, np.uint8)
    depth, mask = np.full((h, w), distance), np.ones((h, w), bool)
    g = lift.quadtree_gaussians(rgb, depth, mask, color_tol=3.0, max_level=4)
    assert (g.pixels > 1).mean() > 0.5  # blocks, not single pixels: what this test is about
    splats = _splats(g)
    if backdrop:
        splats = Splats.concat([_splats(lift.backdrop_gaussians(rgb, depth, mask)), splats])
    (img, alpha), = render_views(splats, [TangentView(30.0, 10.0, 60.0)], 96)
    return img, alpha


def test_a_flat_sky_is_flat_with_its_backdrop():
    img, alpha = _render(1500.0, True)
    bare, bare_alpha = _render(1500.0, False)  # the pattern this guards against
    assert bare_alpha.min() < 0.96 and bare.min() < 175
    assert img.min() >= 178 and img.max() <= 181
    assert 1 - alpha.min() < 0.02 * (1 - bare_alpha.min())  # the backdrop closes all but 2 % of what the blocks leave open


def test_blocks_at_any_distance_keep_the_pixels_overlap():
    near = lift.quadtree_gaussians(np.full((64, 128, 3), 90, np.uint8), np.full((64, 128), 20.0), np.ones((64, 128), bool),
                                   color_tol=3.0, max_level=3)
    far = lift.quadtree_gaussians(np.full((64, 128, 3), 90, np.uint8), np.full((64, 128), 1500.0), np.ones((64, 128), bool),
                                  color_tol=3.0, max_level=3)
    ratio = (far.scales[:, :2].max(1) / 75.0) / near.scales[:, :2].max(1)  # the same blocks at 75 x the distance
    assert np.median(ratio) == pytest.approx(1.0, rel=1e-3)
