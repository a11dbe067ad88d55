"""An image inpainting network (LaMa-style) in ONNX, run on tangent views of each hole.

Graph contract (the common LaMa export): inputs ``image`` [1, 3, S, S] float32 in [0, 1] and
``mask`` [1, 1, S, S] float32 (1 = fill), by position; output [1, 3, S, S] in [0, 1] or [0, 255]
(``output_scale``). Each connected hole of the ERP (joined across the seam) is cut out as a square
perspective view centred on it and wide enough to hold it with a margin, filled by the network and
projected back; holes wider than ``max_fov`` are left to the fallback method.

A network call costs the same for a small hole as for a large one (MI-GAN runs its generator on a
512 px crop whatever the view holds), and a 512 px view of a 20 degree hole samples it at nine times
the panorama's own resolution. With ``density`` > 0 each view is sized at that many view pixels per
panorama pixel (the largest still ``input_size``) and the views are packed into ``input_size`` canvases,
one call a canvas (``pack_views``); ``density`` 0 is the reference: every hole its own full-size view.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...ops.erp import erp_to_directions, seam_components
from ...ops.tangent import TangentView, direction_footprint, erp_to_view, view_to_erp
from .session import ModelError, load_session


@dataclass(frozen=True)
class OnnxInpaintConfig:
    model: str = ""  # path to the .onnx file (required when complete.method == "onnx")
    input_size: int = 512  # the network's square input
    output_scale: float = 1.0  # 1 if the output is in [0, 1], 255 if in [0, 255]
    margin: float = 1.6  # the view spans this many times the hole's angular size
    max_fov: float = 120.0  # degrees; wider holes go to the fallback
    density: float = 0.0  # view pixels per panorama pixel, views packed into canvases (see above); 0: each hole its own input_size view

PACK_GAP = 8  # pixels of its own reflection round each packed view (no view borrows context from its neighbour)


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


def view_size(view: TangentView, width: int, input_size: int, density: float) -> int:
    """A hole's view side: ``input_size`` (density 0); else ``density`` x the panorama's angular resolution at
    the view's centre (focal = density x width / 2 pi), at least 32 px, and ``input_size`` when it would not
    leave room for a neighbour's ``PACK_GAP`` (such a view is filled alone, as the reference fills it)."""
    if density <= 0:
        return input_size
    side = int(np.ceil(2.0 * np.tan(np.radians(view.fov) / 2.0) * density * width / (2.0 * np.pi)))
    return input_size if side > input_size - 2 * PACK_GAP else max(32, side)


def pack_views(fill, faces: list[np.ndarray],  # [S_i, S_i, 3] uint8 views
               masks: list[np.ndarray],  # [S_i, S_i] bool, True = fill
               canvas: int, gap: int = PACK_GAP) -> list[np.ndarray]:  # the filled views
    """``fill(image, mask)`` once per ``canvas`` x ``canvas`` mosaic of views (shelves, the largest first),
    each view inside ``gap`` pixels of its own reflection (its mask reflected too, so nothing masked
    counts as context). A view as large as the canvas is filled alone, exactly as one call on it."""
    order = sorted(range(len(faces)), key=lambda i: -faces[i].shape[0])
    groups: list[list[tuple[int, int, int]]] = []  # per canvas: (view, row, column) of its slot's corner
    shelf: list = []  # the open canvas: [group index, shelf top, shelf height, next column]
    for i in order:
        s = faces[i].shape[0]
        if s + 2 * gap > canvas:
            groups.append([(i, 0, 0)])
            continue
        slot = s + 2 * gap
        if shelf and shelf[3] + slot > canvas:  # this shelf is full: the next one below
            shelf[1], shelf[2], shelf[3] = shelf[1] + shelf[2], slot, 0
        if not shelf or shelf[1] + slot > canvas:  # this canvas is full: a new one
            groups.append([])
            shelf = [len(groups) - 1, 0, slot, 0]
        groups[shelf[0]].append((i, shelf[1], shelf[3]))
        shelf[3] += slot
    out: list[np.ndarray | None] = [None] * len(faces)
    for group in groups:
        if len(group) == 1 and faces[group[0][0]].shape[0] + 2 * gap > canvas:
            i = group[0][0]
            out[i] = fill(faces[i], masks[i]) if masks[i].any() else faces[i]
            continue
        image = np.zeros((canvas, canvas, 3), np.uint8)
        hole = np.zeros((canvas, canvas), bool)
        for i, y, x in group:
            s = faces[i].shape[0]
            image[y:y + s + 2 * gap, x:x + s + 2 * gap] = cv2.copyMakeBorder(faces[i], gap, gap, gap, gap, cv2.BORDER_REFLECT)
            hole[y:y + s + 2 * gap, x:x + s + 2 * gap] = cv2.copyMakeBorder(masks[i].astype(np.uint8), gap, gap, gap, gap,
                                                                            cv2.BORDER_REFLECT).astype(bool)
        filled = fill(image, hole) if hole.any() else image
        for i, y, x in group:
            s = faces[i].shape[0]
            out[i] = np.where(masks[i][..., None], filled[y + gap:y + gap + s, x + gap:x + gap + s], faces[i])
    return out


