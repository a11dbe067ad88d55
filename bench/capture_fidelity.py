"""Capture-point fidelity: every scene drawn from its capture point against its own panorama.

Inputs: one prompt per procedural scene type (seed 7) and every panorama in ../shared/panoramas/
(resized to the bench width with area averaging, as an upload would be lifted). Each goes through
the whole build (``strata.pipeline.build.build_scene``, default config, as `strata generate` runs
it) into a temporary scene folder; the written bundle is scored by ``strata.eval.capture`` (14 views
covering the sphere at the panorama's angular resolution; PSNR mean / worst view, SSIM, LPIPS,
holes) and the build's own per-stage record (``metrics.capture``) is kept, and the same renders' scores against
the bilinear point-sampled reference used before 2026-12-25 (``point_reference``: the area reference
integrates what a view pixel spans where that is more than an ERP pixel, i.e. towards the poles), with NIQE / BRISQUE of the
panorama, the bundle's level views and the panorama's (``no_reference``). Seconds per stage come
from the build's summary.

Usage:
  python bench/capture_fidelity.py [--width 1024] [--out bench/results/capture_fidelity.json] [--only NAME ...]
  python bench/capture_fidelity.py --chart BEFORE.json AFTER.json [--png bench/results/capture_fidelity.png]
  python bench/capture_fidelity.py --table BEFORE.json AFTER.json      # the README's table
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from run_meta import commit

ROOT = Path(__file__).resolve().parent.parent
PANORAMAS = ROOT.parent / "shared" / "panoramas"
PROMPTS = {
    "living_room": "a cozy living room with a sofa, a coffee table and a lamp",
    "bedroom": "a bedroom with a bed, a wardrobe and a nightstand",
    "kitchen": "a kitchen with a fridge, a stove and a table",
    "office": "an office with a desk, a chair and a shelf",
    "street": "a city street with cars and street lamps",
    "forest": "a forest with trees, bushes and rocks",
    "beach": "a beach with palms, an umbrella and a boat",
    "mountains": "an alpine valley with mountains and pines",
    "desert": "a desert with dunes, cacti and rocks",
    "snowy_village": "a snowy village with houses and a snowman",
}



def inputs(width: int) -> list[tuple[str, str, object]]:
    """-> (name, class, prompt or image array)."""
    out: list[tuple[str, str, object]] = [(f"procedural/{k}", "procedural indoor" if k in ("living_room", "bedroom", "kitchen", "office")
                                            else "procedural outdoor", v) for k, v in PROMPTS.items()]
    for path in sorted(PANORAMAS.glob("*")):
        if path.suffix.lower() not in (".png", ".jpg", ".jpeg") or ".depth." in path.name:
            continue
        with Image.open(path) as im:
            rgb = np.asarray(im.convert("RGB").resize((width, width // 2), Image.Resampling.BOX))
        kind = path.name.split("-")[0]
        out.append((f"panorama/{path.stem}", {"indoor": "real indoor", "outdoor": "real outdoor"}.get(kind, "synthetic render"), rgb))
    return out


def run_one(name: str, kind: str, source, width: int) -> dict:
    from strata.bundle.scene_bundle import load_bundle_splats
    from strata.eval.capture import ZOOM, CaptureConfig, capture_fidelity, magnified_fidelity
    from strata.eval.harness import no_reference
    from strata.pipeline.build import BuildConfig, build_scene
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "scene"
        start = time.perf_counter()
        if isinstance(source, str):
            config = PanoramaConfig(width=width)
            result = generate_panorama(source, 7, config)
            write_panorama(folder, result, config, source, 7)
            rgb = result.rgb
        else:
            rgb = source
            folder.mkdir(parents=True)
            Image.fromarray(rgb).save(folder / "panorama.png")
        panorama_s = time.perf_counter() - start
        start = time.perf_counter()
        summary = build_scene(folder, rgb, "bench", source if isinstance(source, str) else name, {"width": width}, BuildConfig())
        build_s = time.perf_counter() - start
        manifest, splats = load_bundle_splats(folder)
        score = capture_fidelity(splats, rgb, CaptureConfig(), keep_images=True, keep_renders=True)
        no_ref = no_reference(folder, score.pop("images"))  # NIQE / BRISQUE: panorama, bundle views, panorama's views
        # the same renders against the bilinear point-sampled reference every run before 2026-12-25 used
        point = capture_fidelity(splats, rgb, CaptureConfig(reference="point", lpips=False),
                                 since=(score.pop("renders"), np.zeros(splats.count, bool)))
        score["point_reference"] = {k: point[k] for k in ("psnr", "psnr_min", "ssim")}
        score["zoom"] = magnified_fidelity(splats, rgb, ZOOM)  # the same views magnified (strata.eval.capture)
    score.pop("per_view", None)
    metrics = manifest.get("metrics", {})
    stages: dict[str, dict] = {}
    for key, value in metrics.items():  # scene.json keeps them flat: capture.<stage>.<field>
        parts = key.split(".")
        if len(parts) == 3 and parts[0] == "capture":
            stages.setdefault(parts[1], {})[parts[2]] = value
    return {"name": name, "class": kind, "width": width, "capture": score, "stages": stages,
            "solve": {k.split(".", 1)[1]: v for k, v in metrics.items() if k.startswith("capture_solve.")},
            "seconds": {"panorama": round(panorama_s, 2), **summary["seconds"], "build_total": round(build_s, 2)},
            "layers": summary["layers"], "objects": summary["objects"], "no_reference": no_ref}


def chart(before_path: Path, after_path: Path, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    before = {r["name"]: r for r in json.loads(before_path.read_text())["rows"]}
    after = {r["name"]: r for r in json.loads(after_path.read_text())["rows"]}
    names = [n for n in after if n in before]
    fig, axes = plt.subplots(1, 2, figsize=(15, 5.5))
    x = np.arange(len(names))
    ax = axes[0]
    for off, rows, label, colour in ((-0.2, before, "before", "#c44"), (0.2, after, "after", "#36c")):
        ax.bar(x + off, [rows[n]["capture"]["psnr"] for n in names], 0.4, color=colour, alpha=0.8, label=f"{label}: mean")
        ax.scatter(x + off, [rows[n]["capture"]["psnr_min"] for n in names], color="k", s=12, zorder=3)
    ax.axhline(38, color="g", ls="--", lw=1, label="target mean 38 dB")
    ax.axhline(34, color="g", ls=":", lw=1, label="target worst 34 dB")
    ax.set_xticks(x, [n.split("/")[1] for n in names], rotation=70, fontsize=8)
    ax.set_ylabel("capture-point PSNR, dB (dots: worst view)")
    tops = [rows[n]["capture"]["psnr"] for rows in (before, after) for n in names]
    lows = [rows[n]["capture"]["psnr_min"] for rows in (before, after) for n in names]
    ax.set_ylim(min(30.0, min(lows) - 2), max(tops) + 2)  # every bar's top and every worst view in the frame
    ax.legend(fontsize=8)
    ax = axes[1]
    for rows, label, colour in ((before, "before", "#c44"), (after, "after", "#36c")):
        ax.scatter([rows[n]["capture"]["gaussians_per_pixel"] for n in names], [rows[n]["capture"]["psnr"] for n in names],
                   s=[8 + 1.5 * rows[n]["seconds"]["build_total"] for n in names], color=colour, alpha=0.6, label=f"{label} (size: build seconds)")
    ax.set_xlabel("Gaussians per panorama pixel")
    ax.set_ylabel("capture-point PSNR, dB")
    ax.axvline(0.5, color="g", ls=":", lw=1)
    ax.legend(fontsize=8)
    meta = json.loads(after_path.read_text())["meta"]
    fig.suptitle(f"capture-point fidelity at {meta['width']} px: before {json.loads(before_path.read_text())['meta']['commit']} "
                 f"/ after {meta['commit']} ({meta['cpus']} CPUs)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def table(before_path: Path, after_path: Path) -> str:
    """The README's before / after table: per input class, means over its inputs."""
    from strata.eval.capture import ZOOM
    before = {r["name"]: r for r in json.loads(before_path.read_text())["rows"]}
    after = {r["name"]: r for r in json.loads(after_path.read_text())["rows"]}
    classes: dict[str, list[str]] = {}
    for name, row in after.items():
        if name in before:
            classes.setdefault(row["class"], []).append(name)
    zoomed = all("zoom" in r["capture"] for r in list(before.values()) + list(after.values()))
    pointed = all("point_reference" in r["capture"] for r in after.values())  # the after run scored both ways
    lines = ["| input class (n) | PSNR mean, before → after | worst view | LPIPS | Gaussians / pixel | build s (lift / solve / checks) |"
             + (f" magnified {ZOOM}x: PSNR / LPIPS |" if zoomed else "") + (" after, point reference: mean / worst |" if pointed else ""),
             "|---|---|---|---|---|---|" + ("---|" if zoomed else "") + ("---|" if pointed else "")]

    def avg(rows, f):
        return float(np.mean([f(r) for r in rows]))
    for kind, names in classes.items():
        b, a = [before[n] for n in names], [after[n] for n in names]
        checks = avg(a, lambda r: sum(v for k, v in r["seconds"].items() if k.startswith("check_")))
        lines.append(f"| {kind} ({len(names)}) | {avg(b, lambda r: r['capture']['psnr']):.1f} → **{avg(a, lambda r: r['capture']['psnr']):.1f}** dB "
                     f"| {avg(b, lambda r: r['capture']['psnr_min']):.1f} → {avg(a, lambda r: r['capture']['psnr_min']):.1f} "
                     f"| {avg(b, lambda r: r['capture']['lpips']):.3f} → {avg(a, lambda r: r['capture']['lpips']):.3f} "
                     f"| {avg(b, lambda r: r['capture']['gaussians_per_pixel']):.2f} → {avg(a, lambda r: r['capture']['gaussians_per_pixel']):.2f} "
                     f"| {avg(b, lambda r: r['seconds']['build_total']):.0f} → {avg(a, lambda r: r['seconds']['build_total']):.0f} "
                     f"({avg(a, lambda r: r['seconds'].get('lift', 0)):.1f} / {avg(a, lambda r: r['seconds'].get('capture', 0)):.1f} / {checks:.1f}) |"
                     + (f" {avg(b, lambda r: r['capture']['zoom']['psnr']):.1f} → {avg(a, lambda r: r['capture']['zoom']['psnr']):.1f} / "
                        f"{avg(b, lambda r: r['capture']['zoom']['lpips']):.3f} → {avg(a, lambda r: r['capture']['zoom']['lpips']):.3f} |" if zoomed else "")
                     + (f" {avg(a, lambda r: r['capture']['point_reference']['psnr']):.1f} / "
                        f"{avg(a, lambda r: r['capture']['point_reference']['psnr_min']):.1f} |" if pointed else ""))
    return "\n".join(lines)


