"""Walkable region on the real panoramas: area and off-centre holes inside it, with pictures.

Each panorama in ../shared/panoramas/ is resized to --width (area averaging) and built through the whole
pipeline (``strata.pipeline.build.build_scene``, default config but the capture check off) into
--work/NAME; the bundle's ``walkable`` region is scored by ``strata.eval.harness.walkable_offcentre``
(4 positions at 0.5 m and 1.0 m x 4 yaws, 90 degrees, 128 px; holes = accumulated alpha < 0.5).
Pictures (--pictures NAME ...): a top view (Gaussian centres between the floor and head height, the
walkable cells in green, the outline) and the panorama with the walkable floor tinted.

Usage: python bench/walkable_regions.py [--width 1024] [--only NAME ...] [--out bench/results/walkable.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "server"))

from strata.bundle.scene_bundle import load_bundle_splats  # noqa: E402
from strata.bundle.walkable import region_from_json  # noqa: E402
from strata.eval.harness import EvalConfig, walkable_offcentre  # noqa: E402
from strata.ops.erp import directions_to_erp  # noqa: E402
from strata.pipeline.build import BuildConfig, build_scene  # noqa: E402
from run_meta import machine as run_machine  # noqa: E402

PANORAMAS = ROOT.parent / "shared" / "panoramas"


def top_view(path: Path, manifest: dict, splats, px_per_m: float = 25.0, max_half: float = 16.0) -> None:
    w = manifest["walkable"]
    region = region_from_json(w)
    half = min(max_half, max(6.0, max(abs(v) for poly in w["outline"] for p in poly for v in p) + 1.5))
    size = int(2 * half * px_per_m)
    img = np.full((size, size, 3), 16, np.uint8)
    pos = splats.positions
    band = (pos[:, 1] > w["plane_y"] + 0.15) & (pos[:, 1] < 0.2)
    floor = np.abs(pos[:, 1] - w["plane_y"]) < 0.15
    for sel, dim in ((floor, 0.45), (band, 1.0)):
        i = ((pos[sel, 0] + half) * px_per_m).astype(int)
        j = ((pos[sel, 2] + half) * px_per_m).astype(int)
        ok = (i >= 0) & (i < size) & (j >= 0) & (j < size)
        img[j[ok], i[ok]] = (np.clip(splats.colors[sel][ok], 0, 1) * 255 * dim).astype(np.uint8)
    jj, ii = np.mgrid[0:size, 0:size]
    inside = region.contains((ii + 0.5) / px_per_m - half, (jj + 0.5) / px_per_m - half)
    img[inside] = (0.55 * img[inside] + 0.45 * np.array([40, 220, 90])).astype(np.uint8)
    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    for poly in w["outline"]:
        pts = [((x + half) * px_per_m, (z + half) * px_per_m) for x, z in poly]
        draw.line(pts + pts[:1], fill=(255, 255, 0), width=2)
    c = half * px_per_m
    draw.ellipse((c - 5, c - 5, c + 5, c + 5), outline=(255, 60, 60), width=2)
    draw.line((c, c, c, c - 30), fill=(255, 60, 60), width=2)  # -Z: the panorama's centre column
    draw.text((6, 6), f"{path.stem}: {w['area_m2']:.1f} m^2 walkable (yellow: outline; red circle: capture point, line: -Z); 1 m dots; "
              f"+-{half:.0f} m shown", fill=(255, 255, 255))
    for k in range(int(-half), int(half) + 1):
        draw.point([((k + half) * px_per_m, (m + half) * px_per_m) for m in range(int(-half), int(half) + 1)], fill=(120, 120, 120))
    im.save(path)


def panorama_overlay(path: Path, pano: np.ndarray, manifest: dict) -> None:
    w = manifest["walkable"]
    region = region_from_json(w)
    h_img, w_img = pano.shape[:2]
    j, i = np.nonzero(region.cells)
    sub = np.linspace(0.1, 0.9, 4)
    out = pano.astype(np.float64).copy()
    hit = np.zeros((h_img, w_img), bool)
    for a in sub:
        for b in sub:
            x = region.origin[0] + (i + a) * region.cell
            z = region.origin[1] + (j + b) * region.cell
            u, v = directions_to_erp(np.stack([x, np.full_like(x, w["plane_y"]), z], -1), w_img, h_img)
            hit[np.clip(np.rint(v).astype(int), 0, h_img - 1), np.mod(np.rint(u).astype(int), w_img)] = True
    out[hit] = 0.5 * out[hit] + 0.5 * np.array([40, 220, 90])
    Image.fromarray(out.astype(np.uint8)).save(path, quality=88)



def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--work", default="/tmp/walkable_bench")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "walkable.json"))
    ap.add_argument("--pictures", nargs="*", default=["indoor-master-bedroom", "outdoor-lake-granite"])
    ap.add_argument("--reuse", action="store_true", help="score the bundles already in --work (no build)")
    args = ap.parse_args()
    names = sorted(p for p in PANORAMAS.glob("*") if p.suffix in (".png", ".jpg") and ".depth." not in p.name)
    if args.only:
        names = [p for p in names if p.stem in args.only]
    rows = []
    machine = run_machine()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for src in names:
        folder = Path(args.work) / src.stem
        folder.mkdir(parents=True, exist_ok=True)
        with Image.open(src) as im:
            rgb = np.asarray(im.convert("RGB").resize((args.width, args.width // 2), Image.Resampling.BOX))
        Image.fromarray(rgb).save(folder / "panorama.png")
        start = time.perf_counter()
        summary = {"seconds": {}}
        if not (args.reuse and (folder / "scene.json").exists()):
            summary = build_scene(folder, rgb, "scene", src.name, {"width": args.width}, dataclasses.replace(BuildConfig(), check="off"))
        build_s = time.perf_counter() - start
        manifest, splats = load_bundle_splats(folder)
        walk = walkable_offcentre(manifest, splats, EvalConfig())
        row = {"name": src.stem, "build_s": round(build_s, 1), "walkable_s": summary["seconds"].get("walkable"),
               "camera_height": manifest["walkable"]["camera_height"], **walk}
        rows.append(row)
        print(json.dumps(row), flush=True)
        if src.stem in args.pictures:
            top_view(out.parent / f"walkable_{src.stem}_top.png", manifest, splats)
            panorama_overlay(out.parent / f"walkable_{src.stem}_pano.jpg", rgb, manifest)
        out.write_text(json.dumps({"machine": machine, "width": args.width, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
