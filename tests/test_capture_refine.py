"""The capture refinement holds magnified: fitted on views finer than the panorama it gains at the capture
views' own resolution and loses nothing on the same views magnified (``strata.eval.capture.magnified_fidelity``),
where fitted at the panorama's own resolution it sharpens into a grid that magnification shows; and its
automatic count on the CPU follows the panorama's width."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_capture import _textured_panorama

from strata.eval.capture import CaptureConfig, capture_fidelity, magnified_fidelity
from strata.pipeline.capture import (REFINE_CPU_ITERATIONS, REFINE_CPU_MAX_WIDTH, CaptureRefineConfig, CaptureSolveConfig,
                                    ScenePart, quantised, refine_cameras, refine_parts, refine_splats, solve_colors)


@pytest.fixture(scope="module")
def solved():
    from strata.eval.baseline import lift_erp_pixels

    h, w = 128, 256
    pano = _textured_panorama(h, w, seed=11)
    scene = quantised(lift_erp_pixels(pano, np.full((h, w), 4.0)))
    colors, _ = solve_colors(scene, pano, CaptureSolveConfig())
    return pano, quantised(dataclasses.replace(scene, colors=colors))


def _scores(splats, pano) -> tuple[float, float]:
    s = quantised(splats)
    return capture_fidelity(s, pano, CaptureConfig(lpips=False))["psnr"], magnified_fidelity(s, pano, 3)["psnr"]


def test_the_refinement_gains_at_the_capture_views_and_magnified(solved) -> None:
    pano, scene = solved
    base_1x, base_3x = _scores(scene, pano)
    refined, report = refine_splats(scene, pano, CaptureRefineConfig(), iterations=5, backend="cpu")
    at_1x, at_3x = _scores(refined, pano)
    assert at_1x > base_1x + 0.3, (base_1x, at_1x)
    assert at_3x > base_3x - 0.1, (base_3x, at_3x)
    # fitted at the panorama's own resolution (scale 0.25: a view pixel per ERP pixel) it gains there but loses magnified
    own, _ = refine_splats(scene, pano, dataclasses.replace(CaptureRefineConfig(), scale=0.25), iterations=5, backend="cpu")
    own_1x, own_3x = _scores(own, pano)
    assert own_1x > base_1x and own_3x < base_3x - 0.1, (base_1x, own_1x, base_3x, own_3x)
    assert np.array_equal(refined.positions, scene.positions) and np.array_equal(refined.rotations, scene.rotations)


def test_the_views_are_finer_than_the_panorama_at_every_width() -> None:
    rng = np.random.default_rng(0)
    for width, side in ((512, 192), (1024, 384), (2048, 768)):
        cams = refine_cameras(width, CaptureRefineConfig(), rng)
        assert len(cams) == 6 and all(c.width == c.height == side for c in cams), width


def test_the_automatic_cpu_count_follows_the_width() -> None:
    from strata.pipeline.fit import gsplat_available

    if gsplat_available():
        pytest.skip("the CPU count only applies where gsplat is not")
    auto = CaptureRefineConfig()
    assert auto.resolved(REFINE_CPU_MAX_WIDTH) == (REFINE_CPU_ITERATIONS, "cpu")
    assert auto.resolved(2 * REFINE_CPU_MAX_WIDTH) == (0, "cpu")
    assert CaptureRefineConfig(iterations=4).resolved(2 * REFINE_CPU_MAX_WIDTH) == (4, "cpu")  # --refine N: as asked
    # a count resolved without the width, passed in: past the width an automatic config still gives the parts back untouched
    w = 2 * REFINE_CPU_MAX_WIDTH
    pano = np.full((w // 2, w, 3), 90, np.uint8)
    layer = ScenePart(quantised(dataclasses.replace(_one_splat(), colors=np.full((1, 3), 0.3, np.float32))))
    out, report = refine_parts([layer], pano, auto, iterations=5)
    assert out[0] is layer and report["iterations"] == 0
    out, report = refine_parts([layer], pano, CaptureRefineConfig(iterations=1))
    assert report["iterations"] == 1 and not np.array_equal(out[0].splats.colors, layer.splats.colors)


def _one_splat():
    from strata.bundle.splats import Splats

    return Splats(np.array([[0.0, 0.0, -4.0]]), np.full((1, 3), 0.05), np.array([[0.0, 0.0, 0.0, 1.0]]), np.full((1, 3), 0.5),
                  np.full(1, 0.9))
