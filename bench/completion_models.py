"""Layer completion with and without MI-GAN: the membrane (harmonic, surface-guided) against MI-GAN in
tangent views, on the layered panorama's 8 procedural scenes (run: make bench; needs `make setup`'s
MI-GAN and LPIPS stamps).

Per scene (1024x512, 2x2 supersampled renders), depth, segmentation and the layer plan are made once
(estimated, as the pipeline runs by default; and with the oracle segmentation, which isolates the
completion), then each method fills the same holes. Scored inside each removed layer's own mask
against the render without those assets:
- PSNR over the removed pixels (pixel-weighted over the layers);
- LPIPS (AlexNet) per hole, on a tangent view centred on it where both images carry the ground truth
  outside the hole (only the fill differs), pixel-weighted;
- seconds of the completion stage, and the share of hole pixels MI-GAN filled (the rest: the membrane,
  as layers.json records).
Writes bench/results/completion_models.json and completion_models.png (per scene, the largest hole:
input | membrane | MI-GAN | ground truth).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layered_panorama import bench_scenes, stacked  # noqa: E402  the same 8 scenes as the layered bench
from run_meta import machine  # noqa: E402

from strata.backends.onnx.inpaint import view_for_hole  # noqa: E402
from strata.backends.procedural.render import render_erp  # noqa: E402
from strata.eval.layered import oracle_for, removed_gt_ids  # noqa: E402
from strata.eval.lpips import Lpips  # noqa: E402
from strata.ops.erp import erp_pixel_directions, seam_components  # noqa: E402
from strata.ops.tangent import erp_to_view  # noqa: E402
from strata.pipeline.complete import CompleteConfig, complete_layers  # noqa: E402
from strata.pipeline.layered import LayeredConfig, build_layered_panorama  # noqa: E402
from strata.pipeline.segment import SegmentConfig  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
METHODS = ("membrane", "migan")
INDOOR = {"living room", "bedroom", "kitchen", "office"}
VIEW = 224  # LPIPS view side, pixels


def hole_views(raw: np.ndarray, dirs: np.ndarray, min_pixels: int):
    _, comp = seam_components(raw)
    for label in np.unique(comp[raw]):
        hole = raw & (comp == label)
        if hole.sum() < min_pixels:
            continue
        view = view_for_hole(dirs[hole], 1.6)
        if view is not None and view.fov <= 150:
            yield hole, view


def score_layers(panoramas: list[np.ndarray], plan, truths: dict[int, np.ndarray], lpips: Lpips, dirs: np.ndarray) -> dict:
    n = plan.count - 1
    se = px = 0.0
    lp_sum = lp_px = 0.0
    for layer in range(n, 0, -1):
        raw = plan.raw_masks[layer]
        if not raw.any():
            continue
        gt, out = truths[layer], panoramas[layer - 1]
        err = (gt[raw].astype(np.float64) - out[raw].astype(np.float64)) ** 2
        se += err.sum()
        px += raw.sum()
        composite = np.where(raw[..., None], out, gt)
        pairs, weights = [], []
        for hole, view in hole_views(raw, dirs, 64):
            pairs.append((erp_to_view(gt, view, VIEW), erp_to_view(composite, view, VIEW)))
            weights.append(float(hole.sum()))
        if pairs:
            d = lpips.distances(pairs)
            lp_sum += float(np.dot(d, weights))
            lp_px += float(sum(weights))
    mse = se / max(px * 3, 1)
    return {"psnr": round(float(10 * np.log10(255.0 ** 2 / max(mse, 1e-12))), 3) if px else None,
            "lpips": round(lp_sum / lp_px, 4) if lp_px else None, "pixels": int(px)}


def per_hole(panoramas: dict[str, list[np.ndarray]], plan, truths: dict[int, np.ndarray]) -> list[dict]:
    """Each removed hole's pixels and each method's PSNR inside it (where a method is better, by size)."""
    rows = []
    for layer in range(plan.count - 1, 0, -1):
        _, comp = seam_components(plan.raw_masks[layer])
        for label in np.unique(comp[plan.raw_masks[layer]]):
            hole = comp == label
            gt = truths[layer][hole].astype(np.float64)
            row = {"layer": layer, "pixels": int(hole.sum())}
            for m, pans in panoramas.items():
                mse = float(np.mean((pans[layer - 1][hole].astype(np.float64) - gt) ** 2))
                row[m] = round(10 * np.log10(255.0 ** 2 / max(mse, 1e-12)), 2)
            rows.append(row)
    return rows


def truths_for(plan, desc, gt_ids, gt_rows, width: int) -> dict[int, np.ndarray]:
    n = plan.count - 1
    out = {}
    for layer in range(n, 0, -1):
        removed = np.zeros(gt_ids.shape, bool)
        for k in range(layer, n + 1):
            removed |= plan.raw_masks[k]
        out[layer] = render_erp(desc, width, 2, exclude=tuple(removed_gt_ids(gt_ids, gt_rows, removed))).rgb
    return out


def crop_row(name: str, rgb, plan, panoramas: dict[str, list[np.ndarray]], truths, dirs) -> Image.Image | None:
    best = None
    for layer in range(plan.count - 1, 0, -1):
        for hole, view in hole_views(plan.raw_masks[layer], dirs, 64):
            if best is None or hole.sum() > best[0]:
                best = (hole.sum(), layer, view)
    if best is None:
        return None
    _, layer, view = best
    tiles = [("input", erp_to_view(rgb, view, 256)), ("membrane", erp_to_view(panoramas["membrane"][layer - 1], view, 256)),
             ("MI-GAN", erp_to_view(panoramas["migan"][layer - 1], view, 256)), ("ground truth", erp_to_view(truths[layer], view, 256))]
    row = Image.new("RGB", (4 * 256, 256 + 14), (20, 22, 26))
    draw = ImageDraw.Draw(row)
    for i, (text, tile) in enumerate(tiles):
        row.paste(Image.fromarray(tile), (i * 256, 14))
        draw.text((i * 256 + 4, 1), f"{name}: {text}" if i == 0 else text, fill=(230, 230, 230))
    return row


def summary(rows: list[dict], segmentation: str) -> dict:
    out = {}
    for cls, keep in (("indoor", lambda r: r["scene"] in INDOOR), ("outdoor", lambda r: r["scene"] not in INDOOR), ("all", lambda r: True)):
        sel = [r[segmentation] for r in rows if keep(r)]
        out[cls] = {}
        for m in METHODS:
            vals = [s[m] for s in sel]
            out[cls][m] = {k: round(float(np.median([v[k] for v in vals if v[k] is not None])), 4) for k in ("psnr", "lpips", "seconds")}
        out[cls]["migan_better_psnr"] = int(sum(s["migan"]["psnr"] > s["membrane"]["psnr"] for s in sel))
        out[cls]["migan_better_lpips"] = int(sum(s["migan"]["lpips"] < s["membrane"]["lpips"] for s in sel))
        out[cls]["scenes"] = len(sel)
    return out


def main(width: int = 1024) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    lpips = Lpips()
    dirs = erp_pixel_directions(width, width // 2)
    rows, crops = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name, folder, rgb, desc, gt_ids in bench_scenes(Path(tmp), width):
            gt_rows = json.loads((folder / "ground_truth" / "instances.json").read_text())
            row: dict = {"scene": name, "indoor": name in INDOOR}
            fast = CompleteConfig(method="membrane")  # the base build's own fill is not scored: each method refills below
            for seg_name, layered_config, oracle in (("estimated", LayeredConfig(complete=fast), None),
                                                     ("oracle_segment", LayeredConfig(segment=SegmentConfig(backend="oracle"), complete=fast),
                                                      oracle_for(folder, {"segment"}))):
                base = build_layered_panorama(rgb, layered_config, oracle)
                truths = truths_for(base.plan, desc, gt_ids, gt_rows, width)
                entry, panoramas = {"layers": base.count}, {}
                for method in METHODS:
                    t0 = time.perf_counter()
                    filled = complete_layers(rgb, base.plan, CompleteConfig(method=method), surfaces=base.depth_result.surfaces)
                    seconds = time.perf_counter() - t0
                    panoramas[method] = filled.panoramas
                    network = sum(h["pixels"] for h in filled.holes if h["method"] == method)
                    total = sum(h["pixels"] for h in filled.holes)
                    entry[method] = {**score_layers(filled.panoramas, base.plan, truths, lpips, dirs), "seconds": round(seconds, 3),
                                     "holes": len(filled.holes), "filled_by_method": round(network / max(total, 1), 4)}
                entry["holes"] = per_hole(panoramas, base.plan, truths)
                row[seg_name] = entry
                if seg_name == "oracle_segment":
                    crop = crop_row(name, rgb, base.plan, panoramas, truths, dirs)
                    if crop is not None:
                        crops.append(crop)
            rows.append(row)
            print(name, {k: {m: (v[m]["psnr"], v[m]["lpips"], v[m]["seconds"]) for m in METHODS}
                         for k, v in row.items() if isinstance(v, dict)}, flush=True)
    out = {"machine": machine(), "width": width,
           "summary": {"estimated": summary(rows, "estimated"), "oracle_segment": summary(rows, "oracle_segment")}, "scenes": rows}
    if crops:
        stacked(crops).save(RESULTS / "completion_models.png")
    (RESULTS / "completion_models.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out["summary"], indent=1))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1024)
