"""Scoring a layered panorama against the procedural generator's ground truth.

- depth: AbsRel and delta < 1.25 over pixels that are not sky (the sky has no finite depth to
  measure), and the share of sky pixels given the sky distance;
- segmentation: per ground-truth asset (non-background, at least ``min_pixels``), the best IoU of
  any predicted instance, and the share recovered (best IoU >= 0.5);
- completion: for each layer removed, PSNR inside that layer's own (undilated) mask against the
  generator's render with those assets (and their shadows) removed, for the chosen method and the
  baselines (mean colour fill, Telea on the flat ERP), all fed the same mask;
- depth alignment: the share of the removed asset's pixels whose filled depth is in front of it
  (must be 0) and AbsRel of the filled depth against the render with the assets removed.
"""

from __future__ import annotations

import numpy as np

from ..backends.procedural.render import render_erp
from ..backends.procedural.scene import SceneDescription
from ..ops.inpaint import mean_fill, telea_plain
from .harness import psnr

SKY_DEPTH = 1000.0  # ground truth beyond this is the sky dome


def depth_metrics(pred: np.ndarray, gt: np.ndarray) -> dict:
    valid = np.isfinite(gt) & (gt < SKY_DEPTH) & (gt > 0)
    p, g = pred[valid].astype(np.float64), gt[valid].astype(np.float64)
    ratio = np.maximum(p / g, g / p)
    sky = ~valid
    return {"absrel": float(np.mean(np.abs(p - g) / g)), "delta1": float(np.mean(ratio < 1.25)),
            "sky_recall": float(np.mean(pred[sky] >= SKY_DEPTH)) if sky.any() else None, "pixels": int(valid.sum())}


def segmentation_metrics(pred_ids: np.ndarray, gt_ids: np.ndarray, gt_rows: list[dict], min_pixels: int) -> dict:
    background = {r["id"] for r in gt_rows if r["background"]}
    n_pred = int(pred_ids.max()) + 1
    pred_area = np.bincount(pred_ids.ravel(), minlength=n_pred)
    rows = []
    for gid in np.unique(gt_ids):
        if gid in background or gid == 0:
            continue
        m = gt_ids == gid
        area = int(m.sum())
        if area < min_pixels:
            continue
        inter = np.bincount(pred_ids[m], minlength=n_pred)
        union = area + pred_area - inter
        iou = inter / np.maximum(union, 1)
        rows.append({"id": int(gid), "pixels": area, "iou": float(iou.max())})
    ious = np.array([r["iou"] for r in rows]) if rows else np.zeros(0)
    return {"assets": len(rows), "mean_best_iou": float(ious.mean()) if rows else None,
            "recovered": float(np.mean(ious >= 0.5)) if rows else None, "per_asset": rows}


def removed_gt_ids(gt_ids: np.ndarray, gt_rows: list[dict], removed: np.ndarray) -> list[int]:
    """Ground-truth assets mostly (>= 50 %) inside the removed mask."""
    out = []
    for r in gt_rows:
        if r["background"]:
            continue
        m = gt_ids == r["id"]
        if m.any() and (m & removed).sum() >= 0.5 * m.sum():
            out.append(int(r["id"]))
    return out


def completion_metrics(layered, desc: SceneDescription, gt_ids: np.ndarray, gt_rows: list[dict], supersample: int = 2) -> list[dict]:
    """One row per removed layer l (N..1): P_{l-1} and D_{l-1} against the render without layers >= l."""
    w = layered.rgb[-1].shape[1]
    rows = []
    n = layered.count - 1
    for layer in range(n, 0, -1):
        removed_union = np.zeros(gt_ids.shape, bool)
        for k in range(layer, n + 1):
            removed_union |= layered.plan.raw_masks[k]
        exclude = removed_gt_ids(gt_ids, gt_rows, removed_union)
        gt = render_erp(desc, w, supersample, exclude=tuple(exclude))
        raw = layered.plan.raw_masks[layer]
        hole = layered.masks[layer]
        source = layered.rgb[layer]
        entry = {"layer": layer, "gt_assets_removed": len(exclude), "pixels": int(raw.sum())}
        if raw.any():
            entry["psnr"] = psnr(gt.rgb[raw], layered.rgb[layer - 1][raw])
            entry["psnr_mean_fill"] = psnr(gt.rgb[raw], mean_fill(source, hole)[raw])
            entry["psnr_telea_flat"] = psnr(gt.rgb[raw], telea_plain(source, hole)[raw])
            filled = layered.depth[layer - 1][raw].astype(np.float64)
            asset = layered.depth[layer][raw].astype(np.float64)
            g = gt.depth[raw].astype(np.float64)
            finite = np.isfinite(g) & (g < SKY_DEPTH)
            entry["violations"] = float(np.mean(filled < asset))
            entry["depth_absrel"] = float(np.mean(np.abs(filled[finite] - g[finite]) / g[finite])) if finite.any() else None
        rows.append(entry)
    return rows


def oracle_for(folder, parts: set[str]):
    """An ``Oracle`` fed from a procedural scene folder's ground truth, for the named stages only."""
    import json
    from pathlib import Path

    from ..pipeline.layered import Oracle
    from ..pipeline.panorama import read_ground_truth

    folder = Path(folder)
    if not (folder / "ground_truth" / "scene_description.json").is_file():
        raise ValueError(f"oracle: {folder} has no ground_truth/ (only procedural scenes carry one)")
    desc, depth, ids = read_ground_truth(folder)
    rows = json.loads((folder / "ground_truth" / "instances.json").read_text())
    width = ids.shape[1]

    def completion(plan, layer: int) -> np.ndarray:
        removed = np.zeros(ids.shape, bool)
        for k in range(layer + 1, plan.count):
            removed |= plan.raw_masks[k]
        return render_erp(desc, width, 2, exclude=tuple(removed_gt_ids(ids, rows, removed))).rgb

    return Oracle(depth=depth if "depth" in parts else None, instances=(ids, rows) if "segment" in parts else None,
                  completion=completion if "complete" in parts else None)
