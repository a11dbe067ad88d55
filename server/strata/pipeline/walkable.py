"""The build's walkable region: the layered panorama's geometry at the capture point -> scene.json ``walkable``.

The numerics are ``strata.ops.walkable``; this picks its inputs: the background (layer 0) and the
reference depth, the depth stage's classes and indoor flag, and the camera height (the depth stage's
estimate when it has one, else the configured prior).
"""

from __future__ import annotations

import time

from ..bundle.walkable import region_to_json
from ..ops.walkable import WalkableConfig, walkable_region
from .depth import DepthConfig
from .errors import StageError


def camera_height_of(layered, depth: DepthConfig) -> float:
    """The depth stage's camera height when it reports one (estimated or given), else the configured prior's."""
    for value in (getattr(layered.depth_result, "camera_height", None), depth.prior.camera_height,
                  getattr(depth.prior, "default_camera_height", None)):
        if value is not None and float(value) > 0:
            return float(value)
    raise StageError("depth.prior.camera_height", "no camera height: the depth stage reports none and none is configured")


def scene_walkable(layered, depth: DepthConfig, config: WalkableConfig) -> tuple[dict | None, float]:
    """-> (the scene.json ``walkable`` object or None when disabled, seconds)."""
    if not config.enabled:
        return None, 0.0
    try:
        config.validate()
    except ValueError as exc:
        field, _, message = str(exc).partition(": ")
        raise StageError(f"build.{field}", message) from None
    start = time.perf_counter()
    region = walkable_region(layered.depth[0], layered.depth[-1], layered.depth_result.classes,
                             camera_height_of(layered, depth), layered.depth_result.indoor, config)
    return region_to_json(region), round(time.perf_counter() - start, 3)
