"""The room's lines found in the image's horizontal edges, where the grown regions stop short.

On a wall at any distance R the ceiling edge is seen at atan(y_c / R) and the floor line at
-atan(h / R): either line predicts the other, up to the ceiling's height over the camera's. Searching
that height (and, for a gable, the ridge) for the prediction that runs along the strongest
horizontal edges finds the floor line past a rug or a tile seam (``ceiling_from_floor_line``, the
room layout's first ceiling) and the ceiling edge of a room whose walls are the ceiling's colour
(``ceiling_line_from_floor``, ``ceiling_above_walls``: the depth prior's cut of the grown ceiling).
Where the floor line is lost too (floor, walls and ceiling of one colour, both grown regions running on
to the horizon), both lines are searched together (``room_lines``) and cut both regions
(``cut_at_room_lines``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .erp import column_directions, edge_latitude, latitude_to_row
from .surface_runs import region_share, run_from_bottom, run_from_top

CEILING_EDGE_DEG = (4.0, 80.0)  # ceiling edges read between these latitudes (nearer the horizon or the zenith: no edge)
CUT_HORIZON_DEG = 5.0  # a ceiling edge the image's edges confirm may stand this low (a high camera under low eaves)
CUT_CONFIDENCE = 0.5
EDGE_WIDTH = 1024  # the floor / ceiling line searches read edges at this resolution, whatever the input's


def ceiling_tangents(ceiling_lat: np.ndarray) -> np.ndarray:
    """[W] tan(latitude) of the ceiling edge where it is read (CEILING_EDGE_DEG), NaN elsewhere."""
    lo, hi = np.radians(CEILING_EDGE_DEG)
    with np.errstate(invalid="ignore"):
        return np.where((ceiling_lat > lo) & (ceiling_lat < hi), np.tan(ceiling_lat), np.nan)


def _capped(edges: np.ndarray, quantile: float = 0.98) -> np.ndarray:
    """Edges capped at their 98th percentile: a few very strong ones (a lamp, a window) do not outvote a line."""
    return np.minimum(edges, np.quantile(edges, quantile) + 1e-6)


def _smooth(score: np.ndarray) -> np.ndarray:
    """A search's scores smoothed along the height (Gaussian, 2.5 steps): a line holds over a band of
    heights, a rug's or a tile seam's edge matches at one only."""
    kernel = np.exp(-0.5 * (np.arange(-6, 7) / 2.5) ** 2)
    return np.convolve(np.pad(score, 6, mode="edge"), kernel / kernel.sum(), mode="valid")


def _floor_line_score(edges: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Mean edge strength along predicted floor lines: rows [..., C] at columns ``cols`` [C]."""
    h = edges.shape[0]
    r = np.clip(rows, 1, h - 2)
    inside = (rows >= 1) & (rows <= h - 2)
    hit = np.maximum.reduce([edges[r + o, cols] for o in (-1, 0, 1)])
    return np.where(inside, hit, 0.0).mean(axis=-1)


def ceiling_line_from_floor(edges: np.ndarray, floor_lat: np.ndarray) -> tuple[float | None, float]:
    """The other way round, for rooms whose walls are the ceiling's colour (the grown ceiling runs
    down the walls to the horizon): the ceiling edge is the floor line's image under
    tan(ceiling) = k tan(-floor); the flat k whose predicted edge runs along the strongest horizontal
    edges above the horizon. -> (k or None, confidence 0..1)."""
    h, w = edges.shape
    valid = np.isfinite(floor_lat) & (floor_lat < -np.radians(2.0)) & (floor_lat > -np.radians(80.0))
    if valid.sum() < w // 3:
        return None, 0.0
    cols = np.flatnonzero(valid)
    capped = _capped(edges)
    heights = np.exp(np.linspace(np.log(0.25), np.log(4.0), 100))
    lat = np.arctan(heights[:, None] * np.tan(-floor_lat[cols])[None, :])
    rows = np.round(latitude_to_row(lat, h)).astype(np.int64)
    score = _smooth(_floor_line_score(capped, rows, cols))
    # the wall-ceiling edge is the highest strong curve: below it door heads, shelf tops and window
    # frames make lower ones, above it the ceiling is plain -- the highest local peak near the best
    peaks = np.flatnonzero((score[1:-1] >= score[:-2]) & (score[1:-1] >= score[2:])) + 1
    strong = peaks[score[peaks] >= 0.85 * score.max()]
    best = int(strong.max()) if len(strong) else int(np.argmax(score))
    if best < 3 or best > len(heights) - 4:
        return None, 0.0  # the best edge at the end of the range: the horizon's clutter or the zenith, not a ceiling
    confidence = float(np.clip(2.0 * (score[best] - np.median(score)) / max(score[best], 1e-9), 0.0, 1.0))
    return float(heights[best]), confidence


