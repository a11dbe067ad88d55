"""Loading an ONNX graph from a local file with ONNX Runtime (CPU unless providers say otherwise)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np


class ModelError(ValueError):
    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field


def load_session(path: str | Path, field: str, providers: tuple[str, ...] = ("CPUExecutionProvider",)):
    """An ONNX Runtime session of the graph at ``path``; one per file (by its path, size and modification time)
    and providers, made on first use and shared after (``run`` is thread-safe): a build loads MI-GAN for the
    layers and again for the keyframes, a server every job (0.2 s each)."""
    p = Path(path) if path else None
    if p is None or not p.is_file():
        raise ModelError(field, f"model file not found: '{path}' (set it to a local .onnx file; nothing is downloaded)")
    stat = p.resolve().stat()
    return _session(str(p.resolve()), stat.st_size, stat.st_mtime_ns, tuple(providers), field)


@functools.lru_cache(maxsize=8)
def _session(path: str, size: int, mtime_ns: int, providers: tuple[str, ...], field: str):
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.log_severity_level = 3
    # the intra-op threads sleep between operators instead of spinning: the same results; on 2 shared cores a
    # spinning thread takes CPU from everything else (MI-GAN's 512 px call: 1.33 -> 1.0-1.1 CPU s, wall no worse)
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    try:
        return ort.InferenceSession(path, sess_options=options, providers=list(providers))
    except Exception as exc:  # onnxruntime raises its own exception types for malformed graphs
        raise ModelError(field, f"'{Path(path).name}' is not a usable ONNX model: {exc}") from exc


def image_batch(views: np.ndarray,  # [V, S, S, 3] uint8
                size: int, mean: tuple[float, float, float], std: tuple[float, float, float]) -> np.ndarray:  # [V, 3, size, size]
    import cv2

    out = np.empty((len(views), 3, size, size), np.float32)
    for i, v in enumerate(views):
        im = cv2.resize(v, (size, size), interpolation=cv2.INTER_AREA if v.shape[0] > size else cv2.INTER_LINEAR)
        im = (im.astype(np.float32) / 255.0 - np.asarray(mean, np.float32)) / np.asarray(std, np.float32)
        out[i] = im.transpose(2, 0, 1)
    return out
