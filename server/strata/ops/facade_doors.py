"""The camera height outdoors from a house's front door: a door standing on the ground is a ruler.

Outdoors the depth prior measures everything in camera heights (the ground at latitude -phi lies 1 / tan(phi)
camera heights away); nothing in the ground alone says how many metres that is. A door in a facade does:
its foot meets the ground where the facade does and its lintel is seen above it on the same vertical line,
so in one column, with the foot at latitude -phi_f and the lintel at +phi_t (both R away),

    door height / camera height = d = 1 + tan(phi_t) / tan(phi_f)

and against a door-height prior (``scale_cues.DOOR_HEIGHT``, 2.05 m: real front doors are 1.98-2.13 m) the
camera stands DOOR_HEIGHT / d above the ground.

A door is found as a rectangle of one colour standing on the ground line, in a plain wall of another:

- its columns' ground contacts (the ground region's top row, ``floor_top``) agree within ``FOOT_ROWS`` rows, and
  so do the contacts of the ``SIDE`` columns either side (the wall runs on down to the ground beside it: a car or
  a trunk in front of something farther has the farther thing's higher contact beside it);
- its colour (CIELAB mean) differs from the wall on its left, on its right and above its lintel by at least
  ``MIN_CONTRAST``, while those three agree with each other (one wall round it) and the door and the wall are
  each plain (standard deviation);
- its width in metres over its height is at most ``ASPECT[1]`` (seen obliquely it is narrower, never wider) and
  at least ``ASPECT[0]`` (a lamp post or a pole is not a door).

Lintel and foot are placed to a fraction of a row from the mixed pixels between the two colours. Every door
found gives a camera height; their median is the cue, with a confidence from how many agree. Where no door is
found the cue abstains and says why (the prior then falls back to the default height, in words).
"""

from __future__ import annotations

import cv2
import numpy as np

from .erp import edge_latitude, latitude_to_row
from .erp_area import summed_area
from .scale_cues import DOOR_HEIGHT

WORK_WIDTH = 512  # wider panoramas are read at this width (a row is ~5 % of a door 8 m away; the search costs ~0.4 s)
MIN_WIDTH = 512  # narrower ones are not read: a door is a few pixels there
MIN_ROWS = 7  # a door shorter than this in the image is too far to read a height from
MAX_SPAN = 1 / 24  # a door is at most this share of the panorama wide (15 deg: 0.9 m seen from 3.4 m)
MIN_SPAN = 4  # columns, at 512 px (two are its jambs' mixed columns)
FOOT_EDGE = 0.6  # a foot is a row edge of at least this share of MIN_CONTRAST under the door and the wall beside it
FEET = 2  # candidate feet per column: its strongest row edges below the horizon ...
FOOT_BAND = 0.2  # ... down to this share of the height below it (36 deg)
SIDE = 3  # columns of wall read either side of a door
ABOVE = 3  # rows of wall read above the lintel
MIN_CONTRAST = 12.0  # CIELAB distance of the door from the wall round it
WALL_AGREE = 0.5  # the wall's three sides agree within this share of the door's contrast
PLAIN = 0.5  # the door's and the wall's standard deviations at most this share of the contrast
STANDING = 0.9  # share of the door's and the wall's pixels that must be standing structure (neither sky nor ground)
ASPECT = (0.2, 0.65)  # door width / height (0.8-1.0 m by 2.0-2.1 m; narrower seen obliquely)
D_RANGE = (0.75, 2.8)  # door heights in camera heights that are read (2.05 m from a 2.7 m to a 0.73 m camera)
PLAUSIBLE = (0.7, 2.7)  # metres: a camera height outside this from a door is a misread
AGREE = np.log(1.15)  # doors whose heights lie within this of the median agree
DOOR_SPREAD = 0.06  # relative spread of one door's reading (the 1.95-2.2 m of real doors and a row at 512 px)


