"""The capture refinement against its cost: capture-point fidelity after 0 .. N iterations, and seconds.

Each input is built with the default pipeline (the colour solve, no refinement: what the CPU default
writes), then the written bundle's Gaussians (world space, as stored) are refined
(``strata.pipeline.capture.refine_splats``) and scored at checkpoints by ``strata.eval.capture`` after
the SPZ round trip (the file a viewer would read). The refinement's seconds exclude the scoring.
Inputs: two procedural scenes (seed 7) and two real photos from ../shared/panoramas/.

Usage:
  python bench/capture_refine.py [--width 512] [--iterations 100] [--checkpoints 10 25 50 100] [--backend cpu|gsplat]
                                 [--out bench/results/capture_refine.json] [--png bench/results/capture_refine.png]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from capture_fidelity import PROMPTS
from run_meta import commit, machine

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "server"))
PANORAMAS = ROOT.parent / "shared" / "panoramas"
INPUTS = ("procedural/living_room", "procedural/street", "panorama/indoor-master-bedroom.png", "panorama/outdoor-lake-granite.jpg")


def load(name: str, width: int) -> np.ndarray:
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    kind, key = name.split("/", 1)
    if kind == "procedural":
        return generate_panorama(PROMPTS[key], 7, PanoramaConfig(width=width)).rgb
    with Image.open(PANORAMAS / key) as im:
        return np.asarray(im.convert("RGB").resize((width, width // 2), Image.Resampling.BOX))


def run_one(name: str, width: int, iterations: int, checkpoints: list[int], backend: str) -> dict:
    from strata.bundle.scene_bundle import load_bundle_splats
    from strata.eval.capture import CaptureConfig, capture_fidelity
    from strata.pipeline.build import BuildConfig, build_scene
    from strata.pipeline.capture import CaptureRefineConfig, quantised, refine_splats

    rgb = load(name, width)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "scene"
        folder.mkdir()
        start = time.perf_counter()
        build_scene(folder, rgb, "bench", name, {"width": width}, BuildConfig(refine=CaptureRefineConfig(iterations=0)))
        build_s = time.perf_counter() - start
        _, splats = load_bundle_splats(folder)
    keep = ("psnr", "psnr_min", "ssim", "lpips", "holes", "gaussians_per_pixel")
    score = capture_fidelity(splats, rgb, CaptureConfig())
    points = [{"iterations": 0, "seconds": 0.0, **{k: score[k] for k in keep}}]
    scoring = [0.0]
    start = time.perf_counter()

    def checkpoint(i: int, current) -> None:
        if i in checkpoints:
            t0 = time.perf_counter()
            s = capture_fidelity(quantised(current()), rgb, CaptureConfig())
            scoring[0] += time.perf_counter() - t0
            points.append({"iterations": i, "seconds": round(time.perf_counter() - start - scoring[0], 2), **{k: s[k] for k in keep}})
            print(f"  {name} {i:4d} it  {points[-1]['seconds']:7.1f} s  {s['psnr']:.2f} dB (worst {s['psnr_min']:.2f})  LPIPS {s['lpips']}", flush=True)
    _, report = refine_splats(splats, rgb, CaptureRefineConfig(), iterations=iterations, backend=backend, callback=checkpoint)
    return {"name": name, "width": width, "build_s": round(build_s, 2), "gaussians": int(splats.count), "backend": report["backend"],
            "points": points}


def chart(result: dict, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    for row in result["rows"]:
        xs = [p["seconds"] for p in row["points"]]
        axes[0].plot(xs, [p["psnr"] for p in row["points"]], "o-", label=row["name"].split("/")[1])
        axes[1].plot(xs, [p["lpips"] for p in row["points"]], "o-", label=row["name"].split("/")[1])
    axes[0].axhline(38, color="g", ls="--", lw=1, label="target mean 38 dB")
    axes[1].axhline(0.05, color="g", ls="--", lw=1, label="target LPIPS 0.05")
    for ax, label in ((axes[0], "capture-point PSNR, dB (mean of 14 views)"), (axes[1], "LPIPS (AlexNet)")):
        ax.set_xlabel(f"refinement seconds ({result['backend']}, {result['machine']['cpus']} CPUs)")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.suptitle(f"capture refinement at {result['width']} px, commit {result['commit']}: fidelity against cost "
                 f"(points at {', '.join(str(c) for c in [0] + result['checkpoints'])} iterations)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--checkpoints", type=int, nargs="*", default=[10, 25, 50, 100])
    ap.add_argument("--backend", default="cpu", choices=("cpu", "gsplat"))
    ap.add_argument("--only", nargs="*", help="names (or substrings) of the inputs to run")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "capture_refine.json")
    ap.add_argument("--png", type=Path, default=ROOT / "bench" / "results" / "capture_refine.png")
    args = ap.parse_args()
    names = [n for n in INPUTS if not args.only or any(o in n for o in args.only)]
    checkpoints = sorted(c for c in args.checkpoints if 0 < c <= args.iterations)
    result = {"commit": commit(), "machine": machine(), "cpus": os.cpu_count(), "width": args.width, "backend": args.backend,
              "iterations": args.iterations, "checkpoints": checkpoints, "rows": []}
    for name in names:
        result["rows"].append(run_one(name, args.width, args.iterations, checkpoints, args.backend))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    chart(result, args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
