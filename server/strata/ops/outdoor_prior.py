"""The outdoor parts of the geometric depth prior (``strata.ops.depth_prior``): the sky regrown with
its own smoothness (so a shaded wall or a snowy range of nearly its colour is not put at the sky's
distance), the sky-coloured fringe of the regions bordering it, and the ground's tilt read from its
horizon (a plane rising uphill, level downhill)."""

from __future__ import annotations

import numpy as np

from .erp import edge_latitude
from .superpixels import RegionStats, grow_regions, lab_pixels, region_components

SKY_REFERENCE_LAT_DEG = 45.0  # outdoors, the sky's own texture is read from upper regions wholly above this latitude ...
SKY_TEXTURE_FACTOR = 3.0  # ... and a region rougher than this many times its 90th percentile (RMS Lab) is structure, not sky:
SKY_TEXTURE_MIN = 1.0  # ... but never below this (a cloudless render's sky is nearly flat; walls and rock are not)
SKY_STEP_FACTOR = 4.0  # the regrown sky crosses neighbours this many times its own 90th-percentile step (CIELAB) ...
SKY_STEP_MIN = 2.0  # ... at least this, at most grow_delta_e
TILT_MIN_DEG = 1.0  # ground read as tilted by less than this stays level ...
TILT_MAX_DEG = 12.0  # ... and by more than this is not one plane (a hillside, a misread edge)
TILT_GAP_ROWS = 30  # the tilt is read in the columns whose ground's top is within 1/this of the height (6 degrees) below the sky's end ...
TILT_MIN_COLUMNS = 0.2  # ... in at least this share of the columns ...
TILT_FEW_COLUMNS = 0.1  # ... or in at least this share if the fit is tighter than TILT_FEW_RESIDUAL_DEG (less support, more agreement
TILT_FEW_RESIDUAL_DEG = 0.4  # asked: a dune's rise seen in a fifth of the columns, not a hill's flank on level ground) ...
TILT_MIN_SPREAD = 0.15  # ... whose azimuths' circular variance is at least this (an arc of ~110 degrees: over a narrower one a tilt and a raised horizon fit alike)
TILT_MAX_RESIDUAL_DEG = 1.2  # the tilted plane's horizon must fit the sky's end there to this median error


