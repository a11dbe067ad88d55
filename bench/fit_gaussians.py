"""Fitted layered Gaussians against the single-layer baseline, on 8 procedural scenes, with ablations.

Per scene (1024x512 panorama, the layered panorama built once per layer setting): lift + objects +
fit as ``strata generate`` runs them (``strata.pipeline.build``), under each setting below, each
written as a real bundle and scored by the accuracy harness (centre cube faces and 0.25 / 0.5 /
1.0 m views against the ray-cast ground truth) next to the one-Gaussian-per-pixel single-layer
baseline (true depth). Also the raw rasteriser speed (50k Gaussians at 256x256, forward + backward).
Writes bench/results/fit_gaussians.json and fit_gaussians.png (off-centre PSNR against fit time and
Gaussian count: accuracy against cost).

Usage: python bench/fit_gaussians.py [scene ...]   (default: all 8 -> fit_gaussians.json; named scenes are a run of
their own -> fit_gaussians_partial.json: one file, one code version, never merged into an older run)
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from strata.backends.procedural.render import pack_scene
from strata.bundle.scene_bundle import load_bundle_splats
from strata.eval import EvalConfig
from strata.eval.harness import baseline_bundle, evaluate_splats, make_views, summarise
from strata.ops import raster_fast as rf
from strata.pipeline.build import fit_scene, layers_instances
from strata.pipeline.fit import FitConfig
from strata.pipeline.layered import LayeredConfig, build_layered_panorama, write_layered
from strata.pipeline.layers import LayerConfig
from strata.pipeline.lift import LiftConfig, lift_layers
from strata.pipeline.objects import ObjectConfig, extract_objects
from strata.pipeline.scene_writer import write_scene_bundle
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layered_panorama import PROMPTS  # noqa: E402  (the same 8 scenes)
from run_meta import machine  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
FIT = FitConfig()
NO_FIT = replace(FIT, enabled=False)
# name -> (layer config key, lift, fit, on every scene (True) or the ablation scenes only)
SETTINGS = {
    "one per pixel, no fit": ("data", LiftConfig(detail=0.0), NO_FIT, True),
    "adaptive 3, no fit": ("data", LiftConfig(detail=3.0), NO_FIT, True),
    "adaptive 3 + fit": ("data", LiftConfig(detail=3.0), FIT, True),
    "one per pixel + fit": ("data", LiftConfig(detail=0.0), FIT, False),
    "adaptive 3 + fit x2 iterations": ("data", LiftConfig(detail=3.0), replace(FIT, iterations=2 * FIT.iterations), False),
    "adaptive 12 + fit": ("data", LiftConfig(detail=12.0), FIT, False),
    "ablation: no selector": ("data", LiftConfig(detail=3.0), replace(FIT, selector=False), False),
    "ablation: no outlier removal": ("data", LiftConfig(detail=3.0, filter=False), FIT, False),
    "ablation: fixed N = 3": ("fixed3", LiftConfig(detail=3.0), FIT, False),
}
ABLATION_SCENES = ("living room", "street", "forest")  # the sweep and the ablations (2 shared cores: all 8 would take hours)
LAYERED = {"data": LayeredConfig(), "fixed3": LayeredConfig(layers=LayerConfig(fixed_layers=3))}


def offcentre_psnr(report: dict) -> float | None:
    vals = [v["psnr"] for v in (report.get("offcentre") or {}).values() if v and v["psnr"] is not None]
    return round(float(np.mean(vals)), 3) if vals else None


def raster_speed(seconds: float = 4.0) -> dict:
    """fwd + bwd iterations / s: 50k pixel-tight Gaussians on surfaces 3-4 m away filling a 256x256 view."""
    rng = np.random.default_rng(0)
    n, size = 50_000, 256
    cam = rf.RasterCamera.from_fov(np.eye(3), np.zeros(3), 90.0, size, size)
    z = -3.0 - rng.uniform(0, 1.0, n)
    pos = np.stack([rng.uniform(-1, 1, n) * -z, rng.uniform(-1, 1, n) * -z, z], 1)
    foot = -z / cam.focal * 1.15 * 0.6
    ls = np.log(np.stack([foot, foot, foot * 0.15], 1) * rng.uniform(0.7, 1.5, (n, 1)))
    p = rf.GaussianParams(pos, ls, rng.normal(size=(n, 4)), rng.uniform(0, 1, (n, 3)), np.full(n, 2.0))
    out = rf.render(p, cam)
    rf.render_backward(out, out.rgb)  # compiled (or loaded from the cache) before timing
    k, fwd, bwd = 0, 0.0, 0.0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        a = time.perf_counter()
        out = rf.render(p, cam)
        b = time.perf_counter()
        rf.render_backward(out, out.rgb - 0.5)
        fwd += b - a
        bwd += time.perf_counter() - b
        k += 1
    return {"gaussians": n, "size": size, "iterations_per_s": round(k / (time.perf_counter() - start), 2),
            "forward_ms": round(1000 * fwd / k, 1), "backward_ms": round(1000 * bwd / k, 1)}


def raster_speed_lifted(splats, seconds: float = 4.0) -> dict:
    """fwd + bwd iterations / s on a lifted layer's Gaussians seen by one 256x256 cube face (a real scene's overdraw)."""
    from strata.ops.tangent import TangentView, view_rotation
    from strata.pipeline.fit import _cull, _subset, params_from_splats

    view = TangentView(0, 0, 90)
    cam = rf.RasterCamera.from_fov(view_rotation(view), np.zeros(3), 90.0, 256, 256)
    p = params_from_splats(splats)
    p = _subset(p, _cull(p, [(view, cam)])[0])
    out = rf.render(p, cam)
    rf.render_backward(out, out.rgb)
    k, cpu0, start = 0, time.process_time(), time.perf_counter()
    while time.perf_counter() - start < seconds:
        out = rf.render(p, cam)
        rf.render_backward(out, out.rgb - 0.5)
        k += 1
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    return {"gaussians": p.count, "size": 256, "iterations_per_s": round(k / wall, 2), "cpu_ms_per_iteration": round(1000 * cpu / k, 1)}


def run_setting(folder: Path, layered, prompt: str, lift: LiftConfig, fit: FitConfig) -> tuple[dict, list]:
    """build_scene's lift / objects / fit / bundle on a layered panorama built once -> (summary, per-layer reports)."""
    objects = ObjectConfig()
    extraction = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids, layers_instances(layered),
                                 layered.depth_result.depth, objects, layered.depth_result.indoor) if objects.enabled else None
    t0 = time.perf_counter()
    lifted = lift_layers(layered.rgb, layered.depth, extraction.own if extraction else layered.own, lift)
    lift_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    if fit.enabled:
        fit_scene(lifted, layered, extraction, fit)
    fit_s = time.perf_counter() - t1 if fit.enabled else 0.0
    write_scene_bundle(folder, "bench", prompt, {"lift_detail": lift.detail}, lifted, extraction)
    return {"lift_seconds": round(lift_s, 3), "fit_seconds": round(fit_s, 3), "gaussians": int(sum(x.splats.count for x in lifted)),
            "objects": len(extraction.objects) if extraction else 0}, [x.report for x in lifted]


