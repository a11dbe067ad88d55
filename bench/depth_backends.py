"""Depth backends against ground truth: the geometric priors (the default) vs FastDepth through the ONNX
backend, on procedural scenes (exact depth) and on the one shared real panorama that has depth.

    python bench/depth_backends.py [--width W] [--only NAME] [--fovs 100,65] [--seeds 0,1]

Methods: ``geometric`` (DepthConfig()); FastDepth through the ``fastdepth`` preset with tangent views of
F degrees (F > 90: the six cube faces; narrower: rings of views, strata.pipeline.depth.tangent_view_set),
fused three ways (DepthConfig.anchor): ``fastdepth@F`` each view's disparity scale / shift solved against
the geometric prior ("prior"), ``fastdepth-scale@F`` views aligned to each other and one global scale from
the prior ("scale"), ``fastdepth-raw@F`` no prior at all ("none": relative depth, so only its
scale-invariant score means anything -- how good the network is before the prior touches it).

Scores on non-sky pixels: AbsRel and delta<1.25 of the metric output, and the same after one global
scale fitted by the median ratio (``si_*``: what the real panorama, whose depth has no metric scale, can
score). Per-scene rows and per-class means (indoor / outdoor / real) go to bench/results/depth_backends.json
(a bar chart of per-scene AbsRel beside it, .png)
with the machine and the git commit; --only runs one scene (a name, e.g. 'kitchen' or 'synthetic-apartment')
and writes depth_backends_<name>.json instead, so a partial rerun never overwrites the full table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from strata.eval.layered import SKY_DEPTH, depth_metrics
from strata.pipeline.depth import DepthConfig, depth_preset, estimate_depth
from strata.pipeline.panorama import PanoramaConfig, generate_panorama

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
SHARED = ROOT.parent / "shared" / "panoramas"
PROMPTS = {  # as bench/layered_panorama.py
    "living room": ("indoor", "a cozy living room with a sofa, an armchair, a coffee table and plants"),
    "bedroom": ("indoor", "a bedroom with a bed, a nightstand, a wardrobe and a lamp"),
    "kitchen": ("indoor", "a kitchen with a counter, a fridge, stools and a table"),
    "office": ("indoor", "an office with desks, chairs, shelves and a plant"),
    "street": ("outdoor", "a city street with trees, cars and benches"),
    "forest": ("outdoor", "a pine forest with rocks, a tent and trees"),
}
REAL = {"synthetic-apartment": ("synthetic-apartment.jpg", "synthetic-apartment.depth.png")}  # depth up to scale


def git_commit() -> dict:
    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return ""
    dirty = git("status", "--porcelain", "--", "server/strata")
    return {"commit": git("rev-parse", "HEAD"), "server_dirty": bool(dirty)}


def scores(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray) -> dict:
    """Metric AbsRel / delta1 (eval.layered.depth_metrics) and the same after one median-ratio scale."""
    g = np.where(valid, gt, np.inf)  # depth_metrics skips non-finite ground truth
    out = {}
    if np.isfinite(g).any():
        m = depth_metrics(pred, g)
        out.update(absrel=m["absrel"], delta1=m["delta1"], pixels=m["pixels"])
    keep = valid & np.isfinite(gt) & (gt < SKY_DEPTH)
    scale = float(np.median(gt[keep] / pred[keep]))
    s = depth_metrics(pred * scale, g)
    out.update(si_absrel=s["absrel"], si_delta1=s["delta1"], si_scale=scale)
    return out


def methods(fovs: list[float]) -> dict[str, DepthConfig]:
    out = {"geometric": DepthConfig()}
    for f in fovs:
        tag = f"{f:g}"
        out[f"fastdepth@{tag}"] = replace(depth_preset("fastdepth"), view_fov=f, anchor="prior")
        out[f"fastdepth-scale@{tag}"] = replace(depth_preset("fastdepth"), view_fov=f, anchor="scale")
        out[f"fastdepth-raw@{tag}"] = replace(depth_preset("fastdepth"), view_fov=f, anchor="none")
    return out


def scenes(width: int, seeds: list[int], only: str | None, shared: Path = SHARED):
    """(name, class, seed, rgb [H, W, 3] uint8, gt [H, W] float32, valid [H, W] bool, metric) per scene."""
    for name, (kind, prompt) in PROMPTS.items():
        if only and only != name:
            continue
        for seed in seeds:
            result = generate_panorama(prompt, seed, PanoramaConfig(width=width))
            gt = result.ground_truth.depth.astype(np.float32)
            yield name, kind, seed, result.rgb, gt, np.isfinite(gt) & (gt < SKY_DEPTH), True
    for name, (image, depth) in REAL.items():
        if only and only != name:
            continue
        if not (shared / image).is_file():
            print(f"skipping {name}: {shared / image} not found", file=sys.stderr)
            continue
        with Image.open(shared / image) as im:
            rgb = np.asarray(im.convert("RGB").resize((width, width // 2), Image.LANCZOS))
        with Image.open(shared / depth) as im:
            raw = np.asarray(im).astype(np.float32)
        gt = cv2.resize(raw, (width, width // 2), interpolation=cv2.INTER_NEAREST)
        gt = gt / np.median(gt[gt > 0])  # unknown units: median 1, so the sky cut-off (SKY_DEPTH) never applies
        yield name, "real", 0, rgb, np.where(gt > 0, gt, np.inf).astype(np.float32), gt > 0, False


def class_means(rows: list[dict]) -> dict:
    out: dict = {}
    for kind in sorted({r["class"] for r in rows}):
        for method in sorted({r["method"] for r in rows}):
            sel = [r for r in rows if r["class"] == kind and r["method"] == method]
            if not sel:
                continue
            entry = {"scenes": len(sel), "seconds": round(float(np.mean([r["seconds"] for r in sel])), 2)}
            for key in ("absrel", "delta1", "si_absrel", "si_delta1"):
                vals = [r[key] for r in sel if r.get(key) is not None]
                if vals:
                    entry[key] = round(float(np.mean(vals)), 4)
                    if key.endswith("absrel"):  # one failed scene dominates a mean of AbsRel; the median says what is typical
                        entry[key + "_median"] = round(float(np.median(vals)), 4)
            out.setdefault(kind, {})[method] = entry
    return out


def table(means: dict) -> str:
    lines = [f"{'class':8} {'method':20} {'AbsRel':>8} {'(med)':>6} {'d1':>6} {'siAbsRel':>9} {'(med)':>6} {'si d1':>6} {'s':>6}"]
    for kind, per in means.items():
        for method, e in per.items():
            f = lambda k, w, p: f"{e[k]:{w}.{p}f}" if k in e else " " * (w - 1) + "-"  # noqa: E731
            lines.append(f"{kind:8} {method:20} {f('absrel', 8, 3)} {f('absrel_median', 6, 3)} {f('delta1', 6, 3)} "
                         f"{f('si_absrel', 9, 3)} {f('si_absrel_median', 6, 3)} {f('si_delta1', 6, 3)} {e['seconds']:6.2f}")
    return "\n".join(lines)


def chart(rows: list[dict], path: Path) -> None:
    """Per-scene AbsRel (metric where the scene has metric truth, else scale-invariant), one bar per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes_ = list(dict.fromkeys(f"{r['scene']} {r['seed']}" if r["class"] != "real" else r["scene"] for r in rows))
    names = list(dict.fromkeys(r["method"] for r in rows if "-raw@" not in r["method"]))
    fig, ax = plt.subplots(figsize=(max(8, len(scenes_) * 0.9), 4))
    width = 0.8 / max(1, len(names))
    for k, method in enumerate(names):
        vals = []
        for sc in scenes_:
            r = next((r for r in rows if r["method"] == method and (f"{r['scene']} {r['seed']}" == sc or r["scene"] == sc)), None)
            vals.append(np.nan if r is None else r.get("absrel", r["si_absrel"]))
        ax.bar(np.arange(len(scenes_)) + (k - (len(names) - 1) / 2) * width, np.minimum(vals, 2.0), width, label=method)
    ax.set_xticks(np.arange(len(scenes_)), scenes_, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("AbsRel (clipped at 2; real: scale-invariant)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rescore(path: Path) -> None:
    """Print the table of a results file again (the per-class means recomputed from its rows)."""
    print(table(class_means(json.loads(path.read_text())["rows"])))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=1024, help="panorama width, pixels (default 1024)")
    ap.add_argument("--only", default=None, help="one scene: " + ", ".join([*PROMPTS, *REAL]))
    ap.add_argument("--fovs", default="100,65", help="FastDepth tangent-view fovs to try, degrees (default 100,65)")
    ap.add_argument("--seeds", default="0,1", help="procedural seeds per prompt (default 0,1)")
    ap.add_argument("--out", default=None, help="results file (default bench/results/depth_backends[_<only>].json)")
    ap.add_argument("--panoramas", default=str(SHARED), help=f"folder of the shared panoramas (default {SHARED})")
    ap.add_argument("--note", default="", help="recorded in the results, e.g. which tree was measured")
    ap.add_argument("--table", default=None, help="only print the table (and redraw the chart) of an existing results file")
    args = ap.parse_args(argv)
    if args.table:
        rescore(Path(args.table))
        chart(json.loads(Path(args.table).read_text())["rows"], Path(args.table).with_suffix(".png"))
        return 0
    if args.only and args.only not in PROMPTS and args.only not in REAL:
        ap.error(f"--only: unknown scene '{args.only}' (known: {', '.join([*PROMPTS, *REAL])})")
    configs = methods([float(f) for f in args.fovs.split(",") if f])
    estimate_depth(np.zeros((64, 128, 3), np.uint8) + 128, configs[next(k for k in configs if k != "geometric")])  # warm-up
    rows = []
    for name, kind, seed, rgb, gt, valid, metric in scenes(args.width, [int(s) for s in args.seeds.split(",")], args.only,
                                                             Path(args.panoramas)):
        for method, config in configs.items():
            start = time.perf_counter()
            result = estimate_depth(rgb, config)
            seconds = time.perf_counter() - start
            row = {"scene": name, "class": kind, "seed": seed, "method": method, "seconds": round(seconds, 3),
                   "indoor_detected": bool(result.indoor), **scores(result.depth, gt, valid)}
            if not metric or config.anchor == "none":  # no metric truth, or no metric output: scale-invariant only
                row.pop("absrel", None)
                row.pop("delta1", None)
            rows.append(row)
            print(f"{name:20} seed {seed} {method:20} AbsRel {row.get('absrel', float('nan')):.3f} "
                  f"si {row['si_absrel']:.3f} ({seconds:.1f} s)", flush=True)
    means = class_means(rows)
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": sys.version.split()[0]},
           **git_commit(), "note": args.note, "width": args.width, "fovs": args.fovs, "seeds": args.seeds,
           "means": means, "rows": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    Path(args.out or RESULTS).parent.mkdir(parents=True, exist_ok=True)
    path = Path(args.out) if args.out else RESULTS / (
        "depth_backends.json" if not args.only else f"depth_backends_{args.only.replace(' ', '_')}.json")
    path.write_text(json.dumps(out, indent=1) + "\n")
    chart(rows, path.with_suffix(".png"))
    print(table(means))
    print(f"-> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
