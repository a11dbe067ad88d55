"""The keyframe refinement's SDS slot (#19) on a tiny random-weight SD model (no real weights here):
the plumbing -- a gradient on the filled pixels only, carried into the new Gaussians -- not image quality."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("diffusers")
pytestmark = pytest.mark.usefixtures("one_torch_thread")  # conftest: tiny models run on one torch thread


@pytest.fixture(scope="module")
def tiny_sd(tmp_path_factory):
    from strata.backends.diffusion.tiny import build_tiny_inpaint

    return str(build_tiny_inpaint(tmp_path_factory.mktemp("sd") / "inpaint", in_channels=9))


def test_sds_gradient_lands_on_the_mask_only(tiny_sd):
    from strata.backends.diffusion.sds import SdsConfig, SdsGuidance

    guidance = SdsGuidance(SdsConfig(model=tiny_sd, device="cpu", size=64, prompt="a wall"))
    rgb = np.random.default_rng(0).random((48, 48, 3))
    mask = np.zeros((48, 48), bool)
    mask[10:30, 12:40] = True
    g = guidance.grad(rgb, mask)
    assert g.shape == rgb.shape and np.isfinite(g).all()
    assert np.abs(g[mask]).sum() > 0 and np.all(g[~mask] == 0)


def test_refinement_takes_the_guidance(tiny_sd):
    from test_keyframes import CAM_H, room_panorama

    from strata.backends.diffusion.sds import SdsConfig
    from strata.eval.baseline import lift_erp_pixels
    from strata.pipeline.capture import ScenePart
    from strata.pipeline.keyframes import KeyframeConfig, complete_keyframes

    rgb, depth = room_panorama(64)
    splats = lift_erp_pixels(rgb, depth)
    base = dict(count=1, method="membrane", size=32, probe_size=16, iterations=1)
    plain, _ = complete_keyframes([ScenePart(splats)], 1, rgb, depth, CAM_H, None, None, KeyframeConfig(**base))
    sds = SdsConfig(model=tiny_sd, device="cpu", size=64, weight=50.0)
    guided, report = complete_keyframes([ScenePart(splats)], 1, rgb, depth, CAM_H, None, None, KeyframeConfig(**base, sds=sds))
    assert report["refine"]["sds_calls"] >= 1
    a, b = plain[0].splats, guided[0].splats
    assert a.count == b.count > splats.count
    assert np.array_equal(a.colors[:splats.count], b.colors[:splats.count])  # the old Gaussians are never stepped
    assert not np.allclose(a.colors[splats.count:], b.colors[splats.count:])  # the new ones took the SDS gradient
