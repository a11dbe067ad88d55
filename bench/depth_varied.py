"""Depth on the varied procedural set: the geometric prior as it was (one Manhattan box, a 1.6 m camera)
against the room layout (strata.ops.room_layout: walls at any angles, ceiling planes, the camera
height from the floor-ceiling ratio), per scene class, as distributions.

The generator samples what it used to hold fixed (camera height 1-2 m, room yaw, rectangle / L /
slanted rooms, flat / sloped / vaulted ceilings, doorways, tilted ground), so each seed is a
different capture. Two parts:

- depth (every scene, and the scenes tests hold to a bound, EXTRA, in classes of their own; fast): AbsRel and delta < 1.25 on non-sky pixels, and the camera height error,
  for both priors; classes: indoor by room shape, by ceiling and by camera band; outdoor by ground
  (flat or tilted) -- each with min / quartiles / max, not only a median;
- off-centre (the first ``--builds`` scenes of each scene type; full builds): the whole build with
  each prior (``strata.pipeline.build.build_scene``), both bundles and the single layer lifted at the
  true depth (the ceiling of what a one-layer lift can do) drawn from the same cameras 0.5 m and 1 m
  from the capture point in the free space of the ground truth (``strata.eval.harness.make_views``,
  not the estimated walkable region, so every subject sees the same views); PSNR per offset.

Usage:
  python bench/depth_varied.py [--width 512] [--seeds 6] [--builds 2] [--before REV] [--only TYPE ...] [--out bench/results/depth_varied.json]
    [--offcentre-scenes TYPE:SEED ...] [--offcentre-priors fixed estimated no_door_cue]
    (chosen scenes for the off-centre part, and the variants built: no_door_cue is today's prior without the door cue)
  python bench/depth_varied.py --chart bench/results/depth_varied.json [--png bench/results/depth_varied.png]
  python bench/depth_varied.py --maps living_room:1 bedroom:0 test_bedroom:7 [--maps-dir bench/results/depth_maps]
    (per-pixel error maps: the panorama | log2(prior / truth), blue too near, red too far, sky grey;
     the truth's depth | the prior's; the prior's classes | its enclosing surfaces)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from capture_fidelity import PROMPTS as CAPTURE_PROMPTS
from run_meta import machine

ROOT = Path(__file__).resolve().parent.parent
# the capture bench's prompts, the scene types with the most room to vary (rooms, and outdoors on
# flat, relief and tilted ground)
PROMPTS = {k: CAPTURE_PROMPTS[k] for k in ("living_room", "bedroom", "kitchen", "office", "street", "forest", "beach", "mountains")}
INDOOR = ("living_room", "bedroom", "kitchen", "office")
# scenes the tests hold to a bound, scored beside the set in a class of their own (not in "indoor: all"):
# name -> (prompt, seed)
EXTRA = {"test_bedroom": ("a bedroom with a bed, a nightstand, a wardrobe and a lamp", 7)}  # tests/test_layered.py's: a sloped ceiling


def prompt_of(name: str) -> str:
    return EXTRA[name][0] if name in EXTRA else PROMPTS[name]



def priors():
    from strata.ops.depth_prior import PriorParams

    return {"fixed": PriorParams(walls="box", camera_height=1.6), "estimated": PriorParams()}


def offcentre_priors(names: list[str]) -> dict:
    """The variants the off-centre part builds: ``priors()`` and "no_door_cue" (today's prior without the door-height
    cue, strata.ops.scale_cues: the scale from the floor-ceiling ratio alone)."""
    from strata.ops.depth_prior import PriorParams

    return {k: {**priors(), "no_door_cue": PriorParams(door_cue=False)}[k] for k in names}


def classes_of(name: str, layout: dict) -> list[str]:
    if name in EXTRA:
        return [f"test: {name} ({layout['ceiling']} ceiling)"]
    if name in INDOOR:
        h = layout["camera_height"]
        band = "low camera (< 1.3 m)" if h < 1.3 else "high camera (> 1.7 m)" if h > 1.7 else "camera 1.3-1.7 m"
        out = ["indoor: all", f"indoor: {layout['room_shape']}", f"indoor: {layout['ceiling']} ceiling", f"indoor: {band}"]
        out.append("indoor: doorway" if layout.get("doorway") else "indoor: no doorway")
        return out
    tilted = abs(layout.get("ground_slope_deg", 0.0)) > 0.5
    return ["outdoor: all", f"outdoor: {name}", f"outdoor: {'tilted' if tilted else 'flat'} ground"]


def depth_rows(width: int, seeds: int) -> list[dict]:
    from strata.eval.layered import depth_metrics
    from strata.ops.depth_prior import PriorParams, estimate_prior_depth
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    rows = []
    scenes = [(name, prompt, seed) for name, prompt in PROMPTS.items() for seed in range(seeds)]
    for name, prompt, seed in scenes + [(name, prompt, seed) for name, (prompt, seed) in EXTRA.items()]:
        result = generate_panorama(prompt, seed, PanoramaConfig(width=width))
        layout = result.description.layout
        row = {"scene": name, "seed": seed, "truth": {k: v for k, v in layout.items() if k != "room_polygon"},
               "classes": classes_of(name, layout)}
        # given the capture's true camera height: what the depth would be once the scale is known (outdoors
        # nothing in the image measures it), so the shape error shows apart from the scale error
        variants = {**priors(), "given_height": PriorParams(camera_height=layout["camera_height"])}
        for key, params in variants.items():
            start = time.perf_counter()
            prior = estimate_prior_depth(result.rgb, params)
            m = depth_metrics(prior.depth, result.ground_truth.depth)
            row[key] = {"absrel": round(m["absrel"], 4), "delta1": round(m["delta1"], 4),
                        "log2": round(log2_error(prior.depth, result.ground_truth.depth), 4), "indoor": prior.indoor,
                        "camera_height": round(prior.camera_height, 3),
                        "decided": prior.cues[-1].get("decided") if prior.cues else None,
                        "ceiling": (prior.room or {}).get("ceiling"), "seconds": round(time.perf_counter() - start, 3)}
        rows.append(row)
        print(f"{name:12s} seed {seed}  h {layout['camera_height']:.2f} -> {row['estimated']['camera_height']:.2f}  "
              f"AbsRel fixed {row['fixed']['absrel']:.3f}  estimated {row['estimated']['absrel']:.3f}", flush=True)
    return rows


def log2_error(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean |log2(pred / truth)| on the non-sky pixels: AbsRel's symmetric twin (AbsRel charges 4 for 500 m
    against 100, 0.8 for 100 against 500, so a change that pulls far things near can gain AbsRel and be worse)."""
    from strata.eval.layered import SKY_DEPTH

    valid = np.isfinite(gt) & (gt < SKY_DEPTH) & (gt > 0)
    return float(np.mean(np.abs(np.log2(np.maximum(pred[valid], 1e-3) / gt[valid]))))


