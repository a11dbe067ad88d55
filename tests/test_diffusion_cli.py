"""`strata generate --backend diffusion`: the models file, what is missing, and Stage I on tiny models."""

import json

import pytest
from PIL import Image

from strata.backends.diffusion.tiny import build_tiny_stage1
from strata.cli import main


pytestmark = pytest.mark.usefixtures("one_torch_thread")  # conftest: tiny models run on one torch thread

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


def test_availability_names_what_is_missing(models, tmp_path):
    from strata.backends.diffusion.availability import diffusion_missing
    from strata.backends.diffusion.stage1 import DiffusionPanoramaConfig

    assert diffusion_missing(DiffusionPanoramaConfig(**models, device="cpu")) == []
    gone = tmp_path / "gone"
    missing = diffusion_missing(DiffusionPanoramaConfig(**{**models, "inpaint_model": str(gone)}, device="cpu"))
    assert len(missing) == 1 and missing[0].startswith("panorama.diffusion.inpaint_model:") and str(gone) in missing[0]
    assert diffusion_missing(None) == ["panorama.diffusion: no weights configured for this server"]


async def test_api_backends_lists_diffusion_as_unavailable_with_the_reason(aiohttp_client, tmp_path):
    from strata.api.app import create_app
    from strata.api.config import ServerConfig

    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    body = await (await client.get("/api/backends")).json()
    assert [b["id"] for b in body["panorama"]] == ["procedural"]  # the form offers only what runs here
    (diffusion,) = body["unavailable"]
    assert diffusion["id"] == "diffusion" and diffusion["missing"] and "panorama.diffusion" in diffusion["missing"][0]
    assert body["cuda"] is False  # CI and this machine have no GPU
    created = await client.post("/api/scenes", json={"prompt": "a room", "backend": "diffusion"})
    assert created.status == 400 and (await created.json())["error"]["field"] == "backend"


def test_gpu_check_skips_cleanly_without_cuda(capsys):
    import runpy
    import sys
    from pathlib import Path

    import torch

    if torch.cuda.is_available():
        pytest.skip("a CUDA machine runs the check itself")
    script = Path(__file__).resolve().parents[1] / "bench" / "gpu_check.py"
    argv = sys.argv
    sys.argv = [str(script), "--tiny"]
    try:
        with pytest.raises(SystemExit) as done:
            runpy.run_path(str(script), run_name="__main__")
    finally:
        sys.argv = argv
    assert done.value.code == 0 and "skipped: no CUDA device" in capsys.readouterr().out


def test_models_file_selects_the_learned_layered_backends(tmp_path):
    from strata.backends.diffusion.models_file import read_models
    from strata.pipeline.models_config import layered_config
    from strata.backends.onnx.session import ModelError

    file = tmp_path / "models.json"
    file.write_text(json.dumps({"depth": {"model": "/m/depth-anything", "device": "cpu"},
                                "segment": {"model": "/m/mask2former", "background_classes": ["wall", "sky"]},
                                "complete": {"model": "/m/sd-inpaint", "steps": 20}}))
    layered = layered_config(read_models(file))
    assert layered.depth.backend == "transformers" and layered.depth.transformers.model == "/m/depth-anything"
    assert layered.segment.backend == "transformers" and layered.segment.background_classes == ("wall", "sky")
    assert layered.complete.method == "diffusion" and layered.complete.diffusion.steps == 20
    assert layered.complete.diffusion.prompt == "empty scene, nothing"
    assert layered_config({}).depth.backend == "geometric"
    file.write_text(json.dumps({"depth": {"modle": "x"}}))
    with pytest.raises(ModelError, match="models.depth.modle: unknown field"):
        layered_config(read_models(file))
    file.write_text(json.dumps({"normals": {}}))
    with pytest.raises(ModelError, match="models.normals: unknown stage"):
        layered_config(read_models(file))


async def test_a_server_with_a_models_file_runs_diffusion_jobs(aiohttp_client, models, tmp_path):
    """`strata serve --models FILE`: the form is offered diffusion, and a job runs Stage I then the layers."""
    import asyncio

    from strata.api.app import create_app
    from strata.api.config import ServerConfig

    config = ServerConfig(data_dir=tmp_path / "data", models={"panorama": {**models, **TINY}})
    client = await aiohttp_client(create_app(config))
    body = await (await client.get("/api/backends")).json()
    assert [b["id"] for b in body["panorama"]] == ["procedural", "diffusion"] and body["unavailable"] == []
    created = await client.post("/api/scenes", json={"prompt": "a forest", "backend": "diffusion", "width": 128, "seed": 3})
    assert created.status == 202, await created.text()
    ids = await created.json()
    for _ in range(600):
        job = await (await client.get(f"/api/jobs/{ids['job_id']}")).json()
        if job["status"] not in ("queued", "running"):
            break
        await asyncio.sleep(0.5)
    assert job["status"] == "done", job
    folder = tmp_path / "data" / "scenes" / ids["scene_id"]
    meta = json.loads((folder / "panorama.json").read_text())
    assert meta["backend"] == "diffusion" and meta["prompt"] == "a forest" and meta["seed"] == 3
    manifest = json.loads((folder / "scene.json").read_text())
    assert manifest["layers"] and all((folder / layer["file"]).is_file() for layer in manifest["layers"])


async def test_a_models_file_missing_weights_is_named_when_a_client_asks_for_diffusion(aiohttp_client, models, tmp_path):
    from strata.api.app import create_app
    from strata.api.config import ServerConfig

    gone = tmp_path / "gone"
    config = ServerConfig(data_dir=tmp_path / "data", models={"panorama": {**models, **TINY, "inpaint_model": str(gone)}})
    client = await aiohttp_client(create_app(config))
    body = await (await client.get("/api/backends")).json()
    assert [b["id"] for b in body["panorama"]] == ["procedural"]
    assert any("panorama.diffusion.inpaint_model" in m for m in body["unavailable"][0]["missing"])
    created = await client.post("/api/scenes", json={"prompt": "a room", "backend": "diffusion"})
    error = (await created.json())["error"]
    assert created.status == 400 and error["field"] == "backend" and str(gone) in error["message"]
