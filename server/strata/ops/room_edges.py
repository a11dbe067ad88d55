"""The room's lines found in the image's horizontal edges, where the grown regions stop short.

On a wall at any distance R the ceiling edge is seen at atan(y_c / R) and the floor line at
-atan(h / R): either line predicts the other, up to the ceiling's height over the camera's. Searching
that height (and, for a gable, the ridge) for the prediction that runs along the strongest
horizontal edges finds the floor line past a rug or a tile seam (``ceiling_from_floor_line``, the
room layout's first ceiling) and the ceiling edge of a room whose walls are the ceiling's colour
(``ceiling_line_from_floor``, ``ceiling_above_walls``: the depth prior's cut of the grown ceiling).
"""

from __future__ import annotations

import numpy as np

from .erp import column_directions, latitude_to_row

CEILING_EDGE_DEG = (4.0, 80.0)  # ceiling edges read between these latitudes (nearer the horizon or the zenith: no edge)
CUT_HORIZON_DEG = 5.0  # a ceiling edge the image's edges confirm may stand this low (a high camera under low eaves)
CUT_CONFIDENCE = 0.5
EDGE_WIDTH = 1024  # the floor / ceiling line searches read edges at this resolution, whatever the input's


def ceiling_tangents(ceiling_lat: np.ndarray) -> np.ndarray:
    """[W] tan(latitude) of the ceiling edge where it is read (CEILING_EDGE_DEG), NaN elsewhere."""
    lo, hi = np.radians(CEILING_EDGE_DEG)
    with np.errstate(invalid="ignore"):
        return np.where((ceiling_lat > lo) & (ceiling_lat < hi), np.tan(ceiling_lat), np.nan)


def _capped(edges: np.ndarray) -> np.ndarray:
    """Edges capped at their 98th percentile: a few very strong ones (a lamp, a window) do not outvote a line."""
    return np.minimum(edges, np.quantile(edges, 0.98) + 1e-6)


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
