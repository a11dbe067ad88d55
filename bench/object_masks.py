"""Object masks with and without U²-Net-p refinement, against the generator's ground-truth instances.

The same 8 procedural scenes as bench/layered_panorama.py (1024x512, seed 7), the default pipeline
(estimated depth and segmentation; the layers filled by the membrane, as when this was measured); the objects stage runs twice on the same layered panorama,
``refine.method`` "none" and "u2netp". Per extracted object, the ground-truth instance holding most
of its pixels: a background one (floor, wall, ground, sky) or none makes it a false object (a floor
patch, a shelf board); otherwise precision (its pixels on that instance), recall (of the instance's
visible pixels) and IoU. Ground-truth objects no extracted object matches at IoU >= 0.3 are missed.
Writes bench/results/object_masks.json and object_masks.png (per scene the largest refined object:
view | saliency | mask before | after | ground truth).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layered_panorama import bench_scenes, stacked  # noqa: E402
from run_meta import machine  # noqa: E402

from strata.backends.onnx.inpaint import view_for_hole  # noqa: E402
from strata.backends.onnx.saliency import SaliencyModel  # noqa: E402
from strata.ops.erp import erp_pixel_directions  # noqa: E402
from strata.ops.tangent import erp_to_view  # noqa: E402
from strata.pipeline.build import layers_instances  # noqa: E402
from strata.pipeline.complete import CompleteConfig  # noqa: E402
from strata.pipeline.layered import LayeredConfig, build_layered_panorama  # noqa: E402
from strata.pipeline.object_masks import MaskRefineConfig  # noqa: E402
from strata.pipeline.objects import ObjectConfig, extract_objects  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
INDOOR = {"living room", "bedroom", "kitchen", "office"}
VARIANTS = ("none", "u2netp")


def score_objects(objects, gt_ids: np.ndarray, background: set[int], min_pixels: int) -> dict:
    rows, matched = [], set()
    for obj in objects:
        ids, counts = np.unique(gt_ids[obj.mask], return_counts=True)
        gid = int(ids[np.argmax(counts)])
        if gid == 0 or gid in background:
            rows.append({"id": obj.id, "false": True, "gt": gid, "pixels": int(obj.mask.sum())})
            continue
        gt = gt_ids == gid
        inter = float((obj.mask & gt).sum())
        p, r, iou = inter / obj.mask.sum(), inter / gt.sum(), inter / float((obj.mask | gt).sum())
        if iou >= 0.3:
            matched.add(gid)
        rows.append({"id": obj.id, "false": False, "gt": gid, "precision": round(p, 4), "recall": round(r, 4), "iou": round(iou, 4),
                     "pixels": int(obj.mask.sum())})
    real = [r for r in rows if not r["false"]]
    gt_objects = {int(i) for i, c in zip(*np.unique(gt_ids, return_counts=True)) if i and i not in background and c >= min_pixels}
    return {"objects": len(rows), "false_objects": sum(r["false"] for r in rows), "matched": len(matched & gt_objects),
            "missed": len(gt_objects - matched), "gt_objects": len(gt_objects),
            **{k: round(float(np.mean([r[k] for r in real])), 4) if real else None for k in ("precision", "recall", "iou")},
            "rows": rows}


def figure_row(name, rgb_layers, before, after, gt_ids, dirs, model) -> Image.Image | None:
    by_id = {o.id: o for o in before.objects}
    pairs = [(by_id[o.id], o) for o in after.objects if o.id in by_id and (by_id[o.id].mask != o.mask).any()]
    if not pairs:
        return None
    b, a = max(pairs, key=lambda p: p[0].mask.sum())
    view = view_for_hole(dirs[b.mask], 1.5)
    ids, counts = np.unique(gt_ids[b.mask], return_counts=True)
    gt = gt_ids == ids[np.argmax(counts)]
    face = erp_to_view(rgb_layers[b.layer], view, 256)
    sal = (model.saliency(face) * 255).astype(np.uint8)
    tiles = [face, np.stack([sal] * 3, -1)]
    for m in (b.mask, a.mask, gt):
        mv = erp_to_view(m.astype(np.uint8) * 255, view, 256)
        tiles.append(np.stack([mv] * 3, -1))
    row = Image.new("RGB", (5 * 256, 270), (20, 22, 26))
    draw = ImageDraw.Draw(row)
    for i, (t, text) in enumerate(zip(tiles, (f"{name}: {b.id}", "U2-Net-p saliency", "mask before", "refined", "ground truth"))):
        row.paste(Image.fromarray(t), (i * 256, 14))
        draw.text((i * 256 + 4, 1), text, fill=(230, 230, 230))
    return row


def summary(rows: list[dict]) -> dict:
    out = {}
    for cls, keep in (("indoor", lambda r: r["indoor"]), ("outdoor", lambda r: not r["indoor"]), ("all", lambda r: True)):
        sel = [r for r in rows if keep(r)]
        out[cls] = {}
        for v in VARIANTS:
            s = [r[v] for r in sel]
            out[cls][v] = {"objects": sum(x["objects"] for x in s), "false_objects": sum(x["false_objects"] for x in s),
                           "matched": sum(x["matched"] for x in s), "missed": sum(x["missed"] for x in s),
                           **{k: round(float(np.mean([x[k] for x in s if x[k] is not None])), 4) for k in ("precision", "recall", "iou")},
                           "seconds": round(float(np.median([x["seconds"] for x in s])), 3)}
    return out


def main(width: int = 1024) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    dirs = erp_pixel_directions(width, width // 2)
    model = SaliencyModel()
    rows, figs = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name, folder, rgb, desc, gt_ids in bench_scenes(Path(tmp), width):
            background = {o.id for o in desc.objects if o.background}
            layered = build_layered_panorama(rgb, LayeredConfig(complete=CompleteConfig(method="membrane")))  # as measured
            instances = layers_instances(layered)
            row: dict = {"scene": name, "indoor": name in INDOOR}
            extractions = {}
            for variant in VARIANTS:
                cfg = replace(ObjectConfig(completion="front_only"), refine=MaskRefineConfig(method=variant))
                t0 = time.perf_counter()
                ex = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids, instances,
                                     layered.depth_result.depth, cfg, layered.depth_result.indoor)
                seconds = time.perf_counter() - t0
                extractions[variant] = ex
                row[variant] = {**score_objects(ex.objects, gt_ids, background, int(1e-3 * gt_ids.size)), "seconds": round(seconds, 3),
                                "candidates": [c for c in ex.candidates if "refine" in c]}
            rows.append(row)
            fig = figure_row(name, layered.rgb, extractions["none"], extractions["u2netp"], gt_ids, dirs, model)
            if fig is not None:
                figs.append(fig)
            print(name, {v: {k: row[v][k] for k in ("objects", "false_objects", "matched", "missed", "precision", "recall", "iou", "seconds")}
                         for v in VARIANTS}, flush=True)
    if figs:
        stacked(figs).save(RESULTS / "object_masks.png")
    out = {"machine": machine(), "width": width, "summary": summary(rows), "scenes": rows}
    (RESULTS / "object_masks.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out["summary"], indent=1))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1024)
