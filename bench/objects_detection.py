"""Which objects the default (estimated) pipeline finds, on the 8 scenes of bench/objects.py at 1024x512.

The estimated depth + superpixel segmentation is what a user's scene gets; the question here is only
the object test of ``strata.pipeline.objects`` (fragment grouping and the closed-region test), so each
variant runs ``extract_objects`` on the same layered panorama:
- "before": no grouping, the edge's outside read from the depth estimate (this stage as first built);
- "no grouping": outside read from the completed background;
- "default": fragments joined (``group_tolerance``), outside from the completed background;
- "grouping, estimate": fragments joined, outside from the depth estimate.
An object is *real* when the ground-truth instance holding most of its mask overlaps it with IoU >= 0.3.
Writes bench/results/objects_detection.json. Machine: 2 cores.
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
from strata.pipeline.layered import build_layered_panorama  # noqa: E402
from strata.pipeline.objects import ObjectConfig, extract_objects  # noqa: E402
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
VARIANTS = {
    "before": ObjectConfig(group_tolerance=0.0, closed_against="estimate"),
    "no grouping": ObjectConfig(group_tolerance=0.0),
    "default": ObjectConfig(),
    "grouping, estimate": ObjectConfig(closed_against="estimate"),
}


def matches(objects, gt_ids: np.ndarray, desc) -> list[dict]:
    out = []
    for obj in objects:
        values, counts = np.unique(gt_ids[obj.mask], return_counts=True)
        gid = int(values[np.argmax(counts)])
        gt = gt_ids == gid
        iou = float((obj.mask & gt).sum() / (obj.mask | gt).sum())
        kind = next((o.kind for o in desc.objects if o.id == gid), str(gid))
        out.append({"id": obj.id, "gt": kind, "iou": round(iou, 3), "real": iou >= 0.3})
    return out


def main() -> int:
    names = sys.argv[1:] or list(PROMPTS)
    start = time.perf_counter()
    scenes, totals = {}, {v: {"objects": 0, "real": 0} for v in VARIANTS}
    for name in names:
        with tempfile.TemporaryDirectory() as tmp:
            config = PanoramaConfig(width=1024)
            result = generate_panorama(PROMPTS[name], 0, config)
            write_panorama(Path(tmp), result, config)
            desc, _, gt_ids = read_ground_truth(Path(tmp))
        layered = build_layered_panorama(result.rgb)
        rows = layers_instances(layered)
        scenes[name] = {}
        for variant, config in VARIANTS.items():
            ex = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids, rows,
                                 layered.depth_result.depth, config, layered.depth_result.indoor)
            found = matches(ex.objects, gt_ids, desc)
            scenes[name][variant] = {"objects": found, "seconds": ex.seconds}
            totals[variant]["objects"] += len(found)
            totals[variant]["real"] += sum(f["real"] for f in found)
        print(name, {v: (len(s["objects"]), sum(f["real"] for f in s["objects"])) for v, s in scenes[name].items()}, flush=True)
    for t in totals.values():
        t["precision"] = round(t["real"] / t["objects"], 3) if t["objects"] else None
    report = {"machine": machine(), "width": 1024, "totals": totals, "scenes": scenes,
              "seconds": round(time.perf_counter() - start, 1)}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "objects_detection.json").write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(totals))
    return 0


if __name__ == "__main__":
    sys.exit(main())