def main(scenes: list[str] | None = None, width: int = 1024) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    eval_config = EvalConfig(view_size=96, views_per_offset=2)
    speed = raster_speed()
    print(f"raster_fast: {speed}", flush=True)
    rows = []
    names = [n for n in PROMPTS if not scenes or n in scenes]
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            prompt = PROMPTS[name]
            folder = Path(tmp) / name.replace(" ", "_")
            pano_config = PanoramaConfig(width=width, supersample=2)
            result = generate_panorama(prompt, 7, pano_config)
            write_panorama(folder, result, pano_config)
            desc, _, _ = read_ground_truth(folder)
            arrays = pack_scene(desc)
            views = make_views(arrays, eval_config)
            gt_cache: dict = {}
            _, base_splats = load_bundle_splats(baseline_bundle(folder, desc, arrays, eval_config))
            base = summarise(evaluate_splats(base_splats, views, eval_config, arrays, gt_cache)[0])
            base_row = {"gaussians": base_splats.count, "centre": base["centre"], "offcentre": base["offcentre"],
                        "offcentre_psnr": offcentre_psnr(base)}
            layered, layered_s = {}, {}
            for setting, (key, lift, fit, everywhere) in SETTINGS.items():
                if not everywhere and name not in ABLATION_SCENES:
                    continue
                if key not in layered:
                    t0 = time.perf_counter()
                    layered[key] = build_layered_panorama(result.rgb, LAYERED[key])
                    write_layered(folder, layered[key], LAYERED[key])
                    layered_s[key] = time.perf_counter() - t0
                summary, reports = run_setting(folder, layered[key], prompt, lift, fit)
                if "lifted room face" not in speed and setting == "adaptive 3, no fit":
                    _, first = load_bundle_splats(folder)
                    speed["lifted room face"] = raster_speed_lifted(first)
                _, splats = load_bundle_splats(folder)
                score = summarise(evaluate_splats(splats, views, eval_config, arrays, gt_cache)[0])
                row = {"scene": name, "setting": setting, "layers": layered[key].count, **summary,
                       "layered_seconds": round(layered_s[key], 3), "centre": score["centre"], "offcentre": score["offcentre"],
                       "offcentre_psnr": offcentre_psnr(score), "fit": [r.get("fit") for r in reports],
                       "selector_active": sum((r.get("fit") or {}).get("selector_active", 0) for r in reports),
                       "baseline": base_row}
                rows.append(row)
                holes = row["offcentre"]["1.0"]["hole_fraction"] if row["offcentre"]["1.0"] else None
                bholes = base_row["offcentre"]["1.0"]["hole_fraction"] if base_row["offcentre"]["1.0"] else None
                print(f"{name:16s} {setting:32s} N={row['layers'] - 1} {row['gaussians']:>8,} G lift {row['lift_seconds']:4.1f} s "
                      f"fit {row['fit_seconds']:5.1f} s | centre {row['centre']['psnr']:.2f} dB / SSIM {row['centre']['ssim']:.3f}, "
                      f"off {row['offcentre_psnr']} dB, holes@1m {holes} | baseline {base_row['centre']['psnr']:.2f} / "
                      f"{base_row['offcentre_psnr']} dB, holes@1m {bholes}", flush=True)
            write_results(rows, names, scenes, width, eval_config, speed)  # after every scene: a hard stop keeps what ran
    print(json.dumps(summarise_rows(rows), indent=1))