def ceiling_from_floor_line(edges: np.ndarray, ceiling_lat: np.ndarray, max_columns: int = 480) -> tuple[np.ndarray | None, str, float]:
    """The ceiling, in camera heights, from the floor-wall line alone.

    On a wall at any distance R the ceiling edge is seen at atan(y_c / R) and the floor line at
    -atan(1 / R) (the camera one unit above the floor), so a ceiling model predicts the floor line
    from the ceiling edge in every column: the model whose predicted line runs along the image's
    strongest horizontal edges (``edges`` [H, W], |d/dy| of the grey image) wins. Furniture hides some
    columns; a rug, a tile seam or a second floor material matches the curve at one height only, the
    floor line over a band of heights, so scores are smoothed along the height. Models: flat (y = k)
    or a ridge of two planes (a gable), kept only when it scores 15 % better; a single tilted plane is
    not searched (its score did not separate sloped rooms from flat ones), fit_ceiling finds it on the
    walls instead. -> (planes [P, 3] or None, kind, confidence 0..1)."""
    h, w = edges.shape
    valid = np.isfinite(ceiling_tangents(ceiling_lat))
    if valid.sum() < w // 4:
        return None, "flat", 0.0
    cols = np.flatnonzero(valid)
    cols = cols[np.linspace(0, len(cols) - 1, min(len(cols), max_columns)).astype(np.int64)]
    capped = _capped(edges)
    t = np.tan(ceiling_lat[cols])
    d = column_directions(w)[cols]
    heights = np.exp(np.linspace(np.log(0.2), np.log(5.0), 120))  # ceiling over camera, flat part a

    def rows_for(u: np.ndarray) -> np.ndarray:  # u [..., C] = tan(-floor latitude) * a: the floor line's rows for each a
        lat = -np.arctan(u[..., None, :] / heights[:, None])
        bad = ~(u[..., None, :] > 0)
        return np.where(bad, -1, np.round(latitude_to_row(lat, h))).astype(np.int64)

    flat = _smooth(_floor_line_score(capped, rows_for(t), cols))
    i = int(np.argmax(flat))
    if i < 3 or i > len(heights) - 4:
        return None, "flat", 0.0  # the best line at the end of the range: no floor line follows the ceiling edge
    best = (np.array([[heights[i], 0.0, 0.0]]), "flat", float(flat[i]))
    baseline = float(np.median(flat))
    gable = None
    for beta in np.radians(np.arange(0.0, 180.0, 15.0)):
        n = np.array([-np.sin(beta), np.cos(beta)])
        across = d @ n
        for slope in (0.12, 0.2, 0.3, 0.45):
            for offset in (-0.6, -0.3, 0.0, 0.3, 0.6):
                # y = a - slope |n . p - offset| with p = R d on the wall: R = (a + slope*offset) / (t + slope*across)
                # on one side and (a - slope*offset) / (t - slope*across) on the other; the nearer is the wall
                u1, u2 = t + slope * across, t - slope * across
                with np.errstate(divide="ignore", invalid="ignore"):
                    lat1 = -np.arctan(u1[None, :] / (heights[:, None] + slope * offset))
                    lat2 = -np.arctan(u2[None, :] / (heights[:, None] - slope * offset))
                ok1 = (u1[None, :] > 0) & (heights[:, None] + slope * offset > 0.05)
                ok2 = (u2[None, :] > 0) & (heights[:, None] - slope * offset > 0.05)
                # the nearer wall has the lower floor line (more negative latitude)
                lat = np.where(ok1 & ok2, np.minimum(lat1, lat2), np.where(ok1, lat1, np.where(ok2, lat2, np.nan)))
                rows = np.where(np.isfinite(lat), np.round(latitude_to_row(np.nan_to_num(lat), h)), -1).astype(np.int64)
                score = _smooth(_floor_line_score(capped, rows, cols))
                j = int(np.argmax(score))
                if gable is None or score[j] > gable[2]:
                    a = heights[j]
                    planes = np.array([[a + slope * offset, -slope * n[0], -slope * n[1]],
                                       [a - slope * offset, slope * n[0], slope * n[1]]])
                    gable = (planes, "vaulted", float(score[j]))
    if gable is not None and gable[2] > 1.15 * best[2]:
        best = gable
    confidence = float(np.clip(2.0 * (best[2] - baseline) / max(best[2], 1e-9), 0.0, 1.0))
    return best[0], best[1], confidence


