"""The keyframe stage leaves the background's backdrop (``strata.ops.lift.backdrop_gaussians``) out of its
probes: the shell behind the walls would show through every disocclusion as a blurred, far colour and
the probes would find no holes to complete."""

from __future__ import annotations

import numpy as np
from test_keyframes import CAM_H, room_panorama

from strata.bundle.splats import Splats
from strata.eval.baseline import lift_erp_pixels
from strata.ops.lift import backdrop_gaussians
from strata.pipeline.capture import ScenePart
from strata.pipeline.keyframes import KeyframeConfig, complete_keyframes


def test_keyframes_probe_the_scene_without_its_backdrop():
    rgb, depth = room_panorama()
    splats = lift_erp_pixels(rgb, depth)
    b = backdrop_gaussians(rgb, depth, np.ones(depth.shape, bool))
    back = Splats(b.positions.astype(np.float32), b.scales.astype(np.float32), b.rotations.astype(np.float32),
                  b.colors.astype(np.float32), np.full(len(b.positions), 0.99, np.float32),
                  np.zeros((len(b.positions), splats.sh.shape[1], 3), np.float32))
    scene = Splats.concat([back, splats])
    config = KeyframeConfig(count=3, method="membrane", size=64, probe_size=32, iterations=0)
    plain, plain_report = complete_keyframes([ScenePart(splats)], 1, rgb, depth, CAM_H, None, None, config)
    parts, report = complete_keyframes([ScenePart(scene)], 1, rgb, depth, CAM_H, None, None, config, backdrop=back.count)
    blind, blind_report = complete_keyframes([ScenePart(scene)], 1, rgb, depth, CAM_H, None, None, config)
    assert plain_report["added"] > 0
    # the same holes found and filled as without a backdrop; the backdrop kept, first and unchanged
    assert abs(report["added"] - plain_report["added"]) <= 0.1 * plain_report["added"]
    assert np.array_equal(parts[0].splats.positions[:back.count], back.positions)
    # counted as coverage, the backdrop hides the holes from the probes
    assert blind_report["added"] < 0.5 * report["added"]
