"""Object names without a classifier (pipeline/naming.py), against the procedural ground-truth labels.

The 8 scenes of bench/objects.py (seeds 0 and 1) at 768x384. Two segmentations: the ground-truth
instances with their labels blanked to "object" (the naming alone), and the estimated pipeline the
user's scene gets (depth prior + superpixels; an object is real when the ground-truth instance holding
most of its mask overlaps it with IoU >= 0.3). Each object is named from the prompt (kinds) and
without it (shape classes); "correct" is the ground-truth kind (its shape class without a prompt).
The baseline is today's name, "object" (0 correct). Writes bench/results/object_names.json.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from objects import PROMPTS  # noqa: E402  (the same scenes)
from run_meta import machine  # noqa: E402

from strata.pipeline.build import layers_instances  # noqa: E402
from strata.pipeline.depth import DepthConfig  # noqa: E402
from strata.pipeline.layered import LayeredConfig, build_layered_panorama  # noqa: E402
from strata.pipeline.naming import SHAPE_CLASS, name_objects  # noqa: E402
from strata.pipeline.objects import ObjectConfig, extract_objects  # noqa: E402
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama  # noqa: E402
from strata.pipeline.segment import SegmentConfig  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
WIDTH, SEEDS = 768, (0, 1)


def score(objects, gt_ids, desc, prompt: str) -> list[dict]:
    out = []
    for obj in objects:
        values, counts = np.unique(gt_ids[obj.mask], return_counts=True)
        gid = int(values[np.argmax(counts)])
        gt = gt_ids == gid
        iou = float((obj.mask & gt).sum() / max((obj.mask | gt).sum(), 1))
        kind = next((o.kind for o in desc.objects if o.id == gid), None)
        out.append({"id": obj.id, "gt": kind, "real": iou >= 0.3 and kind is not None, "name": obj.label,
                    "confidence": obj.report.get("name", {}).get("confidence"), "size": obj.report.get("size"),
                    "above_floor": obj.report.get("above_floor")})
    return out


def tally(rows: list[dict], classes: bool) -> dict:
    real = [r for r in rows if r["real"]]
    want = (lambda r: SHAPE_CLASS.get(r["gt"], r["gt"])) if classes else (lambda r: r["gt"].replace("_", " "))
    correct = sum(r["name"] == want(r) for r in real)
    unnamed = sum(r["name"] == "object" for r in real)
    return {"objects": len(rows), "real": len(real), "correct": correct, "unnamed": unnamed,
            "accuracy": round(correct / len(real), 3) if real else None,
            "accuracy_named": round(correct / (len(real) - unnamed), 3) if len(real) > unnamed else None}


def main() -> int:
    start = time.perf_counter()
    rows = {f"{seg}/{mode}": [] for seg in ("oracle", "estimated") for mode in ("prompt", "no prompt")}
    for name, prompt in PROMPTS.items():
        for seed in SEEDS:
            with tempfile.TemporaryDirectory() as tmp:
                config = PanoramaConfig(width=WIDTH)
                result = generate_panorama(prompt, seed, config)
                write_panorama(Path(tmp), result, config)
                desc, _, gt_ids = read_ground_truth(Path(tmp))
                from strata.eval.layered import oracle_for
                oracle = oracle_for(Path(tmp), {"segment"})
                for seg in ("oracle", "estimated"):
                    lc = LayeredConfig(depth=DepthConfig(), segment=SegmentConfig(backend="oracle")) if seg == "oracle" else LayeredConfig()
                    layered = build_layered_panorama(result.rgb, lc, oracle if seg == "oracle" else None)
                    inst = [{**r, "label": "object"} for r in layers_instances(layered)]  # the naming alone, not the labels
                    for mode in ("prompt", "no prompt"):
                        ex = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids, inst,
                                             layered.depth_result.depth, ObjectConfig(group_tolerance=0.0 if seg == "oracle" else ObjectConfig().group_tolerance),
                                             layered.depth_result.indoor)
                        name_objects(ex.objects, prompt if mode == "prompt" else "")
                        found = score(ex.objects, gt_ids, desc, prompt)
                        for f in found:
                            f["scene"], f["seed"] = name, seed
                        rows[f"{seg}/{mode}"] += found
            print(name, seed, {k: tally([r for r in v if r["scene"] == name and r["seed"] == seed], "no prompt" in k)["correct"]
                               for k, v in rows.items()}, flush=True)
    totals = {k: tally(v, "no prompt" in k) for k, v in rows.items()}
    report = {"machine": machine(), "width": WIDTH, "seeds": list(SEEDS), "baseline": "every object named 'object': 0 correct",
              "totals": totals, "objects": rows, "seconds": round(time.perf_counter() - start, 1)}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "object_names.json").write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps({"machine": report["machine"], "totals": totals}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
