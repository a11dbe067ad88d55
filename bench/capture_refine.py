"""The capture refinement against its cost: capture-point fidelity after 0 .. N iterations, and seconds.

Each input is built with the default pipeline but the keyframes (the colour solve, no refinement: what the
CPU default writes; keyframes off, as the refinement runs before them in a build), then the written
bundle's Gaussians (world space, as stored) are refined (``strata.pipeline.capture.refine_splats``) and
scored at checkpoints by ``strata.eval.capture`` after the SPZ round trip (the file a viewer would read), at the
capture views' resolution and magnified (``magnified_fidelity``, ``--zoom``: what a screen shows; 0 skips it).
The refinement's seconds (wall and CPU, this process) exclude the scoring.

Arms, each run on the same stored Gaussians in the same process: ``after``, the refinement as configured
now; ``before``, as it was at 2a0156c (learning rates colour 0.02, opacity 0.1, log-scale 0.02; views at the
panorama's own resolution; every gradient group through the backward pass; the fit's cone cull). ``--profile`` also times the parts of one
iteration of each (CPU seconds, the mean of a few).

Usage:
  python bench/capture_refine.py [--width 1024] [--iterations 30] [--checkpoints 5 10 20 30] [--backend cpu|gsplat]
                                 [--arms after before] [--profile] [--zoom 3] [--only NAME ...]
                                 [--out bench/results/capture_refine.json] [--png bench/results/capture_refine.png]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

from capture_fidelity import PROMPTS
from run_meta import commit, machine

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "server"))
PANORAMAS = ROOT.parent / "shared" / "panoramas"
INPUTS = ("procedural/living_room", "panorama/outdoor-lake-granite.jpg", "panorama/indoor-master-bedroom.png",
          "panorama/outdoor-alpine-valley.jpg")
# CaptureRefineConfig at 2a0156c: its rates, its views at the panorama's own resolution (7ab3953 made them 1.5x finer)
BEFORE_LR = dict(lr_color=0.02, lr_opacity=0.1, lr_log_scale=0.02, scale=0.25, max_size=512)


def load(name: str, width: int) -> np.ndarray:
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    kind, key = name.split("/", 1)
    if kind == "procedural":
        return generate_panorama(PROMPTS[key], 7, PanoramaConfig(width=width)).rgb
    with Image.open(PANORAMAS / key) as im:
        return np.asarray(im.convert("RGB").resize((width, width // 2), Image.Resampling.BOX))


def before_views_grads(params, cams, pano):
    """The CPU step as it was at 2a0156c: the fit's cone cull, the whole backward pass (means and quaternions too)."""
    from strata.ops import raster_fast as rf
    from strata.ops.tangent import sample_erp
    from strata.pipeline.capture import REFINED, _camera_directions
    from strata.pipeline.fit import _cull, _subset

    grads = {k: np.zeros_like(getattr(params, k)) for k in REFINED}
    loss = 0.0
    for cam, sel in zip(cams, _cull(params, [(None, c) for c in cams])):
        out = rf.render(_subset(params, sel), cam)
        diff = out.rgb - sample_erp(pano, _camera_directions(cam))
        loss += float(np.mean(diff * diff)) / len(cams)
        g = rf.render_backward(out, 2.0 * diff / diff.size)
        for k in grads:
            grads[k][sel] += getattr(g, k)
    return loss, grads


def arm_config(arm: str):
    from strata.pipeline.capture import CaptureRefineConfig

    return (CaptureRefineConfig(), None) if arm == "after" else (replace(CaptureRefineConfig(), **BEFORE_LR), before_views_grads)


