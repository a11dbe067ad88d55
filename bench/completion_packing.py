"""MI-GAN layer completion, one full-size view a hole (the reference) against views sized to the panorama's
resolution and packed several to a call (``OnnxInpaintConfig.density``), on the same holes.

Procedural scenes (bench/layered_panorama.py's 8, estimated depth and segmentation as the build runs
them): fill quality against the render without the removed assets (``completion_models.score_layers``:
PSNR over the removed pixels, LPIPS per hole), network calls and CPU seconds of the completion stage.
Real panoramas (../shared/panoramas, no ground truth): calls, CPU seconds and how far the two fills
differ. Each input's depth, segmentation and layer plan are made once; then each density fills them.

Usage: python bench/completion_packing.py [--width 1024] [--densities 0 2] [--only NAME ...]
Writes bench/results/completion_packing.json (the commit and CPU count read at run time).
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from completion_models import score_layers, truths_for  # noqa: E402
from layered_panorama import bench_scenes  # noqa: E402
from run_meta import machine  # noqa: E402

from strata.backends.onnx.migan import MiganInpaintConfig, MiganInpaintModel  # noqa: E402
from strata.bundle.atomic import write_bytes_atomic  # noqa: E402
from strata.eval.lpips import Lpips  # noqa: E402
from strata.ops.erp import erp_pixel_directions  # noqa: E402
from strata.pipeline.complete import CompleteConfig, complete_layers  # noqa: E402
from strata.pipeline.layered import LayeredConfig, build_layered_panorama  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
PANORAMAS = ROOT.parent / "shared" / "panoramas"


def fill(rgb: np.ndarray, base, density: float) -> tuple[list[np.ndarray], dict]:
    calls = {"n": 0}
    original = MiganInpaintModel.fill_view

    def counted(self, image, mask):
        calls["n"] += 1
        return original(self, image, mask)
    MiganInpaintModel.fill_view = counted
    try:
        cpu, wall = time.process_time(), time.perf_counter()
        done = complete_layers(rgb, base.plan, CompleteConfig(method="migan", migan=MiganInpaintConfig(density=density)),
                               surfaces=base.depth_result.surfaces)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    finally:
        MiganInpaintModel.fill_view = original
    migan = [h for h in done.holes if h["method"] == "migan"]
    return done.panoramas, {"calls": calls["n"], "cpu_s": round(cpu, 2), "wall_s": round(wall, 2), "holes": len(done.holes),
                            "migan_holes": len(migan), "migan_pixels": int(sum(h["pixels"] for h in migan))}


def difference(a: list[np.ndarray], b: list[np.ndarray], plan) -> dict:
    """Mean absolute difference (grey levels) of two fills over the filled pixels of every layer."""
    diffs = [np.abs(a[l - 1].astype(np.float64) - b[l - 1].astype(np.float64))[plan.raw_masks[l]] for l in range(1, plan.count)]
    diffs = [d for d in diffs if d.size]
    return {"mean_abs": round(float(np.concatenate(diffs).mean()), 3) if diffs else 0.0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--densities", type=float, nargs="+", default=[0.0, 2.0], help="the first is the reference")
    ap.add_argument("--only", nargs="*", help="names (or substrings) of the inputs to run")
    ap.add_argument("--out", type=Path, default=RESULTS / "completion_packing.json")
    args = ap.parse_args()
    import torch
    torch.set_num_threads(1)
    meta = {**machine(), "cpus": os.cpu_count(), "width": args.width, "densities": args.densities,  # read before the run
            "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS")}, "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    lpips = Lpips()
    width = args.width
    dirs = erp_pixel_directions(width, width // 2)
    layered = LayeredConfig(complete=CompleteConfig(method="membrane"))  # the plan only: each density refills below
    rows = []

    def wanted(name: str) -> bool:
        return not args.only or any(k in name for k in args.only)
    with tempfile.TemporaryDirectory() as tmp:
        for name, folder, rgb, desc, gt_ids in bench_scenes(Path(tmp), width):
            if not wanted(name):
                continue
            gt_rows = json.loads((folder / "ground_truth" / "instances.json").read_text())
            base = build_layered_panorama(rgb, layered)
            truths = truths_for(base.plan, desc, gt_ids, gt_rows, width)
            row = {"name": f"procedural/{name}", "layers": base.count}
            pans = {}
            for d in args.densities:
                pans[d], stats = fill(rgb, base, d)
                row[f"density_{d:g}"] = {**stats, **score_layers(pans[d], base.plan, truths, lpips, dirs)}
            row["difference"] = difference(pans[args.densities[0]], pans[args.densities[-1]], base.plan)
            rows.append(row)
            print(json.dumps(row), flush=True)
        for path in sorted(PANORAMAS.glob("*")):
            if path.suffix.lower() not in (".png", ".jpg", ".jpeg") or ".depth." in path.name or not wanted(path.stem):
                continue
            with Image.open(path) as im:
                rgb = np.asarray(im.convert("RGB").resize((width, width // 2), Image.Resampling.BOX))
            base = build_layered_panorama(rgb, layered)
            row = {"name": f"panorama/{path.stem}", "layers": base.count}
            pans = {}
            for d in args.densities:
                pans[d], row[f"density_{d:g}"] = fill(rgb, base, d)
            row["difference"] = difference(pans[args.densities[0]], pans[args.densities[-1]], base.plan)
            rows.append(row)
            print(json.dumps(row), flush=True)
    meta["load_average_at_end"] = os.getloadavg()
    write_bytes_atomic(args.out, (json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n").encode())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
