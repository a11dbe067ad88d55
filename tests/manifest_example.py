"""A complete, valid scene.json used by the manifest tests (Python and, via the JSON copy, TypeScript)."""

from __future__ import annotations

import copy


def example_manifest() -> dict:
    return copy.deepcopy({
        "format": "strata-scene",
        "format_version": 1,
        "scene_id": "s-living-room-01",
        "revision": 3,
        "created_at": "2026-12-13T01:30:00Z",
        "prompt": "a cozy living room with a sofa and a lamp",
        "settings": {"backend": "procedural", "seed": 1, "width": 2048},
        "layers": [
            {"id": "layer-0", "name": "background", "order": 0, "depth_range": [2.5, 60.0],
             "file": "layers/layer-0.spz", "splat_count": 120000,
             "aabb": {"min": [-6, -1.6, -6], "max": [6, 1.4, 6]}},
            {"id": "layer-1", "name": "furniture", "order": 1, "depth_range": [1.2, 2.5],
             "file": "layers/layer-1.spz", "splat_count": 30000,
             "aabb": {"min": [-2, -1.6, -2.5], "max": [2, 0.2, -1]}, "visible": True},
        ],
        "objects": [
            {"id": "obj-sofa", "label": "sofa", "layer": "layer-1", "file": "objects/obj-sofa.spz",
             "splat_count": 8000, "local_aabb": {"min": [-1, 0, -0.45], "max": [1, 0.9, 0.45]},
             "transform": {"translation": [0, -1.6, -2.2], "rotation": [0, 0.2588190451, 0, 0.9659258263],
                           "scale": 1.0},
             "support_plane": {"kind": "floor", "normal": [0, 1, 0], "offset": -1.6}},
        ],
        "metrics": {"psnr_centre": 38.2, "splats_total": 158000},
    })
