"""Objects as movable assets on 8 procedural scenes (1024x512), against the generator's ground truth.

Per scene, for the estimated depth + segmentation (the default pipeline) and for the oracle ablation
(ground-truth depth and instances, so the objects stage is measured on its own):
- per object matched to a ground-truth object (the majority GT id of its mask, IoU >= 0.3): position
  error of its base centre (the footprint estimate we use, and DreamAnywhere's mask-centroid ray at
  the object's depth), and how much of its GT surface the completed Gaussians cover at 2 cm
  (GT surface: the object alone ray-cast from 12 points around it) plus the symmetric Chamfer
  distance, for each completion: mirror, extrude, front only (no completion);
- moving one object 1 m (the largest resting object, in the first free direction): the bundle is
  edited (``strata.pipeline.compose.edit_folder``: snapped, shadow rebuilt) and the GT description
  is edited by the same placed delta and re-rendered; PSNR of 128x128 views from the capture point
  at the old spot (the revealed background) and at the new spot, and the same views before the move;
- recomposition time of a move (validate, log, compose, rebake the moved object's shadow, write
  the shadow file and scene.json with fsync): median of 5 moves on each bundle at 1024x512.
Writes bench/results/objects_bench.json and objects_bench.png. Machine: 2 shared cores (timings noisy).
"""

from __future__ import annotations

import copy
import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial import cKDTree

from strata.backends.procedural.render import Camera, pack_scene, render
from strata.bundle.manifest import read_manifest
from strata.bundle.scene_bundle import load_bundle_splats
from strata.eval.harness import psnr
from strata.eval.layered import oracle_for
from strata.ops.erp import erp_pixel_directions
from strata.ops.rasterize_reference import rasterize
from strata.pipeline.build import layers_instances
from strata.pipeline.compose import edit_folder, world_points
from strata.pipeline.depth import DepthConfig
from strata.pipeline.layered import LayeredConfig, build_layered_panorama
from strata.pipeline.lift import lift_layers
from strata.pipeline.objects import ObjectConfig, extract_objects
from strata.pipeline.scene_writer import write_scene_bundle
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama
from strata.pipeline.segment import SegmentConfig

RESULTS = Path(__file__).resolve().parent / "results"
PROMPTS = {
    "living room": "a cozy living room with a sofa, an armchair, a coffee table and plants",
    "bedroom": "a bedroom with a bed, a nightstand, a wardrobe and a lamp",
    "kitchen": "a kitchen with a counter, a fridge, stools and a table",
    "office": "an office with desks, chairs, shelves and a plant",
    "lounge": "a modern lounge with two sofas, armchairs, a tv and lamps",
    "study": "a study with a desk, a chair, crates and an armchair",
    "street": "a city street with trees, cars and benches",
    "park": "a park with benches, bushes, rocks and a tent",
}
COMPLETIONS = ("mirror", "extrude", "front_only")
TOL = 0.02  # metres: coverage radius


