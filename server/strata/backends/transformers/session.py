"""A PyTorch model behind the small part of onnxruntime's InferenceSession the ONNX backends use
(``get_inputs()[0].name``, ``run(None, {name: array}) -> [arrays]``), so the pre- and post-processing
of ``strata.backends.onnx`` is shared, not copied."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..diffusion.weights import offline_imports, resolve, torch_device
from ..onnx.session import ModelError


@dataclass(frozen=True)
class _Input:
    name: str


class TorchSession:
    def __init__(self, forward: Callable, device, input_name: str = "pixel_values"):
        self.forward = forward  # torch [N, 3, S, S] float32 -> tuple of tensors
        self.device = device
        self.input_name = input_name

    def get_inputs(self) -> list[_Input]:
        return [_Input(self.input_name)]

    def run(self, _output_names, feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
        import torch

        x = torch.from_numpy(np.ascontiguousarray(feeds[self.input_name])).to(self.device)
        with torch.no_grad():
            outputs = self.forward(x)
        return [o.float().cpu().numpy() for o in outputs]


def load_model(cls_name: str, location: str, cache_dir: str, device: str, field: str):
    """-> (a transformers model class by name from local weights, in eval mode on its device, the
    folder's preprocessor_config.json as a dict or {})."""
    offline_imports()
    import transformers

    source, cache = resolve(location, field, cache_dir, marker="config.json")
    dev = torch_device(device, field.rsplit(".", 1)[0] + ".device")
    try:
        model = getattr(transformers, cls_name).from_pretrained(source, cache_dir=cache, local_files_only=True)
    except (OSError, ValueError, KeyError) as exc:
        raise ModelError(field, f"'{location}' could not be loaded as {cls_name}: {exc}") from exc
    pre = Path(source) / "preprocessor_config.json" if cache is None else None
    processor = json.loads(pre.read_text()) if pre is not None and pre.is_file() else {}
    return model.eval().to(dev), dev, processor
