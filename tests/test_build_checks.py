"""The build's capture-point checks share the panorama's resampled views between stages (and with the bundle
check where the sizes agree): the figures must be the ones a fresh evaluation of the same scene gives."""

from __future__ import annotations

import numpy as np

from strata.bundle.manifest import read_manifest
from strata.bundle.scene_bundle import load_bundle_splats
from strata.eval.capture import CaptureConfig, capture_fidelity
from strata.pipeline.build import BuildConfig, build_scene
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