def ground_tilt(floor_top: np.ndarray, upper_end: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray | None, dict]:
    """Outdoors, the ground as a tilted plane, from its horizon: a plane rising with grade g towards the
    horizontal direction u ends at tan(latitude) = g (d_h . u) along each column's horizontal direction
    d_h -- a sinusoid in the panorama, linear in g u. Read where the sky ends (``upper_end``) in the
    columns where the ground reaches up to within a few degrees of it (the horizon's band of mixed
    regions, or the ground above the horizon uphill, between them), fitted with iterative reweighting
    so that columns where a tree or level water ends the view count less. Returns g u as (x, z), or None."""
    h, w = dirs.shape[:2]
    gap = max(2, h // TILT_GAP_ROWS)
    cols = np.flatnonzero((upper_end > 0) & (upper_end < h) & (floor_top < h) & (floor_top - upper_end <= gap))
    record: dict = {"cue": "ground tilt", "columns": round(len(cols) / w, 3)}
    if len(cols) < TILT_FEW_COLUMNS * w:
        return None, {**record, "reading": "level", "note": "the ground meets the sky in too few columns to read its tilt"}
    horiz = dirs[h // 2, cols][:, [0, 2]]
    horiz = horiz / np.linalg.norm(horiz, axis=1, keepdims=True)
    target = np.tan(edge_latitude(upper_end[cols], h))  # the sky's lower edge, between its last row and the next
    weight = np.ones(len(cols))
    for _ in range(8):
        a = horiz * weight[:, None]
        gu = np.linalg.lstsq(a, target * weight, rcond=None)[0]
        resid = np.abs(horiz @ gu - target)
        scale = max(float(np.median(resid)), np.tan(np.radians(0.1)))
        weight = 1.0 / np.maximum(1.0, resid / (1.5 * scale))  # Huber
    grade = float(np.hypot(*gu))
    grade_deg = float(np.degrees(np.arctan(grade)))
    residual_deg = float(np.degrees(np.median(resid)))
    spread = float(1.0 - np.linalg.norm(horiz.mean(axis=0)))  # circular variance of the columns' azimuths
    record.update(grade_deg=round(grade_deg, 2), azimuth_spread=round(spread, 3), uphill_deg=round(float(np.degrees(np.arctan2(gu[0], -gu[1]))), 1),
                  residual_deg=round(residual_deg, 2))
    max_residual = TILT_MAX_RESIDUAL_DEG if len(cols) >= TILT_MIN_COLUMNS * w else TILT_FEW_RESIDUAL_DEG
    if grade_deg < TILT_MIN_DEG or grade_deg > TILT_MAX_DEG or residual_deg > max_residual or spread < TILT_MIN_SPREAD:
        why = "nearly level" if grade_deg < TILT_MIN_DEG else \
            f"the fit is poor for {len(cols) / w:.0%} of the columns" if residual_deg > max_residual else \
            "too steep for one plane" if grade_deg > TILT_MAX_DEG else "its columns span too narrow an arc to tell a tilt from a raised horizon"
        return None, {**record, "reading": "level", "note": f"the ground's horizon reads a {grade_deg:.1f} degree tilt: {why}"}
    return gu, {**record, "reading": "tilted"}


def ground_depth(dirs: np.ndarray, cam_h: float, tilt: np.ndarray | None, max_distance: float) -> np.ndarray:
    """[H, W] metres along each ray to the ground ``cam_h`` below the camera: a plane rising by ``tilt``
    (g u, as x and z) uphill when it is tilted, level downhill; ``max_distance`` where the ray meets neither."""
    gx, gz = (0.0, 0.0) if tilt is None else (float(tilt[0]), float(tilt[1]))
    # the ray's fall against the plane's rise; downhill the plane never drops below level: a local slope
    # over a level world (a beach running down to the sea, a field falling away to the plain beyond)
    down = np.minimum(dirs[..., 1] - gx * dirs[..., 0] - gz * dirs[..., 2], dirs[..., 1])
    with np.errstate(divide="ignore"):
        t = np.where(down < -1e-6, cam_h / -down, np.inf)
    return np.minimum(t, max_distance)


def sky_fringe(rgb: np.ndarray, labels: np.ndarray, stats: RegionStats, pairs: np.ndarray, sky: np.ndarray,
                candidate: np.ndarray, step: float) -> np.ndarray:
    """[H, W] pixels of regions bordering the sky that are the sky's colour: a region straddling a palm's
    fronds or a roof line and the sky behind is structure as a whole, but its sky pixels placed at the
    structure's distance would hang round it as a halo. A pixel is sky if it lies above the horizon
    within ``step`` (the sky's own step between neighbours, CIELAB) of its region's sky neighbours' colour."""
    n = len(stats.count)
    a, b = pairs[:, 0], pairs[:, 1]
    ref = np.zeros((n, 3))
    cnt = np.zeros(n)
    for x, y in ((a, b), (b, a)):
        m = candidate[x] & sky[y]
        np.add.at(ref, x[m], stats.lab[y[m]])
        np.add.at(cnt, x[m], 1.0)
    near = cnt > 0
    if not near.any():
        return np.zeros(labels.shape, bool)
    ref[near] /= cnt[near, None]
    lab = lab_pixels(rgb)
    h = labels.shape[0]
    above = (np.arange(h) < h // 2)[:, None]
    px = near[labels] & above
    return px & (np.linalg.norm(lab - ref[labels], axis=-1) < step)


def prune_sky(upper: np.ndarray, labels: np.ndarray, stats: RegionStats, pairs: np.ndarray, h: int,
               delta_e: float) -> tuple[np.ndarray, dict]:
    """Outdoors, the sky regrown from the zenith with the sky's own smoothness: a shaded house wall or a
    snowy range of nearly the sky's colour joins the sky grown with a room's tolerances (a chain of
    neighbours each within ``delta_e``), and at the sky's distance it is off by a factor of 100 (a wall
    12 m away) or 2-3 (a range 600 m away). The sky's texture and its step between neighbouring regions
    are measured near the zenith, so a cloudy or noisy sky keeps its own (higher) limits. Returns the
    pruned upper regions (a subset of ``upper``) and a record of what was taken out: only what touches
    something outside the first sky (a wall, a range, a tree) -- what the sky encloses stays sky."""
    reference = upper & (stats.row_max < h * (0.5 - SKY_REFERENCE_LAT_DEG / 180.0))
    if not reference.any():
        return upper, {"pruned_regions": 0, "note": "no sky region near the zenith to measure the sky's texture on"}
    texture = max(SKY_TEXTURE_MIN, SKY_TEXTURE_FACTOR * float(np.percentile(stats.lab_std[reference], 90)))
    inside = reference[pairs[:, 0]] & reference[pairs[:, 1]]
    steps = np.linalg.norm(stats.lab[pairs[inside, 0]] - stats.lab[pairs[inside, 1]], axis=1)
    step = min(delta_e, max(SKY_STEP_MIN, SKY_STEP_FACTOR * float(np.percentile(steps, 90)))) if len(steps) else delta_e
    seeds = reference & (stats.lab_std <= texture)
    kept = grow_regions(seeds, pairs, stats, upper, step, texture)
    taken = upper & ~kept
    # structure stands on something: what the regrown sky left out but encloses (a cloud, the sun's disc)
    # touches nothing outside the first sky, and stays sky
    n = len(upper)
    comp = region_components(pairs, taken[pairs[:, 0]] & taken[pairs[:, 1]], n)
    a, b = pairs[:, 0], pairs[:, 1]
    grounded = np.zeros(n, bool)
    grounded[comp[a[taken[a] & ~upper[b]]]] = True
    grounded[comp[b[taken[b] & ~upper[a]]]] = True
    taken &= grounded[comp]
    kept = upper & ~taken
    share = float(stats.weight[taken].sum() / max(stats.weight[upper].sum(), 1e-9))
    return kept, {"pruned_regions": int(taken.sum()), "texture_limit": round(texture, 2), "step_limit": round(step, 2),
                  "pruned_share": round(share, 4)}


def flat_ground(other: np.ndarray,  # [n] bool, regions of neither surface (standing structure so far)
                labels: np.ndarray,  # [H, W] int superpixels
                pairs: np.ndarray,  # [P, 2] adjacent regions
                stats: RegionStats,
                centre_lat: np.ndarray,  # [n] radians, each region's mean row
                delta_e: float,  # CIELAB step that keeps one surface together
                below_deg: float,  # degrees: the surface lies wholly below the horizon by this much ...
                min_arc_deg: float,  # ... spans at least this much azimuth ...
                aspect: float,  # ... and is this many times wider (in angle) than tall
                ) -> np.ndarray:  # [n] bool
    """Regions of flat, wide surfaces below the horizon (water, paths, sidewalks): ground, not structure."""
    h, w = labels.shape
    n = len(stats.count)
    low = other & (stats.row_min >= h // 2 - 1) & (centre_lat < -np.radians(below_deg))
    similar = np.linalg.norm(stats.lab[pairs[:, 0]] - stats.lab[pairs[:, 1]], axis=1) < delta_e
    comp = region_components(pairs, low[pairs[:, 0]] & low[pairs[:, 1]] & similar, n)
    out = np.zeros(n, bool)
    for g in np.unique(comp[low]):
        regs = np.flatnonzero(low & (comp == g))
        mask = np.isin(labels, regs)
        cols_covered = mask.any(axis=0).sum() / w * 2 * np.pi
        rows = np.flatnonzero(mask.any(axis=1))
        rows_covered = (rows.max() - rows.min() + 1) / h * np.pi
        if cols_covered > np.radians(min_arc_deg) and cols_covered > aspect * rows_covered:
            out[regs] = True
    return out


def unsupported_distance(region_r: np.ndarray,  # [n] horizontal metres of standing regions (NaN: on nothing known, inf: ground)
                         unknown: np.ndarray,  # [n] bool, structure standing on nothing known
                         pairs: np.ndarray,  # [P, 2] adjacent regions
                         rounds: int = 2,
                         ) -> np.ndarray:  # [n] horizontal metres for the ``unknown`` regions (NaN: still nothing known)
    """Outdoors, structure that meets neither the ground nor anything below it that stands takes the distance of a
    neighbour beside it that stands (the median of them; a palm's fronds beside the one over its trunk, a parasol's
    canopy beside its pole), ``rounds`` times over: beside it, not at the 500 m of things standing on nothing."""
    r = np.where(unknown, np.nan, region_r)
    out = np.full(len(region_r), np.nan)
    todo = unknown.copy()
    a, b = np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])
    for _ in range(rounds):
        known = todo[a] & np.isfinite(r[b])
        if not known.any():
            break
        order = np.lexsort((r[b][known], a[known]))
        ra, rb = a[known][order], r[b][known][order]
        starts = np.flatnonzero(np.r_[True, ra[1:] != ra[:-1]])
        regs = ra[starts]
        out[regs] = rb[starts + np.diff(np.r_[starts, len(ra)]) // 2]  # each region's median standing neighbour
        r[regs] = out[regs]
        todo[regs] = False
    return out


def horizon_contacts(region_r: np.ndarray,  # [n] horizontal metres of standing regions (NaN: on nothing known)
                     far: np.ndarray,  # [n] bool, standing regions placed from contacts near the horizon (or on such)
                     pairs: np.ndarray,  # [P, 2] adjacent regions
                     stats: RegionStats,
                     delta_e: float,  # CIELAB step between neighbours that keeps one object together
                     contact: np.ndarray,  # [n] bool, regions meeting the ground themselves well below the horizon
                     sky_lab: np.ndarray,  # [3] CIELAB of the sky just above the horizon
                     haze_delta_e: float,  # an object within this of the sky's colour is hazed
                     ) -> tuple[np.ndarray, dict]:  # [n] horizontal metres, one distance per object seen at both; the cue
    """Outdoors, one object of one colour (standing regions joined by neighbours within ``delta_e``) placed
    partly far, partly firm: a standing region whose bottom meets the ground only near the horizon (a tree's
    crown or a parasol's edge against the far ground) reads that edge as a contact 500 m away, though it is as
    likely an occlusion and a contact there is barely measurable (half a row moves it from 200 m to infinity);
    and a far range's regions above a tree in front of it stand on the tree, a few metres away. Which part is
    right is told by the haze (aerial perspective, the cue a painter uses): an object of nearly the sky's
    colour at the horizon (within ``haze_delta_e``) that nowhere meets the ground itself well below the horizon
    is far -- its firm part takes the far part's distance; any other object (a dark crown, a house wall on the
    sidewalk however pale) is near -- its far part takes the firm part's. Each by its part's pixel-weighted
    median distance. The cue's confidence: how clear of ``haze_delta_e`` the decided objects' colours lie (mean of
    |distance - limit| / limit, at most 1)."""
    n = len(region_r)
    a, b = pairs[:, 0], pairs[:, 1]
    standing = np.isfinite(region_r)
    similar = np.linalg.norm(stats.lab[a] - stats.lab[b], axis=1) < delta_e
    comp = region_components(pairs, standing[a] & standing[b] & similar, n)
    far, firm = far & standing, ~far & standing
    weight = np.maximum(np.bincount(comp, weights=stats.count, minlength=n), 1)
    comp_lab = np.stack([np.bincount(comp, weights=stats.lab[:, i] * stats.count, minlength=n) for i in range(3)], 1) / weight[:, None]
    hazed = np.linalg.norm(comp_lab - sky_lab, axis=1) < haze_delta_e
    grounded = np.zeros(n, bool)
    grounded[comp[contact & firm]] = True
    out = region_r.copy()
    both = np.intersect1d(comp[far], comp[firm])
    for c in both:
        follow, lead = (firm, far) if hazed[c] and not grounded[c] else (far, firm)
        members = np.flatnonzero(lead & (comp == c))
        order = np.argsort(region_r[members])
        cum = np.cumsum(stats.count[members][order])
        out[follow & (comp == c)] = region_r[members][order][np.searchsorted(cum, 0.5 * cum[-1])]
    n_far = int(np.sum(hazed[both] & ~grounded[both]))
    margin = np.abs(np.linalg.norm(comp_lab[both] - sky_lab, axis=1) - haze_delta_e) / max(haze_delta_e, 1e-9)
    moved = (out != region_r) & standing
    record = {"cue": "far field", "objects": int(len(both)), "placed_far": n_far, "placed_near": int(len(both)) - n_far,
              "moved_share": round(float(stats.count[moved].sum() / max(stats.count.sum(), 1)), 4),
              "confidence": round(float(np.mean(np.minimum(margin, 1.0))), 2) if len(both) else None,
              "note": f"{len(both) - n_far} objects seen partly against the far ground take their firm part's distance, {n_far} hazed "
                      f"ones (their colour within {haze_delta_e:g} of the sky's at the horizon, meeting the ground nowhere) the far "
                      f"part's" if len(both) else "no object of one colour stands both near and at the horizon"}
    return out, record


def outdoor_distances(region_r: np.ndarray,  # [n] horizontal metres of standing regions from their contacts (NaN: on nothing known)
                      other: np.ndarray,  # [n] bool, regions of neither surface
                      labels: np.ndarray,  # [H, W] int superpixels
                      floor_top: np.ndarray,  # [W] first row of the ground in each column (H: none)
                      pairs: np.ndarray,  # [P, 2] adjacent regions
                      stats: RegionStats,
                      centre_lat: np.ndarray,  # [n] radians, each region's mean row
                      cam_h: float,  # metres above the ground
                      params,  # depth_prior.PriorParams
                      ) -> tuple[np.ndarray, dict | None]:  # [n] horizontal metres (inf: ground, NaN: on nothing known); the far-field cue
    """Outdoors, the standing regions' distances refined: an object seen partly against the far ground takes one
    distance (``horizon_contacts``), flat wide surfaces below the horizon are ground (``flat_ground``), what stands
    on nothing known takes a standing neighbour's distance (``unsupported_distance``)."""
    h, w = labels.shape
    region_r, record = region_r.copy(), None
    if params.horizon_contacts:
        firm_deg = np.radians(params.firm_contact_deg)
        far = region_r > cam_h / np.tan(firm_deg)
        cols = np.flatnonzero((floor_top > 0) & (floor_top < h) & (edge_latitude(floor_top, h) < -firm_deg))
        contact = np.zeros(len(region_r), bool)
        contact[labels[floor_top[cols] - 1, cols]] = True
        sky = ~other & (centre_lat > 0) & (centre_lat < np.radians(params.horizon_sky_deg))
        sky_lab = np.median(stats.lab[sky], axis=0) if sky.any() else np.full(3, np.inf)
        region_r, record = horizon_contacts(region_r, far, pairs, stats, params.grow_delta_e, contact, sky_lab, params.haze_delta_e)
    region_r[flat_ground(other, labels, pairs, stats, centre_lat, params.grow_delta_e, params.ground_below_deg,
                         params.ground_min_arc_deg, params.ground_aspect)] = np.inf  # marker: ground
    if params.unsupported == "beside":
        unknown = other & np.isnan(region_r)
        region_r = np.where(unknown, unsupported_distance(region_r, unknown, pairs), region_r)
    return region_r, record
