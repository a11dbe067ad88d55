"""Stage "segment": ERP RGB + depth -> instances (mask, label, background flag); every pixel belongs to one.

Backends:
- ``superpixel`` (default, offline): SLIC superpixels merged where colour is similar and depth is
  continuous across their shared boundary (never across a depth discontinuity); segments are
  background when they are the enclosing surfaces the depth stage found (sky, floor / ground,
  ceiling, walls: at the layout's depth) or farther than ``far_background``; adjacent foreground
  segments at one depth are one asset (a sofa's cushions and frame). The graph joins the wrap seam
  and the poles, so an asset crossing u = 0 is one asset.
- ``onnx``: a Mask2Former-style panoptic graph (query class logits + query mask logits), with a
  configurable list of class names and of background classes (the LayerPano3D / ADE20K list);
- ``transformers``: the same from a transformers Mask2Former / OneFormer model (local weights);
- ``oracle``: the generator's instance ids (ablations only).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..backends.onnx.panoptic import ADE20K_BACKGROUND, OnnxPanopticConfig, OnnxPanopticModel
from ..backends.transformers.panoptic import TransformersPanopticConfig, TransformersPanopticModel
from ..ops import depth_prior
from ..ops.superpixels import UnionFind, adjacency, region_stats, relabel, slic_labels
from .depth import DepthResult
from .errors import StageError

BACKENDS = ("superpixel", "onnx", "transformers", "oracle")


class SegmentError(StageError):
    pass


@dataclass(frozen=True)
class SegmentConfig:
    backend: str = "superpixel"  # "superpixel" | "onnx" | "transformers" | "oracle" (ground truth; ablations only)
    region_size: int = 0  # SLIC region size in pixels; 0: width / 128
    merge_delta_e: float = 10.0  # CIELAB distance below which neighbouring superpixels may merge
    depth_jump: float = 0.06  # |log depth| step across a boundary that splits (about 6 %)
    far_background: float = 150.0  # metres: segments farther than this are background (mountains, skyline)
    asset_join: float = 1.0  # foreground segments join when their shared edge is this share of the smaller's side
    min_asset_fraction: float = 2e-4  # assets smaller than this share of the sphere are left in the background
    onnx: OnnxPanopticConfig = field(default_factory=OnnxPanopticConfig)
    transformers: TransformersPanopticConfig = field(default_factory=TransformersPanopticConfig)  # backend "transformers"
    background_classes: tuple[str, ...] = ADE20K_BACKGROUND  # onnx / transformers: labels that are background

    def validate(self) -> None:
        if self.backend not in BACKENDS:
            raise SegmentError("segment.backend", f"unknown '{self.backend}' (available: {', '.join(BACKENDS)})")
        if not 0 < self.depth_jump < 1:
            raise SegmentError("segment.depth_jump", f"{self.depth_jump} must be within (0, 1)")
        if not 0 <= self.min_asset_fraction < 0.5:
            raise SegmentError("segment.min_asset_fraction", f"{self.min_asset_fraction} must be within [0, 0.5)")


@dataclass
class Instance:
    id: int  # > 0, the value in Segmentation.ids
    label: str
    background: bool
    pixels: int
    score: float = 1.0


@dataclass
class Segmentation:
    ids: np.ndarray  # [H, W] int32 instance id per pixel (every pixel assigned; ids from 1)
    instances: list[Instance]
    backend: str
    seconds: float

    def assets(self) -> list[Instance]:
        return [i for i in self.instances if not i.background]

    def to_json(self) -> list[dict]:
        return [{"id": i.id, "label": i.label, "background": i.background, "pixels": i.pixels, "score": round(i.score, 4)}
                for i in self.instances]


def _boundary_jumps(labels: np.ndarray, log_d: np.ndarray, n: int) -> dict[int, float]:
    """Median |log depth| step across the shared boundary of each pair of touching regions (keys a * n + b, a < b)."""
    h, w = labels.shape
    la = [labels[:, :-1].ravel(), labels[:-1, :].ravel(), labels[:, -1]]
    lb = [labels[:, 1:].ravel(), labels[1:, :].ravel(), labels[:, 0]]
    da = [log_d[:, :-1].ravel(), log_d[:-1, :].ravel(), log_d[:, -1]]
    db = [log_d[:, 1:].ravel(), log_d[1:, :].ravel(), log_d[:, 0]]
    a, b = np.concatenate(la), np.concatenate(lb)
    jump = np.abs(np.concatenate(da) - np.concatenate(db))
    keep = a != b
    keys = np.minimum(a[keep], b[keep]).astype(np.int64) * n + np.maximum(a[keep], b[keep])
    jump = jump[keep]
    order = np.lexsort((jump, keys))
    keys, jump = keys[order], jump[order]
    uniq, start, counts = np.unique(keys, return_index=True, return_counts=True)
    med = jump[start + counts // 2]
    return dict(zip(uniq.tolist(), med.tolist()))


def segment_superpixels(rgb: np.ndarray, depth: DepthResult, config: SegmentConfig) -> tuple[np.ndarray, list[Instance]]:
    h, w = rgb.shape[:2]
    region = config.region_size or max(5, w // 128)
    labels = slic_labels(rgb, region)
    n = int(labels.max()) + 1
    stats = region_stats(labels, rgb)
    log_d = np.log(depth.depth.astype(np.float64))
    flat = labels.ravel()
    count = np.maximum(stats.count, 1)
    mean_log_d = np.bincount(flat, weights=log_d.ravel(), minlength=n) / count
    enclosing_class = np.isin(depth.classes, (depth_prior.SKY, depth_prior.GROUND, depth_prior.CEILING, depth_prior.WALL)).ravel()
    enclosing = np.bincount(flat, weights=enclosing_class.astype(np.float64), minlength=n) / count
    n_classes = len(depth_prior.CLASS_NAMES)
    class_votes = np.bincount(flat * n_classes + depth.classes.ravel(), minlength=n * n_classes).reshape(n, n_classes)
    region_class = class_votes.argmax(axis=1)  # the depth stage's reading of each superpixel
    pairs, _ = adjacency(labels)
    jumps = _boundary_jumps(labels, log_d, n)

    # 1. merge similar, depth-continuous superpixels (cheapest first)
    uf = UnionFind(n)
    delta_e = np.linalg.norm(stats.lab[pairs[:, 0]] - stats.lab[pairs[:, 1]], axis=1)
    jump = np.array([jumps.get(int(a) * n + int(b), abs(mean_log_d[a] - mean_log_d[b])) for a, b in pairs])
    order = np.argsort(delta_e / config.merge_delta_e + jump / config.depth_jump)
    for k in order:
        same_kind = region_class[pairs[k, 0]] == region_class[pairs[k, 1]]  # an armchair never merges into the floor
        if same_kind and delta_e[k] < config.merge_delta_e and jump[k] < config.depth_jump:
            uf.union(int(pairs[k, 0]), int(pairs[k, 1]))
    seg = uf.labels()

    # 2. background: enclosing surfaces, at the layout depth, or far away
    seg_ids, seg_of_region = np.unique(seg, return_inverse=True)
    m = len(seg_ids)
    weights = stats.count
    sw = np.maximum(np.bincount(seg_of_region, weights=weights, minlength=m), 1)
    seg_enclosing = np.bincount(seg_of_region, weights=weights * enclosing, minlength=m) / sw
    seg_log_d = np.bincount(seg_of_region, weights=weights * mean_log_d, minlength=m) / sw
    seg_solid = np.bincount(seg_of_region, weights=stats.weight, minlength=m)
    sphere = stats.weight.sum()
    # a segment the depth stage saw as standing structure is an asset even against a wall (a shelf,
    # a painting); one it saw as an enclosing surface is background, as is anything far away
    background = (seg_enclosing > 0.5) | (seg_log_d > np.log(config.far_background))
    background |= seg_solid < config.min_asset_fraction * sphere

    # 3. touching foreground segments are one asset where their shared boundary is long and smooth in
    #    depth (a sofa's cushions and frame), not where they merely meet (a table before a sofa)
    uf2 = UnionFind(m)
    shared: dict[tuple[int, int], list[float]] = {}
    for k in range(len(pairs)):
        sa, sb = int(seg_of_region[pairs[k, 0]]), int(seg_of_region[pairs[k, 1]])
        if sa != sb and not background[sa] and not background[sb]:
            key = (min(sa, sb), max(sa, sb))
            shared.setdefault(key, []).append(jump[k])
    perimeter = np.sqrt(np.maximum(seg_solid, 1e-12) / sphere) * w  # ~ side of a square of that area, pixels
    for (sa, sb), jumps_ab in shared.items():
        long_enough = len(jumps_ab) * region >= config.asset_join * min(perimeter[sa], perimeter[sb])
        if long_enough and float(np.median(jumps_ab)) < 0.5 * config.depth_jump:
            uf2.union(sa, sb)
    # background segments of one kind stay separate surfaces (floor, each wall), merged only by step 1
    asset_of = uf2.labels()
    final_of_region = asset_of[seg_of_region]
    ids_region, _ = relabel(final_of_region)
    ids = ids_region[labels] + 1
    k = int(ids.max())
    pix = np.bincount(ids.ravel(), minlength=k + 1)
    bg_of_final = np.zeros(k + 1, bool)
    np.logical_or.at(bg_of_final, ids_region + 1, background[seg_of_region])
    class_of_pixel = depth.classes.ravel()
    instances = []
    for i in range(1, k + 1):
        if bg_of_final[i]:
            cls = np.bincount(class_of_pixel[ids.ravel() == i], minlength=len(depth_prior.CLASS_NAMES))
            label = depth_prior.CLASS_NAMES[int(cls.argmax())]
            label = "far" if label == "vertical" else label
        else:
            label = "object"
        instances.append(Instance(i, label, bool(bg_of_final[i]), int(pix[i])))
    return ids.astype(np.int32), instances


def segment_onnx(rgb: np.ndarray, config: SegmentConfig) -> tuple[np.ndarray, list[Instance]]:
    model = TransformersPanopticModel(config.transformers) if config.backend == "transformers" else OnnxPanopticModel(config.onnx)
    ids, found = model.segment(rgb)
    bg = set(config.background_classes)
    return ids, [Instance(i, label, label in bg or label == "unknown", int((ids == i).sum()), score) for i, label, score in found]


def segment(rgb: np.ndarray, depth: DepthResult, config: SegmentConfig = SegmentConfig(),
            ground_truth: tuple[np.ndarray, list[dict]] | None = None) -> Segmentation:
    """``ground_truth`` (instance ids, instances.json rows) is read only by the ``oracle`` backend."""
    config.validate()
    if depth.depth.shape != rgb.shape[:2]:
        raise SegmentError("depth", f"shape {depth.depth.shape} does not match the image {rgb.shape[:2]}")
    start = time.perf_counter()
    if config.backend == "oracle":
        if ground_truth is None:
            raise SegmentError("segment.backend", "'oracle' needs the generator's instance ids (ablations only)")
        gt_ids, rows = ground_truth
        ids = np.asarray(gt_ids, np.int32)
        present = set(np.unique(ids).tolist())
        instances = [Instance(int(r["id"]), str(r["label"]), bool(r["background"]), int((ids == r["id"]).sum()))
                     for r in rows if r["id"] in present]
        if 0 in present:  # pixels that hit nothing: one background instance
            new = max(present) + 1
            ids = np.where(ids == 0, new, ids)
            instances.append(Instance(new, "sky", True, int((ids == new).sum())))
    elif config.backend in ("onnx", "transformers"):
        ids, instances = segment_onnx(rgb, config)
    else:
        ids, instances = segment_superpixels(rgb, depth, config)
    return Segmentation(ids, instances, config.backend, time.perf_counter() - start)


def dilate(mask: np.ndarray, pixels: int) -> np.ndarray:
    """Dilate a mask on the ERP, continuing across the wrap seam."""
    if pixels <= 0:
        return mask.copy()
    w = mask.shape[1]
    pad = min(w, pixels + 1)
    padded = np.concatenate([mask[:, w - pad:], mask, mask[:, :pad]], axis=1).astype(np.uint8)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pixels + 1, 2 * pixels + 1))
    return cv2.dilate(padded, kernel)[:, pad:pad + w].astype(bool)
