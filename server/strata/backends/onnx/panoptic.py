"""A Mask2Former / OneFormer-style panoptic network in ONNX.

Graph contract: input [1, 3, S, S] float32 normalised RGB; outputs (by position) query class
logits [1, Q, C + 1] (the last class is "no object") and query mask logits [1, Q, h, w]. The
panorama is wrap-padded horizontally before inference so objects at the seam are seen whole;
queries are kept above ``score_threshold``, pixels go to the query with the highest
score x mask probability (the usual panoptic post-processing), and a query's pieces that
meet across the seam are one instance. Pixels no query claims become one "unknown" background.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...ops.erp import seam_components
from .session import ModelError, image_batch, load_session

# LayerPano3D keeps these ADE20K classes in the background layer (enclosing surfaces and far stuff).
ADE20K_BACKGROUND: tuple[str, ...] = (
    "wall", "floor", "ceiling", "sky", "road", "grass", "sidewalk", "earth", "mountain", "water", "sea", "field",
    "sand", "river", "hill", "land", "dirt track", "path", "stairway", "runway", "snow", "skyscraper", "building",
)


@dataclass(frozen=True)
class OnnxPanopticConfig:
    model: str = ""  # path to the .onnx file (required)
    classes: tuple[str, ...] = ()  # class names in the graph's order (without the trailing "no object")
    input_size: int = 512
    pad_fraction: float = 0.125  # of the width, wrapped onto each side before inference
    score_threshold: float = 0.5
    mean: tuple[float, float, float] = (0.485, 0.456, 0.406)
    std: tuple[float, float, float] = (0.229, 0.224, 0.225)


def _softmax(x: np.ndarray, axis: int) -> np.ndarray:
    e = np.exp(x - x.max(axis=axis, keepdims=True))
    return e / e.sum(axis=axis, keepdims=True)


class OnnxPanopticModel:
    def __init__(self, config: OnnxPanopticConfig):
        if not config.classes:
            raise ModelError("segment.onnx.classes", "list the model's class names (in its output order)")
        self.config = config
        self.session = load_session(config.model, "segment.onnx.model")
        self.input = self.session.get_inputs()[0].name

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, list[tuple[int, str, float]]]:
        c = self.config
        h, w = rgb.shape[:2]
        pad = int(round(c.pad_fraction * w))
        padded = np.concatenate([rgb[:, w - pad:], rgb, rgb[:, :pad]], axis=1) if pad else rgb
        outputs = self.session.run(None, {self.input: image_batch(padded[None], c.input_size, c.mean, c.std)})
        if len(outputs) < 2:
            raise ModelError("segment.onnx.model", f"expected class logits and mask logits, the graph has {len(outputs)} output(s)")
        logits, masks = np.asarray(outputs[0], np.float32)[0], np.asarray(outputs[1], np.float32)[0]
        if logits.ndim != 2 or masks.ndim != 3 or logits.shape[0] != masks.shape[0]:
            raise ModelError("segment.onnx.model", f"outputs {logits.shape} / {masks.shape}: expected [Q, C+1] and [Q, h, w]")
        if logits.shape[1] != len(c.classes) + 1:
            raise ModelError("segment.onnx.classes", f"{len(c.classes)} names for a model with {logits.shape[1] - 1} classes")
        probs = _softmax(logits, 1)
        cls = probs[:, :-1].argmax(1)
        score = probs[np.arange(len(cls)), cls]
        keep = np.flatnonzero(score >= c.score_threshold)
        ph, pw = padded.shape[:2]
        mask_prob = 1.0 / (1.0 + np.exp(-masks[keep]))
        full = np.stack([cv2.resize(m, (pw, ph), interpolation=cv2.INTER_LINEAR) for m in mask_prob]) if len(keep) else np.zeros((0, ph, pw), np.float32)
        full = full[:, :, pad:pad + w]
        ids = np.zeros((h, w), np.int32)
        if len(keep):
            weighted = full * score[keep][:, None, None]
            best = weighted.argmax(0)
            claimed = full[best, np.arange(h)[:, None], np.arange(w)[None, :]] > 0.5
            ids = np.where(claimed, best + 1, 0).astype(np.int32)
        found: list[tuple[int, str, float]] = []
        out = np.zeros((h, w), np.int32)
        next_id = 1
        for q in range(len(keep)):
            region = (ids == q + 1).astype(np.uint8)
            if not region.any():
                continue
            # connected pieces, joined across the seam
            count, comp = seam_components(region)
            for piece in range(1, count):
                out[comp == piece] = next_id
                found.append((next_id, c.classes[int(cls[keep[q]])], float(score[keep[q]])))
                next_id += 1
        if (out == 0).any():
            out[out == 0] = next_id
            found.append((next_id, "unknown", 0.0))
        return out, found
