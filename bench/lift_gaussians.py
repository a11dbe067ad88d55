"""Layered Gaussians (lift + adaptive initialisation) against the single-layer baseline, on 8 scenes.

Per scene (1024x512 panorama): the layered panorama as `strata generate` builds it, lifted at
several settings of the one knob (``detail``: 0 = one Gaussian per pixel .. coarse), plus the
ablations (no stretched-point removal; the paper's fixed N = 3 instead of N from the data), each
written as a real bundle and scored by the accuracy harness (centre and 0.25 / 0.5 / 1.0 m views)
next to the one-Gaussian-per-pixel baseline (which uses the *true* depth). No fitting yet.
Writes bench/results/lift_gaussians.json and lift_gaussians.png (off-centre PSNR against Gaussians
and lift time: accuracy against cost).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from strata.eval import EvalConfig, evaluate_folder
from strata.eval.layered import oracle_for
from strata.pipeline.build import BuildConfig, build_scene
from strata.pipeline.depth import DepthConfig
from strata.pipeline.layered import LayeredConfig
from strata.pipeline.layers import LayerConfig
from strata.pipeline.lift import LiftConfig
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layered_panorama import PROMPTS  # noqa: E402  (the same 8 scenes)

RESULTS = Path(__file__).resolve().parent / "results"
SETTINGS = {
    "detail 0 (one per pixel)": BuildConfig(lift=LiftConfig(detail=0.0)),
    "detail 1.5": BuildConfig(lift=LiftConfig(detail=1.5)),
    "detail 3 (default)": BuildConfig(lift=LiftConfig(detail=3.0)),
    "detail 12": BuildConfig(lift=LiftConfig(detail=12.0)),
    "no outlier removal": BuildConfig(lift=LiftConfig(detail=3.0, filter=False)),
    "fixed N = 3": BuildConfig(layered=LayeredConfig(layers=LayerConfig(fixed_layers=3)), lift=LiftConfig(detail=3.0)),
    "true depth (oracle ablation)": BuildConfig(layered=LayeredConfig(depth=DepthConfig(backend="oracle")), lift=LiftConfig(detail=3.0)),
}


def offcentre_psnr(report: dict) -> float | None:
    vals = [v["psnr"] for v in (report.get("offcentre") or {}).values() if v and v["psnr"] is not None]
    return round(float(np.mean(vals)), 3) if vals else None


def main(width: int = 1024, only: list[str] | None = None) -> None:
    """``only``: run just these settings and merge them into the existing results file."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    settings = {k: v for k, v in SETTINGS.items() if not only or k in only}
    eval_config = EvalConfig(view_size=128, views_per_offset=2)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, prompt in PROMPTS.items():
            folder = Path(tmp) / name.replace(" ", "_")
            pano_config = PanoramaConfig(width=width, supersample=2)
            result = generate_panorama(prompt, 7, pano_config)
            write_panorama(folder, result, pano_config)
            for setting, config in settings.items():
                t0 = time.perf_counter()
                oracle = oracle_for(folder, {"depth"}) if config.layered.depth.backend == "oracle" else None
                summary = build_scene(folder, result.rgb, "bench", prompt, {}, config, oracle=oracle)
                build_s = time.perf_counter() - t0
                report = evaluate_folder(folder, eval_config, sheet=False)
                row = {"scene": name, "setting": setting, "layers": summary["layers"], "gaussians": int(sum(summary["gaussians"])),
                       "lift_seconds": summary["seconds"]["lift"], "build_seconds": round(build_s, 3),
                       "centre": report["bundle"]["centre"], "offcentre": report["bundle"]["offcentre"],
                       "offcentre_psnr": offcentre_psnr(report["bundle"]),
                       "baseline": {"gaussians": report["baseline"]["splats"], "centre": report["baseline"]["centre"],
                                    "offcentre": report["baseline"]["offcentre"], "offcentre_psnr": offcentre_psnr(report["baseline"])}}
                rows.append(row)
                holes = row["offcentre"]["1.0"]["hole_fraction"] if row["offcentre"]["1.0"] else None
                base_holes = row["baseline"]["offcentre"]["1.0"]["hole_fraction"] if row["baseline"]["offcentre"]["1.0"] else None
                print(f"{name:16s} {setting:24s} N={row['layers'] - 1} {row['gaussians']:>8,} G  build {build_s:5.1f} s | centre "
                      f"{row['centre']['psnr']} dB, off {row['offcentre_psnr']} dB, holes@1m {holes} | baseline "
                      f"{row['baseline']['centre']['psnr']} / {row['baseline']['offcentre_psnr']} dB, holes@1m {base_holes}", flush=True)
    if only and (RESULTS / "lift_gaussians.json").exists():
        previous = json.loads((RESULTS / "lift_gaussians.json").read_text())["rows"]
        rows = [r for r in previous if r["setting"] not in settings] + rows
    summary = {}
    for setting in SETTINGS:
        sub = [r for r in rows if r["setting"] == setting]
        if not sub:
            continue
        def med(f):  # noqa: E306
            vals = [f(r) for r in sub if f(r) is not None]
            return round(float(np.median(vals)), 4) if vals else None
        summary[setting] = {
            "gaussians": med(lambda r: r["gaussians"]), "build_seconds": med(lambda r: r["build_seconds"]),
            "lift_seconds": med(lambda r: r["lift_seconds"]), "centre_psnr": med(lambda r: r["centre"]["psnr"]),
            "offcentre_psnr": med(lambda r: r["offcentre_psnr"]),
            "holes_1m": med(lambda r: r["offcentre"]["1.0"]["hole_fraction"] if r["offcentre"]["1.0"] else None),
        }
    base = [r["baseline"] for r in rows if r["setting"] == "detail 3 (default)"]
    summary["baseline (true depth, one per pixel)"] = {
        "gaussians": float(np.median([b["gaussians"] for b in base])),
        "centre_psnr": round(float(np.median([b["centre"]["psnr"] for b in base])), 3),
        "offcentre_psnr": round(float(np.median([b["offcentre_psnr"] for b in base if b["offcentre_psnr"] is not None])), 3),
        "holes_1m": round(float(np.median([b["offcentre"]["1.0"]["hole_fraction"] for b in base if b["offcentre"]["1.0"]])), 5),
    }
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": sys.version.split()[0]},
           "width": width, "eval": eval_config.__dict__, "summary": summary, "rows": rows}
    (RESULTS / "lift_gaussians.json").write_text(json.dumps(out, indent=1) + "\n")
    chart(summary, RESULTS / "lift_gaussians.png")
    print(json.dumps(summary, indent=1))


def chart(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, s in summary.items():
        if s.get("offcentre_psnr") is None:
            continue
        marker = "s" if name.startswith("baseline") else ("o" if name.startswith("detail") else "^")
        axes[0].scatter(s["gaussians"], s["offcentre_psnr"], marker=marker, s=60, label=name)
        if s.get("build_seconds"):
            axes[1].scatter(s["build_seconds"], s["offcentre_psnr"], marker=marker, s=60, label=name)
    axes[0].set_xscale("log")
    axes[0].set_xlabel("Gaussians (median over 8 scenes)")
    axes[1].set_xlabel("seconds: layers + lift (median, 1024x512, 2 cores)")
    for ax in axes:
        ax.set_ylabel("off-centre PSNR, dB (0.25 / 0.5 / 1 m)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Layered Gaussians: accuracy against cost (no fitting yet)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main(only=sys.argv[1:] or None)
