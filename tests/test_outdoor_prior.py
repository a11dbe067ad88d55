"""The outdoor depth prior beyond level ground and a clear-cut sky (#16): the ground's tilt read from
its horizon, and a sky regrown with its own smoothness so that structure of nearly the sky's colour (a
shaded wall, a snowy range) is not placed at the sky's distance."""

from __future__ import annotations

import numpy as np
import pytest

from strata.eval.layered import SKY_DEPTH
from strata.ops import depth_prior, outdoor_prior
from strata.ops.depth_prior import PriorParams, estimate_prior_depth
from strata.ops.erp import erp_pixel_directions
from strata.ops.superpixels import RegionStats
from strata.pipeline.depth import DepthConfig, DepthError
from strata.pipeline.panorama import PanoramaConfig, generate_panorama


def _horizon(w: int, h: int, grade: float, uphill_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """[W] rows where a sky ends over a plane tilted by ``grade`` towards ``uphill_deg``, as the prior reads them."""
    dirs = erp_pixel_directions(w, h)
    horiz = dirs[h // 2][:, [0, 2]]
    horiz /= np.linalg.norm(horiz, axis=1, keepdims=True)
    az = np.radians(uphill_deg)
    u = np.array([np.sin(az), -np.cos(az)])
    lat = np.arctan(grade * horiz @ u)
    upper_end = np.round((np.pi / 2 - lat) * h / np.pi).astype(np.int64)
    return dirs, upper_end


@pytest.mark.parametrize("grade_deg,uphill", [(4.0, 30.0), (8.0, -120.0)])
def test_the_ground_tilt_is_read_from_its_horizon(grade_deg, uphill):
    w, h = 720, 360
    dirs, upper_end = _horizon(w, h, np.tan(np.radians(grade_deg)), uphill)
    rng = np.random.default_rng(0)
    blocked = rng.choice(w, w // 5, replace=False)
    upper_end[blocked] -= rng.integers(8, 40, len(blocked))  # trees standing on the horizon: the sky ends higher
    floor_top = upper_end + 2
    floor_top[blocked] = upper_end[blocked] + 30  # ... and the ground stops below them
    tilt, cue = outdoor_prior.ground_tilt(floor_top, upper_end, dirs)
    assert cue["reading"] == "tilted", cue
    assert cue["grade_deg"] == pytest.approx(grade_deg, abs=0.3)
    assert (cue["uphill_deg"] - uphill + 180) % 360 - 180 == pytest.approx(0, abs=3)
    # the plane it gives is met closer uphill than level ground, and never farther than level downhill
    level = outdoor_prior.ground_depth(dirs, 1.5, None, 500.0)
    tilted = outdoor_prior.ground_depth(dirs, 1.5, tilt, 500.0)
    assert np.all(tilted <= level + 1e-9) and (tilted < 0.9 * level).mean() > 0.03


def test_level_ground_and_too_few_columns_stay_level():
    w, h = 720, 360
    dirs, upper_end = _horizon(w, h, 0.0, 0.0)
    tilt, cue = outdoor_prior.ground_tilt(upper_end + 1, upper_end, dirs)
    assert tilt is None and cue["reading"] == "level" and "nearly level" in cue["note"]
    floor = upper_end + 1
    floor[: int(0.95 * w)] = h  # the ground seen against the sky in a twentieth of the columns
    tilt, cue = outdoor_prior.ground_tilt(floor, upper_end, dirs)
    assert tilt is None and "too few columns" in cue["note"]


def test_a_tilt_seen_in_few_columns_is_read_only_from_a_tight_fit_over_a_wide_arc():
    """In 15 % of the columns (under TILT_MIN_COLUMNS): read when they lie round the panorama and fit the plane's
    horizon tightly (a dune's rise, beach 1 of the varied set); refused when the fit is loose (a hill's flank on
    level ground) or the columns are one narrow arc (a lake's straight horizon reads any tilt there)."""
    w, h = 720, 360
    dirs, upper_end = _horizon(w, h, np.tan(np.radians(5.0)), 40.0)
    seen = np.zeros(w, bool)
    seen[::7] = True  # 103 of 720 columns, all round
    floor = np.where(seen, upper_end + 1, h)
    tilt, cue = outdoor_prior.ground_tilt(floor, upper_end, dirs)
    assert cue["reading"] == "tilted" and cue["grade_deg"] == pytest.approx(5.0, abs=0.3), cue
    loose = upper_end + np.where(seen, np.random.default_rng(1).integers(-3, 4, w), 0)  # ~1 degree of scatter
    tilt, cue = outdoor_prior.ground_tilt(np.where(seen, loose + 1, h), loose, dirs)
    assert tilt is None and "fit is poor" in cue["note"], cue
    arc = np.zeros(w, bool)
    arc[300:410] = True  # the same share as one arc of 55 degrees
    tilt, cue = outdoor_prior.ground_tilt(np.where(arc, upper_end + 1, h), upper_end, dirs)
    assert tilt is None and "narrow an arc" in cue["note"], cue


def test_a_tilted_beach_reads_its_slope_and_its_ground_comes_closer_to_the_truth():
    r = generate_panorama("a beach with palms, an umbrella and a boat", 2, PanoramaConfig(width=512))
    truth = r.description.layout["ground_slope_deg"]
    assert truth > 4.0  # the scene this test is about: a beach tilted by several degrees
    tilted = estimate_prior_depth(r.rgb)
    level = estimate_prior_depth(r.rgb, PriorParams(ground_tilt=False))
    cue = next(c for c in tilted.cues if c.get("cue") == "ground tilt")
    assert cue["reading"] == "tilted" and cue["grade_deg"] == pytest.approx(truth, abs=1.0)
    gt = r.ground_truth.depth
    ground = (tilted.classes == depth_prior.GROUND) & np.isfinite(gt) & (gt < SKY_DEPTH)
    err = lambda p: float(np.mean(np.abs(p.depth[ground] - gt[ground]) / gt[ground]))  # noqa: E731
    assert err(tilted) < 0.6 * err(level)


def test_structure_of_the_sky_colour_is_not_placed_at_the_sky_distance():
    # a street under an overcast sky: the houses' shaded walls are nearly its colour
    r = generate_panorama("a city street with cars and street lamps", 0, PanoramaConfig(width=512))
    gt = r.ground_truth.depth
    near = np.isfinite(gt) & (gt < 100.0)
    regrown = estimate_prior_depth(r.rgb)
    grown = estimate_prior_depth(r.rgb, PriorParams(outdoor_sky="grown"))
    at_sky = lambda p: float(np.mean(p.depth[near] >= 0.9 * PriorParams().sky_distance))  # noqa: E731
    assert at_sky(grown) > 0.002  # the failure this guards against is there without the regrowth
    assert at_sky(regrown) < 0.2 * at_sky(grown)
    cue = next(c for c in regrown.cues if c.get("cue") == "sky texture")
    assert cue["pruned_regions"] > 0 and cue["fringe_pixels"] >= 0
    # the true sky stays sky
    sky = ~np.isfinite(gt) | (gt >= SKY_DEPTH)
    assert np.mean(regrown.depth[sky] >= SKY_DEPTH) > 0.97


def test_an_unknown_outdoor_sky_mode_is_refused_by_name():
    with pytest.raises(DepthError, match="depth.prior.outdoor_sky"):
        DepthConfig(prior=PriorParams(outdoor_sky="clouds")).validate()
    with pytest.raises(DepthError, match="depth.prior.unsupported"):
        DepthConfig(prior=PriorParams(unsupported="sky")).validate()
    with pytest.raises(DepthError, match="depth.prior.room_lines_share"):
        DepthConfig(prior=PriorParams(room_lines_share=-1.0)).validate()




def test_structure_on_nothing_known_takes_its_standing_neighbours_distance():
    """Regions 0-4 in a row: 0 stands at 10 m, 1 and 2 on nothing known beside it (a palm's fronds), 3 is ground,
    4 on nothing known beside only ground and sky (a cloud piece): 1 takes 10 m, 2 its neighbour 1's, 4 nothing."""
    region_r = np.array([10.0, np.nan, np.nan, np.inf, np.nan])
    unknown = np.isnan(region_r)
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4]])
    out = outdoor_prior.unsupported_distance(region_r, unknown, pairs)
    assert out[1] == 10.0 and out[2] == 10.0 and np.isnan(out[4]) and np.isnan(out[0])
    assert np.isnan(outdoor_prior.unsupported_distance(region_r, unknown, pairs, rounds=1)[2])
    # the median of several standing neighbours
    out = outdoor_prior.unsupported_distance(np.array([4.0, 9.0, 30.0, np.nan]), np.array([0, 0, 0, 1], bool),
                                             np.array([[3, 0], [1, 3], [3, 2]]))
    assert out[3] == 9.0