BEFORE_SCRIPT = """
import json, sys
import numpy as np
from strata.ops.depth_prior import estimate_prior_depth
out = {}
for path in sys.argv[1:]:
    rgb = np.load(path)
    prior = estimate_prior_depth(rgb)
    np.save(path.replace('.rgb.npy', '.before.npy'), prior.depth.astype(np.float32))
    out[path] = {"indoor": bool(prior.indoor), "camera_height": float(prior.camera_height),
                 "decided": prior.cues[-1].get("decided") if prior.cues else None}
print(json.dumps(out))
"""


def add_before(rows: list[dict], width: int, rev: str) -> str:
    """The prior as it was at ``rev`` (a git worktree, the old code in a subprocess) on the same
    panoramas from today's generator: the honest "before" (the "fixed" variant is today's code with the
    old assumptions switched back on, not the old code)."""
    from strata.eval.layered import depth_metrics
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev], check=True, capture_output=True)
        try:
            paths, truths = [], []
            for row in rows:
                result = generate_panorama(prompt_of(row["scene"]), row["seed"], PanoramaConfig(width=width))
                path = Path(tmp) / f"{row['scene']}_{row['seed']}.rgb.npy"
                np.save(path, result.rgb)
                paths.append(str(path))
                truths.append(result.ground_truth.depth)
            env = {**os.environ, "PYTHONPATH": str(tree / "server")}
            done = subprocess.run([sys.executable, "-c", BEFORE_SCRIPT, *paths], check=True, capture_output=True, text=True, env=env)
            read = json.loads(done.stdout.strip().splitlines()[-1])
            for row, path, truth in zip(rows, paths, truths):
                m = depth_metrics(np.load(path.replace(".rgb.npy", ".before.npy")), truth)
                before = np.load(path.replace(".rgb.npy", ".before.npy"))
                row["before"] = {"absrel": round(m["absrel"], 4), "delta1": round(m["delta1"], 4), "log2": round(log2_error(before, truth), 4),
                                 "indoor": read[path]["indoor"], "camera_height": round(read[path]["camera_height"], 3),
                                 "decided": read[path]["decided"]}
            resolved = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)
    return resolved


