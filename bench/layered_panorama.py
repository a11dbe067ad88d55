"""The layered panorama on 8 procedural scenes, every stage against the ground truth (run: make bench).

Per scene (1024x512, 2x2 supersampled renders):
- depth: AbsRel / delta<1.25 (non-sky pixels) and sky recall, with and without edge-aware smoothing;
- segmentation: best-match IoU per ground-truth asset and the share recovered, on the estimated depth
  and on the oracle depth (how much segmentation suffers from depth errors);
- layers: N and how it was chosen (the K-Means candidates, their centre gaps and spread);
- completion: PSNR inside each removed layer's mask against the render without those assets, for
  the default (complete.method: MI-GAN, see bench/completion_models.py), the membrane (surface-guided, shadows removed), FSR and Telea with the same guidance,
  and the baselines (mean colour, flat Telea) -- with estimated and with oracle segmentation;
- depth alignment: violations of the behind-the-asset invariant and AbsRel of the filled depth;
- seconds per stage at 1024x512 and 2048x1024.
Writes bench/results/layered_panorama.json and one PNG per stage (layered_{depth,segment,complete,align}.png).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from strata.eval.layered import completion_metrics, depth_metrics, oracle_for, segmentation_metrics
from strata.pipeline.complete import CompleteConfig
from strata.pipeline.depth import DepthConfig
from strata.pipeline.layered import LayeredConfig, build_layered_panorama, depth_image, instance_image
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama
from strata.pipeline.segment import SegmentConfig

RESULTS = Path(__file__).resolve().parent / "results"
PROMPTS = {
    "living room": "a cozy living room with a sofa, an armchair, a coffee table and plants",
    "bedroom": "a bedroom with a bed, a nightstand, a wardrobe and a lamp",
    "kitchen": "a kitchen with a counter, a fridge, stools and a table",
    "office": "an office with desks, chairs, shelves and a plant",
    "street": "a city street with trees, cars and benches",
    "forest": "a pine forest with rocks, a tent and trees",
    "beach": "a beach with palm trees, boats and rocks",
    "snowy mountains": "alpine mountains with pines and a cabin",
}


def render_prompt(folder: Path, prompt: str, width: int, seed: int = 7) -> np.ndarray:
    """The bench scenes' panorama: the procedural generator at 2x supersampling, written to ``folder``
    (with its ground truth); -> the [H, W, 3] uint8 panorama as stored."""
    config = PanoramaConfig(width=width, supersample=2)
    write_panorama(folder, generate_panorama(prompt, seed, config), config)
    with Image.open(folder / "panorama.png") as im:
        return np.asarray(im.convert("RGB"))


def bench_scenes(tmp: Path, width: int):
    """-> (name, folder, panorama, scene description, ground-truth instance ids) for each of PROMPTS."""
    for name, prompt in PROMPTS.items():
        folder = tmp / name.replace(" ", "_")
        rgb = render_prompt(folder, prompt, width)
        desc, _, gt_ids = read_ground_truth(folder)
        yield name, folder, rgb, desc, gt_ids


def stacked(rows: list[Image.Image]) -> Image.Image:
    """A contact sheet: the bench's figure rows (one per scene, equal widths) top to bottom."""
    sheet = Image.new("RGB", (rows[0].width, sum(r.height for r in rows)))
    y = 0
    for r in rows:
        sheet.paste(r, (0, y))
        y += r.height
    return sheet


def weighted(rows: list[dict], key: str) -> float | None:
    rows = [r for r in rows if r.get(key) is not None and np.isfinite(r[key])]
    total = sum(r["pixels"] for r in rows)
    return round(sum(r[key] * r["pixels"] for r in rows) / total, 3) if total else None


def completion_summary(rows: list[dict]) -> dict:
    return {"layers": rows, **{k: weighted(rows, k) for k in ("psnr", "psnr_mean_fill", "psnr_telea_flat", "depth_absrel", "violations")}}