def test_a_beach_parasol_on_nothing_known_is_not_placed_500_m_away():
    """The varied set's beach 2 (512 px): a parasol's canopy and palm fronds stood on nothing known at 500 m
    (AbsRel 0.69 with them there, 0.33 beside their standing neighbours)."""
    result = generate_panorama("a beach with palms, an umbrella and a boat", 2, PanoramaConfig(width=512))  # the bench prompt
    truth = result.ground_truth.depth
    beside, far = (estimate_prior_depth(result.rgb, PriorParams(unsupported=u)) for u in ("beside", "far"))
    valid = truth < SKY_DEPTH
    absrel = [float(np.mean(np.abs(p.depth - truth)[valid] / truth[valid])) for p in (beside, far)]
    assert absrel[0] < 0.8 * absrel[1], absrel


def _regions(lab: list, count: list) -> RegionStats:
    n = len(lab)
    return RegionStats(np.asarray(count, np.float64), np.asarray(count, np.float64), np.asarray(lab, np.float64), np.zeros(n),
                       np.zeros(n, np.int64), np.zeros(n, np.int64))


SKY_LAB = np.array([81.0, -2.0, -8.0])


def test_an_object_seen_partly_against_the_far_ground_takes_one_distance():
    """Three objects in one region graph (regions joined by colour; 500: a contact at the horizon):
    - a dark crown (0-3): 0 and 1 firm at 5 and 6 m, 2 and 3 far -> the crown's far part takes its firm part's
      distance (the pixel-weighted median, 6 m: region 1 holds more pixels);
    - a pale range (4-7, nearly the sky's colour, no contact of its own): 4 stands on a tree in front (8 m), 5-7 far
      -> the misplaced region goes back to the range's distance;
    - a pale house wall (8-9) of the range's colour that meets the sidewalk itself -> near, its far part follows it;
    and a dark region (10) beside the range but not of its colour keeps its distance."""
    crown, pale = [30.0, -20.0, 20.0], [86.0, 0.0, -2.0]
    lab = [crown] * 4 + [pale] * 4 + [pale] * 2 + [crown]
    count = [10, 30, 10, 10, 10, 40, 40, 40, 50, 10, 20]
    region_r = np.array([5.0, 6.0, 500.0, 500.0, 8.0, 500.0, 480.0, 500.0, 9.0, 500.0, 500.0])
    far = region_r > 50.0
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 6], [6, 7], [7, 10], [8, 9], [1, 8]])
    contact = np.zeros(11, bool)
    contact[[0, 8]] = True  # the trunk under region 0; the wall on the sidewalk
    out, cue = outdoor_prior.horizon_contacts(region_r, far, pairs, _regions(lab, count), 7.0, contact, SKY_LAB, 12.0)
    assert out[2] == out[3] == 6.0 and out[0] == 5.0 and out[1] == 6.0
    assert out[4] == 500.0 and list(out[5:8]) == [500.0, 480.0, 500.0]
    assert out[9] == 9.0 and out[8] == 9.0
    assert out[10] == 500.0
    assert cue["objects"] == 3 and cue["placed_far"] == 1 and cue["placed_near"] == 2 and 0 < cue["confidence"] <= 1
    # with nothing hazed (limit 0) the range follows its misplaced region instead: the haze decides
    out, cue = outdoor_prior.horizon_contacts(region_r, far, pairs, _regions(lab, count), 7.0, contact, SKY_LAB, 0.0)
    assert out[5] == 8.0 and cue["placed_far"] == 0