def _lab(rgb: np.ndarray, width: int) -> np.ndarray:
    img = rgb if rgb.shape[1] == width else cv2.resize(rgb, (width, width // 2), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(img.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab).astype(np.float64)


def _integral(lab: np.ndarray, standing: np.ndarray, pad: int) -> np.ndarray:
    """[H + 1, W + 2 pad + 1, 7] integral image of the CIELAB channels, their squares and the ``standing`` mask [H, W],
    the seam wrapped by ``pad``."""
    x = np.concatenate([lab, lab ** 2, standing[..., None].astype(np.float64)], axis=2)
    return summed_area(np.concatenate([x[:, -pad:], x, x[:, :pad]], axis=1))


def _rect(s: np.ndarray, r0, r1, c0, c1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean [..., 3], standard deviation [...] (mean over channels) and standing share [...] of rows r0..r1-1,
    columns c0..c1-1 (rows clipped to the image)."""
    rows, cols = s.shape[0] - 1, s.shape[1]
    r0, r1 = np.clip(r0, 0, rows), np.clip(r1, 0, rows)
    n = np.maximum((r1 - r0) * (c1 - c0), 1)[..., None]
    flat = s.reshape(-1, s.shape[2])
    a, b = r0 * cols, r1 * cols
    total = flat[b + c1] - flat[a + c1] - flat[b + c0] + flat[a + c0]
    mean = total[..., :3] / n
    var = np.maximum(total[..., 3:6] / n - mean ** 2, 0.0)
    return mean, np.sqrt(var.mean(axis=-1)), total[..., 6] / n[..., 0]


def _share(st: np.ndarray, r0, r1, c0, c1) -> np.ndarray:
    """Share of rows r0..r1-1, columns c0..c1-1 (rows clipped to the image) set in the mask whose table is ``st``."""
    rows = st.shape[0] - 1
    r0, r1 = np.clip(r0, 0, rows), np.clip(r1, 0, rows)
    n = np.maximum((r1 - r0) * (c1 - c0), 1)
    return (st[r1, c1] - st[r0, c1] - st[r1, c0] + st[r0, c0]) / n


def _boundary(col: np.ndarray, upper: np.ndarray, lower: np.ndarray, start: int) -> float:
    """Fractional row of the boundary between colour ``upper`` above and ``lower`` below in the pixels ``col`` [n, 3]
    (rows start .. start + n - 1): start plus the summed share of ``upper`` in each pixel."""
    axis = upper - lower
    share = np.clip((col - lower) @ axis / max(float(axis @ axis), 1e-9), 0.0, 1.0)
    return start + float(share.sum())


def _row_edges(lab: np.ndarray) -> np.ndarray:
    """[H, W] CIELAB distance between the two rows above and the two rows below each row boundary (row r: between
    r - 1 and r), the seam wrapped; a facade's foot and a door's foot are such edges."""
    two = (lab + np.roll(lab, 1, axis=0)) / 2  # rows r - 1 and r
    e = np.zeros(lab.shape[:2])
    e[2:-1] = np.linalg.norm(two[3:] - two[1:-2], axis=-1)  # rows r, r + 1 against r - 2, r - 1
    return e


def find_doors(rgb: np.ndarray,  # [H, W, 3] uint8 panorama
               standing: np.ndarray | None = None,  # [H, W] bool, structure standing in the scene (not sky, not ground)
               ) -> list[dict]:
    """Every door outline found (see the module's docstring), strongest first: its columns, its height in camera
    heights ``d`` and the camera height it gives."""
    w_in = rgb.shape[1]
    width = min(w_in, WORK_WIDTH)
    height, f = width // 2, width / 512
    lab = _lab(rgb, width)
    max_span, min_rows = int(np.ceil(width * MAX_SPAN)), int(round(MIN_ROWS * f))
    pad = max_span + SIDE + 2
    if standing is None:
        standing = np.ones(rgb.shape[:2], bool)
    if standing.shape[1] != width:
        standing = cv2.resize(standing.astype(np.uint8), (width, height), interpolation=cv2.INTER_NEAREST) > 0
    s = _integral(lab, standing, pad)
    st = np.ascontiguousarray(s[..., 6])  # the standing mask's own summed-area table
    edges = _row_edges(lab)
    near = np.maximum.reduce([np.roll(edges, o, axis=0) for o in (-1, 0, 1)]) >= FOOT_EDGE * MIN_CONTRAST  # an edge within a row
    near_p = np.concatenate([near[:, -pad:], near, near[:, :pad]], axis=1)
    # each column's candidate feet: the strongest row edges below the horizon, down to FOOT_BAND
    band = np.arange(height // 2 + 1, int(height * (0.5 + FOOT_BAND)))
    local = edges[band] * (edges[band] >= edges[band - 1]) * (edges[band] >= edges[band + 1])
    feet = band[np.argsort(-local, axis=0)[:FEET]]  # [FEET, W]
    feet_ok = np.take_along_axis(local, np.argsort(-local, axis=0)[:FEET], axis=0) >= FOOT_EDGE * MIN_CONTRAST
    c = np.arange(width)
    dist = lambda a, b: np.linalg.norm(a - b, axis=-1)  # noqa: E731
    candidates = []
    for span in range(int(round(MIN_SPAN * f)), max_span + 1):
        centre = (c + span // 2) % width
        for k in range(FEET):
            b = feet[k, centre]  # [W] the foot row (the first row below the door)
            # the foot's edge runs under the door and under the wall either side of it (the facade's foot)
            ok = feet_ok[k, centre] & np.all([near_p[b, c + pad + i] for i in range(-1 - SIDE, span + 1 + SIDE)], axis=0)
            sel = np.flatnonzero(ok)  # the rest is scored only where the foot's edge runs on
            if len(sel) == 0:
                continue
            cp, b = c[sel] + pad, b[sel]
            # no taller than D_RANGE's top (the lintel of a door 2.8 camera heights tall over this foot)
            top = latitude_to_row(np.arctan((D_RANGE[1] - 1.0) * np.tan(-edge_latitude(b, height))), height)
            n = np.arange(min_rows, max(min_rows + 1, min(height // 4, int(np.max(b - top)) + 2)))[:, None]
            t = b[None, :] - n  # the door's first (lintel) row
            # door and wall are standing structure (a trunk against the sky or the far ground is not a door in a wall):
            # tested first, on the mask's own table, so the colours are read only where it holds
            stands = np.minimum.reduce([_share(st, t + 1, b - 1, cp + 1, cp + span - 1), _share(st, t + 1, b - 1, cp - 1 - SIDE, cp - 1),
                                        _share(st, t + 1, b - 1, cp + span + 1, cp + span + 1 + SIDE),
                                        _share(st, t - 1 - ABOVE, t - 1, cp + 1, cp + span - 1)]) >= STANDING
            keep = np.flatnonzero(stands.any(axis=0))
            if len(keep) == 0:
                continue
            sel, cp, b, t, stands = sel[keep], cp[keep], b[keep], t[:, keep], stands[:, keep]
            door, door_sd, _ = _rect(s, t + 1, b - 1, cp + 1, cp + span - 1)
            left, left_sd, _ = _rect(s, t + 1, b - 1, cp - 1 - SIDE, cp - 1)
            right, right_sd, _ = _rect(s, t + 1, b - 1, cp + span + 1, cp + span + 1 + SIDE)
            above, above_sd, _ = _rect(s, t - 1 - ABOVE, t - 1, cp + 1, cp + span - 1)
            under, _, _ = _rect(s, b + 1, b + 3, cp + 1, cp + span - 1)
            beside, _, _ = _rect(s, b + 1, b + 3, cp - 1 - SIDE, cp - 1)
            # the wall runs on up beside the lintel, half a door's height (a trunk's "wall" is what lies behind it)
            left_up, left_up_sd, _ = _rect(s, t - n // 2, t - 1, cp - 1 - SIDE, cp - 1)
            right_up, right_up_sd, _ = _rect(s, t - n // 2, t - 1, cp + span + 1, cp + span + 1 + SIDE)
            contrast = np.minimum.reduce([dist(door, left), dist(door, right), dist(door, above)])
            agree = np.maximum.reduce([dist(left, above), dist(right, above), dist(left, right), dist(left_up, left), dist(right_up, right)])
            plain = np.maximum.reduce([door_sd, left_sd, right_sd, above_sd, left_up_sd, right_up_sd])
            # what the door stands on is what the wall stands on, and neither door nor wall
            ground = (dist(under, beside) <= WALL_AGREE * contrast) & (dist(under, door) >= FOOT_EDGE * MIN_CONTRAST) & \
                (dist(beside, left) >= FOOT_EDGE * MIN_CONTRAST)
            good = ground & (contrast >= MIN_CONTRAST) & (agree <= WALL_AGREE * contrast) & \
                (plain <= PLAIN * contrast) & stands & (t > ABOVE + 2)
            score = np.where(good, contrast - agree - plain, -np.inf)
            best = np.argmax(score, axis=0)
            for j in np.flatnonzero(np.isfinite(score[best, np.arange(len(sel))])):
                candidates.append((float(score[best[j], j]), int(sel[j]), span, int(t[best[j], j]), int(b[j])))
    doors, taken = [], np.zeros(width, bool)
    for score, c0, span, t, fr in sorted(candidates, reverse=True):
        cols = (c0 + np.arange(-SIDE, span + SIDE)) % width
        if taken[cols].any():
            continue
        door = _measure(lab, c0, span, t, fr, width)
        if door is None:
            continue
        taken[cols] = True
        doors.append({**door, "score": round(score, 3), "outline": [c0, span, t, fr], "columns": [int(c0 * w_in / width), int(((c0 + span) % width) * w_in / width)]})
    return doors


def door_score_reference(lab: np.ndarray,  # [H, W, 3] CIELAB at the search's width
                         standing: np.ndarray,  # [H, W] bool
                         c0: int, span: int, t: int, b: int) -> float:
    """One outline's score, read pixel block by pixel block (the slow reference of ``find_doors``): the door in columns
    c0 .. c0 + span - 1 (wrapping), its lintel row t and the first row below it b; -inf where a test fails."""
    height, width = lab.shape[:2]
    n = b - t

    def block(r0, r1, cols):
        rows = np.arange(max(r0, 0), min(r1, height))
        px = lab[rows][:, np.asarray(cols) % width].reshape(-1, 3)
        return px.mean(axis=0), float(px.std(axis=0).mean()), float(standing[rows][:, np.asarray(cols) % width].mean())

    door_c, lc, rc = range(c0 + 1, c0 + span - 1), range(c0 - 1 - SIDE, c0 - 1), range(c0 + span + 1, c0 + span + 1 + SIDE)
    door, door_sd, door_st = block(t + 1, b - 1, door_c)
    left, left_sd, left_st = block(t + 1, b - 1, lc)
    right, right_sd, right_st = block(t + 1, b - 1, rc)
    above, above_sd, above_st = block(t - 1 - ABOVE, t - 1, door_c)
    left_up, left_up_sd, _ = block(t - n // 2, t - 1, lc)
    right_up, right_up_sd, _ = block(t - n // 2, t - 1, rc)
    under, beside = block(b + 1, b + 3, door_c)[0], block(b + 1, b + 3, lc)[0]
    dist = lambda a, b: float(np.linalg.norm(a - b))  # noqa: E731
    contrast = min(dist(door, left), dist(door, right), dist(door, above))
    agree = max(dist(left, above), dist(right, above), dist(left, right), dist(left_up, left), dist(right_up, right))
    plain = max(door_sd, left_sd, right_sd, above_sd, left_up_sd, right_up_sd)
    edge = FOOT_EDGE * MIN_CONTRAST
    good = (dist(under, beside) <= WALL_AGREE * contrast and dist(under, door) >= edge and dist(beside, left) >= edge
            and contrast >= MIN_CONTRAST and agree <= WALL_AGREE * contrast and plain <= PLAIN * contrast
            and min(door_st, left_st, right_st, above_st) >= STANDING and t > ABOVE + 2)
    return contrast - agree - plain if good else -np.inf


def _measure(lab: np.ndarray, c0: int, span: int, t: int, fr: int, width: int) -> dict | None:
    """The door's lintel and foot to a fraction of a row, column by column over its inner columns; None where its
    height or aspect is no door's."""
    height = lab.shape[0]
    inner = (c0 + np.arange(1, span - 1)) % width
    door = lab[t + 1:fr - 1, inner].reshape(-1, 3).mean(axis=0)
    wall = lab[max(t - 1 - ABOVE, 0):t - 1, inner].reshape(-1, 3).mean(axis=0)
    ground = lab[fr + 1:min(fr + 4, height), inner].reshape(-1, 3).mean(axis=0)
    tops = [_boundary(lab[t - 2:t + 2, ci], wall, door, t - 2) for ci in inner]
    feet = [_boundary(lab[fr - 2:fr + 2, ci], door, ground, fr - 2) for ci in inner]
    lintel, base = edge_latitude(np.median(tops), height), edge_latitude(np.median(feet), height)
    if base >= 0:
        return None
    d = 1.0 + np.tan(lintel) / np.tan(-base)
    # the door's width over its height, both in camera heights (the chord at its distance 1 / tan(-base))
    aspect = 2 * np.sin(np.pi * span / width) / np.tan(-base) / d
    if not (D_RANGE[0] <= d <= D_RANGE[1] and ASPECT[0] <= aspect <= ASPECT[1]):
        return None
    return {"door_over_camera": round(float(d), 3), "camera_height": round(float(DOOR_HEIGHT / d), 3), "aspect": round(float(aspect), 2)}


def door_cue(rgb: np.ndarray, standing: np.ndarray | None = None) -> dict:
    """The outdoor door-height cue: the median camera height of the doors found, its confidence (how many doors agree
    with it: 0.5 for one, 1 from three), or ``camera_height`` None and why."""
    base = {"cue": "facade door height", "door_height_prior": DOOR_HEIGHT}
    if rgb.shape[1] < MIN_WIDTH:
        return {**base, "confidence": 0.0, "camera_height": None,
                "note": f"the panorama is {rgb.shape[1]} px wide; a door in a facade is read from {MIN_WIDTH} px up"}
    doors = find_doors(rgb, standing)
    heights = np.array([dd["camera_height"] for dd in doors])
    if len(heights) == 0:
        return {**base, "confidence": 0.0, "camera_height": None, "note": "no door standing on the ground was found in a facade"}
    h = float(np.median(heights))
    agree = int(np.sum(np.abs(np.log(heights / h)) <= AGREE))
    if not PLAUSIBLE[0] <= h <= PLAUSIBLE[1]:
        return {**base, "confidence": 0.0, "camera_height": None, "doors": doors,
                "note": f"the doors found give an implausible {h:.2f} m (outside {PLAUSIBLE[0]}..{PLAUSIBLE[1]} m): not used"}
    confidence = min(1.0, 0.25 + 0.25 * agree) if agree >= 1 else 0.0
    return {**base, "confidence": round(confidence, 3), "camera_height": round(h, 3), "doors": doors[:8],
            "agreeing": agree, "spread": round(float(DOOR_SPREAD / np.sqrt(max(agree, 1))), 3)}
