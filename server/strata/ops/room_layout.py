"""A room's layout from where its floor and ceiling meet the walls, in a panorama with no depth.

Per column of the equirectangular image the depth prior finds the latitude where the floor ends
(the floor-wall contact, or whatever stands on the floor in front of the wall) and where the ceiling
ends. From those alone, up to the one unknown scale, this module reads:

- the **walls** as a polygon of any number of corners at any angles: candidate wall lines are the
  peaks of a Hough transform of the floor contacts seen from above (taken one at a time, each
  removing its inliers), and every column is given the wall it sees by dynamic programming around
  the panorama -- a wall may not stand in front of floor or ceiling edge that was seen (those costs
  are not truncated), while contacts in front of a wall (furniture hiding the floor line) cost a
  bounded amount; label changes cost more where they open a depth jump;
- the **ceiling** as one flat plane, one sloped plane or two planes meeting at a ridge (the lower
  envelope), fitted to the ceiling-wall edge lifted onto those walls; the simplest model that
  explains the edge is kept;
- the **camera height**: with the walls and the ceiling edge in units of the camera height, the
  ceiling stands k camera heights above the camera, so a room ``room_height`` tall puts the camera at
  room_height / (1 + k). The wall-height prior (a flat ceiling's height, or the eaves of a sloped or
  vaulted one) is the assumption; the ratio is measured. A cue too
  weak to trust falls back to the default height, and says so.

Everything is in the camera frame (RUB, metres once the height is known): +x right, +y up, -z forward
at the panorama's centre column.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .erp import column_directions
from .room_edges import ceiling_from_floor_line, ceiling_tangents

LINE_TOLERANCE = 0.03  # camera heights: contacts this close to a wall line support it (5 cm at 1.6 m)
MAX_LINES = 14
PLAUSIBLE = (0.8, 3.0)  # metres: a measured indoor camera height outside this is a misread room, not a capture
FLOOR_BEYOND_CAP = 20.0  # the most a column's seen floor beyond its wall costs (wall_costs)
CEILING_NEARER_CAP = 30.0  # the most a ceiling edge nearer than the column's wall costs, against a fitted ceiling: more than the floor's
CONTACT_MIN_DEG = 0.3  # a floor edge nearer the horizon than this is too far to place anything on
MIN_WALL = 0.5  # metres: no wall line stands nearer the camera than this (nothing one photographs does)
CEILING_CAP = 0.05  # of the ceiling's height: a ceiling edge point farther than this from a ceiling model counts as this far (fit_ceiling)
RIDGE_GAIN = 0.92  # a ridge is kept where its truncated residual is under this share of the simpler model's (flat rooms' ridges scored 1.05-2.5 of flat, vaulted rooms' 0.44-0.91 on the varied set)
RIDGE_OVER_SLOPE = 0.8  # ... and under this share of the best sloped plane's (searched, not fitted from a flat start)
SLOPE_GAIN = RIDGE_GAIN  # one sloped plane is kept where its truncated residual is under this share of flat's (a ridge's margin: the simpler model needs no more)
RIDGE_POINTS = 512  # the ridge search reads at most about this many of the ceiling edge's points
MIN_ROOM = 0.9  # metres: a room whose walls stand a median nearer than this is a misread (floor and ceiling read as small caps round the poles), not a room one stands in


@dataclass
class RoomLayout:
    wall_r: np.ndarray  # [W] horizontal distance from the camera to the wall each column sees, metres
    wall_id: np.ndarray  # [W] int16 which wall line (index into ``lines``)
    lines: np.ndarray  # [L, 3] wall lines (nx, nz, rho): the wall's points p (x, z) satisfy p . n = rho > 0, metres
    ceiling: np.ndarray  # [P, 3] planes y = a + b x + c z in metres (camera frame); the ceiling is their lower envelope
    ceiling_kind: str  # "flat" | "sloped" | "vaulted"
    camera_height: float  # metres
    cues: list[dict] = field(default_factory=list)  # what was measured, how sure, what decided
    plausible: bool = True  # False: the floor-ceiling cue measured a camera height no capture has, or the walls stand at the camera (a misread room)
    misread_size: bool = False  # the walls stand a median nearer than MIN_ROOM: the floor and ceiling edges were misread, the walls are not to be used

    def describe(self) -> dict:
        return {"walls": int(len(np.unique(self.wall_id))), "ceiling": self.ceiling_kind,
                "camera_height": round(float(self.camera_height), 3),
                "lines": np.round(self.lines, 4).tolist(), "ceiling_planes": np.round(self.ceiling, 4).tolist(), "cues": self.cues}


def candidate_lines(points: np.ndarray, tolerance: float = LINE_TOLERANCE, max_lines: int = MAX_LINES,
                    min_share: float = 0.02) -> np.ndarray:
    """Wall lines (nx, nz, rho) through the floor contacts ``points`` [N, 2] seen from above: the
    strongest Hough peak, refined by total least squares on its inliers, then the next without them."""
    angles = np.radians(np.arange(0.0, 180.0, 0.5))
    normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # [A, 2]
    need = max(8, int(min_share * len(points)))
    lines: list[np.ndarray] = []
    remaining = points
    for _ in range(max_lines):
        if len(remaining) < need:
            break
        rho = remaining @ normals.T  # [N, A]
        lo = rho.min()
        bins = np.floor((rho - lo) / tolerance).astype(np.int64)
        n_bins = int(bins.max()) + 2
        idx = bins + n_bins * np.arange(len(angles))[None, :]
        hist = np.bincount(idx.ravel(), minlength=n_bins * len(angles)).reshape(len(angles), n_bins)
        hist = hist[:, :-1] + hist[:, 1:]  # a line between two bins keeps its full count
        a, b = np.unravel_index(int(np.argmax(hist)), hist.shape)
        if hist[a, b] < need:
            break
        centre = lo + (b + 1) * tolerance
        inliers = remaining[np.abs(rho[:, a] - centre) <= tolerance]
        for _ in range(2):  # total least squares, then re-collect inliers around the refined line
            mean = inliers.mean(axis=0)
            _, _, vt = np.linalg.svd(inliers - mean, full_matrices=False)
            n = vt[-1]
            r = float(mean @ n)
            if r < 0:
                n, r = -n, -r
            near = np.abs(points @ n - r) <= tolerance
            if near.sum() >= 2:
                inliers = points[near]
        if r > 1e-3:
            lines.append(np.array([n[0], n[1], r]))
        remaining = remaining[np.abs(remaining @ n - r) > 1.5 * tolerance]
    return np.array(lines).reshape(-1, 3)


def line_distances(lines: np.ndarray, width: int) -> np.ndarray:
    """[W, L] horizontal distance along each column's direction to each line (inf: behind / parallel)."""
    d = column_directions(width)
    cos = d @ lines[:, :2].T
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(cos > 1e-3, lines[None, :, 2] / cos, np.inf)


