"""The door-height cue (strata.ops.scale_cues): a generated room with a doorway of known height gives the camera
height it was rendered from; a room without one abstains; the search scores outlines as the slow reference does;
the combination with the floor-ceiling ratio follows its rules."""

from __future__ import annotations

import numpy as np
import pytest

from strata.backends.procedural.layout import build_scene
from strata.backends.procedural.room import DOOR_HEIGHTS
from strata.ops import scale_cues
from strata.ops.depth_prior import PriorParams, estimate_prior_depth
from strata.ops.room_layout import RoomLayout
from strata.pipeline.panorama import PanoramaConfig, generate_panorama

OFFICE = "an office with a desk, a chair and a shelf"  # bench/capture_fidelity.py's prompt


@pytest.fixture(scope="module")
def office_door():
    """Seed 1: a polygon room, a doorway 2.00 m high, the camera 1.75 m up (the floor-ceiling ratio alone reads 1.63 m);
    with the door search's terms as the prior made them."""
    result = generate_panorama(OFFICE, 1, PanoramaConfig(width=512))
    seen = {}
    original = scale_cues.door_terms

    def keep(*args):
        seen["terms"] = original(*args)
        return seen["terms"]

    scale_cues.door_terms = keep
    try:
        prior = estimate_prior_depth(result.rgb)
    finally:
        scale_cues.door_terms = original
    return result, prior, seen["terms"]


def _cue(prior, name):
    return next(c for c in prior.cues if c.get("cue") == name)


def test_the_generator_draws_door_heights_from_a_range_and_keeps_every_other_draw() -> None:
    heights = []
    for seed in range(40):
        d = build_scene("a bedroom with a bed", seed)
        if d.layout["doorway"]:
            heights.append(d.layout["door_height"])
        else:
            assert d.layout["door_height"] is None
    assert len(heights) >= 5 and min(heights) >= DOOR_HEIGHTS[0] and max(heights) <= DOOR_HEIGHTS[1]
    assert max(heights) - min(heights) > 0.08  # varied, not the constant a cue could read back


def test_a_doorway_of_known_height_gives_the_camera_height(office_door) -> None:
    result, prior, _ = office_door
    truth = result.description.layout["camera_height"]
    door = _cue(prior, "door height")
    assert door["confidence"] > 0.5
    # the door's own reading: the door-height prior (2.05 m) against the 2.00 m door, plus the outline's error
    assert door["camera_height"] == pytest.approx(truth * 2.05 / result.description.layout["door_height"], rel=0.04)
    assert prior.cues[-1]["decided"] == "door height" and "floor-ceiling ratio" in prior.cues[-1]["combined"]
    assert prior.camera_height == pytest.approx(truth, rel=0.03)
    ratio = _cue(prior, "floor-ceiling ratio")["camera_height"]
    assert abs(prior.camera_height - truth) < abs(ratio - truth)  # the door helped
    off = estimate_prior_depth(result.rgb, PriorParams(door_cue=False))
    assert off.camera_height == pytest.approx(ratio, abs=1e-3) and off.cues[-1]["decided"] == "floor-ceiling ratio"


def test_a_room_without_a_door_abstains() -> None:
    result = generate_panorama("a bedroom with a bed, a wardrobe and a nightstand", 0, PanoramaConfig(width=512))
    assert not result.description.layout["doorway"]  # a wardrobe against the wall has a door's outline, but no floor beyond it
    prior = estimate_prior_depth(result.rgb)
    door = _cue(prior, "door height")
    assert door["confidence"] == 0.0 and door["camera_height"] is None and "no door" in door["note"]
    assert prior.cues[-1]["decided"] == "floor-ceiling ratio"


def test_the_search_scores_outlines_as_the_reference_does(office_door) -> None:
    t = office_door[2]
    score, di, c0, s = scale_cues.find_door(t)
    assert score > 0.5
    feet = scale_cues._foot_at_wall(t)
    for pair in [(c0, s), (c0 - 1, s + 1), (c0, s - 2), (c0 + 200, 20)]:
        fast = scale_cues.pair_scores(t, pair[0] % 512, pair[1], feet)
        slow = np.array([scale_cues.door_score(t, i, pair[0] % 512, pair[1]) for i in range(len(scale_cues.DOOR_D))])
        np.testing.assert_allclose(fast, slow, atol=1e-9)
    assert score * 0.97 <= scale_cues.door_score(t, di, c0, s) <= score  # the middle of the best run of heights


def _room(height: float, ratio_confidence: float = 0.8, decided: str = "floor-ceiling ratio") -> RoomLayout:
    cues = [{"cue": "floor-ceiling ratio", "confidence": ratio_confidence, "camera_height": height}, {"decided": decided, "camera_height": height}]
    return RoomLayout(np.full(8, 3.0), np.zeros(8, np.int16), np.array([[1.0, 0.0, 3.0]]), np.array([[1.1, 0.0, 0.0]]), "flat", height, cues)


def test_combine_weights_the_cues_and_rescales_the_room() -> None:
    door = {"cue": "door height", "confidence": 1.0, "camera_height": 1.5}
    out = scale_cues.combine(_room(1.6), door)
    w_door, w_wall = 1.0 / scale_cues.DOOR_SPREAD ** 2, 0.8 / scale_cues.WALL_SPREAD ** 2
    expect = np.exp((w_door * np.log(1.5) + w_wall * np.log(1.6)) / (w_door + w_wall))
    assert out.camera_height == pytest.approx(expect) and out.cues[-1]["decided"] == "door height"
    assert out.wall_r[0] == pytest.approx(3.0 * expect / 1.6) and out.lines[0, 2] == pytest.approx(3.0 * expect / 1.6)
    assert out.ceiling[0, 0] == pytest.approx(1.1 * expect / 1.6)
    # a weak door leaves the ratio deciding, though it moves the height a little
    weak = scale_cues.combine(_room(1.6), {**door, "confidence": 0.1})
    assert weak.cues[-1]["decided"] == "floor-ceiling ratio" and 1.5 < weak.camera_height < 1.6
    # the two 30 % apart: one is misread, the door is not used
    far = scale_cues.combine(_room(1.6), {**door, "camera_height": 1.1})
    assert far.camera_height == 1.6 and "not used" in far.cues[-2]["note"] and far.cues[-1]["decided"] == "floor-ceiling ratio"
    # no measurement but the default: the door decides alone; a given height is never overruled
    alone = scale_cues.combine(_room(1.6, 0.0, "default"), door)
    assert alone.camera_height == pytest.approx(1.5) and alone.cues[-1]["decided"] == "door height"
    given = scale_cues.combine(_room(1.7, 0.0, "given"), door)
    assert given.camera_height == 1.7 and given.cues[-1]["decided"] == "given"


def test_a_narrow_panorama_is_not_read(office_door) -> None:
    result, prior, _ = office_door
    small = result.rgb[::2, ::2].copy()  # 256 px: a jamb a few rows tall, too few to tell a door from a cupboard
    door = _cue(estimate_prior_depth(small), "door height")
    assert door["confidence"] == 0.0 and "256 px" in door["note"]
