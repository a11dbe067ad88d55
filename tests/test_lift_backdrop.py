"""The backdrop behind the background layer (``strata.ops.lift.backdrop_gaussians``): merged blocks leave
~6-9 % of what lies behind them showing along their edges (a Gaussian's alpha is 0.7 at its block's side),
so a flat wall drawn from the capture point shows the outline of every block against the empty background;
with the backdrop it is the wall's colour. The backdrop must lie behind everything it can reach."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from strata.bundle.splats import Splats
from strata.eval.capture import render_views
from strata.ops import lift
from strata.ops.erp import erp_pixel_directions
from strata.ops.tangent import TangentView


def _splats(g: lift.InitGaussians) -> Splats:
    return Splats(g.positions.astype(np.float32), g.scales.astype(np.float32), g.rotations.astype(np.float32),
                  g.colors.astype(np.float32), np.full(len(g.positions), 0.99, np.float32))


def test_a_flat_wall_of_blocks_renders_flat_with_the_backdrop():
    h, w = 128, 256
    rgb = np.full((h, w, 3), 200, np.uint8)
    depth = np.full((h, w), 3.0)
    mask = np.ones((h, w), bool)
    blocks = lift.quadtree_gaussians(rgb, depth, mask, color_tol=3.0, max_level=4)
    assert blocks.pixels[blocks.pixels >= 16].sum() > 0.5 * mask.sum()  # blocks, not single pixels: what this test is about
    back = lift.backdrop_gaussians(rgb, depth, mask)
    views = [TangentView(30.0, 10.0, 60.0), TangentView(200.0, -35.0, 80.0)]
    without = render_views(_splats(blocks), views, 96)
    with_ = render_views(Splats.concat([_splats(back), _splats(blocks)]), views, 96)
    for (img0, a0), (img1, a1) in zip(without, with_):
        assert img0.min() <= 194  # the outline: the block edges darken towards the black background
        assert img1.min() >= 197 and img1.max() <= 202  # flat
        assert 1 - a1.min() < 0.02 * (1 - a0.min())  # the backdrop closes all but 2 % of what the blocks leave open


def test_the_backdrop_lies_behind_everything_its_tails_reach():
    rng = np.random.default_rng(3)
    h, w = 64, 128
    depth = np.where(rng.random((h, w)) < 0.5, 2.0, 9.0)  # depth edges everywhere
    depth[:, 40:60] = 1500.0  # a strip of sky
    mask = rng.random((h, w)) < 0.9
    rgb = rng.integers(0, 255, (h, w, 3)).astype(np.uint8)
    g = lift.backdrop_gaussians(rgb, depth, mask)
    assert len(g.positions) == len(np.unique((np.nonzero(mask)[0] // lift.BACKDROP_CELL) * w + np.nonzero(mask)[1] // lift.BACKDROP_CELL))
    dist = np.linalg.norm(g.positions, axis=1)
    ray = g.positions / dist[:, None]
    dirs = erp_pixel_directions(w, h)[mask]
    d = depth[mask]
    reach = 3.0 * g.scales[:, :2].max(1) / dist  # radians: the tail's 3 sigma
    angle = np.arccos(np.clip(ray @ dirs.T, -1, 1))  # [backdrop, pixel]
    within = angle <= reach[:, None]
    nearest_behind = np.where(within, dist[:, None] / d[None, :], np.inf).min(1)
    assert nearest_behind.min() >= 1.1 - 1e-9
    assert dist.max() <= lift.BACKDROP_FARTHEST + 1e-6
    # facing the capture point: the thin axis along the ray
    normal = Rotation.from_quat(g.rotations).as_matrix()[:, :, 2]
    assert np.abs((normal * ray).sum(1)).min() > 0.9999
    assert g.colors.min() >= 0 and g.colors.max() <= 1


def test_nothing_in_the_mask_gives_no_backdrop():
    g = lift.backdrop_gaussians(np.zeros((16, 32, 3), np.uint8), np.ones((16, 32)), np.zeros((16, 32), bool))
    assert len(g.positions) == 0


def test_the_backdrop_stands_behind_every_cell_flat_or_textured():
    h, w = 64, 128
    rgb = np.full((h, w, 3), 120, np.uint8)
    rgb[:, 64:] = np.random.default_rng(5).integers(0, 255, (h, 64, 3))  # texture: single pixels only
    depth, mask = np.full((h, w), 4.0), np.ones((h, w), bool)
    g = lift.quadtree_gaussians(rgb, depth, mask, color_tol=3.0, max_level=3, polar=False)
    assert (g.pixels > 1).any() and (g.pixels == 1).sum() >= h * 64  # the flat half merged, the textured one not
    every = lift.backdrop_gaussians(rgb, depth, mask)
    assert len(every.positions) == (h // 8) * (w // 8)
    theta = np.degrees(np.arctan2(every.positions[:, 0], -every.positions[:, 2]))
    assert (theta < 0).sum() == (theta > 0).sum()  # as many behind the textured half as behind the flat one
