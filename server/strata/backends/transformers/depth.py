"""A transformers monocular depth model (DPT, Depth-Anything: ``*ForDepthEstimation``) on tangent
views, behind ``OnnxDepthModel``'s interface (``predict_disparity``); the depth stage fuses the views."""

from __future__ import annotations

from dataclasses import dataclass

from ..onnx.depth import OnnxDepthConfig, OnnxDepthModel
from ..onnx.session import ModelError
from .session import TorchSession, load_model

FIELD = "depth.transformers"


@dataclass(frozen=True)
class TransformersDepthConfig:
    model: str = ""  # local folder (config.json + weights) or a repo id in cache_dir (required)
    cache_dir: str = ""  # local Hugging Face cache for repo ids; "" = folders only
    architecture: str = "AutoModelForDepthEstimation"  # transformers class loading the folder
    device: str = "auto"  # "auto" | "cpu" | "cuda[:N]"
    input_size: int = 0  # square network input; 0: the folder's preprocessor size, else the model's image_size, else 518
    output: str = "disparity"  # "disparity" (Depth-Anything, DPT: relative inverse depth) | "depth"
    batch: int = 4  # views per forward pass


class TransformersDepthModel(OnnxDepthModel):
    def __init__(self, config: TransformersDepthConfig):
        if config.output not in ("disparity", "depth"):
            raise ModelError(f"{FIELD}.output", f"'{config.output}' must be 'disparity' or 'depth'")
        model, device, processor = load_model(config.architecture, config.model, config.cache_dir, config.device, f"{FIELD}.model")
        size = config.input_size or _processor_size(processor) or int(getattr(model.config, "image_size", 0) or 518)
        self.config = OnnxDepthConfig(model=config.model, input_size=size, output=config.output,
                                      mean=tuple(processor.get("image_mean", (0.485, 0.456, 0.406))),
                                      std=tuple(processor.get("image_std", (0.229, 0.224, 0.225))), batch=config.batch)
        self.session = TorchSession(lambda x: (model(pixel_values=x).predicted_depth,), device)
        self.input = "pixel_values"


def _processor_size(processor: dict) -> int:
    size = processor.get("size")
    if isinstance(size, dict):
        return int(size.get("height") or size.get("shortest_edge") or 0)
    return int(size or 0)
