"""Level of detail in the viewer: bytes until the first frame, frame time and the PSNR of the budgeted
frame against the full one, at splat budgets of 250 k, 1 M and all, for a ~1 M and a ~4 M splat scene.

The scenes are synthetic bundles (e2e/fixtures/lod_scene.py: three shells of Gaussians round the capture
point, one per ERP cell, levels built by strata's bundle writer), not generated panoramas: a 2048 px
generation takes far longer than this bench on 2 shared cores, and the viewer's cost depends on the
Gaussians, not on where they came from. Each is served by a real `strata serve` and opened in headless
Chromium (SwiftShader: software WebGPU / WebGL2 on the CPU, so frame times are compared as ratios within
this run). Records the commit, os.cpu_count(), the browser version and the GPU adapter read from the page.

Usage: python bench/lod_viewer.py [--sizes 1000000,4000000] [--frames 4] [--renderers webgpu,webgl2]
Writes bench/results/lod_viewer.json.
"""

from __future__ import annotations

import argparse
import base64
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "e2e" / "fixtures"))
from lod_scene import main as write_lod_scene  # noqa: E402
from run_meta import machine  # noqa: E402
from viewer_render import strata_server  # noqa: E402

RESULTS = ROOT / "bench" / "results"
BUDGETS = (250_000, 1_000_000, 1_000_000_000)  # the last: everything at its finest
WIDTH, HEIGHT = 320, 240


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a[..., :3].astype(np.float64) - b[..., :3]) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="1000000,4000000")
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--renderers", default="webgpu,webgl2")
    args = parser.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]
    renderers = args.renderers.split(",")
    with tempfile.TemporaryDirectory(prefix="strata-bench-lod-") as tmp:
        scenes, metas = [], {}
        for n in sizes:
            scene_id = f"lod-{n // 1000}k"
            t = time.perf_counter()
            write_lod_scene(Path(tmp), scene_id, n, 4096)
            metas[scene_id] = json.loads((Path(tmp) / f"{scene_id}.lod.json").read_text())
            metas[scene_id]["write_seconds"] = round(time.perf_counter() - t, 1)
            scenes.append(scene_id)
            print(f"{scene_id}: {metas[scene_id]['splats']} splats, {metas[scene_id]['bytes_level0']} bytes level 0, {metas[scene_id]['bytes_all']} with levels", flush=True)
        with strata_server(tmp) as base:
            out = subprocess.run(["node", str(ROOT / "bench" / "lod_viewer.mjs"), base, json.dumps(scenes), json.dumps(BUDGETS),
                                  json.dumps(renderers), str(WIDTH), str(HEIGHT), str(args.frames)], cwd=ROOT, capture_output=True, text=True, timeout=5400)
    if out.returncode != 0:
        sys.exit(f"LoD viewer benchmark failed:\n{out.stderr[-4000:]}")
    lines = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    env = next(x["env"] for x in lines if "env" in x)
    runs = [x for x in lines if "scene" in x]
    rows = []
    for scene in scenes:
        for renderer in renderers:
            mine = [r for r in runs if r["scene"] == scene and r["renderer"] == renderer]
            full = next(r for r in mine if r["budget"] == BUDGETS[-1])
            ref = np.frombuffer(base64.b64decode(full["base64"]), np.uint8).reshape(full["height"], full["width"], 4)
            total = metas[scene]["bytes_all"]
            for r in mine:
                img = np.frombuffer(base64.b64decode(r["base64"]), np.uint8).reshape(r["height"], r["width"], 4)
                row = {"scene": scene, "splats": metas[scene]["splats"], "renderer": renderer, "budget": "all" if r["budget"] == BUDGETS[-1] else r["budget"],
                       "levels": r["levels"], "lod_splats": r["lodSplats"], "splats_loaded": r["splatsLoaded"], "drawn": r["drawn"],
                       "first_frame_bytes": r["firstFrameBytes"], "first_frame_fraction": r["firstFrameBytes"] / total if r["firstFrameBytes"] else None,
                       "bytes_loaded": r["bytesLoaded"], "bundle_bytes": total, "frame_ms": r["frameMs"], "frame_ms_all": full["frameMs"],
                       "frame_ratio_to_all": r["frameMs"] / full["frameMs"], "psnr_vs_all_db": psnr(img, ref), "load_s": r["loadS"], "error": r["error"]}
                rows.append(row)
                print(f"{scene} {renderer:6} budget {row['budget']!s:>9}: {row['lod_splats']:>9} splats chosen ({row['drawn']:>8} drawn), first frame after "
                      f"{row['first_frame_fraction'] * 100:5.2f} % of {total / 2**20:.1f} MiB, {row['bytes_loaded'] / total * 100:5.1f} % fetched, "
                      f"frame {row['frame_ms']:8.1f} ms ({row['frame_ratio_to_all']:.2f} x all), PSNR vs all {row['psnr_vs_all_db']:.1f} dB", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    report = {"benchmark": "lod_viewer", "machine": machine(), "browser": env, "canvas": [WIDTH, HEIGHT], "frames": args.frames,
              "scenes": metas, "budgets": ["250k", "1M", "all"],
              "note": ("SwiftShader (software GPU on the CPU): compare frame times as ratios within this run. Frame = wall time from a camera "
                       "change (0.5 degree a frame) to the frame finished, median. first_frame_bytes: bytes fetched when a frame first drew with "
                       "Gaussians in the store. PSNR: the budgeted frame at the start pose against the budget-'all' frame of the same renderer."),
              "rows": rows}
    (RESULTS / "lod_viewer.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