def test_a_crown_against_the_far_ground_stands_over_its_trunk():
    """The varied set's forest 3 (512 px): half the big tree's crown met the ground at the horizon and stood 500 m
    away (its pixels' AbsRel 36, the scene's 1.33); with the far-field cue the crown stands with its trunk (9.3: what
    is left is the crown's rim, mixed with the sky's colour). The prior's record says what decided it."""
    result = generate_panorama("a forest with trees, bushes and rocks", 3, PanoramaConfig(width=512))  # the bench prompt
    truth, inst = result.ground_truth.depth, result.ground_truth.instance
    tree = np.isin(inst, [o.id for o in result.description.objects if o.kind == "tree"]) & (truth < SKY_DEPTH)
    on, off = (estimate_prior_depth(result.rgb, PriorParams(horizon_contacts=c)) for c in (True, False))
    err = [float(np.mean(np.abs(p.depth - truth)[tree] / truth[tree])) for p in (on, off)]
    assert err[0] < 0.4 * err[1], err
    cue = next(c for c in on.cues if c.get("cue") == "far field")
    assert cue["objects"] > 0 and "firm part" in cue["note"]
    assert not any(c.get("cue") == "far field" for c in off.cues)


@pytest.mark.parametrize("field,value", [("firm_contact_deg", 0.0), ("horizon_sky_deg", 120.0), ("haze_delta_e", -1.0)])
def test_bad_far_field_settings_are_refused_by_name(field, value):
    with pytest.raises(DepthError, match=f"depth.prior.{field}"):
        DepthConfig(prior=PriorParams(**{field: value})).validate()
