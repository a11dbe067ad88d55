"""A second cue for the camera height indoors: a door's height, beside the wall-height prior.

The room layout (``strata.ops.room_layout``) measures everything in camera heights; one size in metres
sets the scale. Its own cue is the ceiling: a room ``room_height`` tall (2.7 m) puts the camera at
2.7 / (1 + k). Rooms are 2.4-3.1 m tall, so that prior is good to about 8 %. Doors vary far less
(floor to lintel 1.98-2.13 m nearly everywhere: 80 in in the US, 2.0-2.1 m in Europe), so a door
seen in a wall is a sharper ruler.

An open doorway in a wall is found as its outline, from the image's edges and the floor region:

- vertical 3D lines are meridians of the panorama, so the jambs are two columns c0 < c1, each with a
  vertical edge from the wall's foot (the floor line at -atan(1 / R), R the wall's horizontal distance
  in camera heights, read two columns outside the opening) up to the lintel, none just above it (a
  room's corner runs on up) and a plain wall beside it (a textured front is edges throughout);
- the lintel is the horizontal line d - 1 camera heights above the camera on the wall line through the
  jambs' feet (1 / R is linear in the sine and cosine of the longitude along a line), seen at
  atan((d - 1) / R) in every column between the jambs, below the ceiling;
- the floor runs on through the opening, ending 1.15-5 times the wall's distance out (the room beyond),
  and meets the wall beside one jamb at least: furniture against the wall (a wardrobe, a fridge) has
  the same outline but ends the floor in front of the wall. A closed door or a doorway onto a floor
  of another colour is therefore not read;
- the opening is 0.3-0.65 times as wide as it is tall.

The best (c0, c1, d) by the geometric mean of the jambs' and the lintel's edge shares gives
h = ``DOOR_HEIGHT`` / d. The two cues are combined by a log-mean weighted by confidence / spread**2
(``combine``); a door that disagrees with the ratio by more than ``MAX_DISAGREEMENT`` is not used, and
the cues say so.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from .erp import column_directions, erp_longitudes, latitude_to_row
from .room_layout import PLAUSIBLE, envelope_height

DOOR_HEIGHT = 2.05  # metres, floor to lintel: the middle of 1.98-2.13 m (80 in, the European 2.0-2.1 m)
DOOR_SPREAD = 0.04  # relative spread of door heights about DOOR_HEIGHT (log)
WALL_SPREAD = 0.08  # relative spread of wall heights (2.4-3.1 m) about the wall-height prior (log)
DOOR_ASPECT = (0.3, 0.65)  # width / height of a door opening (0.7-1.0 m by 2.0-2.1 m, with room for a wide one)
DOOR_D = np.arange(0.8, 2.8, 0.01)  # the door heights searched, camera heights (2.05 m from a 2.5 m to a 0.75 m camera)
EDGE_STEP = 20.0  # Sobel response (about a 5 grey-level step) that counts as an edge
WORK_WIDTH = 512  # the search reads the panorama at this width (1-2 % in a door's height, ~0.2 s); narrower ones are not read
FOOT_ROWS = 3  # the lowest rows of a jamb (at least this many, or 15 %), where its edge must meet the floor
MIN_JAMB_ROWS = 6  # a jamb shorter than this in the image is too far or too small to read a height from
LINTEL_BELOW_CEILING = 0.05  # camera heights: the lintel stands at least this far under the ceiling
ABOVE_BAND = 0.25  # camera heights of wall above the lintel where a jamb's edge must have stopped
PLAIN_COLUMNS = (2, 3, 4)  # the wall this many columns beside a jamb (past its edge's own spread) is plain
FLOOR_BEYOND = (1.15, 5.0)  # the floor seen through an open doorway ends this many times the wall's distance out (the room
# beyond's far wall; farther is a floor region run up something to the horizon) ...
FLOOR_SHARE = 0.5  # ... in this share of the opening's columns (furniture against the wall -- a wardrobe, a fridge -- has the
# outline too, but ends the floor in front of the wall)
FOOT_AT_WALL = 0.15  # and on one side at least, half the SIDE_COLUMNS beside the jamb see the floor end at the wall (within this share)
SIDE_COLUMNS = 6
MIN_SCORE = 0.5  # a door's score (0..1) below this is no door (the real rooms' radiators and lamps scored up to 0.49)
FULL_SCORE = 0.85  # ... and from this on its confidence is 1
MAX_DISAGREEMENT = np.log(1.3)  # two cues further apart than this: one of them is misread; the door is not used


def _resample_columns(values: np.ndarray, width: int) -> np.ndarray:
    """[W] per-column values at ``width`` columns (periodic linear interpolation over longitude)."""
    w = len(values)
    if w == width:
        return values.astype(np.float64)
    x = (np.arange(width) + 0.5) * w / width - 0.5
    return np.interp(x, np.arange(w), values.astype(np.float64), period=w)


def _edge_maps(rgb: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Binary maps of vertical edges (|d/dx|) and horizontal edges (|d/dy|)
    of the blurred grey image at ``width`` columns, the seam wrapped."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    if grey.shape[1] != width:
        grey = cv2.resize(grey, (width, width // 2), interpolation=cv2.INTER_AREA)
    pad = 4
    g = cv2.GaussianBlur(np.concatenate([grey[:, -pad:], grey, grey[:, :pad]], axis=1), (0, 0), 1.0)
    ex = np.abs(cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3))[:, pad:-pad] > EDGE_STEP
    ey = np.abs(cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3))[:, pad:-pad] > EDGE_STEP
    return ex, ey


def _row_share(cum: np.ndarray, a: np.ndarray, b: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Share of rows a..b-1 (clipped to the image) set in column ``cols`` of a map whose row cumsum is ``cum`` [H + 1, W]."""
    h = cum.shape[0] - 1
    a, b = np.clip(a, 0, h), np.clip(b, 0, h)
    n = np.maximum(b - a, 1)
    return np.where(b > a, (cum[b, cols] - cum[a, cols]) / n, 0.0)


