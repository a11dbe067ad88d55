"""A panorama -> the layered panorama -> lifted Gaussians -> the scene bundle, in one scene folder.

What `strata generate` and the server's jobs run after the panorama exists. Ground truth (when the
procedural backend wrote one) is never read here.
"""

from __future__ import annotations

import dataclasses
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .fit import FitConfig, fit_lifted
from .layered import LayeredConfig, build_layered_panorama, write_layered
from .lift import LiftConfig, lift_layers
from .objects import ObjectConfig, extract_objects, write_scene_bundle


@dataclass(frozen=True)
class BuildConfig:
    layered: LayeredConfig = field(default_factory=LayeredConfig)
    lift: LiftConfig = field(default_factory=LiftConfig)
    objects: ObjectConfig = field(default_factory=ObjectConfig)
    fit: FitConfig = field(default_factory=FitConfig)


def scene_id_for(folder: Path) -> str:
    """A bundle id from a folder name (lower-case letters, digits, '-' and '_'; at most 64)."""
    slug = re.sub(r"[^a-z0-9_-]+", "-", Path(folder).resolve().name.lower()).strip("-_")[:64]
    return slug if slug and slug[0].isalnum() else "scene"


def build_scene(folder: Path, rgb: np.ndarray, scene_id: str, prompt: str, settings: dict,
                config: BuildConfig = BuildConfig(), progress=None, oracle=None) -> dict:
    """-> a summary: layer count, Gaussians per layer, seconds per stage. ``oracle``: ground truth for
    ablations only (``strata.eval.layered.oracle_for``), used by the stages whose backend is "oracle"."""
    def report(stage: str, fraction: float) -> None:
        if progress is not None:
            progress(stage, fraction)

    layered = build_layered_panorama(rgb, config.layered, oracle, progress=lambda s, f: report(s, 0.8 * f))
    write_layered(Path(folder), layered, config.layered)
    report("objects", 0.8)
    objects = config.objects
    if config.layered.segment.backend == "oracle":  # ground-truth instances are whole objects: nothing to join
        objects = dataclasses.replace(objects, group_tolerance=0.0)
    extraction = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids,
                                 layers_instances(layered), layered.depth_result.depth, objects,
                                 layered.depth_result.indoor) if objects.enabled else None
    report("lift", 0.85)
    start = time.perf_counter()
    lifted = lift_layers(layered.rgb, layered.depth, extraction.own if extraction else layered.own, config.lift)
    lift_s = time.perf_counter() - start
    seconds = {**layered.seconds, "objects": extraction.seconds if extraction else 0.0, "lift": round(lift_s, 3)}
    if config.fit.enabled and config.fit.iterations:
        report("fit", 0.88)
        start = time.perf_counter()
        fit_scene(lifted, layered, extraction, config.fit)
        seconds["fit"] = round(time.perf_counter() - start, 3)
    report("bundle", 0.95)
    write_scene_bundle(Path(folder), scene_id, prompt, {**settings, "lift_detail": config.lift.detail,
                                                         "fit_iterations": config.fit.iterations if config.fit.enabled else 0},
                       lifted, extraction, config.objects)
    return {"layers": layered.count, "gaussians": [x.splats.count for x in lifted],
            "objects": len(extraction.objects) if extraction else 0, "seconds": seconds}


def fit_scene(lifted, layered, extraction, config: FitConfig) -> None:
    """Fit the lifted layers in place (``strata.pipeline.fit``); objects' pixels (cut out into their own
    assets) carry no loss in the layers' views."""
    own = extraction.own if extraction else layered.own
    objects = extraction.objects if extraction else []
    ignore = [np.logical_or.reduce([o.mask for o in objects if o.layer <= layer] or [np.zeros(own[0].shape, bool)])
              for layer in range(len(lifted))]
    fitted, reports = fit_lifted([x.splats for x in lifted], layered.rgb, layered.depth, own, config, ignore=ignore)
    for x, s, r in zip(lifted, fitted, reports):
        x.splats, x.report["fit"] = s, r


def layers_instances(layered) -> list[dict]:
    """The instance rows of layers.json (id, label, background, depth_m, layer)."""
    plan = layered.plan
    return [{**row, "depth_m": plan.asset_depth.get(row["id"]), "layer": plan.asset_layer.get(row["id"], 0)}
            for row in layered.segmentation.to_json()]
