"""What the capture point cannot see of a keyframe's holes merges into blocks where it is flat and planar
(``strata.ops.keyframes.hidden_blocks``, the lift's quadtree tests seen from the keyframe): fewer Gaussians,
the same picture; texture, depth edges and the pixels outside the mask stay one Gaussian a pixel."""

from __future__ import annotations

import numpy as np

from strata.ops import keyframes as kf
from strata.ops import raster_fast as rf

SIZE = 64
EDGE = 35  # the wall's step in depth: between columns 34 and 35, inside a 2-pixel block


def _wall(depth_right: float = 3.0, texture: float = 0.0):
    """A keyframe 1 m off the capture point looking at a wall 3 m away (its right half at ``depth_right``)."""
    cam = rf.RasterCamera.from_fov(kf.look_rotation(0.0, 0.0), np.array([0.5, 0.0, 0.0]), 90.0, SIZE, SIZE)
    rays = kf.pixel_rays(cam)
    z = np.where(np.arange(SIZE)[None, :] < EDGE, 3.0, depth_right) * np.ones((SIZE, 1))
    radial = z / -rays[..., 2]  # a fronto-parallel wall at view depth z
    rng = np.random.default_rng(0)
    colors = np.clip(np.array([0.55, 0.5, 0.4]) + texture * rng.standard_normal((SIZE, SIZE, 3)), 0, 1)
    return cam, radial, colors


def _render(cam, pos, scales, quats, colors):
    return rf.render(rf.GaussianParams.from_linear(pos, scales, quats, colors, np.full(len(pos), 0.99)), cam)


def _all_gaussians(cam, radial, colors, mask, **kw):
    bpos, bsc, bq, bcol, merged = kf.hidden_blocks(cam, radial, colors, mask, **kw)
    rows, cols = np.nonzero(mask & ~merged)
    pos, sc, q = kf.surface_gaussians(cam, radial, rows, cols)
    return (np.concatenate([bpos, pos]), np.concatenate([bsc, sc]), np.concatenate([bq, q]),
            np.concatenate([bcol, colors[rows, cols]]), merged)


def test_a_flat_wall_merges_and_looks_the_same():
    cam, radial, colors = _wall()
    mask = np.ones((SIZE, SIZE), bool)
    pos, sc, q, col, merged = _all_gaussians(cam, radial, colors, mask, color_tol=3.0, plane_tol=0.004, max_level=3)
    assert merged.mean() > 0.9 and len(pos) < 0.1 * SIZE * SIZE
    rows, cols = np.nonzero(mask)
    one = _render(cam, *kf.surface_gaussians(cam, radial, rows, cols), colors[rows, cols])
    blocks = _render(cam, pos, sc, q, col)
    inner = (slice(4, -4), slice(4, -4))  # the view's rim sees past the wall's edge either way
    assert one.alpha[inner].min() > 0.99 and blocks.alpha[inner].min() > 0.97, "no cracks between the blocks"
    shade = lambda out: out.rgb[inner] / out.alpha[inner][..., None]  # noqa: E731 -- the colour, coverage aside
    assert np.abs(shade(blocks) - shade(one)).max() < 2 / 255
    assert np.abs(pos[:, 2] + 3.0).max() < 1e-9 and np.all(sc.min(axis=1) < 0.2 * np.median(sc, axis=1)), "on the wall, thin across it"


def test_texture_depth_edges_and_the_mask_keep_pixels():
    cam, radial, colors = _wall(texture=0.08)
    mask = np.ones((SIZE, SIZE), bool)
    assert kf.hidden_blocks(cam, radial, colors, mask, 3.0, 0.004, 3)[4].mean() < 0.02  # texture: pixels
    cam, radial, colors = _wall(depth_right=4.0)
    merged = kf.hidden_blocks(cam, radial, colors, mask, 3.0, 0.004, 3)[4]
    assert merged.mean() > 0.8
    assert not merged[:, EDGE - 1:EDGE + 1].any(), "no block straddles the depth edge"
    mask[:, : SIZE // 4] = False  # e.g. pixels the capture point sees: never merged
    merged = kf.hidden_blocks(cam, radial, colors, mask, 3.0, 0.004, 3)[4]
    assert not merged[:, : SIZE // 4].any() and merged[:, SIZE // 4 + 8: EDGE - 8].all()
    radial[10:20, 40:50] = np.nan  # no depth: no Gaussian
    merged = kf.hidden_blocks(cam, radial, colors, mask, 3.0, 0.004, 3)[4]
    assert not merged[10:20, 40:50].any()
