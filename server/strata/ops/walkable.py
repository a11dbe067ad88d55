"""Where a person can stand: a grid on the floor plane built from the geometry seen at the capture point.

The world frame is RUB with the capture camera at the origin, so the floor is the plane
y = -camera_height. A cell is *seen floor* when the panorama pixel looking at the cell's centre on
that plane sees a floor point there (looked up cell -> pixel, so distant floor leaves no radial gaps);
a cell is *blocked* when a surface point between ``block_low`` above the floor and ``block_high``
above the camera falls in it (walls, furniture; ceiling and sky never block). The walkable region is
the 4-connected component of the camera's cell among seen-floor cells farther than ``body_radius``
from every blocked cell. Indoors, floor whose end nothing seen in the image marks (the floor region grown up a
wall of its colour, only the room layout's wall ending it) counts only as far as the seen ends either side
(``floor_runs``). Its scene.json encoding is ``strata.bundle.walkable`` (SPEC.md "scene.json").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from .depth_prior import CEILING, GROUND, SKY
from .erp import directions_to_erp, edge_latitude, erp_pixel_directions
from .room_edges import CEILING_EDGE_DEG
from .surface_runs import run_from_top


@dataclass(frozen=True)
class WalkableConfig:
    enabled: bool = True  # False: the build writes no ``walkable`` field
    cell: float = 0.1  # metres per grid cell
    max_extent_indoor: float = 40.0  # metres: the grid's side is at most this indoors
    max_extent_outdoor: float = 60.0  # ... and this outdoors
    block_low: float = 0.15  # metres above the floor: lower points are floor clutter (rugs, thresholds) one steps over
    block_high: float = 0.2  # metres above the camera: higher points (lamps, shelves, the ceiling) are over one's head
    body_radius: float = 0.25  # metres a walker keeps from every blocked cell
    floor_tolerance: float = 0.1  # metres: a point this close to the floor plane is seen floor, whatever its class
    ground_slope: float = 0.05  # estimated floors tilt: a GROUND pixel counts as floor up to this x its horizontal distance
    close_radius: float = 0.15  # metres: seen floor is closed morphologically (gaps behind chair legs, thin poles)
    open_radius: float = 0.15  # metres: free corridors narrower than twice this (beyond the body radius) are cut:
    # floor seen far through a few columns where the depth stage lost a wall, not a doorway (0.8 m doors still pass)
    min_area: float = 1.0  # square metres; a smaller region comes with a note
    speckle_fraction: float = 3e-4  # of the image's pixels: a smaller blocking blob that also ...
    speckle_rise: float = 0.3  # ... spans less height than this (metres) is texture the depth stage mistook for an object
    max_floor_run: float = 12.0  # metres, indoors: a floor end farther than this is not seen (a room's floor ends at a wall
    # seen well below the horizon; farther, it is a wall of the floor's colour read as floor: see floor_runs)
    wall_agree: float = 1.25  # a floor run the layout's wall ends counts as seen where the ceiling's edge is this near that wall (ratio)
    min_clip_deg: float = 2.0  # degrees of azimuth: fewer columns together whose floor's end is unseen are left as seen

    def validate(self) -> None:
        checks = {"cell": 0.01 <= self.cell <= 1.0, "body_radius": 0.0 <= self.body_radius <= 2.0,
                  "max_extent_indoor": self.cell * 3 <= self.max_extent_indoor <= 500.0,
                  "max_extent_outdoor": self.cell * 3 <= self.max_extent_outdoor <= 500.0,
                  "block_low": 0.0 <= self.block_low <= 2.0, "block_high": -2.0 <= self.block_high <= 5.0,
                  "floor_tolerance": 0.0 <= self.floor_tolerance <= 1.0, "ground_slope": 0.0 <= self.ground_slope <= 1.0,
                  "close_radius": 0.0 <= self.close_radius <= 2.0, "open_radius": 0.0 <= self.open_radius <= 2.0,
                  "min_area": self.min_area >= 0.0,
                  "speckle_fraction": 0.0 <= self.speckle_fraction <= 0.01, "speckle_rise": 0.0 <= self.speckle_rise <= 5.0,
                  "max_floor_run": self.max_floor_run > 0.0, "wall_agree": self.wall_agree >= 1.0,
                  "min_clip_deg": 0.0 <= self.min_clip_deg <= 90.0}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"walkable.{name}: {getattr(self, name)} is out of range")


@dataclass
class WalkableRegion:
    plane_y: float  # metres: the floor plane, y = -camera_height
    cell: float  # metres per cell
    origin: tuple[float, float]  # (x0, z0): world coordinates of the grid's minimum corner
    cells: np.ndarray  # [nz, nx] bool, row j is z0 + (j + 0.5) * cell, column i is x0 + (i + 0.5) * cell
    outline: list[list[list[float]]]  # polygons of [x, z] (outer boundaries and holes), for display
    camera_height: float  # metres above the floor
    note: str | None = None
    debug: dict = field(default_factory=dict)  # full-grid seen / blocked / origin, for pictures and tests

    @property
    def area_m2(self) -> float:
        return float(self.cells.sum()) * self.cell * self.cell

    def contains(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:  # [...] world metres -> [...] bool
        i = np.floor((np.asarray(x, np.float64) - self.origin[0]) / self.cell).astype(np.int64)
        j = np.floor((np.asarray(z, np.float64) - self.origin[1]) / self.cell).astype(np.int64)
        nz, nx = self.cells.shape
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < nz)
        out = np.zeros(np.shape(i), bool)
        out[inside] = self.cells[j[inside], i[inside]]
        return out


def _disk(radius_cells: float) -> np.ndarray:
    r = int(math.ceil(radius_cells))
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return (x * x + y * y) <= radius_cells * radius_cells + 1e-9


def walkable_region(background_depth: np.ndarray,  # [H, W] float32 radial metres, layer 0 (the completed background)
                    foreground_depth: np.ndarray,  # [H, W] float32 radial metres, the reference panorama's depth
                    classes: np.ndarray,  # [H, W] uint8 strata.ops.depth_prior class per pixel
                    camera_height: float,  # metres above the floor
                    indoor: bool,
                    config: WalkableConfig = WalkableConfig(),
                    ) -> WalkableRegion:
    config.validate()
    fg = np.asarray(foreground_depth, np.float64)
    bg = np.asarray(background_depth, np.float64)
    if fg.ndim != 2 or bg.shape != fg.shape or np.shape(classes) != fg.shape:
        raise ValueError(f"walkable: depth maps and classes must share one [H, W] shape, got {bg.shape}, {fg.shape}, {np.shape(classes)}")
    if not (math.isfinite(camera_height) and camera_height > 0):
        raise ValueError(f"walkable: camera_height {camera_height} must be > 0 metres")
    h_img, w_img = fg.shape
    cam_h = float(camera_height)
    dirs = erp_pixel_directions(w_img, h_img)  # [H, W, 3]
    horiz_dir = np.hypot(dirs[..., 0], dirs[..., 2])
    ground = classes == GROUND
    # seen floor, per pixel: a point on the floor plane (GROUND pixels may sit a little off it, more with distance)
    fg_height = fg * dirs[..., 1] + cam_h
    fg_horiz = fg * horiz_dir
    tol = np.where(ground, config.floor_tolerance + config.ground_slope * fg_horiz, config.floor_tolerance)
    floor_px = (dirs[..., 1] < -1e-3) & (fg_height <= tol) & (ground | (fg_height >= -tol))

    half_cap = 0.5 * (config.max_extent_indoor if indoor else config.max_extent_outdoor)
    plane_r = np.where(floor_px, cam_h * horiz_dir / np.maximum(-dirs[..., 1], 1e-9), 0.0)
    half = float(np.clip(plane_r.max() + 2 * config.cell, 4 * config.cell, half_cap))
    k = int(math.ceil(half / config.cell - 0.5))
    n = 2 * k + 1  # odd, so the camera stands at the centre of cell (k, k)
    x0 = z0 = -(k + 0.5) * config.cell
    centres = x0 + (np.arange(n) + 0.5) * config.cell
    cz, cx = np.meshgrid(centres, centres, indexing="ij")  # [n, n] row = z, column = x

    u, v = directions_to_erp(np.stack([cx, np.full_like(cx, -cam_h), cz], -1), w_img, h_img)
    ui = np.mod(np.rint(u).astype(np.int64), w_img)
    vi = np.clip(np.rint(v).astype(np.int64), 0, h_img - 1)
    seen = floor_px[vi, ui]
    runaway, reach = floor_runs(floor_px, fg_horiz, classes, cam_h, config) if indoor else (np.zeros(w_img, bool), np.full(w_img, np.inf))
    if runaway.any():
        seen &= ~(runaway[ui] & (np.hypot(cx, cz) > reach[ui]))

    blocked = np.zeros((n, n), bool)
    not_over = ~np.isin(classes, (SKY, CEILING))
    for depth in (bg, fg):
        height = depth * dirs[..., 1] + cam_h
        hx, hz = depth * dirs[..., 0], depth * dirs[..., 2]
        hr = np.hypot(hx, hz)
        low = np.where(ground, np.maximum(config.block_low, config.ground_slope * hr + config.floor_tolerance), config.block_low)
        # nothing stands where the photographer stood: points that close are the tripod or the camera's own body
        mask = not_over & (height >= low) & (height <= cam_h + config.block_high) & (hr > config.body_radius)
        mask = _without_speckles(mask, height, config)
        ix = np.floor((hx[mask] - x0) / config.cell).astype(np.int64)
        iz = np.floor((hz[mask] - z0) / config.cell).astype(np.int64)
        keep = (ix >= 0) & (ix < n) & (iz >= 0) & (iz < n)
        blocked[iz[keep], ix[keep]] = True

    around_camera = cx * cx + cz * cz <= config.body_radius ** 2
    seen |= around_camera  # the floor under the photographer's feet exists, whatever the nadir shows
    if config.close_radius > 0:
        pad = int(math.ceil(config.close_radius / config.cell)) + 1
        closed = ndimage.binary_closing(np.pad(seen, pad), structure=_disk(config.close_radius / config.cell))
        seen_closed = closed[pad:-pad, pad:-pad] | seen
    else:
        seen_closed = seen
    if blocked.any():
        clearance = ndimage.distance_transform_edt(~blocked) * config.cell
        free = clearance > config.body_radius
    else:
        free = np.ones((n, n), bool)
    allowed = seen_closed & free
    if config.open_radius > 0:
        pad = int(math.ceil(config.open_radius / config.cell)) + 1
        opened = ndimage.binary_opening(np.pad(allowed, pad), structure=_disk(config.open_radius / config.cell))[pad:-pad, pad:-pad]
        # where the photographer stood it stays open, however narrow: the walker starts there
        allowed = opened | (allowed & (cx * cx + cz * cz <= (2 * config.body_radius) ** 2))
    allowed[k, k] = True
    labels, _ = ndimage.label(allowed)  # the default structure is 4-connected
    region = labels == labels[k, k]

    note = None
    if runaway.any():
        note = f"indoors nothing seen ends the floor in {100 * runaway.mean():.1f} % of the columns (a wall of the floor's colour read as floor): " \
               "there it counts only as far as the nearer seen end either side"
    area = float(region.sum()) * config.cell ** 2
    if area < config.min_area:
        reason = "no floor seen around the capture point" if not floor_px.any() else "the seen floor near the capture point is enclosed by obstacles"
        note = f"almost nothing is walkable ({area:.2f} m^2): {reason}; the walker stays at the capture point" + (f"; {note}" if note else "")
    rows, cols = np.nonzero(region)
    j0, j1 = max(0, rows.min() - 1), min(n, rows.max() + 2)
    i0, i1 = max(0, cols.min() - 1), min(n, cols.max() + 2)
    crop = region[j0:j1, i0:i1]
    origin = (x0 + i0 * config.cell, z0 + j0 * config.cell)
    return WalkableRegion(-cam_h, config.cell, (round(float(origin[0]), 6), round(float(origin[1]), 6)), crop,
                          region_outline(crop, origin, config.cell), cam_h, note,
                          {"seen": seen, "blocked": blocked, "region": region, "origin": (x0, z0), "runaway": runaway, "reach": reach})


def floor_runs(floor_px: np.ndarray,  # [H, W] bool, pixels seeing the floor plane
               horiz: np.ndarray,  # [H, W] float64 horizontal metres from the camera of each pixel's point
               classes: np.ndarray,  # [H, W] uint8 strata.ops.depth_prior class per pixel
               cam_h: float,  # metres above the floor
               config: WalkableConfig) -> tuple[np.ndarray, np.ndarray]:
    """Indoors, how far the seen floor counts in each column. The floor's end is *seen* where something
    other than floor stands just above it in the image, or the floor class above it ends below the
    horizon (at something seen: furniture the prior took for floor), or the ceiling's edge (read well
    above the horizon) stands over it within ``wall_agree``; it is not where the floor class runs on to
    the horizon and only the room layout's wall ended the floor -- a wall of the floor's colour read as
    floor -- nor farther than ``max_floor_run``. A column counts all its floor when its farthest floor's end is seen, else as far as
    the farthest floor end seen in it, else as far as the nearer seen end in the columns either side.
    -> ([W] columns clipped, [W] metres they count to (inf elsewhere))."""
    h, w = floor_px.shape
    cols = np.arange(w)
    ceiling_end = run_from_top(classes == CEILING)  # one past the ceiling's last row from the zenith
    # an edge read near the horizon places no wall (room_edges reads ceiling edges from CEILING_EDGE_DEG up)
    high = edge_latitude(ceiling_end, h) >= np.radians(CEILING_EDGE_DEG[0])
    ceiling_r = np.where((ceiling_end > 0) & high, horiz[np.clip(ceiling_end - 1, 0, h - 1), cols], np.inf)

    # the top edge of each run of floor pixels in a column, and whether something seen ends it there
    edge = np.zeros_like(floor_px)
    edge[1:] = floor_px[1:] & ~floor_px[:-1]
    above = np.zeros_like(classes)
    above[1:] = classes[:-1]
    agree = np.abs(np.log(np.maximum(ceiling_r[None, :], 1e-6) / np.maximum(horiz, 1e-6))) <= np.log(config.wall_agree)
    # where the floor class itself ends above each pixel: a run of it reaching on to the horizon is a wall read as floor
    rows = np.arange(h)[:, None]
    last_other = np.maximum.accumulate(np.where(classes != GROUND, rows, -1), axis=0)
    ground_end = np.zeros((h, w), np.int64)
    ground_end[1:] = last_other[:-1] + 1  # the first row of the floor class's run that holds the row above
    lat_end = edge_latitude(ground_end, h)
    with np.errstate(divide="ignore"):
        ground_r = np.where(lat_end < 0, cam_h / np.tan(np.maximum(-lat_end, 1e-9)), np.inf)
    seen_edge = edge & ((above != GROUND) | (ground_r <= config.max_floor_run) | agree) & (horiz <= config.max_floor_run)
    has = floor_px.any(axis=0)
    top = np.where(has, floor_px.argmax(axis=0), 0)  # the topmost floor pixel: the farthest floor
    far_seen = has & seen_edge[top, cols]
    seen_r = np.where(seen_edge, horiz, -np.inf).max(axis=0)  # [W] the farthest floor end seen in each column
    clipped = has & ~far_seen
    k = max(1, int(round(config.min_clip_deg / 360.0 * w)))  # a wall spans degrees; a column or two is an edge's misread pixel
    clipped = ndimage.binary_opening(np.concatenate([clipped[-k:], clipped, clipped[:k]]), np.ones(k, bool))[k:-k]
    known = far_seen | (seen_r > 0)
    if not clipped.any() or not known.any():
        return np.zeros(w, bool), np.full(w, np.inf)  # nothing unseen, or nothing seen to measure by: left as seen
    idx = np.flatnonzero(known)
    ref = np.where(far_seen, horiz[top, cols], seen_r)[idx]
    after = np.searchsorted(idx, cols) % len(idx)  # the next column whose end was seen, round the seam
    either_side = np.minimum(ref[after], ref[after - 1])  # ... and the one before
    reach = np.where(~clipped, np.inf, np.where(seen_r > 0, seen_r, either_side))
    return clipped, reach


def _without_speckles(mask: np.ndarray,  # [H, W] bool, blocking pixels
                      height: np.ndarray,  # [H, W] float64 metres above the floor
                      config: WalkableConfig) -> np.ndarray:
    """Drop blobs that are both small in the image and flat in height: patterned rugs and floor texture
    that the depth stage lifted a few centimetres (they would wall the camera in)."""
    if config.speckle_fraction <= 0 or not mask.any():
        return mask
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    flat = labels.ravel()
    hi = np.full(count, -np.inf)
    lo = np.full(count, np.inf)
    np.maximum.at(hi, flat, height.ravel())
    np.minimum.at(lo, flat, height.ravel())
    small = stats[:, cv2.CC_STAT_AREA] < config.speckle_fraction * mask.size
    drop = small & (hi - lo < config.speckle_rise)
    drop[0] = False  # the background label (not blocking anyway)
    return mask & ~drop[labels]


def region_outline(cells: np.ndarray, origin: tuple[float, float], cell: float, epsilon_cells: float = 0.75) -> list[list[list[float]]]:
    """Polygons [[x, z], ...] through the centres of the region's boundary cells (outer rings and holes), simplified."""
    grid = np.pad(cells.astype(np.uint8), 1)
    contours, _ = cv2.findContours(grid, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for c in contours:
        c = cv2.approxPolyDP(c, epsilon_cells, True).reshape(-1, 2).astype(np.float64) - 1.0
        out.append([[round(float(origin[0] + (p[0] + 0.5) * cell), 4), round(float(origin[1] + (p[1] + 0.5) * cell), 4)] for p in c])
    return out
