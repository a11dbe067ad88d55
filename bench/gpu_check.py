"""GPU check of the real-model backends: on a machine with CUDA and weights, run LayerPano3D Stage I
(anchor grid, horizon inpainting, polar outpainting with circular blending) at full size, and the
learned depth / segmentation / inpainting backends that the models file names, reporting seconds
and peak CUDA memory per stage. Without CUDA, or without weights, it says so and exits 0.

    .venv/bin/python bench/gpu_check.py --models models.json [--width 2048] [--out bench/results/gpu_check.json]
    .venv/bin/python bench/gpu_check.py --tiny        # the same code on tiny random-weight models (any CUDA machine)
    .venv/bin/python bench/gpu_check.py --capture     # the capture refinement on gsplat against the CPU build (no weights needed)

The models file is the one `strata generate --models` reads (strata.backends.diffusion.models_file).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "server"))


def _peak(fn):
    import torch

    torch.cuda.synchronize()
    torch.cuda.reset_peak_memory_stats()
    start = time.perf_counter()
    out = fn()
    torch.cuda.synchronize()
    return out, {"seconds": round(time.perf_counter() - start, 3), "peak_memory_mb": round(torch.cuda.max_memory_allocated() / 2**20, 1)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default=None, help="models JSON (local weights per stage)")
    parser.add_argument("--tiny", action="store_true", help="build tiny random-weight models and run them on the GPU")
    parser.add_argument("--width", type=int, default=2048, help="ERP width of Stage I (default 2048)")
    parser.add_argument("--prompt", default="a cozy living room with a sofa, a lamp and large windows")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "gpu_check.json"))
    parser.add_argument("--capture", action="store_true", help="only the capture refinement: a procedural room and a photo, "
                        "built without it and with it on gsplat, scored at the capture point")
    args = parser.parse_args(argv)

    import torch

    if not torch.cuda.is_available():
        print("gpu_check: skipped: no CUDA device on this machine (the tiny-model tests cover the CPU path)")
        return 0
    if args.capture:
        return capture_check(Path(args.out).with_name("gpu_capture.json"), args.width)
    from strata.backends.diffusion.models_file import config_from, read_models
    from strata.backends.diffusion.stage1 import DiffusionPanorama, DiffusionPanoramaConfig
    from strata.backends.diffusion.weights import present

    tmp = None
    if args.tiny:
        from strata.backends.diffusion.tiny import build_tiny_stage1

        tmp = tempfile.TemporaryDirectory()
        models = {"panorama": {**build_tiny_stage1(Path(tmp.name)), "grid_size": 64, "cross_line": 2, "noise_cells": 4,
                               "view_size": 64, "window": 8, "stride": 4, "decode_tile": 4, "decode_stride": 2}}
        width = 256
    elif args.models:
        models = read_models(args.models)
        width = args.width
    else:
        print("gpu_check: skipped: CUDA is here but no weights were named (--models FILE, or --tiny)")
        return 0
    panorama = config_from(DiffusionPanoramaConfig, models.get("panorama", {}), "panorama")
    absent = [f"{name}: {why}" for name in ("anchor_model", "inpaint_model") if (why := present(getattr(panorama, name), panorama.cache_dir))]
    if absent:
        print("gpu_check: skipped: Stage I weights missing: " + "; ".join(absent))
        return 0
    report: dict = {"device": torch.cuda.get_device_name(0), "width": width, "tiny": args.tiny, "stages": {}}
    model, report["stages"]["load"] = _peak(lambda: DiffusionPanorama(panorama))
    result = model.generate(args.prompt, args.seed, width)
    report["stages"].update({k: asdict(v) for k, v in result.stages.items()})
    report["seam"] = result.seam
    ablation = model.with_config(replace(panorama, circular=False))  # the same pipelines, circular blending off
    report["seam_without_circular_blending"] = ablation.generate(args.prompt, args.seed, width).seam

    rgb = result.rgb
    if "depth" in models:
        from strata.backends.transformers.depth import TransformersDepthConfig
        from strata.pipeline.depth import DepthConfig, estimate_depth

        cfg = DepthConfig(backend="transformers", transformers=config_from(TransformersDepthConfig, models["depth"], "depth"))
        _, report["stages"]["depth"] = _peak(lambda: estimate_depth(rgb, cfg))
    if "segment" in models:
        from strata.backends.transformers.panoptic import TransformersPanopticConfig, TransformersPanopticModel

        seg = TransformersPanopticModel(config_from(TransformersPanopticConfig, models["segment"], "segment"))
        _, report["stages"]["segment"] = _peak(lambda: seg.segment(rgb))
    if "complete" in models:
        from strata.backends.diffusion.inpaint import DiffusionInpaintConfig, DiffusionInpaintModel

        inpaint = DiffusionInpaintModel(config_from(DiffusionInpaintConfig, models["complete"], "complete"))
        hole = np.zeros(rgb.shape[:2], bool)
        h, w = hole.shape
        hole[h // 2 - h // 16:h // 2 + h // 16, w // 2 - w // 32:w // 2 + w // 32] = True
        _, report["stages"]["complete"] = _peak(lambda: inpaint.inpaint_erp(rgb, hole))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    for name, stage in report["stages"].items():
        print(f"gpu_check: {name:>8}: {stage['seconds']:8.2f} s, peak {stage['peak_memory_mb']} MiB")
    print(f"gpu_check: seam colour ratio (polar rows) {result.seam['polar']['colour_ratio']:.3f} with circular blending, "
          f"{report['seam_without_circular_blending']['polar']['colour_ratio']:.3f} without -> {out}")
    if tmp is not None:
        tmp.cleanup()
    return 0


def capture_check(out: Path, width: int) -> int:
    """The capture refinement (strata.pipeline.capture.refine_parts) with gsplat: each input built with the
    refinement off and on (its automatic GPU iterations), capture-point PSNR / worst / LPIPS and seconds."""
    import torch
    from PIL import Image

    from run_meta import commit, machine
    from strata.bundle.scene_bundle import load_bundle_splats
    from strata.eval.capture import CaptureConfig, capture_fidelity
    from strata.pipeline.build import BuildConfig, build_scene
    from strata.pipeline.capture import CaptureRefineConfig
    from strata.pipeline.fit import gsplat_available
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    if not gsplat_available():
        print("gpu_check: skipped: CUDA is here but gsplat does not import")
        return 0
    inputs = [("procedural/living_room", generate_panorama("a cozy living room with a sofa, a coffee table and a lamp", 7,
                                                           PanoramaConfig(width=width)).rgb)]
    photo = Path(__file__).resolve().parents[2] / "shared" / "panoramas" / "indoor-master-bedroom.png"
    if photo.exists():
        with Image.open(photo) as im:
            inputs.append(("panorama/indoor-master-bedroom", np.asarray(im.convert("RGB").resize((width, width // 2), Image.Resampling.BOX))))
    rows = []
    for name, rgb in inputs:
        for label, refine in (("solve only", CaptureRefineConfig(iterations=0)), ("refined (gsplat)", CaptureRefineConfig(backend="gsplat"))):
            with tempfile.TemporaryDirectory() as tmp:
                folder = Path(tmp) / "scene"
                folder.mkdir()
                start = time.perf_counter()
                summary = build_scene(folder, rgb, "gpu", name, {"width": width}, BuildConfig(refine=refine))
                seconds = time.perf_counter() - start
                manifest, splats = load_bundle_splats(folder)
                score = capture_fidelity(splats, rgb, CaptureConfig())
            rows.append({"name": name, "run": label, "psnr": score["psnr"], "psnr_min": score["psnr_min"], "lpips": score["lpips"],
                         "gaussians_per_pixel": score["gaussians_per_pixel"], "build_s": round(seconds, 2),
                         "refine_s": summary["seconds"].get("refine"), "iterations": manifest["metrics"].get("capture_refine.iterations")})
            print(f"gpu_check: {name} {label}: {score['psnr']:.2f} dB (worst {score['psnr_min']:.2f}, LPIPS {score['lpips']}) "
                  f"in {seconds:.1f} s (refine {summary['seconds'].get('refine')} s)", flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"commit": commit(), "machine": machine(), "device": torch.cuda.get_device_name(0), "width": width,
                               "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
