"""A transformers panoptic model (Mask2Former / OneFormer ``*ForUniversalSegmentation``) behind
``OnnxPanopticModel``'s interface: its query class logits [1, Q, C+1] and mask logits [1, Q, h, w]
are the ONNX graph contract, so the wrap-padding and panoptic post-processing are shared. Class
names come from the model's id2label unless the config lists them."""

from __future__ import annotations

from dataclasses import dataclass

from ..onnx.panoptic import OnnxPanopticConfig, OnnxPanopticModel
from .session import TorchSession, load_model

FIELD = "segment.transformers"


@dataclass(frozen=True)
class TransformersPanopticConfig:
    model: str = ""  # local folder (config.json + weights) or a repo id in cache_dir (required)
    cache_dir: str = ""  # local Hugging Face cache for repo ids; "" = folders only
    architecture: str = "Mask2FormerForUniversalSegmentation"  # or "OneFormerForUniversalSegmentation"
    device: str = "auto"  # "auto" | "cpu" | "cuda[:N]"
    classes: tuple[str, ...] = ()  # class names in output order; (): the model's id2label
    input_size: int = 384  # square network input, pixels
    pad_fraction: float = 0.125  # of the width, wrapped onto each side before inference
    score_threshold: float = 0.5


class TransformersPanopticModel(OnnxPanopticModel):
    def __init__(self, config: TransformersPanopticConfig):
        model, device, processor = load_model(config.architecture, config.model, config.cache_dir, config.device, f"{FIELD}.model")
        labels = model.config.id2label
        classes = config.classes or tuple(labels[i] for i in sorted(labels, key=int))
        self.config = OnnxPanopticConfig(model=config.model, classes=classes, input_size=config.input_size,
                                         pad_fraction=config.pad_fraction, score_threshold=config.score_threshold,
                                         mean=tuple(processor.get("image_mean", (0.485, 0.456, 0.406))),
                                         std=tuple(processor.get("image_std", (0.229, 0.224, 0.225))))

        def forward(x):
            out = model(pixel_values=x)
            return out.class_queries_logits, out.masks_queries_logits
        self.session = TorchSession(forward, device)
        self.input = "pixel_values"
