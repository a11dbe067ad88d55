"""No-reference quality (NIQE, BRISQUE; lower is better) of panoramas: the procedural generator's 8
bench scenes and the real photographs in ../shared/panoramas/, at 2048x1024 (the scale HunyuanWorld 1.0
and LayerPano3D report theirs at: BRISQUE 34.6 / NIQE 4.3 and 35.3 / 4.8 for their text-to-world
panoramas). Writes bench/results/noref_panoramas.json.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layered_panorama import PROMPTS  # noqa: E402
from run_meta import machine  # noqa: E402

from strata.eval.noref import brisque, load_params, niqe  # noqa: E402
from strata.pipeline.panorama import PanoramaConfig, generate_panorama  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PANORAMAS = ROOT.parent / "shared" / "panoramas"


def main(width: int = 2048) -> None:
    params = load_params()
    rows = []
    sources = [(f"procedural/{name}", "procedural", lambda p=prompt: generate_panorama(p, 7, PanoramaConfig(width=width, supersample=2)).rgb)
               for name, prompt in PROMPTS.items()]
    for path in sorted(PANORAMAS.glob("*")) if PANORAMAS.is_dir() else []:
        if path.suffix.lower() in (".png", ".jpg", ".jpeg") and ".depth." not in path.name:
            kind = "real " + path.stem.split("-")[0] if path.stem.split("-")[0] in ("indoor", "outdoor") else "synthetic render"
            sources.append((f"panorama/{path.stem}", kind, lambda p=path: np.asarray(
                Image.open(p).convert("RGB").resize((width, width // 2), Image.Resampling.LANCZOS))))
    for name, kind, load in sources:
        rgb = np.asarray(load())
        t0 = time.perf_counter()
        n = niqe(rgb, params)
        t1 = time.perf_counter()
        b = brisque(rgb, params)
        t2 = time.perf_counter()
        rows.append({"name": name, "class": kind, "niqe": round(n, 3), "brisque": round(b, 2),
                     "seconds": {"niqe": round(t1 - t0, 3), "brisque": round(t2 - t1, 3)}})
        print(f"{name:40s} NIQE {n:6.2f} BRISQUE {b:6.2f}", flush=True)
    classes = {}
    for r in rows:
        classes.setdefault(r["class"], []).append(r)
    summary = {k: {"n": len(v), "niqe": round(float(np.mean([r["niqe"] for r in v])), 2),
                   "brisque": round(float(np.mean([r["brisque"] for r in v])), 2)} for k, v in classes.items()}
    out = {"machine": machine(), "width": width, "summary": summary, "rows": rows}
    (ROOT / "bench" / "results" / "noref_panoramas.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