def horizontal_edges(rgb: np.ndarray) -> np.ndarray:
    """|d/dy| of the grey image, taken at EDGE_WIDTH (so a line is as wide, in degrees, at any input
    resolution) and resampled back to the image's size."""
    import cv2

    h, w = rgb.shape[:2]
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    if w > EDGE_WIDTH:
        grey = cv2.resize(grey, (EDGE_WIDTH, EDGE_WIDTH // 2), interpolation=cv2.INTER_AREA)
    edges = np.abs(cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3))
    return cv2.resize(edges, (w, h), interpolation=cv2.INTER_LINEAR) if w > EDGE_WIDTH else edges


def ceiling_above_walls(upper: np.ndarray, labels: np.ndarray, edges: np.ndarray, floor_lat: np.ndarray,
                        floor_seen: np.ndarray) -> np.ndarray | None:
    """A room whose walls are the ceiling's colour: the region grown from the zenith (``upper``, per
    superpixel of ``labels``) runs down the walls to the horizon and the room reads as sky. When the
    floor line predicts a ceiling edge that the image's edges confirm (ceiling_line_from_floor), at
    least CUT_HORIZON_DEG up, the grown region is cut back to it: its regions mostly below the edge
    are walls. -> the cut region, or None when nothing confirms a ceiling edge."""
    h, w = labels.shape
    k, confidence = ceiling_line_from_floor(edges, np.where(floor_seen, floor_lat, np.nan))
    if k is None or confidence < CUT_CONFIDENCE:
        return None
    with np.errstate(invalid="ignore"):
        edge_lat = np.arctan(k * np.tan(-floor_lat))
    ok = floor_seen & (floor_lat < -np.radians(2.0))
    if ok.mean() < 0.25 or np.median(edge_lat[ok]) <= np.radians(CUT_HORIZON_DEG):
        return None
    # columns without a floor line take the edge of their neighbours (furniture hides the floor there)
    idx = np.flatnonzero(ok)
    filled = np.interp(np.arange(w), idx, edge_lat[idx], period=w)
    edge_row = np.round(latitude_to_row(filled, h)).astype(np.int64)
    above = (np.arange(h)[:, None] < edge_row[None, :]).ravel().astype(np.float64)
    n = int(labels.max()) + 1
    share = np.bincount(labels.ravel(), weights=above, minlength=n) / np.maximum(np.bincount(labels.ravel(), minlength=n), 1)
    return upper & (share >= 0.5)


ROOM_LINES_CONFIDENCE = 0.2  # the joint search's peak over its median, below which it names no room lines
ROOM_LINES_CAP = 0.995  # quantile of the edges the joint search caps them at
ROOM_LINES_STEP = 0.015  # DP cost per step of the wall's distance grid between neighbouring columns (walls are smooth) ...
ROOM_LINES_JUMP = 0.12  # ... and of any larger jump (a corner seen edge-on, a doorway)


@dataclass
class RoomLines:
    floor_lat: np.ndarray  # [W] radians, the floor-wall line in every column
    ceiling_lat: np.ndarray  # [W] radians, the wall-ceiling line in every column
    ceiling_over_camera: float  # the ceiling's height over the camera, in camera heights (the search's k)
    confidence: float  # 0..1: how far the best k's score stands above the median k's


def _line_rows(edges: np.ndarray, lat: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Edge strength (the strongest of three rows) along latitudes ``lat`` [..., C] in columns ``cols`` [C]."""
    h = edges.shape[0]
    rows = np.clip(np.round(latitude_to_row(lat, h)).astype(np.int64), 1, h - 2)
    return np.maximum.reduce([edges[rows + o, cols] for o in (-1, 0, 1)])


def _smooth_path(score: np.ndarray, step: float, jump: float) -> np.ndarray:
    """[C] the state per column maximising the summed ``score`` [S, C] less ``step`` per state moved
    between neighbouring columns (``jump`` at most): a Viterbi pass over the columns."""
    s, c = score.shape
    d = np.abs(np.arange(s)[:, None] - np.arange(s)[None, :])
    cost = np.minimum(step * d, jump)
    total = score[:, 0].copy()
    back = np.zeros((c, s), np.int64)
    for j in range(1, c):
        cand = total[None, :] - cost  # [to, from]
        back[j] = np.argmax(cand, axis=1)
        total = cand[np.arange(s), back[j]] + score[:, j]
    path = np.empty(c, np.int64)
    path[-1] = int(np.argmax(total))
    for j in range(c - 1, 0, -1):
        path[j - 1] = back[j, path[j]]
    return path


def room_lines(edges: np.ndarray,  # [H, W] float, |d/dy| of the grey image (horizontal_edges)
               max_columns: int = 1024,
               ) -> RoomLines | None:
    """The floor-wall and wall-ceiling lines found together, without the grown regions: for a room whose
    floor, walls and ceiling share one colour the regions grown from the poles run past both lines to the
    horizon, but on a wall at horizontal distance R (in camera heights) the floor line is seen at
    -atan(1 / R) and the ceiling edge at atan(k / R) for the one k of the room. For each k, each column
    scores its best R by the geometric mean of the edges on both lines (one strong edge alone -- a rug's,
    a shelf's -- does not count); the k whose columns score best wins, and its R per column is smoothed
    along the columns (walls are continuous, corners and doorways jump). None: no k stands out."""
    h, w = edges.shape
    cols = np.unique(np.linspace(0, w - 1, min(w, max_columns)).round().astype(np.int64))
    capped = _capped(edges, ROOM_LINES_CAP)  # two lines are ~1.5 % of a plain room's pixels: the 98th percentile would cap them
    capped = (capped / max(float(capped.max()), 1e-9)).astype(np.float32)
    r = np.exp(np.linspace(np.log(0.35), np.log(10.0), 90))  # horizontal distance in camera heights
    k = np.exp(np.linspace(np.log(0.2), np.log(3.0), 70))  # ceiling over camera in camera heights
    floor_lat = -np.arctan(1.0 / r)  # [R]
    floor = _line_rows(capped, np.broadcast_to(floor_lat[:, None], (len(r), len(cols))), cols)  # [R, C]
    ceil_lat = np.arctan(k[:, None] / r[None, :])  # [K, R]
    ceiling = _line_rows(capped, np.broadcast_to(ceil_lat[..., None], (*ceil_lat.shape, len(cols))), cols)  # [K, R, C]
    ceiling = np.where((ceil_lat > np.radians(CEILING_EDGE_DEG[0]))[..., None], ceiling, 0.0)
    pair = np.sqrt(floor[None] * ceiling)  # [K, R, C]
    score = _smooth(pair.max(axis=1).mean(axis=1))
    best = int(np.argmax(score))
    if best < 3 or best > len(k) - 4:
        return None
    confidence = float(np.clip(2.0 * (score[best] - np.median(score)) / max(score[best], 1e-9), 0.0, 1.0))
    if confidence < ROOM_LINES_CONFIDENCE:
        return None
    path = _smooth_path(pair[best], ROOM_LINES_STEP, ROOM_LINES_JUMP)
    r_all = np.exp(np.interp(np.arange(w), cols, np.log(r[path]), period=w))
    return RoomLines(-np.arctan(1.0 / r_all), np.arctan(k[best] / r_all), float(k[best]), confidence)


def cut_at_room_lines(upper: np.ndarray,  # [n] bool, regions grown from the zenith
                      lower: np.ndarray,  # [n] bool, regions grown from the nadir
                      labels: np.ndarray,  # [H, W] int superpixels
                      edges: np.ndarray,  # [H, W] horizontal_edges
                      band_deg: float,  # degrees: a surface whose run from its pole ends this near the horizon runs on to it
                      run_gap_deg: float,  # the ceiling's run steps over breaks this short (surface_runs.run_from_top)
                      share: float,  # of the columns, at least, whose ceiling runs on to the horizon
                      ) -> tuple[np.ndarray, np.ndarray, dict] | None:
    """A room whose walls share the ceiling's colour (and often the floor's): the ceiling grown from the zenith
    runs down the walls to the horizon in many columns (and the floor grown from the nadir up them), and the room
    reads as sky or its walls stand at the horizon. There the regions beyond the wall-ceiling and floor-wall lines
    found together (``room_lines``) leave the surface. -> (upper, lower, cue), or None (too few such columns, no lines)."""
    h = labels.shape[0]
    band = np.radians(band_deg)
    floor_open = edge_latitude(run_from_bottom(lower[labels]), h) > -band  # [W] the floor runs on to the horizon
    ceiling_open = edge_latitude(run_from_top(upper[labels], run_gap_deg), h) < band
    # a floor run up the walls alone is the room layout's to correct (its walls follow the ceiling's edge where the
    # two disagree; cutting it too measured worse on the varied rooms): only a ceiling run down them needs the lines
    if ceiling_open.mean() < share:
        return None
    lines = room_lines(edges)
    if lines is None:
        return None
    rows, n = np.arange(h)[:, None] + 0.5, len(upper)
    beyond_floor = floor_open & (rows < latitude_to_row(lines.floor_lat, h))
    beyond_ceiling = ceiling_open & (rows > latitude_to_row(lines.ceiling_lat, h) + 1.0)
    cue = {"cue": "room lines", "ceiling_over_camera": round(lines.ceiling_over_camera, 3), "confidence": round(lines.confidence, 3),
           "floor_columns": round(float(floor_open.mean()), 3), "ceiling_columns": round(float(ceiling_open.mean()), 3),
           "note": "the ceiling ran on down the walls to the horizon (walls of its colour): it and the floor are cut at "
                   "the floor and ceiling lines found together in the image's edges"}
    return upper & (region_share(labels, beyond_ceiling, n) < 0.5), lower & (region_share(labels, beyond_floor, n) < 0.5), cue
