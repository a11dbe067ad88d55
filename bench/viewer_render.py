"""Viewer frame time vs splat count (run: make bench-viewer): sort + render per frame in the same
headless Chromium the browser tests use (SwiftShader: software WebGPU on the CPU, so the numbers are
relative only; a real GPU is orders of magnitude faster). For each size a bundle of random Gaussians on a
shell around the camera is served by a real `strata serve`; bench/viewer_render.mjs turns the camera by
half a degree per frame (every frame re-projects and re-sorts everything) and reports the wall time per
frame (submit to GPU done) and, where the adapter has timestamp queries, the GPU time of the sort and of
the whole frame. No anchor viewer: none installs from npm offline here (see the report).
Writes bench/results/viewer_render.json.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from strata.bundle.scene_bundle import write_layer_bundle
from strata.bundle.splats import Splats

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
SIZES = [int(s) for s in os.environ.get("STRATA_BENCH_SIZES", "10000,100000,300000,1000000").split(",")]
WIDTH, HEIGHT = 640, 360
FRAMES = int(os.environ.get("STRATA_BENCH_FRAMES", "8"))


def shell_splats(n: int, seed: int) -> Splats:
    """Gaussians on a 3-10 m shell around the origin (a room / landscape seen from its capture point)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    positions = d * rng.uniform(3, 10, (n, 1))
    scales = np.exp(rng.uniform(-4.5, -2.0, (n, 3)))
    q = rng.normal(size=(n, 4))
    return Splats(positions, scales, q / np.linalg.norm(q, axis=1, keepdims=True), rng.uniform(0, 1, (n, 3)), rng.uniform(0.2, 1, n))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="strata-bench-viewer-") as tmp:
        scenes = []
        for n in SIZES:
            sid = f"bench-{n}"
            write_layer_bundle(Path(tmp) / "scenes" / sid, sid, f"{n} random Gaussians", {}, [("shell", shell_splats(n, n), (3.0, 10.0))])
            scenes.append({"id": sid, "splats": n})
        port = free_port()
        server = subprocess.Popen([str(ROOT / ".venv" / "bin" / "strata"), "serve", "--port", str(port), "--data-dir", tmp],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(2.0)
            out = subprocess.run(["node", str(ROOT / "bench" / "viewer_render.mjs"), f"http://127.0.0.1:{port}", json.dumps(scenes),
                                  str(WIDTH), str(HEIGHT), str(FRAMES)], cwd=ROOT, capture_output=True, text=True, timeout=3600)
        finally:
            server.terminate()
            server.wait()
    if out.returncode != 0:
        sys.exit(f"viewer benchmark failed:\n{out.stderr}")
    rows = []
    for line in out.stdout.splitlines():
        r = json.loads(line)
        med = lambda v: float(np.median(v)) if v else None  # noqa: E731
        rows.append({"splats": r["splats"], "drawn": r["drawn"], "frame_ms_wall_median": med(r["wall"]), "frame_ms_wall_min": min(r["wall"]),
                     "gpu_preprocess_ms_median": med(r["pre"]), "gpu_sort_ms_median": med(r["sort"]),
                     "gpu_draw_ms_median": med(r["draw"]), "gpu_frame_ms_median": med(r["gpu"]), "page_load_s": r["pageLoadS"]})
        print(f"{r['splats']:>9} splats ({r['drawn']:>8} drawn): {rows[-1]['frame_ms_wall_median']:8.1f} ms/frame wall"
              + (f", GPU preprocess {rows[-1]['gpu_preprocess_ms_median']:.1f} / sort {rows[-1]['gpu_sort_ms_median']:.1f} / draw {rows[-1]['gpu_draw_ms_median']:.1f}"
                 f" / frame {rows[-1]['gpu_frame_ms_median']:.1f} ms" if r["sort"] else "")
              + f", page + load {r['pageLoadS']:.1f} s")
    RESULTS.mkdir(parents=True, exist_ok=True)
    report = {"benchmark": "viewer_render", "canvas": [WIDTH, HEIGHT], "frames": FRAMES, "device": "SwiftShader (software WebGPU) in headless Chromium",
              "machine": {"cpus": os.cpu_count(), "platform": platform.platform()}, "anchor": None,
              "note": "SwiftShader numbers are relative only; frame = preprocess + 4-pass radix sort + draw + composite, camera turned 0.5 deg per frame",
              "rows": rows}
    (RESULTS / "viewer_render.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
