"""`strata generate --backend diffusion`: the models file, what is missing, and Stage I on tiny models."""

import json

import pytest
from PIL import Image

from strata.backends.diffusion.tiny import build_tiny_stage1
from strata.cli import main

TINY = {"device": "cpu", "grid_size": 64, "cross_line": 2, "noise_cells": 4, "anchor_steps": 2, "view_size": 64,
        "inpaint_steps": 2, "erp_steps": 2, "window": 8, "stride": 4, "decode_tile": 4, "decode_stride": 2}


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return build_tiny_stage1(tmp_path_factory.mktemp("cli-models"))


def test_without_weights_it_says_what_is_missing(tmp_path, capsys):
    assert main(["generate", "--backend", "diffusion", "--prompt", "a room", "--out", str(tmp_path / "s")]) == 2
    assert "panorama.diffusion.anchor_model: not set" in capsys.readouterr().err
    models = tmp_path / "models.json"
    models.write_text(json.dumps({"panorama": {"anchor_model": str(tmp_path / "sdxl")}}))
    assert main(["generate", "--backend", "diffusion", "--models", str(models), "--prompt", "a room", "--out", str(tmp_path / "s")]) == 2
    assert f"panorama.diffusion.anchor_model: weights not found: '{tmp_path / 'sdxl'}'" in capsys.readouterr().err
    models.write_text(json.dumps({"panorama": {"anchor_modle": "x"}}))
    assert main(["generate", "--backend", "diffusion", "--models", str(models), "--prompt", "a", "--out", str(tmp_path / "s")]) == 2
    assert "models.panorama.anchor_modle: unknown field" in capsys.readouterr().err
    models.write_text(json.dumps({"panorama": {"grid_size": "big"}}))
    assert main(["generate", "--backend", "diffusion", "--models", str(models), "--prompt", "a", "--out", str(tmp_path / "s")]) == 2
    assert "models.panorama.grid_size: expected int" in capsys.readouterr().err
    assert not (tmp_path / "s" / "panorama.png").exists()


def test_stage1_panorama_from_the_models_file(models, tmp_path, capsys):
    file = tmp_path / "models.json"
    file.write_text(json.dumps({"panorama": {**models, **TINY}}))
    out = tmp_path / "scene"
    assert main(["generate", "--backend", "diffusion", "--models", str(file), "--prompt", "a forest", "--width", "128",
                 "--seed", "3", "--out", str(out), "--panorama-only"]) == 0
    assert "diffusion panorama 128x64" in capsys.readouterr().out
    with Image.open(out / "panorama.png") as im:
        assert im.size == (128, 64)
    with Image.open(out / "anchors.png") as im:
        assert im.size == (64, 64)
    meta = json.loads((out / "panorama.json").read_text())
    assert meta["backend"] == "diffusion" and meta["prompt"] == "a forest" and meta["seed"] == 3
    assert set(meta["stages"]) == {"anchors", "horizon", "polar"} and meta["coverage"]["polar"] == 1.0
    assert meta["seam"]["polar"]["colour_interior"] > 0
    assert not (out / "ground_truth").exists()  # no ground truth from a diffusion model