def envelope_height(planes: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Height of the ceiling (the planes' lower envelope) above (x, z)."""
    return np.min([a + b * x + c * z for a, b, c in planes], axis=0)


def edge_distance(planes: np.ndarray, ceiling_tan: np.ndarray, width: int) -> np.ndarray:
    """[W] horizontal distance at which each column's ceiling edge meets the ceiling planes (NaN: none)."""
    d = column_directions(width)
    best = np.full(width, np.inf)
    for a, b, c in planes:
        den = ceiling_tan - b * d[:, 0] - c * d[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            best = np.minimum(best, np.where(den > 1e-6, a / den, np.inf))
    return np.where(np.isfinite(best) & np.isfinite(ceiling_tan), best, np.nan)


def wall_costs(distances: np.ndarray, floor_r: np.ndarray, ceiling_tan: np.ndarray, planes: np.ndarray,
               sigma: float = 0.04, sigma_ceiling: float = 0.1, occluded_cost: float = 3.0, switch_cost: float = 6.0,
               jump_cost: float = 3.0, ceiling_nearer_cap: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """The labelling costs of assign_walls: unary [W, L] (column c on line l) and pairwise [W, L, L]
    ([c, to, from]: column c on line ``to`` after column c - 1 on line ``from``; row 0 unused).

    A wall standing in front of floor that was seen, or so near that the ceiling edge it implies
    falls below the ceiling, costs without bound (up to a cap for outliers); floor contacts in front
    of a wall (furniture) cost a bounded amount. Where the two disagree -- floor seen beyond the wall
    the ceiling edge puts near -- the ceiling wins: a doorway is a hole in a wall that still meets the
    ceiling, and a floor grown up a wall of its colour is the commoner misreading than a soffit.
    Switching walls costs ``switch_cost`` plus more for a depth jump (an occluding corner)."""
    w, n = distances.shape
    finite = np.isfinite(distances)
    safe = np.where(finite, distances, 1e9)
    log_d = np.log(safe)
    unary = np.zeros((w, n))
    have = np.isfinite(floor_r)
    e = np.log(np.where(have, floor_r, 1.0))[:, None] - log_d  # > 0: floor seen beyond the wall
    cost_floor = np.where(e > 0, np.minimum((e / sigma) ** 2, FLOOR_BEYOND_CAP), np.minimum((e / sigma) ** 2, occluded_cost))
    unary += np.where(have[:, None], cost_floor, 0.0)
    have_c = np.isfinite(ceiling_tan)
    if have_c.any() and len(planes):
        d = column_directions(w)
        implied = safe * np.where(have_c, ceiling_tan, 0.0)[:, None]  # the ceiling edge's height if it were on this wall
        model = envelope_height(planes, safe * d[:, :1], safe * d[:, 1:])
        with np.errstate(divide="ignore", invalid="ignore"):
            e_c = np.log(np.maximum(implied, 1e-9) / np.maximum(model, 1e-3))
        cost_c = np.where(e_c < 0, np.minimum((e_c / sigma_ceiling) ** 2, 3 * occluded_cost),
                          np.minimum((e_c / sigma_ceiling) ** 2, ceiling_nearer_cap))
        unary += np.where(have_c[:, None] & finite, cost_c, 0.0)
    unary[~finite] = 1e6
    jump = np.minimum(np.abs(log_d[:, :, None] - log_d[:, None, :]) / 0.05, 10.0)  # [c, to, from]
    pair = switch_cost + jump_cost * jump
    pair[:, np.arange(n), np.arange(n)] = 0.0
    return unary, pair


def assign_walls(distances: np.ndarray, floor_r: np.ndarray, ceiling_tan: np.ndarray, planes: np.ndarray,
                 ceiling_nearer_cap: float = 3.0) -> np.ndarray:
    """[W] the wall line each column sees: the minimum-cost labelling of wall_costs, by dynamic
    programming along the columns (Viterbi). distances [W, L] to each candidate line; floor_r [W]
    observed floor-contact distance (NaN: none); ceiling_tan [W] tan(latitude) of the ceiling edge
    (NaN: none); planes the ceiling model so far."""
    unary, pair = wall_costs(distances, floor_r, ceiling_tan, planes, ceiling_nearer_cap=ceiling_nearer_cap)
    w, n = unary.shape
    back = np.zeros((w, n), np.int32)
    total = unary[0].copy()
    for c in range(1, w):
        trans = total[None, :] + pair[c]
        back[c] = np.argmin(trans, axis=1)
        total = trans[np.arange(n), back[c]] + unary[c]
    labels = np.zeros(w, np.int32)
    labels[-1] = int(np.argmin(total))
    for c in range(w - 1, 0, -1):
        labels[c - 1] = back[c, labels[c]]
    return labels


def _heights(u: np.ndarray, cap: float) -> tuple[np.ndarray, np.ndarray]:
    """For each model along the last axis of ``u`` (the edge heights less the model's shape): its height a,
    from the points that agree with it, and its mean truncated cost. -> (score, a)."""
    a = np.median(u, axis=-1)
    for _ in range(2):  # the height from the points within cap of it
        near = np.abs(u - a[..., None]) < cap
        count = near.sum(-1)
        a = np.where(count > 0, np.sum(np.where(near, u, 0.0), -1) / np.maximum(count, 1), a)
    return np.mean(np.minimum(np.abs(u - a[..., None]), cap), axis=-1), a


def _ridge_scores(points: np.ndarray, angles: np.ndarray, offsets: np.ndarray, slopes: np.ndarray, cap: float):
    """Ridges y = a - g |n . p - o| over a grid (``angles`` [A] of n, ``offsets`` [A, O], ``slopes`` [G]): each one's
    height and cost (_heights). -> (score, a) [A, O, G]."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    score = np.empty((len(angles), offsets.shape[1], len(slopes)))
    height = np.empty_like(score)
    for i, angle in enumerate(angles):  # one direction at a time: [O, G, N] stays small
        s = np.cos(angle) * x + np.sin(angle) * z
        score[i], height[i] = _heights(y + slopes[None, :, None] * np.abs(s[None, None, :] - offsets[i][:, None, None]), cap)
    return score, height


def _plane_search(points: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
    """The best single sloped plane y = a + g n . p through the ceiling edge ``points`` [N, 3] by the same
    truncated cost as the ridge (a coarse search over the slope's direction and pitch, then a fine one): a
    least-squares fit from a flat start settles between the plane and whatever the edge's outliers say (the
    procedural bedroom's 13 degree ceiling read 10.4 and lost to flat). -> (plane [3], score)."""
    points = points[:: max(1, len(points) // RIDGE_POINTS)]
    x, y, z = points[:, 0], points[:, 1], points[:, 2]

    def grid(angles: np.ndarray, slopes: np.ndarray):
        s = np.cos(angles)[:, None] * x[None, :] + np.sin(angles)[:, None] * z[None, :]  # [A, N]
        score, a = _heights(y[None, None, :] - slopes[None, :, None] * s[:, None, :], cap)
        i, k = np.unravel_index(int(np.argmin(score)), score.shape)
        return angles[i], slopes[k], a[i, k], float(score[i, k])

    angle, g, _, _ = grid(np.radians(np.arange(0.0, 360.0, 5.0)), np.tan(np.radians(np.arange(2.0, 42.0, 2.0))))
    angle, g, a, score = grid(angle + np.radians(np.arange(-4.0, 4.01, 0.5)),
                              np.tan(np.clip(np.arctan(g) + np.radians(np.arange(-2.0, 2.01, 0.25)), np.radians(1.0), np.radians(44.0))))
    return np.array([a, g * np.cos(angle), g * np.sin(angle)]), score


def _ridge_search(points: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
    """The best ridge y = a - g |n . p - o| (two planes meeting at a ridge, their lower envelope) through the
    ceiling edge ``points`` [N, 3]: a coarse search over the ridge's direction, offset and pitch scored with
    a wide truncation, then a fine one round its best with ``cap``. A robust fit from a flat start cannot
    find a vault whose eaves hold most of the edge (a camera near a long wall, an L-shaped room): the eaves
    fit any pitch and the gables' rising edge reads as outliers. -> (planes [2, 3], score)."""
    points = points[:: max(1, len(points) // RIDGE_POINTS)]  # the search on a share of the edge; the refinement sees it all
    x, z = points[:, 0], points[:, 2]
    angles = np.radians(np.arange(0.0, 180.0, 5.0))
    s = np.cos(angles)[:, None] * x[None, :] + np.sin(angles)[:, None] * z[None, :]
    lo, hi = np.quantile(s, 0.05, axis=1), np.quantile(s, 0.95, axis=1)
    offsets = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, 25)[None, :]
    slopes = np.tan(np.radians(np.arange(6.0, 42.0, 3.0)))
    score, _ = _ridge_scores(points, angles, offsets, slopes, 3 * cap)
    i, j, k = np.unravel_index(int(np.argmin(score)), score.shape)
    step = (hi[i] - lo[i]) / 24
    fine_angles = angles[i] + np.radians(np.arange(-4.0, 4.01, 0.5))
    fine_offsets = np.broadcast_to(offsets[i, j] + step * np.linspace(-1.5, 1.5, 31), (len(fine_angles), 31))
    fine_slopes = np.tan(np.clip(np.arctan(slopes[k]) + np.radians(np.arange(-3.0, 3.01, 0.5)), np.radians(3.0), np.radians(44.0)))
    score, a = _ridge_scores(points, fine_angles, fine_offsets, fine_slopes, cap)
    i, j, k = np.unravel_index(int(np.argmin(score)), score.shape)
    n = np.array([np.cos(fine_angles[i]), np.sin(fine_angles[i])])
    o, g, top = fine_offsets[i, j], fine_slopes[k], a[i, j, k]
    return np.array([[top - g * o, g * n[0], g * n[1]], [top + g * o, -g * n[0], -g * n[1]]]), float(score[i, j, k])


def fit_ceiling(points: np.ndarray) -> tuple[np.ndarray, str, float]:
    """Ceiling planes y = a + b x + c z through the ceiling edge ``points`` [N, 3] (x, y, z): flat,
    one sloped plane or a ridge of two (lower envelope), the simplest that explains them. The plane and
    the ridge are each found by search under one cost, the mean residual truncated at CEILING_CAP of the
    ceiling's height (the share of the edge a model explains counts, not only its majority: a vault's
    gables are a minority of the edge), and a model is kept only where it beats every simpler one: a
    plane flat, a ridge flat and the best plane (a sloped ceiling under walls read too near fits a ridge
    better than flat, never better than its own plane). A ridge is a vault only where its two halves
    fall away from it. -> (planes [P, 3], kind, median absolute residual)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    design = np.stack([np.ones_like(x), x, z], axis=1)
    cap = CEILING_CAP * max(float(np.median(y)), 1e-3)

    def score(pred: np.ndarray) -> float:
        return float(np.mean(np.minimum(np.abs(y - pred), cap)))

    def plane(mask: np.ndarray, beta: np.ndarray) -> np.ndarray:
        for _ in range(6):  # iteratively reweighted least squares (Huber) on the points a model holds
            r = y - design @ beta
            scale = max(1.4826 * np.median(np.abs(r[mask])), 1e-3)
            wts = np.where(mask, 1.0 / np.maximum(1.0, np.abs(r) / (1.5 * scale)), 0.0)
            a = design * wts[:, None]
            beta = np.linalg.lstsq(a.T @ design + 1e-6 * np.eye(3), a.T @ y, rcond=None)[0]
        return beta

    def refine(planes: np.ndarray, s: float) -> tuple[np.ndarray, float]:
        for _ in range(3):  # each plane refined on the points the envelope gives it, while that explains more
            pred = planes @ design.T
            side, near = np.argmin(pred, axis=0), np.abs(y - pred.min(axis=0)) < cap
            if any((near & (side == i)).sum() < 12 for i in range(len(planes))):
                break
            refined = np.stack([plane(near & (side == i), p) for i, p in enumerate(planes)])
            s_refined = score(np.min(refined @ design.T, axis=0))
            if s_refined >= s:
                break
            planes, s = refined, s_refined
        return planes, s

    def mad(pred: np.ndarray) -> float:
        return float(np.median(np.abs(y - pred)))

    flat = np.array([[np.median(y), 0.0, 0.0]])
    s0 = score(flat[0, 0] + 0 * y)
    best = (flat, "flat", s0)
    if len(points) < 24:
        return best[0], best[1], mad(flat[0, 0] + 0 * y)
    searched, _ = _plane_search(points, cap)
    one, s1 = refine(searched[None], score(design @ searched))
    tilt = np.degrees(np.arctan(np.hypot(one[0, 1], one[0, 2])))
    sloped = 2.0 < tilt < 40.0  # a plane a ceiling can be
    if sloped and s1 < SLOPE_GAIN * s0 and mad(flat[0, 0] + 0 * y) > 0.01:  # (not where flat holds the edge's majority within 1 %)
        best = (one, "sloped", s1)
    planes, s2 = refine(*_ridge_search(points, cap))
    tilts = np.degrees(np.arctan(np.hypot(planes[:, 1], planes[:, 2])))
    falls_away = float(planes[0, 1:] @ planes[1, 1:]) < 0  # the halves' gradients opposed: a ridge; alike: one slope with a kink
    if (s2 < RIDGE_GAIN * s0 and (not sloped or s2 < RIDGE_OVER_SLOPE * s1) and falls_away
            and np.all(tilts < 45.0) and np.all(tilts > 5.0)):
        best = (planes, "vaulted", s2)
    pred = np.min([design @ p for p in best[0]], axis=0)
    return best[0], best[1], mad(pred)


def ceiling_distance(planes: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Distance along unit ``directions`` [..., 3] from the camera to the lower envelope of the planes."""
    out = np.full(directions.shape[:-1], np.inf)
    dx, dy, dz = directions[..., 0], directions[..., 1], directions[..., 2]
    for a, b, c in planes:
        den = dy - b * dx - c * dz
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where((den > 1e-6) & (a > 0), a / den, np.inf)
        out = np.minimum(out, t)
    return out


def estimate_room(floor_lat: np.ndarray, ceiling_lat: np.ndarray, *, room_height: float, default_height: float,
                  given_height: float | None = None, max_room: float = 30.0, box_lines: np.ndarray | None = None,
                  edges: np.ndarray | None = None, default_source: str | None = None) -> RoomLayout | None:
    """The room around the camera from the per-column floor and ceiling edge latitudes (radians; the
    floor's negative, NaN where that column has none). Distances first in camera heights, then metres.
    None when too few floor contacts are seen to place walls."""
    w = len(floor_lat)
    with np.errstate(divide="ignore", invalid="ignore"):
        floor_r = np.where(floor_lat < -np.radians(CONTACT_MIN_DEG), 1.0 / np.tan(-floor_lat), np.nan)  # camera heights
    floor_r = np.where(floor_r < max_room / default_height, floor_r, np.nan)
    dirs = column_directions(w)
    seen = np.isfinite(floor_r)
    lines = candidate_lines(floor_r[seen, None] * dirs[seen]) if seen.mean() >= 0.3 else np.zeros((0, 3))
    if box_lines is not None and len(box_lines) and seen.mean() >= 0.3:
        lines = np.concatenate([lines, box_lines])
    ceiling_tan = ceiling_tangents(ceiling_lat)
    good = np.isfinite(ceiling_tan)
    # the first pass places walls from the floor line (a flat ceiling k camera heights up, when the image's
    # edges say k) or else from the floor region alone; the ceiling fitted on them then joins the second
    planes = np.zeros((0, 3))
    if edges is not None:
        searched, _, searched_confidence = ceiling_from_floor_line(edges, ceiling_lat)
        if searched is not None and searched_confidence >= 0.3:
            planes = searched
    if len(planes) == 0 and len(lines) < 3:
        return None  # neither the floor region nor the floor line places walls
    kind, residual = "flat", 0.0
    passes = []
    for step in range(2):  # walls, then the ceiling on them, then walls again with the ceiling edge's own lines
        if len(planes):
            reach = edge_distance(planes, ceiling_tan, w)
            ok = np.isfinite(reach) & (reach < max_room / default_height)
            if ok.sum() >= 16:
                lines = np.concatenate([lines, candidate_lines(reach[ok, None] * dirs[ok])])
        # no wall farther than a room can be, nor, once the ceiling has placed walls, at the camera (floor contacts
        # cut short by a carpet's pattern; the first pass keeps them, its ceiling is fitted on whatever walls it has)
        lines = lines[(lines[:, 2] <= max_room / default_height) & ((step == 0) | (lines[:, 2] * default_height >= MIN_WALL))]
        if len(lines) < 3:
            return None
        # nor, along a column grazing a wall line, farther than that
        dist = np.minimum(line_distances(lines, w), max_room / default_height)
        # a ceiling edge nearer than the wall outweighs the floor only once the ceiling is fitted (the
        # first pass's flat one would pull the walls in under the high side of a sloped ceiling)
        labels = assign_walls(dist, floor_r, ceiling_tan, planes, CEILING_NEARER_CAP if step else 3.0)
        wall_r = dist[np.arange(w), labels]
        if not np.all(np.isfinite(wall_r)):
            return None
        edge = np.stack([wall_r * dirs[:, 0], wall_r * ceiling_tan, wall_r * dirs[:, 1]], axis=1)[good]
        if len(edge) < max(16, w // 10):
            break
        planes, kind, residual = fit_ceiling(edge)
        relative = residual / max(float(np.median(edge[:, 1])), 1e-3)
        passes.append((relative, lines, labels, wall_r, planes, kind, residual))
    if passes:  # the pass whose walls carry the ceiling edge most consistently, of those with no wall at the camera
        _, lines, labels, wall_r, planes, kind, residual = min(passes, key=lambda p: (p[3].min() * default_height < MIN_WALL, p[0]))
    used = np.unique(labels)
    remap = np.full(len(lines), -1, np.int32)
    remap[used] = np.arange(len(used))
    lines, labels = lines[used], remap[labels]
    cues: list[dict] = []
    if good.sum() >= max(16, w // 10) and len(planes):
        edge = np.stack([wall_r * dirs[:, 0], wall_r * ceiling_tan, wall_r * dirs[:, 1]], axis=1)[good]
        envelope = envelope_height(planes, edge[:, 0], edge[:, 2])
        # the ceiling above the camera at the walls / the camera above the floor; the prior is a wall height:
        # a flat ceiling's, or the eaves of a sloped or vaulted one (the ridge of an attic is no standard)
        ratio = float(np.mean(envelope) if kind == "flat" else np.quantile(envelope, 0.1))
        share = float(good.mean())
        spread = residual / max(ratio, 1e-3)
        confidence = float(np.clip(share * 1.5, 0, 1) * np.clip(1.0 - 4 * spread, 0, 1))
        measured = room_height / (1.0 + ratio) if ratio > 0.05 else None
        cues.append({"cue": "floor-ceiling ratio", "ceiling_over_camera": round(ratio, 3), "columns": round(share, 3),
                     "residual": round(float(residual), 4), "confidence": round(confidence, 3),
                     "camera_height": round(measured, 3) if measured else None, "room_height_prior": room_height})
    else:
        planes, kind, measured, confidence = np.array([[room_height / default_height - 1.0, 0.0, 0.0]]), "flat", None, 0.0
        cues.append({"cue": "floor-ceiling ratio", "confidence": 0.0, "camera_height": None,
                     "note": f"the ceiling edge is seen in only {int(good.sum())} of {w} columns"})
    if given_height is not None:
        height, decided = given_height, "given"
    elif measured is not None and confidence >= 0.25 and PLAUSIBLE[0] <= measured <= PLAUSIBLE[1]:
        height, decided = measured, "floor-ceiling ratio"
    else:
        height, decided = default_height, "prompt" if default_source else "default"
        why = f"the floor-ceiling cue was too weak (confidence {confidence:.2f})" if measured is None or confidence < 0.25 else \
            f"the floor-ceiling cue gave an implausible {measured:.2f} m (outside {PLAUSIBLE[0]}..{PLAUSIBLE[1]} m)"
        said = f" ({default_source})" if default_source else ""
        cues.append({"cue": decided, "camera_height": default_height, "note": f"{why}; assumed a {default_height} m camera{said}"})
    cues.append({"decided": decided, "camera_height": round(float(height), 3)})
    plausible = measured is None or confidence < 0.25 or PLAUSIBLE[0] <= measured <= PLAUSIBLE[1]
    median_wall = float(np.median(wall_r)) * height
    misread_size = median_wall < MIN_ROOM
    if misread_size:
        plausible = False
        cues.insert(len(cues) - 1, {"cue": "room size", "median_wall_m": round(median_wall, 3),
                     "note": f"the walls read at a median {median_wall:.2f} m from the camera (under {MIN_ROOM} m): "
                             "the floor and ceiling edges were misread, not a room one stands in"})
    lines_m = lines.copy()
    lines_m[:, 2] *= height
    planes_m = planes * np.array([height, 1.0, 1.0])[None, :]
    return RoomLayout(wall_r * height, labels.astype(np.int16), lines_m, planes_m, kind, float(height), cues, plausible, misread_size)


def layout_depth(room: RoomLayout, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[H, W] radial distance to the room's enclosing surfaces and which one (0 floor, 1 ceiling,
    2 + wall index) for the ERP pixel ``directions`` [H, W, 3]."""
    dy = directions[..., 1]
    horizontal = np.maximum(np.hypot(directions[..., 0], directions[..., 2]), 1e-9)
    wall = room.wall_r[None, :] / horizontal
    with np.errstate(divide="ignore", invalid="ignore"):
        floor = np.where(dy < -1e-9, room.camera_height / -dy, np.inf)
    ceiling = ceiling_distance(room.ceiling, directions)
    stack = np.stack([floor, ceiling, wall])
    which = np.argmin(stack, axis=0)
    surfaces = np.where(which == 2, 2 + np.broadcast_to(room.wall_id[None, :], wall.shape), which)
    return stack.min(axis=0), np.minimum(surfaces, 255).astype(np.uint8)

