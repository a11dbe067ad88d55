"""Far layers at x2 before the lift (strata.pipeline.superres), with against without, and the control.

Procedural scenes (ground truth): each is built by the default pipeline (keyframes off, see build()) once per setting -- off, bicubic x2
(pixels without learned detail), Real-ESRGAN animevideov3-x2, Real-CUGAN se-conservative (and, with --x4plus,
Real-ESRGAN x4plus brought to x2) -- and the bundles are rendered from the eval harness's cameras (the 6 cube faces
at the capture point, 4 views at each of 0.25 / 0.5 / 1 m off-centre, strata.eval.harness.make_views) at twice the
panorama's angular resolution (view side = width / 2 at 90 degrees), against the ray caster's ground truth
rendered the same way (2 x 2 supersampled). PSNR and LPIPS (AlexNet) per group, the seconds of the superres
stage and of the whole build, the Gaussians.

Real photos (no ground truth, ../shared/panoramas): NIQE and BRISQUE (strata.eval.noref; lower is better) of the
bundle's views at the same doubled angular resolution, 4 level views at the capture point and 4 at 0.5 m out.

Writes bench/results/superres_layers.json and superres_layers.png (one off-centre view per scene:
ground truth | off | bicubic | Real-ESRGAN | Real-CUGAN). Run: .venv/bin/python bench/superres_layers.py
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layered_panorama import PROMPTS  # noqa: E402
from run_meta import machine  # noqa: E402

from strata.backends.procedural.render import Camera, pack_scene, render  # noqa: E402
from strata.bundle.manifest import read_manifest  # noqa: E402
from strata.bundle.scene_bundle import load_bundle_splats  # noqa: E402
from strata.eval.harness import OFFSETS, EvalConfig, make_views, psnr  # noqa: E402
from strata.eval.lpips import Lpips  # noqa: E402
from strata.eval.noref import load_params, scores as noref_scores  # noqa: E402
from strata.ops.rasterize_reference import rasterize  # noqa: E402
from strata.pipeline.build import BuildConfig, build_scene  # noqa: E402
from strata.pipeline.keyframes import KeyframeConfig  # noqa: E402
from strata.pipeline.panorama import PanoramaConfig, generate_panorama  # noqa: E402
from strata.pipeline.superres import SuperResConfig  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
PANORAMAS = ROOT.parent / "shared" / "panoramas"
SCENES = {k: PROMPTS[k] for k in ("living room", "bedroom", "street", "beach")}  # the layered bench's prompts
PHOTOS = ("indoor-master-bedroom.png", "outdoor-lake-granite.jpg", "outdoor-alpine-valley.jpg")
SETTINGS = {"off": SuperResConfig(), "bicubic": SuperResConfig(method="bicubic"),
            "realesrgan": SuperResConfig(method="realesrgan"), "realcugan": SuperResConfig(method="realcugan")}


def draw(splats, cam: Camera, size: int) -> np.ndarray:
    out = rasterize(splats.positions, splats.scales, splats.rotations, splats.colors, splats.alphas, splats.sh,
                    cam.rotation(), np.asarray(cam.position), cam.fov_y, size, size)
    return np.clip(out.rgb * 255 + 0.5, 0, 255).astype(np.uint8)


def build(folder: Path, rgb: np.ndarray, prompt: str, setting: SuperResConfig) -> tuple[dict, float]:
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(rgb).save(folder / "panorama.png")
    start = time.perf_counter()
    # keyframes off in every setting: at 979272f the stage fails on some scenes (sample_erp of no points), and it
    # works on the Gaussians after the lift, the same with or without super-resolution
    summary = build_scene(folder, rgb, "scene", prompt, {}, BuildConfig(superres=setting, keyframes=KeyframeConfig(count=0)))
    return summary, time.perf_counter() - start


def sr_record(folder: Path) -> dict:
    rec = json.loads((folder / "layers" / "layers.json").read_text())["superres"]
    return {"layers_x2": [x["index"] for x in rec["layers"] if x.get("superres")],
            "median_depth_m": [x["median_depth_m"] for x in rec["layers"]], "seconds": rec.get("seconds", 0.0),
            "model": rec.get("model"), "note": rec.get("note")}


def procedural(tmp: Path, width: int, settings: dict, lpips: Lpips, scenes: dict) -> tuple[list[dict], list[list[np.ndarray]]]:
    rows, strips = [], []
    size = width // 2  # 90 degrees at twice the ERP's angular resolution (width / 4 px per 90 degrees)
    for name, prompt in scenes.items():
        generated = generate_panorama(prompt, 7, PanoramaConfig(width=width, supersample=2))
        desc, rgb = generated.description, generated.rgb
        arrays = pack_scene(desc)
        views = make_views(arrays, EvalConfig(view_size=size))
        truth = [render(arrays, v.camera, size, size, erp=False, supersample=2).rgb for v in views]
        row: dict = {"scene": name, "prompt": prompt, "width": width, "view_size": size, "settings": {}}
        strip = None
        for key, setting in settings.items():
            folder = tmp / f"{name.replace(' ', '_')}_{key}"
            summary, seconds = build(folder, rgb, prompt, setting)
            _, splats = load_bundle_splats(folder)
            renders = [draw(splats, v.camera, size) for v in views]
            dist = lpips.distances(list(zip(truth, renders)))
            groups = {}
            for group in ["centre"] + [str(o) for o in OFFSETS]:
                idx = [k for k, v in enumerate(views) if v.group == group]
                if idx:
                    groups[group] = {"psnr": round(float(np.mean([psnr(truth[k], renders[k]) for k in idx])), 3),
                                     "lpips": round(float(np.mean([dist[k] for k in idx])), 4), "views": len(idx)}
            off = [k for k, v in enumerate(views) if v.group != "centre"]
            groups["offcentre"] = {"psnr": round(float(np.mean([psnr(truth[k], renders[k]) for k in off])), 3),
                                   "lpips": round(float(np.mean([dist[k] for k in off])), 4), "views": len(off)}
            metrics = read_manifest(folder / "scene.json")["metrics"]
            row["settings"][key] = {**groups, "superres": sr_record(folder), "build_seconds": round(seconds, 2),
                                    "gaussians": int(sum(summary["gaussians"])),
                                    "capture_psnr": metrics.get("capture.bundle.psnr")}
            print(f"{name:12s} {key:10s} off-centre {groups['offcentre']['psnr']:.2f} dB LPIPS {groups['offcentre']['lpips']:.4f}"
                  f"  centre {groups['centre']['psnr']:.2f}  x2 layers {row['settings'][key]['superres']['layers_x2']}"
                  f"  sr {row['settings'][key]['superres']['seconds']} s  build {seconds:.1f} s", flush=True)
            if strip is None:
                pick = max(off, key=lambda k: views[k].camera.position[0] ** 2 + views[k].camera.position[2] ** 2)
                strip = [truth[pick]]
            strip.append(renders[pick])
        rows.append(row)
        strips.append(strip)
    return rows, strips


def photos(tmp: Path, width: int, settings: dict, names: list[str]) -> list[dict]:
    params = load_params()
    size = width // 2
    rows = []
    for name in names:
        path = PANORAMAS / name
        if not path.is_file():
            continue
        with Image.open(path) as im:
            rgb = np.asarray(im.convert("RGB").resize((width, width // 2), Image.Resampling.BOX))
        row: dict = {"photo": name, "width": width, "view_size": size, "settings": {}}
        for key, setting in settings.items():
            folder = tmp / f"{Path(name).stem}_{key}"
            summary, seconds = build(folder, rgb, name, setting)
            _, splats = load_bundle_splats(folder)
            out = {}
            for group, r in (("centre", 0.0), ("0.5", 0.5)):
                cams = [Camera((r * np.sin(np.radians(y)), 0.0, -r * np.cos(np.radians(y))), y, 0.0, 90.0) for y in (0, 90, 180, -90)]
                out[group] = noref_scores([draw(splats, c, size) for c in cams], params)
            row["settings"][key] = {**out, "superres": sr_record(folder), "build_seconds": round(seconds, 2),
                                    "gaussians": int(sum(summary["gaussians"]))}
            print(f"{name:28s} {key:10s} NIQE {out['centre'].get('niqe')} / {out['0.5'].get('niqe')}  BRISQUE "
                  f"{out['centre'].get('brisque')} / {out['0.5'].get('brisque')}  build {seconds:.1f} s", flush=True)
        rows.append(row)
    return rows


def sheet(strips: list[list[np.ndarray]], labels: list[str], path: Path) -> None:
    tile = 256
    canvas = Image.new("RGB", (tile * len(labels), (tile + 14) * len(strips)), (20, 22, 26))
    d = ImageDraw.Draw(canvas)
    for r, strip in enumerate(strips):
        for c, im in enumerate(strip):
            canvas.paste(Image.fromarray(im).resize((tile, tile), Image.Resampling.NEAREST), (c * tile, r * (tile + 14) + 14))
            d.text((c * tile + 4, r * (tile + 14) + 1), labels[c], fill=(230, 230, 230))
    canvas.save(path)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--x4plus", action="store_true", help="also Real-ESRGAN x4plus (about 25 times slower)")
    ap.add_argument("--all-layers", action="store_true", help="also bicubic and Real-ESRGAN on every layer (min_depth_m 0)")
    ap.add_argument("--no-photos", action="store_true")
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma list of procedural scenes (of SCENES)")
    ap.add_argument("--only", default="", help="comma list of settings to run (default: all)")
    ap.add_argument("--photos", default=",".join(PHOTOS), help="comma list of photos in ../shared/panoramas")
    ap.add_argument("--out", default=str(RESULTS / "superres_layers.json"))
    args = ap.parse_args()
    settings = dict(SETTINGS)
    if args.x4plus:
        settings["realesrgan-x4plus"] = SuperResConfig(method="realesrgan", model="x4plus")
    if args.all_layers:
        settings["bicubic-all"] = SuperResConfig(method="bicubic", min_depth_m=0.0)
        settings["realesrgan-all"] = SuperResConfig(method="realesrgan", min_depth_m=0.0)
    if args.only:
        settings = {k: v for k, v in settings.items() if k in args.only.split(",")}
    scenes = {k: SCENES[k] for k in args.scenes.split(",") if k}
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        rows, strips = procedural(Path(tmp), args.width, settings, Lpips(), scenes)
        real = [] if args.no_photos else photos(Path(tmp), args.width, settings, [p for p in args.photos.split(",") if p])
    out = Path(args.out)
    import strata
    result = {"bench": "superres_layers", **machine(), "strata": str(Path(strata.__file__).parent), "width": args.width, "settings": {k: vars(v) for k, v in settings.items()},
              "procedural": rows, "photos": real, "seconds": round(time.perf_counter() - start, 1)}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    if strips:
        sheet(strips, ["ground truth"] + list(settings), out.with_suffix(".png"))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
