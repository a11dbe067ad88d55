"""Stage "complete": per-layer RGB with what each layer's assets hid filled in (LayerPano3D's layer completion).

From the nearest layer down: P_N is the reference panorama; P_{l-1} is P_l with layer l's assets
removed (its dilated mask, so the asset's anti-aliased rim is removed too and its colours do not
bleed in) and the hole filled by ``strata.ops.inpaint`` (wrap-padded, tangent views at the poles),
each enclosing surface of the depth stage's layout (floor, each wall, ceiling; ground, sky) from
its own pixels only, so the floor behind a sofa is made of floor and the wall above it of wall.
``method="migan"`` fills each hole in a tangent view with MI-GAN (``backends.onnx.migan``), "onnx" with
a LaMa-style graph, "diffusion" with an inpainting pipeline; holes a network cannot hold (wider than
its ``max_fov``, or around the viewer) are filled by the membrane. ``Completion.holes`` records, for
every hole of every layer, which method filled it and why (layers.json carries it: no silent fallback).
``method="oracle"`` takes the generator's render with those assets removed (ablations only).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..backends.diffusion.inpaint import DiffusionInpaintConfig, DiffusionInpaintModel
from ..backends.onnx.inpaint import OnnxInpaintConfig, OnnxInpaintModel
from ..backends.onnx.migan import MiganInpaintConfig, MiganInpaintModel
from ..ops.erp import seam_components
from ..ops.inpaint import METHODS, extend_to_shadows, inpaint_erp
from .errors import StageError
from .layers import LayerPlan


NETWORKS = ("migan", "onnx", "diffusion")
ALL_METHODS = (*METHODS, *NETWORKS, "oracle")


@dataclass(frozen=True)
class CompleteConfig:
    method: str = "migan"  # "migan" (MI-GAN in tangent views, installed by make setup; the default: better on bench/completion_models.py) | "membrane" (harmonic fill from the rim) | "fsr" (xphoto frequency-selective reconstruction) | "telea" | "onnx" (LaMa-style network) | "diffusion" (inpainting pipeline, "empty scene, nothing") | "oracle"
    pad_fraction: float = 0.125  # share of the width wrapped onto each side before inpainting
    pole_latitude: float = 60.0  # degrees: holes beyond it are filled again in the polar cube face
    radius: int = 5  # Telea neighbourhood, pixels
    shadow_band: int = 0  # pixels around a removed asset searched for its cast shadow (removed with it); 0: width / 64, -1: off
    migan: MiganInpaintConfig = field(default_factory=MiganInpaintConfig)  # method "migan"; holes it cannot hold go to the membrane
    onnx: OnnxInpaintConfig = field(default_factory=OnnxInpaintConfig)  # method "onnx"; holes it cannot hold go to the membrane
    diffusion: DiffusionInpaintConfig = field(default_factory=DiffusionInpaintConfig)  # method "diffusion"; the same fallback
    guide: str = "layout"  # "layout": fill each enclosing surface (floor, a wall, sky...) only from itself | "none"

    def validate(self) -> None:
        if self.method not in ALL_METHODS:
            raise StageError("complete.method", f"unknown '{self.method}' (available: {', '.join(ALL_METHODS)})")
        if not 30.0 <= self.pole_latitude <= 89.0:
            raise StageError("complete.pole_latitude", f"{self.pole_latitude} must be within 30..89 degrees")
        if self.guide not in ("layout", "none"):
            raise StageError("complete.guide", f"'{self.guide}' must be 'layout' or 'none'")


@dataclass
class Completion:
    panoramas: list[np.ndarray]  # P_0..P_N, [H, W, 3] uint8 each
    seconds: list[float]  # index l: the seconds making P_{l-1} took (index 0 unused)
    holes: list[dict]  # one per hole (ERP component, seam closed) of each layer: layer, pixels, method, why


def _network(config: CompleteConfig) -> OnnxInpaintModel:
    if config.method == "migan":
        return MiganInpaintModel(config.migan)
    return OnnxInpaintModel(config.onnx) if config.method == "onnx" else DiffusionInpaintModel(config.diffusion)


def _plain_records(hole: np.ndarray, method: str) -> list[dict]:
    _, comp = seam_components(hole)
    counts = np.unique(comp[hole], return_counts=True)[1]
    return [{"pixels": int(c), "method": method} for c in counts]


def complete_layers(rgb: np.ndarray, plan: LayerPlan, config: CompleteConfig = CompleteConfig(),
                    oracle: Callable[[int], np.ndarray] | None = None,
                    surfaces: np.ndarray | None = None) -> Completion:
    """P_0..P_N ([H, W, 3] uint8 each), the seconds each fill took and which method filled each hole."""
    config.validate()
    n = plan.count - 1
    panoramas: list[np.ndarray] = [np.empty(0, np.uint8)] * (n + 1)
    panoramas[n] = rgb
    seconds = [0.0] * (n + 1)
    holes: list[dict] = []
    network = None
    for layer in range(n, 0, -1):
        start = time.perf_counter()
        if config.method == "oracle":
            if oracle is None:
                raise StageError("complete.method", "'oracle' needs the generator's renders (ablations only)")
            panoramas[layer - 1] = oracle(layer - 1)
            holes.append({"layer": layer, "pixels": int(plan.masks[layer].sum()), "method": "oracle"})
        else:
            band = rgb.shape[1] // 64 if config.shadow_band == 0 else max(0, config.shadow_band)
            guide = surfaces if config.guide == "layout" else None
            hole = extend_to_shadows(panoramas[layer], plan.masks[layer], guide, band)
            source, method = panoramas[layer], config.method
            if method in NETWORKS:
                network = network or _network(config)
                source, done, records = network.inpaint_holes(source, hole)
                for r in records:  # what the network left is the membrane's, and the record says so
                    if r["method"] is None:
                        r["method"] = "membrane"
                    elif r.get("outside_view_pixels"):
                        r["reason"] = f"{r['outside_view_pixels']} pixels outside the view filled by the membrane"
                hole, method = hole & ~done, "membrane"
            else:
                records = _plain_records(hole, method)
            holes.extend({"layer": layer, **r} for r in records)
            panoramas[layer - 1] = inpaint_erp(source, hole, method, config.pad_fraction, config.pole_latitude,
                                               config.radius, guide)
        seconds[layer] = time.perf_counter() - start
    return Completion(panoramas, seconds, holes)
