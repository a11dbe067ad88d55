"""The seam metric with and without circular blending (LayerPano3D Fig. 9's ablation as numbers):
Stage I on the tiny random-weight models (CPU), and the synthetic-latent experiments.

    .venv/bin/python bench/diffusion_seam.py [--seeds 3] [--width 128]   -> bench/results/diffusion_seam.json

Ratios are seam / interior (1 = the seam looks like any other column pair). Random-weight models
make noise-like images, so their ratios measure the blending and tiling, not learned content.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "server"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--width", type=int, default=128)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "diffusion_seam.json"))
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)  # tiny models on shared cores: OpenMP barriers stall with 2 threads under load
    from strata.backends.diffusion.experiments import smoothing_experiment, tile_decode_experiment
    from strata.backends.diffusion.stage1 import DiffusionPanorama, DiffusionPanoramaConfig
    from strata.backends.diffusion.tiny import build_tiny_stage1

    report: dict = {"synthetic": {}, "tiny_models": {}}
    for name, fn in (("denoising", smoothing_experiment), ("tiled_decoding", tile_decode_experiment)):
        report["synthetic"][name] = {"circular": fn(True).to_json(), "without": fn(False).to_json()}
        print("synthetic", name, json.dumps(report["synthetic"][name]), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_tiny_stage1(Path(tmp))
        config = DiffusionPanoramaConfig(**paths, device="cpu", grid_size=64, cross_line=2, noise_cells=4, anchor_steps=3,
                                         view_size=64, inpaint_steps=3, erp_steps=4, window=8, stride=4, decode_tile=8,
                                         decode_stride=4)
        model = DiffusionPanorama(config)
        for circ in (True, False):
            m = model.with_config(replace(config, circular=circ))
            runs, start = [], time.perf_counter()
            for seed in range(args.seeds):
                runs.append(m.generate("a cozy living room with a sofa", seed, args.width).seam)
            key = "circular" if circ else "without"
            report["tiny_models"][key] = {
                part: {k: round(float(np.mean([r[part][k] for r in runs])), 4) for k in runs[0][part]}
                for part in ("polar", "decoded", "panorama")}
            report["tiny_models"][key]["seconds_per_panorama"] = round((time.perf_counter() - start) / args.seeds, 2)
    report["settings"] = {"seeds": args.seeds, "width": args.width, "note": "tiny random-weight models; 2 shared CPU cores"}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    for group, rows in report.items():
        if group == "settings":
            continue
        for name, row in rows.items():
            print(group, name, json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
