"""The outdoor door-height cue (strata.ops.facade_doors): a facade with a door of known height, ray-cast from a known
camera height, gives that height back; without a door, or with the "door" against the sky, it abstains; the search
scores a door as the slow reference does; through the prior it decides the camera height outdoors (and a given height
still stands)."""

from __future__ import annotations

import numpy as np
import pytest

from strata.ops import facade_doors
from strata.ops.depth_prior import PriorParams, estimate_prior_depth
from strata.ops.erp import erp_to_directions
from strata.ops.scale_cues import DOOR_HEIGHT

SKY, GROUND, WALL, DOOR = (110, 160, 230), (120, 120, 118), (205, 192, 170), (95, 62, 40)


def facade(camera_height: float, door_height: float | None, distance: float = 7.0, width: int = 512,
           door_on_sky: bool = False) -> np.ndarray:
    """[H, W, 3] uint8 ERP of a facade 12 m wide and 5 m tall standing on level ground ``distance`` m in front of the
    camera (RUB: forward is -z), a door 0.9 m wide and ``door_height`` tall in it (None: none), 3 x 3 supersampled.
    ``door_on_sky``: no wall, only the door's rectangle standing on the ground against the sky (a trunk)."""
    height, ss = width // 2, 3
    v, u = np.meshgrid((np.arange(height * ss) + 0.5) / ss - 0.5, (np.arange(width * ss) + 0.5) / ss - 0.5, indexing="ij")
    d = erp_to_directions(u, v, width, height)
    out = np.empty(d.shape, np.float64)
    out[:] = SKY
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ground = np.where(d[..., 1] < 0, -camera_height / d[..., 1], np.inf)
        t_wall = np.where(d[..., 2] < 0, -distance / d[..., 2], np.inf)
    x, y = d[..., 0] * t_wall, d[..., 1] * t_wall + camera_height  # on the wall plane, y above the ground
    door = (np.abs(x - 1.5) <= 0.45) & (y >= 0) & (y <= (door_height or 0.0))
    wall = (np.abs(x) <= 6.0) & (y >= 0) & (y <= 5.0) & (not door_on_sky)
    hit = (wall | door) & (t_wall < t_ground)
    out[np.isfinite(t_ground) & ~hit] = GROUND
    out[hit & wall] = WALL
    out[hit & door] = DOOR
    return out.reshape(height, ss, width, ss, 3).mean(axis=(1, 3)).round().astype(np.uint8)


@pytest.mark.parametrize("camera_height, door_height", [(1.2, 2.05), (1.75, 2.05), (1.4, 2.2)])
def test_a_door_in_a_facade_gives_the_camera_height(camera_height, door_height):
    cue = facade_doors.door_cue(facade(camera_height, door_height))
    expected = camera_height * DOOR_HEIGHT / door_height  # the cue reads against the 2.05 m prior
    assert cue["camera_height"] is not None, cue
    assert abs(cue["camera_height"] / expected - 1.0) < 0.04, (cue, expected)
    assert cue["confidence"] > 0 and cue["agreeing"] == 1


def test_no_door_or_a_door_on_the_sky_abstains():
    plain = facade_doors.door_cue(facade(1.4, None))
    assert plain["camera_height"] is None and "no door" in plain["note"]
    trunk = facade(1.4, 2.05, door_on_sky=True)
    standing = np.all(trunk == DOOR, axis=2) | np.all(trunk == WALL, axis=2)  # the door alone stands
    assert facade_doors.door_cue(trunk, standing)["camera_height"] is None
    narrow = facade_doors.door_cue(facade(1.4, 2.05)[:, ::2])  # 256 px: not read
    assert narrow["camera_height"] is None and "256 px" in narrow["note"]


def test_search_scores_a_door_as_the_slow_reference_does():
    rgb = facade(1.3, 2.05)
    doors = facade_doors.find_doors(rgb)
    assert len(doors) == 1
    door = doors[0]
    lab = facade_doors._lab(rgb, rgb.shape[1])
    reference = facade_doors.door_score_reference(lab, np.ones(rgb.shape[:2], bool), *door["outline"])
    assert reference == pytest.approx(door["score"], abs=0.01)


def test_the_prior_takes_the_door_outdoors_and_a_given_height_stands():
    rgb = facade(1.25, 2.05)
    prior = estimate_prior_depth(rgb)
    assert not prior.indoor
    assert prior.cues[-1]["decided"] == "facade door height"
    assert abs(prior.camera_height / 1.25 - 1.0) < 0.04
    given = estimate_prior_depth(rgb, PriorParams(camera_height=1.5))
    assert given.cues[-1]["decided"] == "given" and given.camera_height == 1.5
    off = estimate_prior_depth(rgb, PriorParams(facade_doors=False))
    assert off.cues[-1]["decided"] == "default" and off.camera_height == 1.6
