"""Object masks refined by a salient-object network (U²-Net-p) on a tangent view centred on each candidate.

The segmentation's instance masks come from colour and depth edges: a candidate can carry a patch of the
floor it stands on, or be a patch of floor or a shelf board itself. A square view centred on the
candidate (``margin`` times its angular size) is shown to the network; its saliency map, resampled onto
the ERP, keeps the mask's pixels at or above ``keep`` (what leaves the mask stays in its layer), and a
candidate whose mean saliency inside its mask is under ``reject`` is not an object. Each candidate's
record says what happened (its mean saliency, pixels kept, or why it was left as it was).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..backends.onnx.inpaint import view_for_hole
from ..backends.onnx.saliency import SaliencyConfig, SaliencyModel
from ..ops.tangent import erp_footprint, erp_to_view, view_to_erp
from .errors import StageError


@dataclass(frozen=True)
class MaskRefineConfig:
    method: str = "none"  # "none" | "u2netp" (U²-Net-p, installed by make setup)
    margin: float = 1.5  # the view spans this many times the candidate's angular size
    max_fov: float = 120.0  # degrees; wider candidates keep their mask (the record says so)
    view_size: int = 320  # pixels (the network's own input)
    keep: float = 0.5  # saliency at or above this keeps a mask pixel
    reject: float = 0.3  # mean saliency inside the mask below this: not an object
    min_kept: float = 0.3  # a refined mask keeping less than this share of the pixels: the candidate is rejected
    saliency: SaliencyConfig = SaliencyConfig()

    def validate(self) -> None:
        if self.method not in ("none", "u2netp"):
            raise StageError("objects.refine.method", f"unknown '{self.method}' (available: none, u2netp)")
        if not 0 < self.keep < 1:
            raise StageError("objects.refine.keep", f"{self.keep} must be within (0, 1)")
        if not 0 <= self.reject < 1:
            raise StageError("objects.refine.reject", f"{self.reject} must be within [0, 1)")
        if not 0 <= self.min_kept <= 1:
            raise StageError("objects.refine.min_kept", f"{self.min_kept} must be within [0, 1]")
        if not 1.0 <= self.margin <= 4.0:
            raise StageError("objects.refine.margin", f"{self.margin} must be within 1..4")


class MaskRefiner:
    def __init__(self, config: MaskRefineConfig):
        config.validate()
        self.config = config
        self.model = SaliencyModel(config.saliency) if config.method == "u2netp" else None

    def refine(self, rgb: np.ndarray,  # [H, W, 3] uint8, the candidate's layer
               mask: np.ndarray,  # [H, W] bool
               dirs: np.ndarray,  # [H, W, 3] unit ERP directions
               ) -> tuple[np.ndarray | None, dict]:
        """-> (the refined mask, or None when the candidate is not an object; its record)."""
        c = self.config
        if self.model is None:
            return mask, {}
        view = view_for_hole(dirs[mask], c.margin)
        if view is None or view.fov > c.max_fov:
            return mask, {"saliency": None, "refine": f"not refined: wider than a {c.max_fov:g} deg view"}
        sal = self.model.saliency(erp_to_view(rgb, view, c.view_size))
        h, w = mask.shape
        fp = erp_footprint(view, c.view_size, w, h)
        back = view_to_erp(sal, fp)
        inside = mask & fp.inside
        mean = float(back[inside].mean()) if inside.any() else 0.0
        refined = mask & (back >= c.keep) | (mask & ~fp.inside)  # pixels outside the view stay as they were
        kept = float(refined.sum()) / max(int(mask.sum()), 1)
        record = {"saliency": round(mean, 3), "kept": round(kept, 3)}
        if mean < c.reject:
            return None, {**record, "refine": f"rejected: mean saliency {mean:.2f} < {c.reject:g}"}
        if kept < c.min_kept:
            return None, {**record, "refine": f"rejected: the salient part keeps {kept:.0%} of the mask"}
        return refined, {**record, "refine": "refined"}
