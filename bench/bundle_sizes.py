"""Bytes per splat and codec time: SPZ v3 / v4 against PLY and .splat (run: make bench).

Two clouds of 100k splats, each at SH degree 0 and 3:
- "random": uniform positions / colours / rotations — the worst case for any compressor;
- "surface": splats on a textured room-sized surface, ordered as a panorama lifts them
  (neighbours in the file are neighbours in space) — closer to what the pipeline writes.
Writes bench/results/bundle_sizes.json and bench/results/bundle_sizes.png.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from strata.bundle import SpzWriteOptions, decode_splats, encode_splats, random_splats
from strata.bundle.splats import Splats, normalized_quaternions, sh_rest_count

RESULTS = Path(__file__).resolve().parent / "results"
N = 100_000


def surface_splats(n: int, degree: int, seed: int) -> Splats:
    """A 360 x 180 degree room shell 3-6 m away, lifted row by row like an ERP panorama."""
    rng = np.random.default_rng(seed)
    h = int(np.sqrt(n / 2))
    w = n // h
    v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    theta = 2 * np.pi * (u + 0.5) / w - np.pi
    phi = np.pi / 2 - np.pi * (v + 0.5) / h
    d = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), -np.cos(phi) * np.cos(theta)], -1).reshape(-1, 3)
    box = 1.0 / np.maximum.reduce([np.abs(d[:, 0]) / 4.0, np.abs(d[:, 1]) / 1.6, np.abs(d[:, 2]) / 5.0])
    positions = d * box[:, None]
    pixel = (box * np.pi / h)[:, None]
    base = 0.5 + 0.3 * np.sin(positions[:, [0]] * 3.0) * np.cos(positions[:, [2]] * 2.0)
    colors = np.clip(base + np.array([0.1, 0.0, -0.1]) + rng.normal(0, 0.02, (len(d), 3)), 0, 1)
    k = sh_rest_count(degree)
    return Splats(
        positions=positions,
        scales=np.concatenate([pixel, pixel, pixel * 0.1], axis=1),
        rotations=normalized_quaternions(np.tile([0, 0, 0, 1.0], (len(d), 1)) + rng.normal(0, 0.05, (len(d), 4))),
        colors=colors,
        alphas=np.full(len(d), 0.95),
        sh=rng.normal(0, 0.05, (len(d), k, 3)) if k else None,
    )


def measure(splats: Splats, fmt: str, options: SpzWriteOptions) -> dict:
    t0 = time.perf_counter()
    data = encode_splats(splats, fmt, options)
    t1 = time.perf_counter()
    decode_splats(data, f"x.{fmt}")
    t2 = time.perf_counter()
    return {"bytes": len(data), "bytes_per_splat": len(data) / splats.count,
            "encode_s": round(t1 - t0, 4), "decode_s": round(t2 - t1, 4)}


def main() -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    rows = []
    for cloud in ("random", "surface"):
        for degree in (0, 3):
            splats = random_splats(N, degree, seed=1) if cloud == "random" else surface_splats(N, degree, seed=1)
            for label, fmt, options in (("spz v3", "spz", SpzWriteOptions(version=3)),
                                        ("spz v4", "spz", SpzWriteOptions(version=4)),
                                        ("ply", "ply", SpzWriteOptions()),
                                        (".splat", "splat", SpzWriteOptions())):
                if fmt == "splat" and degree > 0:
                    continue  # .splat has no SH
                row = {"cloud": cloud, "sh_degree": degree, "format": label, "count": splats.count,
                       **measure(splats, fmt, options)}
                rows.append(row)
                print(f"{cloud:8s} sh{degree} {label:7s} {row['bytes_per_splat']:7.2f} B/splat  "
                      f"enc {row['encode_s']:.3f}s dec {row['decode_s']:.3f}s")
    machine = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
               "cpus": os.cpu_count(), "python": platform.python_version()}
    (RESULTS / "bundle_sizes.json").write_text(json.dumps({"machine": machine, "rows": rows}, indent=1) + "\n")
    chart(rows)


def chart(rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({(r["cloud"], r["sh_degree"]) for r in rows})
    formats = ["spz v3", "spz v4", "ply", ".splat"]
    fig, ax = plt.subplots(figsize=(8, 4), dpi=120)
    width = 0.2
    for i, fmt in enumerate(formats):
        xs, ys = [], []
        for g, (cloud, degree) in enumerate(groups):
            for r in rows:
                if (r["cloud"], r["sh_degree"], r["format"]) == (cloud, degree, fmt):
                    xs.append(g + (i - 1.5) * width)
                    ys.append(r["bytes_per_splat"])
        bars = ax.bar(xs, ys, width, label=fmt)
        ax.bar_label(bars, fmt="%.1f", fontsize=7)
    ax.set_xticks(range(len(groups)), [f"{c}, SH{d}" for c, d in groups])
    ax.set_ylabel("bytes per splat")
    ax.set_yscale("log")
    ax.set_title(f"Splat file size, {N // 1000}k splats")
    ax.legend()
    fig.tight_layout()
    fig.savefig(RESULTS / "bundle_sizes.png")


if __name__ == "__main__":
    main()
