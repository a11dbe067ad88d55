"""GPU check of the real-model backends: on a machine with CUDA and weights, run LayerPano3D Stage I
(anchor grid, horizon inpainting, polar outpainting with circular blending) at full size, and the
learned depth / segmentation / inpainting backends that the models file names, reporting seconds
and peak CUDA memory per stage. Without CUDA, or without weights, it says so and exits 0.

    .venv/bin/python bench/gpu_check.py --models models.json [--width 2048] [--out bench/results/gpu_check.json]
    .venv/bin/python bench/gpu_check.py --tiny        # the same code on tiny random-weight models (any CUDA machine)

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
    args = parser.parse_args(argv)

    import torch

    if not torch.cuda.is_available():
        print("gpu_check: skipped: no CUDA device on this machine (the tiny-model tests cover the CPU path)")
        return 0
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


if __name__ == "__main__":
    sys.exit(main())
