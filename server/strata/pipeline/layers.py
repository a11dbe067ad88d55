"""Stage "layers": instances + depth -> N + 1 depth layers (LayerPano3D's layer decomposition).

Each asset's depth is the 75th percentile of the depth inside its mask; the assets are clustered
in log depth with K-Means (OpenCV), and N, the number of asset layers, is chosen from the data:
the most clusters whose neighbouring centres are all at least ``min_gap`` apart (a ratio of
depths) and whose split lowers the within-cluster spread by at least ``min_gain``, bounded by
``max_layers``. A scene with no assets has only the background layer; assets at one depth share
one layer. Layer 0 is the background (every background instance); layers 1..N go from far to near.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .errors import StageError
from .segment import Segmentation, dilate


class LayerError(StageError):
    pass


@dataclass(frozen=True)
class LayerConfig:
    percentile: float = 75.0  # asset depth = this percentile of the depth in its mask (the paper's 75th)
    max_layers: int = 4  # at most this many asset layers (plus the background)
    min_gap: float = 1.35  # neighbouring layers' centre depths differ by at least this ratio
    min_gain: float = 0.3  # each extra layer must cut the within-layer log-depth variance by this share
    dilate_pixels: int = 0  # layer masks grow by this many pixels (0: width / 256, at least 2)
    seed: int = 0  # K-Means initialisation
    fixed_layers: int = 0  # ablation only: exactly this many asset layers (as the paper's fixed 3); 0 = from the data

    def validate(self) -> None:
        if not 0 < self.percentile <= 100:
            raise LayerError("layers.percentile", f"{self.percentile} must be within (0, 100]")
        if not 1 <= self.max_layers <= 16:
            raise LayerError("layers.max_layers", f"{self.max_layers} must be within 1..16")
        if self.min_gap <= 1:
            raise LayerError("layers.min_gap", f"{self.min_gap} must be > 1 (a ratio of depths)")


@dataclass
class LayerPlan:
    count: int  # N + 1 layers (background included)
    asset_layer: dict[int, int]  # instance id -> layer (1..N)
    asset_depth: dict[int, float]  # instance id -> its percentile depth, metres
    centres: list[float]  # metres, per asset layer 1..N
    masks: list[np.ndarray]  # [N + 1] bool [H, W]: layer 0 all True; layer l its assets' pixels, dilated
    raw_masks: list[np.ndarray]  # the same, undilated
    choice: dict  # how N was chosen: candidates with their centres, gaps and variance


def _kmeans_1d(values: np.ndarray, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    if k == 1:
        return np.zeros(len(values), np.int32), np.array([values.mean()])
    cv2.setRNGSeed(seed)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-6)
    data = values.reshape(-1, 1).astype(np.float32)
    _, labels, centres = cv2.kmeans(data, k, None, criteria, 8, cv2.KMEANS_PP_CENTERS)
    order = np.argsort(centres[:, 0])[::-1]  # far first
    rank = np.empty(k, np.int32)
    rank[order] = np.arange(k)
    return rank[labels[:, 0]], centres[order, 0].astype(np.float64)


def choose_layers(log_depths: np.ndarray, weights: np.ndarray, config: LayerConfig) -> tuple[np.ndarray, np.ndarray, dict]:
    """-> cluster per asset (0 = farthest), centres (log metres, far to near), the record of the choice."""
    distinct = len(np.unique(np.round(log_depths, 6)))
    best = (np.zeros(len(log_depths), np.int32), np.array([float(np.average(log_depths, weights=weights))]))
    total = float(np.average((log_depths - best[1][0]) ** 2, weights=weights))
    record = {"candidates": [{"k": 1, "centres_m": [round(float(np.exp(best[1][0])), 3)], "variance": round(total, 5), "accepted": True}]}
    prev_var = total
    for k in range(2, min(config.max_layers, distinct) + 1):
        labels, centres = _kmeans_1d(log_depths, k, config.seed)
        var = float(np.average((log_depths - centres[labels]) ** 2, weights=weights))
        gaps = -np.diff(centres)
        gap_ok = bool((gaps >= np.log(config.min_gap)).all()) and len(np.unique(labels)) == k
        gain_ok = prev_var > 0 and (prev_var - var) / prev_var >= config.min_gain
        accepted = gap_ok and gain_ok
        record["candidates"].append({"k": k, "centres_m": [round(float(np.exp(c)), 3) for c in centres],
                                     "min_gap_ratio": round(float(np.exp(gaps.min())), 3), "variance": round(var, 5),
                                     "accepted": accepted})
        if not accepted:
            break
        best, prev_var = (labels, centres), var
    record["chosen"] = len(best[1])
    return best[0], best[1], record


def plan_layers(seg: Segmentation, depth: np.ndarray, config: LayerConfig = LayerConfig()) -> LayerPlan:
    config.validate()
    if depth.shape != seg.ids.shape:
        raise LayerError("depth", f"shape {depth.shape} does not match the segmentation {seg.ids.shape}")
    h, w = depth.shape
    assets = seg.assets()
    dil = config.dilate_pixels or max(2, w // 256)
    background = np.ones((h, w), bool)
    if not assets:
        return LayerPlan(1, {}, {}, [], [background], [background], {"candidates": [], "chosen": 0, "reason": "no assets"})
    flat_ids = seg.ids.ravel()
    flat_d = depth.ravel()
    order = np.argsort(flat_ids, kind="stable")
    sorted_ids = flat_ids[order]
    asset_depth: dict[int, float] = {}
    for inst in assets:
        lo, hi = np.searchsorted(sorted_ids, [inst.id, inst.id + 1])
        asset_depth[inst.id] = float(np.percentile(flat_d[order[lo:hi]], config.percentile)) if hi > lo else float("nan")
    ids = [i for i in asset_depth if np.isfinite(asset_depth[i])]
    log_d = np.log(np.array([asset_depth[i] for i in ids]))
    weights = np.array([max(1, next(a.pixels for a in assets if a.id == i)) for i in ids], np.float64)
    if config.fixed_layers:
        k = min(config.fixed_layers, len(np.unique(np.round(log_d, 6))))
        labels, centres = _kmeans_1d(log_d, k, config.seed)
        record = {"candidates": [], "chosen": k, "reason": f"fixed at {config.fixed_layers} (ablation)"}
    else:
        labels, centres, record = choose_layers(log_d, np.sqrt(weights), config)
    n = len(centres)
    asset_layer = {i: int(labels[k]) + 1 for k, i in enumerate(ids)}
    raw = [background]
    for layer in range(1, n + 1):
        members = [i for i in ids if asset_layer[i] == layer]
        raw.append(np.isin(seg.ids, members))
    masks = [background] + [dilate(m, dil) for m in raw[1:]]
    return LayerPlan(n + 1, asset_layer, asset_depth, [float(np.exp(c)) for c in centres], masks, raw, record)
