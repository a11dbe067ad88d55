"""Render a bundle's Gaussians (reference rasteriser) and the ground truth (ray caster) from the same cameras; score them.

Camera sets: "centre" — the capture point, the 6 cube faces; "offcentre" — at 0.25 m, 0.5 m and
1.0 m from it in random directions inside the free space (never inside an object), looking in
random directions (when scene.json has a ``walkable`` region, only points inside it). Metrics per view: PSNR, SSIM (scikit-image), hole fraction (accumulated
alpha < 0.5) and depth AbsRel where the render has depth; a set reports the mean over its views.
``no_reference``: NIQE and BRISQUE (``strata.eval.noref``) of panorama.png and of the bundle's four
level views from the capture point (and of the same views resampled from the panorama), the
measures HunyuanWorld and LayerPano3D report for their worlds.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image
from skimage.metrics import structural_similarity

from ..backends.procedural.render import Camera, SceneArrays, pack_scene, render
from ..backends.procedural.scene import SceneDescription
from ..bundle.manifest import read_manifest
from ..bundle.scene_bundle import MANIFEST, load_bundle_splats, write_layer_bundle
from ..bundle.splats import Splats
from ..bundle.walkable import region_from_json
from ..ops.rasterize_reference import rasterize
from ..pipeline.panorama import read_ground_truth
from .baseline import lift_erp_pixels
from .capture import ZOOM, CaptureConfig, capture_fidelity, magnified_fidelity
from .noref import BLOCK as NOREF_BLOCK
from .noref import load_params as load_noref_params
from .noref import scores as noref_scores
from .report import contact_sheet

OFFSETS = (0.25, 0.5, 1.0)
WALK_OFFSETS = (0.5, 1.0)  # metres from the capture point, inside the walkable region, at capture height
WALK_DIRECTIONS = 16  # candidate directions per offset; the positions are spread evenly over those inside
CUBE_FACES = ((0.0, 0.0), (90.0, 0.0), (180.0, 0.0), (-90.0, 0.0), (0.0, 90.0), (0.0, -90.0))


@dataclass(frozen=True)
class EvalConfig:
    view_size: int = 192  # square views, pixels
    fov: float = 90.0  # vertical field of view of every view, degrees
    views_per_offset: int = 4  # off-centre views at each of OFFSETS
    baseline_width: int = 768  # ERP width the baseline is lifted at (~ the views' angular resolution)
    gt_supersample: int = 2  # anti-aliasing of the ground-truth renders
    seed: int = 0  # camera placement
    walk_positions: int = 4  # off-centre positions per WALK_OFFSETS distance inside the walkable region
    walk_view_size: int = 128  # pixels of each of their views (4 yaws, 90 degrees, level)
    no_reference: bool = True  # NIQE / BRISQUE of the panorama and the capture-point views (needs make setup's parameters)
    zoom: int = ZOOM  # the capture-point views also scored magnified this many times ("input"."zoom"); 0 = not


@dataclass
class View:
    group: str  # "centre" or the offset in metres as a string
    camera: Camera


@dataclass
class ViewScore:
    psnr: float
    ssim: float
    hole_fraction: float
    depth_absrel: float | None


@dataclass
class EvalResult:
    scores: dict[str, dict[str, list[ViewScore]]] = field(default_factory=dict)  # subject -> group -> views
    images: dict[str, list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)  # subject -> (gt, render)


def point_is_free(arrays: SceneArrays, p: np.ndarray, clearance: float = 0.2) -> bool:
    """No surface within ``clearance`` in 26 directions, and the point is not enclosed by an object."""
    dirs = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)], float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    hits = []
    for d in dirs:
        yaw = np.degrees(np.arctan2(d[0], -d[2]))
        pitch = np.degrees(np.arcsin(np.clip(d[1], -1, 1)))
        r = render(arrays, Camera(tuple(p), yaw, pitch, 1.0), 1, 1, erp=False, supersample=1)
        hits.append((float(r.depth[0, 0]), int(r.instance[0, 0])))
    if min(t for t, _ in hits) < clearance:
        return False
    # inside a closed object, every direction hits the same foreground instance
    fg = {i for _, i in hits}
    return len(fg) > 1


def make_views(arrays: SceneArrays, config: EvalConfig, walkable=None) -> list[View]:
    """``walkable``: a ``strata.ops.walkable.WalkableRegion``; off-centre points then also lie inside it."""
    rng = np.random.default_rng(config.seed)
    views = [View("centre", Camera((0.0, 0.0, 0.0), yaw, pitch, config.fov)) for yaw, pitch in CUBE_FACES]
    for offset in OFFSETS:
        made, tries = 0, 0
        while made < config.views_per_offset and tries < 400:
            tries += 1
            d = rng.normal(size=3)
            d[1] *= 0.4  # mostly sideways: a person steps, rarely jumps
            d /= np.linalg.norm(d)
            p = d * offset
            if walkable is not None and not walkable.contains(p[0], p[2]):
                continue
            if not point_is_free(arrays, p):
                continue
            views.append(View(str(offset), Camera(tuple(p), float(rng.uniform(-180, 180)), float(rng.uniform(-30, 30)), config.fov)))
            made += 1
    return views


def psnr(gt: np.ndarray, out: np.ndarray) -> float:
    """PSNR in dB of two uint8 arrays of one shape (inf when identical)."""
    mse = float(np.mean((out.astype(np.float64) - gt.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(255.0**2 / mse))


def score(gt_rgb: np.ndarray, gt_depth: np.ndarray, out_rgb: np.ndarray, alpha: np.ndarray, depth: np.ndarray) -> ViewScore:
    rgb = np.clip(out_rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
    psnr_db = psnr(gt_rgb, rgb)
    ssim = float(structural_similarity(gt_rgb, rgb, channel_axis=2, data_range=255))
    covered = alpha >= 0.5
    valid = covered & np.isfinite(gt_depth) & np.isfinite(depth) & (gt_depth > 0)
    absrel = float(np.mean(np.abs(depth[valid] - gt_depth[valid]) / gt_depth[valid])) if valid.any() else None
    return ViewScore(psnr_db, ssim, float(1.0 - covered.mean()), absrel)


def evaluate_splats(splats: Splats, views: list[View], config: EvalConfig, arrays: SceneArrays, gt_cache: dict) -> tuple[dict[str, list[ViewScore]], list[tuple[np.ndarray, np.ndarray]]]:
    groups: dict[str, list[ViewScore]] = {}
    images = []
    for k, view in enumerate(views):
        if k not in gt_cache:
            gt_cache[k] = render(arrays, view.camera, config.view_size, config.view_size, erp=False, supersample=config.gt_supersample)
        gt = gt_cache[k]
        out = rasterize(splats.positions, splats.scales, splats.rotations, splats.colors, splats.alphas, splats.sh,
                        view.camera.rotation(), np.asarray(view.camera.position), config.fov, config.view_size, config.view_size)
        groups.setdefault(view.group, []).append(score(gt.rgb, gt.depth, out.rgb, out.alpha, out.depth))
        images.append((gt.rgb, np.clip(out.rgb * 255 + 0.5, 0, 255).astype(np.uint8)))
    return groups, images


def summarise(groups: dict[str, list[ViewScore]]) -> dict:
    def mean(scores: list[ViewScore]) -> dict:
        rel = [s.depth_absrel for s in scores if s.depth_absrel is not None]
        finite = [s.psnr for s in scores if np.isfinite(s.psnr)]
        return {"psnr": round(float(np.mean(finite)), 3) if finite else None, "ssim": round(float(np.mean([s.ssim for s in scores])), 4),
                "hole_fraction": round(float(np.mean([s.hole_fraction for s in scores])), 5),
                "depth_absrel": round(float(np.mean(rel)), 5) if rel else None, "views": len(scores)}
    return {"centre": mean(groups["centre"]) if "centre" in groups else None,
            "offcentre": {str(o): mean(groups[str(o)]) if str(o) in groups else None for o in OFFSETS}}


def baseline_bundle(folder: Path, desc: SceneDescription, arrays: SceneArrays, config: EvalConfig) -> Path:
    """Lift the panorama (resized to baseline_width) with its ground-truth depth; cached as a real bundle."""
    out = folder / "baseline"
    marker = out / "baseline.json"
    if marker.exists() and json.loads(marker.read_text()).get("width") == config.baseline_width and (out / MANIFEST).exists():
        return out
    w = config.baseline_width
    with Image.open(folder / "panorama.png") as im:
        pano = im.convert("RGB").resize((w, w // 2), Image.Resampling.BOX)
    depth = render(arrays, Camera(), w, w // 2, erp=True, supersample=1).depth  # exact at the pixel centres
    splats = lift_erp_pixels(np.asarray(pano), depth)
    finite = depth[np.isfinite(depth)]
    write_layer_bundle(out, "baseline", desc.prompt, {"backend": "baseline-one-per-pixel", "width": w},
                       [("single layer", splats, (float(finite.min()), float(finite.max())))])
    marker.write_text(json.dumps({"width": w}) + "\n")
    return out


def input_fidelity(folder: Path, keep_images: bool = False, splats: Splats | None = None, zoom: int = 0) -> dict:
    """The capture-point invariant for any scene (``strata.eval.capture``): the composed bundle at its
    current revision (``splats`` when already loaded) from the capture point against views resampled
    from its own ``panorama.png``; with ``zoom`` the same views magnified too ("zoom":
    ``magnified_fidelity``)."""
    with Image.open(folder / "panorama.png") as im:
        pano = np.asarray(im.convert("RGB"))
    if splats is None:
        _, splats = load_bundle_splats(folder)
    out = capture_fidelity(splats, pano, CaptureConfig(), keep_images=keep_images)
    if zoom:
        out["zoom"] = magnified_fidelity(splats, pano, zoom)
    return out


LEVEL_VIEWS = 4  # capture_views() starts with the four level cube faces
NOREF_MIN_SIDE = 2 * NOREF_BLOCK  # NIQE needs two of its 96 px blocks a side


def no_reference(folder: Path, images: list[tuple[np.ndarray, np.ndarray]] | None) -> dict:
    """NIQE / BRISQUE (lower is better) of panorama.png, of the bundle's level views from the capture
    point and of the same views resampled from the panorama ((reference, render) pairs from
    ``input_fidelity``; None without a bundle or when the views are under NIQE's 192 px)."""
    try:
        params = load_noref_params()
    except FileNotFoundError as exc:
        return {"panorama": None, "views": None, "reference_views": None, "note": str(exc)}
    with Image.open(folder / "panorama.png") as im:
        pano = np.asarray(im.convert("RGB"))
    out: dict = {"panorama": None, "views": None, "reference_views": None}
    notes = []
    if min(pano.shape[:2]) >= NOREF_MIN_SIDE:
        out["panorama"] = noref_scores([pano], params)
    else:
        notes.append(f"panorama {pano.shape[1]} x {pano.shape[0]}: under NIQE's {NOREF_MIN_SIDE} px, not scored")
    level = (images or [])[:LEVEL_VIEWS]
    if level and min(level[0][1].shape[:2]) >= NOREF_MIN_SIDE:
        out["views"] = noref_scores([render for _, render in level], params)
        out["reference_views"] = noref_scores([ref for ref, _ in level], params)
    elif level:
        notes.append(f"views of {level[0][1].shape[0]} px: under NIQE's {NOREF_MIN_SIDE} px, not scored")
    if notes:
        out["note"] = "; ".join(notes)
    return out


def walk_positions(region, offset: float, count: int) -> list[tuple[float, float, float]]:
    """``count`` points ``offset`` m from the capture point at capture height inside ``region``, spread evenly
    over the WALK_DIRECTIONS azimuths that land inside (fewer when fewer do)."""
    az = 2 * np.pi * np.arange(WALK_DIRECTIONS) / WALK_DIRECTIONS
    x, z = offset * np.sin(az), -offset * np.cos(az)
    inside = np.nonzero(region.contains(x, z))[0]
    if not len(inside):
        return []
    pick = inside[np.unique(np.floor(np.arange(min(count, len(inside))) * len(inside) / min(count, len(inside))).astype(int))]
    return [(float(x[k]), 0.0, float(z[k])) for k in pick]


def walkable_offcentre(manifest: dict, splats: Splats, config: EvalConfig) -> dict | None:
    """Hole fraction (accumulated alpha < 0.5, as ``score``) of level views at 4 yaws from points inside the
    walkable region: what a walker sees where the viewer lets them stand. None without a region."""
    if "walkable" not in manifest:
        return None
    region = region_from_json(manifest["walkable"])
    holes: dict[str, float | None] = {}
    positions = 0
    for offset in WALK_OFFSETS:
        fractions = []
        for p in walk_positions(region, offset, config.walk_positions):
            positions += 1
            for yaw in (0.0, 90.0, 180.0, -90.0):
                cam = Camera(p, yaw, 0.0, 90.0)
                out = rasterize(splats.positions, splats.scales, splats.rotations, splats.colors, splats.alphas, splats.sh,
                                cam.rotation(), np.asarray(p), 90.0, config.walk_view_size, config.walk_view_size)
                fractions.append(float((out.alpha < 0.5).mean()))
        holes[str(offset)] = round(float(np.mean(fractions)), 5) if fractions else None
    return {"area_m2": manifest["walkable"]["area_m2"], "offcentre_holes": holes, "positions": positions,
            "note": manifest["walkable"].get("note")}


def evaluate_input_fidelity(folder: Path, config: EvalConfig, sheet: bool) -> dict:
    """No ground truth (a user's panorama): only the capture-point fidelity to the input panorama."""
    start = time.perf_counter()
    if not (folder / MANIFEST).exists():
        raise FileNotFoundError(f"{folder}: no ground_truth/ and no scene.json: nothing to score")
    manifest, splats = load_bundle_splats(folder)
    fidelity = input_fidelity(folder, keep_images=sheet or config.no_reference, splats=splats, zoom=config.zoom)
    images = fidelity.pop("images", None)
    report = {"walkable": walkable_offcentre(manifest, splats, config), "folder": str(folder), "prompt": read_manifest(folder / MANIFEST).get("prompt", ""), "scene_type": "(user panorama)",
              "config": config.__dict__, "input": fidelity, "bundle": {"splats": fidelity["gaussians"]}, "centre": None,
              "offcentre": None, "note": "no ground truth: fidelity to the input panorama at the capture point only",
              "seconds": round(time.perf_counter() - start, 2)}
    if config.no_reference:
        report["no_reference"] = no_reference(folder, images)
    if sheet and images:
        views = [View("input", Camera((0.0, 0.0, 0.0), r["yaw"], r["pitch"], fidelity["fov"])) for r in fidelity["per_view"]]
        contact_sheet(folder / "eval_contact_sheet.png", views, {"bundle": images})
    return report


def evaluate_folder(folder: str | Path, config: EvalConfig = EvalConfig(), sheet: bool = True) -> dict:
    folder = Path(folder)
    if not (folder / "ground_truth" / "scene_description.json").exists():
        return evaluate_input_fidelity(folder, config, sheet)
    start = time.perf_counter()
    desc, _, _ = read_ground_truth(folder)
    arrays = pack_scene(desc)
    manifest = read_manifest(folder / MANIFEST) if (folder / MANIFEST).exists() else {}
    views = make_views(arrays, config, region_from_json(manifest["walkable"]) if "walkable" in manifest else None)
    gt_cache: dict = {}
    report: dict = {"folder": str(folder), "prompt": desc.prompt, "scene_type": desc.scene_type, "config": config.__dict__}
    subjects = []
    if (folder / MANIFEST).exists():
        subjects.append(("bundle", folder))
    subjects.append(("baseline", baseline_bundle(folder, desc, arrays, config)))
    sheets = {}
    for name, path in subjects:
        manifest, splats = load_bundle_splats(path)
        groups, images = evaluate_splats(splats, views, config, arrays, gt_cache)
        report[name] = {**summarise(groups), "splats": splats.count}
        sheets[name] = images
    if "bundle" not in report:
        report["centre"] = None
        report["offcentre"] = None
        report["note"] = "no scene.json in the folder: only the baseline was scored"
    else:
        report["centre"], report["offcentre"] = report["bundle"]["centre"], report["bundle"]["offcentre"]
        bundle_manifest, splats = load_bundle_splats(folder)
        report["input"] = input_fidelity(folder, keep_images=config.no_reference, splats=splats, zoom=config.zoom)
        images = report["input"].pop("images", None)
        report["walkable"] = walkable_offcentre(bundle_manifest, splats, config)
        if config.no_reference:
            report["no_reference"] = no_reference(folder, images)
    if config.no_reference and "no_reference" not in report:
        report["no_reference"] = no_reference(folder, None)
    report["views"] = [{"group": v.group, "position": list(v.camera.position), "yaw": v.camera.yaw, "pitch": v.camera.pitch} for v in views]
    report["seconds"] = round(time.perf_counter() - start, 2)
    if sheet:
        contact_sheet(folder / "eval_contact_sheet.png", views, sheets)
    return report
