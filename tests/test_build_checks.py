"""The build's capture-point checks share the panorama's resampled views between stages (and with the bundle
check where the sizes agree): the figures must be the ones a fresh evaluation of the same scene gives."""

from __future__ import annotations

import numpy as np

from strata.bundle.manifest import read_manifest
from strata.bundle.scene_bundle import load_bundle_splats
from strata.eval.capture import CaptureConfig, capture_fidelity
from strata.pipeline.build import REVERT_DB, BuildConfig, build_scene
from strata.pipeline.keyframes import KeyframeConfig
from strata.pipeline.lift import LiftConfig
from strata.pipeline.panorama import PanoramaConfig, generate_panorama


def test_the_shared_reference_views_give_a_fresh_evaluations_figures(tmp_path):
    prompt = "a kitchen with a fridge and a table"
    rgb = generate_panorama(prompt, 3, PanoramaConfig(width=128)).rgb
    folder = tmp_path / "scene"
    folder.mkdir()
    summary = build_scene(folder, rgb, "scene", prompt, {}, BuildConfig())
    assert {"lift", "capture", "bundle"} <= set(summary["capture"])
    metrics = read_manifest(folder / "scene.json")["metrics"]
    _, stored = load_bundle_splats(folder)
    fresh = capture_fidelity(stored, rgb, CaptureConfig())  # its own reference views, resampled here
    for key in ("psnr", "psnr_min", "ssim", "holes", "lpips", "views", "size"):
        assert metrics[f"capture.bundle.{key}"] == fresh[key], key
    assert np.isfinite(metrics["capture.lift.psnr"]) and metrics["capture.lift.psnr"] > 15


def test_colours_are_solved_again_over_what_the_keyframes_add(tmp_path):
    """The keyframes' Gaussians the capture point sees change what its pixels blend: the build solves the
    colours again over everything, so the stage is kept and the capture point is no worse than after the
    first solve (before, 1024 px real rooms lost 0.5-1.8 dB here and the stage was undone)."""
    prompt = "a cozy living room with a sofa, a coffee table and a lamp"
    rgb = generate_panorama(prompt, 7, PanoramaConfig(width=256)).rgb
    folder = tmp_path / "scene"
    folder.mkdir()
    # the lift's budget off: at 256 px its merges leave this scene's six keyframes no hole to fill (their
    # renders 0 % holes with it and without; without it one picks 0.1 %, ten Gaussians), and the test needs some
    config = BuildConfig(lift=LiftConfig(budget=0.0), keyframes=KeyframeConfig(count=6, method="membrane", size=96, probe_size=32))
    build_scene(folder, rgb, "scene", prompt, {}, config)
    m = read_manifest(folder / "scene.json")["metrics"]
    assert m["keyframes.added"] > 0, "the keyframes must add Gaussians for this test to mean anything"
    assert m["keyframes.reverted"] == 0
    # they cost the capture point (as in every real room at 1024), so they are solved for too: then it is no worse
    assert m["capture_solve_keyframes.psnr_before"] < m["capture.capture.psnr"] - REVERT_DB
    assert m["capture_solve_keyframes.solved"] > m["capture_solve.solved"]  # the new Gaussians the capture point sees are unknowns too
    assert m["capture.keyframes.psnr"] >= m["capture.capture.psnr"]
    assert m["capture.keyframes.gaussians_per_pixel"] > m["capture.capture.gaussians_per_pixel"]


def test_past_1024_px_the_refinement_is_judged_at_the_capture_views_own_size(tmp_path):
    """The stage checks draw at most 256 px views; past 1024 px that is coarser than the panorama, and a coarse
    view point-samples the refinement's sharper Gaussians into aliasing (the granite lake at 2048 lost 0.45 dB
    there and the refinement was undone while its own views gained 2 dB). Then the stage is judged at the
    capture views' own size, before against after, and undone only if that falls."""
    from strata.eval.capture import size_for
    from strata.pipeline.capture import CaptureRefineConfig

    rgb = generate_panorama("a desert with dunes and rocks", 4, PanoramaConfig(width=1280)).rgb
    folder = tmp_path / "scene"
    folder.mkdir()
    config = BuildConfig(keyframes=KeyframeConfig(count=0), refine=CaptureRefineConfig(iterations=1))
    build_scene(folder, rgb, "scene", "a desert", {}, config)
    m = read_manifest(folder / "scene.json")["metrics"]
    assert m["capture.refine.judged_size"] == size_for(1280) == m["capture.bundle.size"] == 320
    undone = m["capture.refine.judged_psnr"] < m["capture.refine.judged_psnr_before"] - REVERT_DB
    assert m.get("capture.refine.reverted", 0) == int(undone)
