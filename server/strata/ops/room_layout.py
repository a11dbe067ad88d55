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


def fit_ceiling(points: np.ndarray) -> tuple[np.ndarray, str, float]:
    """Ceiling planes y = a + b x + c z through the ceiling edge ``points`` [N, 3] (x, y, z): flat,
    one sloped plane or a ridge of two (lower envelope), the simplest that explains them.
    -> (planes [P, 3], kind, median absolute residual)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    design = np.stack([np.ones_like(x), x, z], axis=1)

    def plane(mask: np.ndarray) -> np.ndarray:
        beta = np.array([np.median(y[mask]), 0.0, 0.0])
        for _ in range(6):  # iteratively reweighted least squares (Huber): the edge has outliers
            r = y - design @ beta
            scale = max(1.4826 * np.median(np.abs(r[mask])), 1e-3)
            wts = np.where(mask, 1.0 / np.maximum(1.0, np.abs(r) / (1.5 * scale)), 0.0)
            a = design * wts[:, None]
            beta = np.linalg.lstsq(a.T @ design + 1e-6 * np.eye(3), a.T @ y, rcond=None)[0]
        return beta

    def mad(pred: np.ndarray) -> float:
        return float(np.median(np.abs(y - pred)))

    flat = np.array([[np.median(y), 0.0, 0.0]])
    best = (flat, "flat", mad(flat[0, 0] + 0 * y))
    if len(points) < 24:
        return best
    one = plane(np.ones(len(y), bool))
    tilt = np.degrees(np.arctan(np.hypot(one[1], one[2])))
    m1 = mad(design @ one)
    if tilt > 2.0 and tilt < 40.0 and m1 < 0.6 * best[2] and best[2] > 0.01:
        best = (one[None], "sloped", m1)
    two_best = None
    for ang in np.radians(np.arange(0.0, 180.0, 15.0)):
        s = x * np.cos(ang) + z * np.sin(ang)
        for q in (0.3, 0.5, 0.7):
            side = s < np.quantile(s, q)
            if side.sum() < 12 or (~side).sum() < 12:
                continue
            p1, p2 = plane(side), plane(~side)
            for _ in range(3):  # the envelope's own split: each point to the lower plane
                side = design @ p1 <= design @ p2
                if side.sum() < 12 or (~side).sum() < 12:
                    break
                p1, p2 = plane(side), plane(~side)
            env = np.minimum(design @ p1, design @ p2)
            m2 = mad(env)
            if two_best is None or m2 < two_best[1]:
                two_best = (np.stack([p1, p2]), m2)
    if two_best is not None and two_best[1] < 0.6 * best[2] and best[2] > 0.01:
        planes = two_best[0]
        tilts = np.degrees(np.arctan(np.hypot(planes[:, 1], planes[:, 2])))
        if np.all(tilts < 45.0):
            best = (planes, "vaulted", two_best[1])
    return best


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

