"""Viewer frame time vs splat count (run: make bench-viewer): sort + render per frame in the same
headless Chromium the browser tests use (SwiftShader: software WebGPU on the CPU, so the numbers are
relative only; a real GPU is orders of magnitude faster). For each size one .splat file of random
Gaussians on a shell around the camera, served by a real `strata serve`, is opened in Strata's viewer
(?url=) on its WebGPU and its WebGL2 path (?renderer=, worker sort) and, side by side in the same browser, in
the anchor gsplat.js (npm, WebGL2);
bench/viewer_render.mjs turns the camera by half a degree per frame and reports the wall time per frame
and, where the adapter has timestamp queries, Strata's GPU time per pass.
Writes bench/results/viewer_render.json.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_meta import machine  # noqa: E402

from strata.bundle.io import write_splats  # noqa: E402
from strata.bundle.splats import Splats  # noqa: E402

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


def wait_for_health(port: int, server: subprocess.Popen, timeout_s: float = 60.0) -> None:
    """Poll /api/health: the server's start-up time varies with the machine's load."""
    import urllib.request

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if server.poll() is not None:
            sys.exit(f"strata serve exited with {server.returncode}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.2)
    sys.exit(f"strata serve did not answer /api/health within {timeout_s:.0f} s")


@contextlib.contextmanager
def strata_server(data_dir: str):
    """A real `strata serve` on a free port over ``data_dir``, healthy; yields its base URL, stops it after."""
    port = free_port()
    server = subprocess.Popen([str(ROOT / ".venv" / "bin" / "strata"), "serve", "--port", str(port), "--data-dir", data_dir],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_health(port, server)
        yield f"http://127.0.0.1:{port}"
    finally:
        server.terminate()
        server.wait()


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="strata-bench-viewer-") as tmp:
        scenes = []
        for n in SIZES:
            folder = Path(tmp) / "scenes" / f"bench-{n}"
            folder.mkdir(parents=True)
            write_splats(folder / "shell.splat", shell_splats(n, n))  # one file both viewers read
            scenes.append({"url": f"/scenes/bench-{n}/shell.splat", "splats": n})
        with strata_server(tmp) as base:
            out = subprocess.run(["node", str(ROOT / "bench" / "viewer_render.mjs"), base, tmp, json.dumps(scenes),
                                  str(WIDTH), str(HEIGHT), str(FRAMES)], cwd=ROOT, capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        sys.exit(f"viewer benchmark failed:\n{out.stderr}")
    lines = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    devices = {x["path"]: x["environment"] for x in lines if "environment" in x}  # read from the page: browser, adapter per path
    runs = [x for x in lines if "environment" not in x]
    med = lambda v: float(np.median(v)) if v else None  # noqa: E731
    rows = []
    for n in SIZES:
        s = next(r for r in runs if r["viewer"] == "strata" and r["splats"] == n)
        a = next((r for r in runs if r["viewer"] == "gsplat" and r["splats"] == n), None)
        row = {"splats": n, "strata_drawn": s["drawn"], "strata_frame_ms": med(s["wall"]), "strata_gpu_preprocess_ms": med(s["pre"]),
               "strata_gpu_sort_ms": med(s["sort"]), "strata_gpu_draw_ms": med(s["draw"]), "strata_gpu_frame_ms": med(s["gpu"]),
               "strata_load_s": s["loadS"], "gsplat_frame_ms": med(a["wall"]) if a else None, "gsplat_load_s": a["loadS"] if a else None,
               "gsplat_frames_without_sort_answer": a["unanswered"] if a else None, "gsplat_lit_pixels": a["lit"] if a else None}
        row["ratio_strata_over_gsplat"] = row["strata_frame_ms"] / row["gsplat_frame_ms"] if a else None
        print(f"{n:>9} splats ({s['drawn']:>8} drawn): Strata {row['strata_frame_ms']:8.1f} ms/frame (GPU preprocess {row['strata_gpu_preprocess_ms'] or 0:.1f}"
              f" / sort {row['strata_gpu_sort_ms'] or 0:.1f} / draw {row['strata_gpu_draw_ms'] or 0:.1f}), gsplat.js {row['gsplat_frame_ms'] or 0:8.1f} ms/frame,"
              f" ratio {row['ratio_strata_over_gsplat'] or 0:.2f}; load {s['loadS']:.1f} s / {row['gsplat_load_s'] or 0:.1f} s")
        g = next((r for r in runs if r["viewer"] == "strata-webgl2" and r["splats"] == n), None)
        if g:
            row.update({"webgl2_drawn": g["drawn"], "webgl2_frame_ms": med(g["wall"]), "webgl2_worker_sort_ms": med(g["sort"]), "webgl2_load_s": g["loadS"],
                        "ratio_webgl2_over_webgpu": med(g["wall"]) / row["strata_frame_ms"]})
            print(f"{'':>9} WebGL2 path: {row['webgl2_frame_ms']:8.1f} ms/frame (worker sort {row['webgl2_worker_sort_ms'] or 0:.1f} ms),"
                  f" {row['ratio_webgl2_over_webgpu']:.2f}x the WebGPU path's frame")
        rows.append(row)
    RESULTS.mkdir(parents=True, exist_ok=True)
    report = {"benchmark": "viewer_render", "canvas": [WIDTH, HEIGHT], "frames": FRAMES, "fov_y": 60,
              "device": devices, "machine": machine(),
              "anchor": "gsplat.js 1.2.9 (npm), WebGL2, sort in a WASM worker; its frame is timed from the camera change to the worker's sorted order drawn and read back (sort + render, as Strata's frame)",
              "note": "SwiftShader numbers are relative only. Frame = wall time from camera change to the frame finished on the (software) GPU; camera turned 0.5 deg per frame; median of the frames.",
              "rows": rows}
    (RESULTS / "viewer_render.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
