"""Stage "superres": x2 super-resolution of the far layers before lifting (LayerPano3D's Stage II step:
distant textures blur as the viewer walks towards them, so those layers get twice the pixels).

A layer is far when the median depth of its own pixels is at least ``min_depth_m`` (the background,
layer 0, is judged over all its pixels). Its completed panorama P_l goes through the upscaler
(``strata.backends.ncnn.superres``) with ERP padding, so the network sees the sphere's neighbours
rather than an image border:
- the seam: ``pad`` columns wrap round from the other side (longitude is periodic);
- the poles: ``pad`` rows continue over the pole, i.e. row -1-i is row i turned 180 degrees in longitude
  (the same for the bottom), which is what lies beyond the pole on the sphere;
then the padding is cropped off the x2 result. Its depth D_l is upsampled bilinearly where it is smooth
and by nearest neighbour across depth edges (no depths mixed between surfaces), with the same padding;
its own mask by nearest neighbour. Near layers, the objects and every other stage keep the panorama's
resolution: the lift takes each layer at its own size (``lift.max_width`` caps the x2: a panorama wider
than half of it is left as it is, and the record says so).

What was done is recorded in layers/layers.json ("superres") and scene.json's metrics (superres.*).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..bundle.atomic import write_bytes_atomic
from ..ops.tangent import wrap_pad
from .errors import StageError

METHODS = ("off", "bicubic", "realesrgan", "realcugan")
EDGE_RATIO = 1.05  # neighbouring depths differing by more than this ratio are an edge: nearest, not bilinear


@dataclass(frozen=True)
class SuperResConfig:
    method: str = "off"  # "off", "bicubic" (the control: pixels without learned detail), "realesrgan", "realcugan"
    model: str = ""  # the method's model ("": its default, strata.backends.ncnn.superres.DEFAULT_MODEL)
    min_depth_m: float = 3.0  # layers whose own pixels' median depth is at least this are super-resolved
    pad: int = 16  # input pixels of seam / pole padding the network sees (cropped off afterwards)

    def validate(self) -> None:
        if self.method not in METHODS:
            raise StageError("superres.method", f"{self.method!r} must be one of {METHODS}")
        if not np.isfinite(self.min_depth_m) or self.min_depth_m < 0:
            raise StageError("superres.min_depth_m", f"{self.min_depth_m} must be a finite depth >= 0 (metres)")
        if not 0 <= self.pad <= 256:
            raise StageError("superres.pad", f"{self.pad} must be within 0..256 pixels")


@dataclass
class SuperResResult:
    rgb: list[np.ndarray]  # per layer, [H, W, 3] or [2H, 2W, 3] for the super-resolved ones
    depth: list[np.ndarray]
    own: list[np.ndarray]
    report: dict = field(default_factory=dict)


def pad_erp(image: np.ndarray, pad: int) -> np.ndarray:
    """[H, W, ...] -> [H + 2 pad, W + 2 pad, ...]: wrapped round the seam, continued over the poles."""
    h, w = image.shape[:2]
    if w % 2:
        raise StageError("superres.width", f"an ERP image needs an even width (got {w})")
    if pad > min(h, w // 2):
        raise StageError("superres.pad", f"{pad} exceeds the image ({w} x {h}): at most {min(h, w // 2)}")
    return wrap_pad(image, pad) if pad else image.copy()


def pad_erp_reference(image: np.ndarray, pad: int) -> np.ndarray:
    """The slow twin of ``pad_erp``: each padded pixel's source found one at a time on the sphere."""
    h, w = image.shape[:2]
    out = np.empty((h + 2 * pad, w + 2 * pad) + image.shape[2:], image.dtype)
    for r in range(-pad, h + pad):
        for c in range(-pad, w + pad):
            row, col = r, c
            if row < 0:  # over the north pole: latitude mirrored, longitude + 180 degrees
                row, col = -1 - row, col + w // 2
            elif row >= h:
                row, col = 2 * h - 1 - row, col + w // 2
            out[r + pad, c + pad] = image[row, col % w]
    return out


def upscale_erp(image: np.ndarray, upscale2, pad: int) -> np.ndarray:
    """[H, W, 3] uint8 ERP -> [2H, 2W, 3] through ``upscale2`` (any [h, w, 3] -> [2h, 2w, 3]) with ERP padding."""
    out = upscale2(pad_erp(image, pad))
    h, w = image.shape[:2]
    return np.ascontiguousarray(out[2 * pad:2 * pad + 2 * h, 2 * pad:2 * pad + 2 * w])


