"""The sky's quadtree blocks overlap enough that a flat sky drawn from the capture point is flat: at
the pixel Gaussians' overlap (0.6 of a side) four blocks leave part of the view uncovered at their
shared corner, a cellular pattern across every sky."""

from __future__ import annotations

import numpy as np
import pytest

from strata.bundle.splats import Splats
from strata.eval.capture import render_views
from strata.ops import lift
from strata.ops.tangent import TangentView


def _coverage(distance: float) -> np.ndarray:
    h, w = 128, 256
    rgb = np.full((h, w, 3), 180, np.uint8)
    g = lift.quadtree_gaussians(rgb, np.full((h, w), distance), np.ones((h, w), bool), color_tol=3.0, max_level=4)
    assert (g.pixels > 1).mean() > 0.5  # blocks, not single pixels: what this test is about
    splats = Splats(g.positions.astype(np.float32), g.scales.astype(np.float32), g.rotations.astype(np.float32),
                    g.colors.astype(np.float32), np.full(len(g.positions), 0.99, np.float32))
    (_, alpha), = render_views(splats, [TangentView(30.0, 10.0, 60.0)], 96)
    return alpha


def test_a_flat_sky_is_covered_without_a_cellular_pattern(monkeypatch):
    sky = _coverage(1500.0)
    assert sky.min() > 0.97 and sky.max() - sky.min() < 0.03
    monkeypatch.setattr(lift, "SKY_BLOCK_SIGMA", lift.BLOCK_SIGMA)  # the pixels' overlap: the pattern this guards against
    tight = _coverage(1500.0)
    assert tight.min() < sky.min() - 0.02


def test_blocks_nearer_than_the_sky_keep_the_pixels_overlap():
    near = lift.quadtree_gaussians(np.full((64, 128, 3), 90, np.uint8), np.full((64, 128), 20.0), np.ones((64, 128), bool),
                                   color_tol=3.0, max_level=3)
    far = lift.quadtree_gaussians(np.full((64, 128, 3), 90, np.uint8), np.full((64, 128), 1500.0), np.ones((64, 128), bool),
                                  color_tol=3.0, max_level=3)
    # the same blocks at 75 x the distance: the sky's are wider by SKY_BLOCK_SIGMA / BLOCK_SIGMA
    ratio = (far.scales[:, :2].max(1) / 75.0) / near.scales[:, :2].max(1)
    assert np.median(ratio) == pytest.approx(lift.SKY_BLOCK_SIGMA / lift.BLOCK_SIGMA, rel=1e-3)