def offcentre_rows(width: int, builds: int, scenes: list[str] | None = None, variants: tuple = ("fixed", "estimated")) -> list[dict]:
    from strata.backends.procedural.render import pack_scene
    from strata.bundle.scene_bundle import load_bundle_splats
    from strata.eval.harness import EvalConfig, baseline_bundle, evaluate_splats, make_views, summarise
    from strata.pipeline.build import BuildConfig, build_scene
    from strata.pipeline.depth import DepthConfig
    from strata.pipeline.layered import LayeredConfig
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

    rows = []
    config = EvalConfig(view_size=128, views_per_offset=4, baseline_width=width)
    chosen = [(n, int(s)) for n, s in (x.split(":") for x in scenes)] if scenes else \
        [(name, seed) for name in PROMPTS for seed in range(builds)]
    for name, seed in chosen:
        prompt = PROMPTS[name]
        with tempfile.TemporaryDirectory() as tmp:
            row: dict = {"scene": name, "seed": seed}
            pano = PanoramaConfig(width=width)
            result = generate_panorama(prompt, seed, pano)
            arrays = pack_scene(result.description)
            views = [v for v in make_views(arrays, config) if v.group in ("0.5", "1.0")]
            row["truth"] = {k: v for k, v in result.description.layout.items() if k != "room_polygon"}
            row["classes"] = classes_of(name, result.description.layout)
            gt_cache: dict = {}
            base_folder = None
            for key, params in offcentre_priors(list(variants)).items():
                folder = Path(tmp) / key
                write_panorama(folder, result, pano, prompt, seed)
                build = BuildConfig(layered=LayeredConfig(depth=DepthConfig(prior=params)))
                start = time.perf_counter()
                build_scene(folder, result.rgb, "bench", prompt, {"width": width}, build)
                _, splats = load_bundle_splats(folder)
                groups, _ = evaluate_splats(splats, views, config, arrays, gt_cache)
                row[key] = {**summarise(groups)["offcentre"], "build_seconds": round(time.perf_counter() - start, 1)}
                base_folder = base_folder or folder  # the panorama and its ground truth: the same in every variant's folder
            _, splats = load_bundle_splats(baseline_bundle(base_folder, result.description, arrays, config))
            groups, _ = evaluate_splats(splats, views, config, arrays, gt_cache)
            row["true_depth_single_layer"] = summarise(groups)["offcentre"]
            rows.append(row)
            psnr = {k: {o: (row[k].get(o) or {}).get("psnr") for o in ("0.5", "1.0")} for k in (*variants, "true_depth_single_layer")}
            print(f"{name:12s} seed {seed} off-centre PSNR 0.5 / 1.0 m: " +
                  "  ".join(f"{k} {v['0.5']} / {v['1.0']}" for k, v in psnr.items()), flush=True)
    return rows


def error_maps(scenes: list[str], width: int, folder: Path) -> None:
    """For each "type:seed" in ``scenes``, a PNG of the panorama beside the prior's per-pixel log2 error
    against the truth (jet, -1..+1: blue half as far as the truth, red twice), the two depths (turbo, log,
    0.5-15 m) and the prior's classes and enclosing surfaces, to look at what dominates a scene's error."""
    import cv2

    from strata.eval.layered import SKY_DEPTH, depth_metrics
    from strata.ops.depth_prior import estimate_prior_depth
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    def colour(x: np.ndarray, lo: float, hi: float, cmap: int) -> np.ndarray:
        t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
        return cv2.applyColorMap((t * 255).astype(np.uint8), cmap)[..., ::-1]

    folder.mkdir(parents=True, exist_ok=True)
    for spec in scenes:
        name, seed = spec.split(":")
        result = generate_panorama(prompt_of(name), int(seed), PanoramaConfig(width=width))
        truth = result.ground_truth.depth
        prior = estimate_prior_depth(result.rgb)
        sky = ~(np.isfinite(truth) & (truth < SKY_DEPTH))
        err = colour(np.log2(np.maximum(prior.depth, 1e-3) / np.where(sky, 1.0, truth)), -1.0, 1.0, cv2.COLORMAP_JET)
        err[sky] = 128
        depth = [colour(np.log(np.clip(d, 0.5, 15.0)), np.log(0.5), np.log(15.0), cv2.COLORMAP_TURBO) for d in (truth, prior.depth)]
        classes = np.repeat((prior.classes * 60).astype(np.uint8)[..., None], 3, axis=2)
        surfaces = colour(prior.surfaces.astype(np.float64), 0.0, 10.0, cv2.COLORMAP_TURBO)
        grid = np.concatenate([np.concatenate(pair, axis=1) for pair in ((result.rgb, err), depth, (classes, surfaces))], axis=0)
        out = folder / f"{name}_{seed}.png"
        cv2.imwrite(str(out), np.ascontiguousarray(grid[..., ::-1]))
        print(f"{out}: AbsRel {depth_metrics(prior.depth, truth)['absrel']:.3f}, log2 error {log2_error(prior.depth, truth):.3f}, camera {prior.camera_height:.2f} m "
              f"(truth {result.description.layout['camera_height']:.2f}), ceiling {(prior.room or {}).get('ceiling')}")


