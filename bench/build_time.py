"""Build time end to end, per stage, before and after a change: the same inputs built by two source trees in
one session on one machine, runs interleaved (A, B, A, B ...) so both see the same load.

Each run is a fresh process (``--child``) with PYTHONPATH at a tree's ``server/`` (its ``strata.__file__`` is
recorded): a procedural prompt (seed 7) or a panorama from ../shared/panoramas resized to the width, then
``strata.pipeline.build.build_scene`` with the default config, as `strata generate` runs it (threads as the
build uses them by default). Recorded per run: wall and CPU seconds (user + system, every thread) of the
whole build, the build's own per-stage wall seconds, per-stage CPU seconds (process time inside each stage's
function: on a loaded machine CPU seconds are the figure to compare), the capture-point figures of the
written bundle (capture.bundle.psnr / psnr_min / lpips: fidelity must not drop), the load average.

Usage:
  python bench/build_time.py --trees BEFORE_DIR AFTER_DIR [--inputs living_room outdoor-lakeshore-sunset@1024]
                             [--widths 1024 2048] [--repeat 1] [--out bench/results/build_time.json]
A tree is a directory holding ``server/`` and ``shared-formats/`` (``git archive <rev> server shared-formats | tar -x -C DIR``); each tree
first builds the first input once at ``--warmup`` px, untimed (numba compiles into the tree's caches). An input
written NAME@W1,W2 is built at those widths only (of ``--widths``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
from run_meta import machine  # noqa: E402

from strata.bundle.atomic import write_bytes_atomic  # noqa: E402

PANORAMAS = ROOT.parent / "shared" / "panoramas"
PROMPTS = {"living_room": "a cozy living room with a sofa, a coffee table and a lamp",
           "street": "a city street with cars and street lamps"}
# (module, function): the stages whose CPU seconds are taken (the names the build's summary uses)
STAGES = {"depth": ("strata.pipeline.layered", "estimate_depth"), "segment": ("strata.pipeline.layered", "segment"),
          "complete": ("strata.pipeline.layered", "complete_layers"), "align": ("strata.pipeline.layered", "align_layers"),
          "write_layers": ("strata.pipeline.build", "write_layered"), "objects": ("strata.pipeline.build", "extract_objects"),
          "lift": ("strata.pipeline.build", "lift_layers"), "capture": ("strata.pipeline.build", "solve_parts"),
          "keyframes": ("strata.pipeline.build", "run_keyframes"), "checks": ("strata.pipeline.build", "capture_fidelity"),
          "bundle": ("strata.pipeline.build", "write_scene_bundle")}


def child(name: str, width: int) -> dict:
    import importlib
    import tempfile

    import numpy as np
    from PIL import Image

    cpu: dict[str, float] = {}

    def timed(key, fn):
        def wrapper(*args, **kwargs):
            start = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                cpu[key] = cpu.get(key, 0.0) + time.process_time() - start
        return wrapper
    for key, (module, attr) in STAGES.items():
        mod = importlib.import_module(module)
        setattr(mod, attr, timed(key, getattr(mod, attr)))
    import strata
    from strata.bundle.manifest import read_manifest
    from strata.pipeline.build import BuildConfig, build_scene
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "scene"
        wall0, cpu0 = time.perf_counter(), time.process_time()
        if name in PROMPTS:
            config = PanoramaConfig(width=width)
            result = generate_panorama(PROMPTS[name], 7, config)
            write_panorama(folder, result, config, PROMPTS[name], 7)
            rgb, prompt = result.rgb, PROMPTS[name]
        else:
            path = next(p for p in PANORAMAS.glob(f"{name}.*") if ".depth." not in p.name)
            with Image.open(path) as im:
                rgb = np.asarray(im.convert("RGB").resize((width, width // 2), Image.Resampling.BOX))
            folder.mkdir(parents=True)
            Image.fromarray(rgb).save(folder / "panorama.png")
            prompt = name
        cpu["panorama"] = time.process_time() - cpu0
        panorama_wall = time.perf_counter() - wall0
        summary = build_scene(folder, rgb, "bench", prompt, {"width": width}, BuildConfig())
        wall, total_cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        metrics = read_manifest(folder / "scene.json")["metrics"]
    return {"name": name, "width": width, "strata": strata.__file__, "wall_s": round(wall, 2), "cpu_s": round(total_cpu, 2),
            "stage_wall_s": {"panorama": round(panorama_wall, 2), **summary["seconds"]},
            "stage_cpu_s": {k: round(v, 2) for k, v in cpu.items()},
            "capture": {k: metrics.get(f"capture.bundle.{k}") for k in ("psnr", "psnr_min", "ssim", "lpips", "gaussians_per_pixel")},
            "load_average": [load_before, os.getloadavg()]}


def run_tree(tree: Path, name: str, width: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree / "server")}
    proc = subprocess.run([sys.executable, __file__, "--child", name, str(width)], env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{tree} {name} {width}: {proc.stderr[-2000:]}")
    row = json.loads(proc.stdout.strip().splitlines()[-1])
    if not row["strata"].startswith(str(tree)):
        raise RuntimeError(f"{tree}: imported strata from {row['strata']}")
    return {"tree": str(tree), **row}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--child", nargs=2, metavar=("NAME", "WIDTH"), help=argparse.SUPPRESS)
    ap.add_argument("--trees", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--labels", nargs=2, default=["before", "after"])
    ap.add_argument("--inputs", nargs="+", default=["living_room", "outdoor-lakeshore-sunset"])
    ap.add_argument("--widths", nargs="+", type=int, default=[1024, 2048])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--warmup", type=int, default=512, help="width of one untimed build per tree first (keyframes run from 512)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "build_time.json")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child[0], int(args.child[1]))))
        return 0
    if not args.trees:
        ap.error("--trees BEFORE AFTER is required")
    trees = [t.resolve() for t in args.trees]
    for t in trees:
        if not (t / "server" / "strata" / "__init__.py").is_file() or not (t / "shared-formats").is_dir():
            ap.error(f"{t}: no server/strata and shared-formats/ here")
    meta = {**machine(), "cpus": os.cpu_count(), "labels": dict(zip(args.labels, map(str, trees))),
            "tree_commits": dict(zip(args.labels, map(tree_commit, trees))),
            "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS")}, "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    for tree in trees:  # numba caches beside each tree's sources: compile them before anything is timed
        run_tree(tree, args.inputs[0].split("@")[0], args.warmup)
    rows = []
    inputs = [(spec.split("@")[0], {int(w) for w in spec.split("@")[1].split(",")} if "@" in spec else set(args.widths))
              for spec in args.inputs]
    for width in args.widths:
        for name, widths in inputs:
            if width not in widths:
                continue
            for r in range(args.repeat):
                for label, tree in (zip(args.labels, trees) if r % 2 == 0 else reversed(list(zip(args.labels, trees)))):
                    row = {"label": label, **run_tree(tree, name, width)}
                    rows.append(row)
                    print(json.dumps({k: row[k] for k in ("label", "name", "width", "wall_s", "cpu_s", "capture")}), flush=True)
                    write_bytes_atomic(args.out, (json.dumps({"meta": meta, "rows": rows, "summary": summary(rows, args.labels)},
                                                             indent=1) + "\n").encode())
    print(json.dumps(summary(rows, args.labels), indent=1))
    return 0


def tree_commit(tree: Path) -> str:
    """The commit a tree is checked out at (a git worktree), with "+dirty" when its tracked files differ; else "unknown"."""
    try:
        head = subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def summary(rows: list[dict], labels: list[str]) -> list[dict]:
    """Per input and width: after / before ratios of wall and CPU seconds (medians over repeats), per stage
    CPU seconds of each, and the capture figures of each."""
    import numpy as np

    out = []
    for key in sorted({(r["name"], r["width"]) for r in rows}):
        sel = {lab: [r for r in rows if (r["name"], r["width"]) == key and r["label"] == lab] for lab in labels}
        if not all(sel.values()):
            continue
        med = {lab: {m: float(np.median([r[m] for r in rs])) for m in ("wall_s", "cpu_s")} for lab, rs in sel.items()}
        stages = sorted({k for rs in sel.values() for r in rs for k in r["stage_cpu_s"]})
        a, b = labels
        out.append({"name": key[0], "width": key[1], **{f"{lab}_{m}": v for lab, d in med.items() for m, v in d.items()},
                    "cpu_ratio": round(med[b]["cpu_s"] / med[a]["cpu_s"], 3), "wall_ratio": round(med[b]["wall_s"] / med[a]["wall_s"], 3),
                    "stage_cpu_s": {s: {lab: round(float(np.median([r["stage_cpu_s"].get(s, 0.0) for r in rs])), 2) for lab, rs in sel.items()}
                                    for s in stages},
                    "capture": {lab: rs[0]["capture"] for lab, rs in sel.items()}})
    return out


if __name__ == "__main__":
    raise SystemExit(main())
