"""Where the floor and ceiling end per column (strata.ops.surface_runs): runs over thin breaks, floor islands."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from strata.ops.surface_runs import floor_islands, run_from_bottom, run_from_top, run_rows


def _run_reference(mask: np.ndarray, gap: int, resume: int) -> np.ndarray:
    """Column by column, row by row: the slow reference of run_rows."""
    h, w = mask.shape
    out = np.zeros(w, np.int64)
    for c in range(w):
        col = mask[:, c]
        end = 0
        while end < h and col[end]:
            end += 1
        while 0 < end < h:
            nxt = next((r for r in range(end, min(h, end + gap + 1)) if col[r]), None)
            if gap <= 0 or nxt is None or nxt + resume > h or not col[nxt:nxt + resume].all():
                break
            end = nxt
            while end < h and col[end]:
                end += 1
        out[c] = end
    return out


@pytest.mark.parametrize("gap,resume", [(0, 1), (2, 4), (5, 3), (8, 16)])
def test_runs_match_the_column_by_column_reference(gap, resume):
    rng = np.random.default_rng(gap)
    mask = rng.random((60, 200)) < 0.85
    mask[:, :20] = False  # columns the surface never starts in
    mask[:, 20:40] = True  # ... and fills
    assert np.array_equal(run_rows(mask, gap, resume), _run_reference(mask, gap, resume))


def test_a_thin_break_is_stepped_over_and_a_wall_is_not():
    h = 180  # one row a degree
    mask = np.zeros((h, 4), bool)
    mask[:60] = True
    mask[40:43, 0] = False  # a cove's strip across the ceiling, 3 rows, the ceiling carries on beyond
    mask[40:43, 1] = False
    mask[43:60, 1] = False  # ... and here the strip is the ceiling's edge: nothing resumes
    mask[40:46, 2] = False  # a break longer than the gap
    mask[40:41, 3] = False
    mask[41:44, 3] = True
    mask[44:60, 3] = False  # the surface resumes, but for less than twice the gap
    assert run_from_top(mask).tolist() == [40, 40, 40, 40]
    assert run_from_top(mask, 3.0).tolist() == [60, 40, 40, 40]
    assert run_from_bottom(mask[::-1], 3.0).tolist() == [h - 60, h - 40, h - 40, h - 40]


def test_floor_islands_are_small_enclosed_blobs_below_the_horizon():
    h, w = 100, 200
    floor = np.zeros((h, w), bool)
    floor[60:] = True
    floor[80:83, 50:53] = False  # a carpet's dark thread: an island
    floor[70:90, 100:140] = False  # a stool seen against the floor: too large
    floor[55:75, 160:163] = False  # a leg reaching up past the floor's top: not enclosed
    floor[90:92, 198:] = False  # a thread across the seam: one island of 2 x 4 pixels
    floor[90:92, :2] = False
    floor[65, 60:72] = False  # a drain channel the floor ends at: a line 12 wide and 1 high, not pattern
    islands = floor_islands(floor, max_share=0.002)  # 40 pixels
    assert islands[80:83, 50:53].all() and islands[90:92, 198:].all() and islands[90:92, :2].all()
    assert not islands[70:90, 100:140].any() and not islands[55:75, 160:163].any() and not islands[65].any()
    assert islands.sum() == 9 + 8
    assert not floor_islands(floor, max_share=0.0).any()


PANORAMAS = Path(__file__).resolve().parents[2] / "shared" / "panoramas"


@pytest.mark.skipif(not (PANORAMAS / "indoor-master-bedroom.png").exists(), reason="needs ../shared/panoramas")
def test_the_patterned_carpet_bedroom_is_a_room_one_can_walk_in():
    """Its carpet's pattern cut the floor's run from the nadir at 30 cm, so the room layout read walls a
    median 0.44 m away (misread) and the walkable region was 0.01-2 m^2 of a 5 x 6 m room."""
    from PIL import Image

    from strata.ops.depth_prior import PriorParams, estimate_prior_depth
    from strata.ops.walkable import walkable_region

    with Image.open(PANORAMAS / "indoor-master-bedroom.png") as im:
        rgb = np.asarray(im.convert("RGB").resize((1024, 512), Image.Resampling.BOX))
    prior = estimate_prior_depth(rgb, PriorParams())
    assert prior.room["walls_from"] == "polygon" and prior.cues[-1]["decided"] == "floor-ceiling ratio", prior.cues
    assert 1.2 <= np.median(np.asarray(prior.layout)[256]) <= 6.0  # the walls at eye level, metres
    region = walkable_region(prior.depth, prior.depth, prior.classes, prior.camera_height, prior.indoor)
    assert region.area_m2 >= 2.0, region.note
    before = estimate_prior_depth(rgb, PriorParams(run_gap_deg=0.0, floor_island_share=0.0, room_lines_share=2.0))
    assert before.room["walls_from"] != "polygon"  # the test could fail: without the two, the layout is misread