@dataclass
class DoorTerms:
    """What a door outline's score is made of, per door height (``DOOR_D``) and column at the search's width."""
    jamb_left: np.ndarray  # [D, W] a left jamb's edge share below the lintel, times none above it, times the plain wall to its left
    jamb_right: np.ndarray  # [D, W] the same for a right jamb (the plain wall to its right)
    lintel_edges: np.ndarray  # [H, W] bool, horizontal edges
    floor_r: np.ndarray  # [W] where the floor region ends, camera heights (-1: not seen)
    r_left: np.ndarray  # [W] the wall's horizontal distance two columns to the left (a left jamb's foot), camera heights
    r_right: np.ndarray  # [W] ... and two to the right
    wall_r: np.ndarray  # [W] the wall's horizontal distance in each column, camera heights
    lon: np.ndarray  # [W] radians


def door_terms(rgb: np.ndarray,  # [H, W, 3] uint8 panorama
               wall_r: np.ndarray,  # [W] horizontal distance to the wall each column sees, camera heights
               floor_r: np.ndarray,  # [W] horizontal distance where the floor region ends, camera heights (NaN: not seen)
               ceiling_k: np.ndarray,  # [W] the ceiling's height over the camera at each column's wall, camera heights
               ) -> DoorTerms:
    """The door outline's terms (see the module's docstring) at min(W, WORK_WIDTH) columns."""
    width = min(rgb.shape[1], WORK_WIDTH)
    height = width // 2
    r = np.maximum(_resample_columns(wall_r, width), 1e-3)
    k = _resample_columns(ceiling_k, width)
    ex, ey = _edge_maps(rgb, width)
    near = ex | np.roll(ex, 1, axis=1) | np.roll(ex, -1, axis=1)  # a jamb's edge at its column or a neighbour
    cum_x = np.concatenate([np.zeros((1, width)), np.cumsum(near, axis=0)], axis=0)
    cum_raw = np.concatenate([np.zeros((1, width)), np.cumsum(ex, axis=0)], axis=0)
    cols = np.arange(width)
    d = DOOR_D[:, None]  # [D, 1]

    def jambs(r_side: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lintel = latitude_to_row(np.arctan((d - 1.0) / r_side), height)  # [D, W] fractional rows
        foot = latitude_to_row(-np.arctan(1.0 / r_side), height)[None, :]
        above_top = latitude_to_row(np.arctan((d - 1.0 + np.minimum(ABOVE_BAND, 0.8 * (k - (d - 1.0)))) / r_side), height)
        a, b = np.ceil(lintel + 2).astype(int), np.floor(foot - 1).astype(int)
        # a jamb's edge runs all the way down to the floor (a radiator's or a picture's side stops short of it)
        below = _row_share(cum_x, a, b, cols) * _row_share(cum_x, np.floor(b - np.maximum(FOOT_ROWS, 0.15 * (b - a))).astype(int), b, cols)
        above = _row_share(cum_x, np.ceil(above_top).astype(int), np.floor(lintel - 1).astype(int), cols)
        fits = (foot - lintel >= MIN_JAMB_ROWS) & (d - 1.0 <= k - LINTEL_BELOW_CEILING)
        return np.where(fits, below * (1.0 - above), 0.0), _row_share(cum_raw, a, b, cols)

    r_left, r_right = np.roll(r, 2), np.roll(r, -2)
    left, _ = jambs(r_left)
    right, _ = jambs(r_right)
    _, texture = jambs(r)  # share of the rows between lintel and foot that are vertical edges
    # the wall beside a jamb is plain over the jamb's rows (a textured front -- wood grain, a bookcase -- is edges throughout)
    left *= 1.0 - np.maximum.reduce([np.roll(texture, o, axis=1) for o in PLAIN_COLUMNS])
    right *= 1.0 - np.maximum.reduce([np.roll(texture, -o, axis=1) for o in PLAIN_COLUMNS])
    fr = _resample_columns(np.nan_to_num(floor_r, nan=-1.0), width)
    return DoorTerms(left, right, ey, fr, r_left, r_right, r, erp_longitudes(width))


def _opening(t: DoorTerms, c0: int, s: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The inner columns of an opening with jambs at c0 and c0 + s, the inverse horizontal distance of the wall line
    through the jambs' feet in each (1 / R is linear in sin and cos of the longitude along a line), and its width."""
    width = len(t.lon)
    c1 = (c0 + s) % width
    inner = (c0 + np.arange(1, s)) % width
    basis = np.array([[np.sin(t.lon[c0]), np.cos(t.lon[c0])], [np.sin(t.lon[c1]), np.cos(t.lon[c1])]])
    coef = np.linalg.solve(basis, [1.0 / t.r_left[c0], 1.0 / t.r_right[c1]])
    q = np.sin(t.lon[inner]) * coef[0] + np.cos(t.lon[inner]) * coef[1]
    p0 = t.r_left[c0] * np.array([np.sin(t.lon[c0]), -np.cos(t.lon[c0])])
    p1 = t.r_right[c1] * np.array([np.sin(t.lon[c1]), -np.cos(t.lon[c1])])
    return inner, q, float(np.hypot(*(p1 - p0)))


def door_score(t: DoorTerms, di: int, c0: int, s: int) -> float:
    """One outline's score, column by column: jambs at c0 and c0 + s (wrapping), lintel d = DOOR_D[di] camera heights
    (the slow reference of ``find_door``)."""
    width, height = len(t.lon), t.lintel_edges.shape[0]
    inner, q, chord = _opening(t, c0, s)
    if s < 3 or np.any(q <= 0) or not DOOR_ASPECT[0] <= chord / DOOR_D[di] <= DOOR_ASPECT[1]:
        return 0.0
    beyond = [FLOOR_BEYOND[0] <= t.floor_r[c] * qc <= FLOOR_BEYOND[1] for c, qc in zip(inner, q)]
    sides = [[abs(t.floor_r[c] / t.wall_r[c] - 1.0) <= FOOT_AT_WALL for c in (c0 + np.arange(-SIDE_COLUMNS, 0)) % width],
             [abs(t.floor_r[c] / t.wall_r[c] - 1.0) <= FOOT_AT_WALL for c in (c0 + s + np.arange(1, SIDE_COLUMNS + 1)) % width]]
    if np.mean(beyond) < FLOOR_SHARE or max(np.mean(sides[0]), np.mean(sides[1])) < 0.5:
        return 0.0
    hits = []
    for c, qc in zip(inner, q):
        row = int(np.clip(np.rint(latitude_to_row(np.arctan((DOOR_D[di] - 1.0) * qc), height)), 0, height - 1))
        hits.append(float(t.lintel_edges[row, c]))
    return float(np.cbrt(t.jamb_left[di, c0] * t.jamb_right[di, (c0 + s) % width] * np.mean(hits)))


def _foot_at_wall(t: DoorTerms) -> tuple[np.ndarray, np.ndarray]:
    """[W] share of the SIDE_COLUMNS left of each column (a left jamb's side) whose floor ends at their wall, and the
    same to the right."""
    at_wall = np.abs(t.floor_r / t.wall_r - 1.0) <= FOOT_AT_WALL
    return (np.mean([np.roll(at_wall, o) for o in range(1, SIDE_COLUMNS + 1)], axis=0),
            np.mean([np.roll(at_wall, -o) for o in range(1, SIDE_COLUMNS + 1)], axis=0))


def pair_scores(t: DoorTerms, c0: int, s: int, feet: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """[D] the score of jambs at c0 and c0 + s for every door height at once (``door_score`` is one, column by column);
    ``feet`` is ``_foot_at_wall(t)``."""
    width, height = len(t.lon), t.lintel_edges.shape[0]
    c1 = (c0 + s) % width
    inner, q, chord = _opening(t, c0, s)
    ratio = t.floor_r[inner] * q
    beyond = (ratio >= FLOOR_BEYOND[0]) & (ratio <= FLOOR_BEYOND[1])
    if s < 3 or np.any(q <= 0) or beyond.mean() < FLOOR_SHARE or max(feet[0][c0], feet[1][c1]) < 0.5:
        return np.zeros(len(DOOR_D))
    rows = np.clip(np.rint(latitude_to_row(np.arctan((DOOR_D[:, None] - 1.0) * q[None, :]), height)), 0, height - 1).astype(int)
    score = np.cbrt(t.jamb_left[:, c0] * t.jamb_right[:, c1] * t.lintel_edges[rows, inner[None, :]].mean(axis=1))
    aspect = chord / DOOR_D
    return np.where((aspect >= DOOR_ASPECT[0]) & (aspect <= DOOR_ASPECT[1]), score, 0.0)


def find_door(t: DoorTerms) -> tuple[float, int, int, int]:
    """The best outline (score, height index, c0, s) over every height and pair of jambs s = 3 .. W / 8 columns apart,
    scored only for jambs that can reach MIN_SCORE (the score is a geometric mean of three shares: each must be at
    least MIN_SCORE ** 3)."""
    width = len(t.lon)
    least = MIN_SCORE ** 3
    rights = t.jamb_right.max(axis=0) >= least
    feet = _foot_at_wall(t)
    best = (0.0, 0, 0, 0)
    for c0 in np.flatnonzero(t.jamb_left.max(axis=0) >= least):
        for s in range(3, max(4, width // 8)):
            if rights[(c0 + s) % width]:
                score = pair_scores(t, int(c0), s, feet)
                i = int(np.argmax(score))
                if score[i] > best[0]:
                    best = (float(score[i]), _plateau_centre(score, i), int(c0), s)
    return best


def _plateau_centre(score: np.ndarray, i: int) -> int:
    """The middle of the run of heights round ``i`` scoring within 3 % of it: a lintel's edge spans two rows, and the jambs'
    shares grow a little with the height over that run, so its top end would read the door too tall."""
    near = score >= 0.97 * score[i]
    lo, hi = i, i
    while lo > 0 and near[lo - 1]:
        lo -= 1
    while hi < len(score) - 1 and near[hi + 1]:
        hi += 1
    return (lo + hi) // 2


def door_cue(rgb: np.ndarray, room, floor_lat: np.ndarray) -> dict:
    """The door-height cue for a room layout (``room_layout.RoomLayout``, metres) and the floor region's
    edge latitudes ``floor_lat`` [W] (radians, NaN where the floor's end is not seen)."""
    if rgb.shape[1] < WORK_WIDTH:  # the outline's tests count pixels: narrower, a jamb is a few rows and furniture reads as doors
        return {"cue": "door height", "confidence": 0.0, "camera_height": None,
                "note": f"the panorama is {rgb.shape[1]} px wide; a door's outline is read from {WORK_WIDTH} px up"}
    h = room.camera_height
    wall_r = room.wall_r / h
    with np.errstate(divide="ignore", invalid="ignore"):
        floor_r = np.where(floor_lat < 0, 1.0 / np.tan(-floor_lat), np.nan)
    dirs = column_directions(len(wall_r))
    ceiling_k = envelope_height(room.ceiling, room.wall_r * dirs[:, 0], room.wall_r * dirs[:, 1]) / h
    terms = door_terms(rgb, wall_r, floor_r, ceiling_k)
    score, di, c0, s = find_door(terms)
    if score < MIN_SCORE:
        return {"cue": "door height", "confidence": 0.0, "camera_height": None, "score": round(score, 3),
                "note": f"no door outline found in a wall (best score {score:.2f}, under {MIN_SCORE})"}
    confidence = float(np.clip((score - MIN_SCORE) / (FULL_SCORE - MIN_SCORE), 0.0, 1.0))
    scale = len(wall_r) / len(terms.lon)
    return {"cue": "door height", "confidence": round(confidence, 3), "camera_height": round(float(DOOR_HEIGHT / DOOR_D[di]), 3),
            "door_over_camera": round(float(DOOR_D[di]), 3), "columns": [int(c0 * scale), int((c0 + s) % len(terms.lon) * scale)],
            "score": round(score, 3), "door_height_prior": DOOR_HEIGHT}


def combine(room, door: dict):
    """The room layout rescaled to the camera height both cues give (a log-mean weighted by confidence / spread**2),
    its cues saying which decided; unchanged (the door cue added, and why it was not used) where the door is not
    found or disagrees with a measured floor-ceiling ratio."""
    cues = list(room.cues)
    decided = cues[-1]
    ratio = next((c for c in cues if c.get("cue") == "floor-ceiling ratio"), {})
    measured = decided.get("decided") == "floor-ceiling ratio"
    door = dict(door)
    if door["camera_height"] is None or door["confidence"] <= 0:
        return replace(room, cues=cues[:-1] + [door, decided])
    h_door = door["camera_height"]
    if not PLAUSIBLE[0] <= h_door <= PLAUSIBLE[1]:
        door["note"] = f"a door outline gave an implausible {h_door:.2f} m: not used"
        return replace(room, cues=cues[:-1] + [door, decided])
    if decided.get("decided") not in ("floor-ceiling ratio", "default", "prompt"):
        return replace(room, cues=cues[:-1] + [door, decided])  # a given height stands
    w_door = door["confidence"] / DOOR_SPREAD ** 2
    w_wall = ratio.get("confidence", 0.0) / WALL_SPREAD ** 2 if measured else 0.0
    h_wall = room.camera_height
    if measured and abs(np.log(h_door / h_wall)) > MAX_DISAGREEMENT:
        door["note"] = f"the door reads {h_door:.2f} m against the floor-ceiling ratio's {h_wall:.2f} m: one is misread, the door is not used"
        return replace(room, cues=cues[:-1] + [door, decided])
    height = float(np.exp((w_door * np.log(h_door) + w_wall * np.log(h_wall)) / (w_door + w_wall)))
    share = w_door / (w_door + w_wall)
    door["weight"] = round(share, 3)
    name = "door height" if share >= 0.5 else "floor-ceiling ratio"
    note = f"door height {h_door:.2f} m (weight {share:.2f})" + (f", floor-ceiling ratio {h_wall:.2f} m (weight {1 - share:.2f})" if w_wall else
                                                                 f"; the {decided.get('decided')} {h_wall:.2f} m is no measurement")
    scale = height / h_wall
    lines = room.lines.copy()
    lines[:, 2] *= scale
    planes = room.ceiling * np.array([scale, 1.0, 1.0])[None, :]
    new_decided = {"decided": name, "camera_height": round(height, 3), "combined": note}
    return replace(room, wall_r=room.wall_r * scale, lines=lines, ceiling=planes, camera_height=height,
                   cues=cues[:-1] + [door, new_decided])


def with_door(room, rgb: np.ndarray, floor_lat: np.ndarray):
    """``combine(room, door_cue(rgb, room, floor_lat))``: the room layout with the door-height cue weighed in."""
    return combine(room, door_cue(rgb, room, floor_lat))
