"""ONNX Runtime adapters for learned stages (monocular depth, panoptic segmentation).

Models are local files named in the stage's config; nothing is ever downloaded. A missing file,
or a graph whose inputs / outputs do not have the expected shape, is a clear ``ModelError``.
"""

from .session import ModelError, load_session

__all__ = ["ModelError", "load_session"]