def gt_surface(desc, obj, width: int = 256) -> np.ndarray:
    """The object's outer surface: the object alone, ray-cast (ERP) from 12 points around it."""
    alone = copy.deepcopy(desc)
    alone.objects = [o for o in alone.objects if o.id == obj.id]
    arrays = pack_scene(alone)
    radius = max(float(np.max(arrays.bound[:, 3])) if len(arrays.bound) else 1.0, 0.3)
    base = np.asarray(obj.position, np.float64)
    dirs = erp_pixel_directions(width, width // 2).reshape(-1, 3)
    out = []
    for k in range(12):
        a = 2 * np.pi * (k % 6) / 6 + (0.5 if k >= 6 else 0.0)
        eye = base + [np.sin(a) * 2 * radius, (0.3 if k < 6 else 1.2) * max(radius, 0.5) + 0.3, np.cos(a) * 2 * radius]
        r = render(arrays, Camera(tuple(eye)), width, width // 2, erp=True, supersample=1)
        d = r.depth.reshape(-1)
        hit = np.isfinite(d) & (r.instance.reshape(-1) == obj.id)
        out.append(eye + dirs[hit] * d[hit, None])
    return np.concatenate(out)


def surface_scores(gt: np.ndarray, est: np.ndarray) -> dict:
    if not len(est) or not len(gt):
        return {"coverage_2cm": 0.0, "chamfer_m": None, "accuracy_2cm": 0.0}
    d_gt, _ = cKDTree(est).query(gt, workers=-1)
    d_est, _ = cKDTree(gt).query(est, workers=-1)
    return {"coverage_2cm": round(float((d_gt <= TOL).mean()), 4), "accuracy_2cm": round(float((d_est <= TOL).mean()), 4),
            "chamfer_m": round(float(0.5 * (d_gt.mean() + d_est.mean())), 4)}


def match_gt(mask: np.ndarray, gt_ids: np.ndarray, desc) -> int | None:
    background = {o.id for o in desc.objects if o.background}
    ids, counts = np.unique(gt_ids[mask], return_counts=True)
    best = max(((c, i) for i, c in zip(ids.tolist(), counts.tolist()) if i and i not in background), default=None)
    if best is None:
        return None
    iou = best[0] / float((mask | (gt_ids == best[1])).sum())
    return best[1] if iou >= 0.3 else None


def view_towards(point: np.ndarray, fov: float = 60.0) -> Camera:
    yaw = float(np.degrees(np.arctan2(point[0], -point[2])))
    pitch = float(np.degrees(np.arctan2(point[1], np.hypot(point[0], point[2]))))
    return Camera((0.0, 0.0, 0.0), yaw, pitch, fov)


def render_pair(desc, folder: Path, camera: Camera, size: int = 128) -> tuple[np.ndarray, np.ndarray]:
    gt = render(pack_scene(desc), camera, size, size, erp=False, supersample=2).rgb
    _, s = load_bundle_splats(folder)
    out = rasterize(s.positions, s.scales, s.rotations, s.colors, s.alphas, s.sh, camera.rotation(),
                    np.asarray(camera.position), camera.fov_y, size, size)
    return gt, np.clip(out.rgb * 255 + 0.5, 0, 255).astype(np.uint8)


def move_experiment(folder: Path, desc, tiles: list) -> dict | None:
    manifest = read_manifest(folder / "scene.json")
    resting = [o for o in manifest["objects"] if o["support_plane"] is not None and o["id"].startswith("obj-")]
    if not resting:
        return None
    obj = max(resting, key=lambda o: o["splat_count"])
    gt_obj = desc.instance(int(obj["id"].split("-")[1]))
    start = np.asarray(obj["transform"]["translation"])
    others = [np.asarray(o.position) for o in desc.objects if not o.background and o.id != gt_obj.id]
    extent = np.asarray(obj["local_aabb"]["max"]) - np.asarray(obj["local_aabb"]["min"])
    for angle in np.radians(np.arange(0, 360, 45) + np.degrees(np.arctan2(-start[0], -start[2]))):
        delta = np.array([np.sin(angle), 0.0, np.cos(angle)])
        target = start + delta
        if np.linalg.norm(target[[0, 2]]) < 0.6 + 0.5 * np.max(extent[[0, 2]]):
            continue  # not onto the capture point
        if others and min(np.linalg.norm((target - p)[[0, 2]]) for p in others) < 0.5 * np.max(extent[[0, 2]]) + 0.3:
            continue
        old_view, new_view = view_towards(start + [0, 0.35, 0]), view_towards(target + [0, 0.35, 0])
        before_old = render_pair(desc, folder, old_view)
        before_new = render_pair(desc, folder, new_view)
        t0 = time.perf_counter()
        composition, result = edit_folder(folder, {"object": obj["id"], "transform": {"translation": [float(v) for v in target]}})
        seconds = time.perf_counter() - t0
        if result.clamped:
            edit_folder(folder, None)
            continue
        placed = np.asarray(result.transform["translation"])
        moved = copy.deepcopy(desc)
        moved.instance(gt_obj.id).position = tuple(np.asarray(gt_obj.position) + (placed - start))
        after_old = render_pair(moved, folder, old_view)
        after_new = render_pair(moved, folder, new_view)
        tiles.append([before_old[0], before_old[1], after_old[0], after_old[1], after_new[0], after_new[1]])
        return {"object": obj["id"], "kind": gt_obj.kind, "moved_m": round(float(np.linalg.norm(placed - start)), 3),
                "psnr_old_spot_before": round(psnr(*before_old), 2), "psnr_old_spot_after": round(psnr(*after_old), 2),
                "psnr_new_spot_before": round(psnr(*before_new), 2), "psnr_new_spot_after": round(psnr(*after_new), 2),
                "first_move_seconds": round(seconds, 3)}
    return None


def time_moves(folder: Path, n: int = 5) -> dict:
    manifest = read_manifest(folder / "scene.json")
    if not manifest["objects"]:
        return {}
    obj = max(manifest["objects"], key=lambda o: o["splat_count"])
    times = []
    for k in range(n):
        now = read_manifest(folder / "scene.json")
        t = next(o for o in now["objects"] if o["id"] == obj["id"])["transform"]["translation"]
        step = 0.1 if k % 2 == 0 else -0.1
        t0 = time.perf_counter()
        edit_folder(folder, {"object": obj["id"], "transform": {"translation": [t[0] + step, t[1], t[2]]}})
        times.append(time.perf_counter() - t0)
    return {"objects": len(manifest["objects"]), "median_s": round(float(np.median(times)), 4), "max_s": round(max(times), 4)}


def run_scene(name: str, prompt: str, width: int, tmp: Path, tiles: list) -> dict:
    folder = tmp / name.replace(" ", "_")
    pconfig = PanoramaConfig(width=width)
    write_panorama(folder, generate_panorama(prompt, 0, pconfig), pconfig)
    desc, _, gt_ids = read_ground_truth(folder)
    with Image.open(folder / "panorama.png") as im:
        rgb = np.asarray(im.convert("RGB"))
    surfaces: dict[int, np.ndarray] = {}
    out: dict = {"prompt": prompt, "gt_objects": [o.kind for o in desc.objects if not o.background]}
    for variant in ("estimated", "oracle"):
        if variant == "oracle":
            config = LayeredConfig(depth=replace(DepthConfig(), backend="oracle"), segment=SegmentConfig(backend="oracle"))
            layered = build_layered_panorama(rgb, config, oracle_for(folder, {"depth", "segment"}))
        else:
            layered = build_layered_panorama(rgb)
        rows = layers_instances(layered)
        per_completion = {}
        for completion in COMPLETIONS:
            t0 = time.perf_counter()
            ex = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids, rows,
                                 layered.depth_result.depth,
                                 ObjectConfig(completion=completion, group_tolerance=0.0 if variant == "oracle" else ObjectConfig().group_tolerance),
                                 layered.depth_result.indoor)  # the oracle's instances are whole objects: no fragments to join
            seconds = time.perf_counter() - t0
            objs = []
            for obj in ex.objects:
                gid = match_gt(obj.mask, gt_ids, desc)
                entry = {"id": obj.id, "gaussians": obj.splats.count, "support": obj.support.kind if obj.support else None}
                if gid is not None:
                    g = desc.instance(gid)
                    if gid not in surfaces:
                        surfaces[gid] = gt_surface(desc, g)
                    pos = np.asarray(g.position)
                    entry.update(gt=g.kind, position_error_m=round(float(np.linalg.norm(np.asarray(obj.transform["translation"]) - pos)), 3),
                                 ray_position_error_m=round(float(np.linalg.norm(np.asarray(obj.ray_translation) - pos)), 3),
                                 **surface_scores(surfaces[gid], world_points(obj.splats, obj.transform)))
                objs.append(entry)
            per_completion[completion] = {"objects": objs, "planes": [p.kind for p in ex.planes], "seconds": round(seconds, 3),
                                          "candidates": len(ex.candidates)}
            if completion == ObjectConfig().completion:
                bundle = folder / f"bundle_{variant}"
                lifted = lift_layers(layered.rgb, layered.depth, ex.own)
                write_scene_bundle(bundle, name.replace(" ", "-"), prompt, {}, lifted, ex)
                per_completion[completion]["move"] = move_experiment(bundle, desc, tiles) if variant == "oracle" else None
                per_completion[completion]["recompose"] = time_moves(bundle)
        out[variant] = per_completion
    return out


OUTDOOR = ("street", "park")


def summarise(scenes: dict) -> dict:
    """Medians over the matched objects (a few huge outdoor ones -- houses, towers -- would swamp a mean),
    for all scenes, the six rooms and the two outdoor scenes."""
    summary = {}
    for variant in ("estimated", "oracle"):
        for completion in COMPLETIONS:
            for group, names in (("all", list(scenes)), ("indoor", [n for n in scenes if n not in OUTDOOR]),
                                 ("outdoor", [n for n in scenes if n in OUTDOOR])):
                rows = [o for n in names for o in scenes[n][variant][completion]["objects"] if "gt" in o]
                found = sum(len(scenes[n][variant][completion]["objects"]) for n in names)

                def median(key):
                    vals = [r[key] for r in rows if r.get(key) is not None]
                    return round(float(np.median(vals)), 4) if vals else None

                summary[f"{variant}/{completion}/{group}"] = {
                    "objects": found, "matched": len(rows), "position_error_m": median("position_error_m"),
                    "ray_position_error_m": median("ray_position_error_m"), "coverage_2cm": median("coverage_2cm"),
                    "accuracy_2cm": median("accuracy_2cm"), "chamfer_m": median("chamfer_m")}
    moves = [s["oracle"][ObjectConfig().completion]["move"] for s in scenes.values() if s["oracle"][ObjectConfig().completion].get("move")]
    for key in ("psnr_old_spot_before", "psnr_old_spot_after", "psnr_new_spot_before", "psnr_new_spot_after"):
        summary[f"move/{key}"] = round(float(np.mean([m[key] for m in moves])), 2) if moves else None
    summary["move/scenes"] = len(moves)
    times = [s[v][ObjectConfig().completion]["recompose"] for s in scenes.values() for v in ("estimated", "oracle")
             if s[v][ObjectConfig().completion].get("recompose")]
    summary["recompose/median_s"] = round(float(np.median([t["median_s"] for t in times])), 4) if times else None
    summary["recompose/max_s"] = round(float(max(t["max_s"] for t in times)), 4) if times else None
    summary["recompose/max_objects"] = max((t["objects"] for t in times), default=0)
    return summary


def chart(summary: dict, tiles: list, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 4 + 2 * len(tiles)))
    grid = fig.add_gridspec(1 + len(tiles), 2, height_ratios=[2] + [1] * len(tiles))
    ax = fig.add_subplot(grid[0, 0])
    keys = [f"{v}/{c}/indoor" for v in ("estimated", "oracle") for c in COMPLETIONS]
    labels = [f"{v}\n{c}" for v in ("estimated", "oracle") for c in COMPLETIONS]
    ax.bar(range(len(labels)), [summary[k]["coverage_2cm"] or 0 for k in keys])
    ax.set_xticks(range(len(labels)), labels, fontsize=7)
    ax.set_ylabel("GT surface covered at 2 cm (rooms, median)")
    ax = fig.add_subplot(grid[0, 1])
    ax.bar(range(len(labels)), [summary[k]["chamfer_m"] or 0 for k in keys], label="Chamfer (m)")
    ax.scatter(range(len(labels)), [summary[k]["position_error_m"] or 0 for k in keys], color="k", zorder=3, label="base centre error (m)")
    ax.set_xticks(range(len(labels)), labels, fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("metres (rooms, median)")
    ax.legend(fontsize=7)
    for r, row in enumerate(tiles):
        ax = fig.add_subplot(grid[1 + r, :])
        ax.imshow(np.concatenate(row, axis=1))
        ax.set_axis_off()
        if r == 0:
            ax.set_title("old spot before (GT | bundle), old spot after, new spot after", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def main() -> int:
    width = int(os.environ.get("OBJECTS_BENCH_WIDTH", "1024"))
    names = sys.argv[1:] or list(PROMPTS)
    tiles: list = []
    start = time.perf_counter()
    scenes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            t0 = time.perf_counter()
            scenes[name] = run_scene(name, PROMPTS[name], width, Path(tmp), tiles)
            print(f"{name}: {time.perf_counter() - t0:.1f} s", flush=True)
    summary = summarise(scenes)
    report = {"width": width, "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared)", "summary": summary,
              "default_completion": ObjectConfig().completion, "scenes": scenes, "seconds": round(time.perf_counter() - start, 1)}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "objects_bench.json").write_text(json.dumps(report, indent=1) + "\n")
    chart(summary, tiles, RESULTS / "objects_bench.png")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
