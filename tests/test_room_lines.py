"""The floor-wall and wall-ceiling lines found together in the image's edges (room_edges.room_lines), and the
depth prior's cut of floor and ceiling grown past them in a room whose floor, walls and ceiling share one colour
(the hotel suite and the bathroom photos read as outdoors, or with walls at the horizon, before it)."""

from __future__ import annotations

import numpy as np

from strata.ops import room_edges
from strata.ops.depth_prior import PriorParams, estimate_prior_depth
from strata.ops.erp import erp_pixel_directions
from strata.ops.manhattan import box_depth, box_surface

CAMERA, CEILING = 1.4, 2.7  # metres: camera over the floor, ceiling over the floor (the prior's room-height prior)
ROOM = (-1.9, 2.6, -3.1, 1.7, np.radians(20.0))  # x0, x1, z0, z1 (metres, in the frame turned by the angle)


def one_colour_room(width: int = 512) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box room whose floor, walls and ceiling differ by under the grown surfaces' colour step (CIELAB ~4):
    -> (rgb [H, W, 3] uint8, depth [H, W] metres, surface [H, W] 0 floor / 1 ceiling / 2.. walls)."""
    h = width // 2
    dirs = erp_pixel_directions(width, h)
    surface = box_surface(dirs, ROOM, -CAMERA, CEILING - CAMERA)
    depth = box_depth(dirs, ROOM, -CAMERA, CEILING - CAMERA)
    grey = np.choose(np.minimum(surface, 2), [150.0, 170.0, 160.0])
    rng = np.random.default_rng(0)
    rgb = np.clip(grey[..., None] * np.array([1.0, 0.96, 0.92]) + rng.normal(0.0, 1.0, (h, width, 1)), 0, 255)
    return rgb.astype(np.uint8), depth, surface


def true_lines(depth: np.ndarray, surface: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[W] latitudes of the floor-wall and wall-ceiling lines from the box itself."""
    h, w = surface.shape
    lat = np.pi / 2 - np.pi * (np.arange(h) + 0.5) / h
    wall = surface >= 2
    top = np.argmax(wall, axis=0)
    bottom = h - 1 - np.argmax(wall[::-1], axis=0)
    return lat[bottom], lat[top]


def test_room_lines_follow_the_box_and_measure_its_ceiling():
    rgb, depth, surface = one_colour_room()
    lines = room_edges.room_lines(room_edges.horizontal_edges(rgb))
    assert lines is not None
    assert abs(lines.ceiling_over_camera - (CEILING - CAMERA) / CAMERA) < 0.05 * (CEILING - CAMERA) / CAMERA
    floor_lat, ceiling_lat = true_lines(depth, surface)
    step = np.radians(1.5)  # a row is 0.7 degrees at 512 px
    assert np.mean(np.abs(lines.floor_lat - floor_lat) < step) > 0.95
    assert np.mean(np.abs(lines.ceiling_lat - ceiling_lat) < step) > 0.95


def test_no_room_lines_in_a_plain_image():
    rng = np.random.default_rng(1)
    rgb = np.clip(150 + rng.normal(0.0, 6.0, (256, 512, 3)), 0, 255).astype(np.uint8)
    assert room_edges.room_lines(room_edges.horizontal_edges(rgb)) is None


def test_a_room_of_one_colour_is_cut_at_its_lines():
    """Grown from the poles, floor and ceiling run up and down the walls to the horizon; cut at the room's
    lines the prior reads the room, its camera height and its walls."""
    rgb, depth, _ = one_colour_room()
    cut = estimate_prior_depth(rgb, PriorParams())
    grown = estimate_prior_depth(rgb, PriorParams(room_lines_share=2.0))  # never cut
    assert cut.indoor and [c for c in cut.cues if c.get("cue") == "room lines"], cut.cues
    assert abs(cut.camera_height - CAMERA) < 0.1, cut.cues

    def absrel(est):
        return float(np.median(np.abs(est - depth) / depth))

    assert absrel(cut.depth) < 0.1
    assert absrel(cut.depth) < 0.5 * absrel(grown.depth), (absrel(cut.depth), absrel(grown.depth), grown.indoor)