def distribution(values: list[float]) -> dict | None:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], np.float64)
    if not len(v):
        return None
    q = np.quantile(v, [0.0, 0.25, 0.5, 0.75, 1.0])
    return {"n": int(len(v)), "min": round(q[0], 4), "p25": round(q[1], 4), "median": round(q[2], 4), "p75": round(q[3], 4),
            "max": round(q[4], 4), "mean": round(float(v.mean()), 4), "share_le_0.12": round(float(np.mean(v <= 0.12)), 3)}


def summarise_depth(rows: list[dict]) -> dict:
    names = sorted({c for r in rows for c in r["classes"]})
    out = {}
    keys = [k for k in ("before", "fixed", "estimated", "given_height") if all(k in r for r in rows)]
    for c in names:
        sel = [r for r in rows if c in r["classes"]]
        out[c] = {k: {"absrel": distribution([r[k]["absrel"] for r in sel]), "log2": distribution([r[k]["log2"] for r in sel]),
                      "indoor_read_as_outdoor": round(float(np.mean([not r[k]["indoor"] for r in sel])), 3) if c.startswith("indoor") else None,
                      "camera_height_error": distribution([abs(r[k]["camera_height"] - r["truth"]["camera_height"]) for r in sel]),
                      "camera_height_log_error": distribution([abs(np.log(r[k]["camera_height"] / r["truth"]["camera_height"])) for r in sel])}
                  for k in keys}
    return out


def summarise_offcentre(rows: list[dict]) -> dict:
    names = sorted({c for r in rows for c in r["classes"]})
    out = {}
    for c in names:
        sel = [r for r in rows if c in r["classes"]]
        out[c] = {}
        keys = [k for k in ("fixed", "estimated", "no_door_cue") if all(k in r for r in sel)]
        for offset in ("0.5", "1.0"):
            gap = {k: distribution([(r[k].get(offset) or {}).get("psnr", np.nan) - (r["true_depth_single_layer"].get(offset) or {}).get("psnr", np.nan)
                                    for r in sel]) for k in keys}
            out[c][offset] = {"psnr_minus_true_depth": gap,
                              "psnr": {k: distribution([(r[k].get(offset) or {}).get("psnr") for r in sel])
                                       for k in (*keys, "true_depth_single_layer")}}
    return out