def write_results(rows: list[dict], names: list[str], scenes: list[str] | None, width: int, eval_config: EvalConfig, speed: dict) -> None:
    stem = "fit_gaussians_partial" if scenes else "fit_gaussians"
    summary = summarise_rows(rows)
    out = {"machine": {**machine(), "note": "cores shared with other jobs while this ran: times are noisy; compare within one run"},
           "width": width, "eval": eval_config.__dict__, "fit_config": FIT.__dict__, "raster_speed": speed,
           "scenes": sorted({r["scene"] for r in rows}), "ablation_scenes": list(ABLATION_SCENES), "summary": summary, "rows": rows}
    tmp = RESULTS / f".{stem}.json.tmp"
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    os.replace(tmp, RESULTS / f"{stem}.json")
    chart(summarise_rows([r for r in rows if r["scene"] in ABLATION_SCENES]), RESULTS / f"{stem}.png")


def summarise_rows(rows: list[dict]) -> dict:
    summary = {}
    for setting in SETTINGS:
        sub = [r for r in rows if r["setting"] == setting]
        if not sub:
            continue

        def med(f, sub=sub):
            vals = [f(r) for r in sub if f(r) is not None]
            return round(float(np.median(vals)), 5) if vals else None
        summary[setting] = {
            "scenes": len(sub), "gaussians": med(lambda r: r["gaussians"]), "fit_seconds": med(lambda r: r["fit_seconds"]),
            "lift_seconds": med(lambda r: r["lift_seconds"]),
            "stage_seconds": med(lambda r: r["lift_seconds"] + r["fit_seconds"]),
            "centre_psnr": med(lambda r: r["centre"]["psnr"]), "centre_ssim": med(lambda r: r["centre"]["ssim"]),
            "offcentre_psnr": med(lambda r: r["offcentre_psnr"]),
            **{f"psnr_{d}m": med(lambda r, d=d: r["offcentre"][d]["psnr"] if r["offcentre"][d] else None) for d in ("0.25", "0.5", "1.0")},
            "holes_1m": med(lambda r: r["offcentre"]["1.0"]["hole_fraction"] if r["offcentre"]["1.0"] else None),
            "holes_1m_mean": round(float(np.mean([r["offcentre"]["1.0"]["hole_fraction"] for r in sub if r["offcentre"]["1.0"]])), 5),
            "selector_active": med(lambda r: r["selector_active"]),
        }
        # against the default ("adaptive 3 + fit") on the same scenes: the ablations run on fewer scenes
        ref = {r["scene"]: r for r in rows if r["setting"] == "adaptive 3 + fit"}
        pairs = [(r, ref[r["scene"]]) for r in sub if r["scene"] in ref]
        if pairs and setting != "adaptive 3 + fit":
            summary[setting]["vs_default_same_scenes"] = {
                "centre_psnr": round(float(np.median([a["centre"]["psnr"] - b["centre"]["psnr"] for a, b in pairs])), 3),
                "offcentre_psnr": round(float(np.median([a["offcentre_psnr"] - b["offcentre_psnr"] for a, b in pairs])), 3),
                "fit_seconds_ratio": round(float(np.median([a["fit_seconds"] / max(b["fit_seconds"], 1e-9) for a, b in pairs])), 3),
            }
    base = [r["baseline"] for r in rows if r["setting"] == "adaptive 3 + fit"]
    if base:
        summary["baseline (true depth, one per pixel, single layer)"] = {
            "scenes": len(base), "gaussians": float(np.median([b["gaussians"] for b in base])),
            "centre_psnr": round(float(np.median([b["centre"]["psnr"] for b in base])), 3),
            "centre_ssim": round(float(np.median([b["centre"]["ssim"] for b in base])), 4),
            "offcentre_psnr": round(float(np.median([b["offcentre_psnr"] for b in base if b["offcentre_psnr"] is not None])), 3),
            "holes_1m": round(float(np.median([b["offcentre"]["1.0"]["hole_fraction"] for b in base if b["offcentre"]["1.0"]])), 5),
            "holes_1m_mean": round(float(np.mean([b["offcentre"]["1.0"]["hole_fraction"] for b in base if b["offcentre"]["1.0"]])), 5),
        }
    return summary


def chart(summary: dict, path: Path) -> None:
    """Every setting on the same scenes (the ablation scenes: all settings ran there)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
    for name, s in summary.items():
        if s.get("offcentre_psnr") is None:
            continue
        marker = "s" if name.startswith("baseline") else ("^" if name.startswith("ablation") else "o")
        axes[0].scatter(s["gaussians"], s["offcentre_psnr"], marker=marker, s=60, label=name)
        if "fit_seconds" in s:
            axes[1].scatter(s["fit_seconds"], s["offcentre_psnr"], marker=marker, s=60, label=name)
    axes[0].set_xscale("log")
    axes[0].xaxis.set_minor_formatter(NullFormatter())
    axes[0].set_xlabel("Gaussians (median)")
    axes[1].set_xlabel("fit seconds (median, 1024x512, 2 cores shared with other jobs)")
    for ax in axes:
        ax.set_ylabel("off-centre PSNR, dB (0.25 / 0.5 / 1 m)")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()  # the left plot has every setting, the baseline too
    axes[1].legend(handles, labels, fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle(f"Fitted layered Gaussians: accuracy against cost ({', '.join(ABLATION_SCENES)}; medians)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1:] or None)
