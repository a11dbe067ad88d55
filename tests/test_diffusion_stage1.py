"""Stage I end to end on tiny random-weight diffusers models built here (no download), loaded through
the real loading code; and the errors for weights that are not there."""

import os
import shutil

import numpy as np
import pytest

from strata.backends.diffusion.stage1 import DiffusionPanorama, DiffusionPanoramaConfig, project_anchors, split_grid
from strata.backends.diffusion.tiny import build_tiny_stage1
from strata.backends.diffusion.weights import present, resolve
from strata.backends.onnx.session import ModelError


pytestmark = pytest.mark.usefixtures("one_torch_thread")  # conftest: tiny models run on one torch thread


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return build_tiny_stage1(tmp_path_factory.mktemp("stage1"))


def tiny_config(models, **kw) -> DiffusionPanoramaConfig:
    base = dict(device="cpu", grid_size=64, cross_line=2, noise_cells=4, anchor_steps=2, view_size=64, inpaint_steps=2,
                erp_steps=2, window=8, stride=4, decode_tile=4, decode_stride=2)
    return DiffusionPanoramaConfig(**models, **{**base, **kw})


def test_stage1_end_to_end_on_tiny_models(models):
    model = DiffusionPanorama(tiny_config(models))
    result = model.generate("a cozy room with a sofa", 7, 128)
    assert result.rgb.shape == (64, 128, 3) and result.rgb.dtype == np.uint8
    assert result.grid.shape == (64, 64, 3) and len(result.anchors) == 4
    cov = result.coverage
    assert 0.2 < cov["anchors"] < cov["horizon"] < cov["polar"] == 1.0
    # the anchors survive into the panorama where they were projected
    erp, known = project_anchors(split_grid(result.grid, 2), 128)
    assert np.array_equal(result.rgb[known], erp[known])
    assert set(result.stages) == {"anchors", "horizon", "polar"} and all(s.seconds > 0 for s in result.stages.values())
    assert all(s.peak_memory_mb is None for s in result.stages.values())  # CPU
    for part in ("polar", "panorama", "decoded"):
        assert result.seam[part]["colour_interior"] > 0
    assert result.rgb.std() > 5  # something was generated everywhere, not a flat fill
    again = model.generate("a cozy room with a sofa", 7, 128)
    assert np.array_equal(again.rgb, result.rgb)  # seeded


def test_offline_flags_are_set_before_loading(models):
    DiffusionPanorama(tiny_config(models))
    import huggingface_hub.constants

    assert os.environ["HF_HUB_OFFLINE"] == "1" and os.environ["TRANSFORMERS_OFFLINE"] == "1"
    assert huggingface_hub.constants.HF_HUB_OFFLINE is True


def test_missing_weights_name_the_field_and_the_path(models, tmp_path):
    with pytest.raises(ModelError, match="panorama.diffusion.anchor_model: not set"):
        DiffusionPanorama(tiny_config({**models, "anchor_model": ""}))
    gone = tmp_path / "no-such-folder"
    with pytest.raises(ModelError, match=f"panorama.diffusion.inpaint_model: weights not found: '{gone}'"):
        DiffusionPanorama(tiny_config({**models, "inpaint_model": str(gone)}))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ModelError, match="panorama.diffusion.erp_model: .*has no model_index.json"):
        DiffusionPanorama(tiny_config({**models, "erp_model": str(empty)}))
    with pytest.raises(ModelError, match="not in the local cache"):
        resolve("org/model", "panorama.diffusion.anchor_model", str(tmp_path))
    assert "not set" in present("")
    assert present(models["anchor_model"]) is None


def test_weights_from_a_local_hub_cache(models, tmp_path):
    """A repo id resolved in a local Hugging Face cache folder (hub layout), never the network."""
    snapshot = tmp_path / "hub" / "models--strata--tiny-inpaint" / "snapshots" / "0123abcd"
    shutil.copytree(models["inpaint_model"], snapshot)
    (tmp_path / "hub" / "models--strata--tiny-inpaint" / "refs").mkdir()
    (tmp_path / "hub" / "models--strata--tiny-inpaint" / "refs" / "main").write_text("0123abcd")
    cfg = tiny_config({**models, "erp_model": "strata/tiny-inpaint"}, cache_dir=str(tmp_path / "hub"))
    model = DiffusionPanorama(cfg)
    assert model.erp.unet.config.in_channels == 9


def test_bad_settings_name_their_field(models):
    with pytest.raises(ModelError, match="panorama.width"):
        tiny_config(models).validate(120)
    with pytest.raises(ModelError, match="panorama.diffusion.decode_tile"):
        tiny_config(models, decode_tile=4, decode_stride=6).validate(128)
    with pytest.raises(ModelError, match="panorama.diffusion.device"):
        DiffusionPanorama(tiny_config(models, device="tpu"))


def test_lama_prefill_from_an_onnx_graph(models, tmp_path):
    from test_layered_ops import tiny_inpaint_model  # the ONNX inpainting contract's tiny graph (a constant fill)

    graph = tmp_path / "lama.onnx"
    tiny_inpaint_model(graph, 64, 64 / 255)
    model = DiffusionPanorama(tiny_config(models, prefill_model=str(graph)))
    image = np.full((64, 64, 3), 200, np.uint8)
    hole = np.zeros((64, 64), np.uint8)
    hole[20:40, 10:30] = 1
    out = model.prefill(image, hole)
    assert np.abs(out[hole == 1].astype(int) - 64).max() <= 2 and (out[hole == 0] == 200).all()
    telea = DiffusionPanorama(tiny_config(models)).prefill(image, hole)
    assert np.abs(telea[hole == 1].astype(int) - 200).max() <= 2  # OpenCV fills a flat image with its colour
    assert model.generate("a room", 1, 128).rgb.shape == (64, 128, 3)
    with pytest.raises(ModelError, match="panorama.diffusion.prefill_model: model file not found"):
        DiffusionPanorama(tiny_config(models, prefill_model=str(tmp_path / "none.onnx")))
