"""The build's check after a stage that only appends Gaussians (keyframes) draws again only the tiles the new
ones reach: the same pixels as drawing every view whole, and a scene changed in any other way is drawn whole."""

from __future__ import annotations

import numpy as np
import pytest

from strata.bundle.splats import Splats
from strata.eval.capture import CaptureConfig, capture_fidelity, capture_views, render_views
from strata.ops import raster_fast as rf
from strata.pipeline.build import appended_rows, snapshot
from strata.pipeline.capture import ScenePart, merged


def _shell(n: int, seed: int, radius: float = 3.0, size: float = 0.06) -> Splats:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    q = rng.normal(size=(n, 4))
    return Splats((d * radius * rng.uniform(0.9, 1.1, (n, 1))).astype(np.float32), rng.uniform(0.3, 1.0, (n, 3)) * size,
                  (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32), rng.uniform(0, 1, (n, 3)),
                  rng.uniform(0.3, 0.99, n))


def test_a_partial_render_draws_its_tiles_as_a_whole_render_does():
    params = rf.GaussianParams.from_linear(*(getattr(_shell(3000, 1), k) for k in ("positions", "scales", "rotations", "colors", "alphas")))
    cam = rf.RasterCamera.from_fov(np.eye(3), np.zeros(3), 90.0, 70, 53)  # tiles past the image's edge too
    whole = rf.render(params, cam)
    tiles = np.random.default_rng(2).random(5 * 4) < 0.4
    part = rf.render(params, cam, tiles=tiles)
    drawn = np.kron(tiles.reshape(4, 5), np.ones((16, 16), bool))[:53, :70].astype(bool)
    assert drawn.any() and not drawn.all()
    np.testing.assert_array_equal(part.rgb[drawn], whole.rgb[drawn])
    np.testing.assert_array_equal(part.alpha[drawn], whole.alpha[drawn])
    assert not part.alpha[~drawn].any()
    with pytest.raises(ValueError, match="tiles"):
        rf.render(params, cam, tiles=tiles[:-1])


def test_appended_rows_are_redrawn_exactly_where_they_reach():
    layer = Splats.concat([_shell(4000, 3), _shell(300, 9, size=0.4)])  # large ones too: they reach far past their tile
    obj = _shell(300, 4, radius=1.5)
    transform = {"translation": [0.1, 0.0, -0.2], "rotation": [0.0, 0.0, 0.0, 1.0], "scale": 1.0}
    before = [ScenePart(layer), ScenePart(_shell(0, 5)), ScenePart(obj, transform)]
    extra = _shell(40, 6, radius=0.3, size=0.05)  # a small cluster on the floor, in front of the shell
    extra.positions += np.array([0.4, -1.6, -0.5], np.float32)
    after = [ScenePart(Splats.concat([layer, extra])), before[1], ScenePart(obj, dict(transform))]
    added = appended_rows(before, after)
    assert added is not None and added.sum() == 40 and added.shape == (merged(after).count,)
    views, size = capture_views(), 48
    earlier = render_views(merged(before), views, size)
    fast = render_views(merged(after), views, size, since=(earlier, added))
    whole = render_views(merged(after), views, size)
    changed = 0
    for (a_rgb, a_alpha), (b_rgb, b_alpha), (e_rgb, _) in zip(fast, whole, earlier):
        np.testing.assert_array_equal(a_rgb, b_rgb)
        np.testing.assert_array_equal(a_alpha, b_alpha)
        changed += int((b_rgb != e_rgb).any())
    assert 0 < changed < len(views)  # some views gained the new Gaussians, some were reused whole
    ref = [np.zeros((size, size, 3), np.uint8)] * len(views)
    pano = np.zeros((32, 64, 3), np.uint8)
    fresh = capture_fidelity(merged(after), pano, CaptureConfig(size=size, lpips=False), references=ref, keep_renders=True)
    again = capture_fidelity(merged(after), pano, CaptureConfig(size=size, lpips=False), references=ref, since=(earlier, added))
    assert {k: v for k, v in fresh.items() if k != "renders"} == again


def test_anything_but_appending_is_not_taken_as_appended():
    layer, obj = _shell(500, 7), _shell(50, 8)
    t = {"translation": [0.0, 0.0, 0.0], "rotation": [0.0, 0.0, 0.0, 1.0], "scale": 1.0}
    before = [ScenePart(layer), ScenePart(obj, t)]
    recoloured = Splats(layer.positions, layer.scales, layer.rotations, layer.colors * 0.5, layer.alphas)
    assert appended_rows(before, [ScenePart(recoloured), ScenePart(obj, t)]) is None
    assert appended_rows(before, [ScenePart(layer), ScenePart(obj, {**t, "scale": 2.0})]) is None
    assert appended_rows(before, [ScenePart(layer.subset(np.arange(499))), ScenePart(obj, t)]) is None
    assert appended_rows(before, [ScenePart(layer)]) is None
    same = appended_rows(before, [ScenePart(layer), ScenePart(obj, t)])
    assert same is not None and not same.any()
    kept = snapshot(before)  # a stage that changes the arrays in place is seen through the snapshot
    layer.colors[3] += 0.25
    assert appended_rows(kept, before) is None and appended_rows(snapshot(before), before) is not None