def view_samples(view_image: np.ndarray,  # [S, S, 3] a filled view
                 view: TangentView, d: np.ndarray,  # [K, 3] unit directions of ERP pixels
                 ) -> tuple[np.ndarray, np.ndarray]:  # [K, 3] the view resampled there (``view_to_erp``), [K] inside the view
    n = len(d)
    cols = max(1, min(n, REMAP_COLS))  # OpenCV's remap takes maps under 32767 rows: the samples as a grid of rows
    rows = -(-n // cols)
    grid = np.concatenate([d, np.repeat(d[-1:], rows * cols - n, axis=0)]).reshape(rows, cols, 3) if n else d.reshape(0, 1, 3)
    fp = direction_footprint(view, view_image.shape[0], grid)
    return view_to_erp(view_image, fp).reshape(rows * cols, -1)[:n], fp.inside.reshape(-1)[:n]


REMAP_COLS = 1024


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
                      density: float | None = None) -> tuple[np.ndarray, np.ndarray, list[dict]]:
        """-> (filled ERP, the pixels the network filled, one record per hole: its pixels, the view it was
        filled in, or why the network left it -- the caller fills those and says with what). ``density``
        (default: the config's): 0 fills every hole in its own ``input_size`` view, one network call each
        (the reference); > 0 sizes each view at that many view pixels per panorama pixel and packs the
        views into ``input_size`` canvases, one call a canvas (``pack_views``)."""
        h, w = mask.shape
        density = self.config.density if density is None else density
        out = rgb.copy()
        done = np.zeros_like(mask)
        records: list[dict] = []
        jobs: list[tuple[np.ndarray, np.ndarray, TangentView, dict]] = []  # (hole, its pixels' directions, view, record)
        _, comp = seam_components(mask)  # a hole crossing the seam in several pieces is one hole
        for label in np.unique(comp[mask]):
            hole = mask & (comp == label)
            rows, cols = np.nonzero(hole)
            d = erp_to_directions(cols, rows, w, h)  # = erp_pixel_directions(w, h)[hole], for the hole's pixels only
            record = {"pixels": int(hole.sum()), "method": self.method}
            records.append(record)
            view = view_for_hole(d, self.config.margin)
            if view is None:
                record.update(method=None, reason="the hole surrounds the viewer (no single view holds it)")
                continue
            if view.fov > self.config.max_fov:
                record.update(method=None, reason=f"needs a {view.fov:.0f} deg view, wider than max_fov {self.config.max_fov:g}")
                continue
            jobs.append((hole, d, view, record))
        sizes = [view_size(view, w, self.config.input_size, density) for _, _, view, _ in jobs]
        faces = [erp_to_view(rgb, view, size) for (_, _, view, _), size in zip(jobs, sizes)]
        face_masks = [cv2.dilate(erp_to_view(hole.astype(np.uint8), view, size, cv2.INTER_NEAREST), np.ones((3, 3), np.uint8)).astype(bool)
                      for (hole, _, view, _), size in zip(jobs, sizes)]
        if density > 0:
            filled_views = pack_views(self.fill_view, faces, face_masks, self.config.input_size)
        else:
            filled_views = [self.fill_view(face, m) for face, m in zip(faces, face_masks)]
        for (hole, d, view, record), size, filled in zip(jobs, sizes, filled_views):
            values, inside = view_samples(filled, view, d)
            take = np.zeros_like(hole)
            take[hole] = inside
            out[take] = values[inside]
            done |= take
            record["view"] = {"yaw": round(view.yaw, 2), "pitch": round(view.pitch, 2), "fov": round(view.fov, 2), "size": size}
            if (hole & ~take).any():
                record["outside_view_pixels"] = int((hole & ~take).sum())
        return out, done, records
