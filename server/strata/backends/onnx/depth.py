"""A monocular depth network (Depth-Anything / MiDaS style) in ONNX, run on tangent views.

Input: [N, 3, S, S] float32 normalised RGB (the graph's first input); output: [N, S', S'] or
[N, 1, S', S'] relative disparity (``output="disparity"``, larger = nearer) or depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .session import ModelError, image_batch, load_session


@dataclass(frozen=True)
class OnnxDepthConfig:
    model: str = ""  # path to the .onnx file (required)
    input_size: int = 518  # square network input, pixels
    output: str = "disparity"  # "disparity" (relative inverse depth) | "depth"
    mean: tuple[float, float, float] = (0.485, 0.456, 0.406)  # ImageNet normalisation
    std: tuple[float, float, float] = (0.229, 0.224, 0.225)
    batch: int = 1  # views per network call (1 works for graphs exported with a fixed batch)


class OnnxDepthModel:
    def __init__(self, config: OnnxDepthConfig):
        if config.output not in ("disparity", "depth"):
            raise ModelError("depth.onnx.output", f"'{config.output}' must be 'disparity' or 'depth'")
        self.config = config
        self.session = load_session(config.model, "depth.onnx.model")
        self.input = self.session.get_inputs()[0].name

    def predict_disparity(self, views: np.ndarray) -> np.ndarray:  # [V, S, S, 3] uint8 -> [V, S, S] float32 relative disparity
        c = self.config
        s = views.shape[1]
        out = np.empty(views.shape[:3], np.float32)
        for start in range(0, len(views), max(1, c.batch)):
            chunk = views[start:start + max(1, c.batch)]
            (pred, *_) = self.session.run(None, {self.input: image_batch(chunk, c.input_size, c.mean, c.std)})
            pred = np.asarray(pred, np.float32)
            if pred.ndim == 4 and pred.shape[1] == 1:
                pred = pred[:, 0]
            if pred.ndim != 3 or pred.shape[0] != len(chunk):
                raise ModelError("depth.onnx.model", f"output shape {pred.shape}: expected [N, H, W] or [N, 1, H, W]")
            for k, p in enumerate(pred):
                p = cv2.resize(p, (s, s), interpolation=cv2.INTER_LINEAR)
                if c.output == "depth":
                    p = 1.0 / np.maximum(p, 1e-6)
                out[start + k] = p
        if not np.isfinite(out).all():
            raise ModelError("depth.onnx.model", "the network produced NaN or infinite values")
        return out
