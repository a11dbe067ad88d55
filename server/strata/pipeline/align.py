"""Stage "align depth": per-layer depth in one metric space (LayerPano3D's layer alignment).

D_N is the reference depth; D_{l-1} keeps D_l outside layer l's (dilated) mask and fills inside it
from the background side: by default the log-depth *residual* against the depth stage's layout
(floor, walls, ceiling, ground) is Laplace-filled on the ERP grid (wrap-around neighbours), so
a hole on a planar surface is filled with that plane exactly, and elsewhere smoothly from its rim;
``method="laplace"`` fills log depth directly. Invariant: inside the removed asset's own pixels the
filled depth is never in front of it (at least (1 + margin) x its depth).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..ops.fill import laplace_fill
from .errors import StageError
from .layers import LayerPlan


@dataclass(frozen=True)
class AlignConfig:
    method: str = "layout"  # "layout" (residual to the layout prior, Laplace-filled) | "laplace" (log depth, Laplace-filled)
    margin: float = 0.02  # filled depth >= (1 + margin) x the depth of the asset that was removed

    def validate(self) -> None:
        if self.method not in ("layout", "laplace"):
            raise StageError("align.method", f"'{self.method}' must be 'layout' or 'laplace'")
        if not 0 <= self.margin < 1:
            raise StageError("align.margin", f"{self.margin} must be within [0, 1)")


def align_layers(depth: np.ndarray, layout: np.ndarray, plan: LayerPlan,
                 config: AlignConfig = AlignConfig()) -> tuple[list[np.ndarray], list[float]]:
    """-> D_0..D_N ([H, W] float32 metres) and the seconds each fill took."""
    config.validate()
    n = plan.count - 1
    depths: list[np.ndarray] = [np.empty(0, np.float32)] * (n + 1)
    depths[n] = depth.astype(np.float32)
    seconds = [0.0] * (n + 1)
    log_layout = np.log(np.maximum(layout.astype(np.float64), 1e-3))
    for layer in range(n, 0, -1):
        start = time.perf_counter()
        hole = plan.masks[layer]
        current = np.log(np.maximum(depths[layer].astype(np.float64), 1e-3))
        if hole.all():
            filled = log_layout.copy()
        elif config.method == "layout":
            filled = laplace_fill(current - log_layout, hole) + log_layout
        else:
            filled = laplace_fill(current, hole)
        out = np.where(hole, np.exp(filled), depths[layer])
        asset = plan.raw_masks[layer]
        out = np.where(asset, np.maximum(out, (1.0 + config.margin) * depths[layer]), out)
        depths[layer - 1] = out.astype(np.float32)
        seconds[layer] = time.perf_counter() - start
    return depths, seconds