def write(out: Path, meta: dict, rows: list[dict]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    os.replace(tmp, out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "capture_fidelity.json")
    ap.add_argument("--only", nargs="*", help="names (or substrings) of the inputs to run")
    ap.add_argument("--chart", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--png", type=Path, default=ROOT / "bench" / "results" / "capture_fidelity.png")
    ap.add_argument("--table", nargs=2, type=Path, metavar=("BEFORE", "AFTER"), help="print the README's markdown table")
    args = ap.parse_args()
    if args.table:
        print(table(*args.table))
        return 0
    if args.chart:
        chart(*args.chart, args.png)
        print(f"wrote {args.png}")
        return 0
    import torch
    torch.set_num_threads(1)
    meta = {"commit": commit(), "cpus": os.cpu_count(), "python": platform.python_version(), "machine": platform.machine(),
            "width": args.width, "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    rows = []
    for name, kind, source in inputs(args.width):
        if args.only and not any(k in name for k in args.only):
            continue
        row = run_one(name, kind, source, args.width)
        c = row["capture"]
        print(f"{name:40s} {c['psnr']:6.2f} dB (worst {c['psnr_min']:6.2f}) lpips {c['lpips']} gpp {c['gaussians_per_pixel']:.3f} "
              f"build {row['seconds']['build_total']:.1f} s", flush=True)
        rows.append(row)
        write(args.out, meta, rows)  # after every input: a long run stopped early keeps what it measured
    write(args.out, meta, rows)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