def profile_iteration(splats, rgb: np.ndarray, arm: str, repeats: int = 3) -> dict:
    """CPU seconds of one iteration's parts (the mean of ``repeats``, after one untimed): cull, subset, target
    resampling, projection + sort + binning + forward, backward, scatter, Adam."""
    from strata.ops import raster_fast as rf
    from strata.ops.keyframes import subset, view_cull
    from strata.ops.tangent import sample_erp
    from strata.pipeline.capture import OPACITY_RANGE, REFINED, _camera_directions, refine_cameras
    from strata.pipeline.fit import Adam, _cull, _subset

    config, _ = arm_config(arm)
    params = rf.GaussianParams.from_linear(splats.positions, np.maximum(splats.scales, 1e-9), splats.rotations,
                                           np.clip(splats.colors, 0, 1), np.clip(splats.alphas, *OPACITY_RANGE))
    adam = Adam(params, {"means": 0.0, "quats": 0.0, "colors": config.lr_color, "opacity_logits": config.lr_opacity,
                         "log_scales": config.lr_log_scale})
    pano = rgb.astype(np.float32) / 255.0
    rng = np.random.default_rng(0)
    parts: dict[str, float] = {}
    for rep in range(repeats + 1):
        clock = [time.process_time()]

        def tick(name: str) -> None:
            now = time.process_time()
            if rep:
                parts[name] = parts.get(name, 0.0) + (now - clock[0]) / repeats
            clock[0] = now
        cams = refine_cameras(rgb.shape[1], config, rng)
        grads = {k: np.zeros_like(getattr(params, k)) for k in REFINED}
        sels = _cull(params, [(None, c) for c in cams]) if arm == "before" else [view_cull(params, c) for c in cams]
        tick("cull")
        for cam, sel in zip(cams, sels):
            sub = _subset(params, sel) if arm == "before" else subset(params, sel)
            tick("subset")
            target = sample_erp(pano, _camera_directions(cam))
            tick("target")
            out = rf.render(sub, cam)
            tick("forward")
            g = rf.render_backward(out, 2.0 * (out.rgb - target) / out.rgb.size, arm == "before")
            tick("backward")
            for k in grads:
                grads[k][sel] += getattr(g, k)
            tick("scatter")
        adam.step(params, grads, None)
        tick("adam")
    parts = {k: round(v, 4) for k, v in parts.items()}
    return {**parts, "total": round(sum(parts.values()), 4), "culled": int(sum(len(s) for s in sels)), "gaussians": int(params.count)}


def scored(splats, rgb: np.ndarray, zoom: int) -> dict:
    """Capture fidelity (mean / worst view / SSIM / LPIPS / holes / Gaussians per pixel) and, with ``zoom``, the
    same views magnified: "zoom_psnr", "zoom_psnr_min", "zoom_lpips"."""
    from strata.eval.capture import CaptureConfig, capture_fidelity, magnified_fidelity

    s = capture_fidelity(splats, rgb, CaptureConfig())
    out = {k: s[k] for k in ("psnr", "psnr_min", "ssim", "lpips", "holes", "gaussians_per_pixel")}
    if zoom:
        z = magnified_fidelity(splats, rgb, zoom)
        out.update(zoom_psnr=z["psnr"], zoom_psnr_min=z["psnr_min"], zoom_lpips=z["lpips"])
    return out


def run_one(name: str, width: int, iterations: int, checkpoints: list[int], backend: str, arms: list[str], profile: bool,
            zoom: int = 3) -> dict:
    from strata.bundle.scene_bundle import load_bundle_splats
    from strata.pipeline.build import BuildConfig, build_scene
    from strata.pipeline.capture import CaptureRefineConfig, quantised, refine_splats
    from strata.pipeline.keyframes import KeyframeConfig

    rgb = load(name, width)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "scene"
        folder.mkdir()
        start = time.perf_counter()
        build_scene(folder, rgb, "bench", name, {"width": width},
                    BuildConfig(refine=CaptureRefineConfig(iterations=0), keyframes=KeyframeConfig(count=0)))
        build_s = time.perf_counter() - start
        _, splats = load_bundle_splats(folder)
    score = scored(splats, rgb, zoom)
    row = {"name": name, "width": width, "build_s": round(build_s, 2), "gaussians": int(splats.count), "arms": {}}
    for arm in arms:
        config, views_grads = arm_config(arm)
        points = [{"iterations": 0, "seconds": 0.0, "cpu_seconds": 0.0, **score}]
        scoring = [0.0, 0.0]
        start, cpu0 = time.perf_counter(), time.process_time()

        def checkpoint(i: int, current) -> None:
            if i in checkpoints:
                t0, c0 = time.perf_counter(), time.process_time()
                s = scored(quantised(current()), rgb, zoom)
                scoring[0] += time.perf_counter() - t0
                scoring[1] += time.process_time() - c0
                points.append({"iterations": i, "seconds": round(time.perf_counter() - start - scoring[0], 2),
                               "cpu_seconds": round(time.process_time() - cpu0 - scoring[1], 2), **s})
                p = points[-1]
                print(f"  {name} {arm:6s} {i:4d} it  {p['seconds']:6.1f} s ({p['cpu_seconds']:6.1f} CPU s)  {s['psnr']:.2f} dB "
                      f"(worst {s['psnr_min']:.2f})  LPIPS {s['lpips']}  magnified {s.get('zoom_psnr')}", flush=True)
        _, report = refine_splats(splats, rgb, config, iterations=iterations, backend=backend, callback=checkpoint,
                                  views_grads=views_grads if backend == "cpu" else None)
        row["arms"][arm] = {"backend": report["backend"], "lr": {k: getattr(config, k) for k in ("lr_color", "lr_opacity", "lr_log_scale")},
                            "points": points}
        if profile and backend == "cpu":
            row["arms"][arm]["profile_cpu_s"] = profile_iteration(splats, rgb, arm)
            print(f"  {name} {arm} one iteration, CPU s: {row['arms'][arm]['profile_cpu_s']}", flush=True)
    return row


