"""The models file: which local weights the learned backends use, one JSON object per stage.

    {"panorama": {"anchor_model": "/models/sdxl-anchor-grid", "inpaint_model": "/models/sd2-inpaint",
                  "erp_model": "/models/erp-outpaint", "cache_dir": ""},
     "depth":    {"model": "/models/depth-anything-small"},
     "segment":  {"model": "/models/mask2former-ade"},
     "complete": {"model": "/models/sd2-inpaint"}}

Keys are the fields of the stage's config dataclass (``DiffusionPanoramaConfig``,
``TransformersDepthConfig``, ``TransformersPanopticConfig``, ``DiffusionInpaintConfig``); an unknown
key or a wrong type is an error naming ``models.<stage>.<key>``. Read once by the CLI. The stages' configs
are built from it in ``strata.pipeline.models_config`` (a backend does not build pipeline configs).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, TypeVar

from ..onnx.session import ModelError

STAGES = ("panorama", "depth", "segment", "complete")
T = TypeVar("T")


def read_models(path: str | Path) -> dict[str, dict[str, Any]]:
    p = Path(path)
    if not p.is_file():
        raise ModelError("--models", f"'{p}' not found (a JSON file naming the local weights of each stage)")
    try:
        data = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelError("--models", f"'{p}' is not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ModelError("models", "must be a JSON object with keys among " + ", ".join(STAGES))
    for stage, section in data.items():
        if stage not in STAGES:
            raise ModelError(f"models.{stage}", f"unknown stage (known: {', '.join(STAGES)})")
        if not isinstance(section, dict):
            raise ModelError(f"models.{stage}", "must be a JSON object of config fields")
    return data


def config_from(cls: type[T], section: dict[str, Any], stage: str) -> T:
    """A stage config dataclass from a models-file section (lists become tuples)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in section.items():
        if key not in fields:
            raise ModelError(f"models.{stage}.{key}", f"unknown field (known: {', '.join(fields)})")
        default = fields[key].default
        if isinstance(value, list):
            value = tuple(value)
        if default is not dataclasses.MISSING and not isinstance(value, type(default)) and not (
                isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool)):
            raise ModelError(f"models.{stage}.{key}", f"expected {type(default).__name__}, got {type(value).__name__}")
        values[key] = value
    return cls(**values)
