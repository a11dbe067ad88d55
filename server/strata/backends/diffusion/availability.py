"""Which learned backends this machine can run: the libraries, the weights, CUDA (GET /api/backends)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from .stage1 import FIELD, DiffusionPanoramaConfig
from .weights import present

LABELS = {"diffusion": "Diffusion panorama (LayerPano3D Stage I, local weights)"}


def cuda_available() -> bool:
    import torch

    return bool(torch.cuda.is_available())


def diffusion_missing(config: DiffusionPanoramaConfig | None) -> list[str]:
    """What stops the diffusion panorama from running here, in words naming the config field; [] = runnable."""
    missing = [f"python package '{m}' is not installed" for m in ("diffusers", "transformers") if importlib.util.find_spec(m) is None]
    if config is None:
        return missing + [f"{FIELD}: no weights configured for this server"]
    required = ["anchor_model", "inpaint_model"] + (["erp_model"] if config.erp_model else [])  # erp_model "" = inpaint_model
    for name in required:
        why = present(getattr(config, name), config.cache_dir)
        if why:
            missing.append(f"{FIELD}.{name}: {why}")
    if config.prefill_model and not Path(config.prefill_model).is_file():
        missing.append(f"{FIELD}.prefill_model: model file not found: '{config.prefill_model}'")
    if config.device.startswith("cuda") and not cuda_available():
        missing.append(f"{FIELD}.device: '{config.device}' but this machine has no CUDA device")
    return missing
