"""`strata generate` writes a complete layered bundle (from a prompt or a user's panorama) that
`strata eval` scores, and `strata layers` rebuilds the stack; bad inputs are clear errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from strata.bundle.manifest import read_manifest
from strata.bundle.scene_bundle import load_bundle_splats


def strata(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "strata.cli", *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen") / "living"
    r = strata("generate", "--prompt", "a cozy living room with a sofa and a lamp", "--seed", "2", "--width", "256", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "Gaussians" in r.stdout
    return out


def test_generate_writes_a_layered_bundle(generated):
    manifest = read_manifest(generated / "scene.json")
    layers = json.loads((generated / "layers" / "layers.json").read_text())
    assert len(manifest["layers"]) == layers["count"] >= 1
    assert manifest["layers"][0]["name"] == "background"
    for layer in manifest["layers"]:
        assert (generated / layer["file"]).is_file() and layer["splat_count"] > 0
    _, splats = load_bundle_splats(generated)
    in_layers = sum(layer["splat_count"] for layer in manifest["layers"])
    in_objects = sum(o["splat_count"] + (o["shadow"]["splat_count"] if o.get("shadow") else 0) for o in manifest["objects"])
    assert splats.count == in_layers + in_objects
    layers = json.loads((generated / "layers" / "layers.json").read_text())["layers"]
    assert in_layers <= 256 * 128 + sum(layer["pixels"] for layer in layers[1:])  # at most one per pixel of each layer


def test_eval_scores_the_generated_bundle(generated):
    r = strata("eval", str(generated), "--json", "--view-size", "64", "--views", "1", "--baseline-width", "256", "--no-sheet")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["bundle"]["centre"]["psnr"] > 18
    # layers fill what the single-layer baseline leaves open a metre away
    assert report["bundle"]["offcentre"]["1.0"]["hole_fraction"] <= report["baseline"]["offcentre"]["1.0"]["hole_fraction"]


def test_generate_from_a_users_panorama_and_score_its_centre_view(generated, tmp_path):
    image = tmp_path / "mine.jpg"
    Image.open(generated / "panorama.png").convert("RGB").save(image, quality=92)
    out = tmp_path / "mine"
    r = strata("generate", "--image", str(image), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert not (out / "ground_truth").exists() and (out / "scene.json").is_file()
    r = strata("eval", str(out), "--json", "--view-size", "64", "--no-sheet")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["offcentre"] is None and "capture point only" in report["note"]
    fidelity = report["input"]
    assert fidelity["views"] == 14 and len(fidelity["per_view"]) == 14  # cube faces + 8 oblique: poles and seam included
    assert fidelity["holes"] < 0.01, "no sector of the sphere comes out empty"
    # the JPEG round trip is the only difference between the input and the scene's own panorama
    assert fidelity["psnr"] > 24 and fidelity["psnr_min"] > 20
    assert fidelity["lpips"] is not None and 0 <= fidelity["lpips"] < 0.5
    manifest = read_manifest(out / "scene.json")
    for stage in ("lift", "capture", "bundle"):  # the build recorded the invariant after every stage it ran
        assert f"capture.{stage}.psnr" in manifest["metrics"], stage
    assert manifest["metrics"]["capture.bundle.psnr"] >= manifest["metrics"]["capture.lift.psnr"] - 0.2


def test_eval_of_a_generated_scene_has_the_input_block(generated):
    r = strata("eval", str(generated), "--json", "--view-size", "64", "--views", "1", "--baseline-width", "256", "--no-sheet")
    report = json.loads(r.stdout)
    assert r.returncode == 0, r.stderr
    assert set(report["input"]) >= {"psnr", "psnr_min", "ssim", "lpips", "views"}
    assert report["input"]["psnr_min"] <= report["input"]["psnr"] and report["input"]["holes"] < 0.01
    zoom = report["input"]["zoom"]  # the same views magnified 3x (the default): sharpness a screen shows
    assert zoom["zoom"] == 3 and zoom["size"] == 3 * report["input"]["size"] and zoom["psnr_min"] <= zoom["psnr"]
    r = strata("eval", str(generated), "--json", "--zoom", "9", "--no-sheet")
    assert r.returncode == 2 and "--zoom" in r.stderr


@pytest.mark.parametrize("args,message", [
    (["--prompt", "x", "--image", "y.png"], "one of them"),
    ([], "one of them"),
    (["--image", "/nonexistent.png"], "--image"),
])
def test_bad_generate_arguments(tmp_path, args, message):
    r = strata("generate", *args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and message in r.stderr
    assert not (tmp_path / "o" / "scene.json").exists()


def test_a_panorama_that_is_not_2_to_1_is_refused(tmp_path):
    image = tmp_path / "square.png"
    Image.fromarray(np.zeros((64, 64, 3), np.uint8)).save(image)
    r = strata("generate", "--image", str(image), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "2:1" in r.stderr
    assert not (tmp_path / "o").exists()


def test_layers_cli_rebuilds_the_stack_with_oracle_ablations(generated):
    r = strata("layers", str(generated), "--oracle", "depth,segment", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["count"] >= 1
    r = strata("layers", str(generated), "--oracle", "weather")
    assert r.returncode == 2 and "weather" in r.stderr
