"""Learned depth, panoptic segmentation and diffusion inpainting on tiny models built here (random
weights, real architectures and file layouts), through the stages' real loading, pre- and post-processing."""

import numpy as np
import pytest
import torch

from strata.backends.diffusion.inpaint import DiffusionInpaintConfig, DiffusionInpaintModel
from strata.backends.diffusion.tiny import TINY_PANOPTIC_CLASSES, build_tiny_dpt, build_tiny_inpaint, build_tiny_mask2former
from strata.backends.onnx.session import ModelError, image_batch
from strata.backends.transformers.depth import TransformersDepthConfig, TransformersDepthModel
from strata.backends.transformers.panoptic import TransformersPanopticConfig, TransformersPanopticModel
from strata.pipeline.complete import CompleteConfig
from strata.pipeline.depth import DepthConfig, estimate_depth
from strata.pipeline.segment import SegmentConfig, segment


pytestmark = pytest.mark.usefixtures("one_torch_thread")  # conftest: tiny models run on one torch thread


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("tf")
    return {"dpt": str(build_tiny_dpt(root / "dpt")), "m2f": str(build_tiny_mask2former(root / "m2f")),
            "inpaint": str(build_tiny_inpaint(root / "inpaint"))}


def _erp(w=128):
    rng = np.random.default_rng(0)
    rgb = np.zeros((w // 2, w, 3), np.uint8)
    rgb[: w // 4] = (120, 160, 220)
    rgb[w // 4:] = (110, 90, 70)
    rgb[20:40, 40:60] = (200, 40, 40)
    return np.clip(rgb + rng.integers(0, 20, rgb.shape), 0, 255).astype(np.uint8)


def test_depth_model_matches_a_direct_forward_pass(folders):
    from transformers import DPTForDepthEstimation

    model = TransformersDepthModel(TransformersDepthConfig(model=folders["dpt"], device="cpu", batch=2))
    assert model.config.input_size == 32 and model.config.mean == (0.5, 0.5, 0.5)  # from preprocessor_config.json
    views = np.random.default_rng(1).integers(0, 255, (3, 48, 48, 3), dtype=np.uint8)
    disp = model.predict_disparity(views)
    assert disp.shape == (3, 48, 48) and np.isfinite(disp).all()
    direct = DPTForDepthEstimation.from_pretrained(folders["dpt"], local_files_only=True).eval()
    with torch.no_grad():
        ref = direct(pixel_values=torch.from_numpy(image_batch(views[:1], 32, (0.5,) * 3, (0.5,) * 3))).predicted_depth[0].numpy()
    import cv2
    np.testing.assert_allclose(disp[0], cv2.resize(ref, (48, 48), interpolation=cv2.INTER_LINEAR), rtol=1e-4, atol=1e-4)


def test_depth_stage_with_the_transformers_backend(folders):
    rgb = _erp()
    config = DepthConfig(backend="transformers", transformers=TransformersDepthConfig(model=folders["dpt"], device="cpu"))
    result = estimate_depth(rgb, config)
    assert result.depth.shape == rgb.shape[:2] and np.isfinite(result.depth).all() and (result.depth > 0).all()
    assert result.backend == "transformers"
    with pytest.raises(ModelError, match="depth.transformers.model: not set"):
        estimate_depth(rgb, DepthConfig(backend="transformers"))


def test_panoptic_model_and_the_background_list(folders):
    rgb = _erp()
    model = TransformersPanopticModel(TransformersPanopticConfig(model=folders["m2f"], device="cpu", input_size=64,
                                                                 score_threshold=0.0))
    assert model.config.classes == TINY_PANOPTIC_CLASSES  # from the model's id2label
    ids, found = model.segment(rgb)
    assert ids.shape == rgb.shape[:2] and (ids > 0).all()
    assert {i for i, _, _ in found} == set(np.unique(ids).tolist())
    assert {label for _, label, _ in found} <= set(TINY_PANOPTIC_CLASSES) | {"unknown"}
    background = ("wall", "floor", "sky")
    seg = segment(rgb, estimate_depth(rgb), SegmentConfig(backend="transformers", background_classes=background,
                  transformers=TransformersPanopticConfig(model=folders["m2f"], device="cpu", input_size=64, score_threshold=0.0)))
    assert seg.backend == "transformers" and seg.instances
    for inst in seg.instances:
        assert inst.background == (inst.label in background or inst.label == "unknown")
    with pytest.raises(ModelError, match="segment.transformers.model: .*no config.json"):
        TransformersPanopticModel(TransformersPanopticConfig(model=folders["inpaint"], device="cpu"))


def test_diffusion_inpainting_fills_only_the_hole(folders):
    rgb = _erp()
    mask = np.zeros(rgb.shape[:2], bool)
    mask[26:38, 44:56] = True  # part of the red asset, removed
    config = DiffusionInpaintConfig(model=folders["inpaint"], device="cpu", steps=2, input_size=32)
    model = DiffusionInpaintModel(config)
    out, done = model.inpaint_erp(rgb, mask)
    assert done.any() and not (done & ~mask).any()
    assert np.array_equal(out[~done], rgb[~done])
    assert not np.array_equal(out[done], rgb[done])
    assert model.calls == 1 and model.diffusion.prompt == "empty scene, nothing"
    CompleteConfig(method="diffusion").validate()
    with pytest.raises(ModelError, match="complete.diffusion.model: not set"):
        DiffusionInpaintModel(DiffusionInpaintConfig())