def chart(result: dict, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(18, 5))
    for n, row in enumerate(result["rows"]):
        color = f"C{n}"
        for arm, style in (("after", "o-"), ("before", "s--")):
            if arm not in row["arms"]:
                continue
            pts = row["arms"][arm]["points"]
            xs = [p["cpu_seconds"] for p in pts]
            label = f"{row['name'].split('/')[1]} ({arm})"
            for ax, key in zip(axes, ("psnr", "psnr_min", "lpips")):
                ax.plot(xs, [p[key] for p in pts], style, color=color, label=label)
    axes[0].axhline(38, color="g", ls=":", lw=1, label="target mean 38 dB")
    axes[1].axhline(34, color="g", ls=":", lw=1, label="target worst 34 dB")
    axes[2].axhline(0.05, color="g", ls=":", lw=1, label="target LPIPS 0.05")
    for ax, label in zip(axes, ("capture-point PSNR, dB (mean of 14 views)", "worst view, dB", "LPIPS (AlexNet)")):
        ax.set_xlabel(f"refinement CPU seconds ({result['backend']}, {result['machine']['cpus']} CPUs)")
        ax.set_ylabel(label)
    axes[2].legend(fontsize=7)
    fig.suptitle(f"capture refinement at {result['width']} px, commit {result['commit']}: before (dashed, 2a0156c) and after "
                 f"(solid), points at {', '.join(str(c) for c in [0] + result['checkpoints'])} iterations")
    fig.tight_layout()
    fig.savefig(png, dpi=100)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--checkpoints", type=int, nargs="*", default=[5, 10, 20, 30])
    ap.add_argument("--backend", default="cpu", choices=("cpu", "gsplat"))
    ap.add_argument("--arms", nargs="*", default=["after", "before"], choices=("after", "before"))
    ap.add_argument("--profile", action="store_true", help="also time the parts of one iteration of each arm")
    ap.add_argument("--zoom", type=int, default=3, choices=range(0, 9), help="also score the views magnified this much (0: not)")
    ap.add_argument("--only", nargs="*", help="names (or substrings) of the inputs to run")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "capture_refine.json")
    ap.add_argument("--png", type=Path, default=ROOT / "bench" / "results" / "capture_refine.png")
    args = ap.parse_args()
    names = [n for n in INPUTS if not args.only or any(o in n for o in args.only)]
    checkpoints = sorted(c for c in args.checkpoints if 0 < c <= args.iterations)
    result = {"commit": commit(), "machine": machine(), "cpus": os.cpu_count(), "width": args.width, "backend": args.backend,
              "iterations": args.iterations, "checkpoints": checkpoints, "arms": args.arms, "zoom": args.zoom, "rows": []}
    for name in names:
        result["rows"].append(run_one(name, args.width, args.iterations, checkpoints, args.backend, args.arms, args.profile, args.zoom))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(result, indent=1) + "\n")
        tmp.replace(args.out)
    chart(result, args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