def chart(path: Path, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = json.loads(path.read_text())
    rows = data["depth"]
    names = sorted({c for r in rows for c in r["classes"]}, key=lambda c: (not c.startswith("indoor"), c))
    fig, axes = plt.subplots(1, 2 if data.get("offcentre") else 1, figsize=(16, 6), squeeze=False)
    ax = axes[0, 0]
    for i, c in enumerate(names):
        sel = [r for r in rows if c in r["classes"]]
        variants = [(k, o, c, l) for k, o, c, l in (("before", -0.27, "#999", f"before ({data.get('before_commit')})"),
                                                      ("fixed", -0.09, "#c44", "today, box + 1.6 m"), ("estimated", 0.09, "#36c", "today, room layout"),
                                                      ("given_height", 0.27, "#3a3", "today, given the true camera height"))
                    if all(k in r for r in rows)]
        for key, off, colour, label in variants:
            v = [min(r[key]["absrel"], 1.0) for r in sel]
            ax.scatter(np.full(len(v), i + off) + np.random.default_rng(i).uniform(-0.04, 0.04, len(v)), v, s=10, color=colour, alpha=0.7,
                       label=label if i == 0 else None)
            ax.plot([i + off - 0.1, i + off + 0.1], [np.median(v)] * 2, color=colour, lw=2)
    ax.axhline(0.12, color="k", ls=":", lw=1, label="target 0.12")
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("depth AbsRel (non-sky, clipped at 1)")
    ax.set_title(f"depth per scene, per class ({data['width']} px; {data['machine']['commit']})")
    ax.legend(fontsize=8)
    if data.get("offcentre"):
        ax = axes[0, 1]
        orows = data["offcentre"]
        onames = sorted({c for r in orows for c in r["classes"]}, key=lambda c: (not c.startswith("indoor"), c))
        for i, c in enumerate(onames):
            sel = [r for r in orows if c in r["classes"]]
            for off, key, colour, label in ((-0.18, "fixed", "#c44", "today, box + 1.6 m"), (0.18, "estimated", "#36c", "today, room layout"),
                                            (0.0, "no_door_cue", "#999", "today, no door-height cue")):
                if not all(key in r for r in sel):
                    continue
                v = [(r[key].get("1.0") or {}).get("psnr", np.nan) - (r["true_depth_single_layer"].get("1.0") or {}).get("psnr", np.nan) for r in sel]
                ax.scatter(np.full(len(v), i + off), v, s=14, color=colour, alpha=0.7, label=label if i == 0 else None)
        ax.axhline(-1.0, color="k", ls=":", lw=1, label="target: -1 dB")
        ax.set_xticks(range(len(onames)), onames, rotation=60, ha="right", fontsize=8)
        ax.set_ylabel("off-centre PSNR at 1 m minus the true-depth single layer (dB)")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=90)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=512)
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--builds", type=int, default=2, help="full builds per scene type for the off-centre part (0: skip)")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "depth_varied.json")
    parser.add_argument("--before", help="also score the depth prior of this git revision on the same panoramas (e.g. 789753a)")
    parser.add_argument("--offcentre-scenes", nargs="*", metavar="TYPE:SEED", help="build these scenes for the off-centre part (instead of --builds per type)")
    parser.add_argument("--offcentre-priors", nargs="*", default=["fixed", "estimated"], choices=["fixed", "estimated", "no_door_cue"])
    parser.add_argument("--only", nargs="*", choices=sorted(PROMPTS), help="only these scene types")
    parser.add_argument("--chart", type=Path, help="only draw the chart of an existing result")
    parser.add_argument("--png", type=Path, default=ROOT / "bench" / "results" / "depth_varied.png")
    parser.add_argument("--maps", nargs="*", metavar="TYPE:SEED", help="only write per-pixel error maps of these scenes")
    parser.add_argument("--maps-dir", type=Path, default=ROOT / "bench" / "results" / "depth_maps")
    args = parser.parse_args()
    if args.maps:
        error_maps(args.maps, args.width, args.maps_dir)
        return
    if args.chart:
        chart(args.chart, args.png)
        return
    for name in [k for k in PROMPTS if args.only and k not in args.only]:
        del PROMPTS[name]  # both parts and the classes read the scene types from here
    start = time.perf_counter()
    rows = depth_rows(args.width, args.seeds)
    before_commit = add_before(rows, args.width, args.before) if args.before else None
    orows = offcentre_rows(args.width, args.builds, args.offcentre_scenes, tuple(args.offcentre_priors)) if args.builds or args.offcentre_scenes else []
    out = {"machine": machine(),
           "width": args.width, "seeds": args.seeds, "before_commit": before_commit, "priors": {"fixed": "walls='box', camera_height=1.6 (the prior before)",
                                                                "estimated": "defaults (room layout, measured camera height)",
                                                                "given_height": "defaults, given the capture's true camera height (depth part only)"},
           "summary": {"depth": summarise_depth(rows), "offcentre": summarise_offcentre(orows) if orows else None},
           "depth": rows, "offcentre": orows, "seconds": round(time.perf_counter() - start, 1)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(args.out)
    chart(args.out, args.png)
    for c, v in out["summary"]["depth"].items():
        print(f"{c:34s} " + "  ".join(f"{k}: median {d['absrel']['median']:.3f} p75 {d['absrel']['p75']:.3f} <=0.12 {d['absrel']['share_le_0.12']:.2f}"
                                      for k, d in v.items()))


if __name__ == "__main__":
    main()
