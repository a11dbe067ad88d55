"""The scene bundle from the stages' results: the lifted layers, the extracted objects and the support
planes -> scene.json + one SPZ per layer and object (``strata.bundle.scene_bundle``, written atomically).
Data flows one way: detection (``objects``) -> completion and pose (``object_completion``,
``object_pose``) -> this writer; nothing here reaches back into a stage."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..bundle.scene_bundle import write_layer_bundle

if TYPE_CHECKING:
    from .objects import Extraction


def write_scene_bundle(folder: Path, scene_id: str, prompt: str, settings: dict, lifted: list, extraction: Extraction | None = None) -> dict:
    """The bundle: the lifted layers (empty ones left out), the objects (their layer ids follow the kept
    layers; an object whose layer became empty names the nearest kept layer below) and the planes.
    Contact shadows come with the first move (``strata.pipeline.compose.rebake_shadows``)."""
    kept = [k for k, x in enumerate(lifted) if x.splats.count]
    layer_id = {k: f"layer-{order}" for order, k in enumerate(kept)}
    objects = []
    for obj in (extraction.objects if extraction else []):
        below = max(k for k in kept if k <= obj.layer) if any(k <= obj.layer for k in kept) else kept[0]
        # "shadow": null until the object is moved (``compose.rebake_shadows``): at revision 1 the
        # panorama's pixels around it already hold its real shadow
        entry = {"id": obj.id, "label": obj.label, "layer": layer_id[below], "splats": obj.splats,
                 "transform": obj.transform, "support_plane": obj.support.support_json() if obj.support else None,
                 "shadow": None}
        objects.append(entry)
    metrics = {"gaussians": int(sum(x.splats.count for x in lifted)),
               "lift_seconds": round(sum(x.report["seconds"] for x in lifted), 3),
               "removed_stretched": int(sum(x.report.get("removed_nearest_neighbour", 0) + x.report.get("removed_sparse_cell", 0)
                                            for x in lifted))}
    if extraction is not None:
        metrics.update({"objects": len(objects), "planes": len(extraction.planes), "objects_seconds": extraction.seconds,
                        "object_gaussians": int(sum(o["splats"].count for o in objects))})
    return write_layer_bundle(folder, scene_id, prompt, settings, [(lifted[k].name, lifted[k].splats, lifted[k].depth_range) for k in kept],
                              metrics=metrics, objects=objects,
                              planes=[p.to_json() for p in extraction.planes] if extraction is not None else None)
