"""An image inpainting network (LaMa-style) in ONNX, run on tangent views of each hole.

Graph contract (the common LaMa export): inputs ``image`` [1, 3, S, S] float32 in [0, 1] and
``mask`` [1, 1, S, S] float32 (1 = fill), by position; output [1, 3, S, S] in [0, 1] or [0, 255]
(``output_scale``). Each connected hole of the ERP (joined across the seam) is cut out as a square
perspective view centred on it and wide enough to hold it with a margin, filled by the network and
projected back; holes wider than ``max_fov`` are left to the fallback method.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...ops.erp import erp_pixel_directions, seam_components
from ...ops.tangent import TangentView, erp_footprint, erp_to_view, view_to_erp
from .session import ModelError, load_session


@dataclass(frozen=True)
class OnnxInpaintConfig:
    model: str = ""  # path to the .onnx file (required when complete.method == "onnx")
    input_size: int = 512  # the network's square input
    output_scale: float = 1.0  # 1 if the output is in [0, 1], 255 if in [0, 255]
    margin: float = 1.6  # the view spans this many times the hole's angular size
    max_fov: float = 120.0  # degrees; wider holes go to the fallback


def view_for_hole(d: np.ndarray,  # [K, 3] unit directions of the hole's pixels
                  margin: float) -> TangentView | None:
    """The square view centred on a hole, spanning ``margin`` times its angular size (20..170 deg);
    None for a hole around the viewer (its directions average to almost nothing)."""
    centre = d.mean(axis=0)
    norm = np.linalg.norm(centre)
    if norm < 0.2:
        return None
    centre = centre / norm
    spread = np.degrees(np.arccos(np.clip(d @ centre, -1, 1)).max())
    fov = min(max(2 * spread * margin, 20.0), 170.0)
    yaw = float(np.degrees(np.arctan2(centre[0], -centre[2])))
    pitch = float(np.degrees(np.arcsin(np.clip(centre[1], -1, 1))))
    return TangentView(yaw, pitch, fov)


class OnnxInpaintModel:
    def __init__(self, config: OnnxInpaintConfig):
        self.config = config
        self.session = load_session(config.model, "complete.onnx.model")
        inputs = self.session.get_inputs()
        if len(inputs) < 2:
            raise ModelError("complete.onnx.model", f"expected image and mask inputs, the graph has {len(inputs)}")
        self.image_input, self.mask_input = inputs[0].name, inputs[1].name

    def fill_view(self, image: np.ndarray, mask: np.ndarray) -> np.ndarray:  # [S, S, 3] uint8, [S, S] bool -> uint8
        s = self.config.input_size
        size = image.shape[0]
        im = cv2.resize(image, (s, s), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        m = cv2.resize(mask.astype(np.uint8), (s, s), interpolation=cv2.INTER_NEAREST).astype(np.float32)
        im = im * (1.0 - m[..., None])
        (out, *_) = self.session.run(None, {self.image_input: im.transpose(2, 0, 1)[None], self.mask_input: m[None, None]})
        out = np.asarray(out, np.float32)
        if out.shape != (1, 3, s, s):
            raise ModelError("complete.onnx.model", f"output shape {out.shape}: expected (1, 3, {s}, {s})")
        rgb = np.clip(out[0].transpose(1, 2, 0) / self.config.output_scale * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return cv2.resize(rgb, (size, size), interpolation=cv2.INTER_LINEAR)

    method = "onnx"  # the name layers.json records for the holes this model fills

    def inpaint_erp(self, rgb: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """-> (filled ERP, the part of the mask the network filled; the rest is left for the fallback)."""
        out, done, _ = self.inpaint_holes(rgb, mask)
        return out, done

    def inpaint_holes(self, rgb: np.ndarray,  # [H, W, 3] uint8
                      mask: np.ndarray,  # [H, W] bool, True = fill
                      ) -> tuple[np.ndarray, np.ndarray, list[dict]]:
        """-> (filled ERP, the pixels the network filled, one record per hole: its pixels, the view it was
        filled in, or why the network left it -- the caller fills those and says with what)."""
        h, w = mask.shape
        out = rgb.copy()
        done = np.zeros_like(mask)
        records: list[dict] = []
        _, comp = seam_components(mask)  # a hole crossing the seam in several pieces is one hole
        dirs = erp_pixel_directions(w, h)
        for label in np.unique(comp[mask]):
            hole = mask & (comp == label)
            d = dirs[hole]
            record = {"pixels": int(hole.sum()), "method": self.method}
            records.append(record)
            view = view_for_hole(d, self.config.margin)
            if view is None:
                record.update(method=None, reason="the hole surrounds the viewer (no single view holds it)")
                continue
            if view.fov > self.config.max_fov:
                record.update(method=None, reason=f"needs a {view.fov:.0f} deg view, wider than max_fov {self.config.max_fov:g}")
                continue
            size = self.config.input_size
            face = erp_to_view(rgb, view, size)
            face_mask = erp_to_view(hole.astype(np.uint8), view, size, cv2.INTER_NEAREST).astype(bool)
            face_mask = cv2.dilate(face_mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
            filled = self.fill_view(face, face_mask)
            fp = erp_footprint(view, size, w, h)
            back = view_to_erp(filled, fp)
            take = hole & fp.inside
            out[take] = back[take]
            done |= take
            record["view"] = {"yaw": round(view.yaw, 2), "pitch": round(view.pitch, 2), "fov": round(view.fov, 2)}
            if (hole & ~take).any():
                record["outside_view_pixels"] = int((hole & ~take).sum())
        return out, done, records
