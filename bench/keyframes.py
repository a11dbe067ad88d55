"""Keyframe completion (#19): what a walker sees 0.5, 1.0 and 1.5 m from the capture point, with and
without the keyframe stage, against the procedural ground truth.

Per scene (one prompt per class, seed 7): the panorama, then the layered panorama once
(``build_layers``), then the rest of the build twice on that same layered panorama -- keyframes off
(``KeyframeConfig(count=0)``) and the default config -- into two scene folders. Views: at each distance
``walk_positions`` (the eval's: spread over the azimuths inside the walkable region, capture height),
yaws 45 / 135 / 225 / 315 (none a keyframe's: theirs are multiples of 60) at pitch 0 and -30, 90 degrees,
``--view`` px; ground truth by the procedural ray caster (2x supersampled), bundles by raster_fast.
Scores per view: PSNR, LPIPS (where installed), holes (alpha < 0.5, as ``strata eval``) and thin (alpha
< 0.9); the single layer lifted from the true depth (``strata.eval.harness.baseline_bundle``) as the
reference the issue names; the capture-point fidelity of both bundles; seconds per build.

Usage:
  python bench/keyframes.py [--width 512] [--only living_room street] [--out bench/results/keyframes_512.json]
  python bench/keyframes.py --table bench/results/keyframes_512.json
  python bench/keyframes.py --chart bench/results/keyframes_512.json     # -> keyframes_512.png
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from run_meta import machine

PROMPTS = {
    "living_room": ("procedural indoor", "a cozy living room with a sofa, a coffee table and a lamp"),
    "bedroom": ("procedural indoor", "a bedroom with a bed, a wardrobe and a nightstand"),
    "office": ("procedural indoor", "an office with a desk, a chair and a shelf"),
    "street": ("procedural outdoor", "a city street with cars and street lamps"),
    "forest": ("procedural outdoor", "a forest with trees, bushes and rocks"),
    "beach": ("procedural outdoor", "a beach with palms, an umbrella and a boat"),
}
DISTANCES = (0.5, 1.0, 1.5)
YAWS = (45.0, 135.0, 225.0, 315.0)
PITCHES = (0.0, -30.0)


def score_views(splats, cams, gts, lpips_model) -> list[dict]:
    from strata.eval.harness import psnr
    from strata.ops import raster_fast as rf

    params = rf.GaussianParams.from_linear(splats.positions, np.maximum(splats.scales, 1e-9), splats.rotations,
                                           splats.colors, splats.alphas)
    rows = []
    for cam, gt in zip(cams, gts):
        out = rf.render(params, cam)
        img = np.clip(out.rgb * 255 + 0.5, 0, 255).astype(np.uint8)
        row = {"psnr": psnr(gt, img), "holes": float((out.alpha < 0.5).mean()), "thin": float((out.alpha < 0.9).mean())}
        if lpips_model is not None:
            row["lpips"] = float(lpips_model.distance(gt, img))
        rows.append(row)
    return rows


def mean_rows(rows: list[dict]) -> dict:
    keys = rows[0].keys() if rows else ()
    return {k: round(float(np.mean([r[k] for r in rows if np.isfinite(r[k])])), 5) for k in keys}


def fill_comparison(splats, record: dict, arrays, size: int, fov: float) -> list[dict]:
    """At each keyframe the stage made, the holes of the bundle without the stage filled by MI-GAN and by
    the membrane, scored against the ground truth on the hole pixels (what "where it measures better" rests on)."""
    from strata.backends.onnx.migan import MiganInpaintModel
    from strata.backends.procedural.render import Camera, render
    from strata.ops import keyframes as kf
    from strata.ops import raster_fast as rf
    from strata.ops.inpaint import inpaint_view

    migan = MiganInpaintModel()
    params = rf.GaussianParams.from_linear(splats.positions, np.maximum(splats.scales, 1e-9), splats.rotations,
                                           splats.colors, splats.alphas)
    rows = []
    for frame in record.get("keyframes", []):
        cam = rf.RasterCamera.from_fov(kf.look_rotation(frame["yaw"], frame["pitch"]), np.array(frame["position"]), fov, size, size)
        out, holes = kf.view_render(params, cam)
        if holes.sum() < 4:
            continue
        gt = render(arrays, Camera(tuple(frame["position"]), frame["yaw"], frame["pitch"], fov), size, size, erp=False, supersample=2).rgb
        image = np.clip(out.rgb * 255 + 0.5, 0, 255).astype(np.uint8)
        row = {"keyframe": frame["keyframe"], "hole_share": round(float(holes.mean()), 5)}
        for name, fill in (("migan", migan.fill_view), ("membrane", lambda im, m: inpaint_view(im, m, "membrane"))):
            start = time.perf_counter()
            filled = fill(image, holes)
            err = filled[holes].astype(np.float64) - gt[holes].astype(np.float64)
            row[name] = {"psnr": round(float(10 * np.log10(255.0**2 / max(np.mean(err**2), 1e-9))), 3),
                         "mae": round(float(np.abs(err).mean()), 3), "seconds": round(time.perf_counter() - start, 3)}
        rows.append(row)
    return rows


def run_one(name: str, kind: str, prompt: str, width: int, view: int, compare_fills: bool = True) -> dict:
    from strata.backends.procedural.render import Camera, pack_scene, render
    from strata.bundle.scene_bundle import load_bundle_splats
    from strata.bundle.walkable import region_from_json
    from strata.eval.capture import CaptureConfig, capture_fidelity
    from strata.eval.capture import _lpips_model
    from strata.eval.harness import EvalConfig, baseline_bundle, walk_positions
    from strata.ops import raster_fast as rf
    from strata.pipeline.build import BuildConfig, build_layers, build_scene
    from strata.pipeline.keyframes import KeyframeConfig, keyframe_size
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama

    lpips_model, _ = _lpips_model()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "scene"
        config = PanoramaConfig(width=width)
        result = generate_panorama(prompt, 7, config)
        write_panorama(base, result, config, prompt, 7)
        rgb = result.rgb
        start, cpu = time.perf_counter(), time.process_time()
        layered = build_layers(base, rgb, prompt, BuildConfig())
        layered_s = time.perf_counter() - start
        out: dict = {"name": name, "class": kind, "width": width, "layered_s": round(layered_s, 2),
                     "layered_cpu_s": round(time.process_time() - cpu, 2), "subjects": {}}
        folders = {}
        for label, cfg in (("without", BuildConfig(keyframes=KeyframeConfig(count=0))), ("with", BuildConfig())):
            folder = Path(tmp) / label
            folder.mkdir()
            for f in ("panorama.png", "ground_truth"):
                os.symlink(base / f, folder / f)
            shutil.copytree(base / "layers", folder / "layers")  # the build records into layers.json
            start, cpu = time.perf_counter(), time.process_time()
            summary = build_scene(folder, rgb, "bench", prompt, {"width": width}, cfg, layered=layered)
            out[f"build_{label}_s"] = round(time.perf_counter() - start, 2)
            out[f"build_{label}_cpu_s"] = round(time.process_time() - cpu, 2)  # this process's CPU seconds: what others' load does not inflate
            out[f"load_{label}"] = round(os.getloadavg()[0], 1)  # the machine's 1-minute load average as the build ended
            out[f"stages_{label}"] = summary["seconds"]
            out[f"checks_{label}"] = summary["capture"]
            folders[label] = folder
        desc, _, _ = read_ground_truth(base)
        arrays = pack_scene(desc)
        manifest, _ = load_bundle_splats(folders["without"])
        region = region_from_json(manifest["walkable"]) if "walkable" in manifest else None
        cams, gts, groups = [], [], []
        for dist in DISTANCES:
            for p in (walk_positions(region, dist, 4) if region is not None else []):
                for pitch in PITCHES:
                    for yaw in YAWS:
                        c = Camera(p, yaw, pitch, 90.0)
                        cams.append(rf.RasterCamera.from_fov(c.rotation(), np.asarray(p), 90.0, view, view))
                        gts.append(render(arrays, c, view, view, erp=False, supersample=2).rgb)
                        groups.append(str(dist))
        out["views"] = {d: groups.count(str(d)) for d in DISTANCES}
        subjects = {"without": folders["without"], "with": folders["with"],
                    "true_depth_single_layer": baseline_bundle(base, desc, arrays, EvalConfig())}
        for label, folder in subjects.items():
            _, splats = load_bundle_splats(folder)
            rows = score_views(splats, cams, gts, lpips_model)
            entry = {"gaussians": int(splats.count),
                     "by_distance": {str(d): mean_rows([r for r, g in zip(rows, groups) if g == str(d)]) for d in DISTANCES}}
            if label != "true_depth_single_layer":
                cap = capture_fidelity(splats, rgb, CaptureConfig())
                entry["capture"] = {k: cap[k] for k in ("psnr", "psnr_min", "lpips", "holes")}
            out["subjects"][label] = entry
        kf_path = folders["with"] / "keyframes.json"
        if kf_path.exists():
            record = json.loads(kf_path.read_text())
            out["keyframes"] = {k: record.get(k) for k in ("added", "method", "seconds", "probed_seconds", "refine", "note")}
            out["keyframes"]["count"] = len(record.get("keyframes", []))
            if compare_fills:
                _, bare = load_bundle_splats(folders["without"])
                size = keyframe_size(width, KeyframeConfig())
                out["fill_comparison"] = fill_comparison(bare, record, arrays, size, KeyframeConfig().fov)
        out["keyframes_reverted"] = summary["capture"].get("keyframes", {}).get("reverted", 0)
    return out


def table(path: Path) -> str:
    data = json.loads(Path(path).read_text())
    lines = [f"{data['meta']['width']} px, commit {data['meta']['commit']}, {data['meta']['cpus']} CPUs",
             "| class (n) | distance | holes % without → with (true-depth layer) | PSNR dB without → with (true-depth) | LPIPS without → with |",
             "|---|---|---|---|---|"]
    classes: dict[str, list[dict]] = {}
    for row in data["rows"]:
        classes.setdefault(row["class"], []).append(row)
    for kind, rows in classes.items():
        for d in DISTANCES:
            def avg(subject, key):
                vals = [r["subjects"][subject]["by_distance"][str(d)].get(key) for r in rows]
                vals = [v for v in vals if v is not None]
                return float(np.mean(vals)) if vals else float("nan")
            lines.append(f"| {kind} ({len(rows)}) | {d} m | {100 * avg('without', 'holes'):.2f} → {100 * avg('with', 'holes'):.2f} "
                         f"({100 * avg('true_depth_single_layer', 'holes'):.2f}) | {avg('without', 'psnr'):.2f} → {avg('with', 'psnr'):.2f} "
                         f"({avg('true_depth_single_layer', 'psnr'):.2f}) | {avg('without', 'lpips'):.3f} → {avg('with', 'lpips'):.3f} |")
    lines.append("")
    lines.append("| scene | capture PSNR without → with | build wall s without → with (+%) | build CPU s without → with (+%) | keyframes / Gaussians added |")
    lines.append("|---|---|---|---|---|")
    for row in data["rows"]:
        s = row["subjects"]
        cells = []
        for suffix in ("_s", "_cpu_s"):
            if f"build_with{suffix}" not in row:
                cells.append("-")
                continue
            t0 = row[f"layered{suffix}"] + row[f"build_without{suffix}"]
            t1 = row[f"layered{suffix}"] + row[f"build_with{suffix}"]
            cells.append(f"{t0:.0f} → {t1:.0f} (+{100 * (t1 - t0) / t0:.0f} %)")
        lines.append(f"| {row['name']} | {s['without']['capture']['psnr']:.2f} → {s['with']['capture']['psnr']:.2f} | "
                     f"{cells[0]} | {cells[1]} | {row.get('keyframes', {}).get('count')} / {row.get('keyframes', {}).get('added')} |")
    return "\n".join(lines)


def chart(path: Path, png: Path) -> None:
    """Per class: PSNR, LPIPS and holes by distance, without / with the stage and the true-depth single layer."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = json.loads(Path(path).read_text())
    classes: dict[str, list[dict]] = {}
    for row in data["rows"]:
        classes.setdefault(row["class"], []).append(row)
    fig, axes = plt.subplots(len(classes), 3, figsize=(13, 3.6 * len(classes)), squeeze=False)
    styles = {"without": ("#c44", "without keyframes"), "with": ("#36c", "with keyframes"),
              "true_depth_single_layer": ("#777", "single layer, true depth")}
    for i, (kind, rows) in enumerate(classes.items()):
        for j, (key, label, scale) in enumerate((("psnr", "PSNR dB", 1), ("lpips", "LPIPS", 1), ("holes", "holes % (alpha < 0.5)", 100))):
            ax = axes[i][j]
            for subject, (colour, name) in styles.items():
                ys = [scale * float(np.mean([r["subjects"][subject]["by_distance"][str(d)].get(key, np.nan) for r in rows])) for d in DISTANCES]
                ax.plot(DISTANCES, ys, "o-", color=colour, label=name)
            if key == "holes":
                ax.axhline(0.2, color="g", ls=":", lw=1, label="target at 1.5 m")
            ax.set_xlabel("metres from the capture point")
            ax.set_title(f"{kind} ({len(rows)}): {label}", fontsize=9)
            ax.legend(fontsize=7)
    meta = data["meta"]
    fig.suptitle(f"keyframe completion at {meta['width']} px, commit {meta['commit']}, {meta['cpus']} CPUs")
    fig.tight_layout()
    fig.savefig(png, dpi=100)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--view", type=int, default=128)
    ap.add_argument("--only", nargs="*", default=None, help="scene names (default: all of PROMPTS)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--table", default=None, help="print the with / without table of a result file")
    ap.add_argument("--chart", default=None, help="draw a result file's chart (next to it, .png)")
    args = ap.parse_args()
    if args.table:
        print(table(Path(args.table)))
        return 0
    if args.chart:
        chart(Path(args.chart), Path(args.chart).with_suffix(".png"))
        return 0
    out = Path(args.out or Path(__file__).parent / "results" / f"keyframes_{args.width}.json")
    names = args.only or list(PROMPTS)
    unknown = [n for n in names if n not in PROMPTS]
    if unknown:
        print(f"keyframes bench: unknown scene {unknown} (known: {', '.join(PROMPTS)})", file=sys.stderr)
        return 2
    data = {"meta": {**machine(), "width": args.width, "view": args.view, "started": time.strftime("%Y-%m-%d %H:%M:%S")}, "rows": []}
    for name in names:
        kind, prompt = PROMPTS[name]
        start = time.perf_counter()
        data["rows"].append(run_one(name, kind, prompt, args.width, args.view))
        print(f"{name}: {time.perf_counter() - start:.0f} s", flush=True)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        os.replace(tmp, out)
    print(table(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