def label(im: np.ndarray, text: str) -> Image.Image:
    pil = Image.fromarray(im).resize((384, 192), Image.BILINEAR)
    ImageDraw.Draw(pil).text((4, 2), text, fill=(255, 255, 255))
    return pil


def grid(rows: list[list[Image.Image]], path: Path) -> None:
    cols = max(len(r) for r in rows)
    canvas = Image.new("RGB", (cols * 384, len(rows) * 192), (20, 22, 26))
    for r, row in enumerate(rows):
        for c, im in enumerate(row):
            canvas.paste(im, (c * 384, r * 192))
    canvas.save(path)


def error_image(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    from matplotlib import colormaps

    rel = np.clip(np.abs(pred - gt) / np.maximum(gt, 1e-3), 0, 1)
    rel[gt >= 1000] = 0
    return (colormaps["magma"](rel)[..., :3] * 255).astype(np.uint8)


def main(width: int = 1024) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    generate_panorama("warm-up", 0, PanoramaConfig(width=64, supersample=1))
    build_layered_panorama(np.asarray(generate_panorama("warm-up", 0, PanoramaConfig(width=128, supersample=1)).rgb))
    scenes, figs = [], {"depth": [], "segment": [], "complete": [], "align": []}
    with tempfile.TemporaryDirectory() as tmp:
        for name, prompt in PROMPTS.items():
            row: dict = {"scene": name, "prompt": prompt}
            timings = {}
            for w in (width, 2 * width):
                folder = Path(tmp) / f"{name.replace(' ', '_')}_{w}"
                rgb = render_prompt(folder, prompt, w)
                t0 = time.perf_counter()
                layered = build_layered_panorama(rgb)
                timings[f"{w}x{w // 2}"] = {**layered.seconds, "total": round(time.perf_counter() - t0, 3)}
                if w == width:
                    main_folder, main_layered, main_rgb = folder, layered, rgb
            folder, layered, rgb = main_folder, main_layered, main_rgb
            desc, gt_depth, gt_ids, = read_ground_truth(folder)
            gt_rows = json.loads((folder / "ground_truth" / "instances.json").read_text())
            min_px = int(2e-4 * gt_ids.size)
            row["seconds"] = timings
            row["layers"] = {"count": layered.count, "assets": len(layered.segmentation.assets()), "choice": layered.plan.choice,
                             "indoor": layered.depth_result.indoor}
            raw = build_layered_panorama(rgb, LayeredConfig(depth=DepthConfig(smoothing="none")))
            row["depth"] = {"geometric": depth_metrics(layered.depth_result.depth, gt_depth),
                            "geometric_unsmoothed": depth_metrics(raw.depth_result.depth, gt_depth)}
            seg = segmentation_metrics(layered.segmentation.ids, gt_ids, gt_rows, min_px)
            oracle_depth = build_layered_panorama(rgb, LayeredConfig(depth=DepthConfig(backend="oracle")), oracle_for(folder, {"depth"}))
            seg_od = segmentation_metrics(oracle_depth.segmentation.ids, gt_ids, gt_rows, min_px)
            row["segment"] = {"estimated_depth": {k: v for k, v in seg.items() if k != "per_asset"},
                              "oracle_depth": {k: v for k, v in seg_od.items() if k != "per_asset"}}
            row["complete"] = {"estimated": completion_summary(completion_metrics(layered, desc, gt_ids, gt_rows))}
            oracle_seg_config = LayeredConfig(segment=SegmentConfig(backend="oracle"))
            orc = oracle_for(folder, {"segment"})
            for method in ("membrane", "fsr", "telea"):
                cfg = replace(oracle_seg_config, complete=CompleteConfig(method=method))
                lp = build_layered_panorama(rgb, cfg, orc)
                row["complete"][f"oracle_segment_{method}"] = {**completion_summary(completion_metrics(lp, desc, gt_ids, gt_rows)),
                                                                "seconds": lp.seconds["complete"]}
                if method == "membrane":
                    oracle_seg = lp
            scenes.append(row)
            print(f"{name:16s} N={layered.count - 1} depth AbsRel {row['depth']['geometric']['absrel']:.3f} "
                  f"d1 {row['depth']['geometric']['delta1']:.3f} | seg IoU {seg['mean_best_iou']} rec {seg['recovered']} | "
                  f"complete {row['complete']['estimated']['psnr']} dB (mean {row['complete']['estimated']['psnr_mean_fill']}, "
                  f"telea {row['complete']['estimated']['psnr_telea_flat']}) | {timings}", flush=True)
            # figures
            bg = {i.id for i in layered.segmentation.instances if i.background}
            gt_bg = {r["id"] for r in gt_rows if r["background"]}
            figs["depth"].append([label(rgb, name), label(depth_image(layered.depth_result.depth), "estimated depth"),
                                  label(depth_image(np.minimum(gt_depth, 1500)), "ground truth"),
                                  label(error_image(layered.depth_result.depth, gt_depth), "relative error (0..100 %)")])
            figs["segment"].append([label(rgb, name), label(instance_image(layered.segmentation.ids, bg), f"segments ({len(layered.segmentation.assets())} assets)"),
                                    label(instance_image(gt_ids, gt_bg), "ground truth instances")])
            from strata.backends.procedural.render import render_erp
            from strata.eval.layered import removed_gt_ids
            removed = np.zeros(gt_ids.shape, bool)
            for k in range(1, oracle_seg.count):
                removed |= oracle_seg.plan.raw_masks[k]
            empty = render_erp(desc, rgb.shape[1], 2, exclude=tuple(removed_gt_ids(gt_ids, gt_rows, removed)))
            figs["complete"].append([label(rgb, name), label(layered.rgb[0], "background, estimated segments"),
                                     label(oracle_seg.rgb[0], "background, oracle segments"), label(empty.rgb, "ground truth, assets removed")])
            figs["align"].append([label(depth_image(oracle_seg.depth[0]), "background depth (oracle segments)"),
                                  label(depth_image(np.minimum(empty.depth, 1500)), "ground truth, assets removed"),
                                  label(error_image(oracle_seg.depth[0], empty.depth), "relative error")])
    summary = {}
    for key, path in (("depth_absrel", ("depth", "geometric", "absrel")), ("depth_delta1", ("depth", "geometric", "delta1")),
                      ("segment_iou", ("segment", "estimated_depth", "mean_best_iou")), ("segment_recovered", ("segment", "estimated_depth", "recovered")),
                      ("complete_psnr", ("complete", "estimated", "psnr")), ("complete_psnr_mean_fill", ("complete", "estimated", "psnr_mean_fill")),
                      ("complete_psnr_telea_flat", ("complete", "estimated", "psnr_telea_flat")),
                      ("oracle_segment_complete_psnr", ("complete", "oracle_segment_membrane", "psnr")),
                      ("oracle_segment_complete_psnr_mean_fill", ("complete", "oracle_segment_membrane", "psnr_mean_fill")),
                      ("oracle_segment_complete_psnr_telea_flat", ("complete", "oracle_segment_membrane", "psnr_telea_flat")),
                      ("align_violations", ("complete", "estimated", "violations")), ("align_absrel", ("complete", "estimated", "depth_absrel"))):
        vals = []
        for s in scenes:
            v = s
            for p in path:
                v = v.get(p) if isinstance(v, dict) else None
            if v is not None:
                vals.append(v)
        summary[key] = {"median": round(float(np.median(vals)), 3), "mean": round(float(np.mean(vals)), 3)} if vals else None
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": sys.version.split()[0]},
           "width": width, "summary": summary, "scenes": scenes}
    (RESULTS / "layered_panorama.json").write_text(json.dumps(out, indent=1) + "\n")
    for stage, rows in figs.items():
        grid(rows, RESULTS / f"layered_{stage}.png")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
