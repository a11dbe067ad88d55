"""The pipeline stages' configs from the models file (``strata.backends.diffusion.models_file`` reads and
checks it): a learned panorama backend's ``PanoramaConfig`` fields, and the layered stages with the learned
backends the file names. Imports stay inside the functions: the learned backends load torch."""

from __future__ import annotations

from typing import Any

from ..backends.diffusion.models_file import config_from


def panorama_fields(backend: str, models: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``PanoramaConfig`` keyword arguments of a learned panorama backend (none for the offline ones)."""
    if backend != "diffusion":
        return {}
    from ..backends.diffusion.stage1 import DiffusionPanoramaConfig

    return {"diffusion": config_from(DiffusionPanoramaConfig, models.get("panorama", {}), "panorama")}


def layered_config(models: dict[str, dict[str, Any]]):
    """The layered stages' config with the learned backends the models file names (depth: transformers,
    segment: transformers, complete: diffusion); the offline defaults for the stages it leaves out."""
    from .layered import LayeredConfig

    if not {"depth", "segment", "complete"} & set(models):
        return LayeredConfig()
    from ..backends.diffusion.inpaint import DiffusionInpaintConfig
    from ..backends.transformers.depth import TransformersDepthConfig
    from ..backends.transformers.panoptic import TransformersPanopticConfig
    from .complete import CompleteConfig
    from .depth import DepthConfig
    from .segment import SegmentConfig

    parts = {}
    if "depth" in models:
        parts["depth"] = DepthConfig(backend="transformers", transformers=config_from(TransformersDepthConfig, models["depth"], "depth"))
    if "segment" in models:
        section = dict(models["segment"])
        background = section.pop("background_classes", None)
        extra = {} if background is None else {"background_classes": tuple(background)}
        parts["segment"] = SegmentConfig(backend="transformers", transformers=config_from(TransformersPanopticConfig, section, "segment"), **extra)
    if "complete" in models:
        parts["complete"] = CompleteConfig(method="diffusion", diffusion=config_from(DiffusionInpaintConfig, models["complete"], "complete"))
    return LayeredConfig(**parts)