def upsample_depth(depth: np.ndarray, edge_ratio: float = EDGE_RATIO) -> np.ndarray:
    """[H, W] metres -> [2H, 2W]: bilinear (ERP-padded by one pixel) where the 3 x 3 neighbourhood's depths
    stay within ``edge_ratio`` of each other, nearest neighbour elsewhere (and where depth is not finite)."""
    h, w = depth.shape
    d = depth.astype(np.float32)
    padded = pad_erp(d, 1)
    finite = np.isfinite(padded) & (padded > 0)
    safe = np.where(finite, padded, 1.0).astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    ratio = cv2.dilate(safe, kernel) / cv2.erode(safe, kernel)
    smooth = (ratio <= edge_ratio) & (cv2.erode(finite.astype(np.uint8), kernel) > 0)
    linear = cv2.resize(safe, (2 * (w + 2), 2 * (h + 2)), interpolation=cv2.INTER_LINEAR)[2:2 + 2 * h, 2:2 + 2 * w]
    near = np.repeat(np.repeat(d, 2, axis=0), 2, axis=1)
    keep = np.repeat(np.repeat(smooth[1:-1, 1:-1], 2, axis=0), 2, axis=1)
    return np.where(keep, linear, near).astype(np.float32)


def upsample_mask(mask: np.ndarray) -> np.ndarray:
    return np.repeat(np.repeat(mask, 2, axis=0), 2, axis=1)


def layer_depth(depth: np.ndarray, own: np.ndarray) -> float | None:
    """The median finite depth of a layer's own pixels (None when it has none)."""
    d = depth[own & np.isfinite(depth) & (depth > 0)]
    return float(np.median(d)) if d.size else None


def superres_layers(rgb: list[np.ndarray], depth: list[np.ndarray], own: list[np.ndarray], config: SuperResConfig,
                    max_width: int = 0, upscaler=None) -> SuperResResult:
    """The far layers at x2 (the others as given). ``upscaler``: an ``Upscaler`` already made (the default:
    ``make_upscaler(config.method, config.model)``, made only when some layer is far)."""
    config.validate()
    result = SuperResResult(list(rgb), list(depth), list(own), {"method": config.method, "model": config.model or None,
                                                                "min_depth_m": config.min_depth_m, "layers": []})
    if config.method == "off":
        return result
    w = rgb[0].shape[1]
    if max_width and 2 * w > max_width:
        result.report["note"] = f"not run: the panorama ({w} px) x2 exceeds lift.max_width ({max_width} px)"
        return result
    start = time.perf_counter()
    for layer, (d, m) in enumerate(zip(depth, own)):
        median = layer_depth(d, m)
        far = median is not None and median >= config.min_depth_m
        result.report["layers"].append({"index": layer, "median_depth_m": None if median is None else round(median, 3),
                                        "superres": bool(far)})
        if not far:
            continue
        if upscaler is None:
            from ..backends.ncnn.superres import make_upscaler
            upscaler = make_upscaler(config.method, config.model)
            result.report.update(upscaler.describe())
        t = time.perf_counter()
        result.rgb[layer] = upscale_erp(rgb[layer], upscaler.upscale2, config.pad)
        result.depth[layer] = upsample_depth(d)
        result.own[layer] = upsample_mask(m)
        result.report["layers"][-1].update({"size": [int(result.rgb[layer].shape[1]), int(result.rgb[layer].shape[0])],
                                            "seconds": round(time.perf_counter() - t, 3)})
    result.report["seconds"] = round(time.perf_counter() - start, 3)
    return result


def record_superres(folder: Path, report: dict) -> None:
    """Add the stage's record to layers/layers.json (rewritten atomically)."""
    path = Path(folder) / "layers" / "layers.json"
    manifest = json.loads(path.read_text())
    manifest["superres"] = report
    write_bytes_atomic(path, (json.dumps(manifest, indent=1) + "\n").encode())


def superres_metrics(report: dict) -> dict:
    """scene.json's flat metrics: the method, how many layers went x2, the seconds."""
    done = [x for x in report.get("layers", []) if x.get("superres")]
    return {"superres.method": report.get("method"), "superres.model": report.get("model"),
            "superres.layers": len(done), "superres.seconds": report.get("seconds", 0.0)}
