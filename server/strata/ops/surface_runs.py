"""Where the floor and the ceiling end in each column of an equirectangular image.

The depth prior grows the ceiling from the zenith and the floor from the nadir, then reads each
column's floor contact and ceiling edge as the end of the run of the grown surface from the pole.
A thin break in that run -- a cove's lighting strip across the ceiling, the darker threads of a
patterned carpet -- would end it there, though the same surface carries on past the break: the
ceiling edge read at a cove 60 degrees up, the floor contact 30 cm from the camera. So a run steps
over a break of at most ``gap`` rows after which the surface resumes for ``resume`` rows, and small
islands of something else wholly inside the floor (the carpet's pattern, not a rug or furniture,
which reach the walls or are larger) join the floor.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def _next_row(mask: np.ndarray, value: bool) -> np.ndarray:
    """[H + 1, W] the first row r' >= r where ``mask`` [H, W] equals ``value`` (H where none; row H is all H)."""
    h, w = mask.shape
    rows = np.where(mask == value, np.arange(h)[:, None], h)
    out = np.full((h + 1, w), h, np.int64)
    out[:h] = np.minimum.accumulate(rows[::-1], axis=0)[::-1]
    return out


def run_from_top(mask: np.ndarray,  # [H, W] bool, the surface grown from the top row (an ERP image's rows span 180 degrees)
                 gap_deg: float = 0.0,  # degrees: a break this short is stepped over ...
                 resume: float = 2.0,  # ... when the surface then carries on for this many times as long
                 ) -> np.ndarray:  # [W] one past the last row of the run of True touching the top
    gap = int(round(gap_deg / 180.0 * mask.shape[0]))
    return run_rows(mask, gap, max(1, int(round(resume * gap))))


def run_rows(mask: np.ndarray, gap: int, resume: int) -> np.ndarray:
    """``run_from_top`` in rows: [W] one past the last row of the run of True from the top of ``mask``
    [H, W], stepping over breaks of at most ``gap`` rows followed by ``resume`` rows of True."""
    h, w = mask.shape
    next_false = _next_row(mask, False)
    end = next_false[0].copy()
    if gap <= 0:
        return end
    next_true = _next_row(mask, True)
    cum = np.vstack([np.zeros((1, w), np.int64), np.cumsum(mask, axis=0)])  # cum[r]: True rows above r
    cols = np.arange(w)
    while True:
        live = (end > 0) & (end < h)  # a run that never started (end 0) has nothing to carry on
        c, e = cols[live], end[live]
        s = next_true[e, c]
        stop = s + resume
        ok = (s - e <= gap) & (stop <= h)
        ok[ok] &= cum[stop[ok], c[ok]] - cum[s[ok], c[ok]] == resume
        if not ok.any():
            return end
        end[c[ok]] = next_false[s[ok], c[ok]]


def run_from_bottom(mask: np.ndarray, gap_deg: float = 0.0, resume: float = 2.0) -> np.ndarray:
    """[W] first row (from the top) of the run of True touching the bottom of ``mask`` [H, W], stepping
    over breaks as ``run_from_top`` does."""
    return mask.shape[0] - run_from_top(mask[::-1], gap_deg, resume)


def floor_islands(lower_px: np.ndarray,  # [H, W] bool, the floor grown from the nadir
                  max_share: float,  # of the image's pixels: a larger island is furniture or a rug
                  max_aspect: float = 4.0,  # columns over rows: a wider island is a line (the floor's end), not pattern
                  ) -> np.ndarray:  # [H, W] bool, the islands
    """Pixels of what is not floor, in pieces wholly below the horizon and enclosed by the floor (the image's
    seam joins its two ends), each smaller than ``max_share`` of the image: texture, not something standing."""
    h, w = lower_px.shape
    if max_share <= 0:
        return np.zeros_like(lower_px)
    lab, n = ndimage.label(~lower_px)
    if n == 0:
        return np.zeros_like(lower_px)
    rows = np.flatnonzero((lab[:, 0] > 0) & (lab[:, -1] > 0))
    graph = coo_matrix((np.ones(len(rows)), (lab[rows, 0], lab[rows, -1])), shape=(n + 1, n + 1))
    _, comp = connected_components(graph, directed=False)  # the pieces the seam cuts are one
    comp_px = comp[lab]
    size = np.bincount(comp_px.ravel(), weights=(lab > 0).ravel(), minlength=comp.max() + 1)
    reaches_up = np.zeros(comp.max() + 1, bool)
    reaches_up[np.unique(comp_px[: h // 2 + 1][lab[: h // 2 + 1] > 0])] = True  # at or above the horizon: walls, standing things
    rr, cc = np.nonzero(lab > 0)
    k = comp_px[rr, cc]
    bottom = np.zeros(len(size), np.int64)
    np.maximum.at(bottom, k, rr)
    top = np.full(len(size), h, np.int64)
    np.minimum.at(top, k, rr)
    cols_span = np.bincount(np.unique(k * w + cc) // w, minlength=len(size))  # columns each piece covers
    # a long low streak is a line the floor ends at (a drain channel along the wall, a skirting), not a blob of pattern
    flat = cols_span > max_aspect * (bottom - top + 1)
    island = (size < max_share * lower_px.size) & ~reaches_up & ~flat
    return (lab > 0) & island[comp_px]


def region_share(labels: np.ndarray,  # [H, W] int superpixel labels
                 mask: np.ndarray,  # [H, W] bool
                 n: int) -> np.ndarray:  # [n] share of each region's pixels in ``mask``
    count = np.bincount(labels.ravel(), minlength=n)
    return np.bincount(labels.ravel(), weights=mask.ravel().astype(np.float64), minlength=n) / np.maximum(count, 1)
