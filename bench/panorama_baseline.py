"""Panorama render time and the single-layer baseline's accuracy on 8 prompts (run: make bench).

For each prompt: `generate` at 2048x1024 with 2x2 supersampling (timed, after a warm-up that
excludes numba's JIT), then the accuracy harness on the one-Gaussian-per-pixel baseline.
Writes bench/results/panorama_baseline.json and .png (PSNR and hole fraction against the
camera's distance from the capture point: the number the layered pipeline must beat).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from strata.eval import EvalConfig, evaluate_folder
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

RESULTS = Path(__file__).resolve().parent / "results"
PROMPTS = [
    "a cozy living room with a sofa and a lamp",
    "a bedroom with a bed and a wardrobe at night",
    "a modern kitchen with a table and chairs",
    "an office with a desk, shelves and plants",
    "a city street with cars and houses",
    "a forest with a tent and rocks",
    "a beach at sunset with boats and palms",
    "a snowy mountain village with a snowman",
]


def main(width: int = 2048) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    generate_panorama("warm-up", 0, PanoramaConfig(width=64, supersample=1))  # JIT / cache load outside the timings
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, prompt in enumerate(PROMPTS):
            folder = Path(tmp) / f"scene{i}"
            config = PanoramaConfig(width=width, supersample=2)
            t0 = time.perf_counter()
            result = generate_panorama(prompt, 1, config)
            render_s = time.perf_counter() - t0
            write_panorama(folder, result, config)
            t1 = time.perf_counter()
            report = evaluate_folder(folder, EvalConfig(), sheet=(i == 0))
            eval_s = time.perf_counter() - t1
            if i == 0:
                (RESULTS / "baseline_contact_sheet.png").write_bytes((folder / "eval_contact_sheet.png").read_bytes())
            base = report["baseline"]
            rows.append({"prompt": prompt, "scene_type": result.description.scene_type, "render_s": round(render_s, 2),
                         "eval_s": round(eval_s, 2), "baseline": base})
            print(f"{prompt[:42]:42s} render {render_s:5.1f}s  centre {base['centre']['psnr']:.2f} dB  "
                  + "  ".join(f"{k} m: {v['psnr']:.2f} dB holes {v['hole_fraction']:.4f}" for k, v in base["offcentre"].items()),
                  flush=True)
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()}
    (RESULTS / "panorama_baseline.json").write_text(json.dumps({"machine": machine, "width": width, "rows": rows}, indent=1) + "\n")
    chart(rows)


def chart(rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4), dpi=120)
    xs = [0.0, 0.25, 0.5, 1.0]
    for r in rows:
        base = r["baseline"]
        sets = [base["centre"]] + [base["offcentre"][k] for k in ("0.25", "0.5", "1.0")]
        a.plot(xs, [s["psnr"] for s in sets], marker="o", label=r["scene_type"])
        b.plot(xs, [100 * s["hole_fraction"] for s in sets], marker="o", label=r["scene_type"])
    a.set_xlabel("camera offset from the capture point (m)")
    a.set_ylabel("PSNR vs ground truth (dB)")
    b.set_xlabel("camera offset from the capture point (m)")
    b.set_ylabel("hole fraction (%)")
    a.set_title("single-layer baseline: fidelity")
    b.set_title("single-layer baseline: disocclusion holes")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(RESULTS / "panorama_baseline.png")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2048)
