"""Geometric depth priors for an equirectangular image (no learned model, no ground truth).

The scene is read as the classic "geometric context" of a panorama:
- the *upper* region (grown from the zenith over smooth, similar superpixels) is sky outdoors or the ceiling indoors;
  the *lower* region (grown from the nadir, carried on beyond a rug) is the floor / ground plane, whose depth follows
  from the camera height: d = h / sin(-latitude);
- indoors or out: a blue zenith is sky; a room is a ceiling ending high above the horizon all round (cut back to the
  ceiling edge the floor line predicts, when walls and ceiling share a colour) with walls found near by; the room's
  *layout* -- walls at any angles, the ceiling's planes and the camera height from the floor-ceiling ratio and a
  doorway's height (``strata.ops.scale_cues``) -- comes from ``strata.ops.room_layout``, a Manhattan box
  (``strata.ops.manhattan``) being the fallback; outdoors a facade's door gives it (``strata.ops.facade_doors``);
- everything else is vertical structure standing on the ground: a group of regions takes the horizontal distance of
  its contact with the floor (d = r / cos(latitude)), or, with no contact, that of the group it stands on; indoors,
  regions coloured like the walls and touching the ceiling are the walls themselves.

Scale is metric under the camera height the cues settle on (measured, given, from the prompt, or the default -- each
said in ``PriorResult.cues``); everything is returned with the per-pixel class, so later stages (segmentation, layer
completion) can use the layout as the background envelope.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from . import facade_doors, outdoor_prior, room_edges, room_layout, scale_cues
from .erp import edge_latitude, erp_latitudes, erp_longitudes, erp_pixel_directions
from .manhattan import box_depth, box_lines, box_surface, fit_room
from .superpixels import RegionStats, adjacency, region_stats, slic_labels
from .superpixels import grow_regions as _grow, region_components as _components
from .surface_runs import floor_islands, region_share, run_from_bottom, run_from_top

SKY, GROUND, CEILING, WALL, VERTICAL = 0, 1, 2, 3, 4
CLASS_NAMES = ("sky", "ground", "ceiling", "wall", "vertical")


@dataclass(frozen=True)
class PriorParams:
    camera_height: float | None = None  # metres above the floor / ground; None: measured indoors (room_layout), else the default
    default_camera_height: float = 1.6  # metres, when nothing in the image says otherwise (outdoors, a room with no ceiling edge)
    default_camera_source: str | None = None  # where a non-standard default came from (e.g. "the prompt says 'from a balcony'")
    sky_distance: float = 1500.0  # metres given to sky pixels (the viewer's sky dome radius)
    max_distance: float = 500.0  # metres; nothing but sky is placed farther
    scene: str = "auto"  # "auto" | "indoor" | "outdoor"
    region_size: int = 0  # SLIC region size in pixels; 0: width / 96
    grow_delta_e: float = 7.0  # CIELAB distance between neighbouring regions that keeps a grown surface together
    grow_texture: float = 14.0  # regions rougher than this (RMS Lab) do not join the sky / ceiling
    outdoor_horizon_deg: float = 12.0  # outdoors if the upper region reaches below this latitude in most columns
    default_room_height: float = 2.7  # metres: the wall-height prior (flat ceiling, or the eaves) that turns the measured floor-ceiling ratio into metres
    door_cue: bool = True  # indoors, a door's height as a second scale cue, combined with the floor-ceiling ratio (strata.ops.scale_cues)
    facade_doors: bool = True  # outdoors, a door in a facade sets the camera height where nothing else does (strata.ops.facade_doors)
    max_room_size: float = 30.0  # metres; floor contacts farther than this are not walls of a room
    walls: str = "polygon"  # "polygon": walls at any angles and the ceiling's planes (room_layout) | "box": one Manhattan box
    outdoor_sky: str = "regrown"  # outdoors: "regrown" (the sky regrown with its own texture and step, its fringe pixels) | "grown" (as grown with the room tolerances)
    ground_tilt: bool = True  # outdoors: read the ground's tilt from its horizon (else level ground)
    seed_lat_deg: float = 1.0  # degrees: the regions grown from the zenith / nadir keep their centres this far from the horizon
    horizon_band_deg: float = 3.0  # degrees: regions centred this near the horizon join whichever surface continues into them
    run_gap_deg: float = 3.0  # degrees: the runs of floor and ceiling from the poles step over a thin break (a cove's strip, a carpet's pattern) this short, when the surface carries on twice as far beyond it
    floor_island_share: float = 0.0015  # of the image: smaller pieces of something else wholly inside the floor below the horizon are floor (a carpet's pattern)
    room_lines_share: float = 0.25  # share of the columns whose ceiling runs on to within horizon_band_deg of the horizon, from which the room's lines found in the edges cut it and the floor (walls of their colour)
    floor_min_cover: float = 0.4  # share of the azimuth a one-colour surface below the horizon, touching the floor, runs round to be more floor (beyond a rug), not furniture
    zenith_band: float = 0.2  # share of the rows, from the top, whose median CIELAB b* is the zenith's colour
    blue_sky_b: float = -5.0  # CIELAB b* of the zenith at or below which the upper region is sky (clear skies -8 .. -36, ceilings 0 .. +8 here)
    ceiling_line_min_deg: float = 2.0  # degrees: the Manhattan box placed from the ceiling line reads edges at least this high
    box_ceiling_lat_deg: tuple[float, float] = (5.0, 80.0)  # degrees: the box's ceiling height is read from ceiling edges between these latitudes
    min_ceiling_y: float = 0.3  # metres above the camera, at least, for a ceiling read from the image
    no_room_radius: float = 2.5  # metres: the walls of a room whose walls were not found (or misread) stand this far round the camera (a room 5 m across)
    contact_share: float = 0.3  # a standing region meeting the floor along less than this share of its bottom edge takes the distance of what it stands on
    ground_below_deg: float = 0.2  # degrees: a flat wide surface (water, a path, a sidewalk) lies wholly below the horizon by this much ...
    ground_min_arc_deg: float = 20.0  # degrees: ... spans at least this much azimuth ...
    ground_aspect: float = 4.0  # ... and is this many times wider (in angle) than tall
    unsupported: str = "beside"  # outdoors, structure on nothing known: "beside" (a standing neighbour's distance, outdoor_prior.unsupported_distance, else max_distance) | "far" (max_distance)
    horizon_contacts: bool = True  # outdoors, an object of one colour seen partly against the far ground takes one distance (outdoor_prior.horizon_contacts) ...
    firm_contact_deg: float = 2.0  # degrees: ... a contact at least this far below the horizon is firm (half a row of error moves it by under 20 % at 512 px) ...
    haze_delta_e: float = 12.0  # ... and an object within this CIELAB distance of the sky's colour just above the horizon is hazed (aerial perspective): far, unless it meets the ground itself
    horizon_sky_deg: float = 10.0  # degrees: the sky's regions centred between the horizon and this latitude give that colour
    on_wall: float = 0.97  # indoors, regions standing on nothing known hang on the wall, this share of its depth in front of the camera
    min_depth: float = 0.05  # metres: the nearest depth the prior returns


@dataclass
class PriorResult:
    depth: np.ndarray  # [H, W] float32 radial metres
    layout: np.ndarray  # [H, W] float32 depth of the enclosing surfaces (floor, walls, ceiling, ground, sky)
    surfaces: np.ndarray  # [H, W] uint8 which enclosing surface each ray meets (indoor: floor, ceiling, 4 walls; outdoor: ground, sky)
    classes: np.ndarray  # [H, W] uint8, one of SKY..VERTICAL
    labels: np.ndarray  # [H, W] int32 superpixels used
    indoor: bool
    room: dict | None  # the room's walls, ceiling planes and cues (room_layout.RoomLayout.describe), indoors
    camera_height: float = 1.6  # metres above the floor / ground, as used
    cues: list[dict] = field(default_factory=list)  # how the camera height (and the room) were decided, with confidences


latitudes, longitudes = erp_latitudes, erp_longitudes  # the prior's names for ops.erp's rows and columns


def _standing_distance(labels: np.ndarray, other: np.ndarray, floor_top: np.ndarray, contact_r: np.ndarray,
                       row_max: np.ndarray, contact_share: float) -> np.ndarray:
    """Horizontal distance of each standing region: the median floor contact of the columns where it
    meets the floor, or else (or when it meets the floor along less than ``contact_share`` of its
    bottom edge) the weighted median of the regions it stands on. NaN: stands on nothing known."""
    h, w = labels.shape
    n = len(other)
    cols = np.flatnonzero((floor_top > 0) & (floor_top < h) & np.isfinite(contact_r))
    above = labels[floor_top[cols] - 1, cols]
    keep = other[above]
    contacts: dict[int, list[float]] = {}
    for reg, r in zip(above[keep], contact_r[cols[keep]]):
        contacts.setdefault(int(reg), []).append(float(r))
    a, b = labels[:-1].ravel(), labels[1:].ravel()
    edge = (a != b) & other[a]
    keys, counts = np.unique(a[edge].astype(np.int64) * n + b[edge], return_counts=True)
    below: dict[int, list[tuple[int, int]]] = {}
    for key, cnt in zip(keys, counts):
        below.setdefault(int(key // n), []).append((int(key % n), int(cnt)))
    region_r = np.full(n, np.nan)
    order = [int(i) for i in np.argsort(-row_max) if other[i]]
    for _ in range(3):
        for reg in order:
            edges = below.get(reg, [])
            total = sum(c for _, c in edges) or 1
            if reg in contacts and len(contacts[reg]) >= contact_share * total:
                region_r[reg] = float(np.median(contacts[reg]))
                continue
            vals = [(region_r[j], c) for j, c in edges if other[j] and np.isfinite(region_r[j])]
            vals += [(r, 1) for r in contacts.get(reg, [])]
            if not vals:
                continue
            v = np.array([x for x, _ in vals])
            wts = np.array([c for _, c in vals], np.float64)
            srt = np.argsort(v)
            cum = np.cumsum(wts[srt])
            region_r[reg] = float(v[srt][np.searchsorted(cum, 0.5 * cum[-1])])
    return region_r


def _contact_distance(floor_lat: np.ndarray, cam_h: float, max_distance: float) -> np.ndarray:
    """[W] horizontal metres to where each column's floor ends, for a camera ``cam_h`` up (inf: no edge)."""
    with np.errstate(divide="ignore"):
        r = np.where(floor_lat < -np.radians(room_layout.CONTACT_MIN_DEG), cam_h / np.tan(-floor_lat), np.inf)
    return np.minimum(r, max_distance)


def _similar(pairs: np.ndarray, stats: RegionStats, delta_e: float) -> np.ndarray:
    """[len(pairs)] the two regions' mean CIELAB colours are within ``delta_e``."""
    return np.linalg.norm(stats.lab[pairs[:, 0]] - stats.lab[pairs[:, 1]], axis=1) < delta_e


def _grow_surfaces(labels: np.ndarray, stats: RegionStats, pairs: np.ndarray, centre_lat: np.ndarray,
                   params: "PriorParams") -> tuple[np.ndarray, np.ndarray]:
    """The upper (sky / ceiling) and lower (floor / ground) surfaces, per region: grown from the zenith
    and the nadir over neighbours of similar colour (the upper one only over smooth ones), the horizon's
    own regions joining whichever continues into them, the floor carried on beyond a rug."""
    n = len(stats.count)
    top_seeds = np.zeros(n, bool)
    top_seeds[np.unique(labels[0])] = True
    bottom_seeds = np.zeros(n, bool)
    bottom_seeds[np.unique(labels[-1])] = True
    seed_lat = np.radians(params.seed_lat_deg)
    upper = _grow(top_seeds, pairs, stats, centre_lat > seed_lat, params.grow_delta_e, params.grow_texture)
    lower = _grow(bottom_seeds, pairs, stats, centre_lat < -seed_lat, params.grow_delta_e, None)
    band = np.abs(centre_lat) <= np.radians(params.horizon_band_deg)
    upper = _grow(upper, pairs, stats, upper | (band & ~lower & (centre_lat >= 0)), params.grow_delta_e, params.grow_texture)
    lower = _grow(lower, pairs, stats, lower | (band & ~upper & (centre_lat < 0)), params.grow_delta_e, None)
    lower = _floor_around(lower, upper, labels, pairs, stats, params.grow_delta_e, params.floor_min_cover)
    return upper, lower | (region_share(labels, floor_islands(lower[labels], params.floor_island_share), n) > 0.5)


def _floor_around(lower: np.ndarray, upper: np.ndarray, labels: np.ndarray, pairs: np.ndarray, stats: RegionStats,
                  delta_e: float, min_cover: float) -> np.ndarray:
    """The floor beyond a rug: a rug under the camera (or a floor of two materials) stops the grown
    floor at its edge, which would read as walls a metre away. A surface of one colour lying wholly
    below the horizon, touching the floor found so far and running round at least ``min_cover`` of
    the azimuth is more floor, not furniture (a table or a bed covers a narrow arc)."""
    h, w = labels.shape
    n = len(stats.count)
    for _ in range(2):  # a rug on a rug
        rest = ~upper & ~lower
        comp = _components(pairs, rest[pairs[:, 0]] & rest[pairs[:, 1]] & _similar(pairs, stats, delta_e), n)
        # a surface that runs on up past the horizon in one colour is a wall, not floor
        reaches_up = np.zeros(n, bool)
        reaches_up[comp[rest & (stats.row_min <= h // 2 + max(1, h // 90))]] = True
        cand = rest & ~reaches_up[comp]
        touching = np.zeros(n, bool)
        a, b = pairs[:, 0], pairs[:, 1]
        touching[comp[b[lower[a] & cand[b]]]] = True
        touching[comp[a[lower[b] & cand[a]]]] = True
        keep = cand & touching[comp]
        if not keep.any():
            break
        px = keep[labels]
        px_comp = np.where(px, comp[labels], -1)
        cols = np.zeros(n, np.int64)
        for c in np.unique(px_comp[px_comp >= 0]):
            cols[c] = int((px_comp == c).any(axis=0).sum())
        wide = keep & (cols[comp] >= min_cover * w)
        if not wide.any():
            break
        lower = lower | wide
    return lower


@dataclass
class _Reading:
    upper: np.ndarray  # [n] regions of the ceiling / sky
    upper_end: np.ndarray  # [W]
    upper_lat: np.ndarray  # [W]
    contact_r: np.ndarray  # [W] metres at the default camera height
    box: tuple | None
    box_from_ceiling: bool
    indoor: bool
    room: room_layout.RoomLayout | None
    plausible: bool  # the room layout stands (found, and no implausible camera height)
    misread: list[dict] | None = None  # a room layout found but misread (walls at the camera): its cues, why no walls were placed


def _read_room(upper: np.ndarray, labels: np.ndarray, floor_lat: np.ndarray, floor_top: np.ndarray, lon: np.ndarray,
               edges: np.ndarray, cam_h: float, params: PriorParams, horizon_deg: float) -> _Reading:
    """Indoors or out, and the room: a Manhattan box from the floor contacts (or the ceiling line),
    the room layout (walls at any angles) -- a room is one whose ceiling ends high above the horizon
    all round and where either finds walls near by."""
    h = labels.shape[0]
    upper_end = run_from_top(upper[labels], params.run_gap_deg)  # [W] rows 0..upper_end-1 are the upper region
    upper_lat = edge_latitude(upper_end, h)  # latitude of the boundary
    contact_r = _contact_distance(floor_lat, cam_h, params.max_distance)  # [W] horizontal metres
    ok = np.isfinite(contact_r) & (contact_r < params.max_room_size)
    box = fit_room(contact_r[ok] * np.sin(lon[ok]), -contact_r[ok] * np.cos(lon[ok])) if ok.mean() > 0.5 else None
    ceiling_high = bool(np.median(upper_lat) > np.radians(horizon_deg))
    box_from_ceiling = False
    if box is None and ceiling_high:
        # the floor line is unclear (a floor the colour of the walls, clutter): the ceiling line is rarely
        # hidden; with an assumed room height it gives the walls' distances the same way
        ceiling_y0 = params.default_room_height - cam_h
        with np.errstate(divide="ignore"):
            wall_r0 = np.where(upper_lat > np.radians(params.ceiling_line_min_deg), ceiling_y0 / np.tan(upper_lat), np.inf)
        ok_c = np.isfinite(wall_r0) & (wall_r0 < params.max_room_size)
        if ok_c.mean() > 0.5:
            box = fit_room(wall_r0[ok_c] * np.sin(lon[ok_c]), -wall_r0[ok_c] * np.cos(lon[ok_c]))
            box_from_ceiling = box is not None
    room = None
    if (ceiling_high or params.scene == "indoor") and params.scene != "outdoor" and params.walls == "polygon":
        room = room_layout.estimate_room(np.where(floor_top < h, floor_lat, np.nan), np.where(upper_end > 0, upper_lat, np.nan),
            room_height=params.default_room_height, default_height=cam_h, given_height=params.camera_height,
            max_room=params.max_room_size, default_source=params.default_camera_source,
            box_lines=box_lines(box, cam_h) if box is not None and not box_from_ceiling else None, edges=edges)
    misread = None
    if room is not None and room.misread_size:
        # floor and ceiling read as small caps round the poles (a patterned carpet, a ceiling lit unevenly):
        # walls placed from them would stand at the camera; the room is still a room (its ceiling is high
        # all round) but of unknown walls, and so is a box fitted to the same contacts
        misread, room = room.cues, None
        if box is not None and np.median(box_wall_distances(box, lon)) < room_layout.MIN_ROOM:
            box = None
    if params.scene == "auto":
        # a room: the upper region ends high above the horizon all round, and walls are found near by
        indoor = ceiling_high and (box is not None or room is not None or misread is not None)
    else:
        indoor = params.scene == "indoor"
    plausible = room is not None and room.plausible if params.walls == "polygon" else box is not None
    return _Reading(upper, upper_end, upper_lat, contact_r, box, box_from_ceiling, indoor, room if indoor else None, plausible, misread)


def box_wall_distances(box: tuple, lon: np.ndarray) -> np.ndarray:
    """[W] horizontal distance from the camera to a Manhattan box's walls along each column ``lon``."""
    col_dirs = np.stack([np.sin(lon), np.zeros(len(lon)), -np.cos(lon)], axis=1)
    return box_depth(col_dirs, box, -1e9, 1e9)


def _enclosure(indoor: bool, layout_room, box, box_from_ceiling: bool, upper_lat: np.ndarray, ground_plane: np.ndarray,
               dirs: np.ndarray, lon: np.ndarray, cam_h: float, cues: list[dict], params: "PriorParams") -> tuple[np.ndarray, np.ndarray, dict | None]:
    """The enclosing surfaces' depth, which surface each ray meets, and the room's record: the room
    layout's walls and ceiling planes, else the Manhattan box, else (a room with no walls found) floor
    and ceiling planes; outdoors the ground plane and the sky."""
    h, w = ground_plane.shape
    sin_lat = np.sin(latitudes(h))[:, None]
    flat = np.where(sin_lat < 0, 0, 1).astype(np.uint8) * np.ones((1, w), np.uint8)
    if not indoor:
        ground = (ground_plane < params.max_distance) | (sin_lat < -1e-6)  # a tilted ground rises above the horizon uphill
        return np.where(ground, ground_plane, params.sky_distance), np.where(ground, 0, 1).astype(np.uint8), None
    room = None
    if layout_room is not None:
        layout, surfaces = room_layout.layout_depth(layout_room, dirs)
        room = {"walls_from": "polygon", **layout_room.describe()}
    elif box is not None:
        # ceiling height: where the upper region meets the walls, the wall's horizontal distance times tan(latitude)
        wall_r = box_wall_distances(box, lon)
        heights = wall_r * np.tan(upper_lat)
        lo, hi = np.radians(params.box_ceiling_lat_deg)
        good = (upper_lat > lo) & (upper_lat < hi) & np.isfinite(heights)
        ceiling_y = float(np.median(heights[good])) if good.sum() > w // 8 and not box_from_ceiling else params.default_room_height - cam_h
        layout = box_depth(dirs, box, -cam_h, max(ceiling_y, params.min_ceiling_y))
        surfaces = box_surface(dirs, box, -cam_h, max(ceiling_y, params.min_ceiling_y))
        room = {"walls_from": "box", "box": [float(v) for v in box], "ceiling_y": ceiling_y, "camera_height": cam_h, "cues": cues}
    else:
        ceiling = np.where(sin_lat > 1e-6, (params.default_room_height - cam_h) / np.maximum(sin_lat, 1e-6), np.inf)
        walls = params.no_room_radius / np.maximum(np.cos(latitudes(h)), 1e-6)[:, None]
        layout = np.minimum(np.minimum(ground_plane, ceiling), walls) * np.ones((1, w))
        surfaces = np.where(walls * np.ones((1, w)) <= np.minimum(ground_plane, ceiling), 2, flat).astype(np.uint8)
        room = {"walls_from": "assumed", "radius": params.no_room_radius, "camera_height": cam_h, "cues": cues}
    return np.minimum(layout, params.max_distance), surfaces, room


@dataclass
class _Regions:
    labels: np.ndarray  # [H, W] int32 superpixel of each pixel
    stats: RegionStats
    pairs: np.ndarray  # [P, 2] int adjacent regions
    centre_lat: np.ndarray  # [n] radians: latitude of each region's mean row


def _superpixels(rgb: np.ndarray, params: PriorParams) -> _Regions:
    """SLIC regions of the panorama, their colour statistics, adjacency and centre latitudes."""
    h, w = rgb.shape[:2]
    labels = slic_labels(rgb, params.region_size or max(6, w // 96))
    stats = region_stats(labels, rgb)
    pairs, _ = adjacency(labels)
    row_centre = np.bincount(labels.ravel(), weights=np.repeat(np.arange(h), w), minlength=len(stats.count)) / np.maximum(stats.count, 1)
    centre_lat = edge_latitude(row_centre + 0.5, h)  # of each region's mean row (fractional): the centre of row r is the edge r + 0.5
    return _Regions(labels, stats, pairs, centre_lat)


def _zenith_b(rgb: np.ndarray, params: PriorParams) -> float:
    """Median CIELAB b* of the top rows (negative: blue)."""
    lab = cv2.cvtColor(np.ascontiguousarray(rgb[: max(1, int(rgb.shape[0] * params.zenith_band))]), cv2.COLOR_RGB2LAB)
    return float(np.median(lab[..., 2].astype(np.float64))) - 128.0


def _read_scene(upper: np.ndarray, labels: np.ndarray, floor_lat: np.ndarray, floor_top: np.ndarray, edges: np.ndarray,
                cam_h: float, params: PriorParams, blue_sky: bool) -> _Reading:
    """Indoors or out, and the room: when the upper region runs down to the horizon (walls and ceiling
    of one colour), it is first cut back to the ceiling edge the floor line predicts, and read again
    uncut if the cut room is no room the layout can stand in. A blue zenith is always outdoors."""
    h, w = labels.shape
    lon = longitudes(w)
    cut = None
    if not blue_sky and params.scene != "outdoor" and \
            np.median(edge_latitude(run_from_top(upper[labels], params.run_gap_deg), h)) <= np.radians(params.outdoor_horizon_deg):
        cut = room_edges.ceiling_above_walls(upper, labels, edges, floor_lat, floor_top < h)
    reading = _read_room(cut if cut is not None else upper, labels, floor_lat, floor_top, lon, edges, cam_h, params,
                         room_edges.CUT_HORIZON_DEG if cut is not None else params.outdoor_horizon_deg)
    if cut is not None and reading.indoor and params.scene == "auto" and not reading.plausible:
        # the cut made a room of it, but not one the room layout can stand in: it was sky after all
        retry = _read_room(upper, labels, floor_lat, floor_top, lon, edges, cam_h, params, params.outdoor_horizon_deg)
        # ... unless the layout was misread by its size (walls at the camera: the floor and ceiling edges were
        # misread, not the sky): that is a room of unknown walls under a ceiling the zenith says is no sky
        if not (reading.misread and not retry.indoor):
            reading = retry
    return replace(reading, indoor=False, room=None) if blue_sky else reading


def _read_surfaces(upper: np.ndarray, lower: np.ndarray, reg: _Regions, edges: np.ndarray, cam_h: float,
                   params: PriorParams, blue_sky: bool) -> tuple[_Reading, np.ndarray, np.ndarray, dict | None]:
    """The reading (``_read_scene``) of the grown surfaces, or where they read no room or the floor too runs on to the
    horizon, of them cut at the room's lines (``room_edges.cut_at_room_lines``) if that is a room. -> (reading, lower, floor_top, cue)."""
    h = reg.labels.shape[0]
    floor_top = run_from_bottom(lower[reg.labels])  # [W] rows floor_top..h-1 are the lower region
    reading = _read_scene(upper, reg.labels, edge_latitude(floor_top, h), floor_top, edges, cam_h, params, blue_sky)
    cut = None if blue_sky or params.scene == "outdoor" else room_edges.cut_at_room_lines(
        upper, lower, reg.labels, edges, params.horizon_band_deg, params.run_gap_deg, params.room_lines_share)
    if cut is None:
        return reading, lower, floor_top, None
    if reading.indoor and reading.plausible and cut[2]["floor_columns"] < params.room_lines_share:
        return reading, lower, floor_top, None  # the grown surfaces already read a room: the lines are for where they fail
    cut_top = run_from_bottom(cut[1][reg.labels])
    cut_reading = _read_scene(cut[0], reg.labels, edge_latitude(cut_top, h), cut_top, edges, cam_h, params, blue_sky)
    if not (cut_reading.indoor and cut_reading.plausible):
        return reading, lower, floor_top, None
    return cut_reading, cut[1], cut_top, cut[2]


def _height_cues(reading: _Reading, rgb: np.ndarray, floor_lat: np.ndarray, standing: np.ndarray, cam_h: float, params: PriorParams,
                 zenith_b: float | None) -> tuple[float, list[dict], np.ndarray]:
    """The camera height as used, the cues that decided it, and the floor contacts' metres at that height: the room's measurement,
    outdoors a door on the ``standing`` pixels, else the given / prompted / default height and why (``zenith_b``: a blue zenith)."""
    if reading.room is not None:
        cam_h = reading.room.camera_height
        return cam_h, reading.room.cues, _contact_distance(floor_lat, cam_h, params.max_distance)
    fallback = "given" if params.camera_height is not None else "prompt" if params.default_camera_source else "default"
    source = f" ({params.default_camera_source})" if fallback == "prompt" else ""
    if reading.indoor:
        misread = "; ".join(f"the room layout was misread ({c['note']})" for c in reading.misread or [] if c.get("cue") == "room size")
        why = "the floor line is hidden all round (the walls were placed from the ceiling line)" if reading.box_from_ceiling else \
            (f"{misread}; walls assumed {params.no_room_radius} m round" if misread else "no room box was found") if reading.box is None else \
            f"{misread}; the walls are the floor contacts' Manhattan box" if misread else "box walls were asked for"
        note = f"{why}: the camera height is not measured; assumed {cam_h} m{source}"
    else:  # outdoors a door in a facade is a ruler (the prompt's words and a given height stand)
        door = facade_doors.door_cue(rgb, standing) if fallback == "default" and params.facade_doors else None
        if door is not None and door["camera_height"] is not None:
            cam_h = door["camera_height"]
            return cam_h, [door, {"decided": "facade door height", "camera_height": cam_h}], _contact_distance(floor_lat, cam_h, params.max_distance)
        sky = f"; the zenith is sky blue (b* {zenith_b:.0f}): outdoors whatever the skyline" if zenith_b is not None else ""
        note = f"outdoors nothing in the image measured the camera height ({door['note'] if door else 'not read'}); assumed {cam_h} m{source}{sky}"
    return cam_h, [{"cue": "default", "camera_height": cam_h, "note": note}, {"decided": fallback, "camera_height": cam_h}], reading.contact_r


def _ground_plane(floor_top: np.ndarray, upper_px: np.ndarray, dirs: np.ndarray, cam_h: float, contact_r: np.ndarray,
                  indoor: bool, params: PriorParams) -> tuple[np.ndarray, np.ndarray, dict | None]:
    """[H, W] depth of the ground plane (outdoors tilted as its horizon says), the floor contacts on it
    ([W] horizontal metres) and the tilt's cue (None indoors or with ``ground_tilt`` off)."""
    h, w = upper_px.shape
    tilt, tilt_cue = None, None
    if not indoor and params.ground_tilt:
        tilt, tilt_cue = outdoor_prior.ground_tilt(floor_top, run_from_top(upper_px, params.run_gap_deg), dirs)
    ground = outdoor_prior.ground_depth(dirs, cam_h, tilt, params.max_distance)
    if tilt is not None:  # the standing regions' contacts on the tilted ground
        rows = np.clip(floor_top, 0, h - 1)
        contact_r = np.where(floor_top < h, ground[rows, np.arange(w)] * np.cos(latitudes(h)[rows]), np.inf)
    return ground, contact_r, tilt_cue


def _place_structure(reg: _Regions, other: np.ndarray, upper_end: np.ndarray, floor_top: np.ndarray, contact_r: np.ndarray,
                     layout: np.ndarray, ground_plane: np.ndarray, indoor: bool, cam_h: float, depth: np.ndarray,
                     classes: np.ndarray, cues: list[dict], params: PriorParams) -> np.ndarray:
    """Depth of the vertical structure (``other``: regions of neither surface), ``classes`` set in place: indoors the
    walls grown from the ceiling's edge; a group standing on the floor at its contact's distance; the rest hangs on the
    wall indoors; outdoors ``outdoor_prior.outdoor_distances`` (its far-field cue put first in ``cues``; on nothing
    known: ``max_distance``)."""
    labels, h, w = reg.labels, *reg.labels.shape
    if indoor:
        wall_seed = np.zeros(len(other), bool)
        wall_seed[np.unique(labels[np.clip(upper_end, 0, h - 1), np.arange(w)])] = True
        walls = _grow(wall_seed & other, reg.pairs, reg.stats, other, params.grow_delta_e, params.grow_texture)
        classes[walls[labels]] = WALL
        depth = np.where(walls[labels], layout, depth)
        other = other & ~walls
    region_r = _standing_distance(labels, other, floor_top, contact_r, reg.stats.row_max, params.contact_share)
    if not indoor:
        region_r, far_cue = outdoor_prior.outdoor_distances(region_r, other, labels, floor_top, reg.pairs, reg.stats, reg.centre_lat, cam_h, params)
        cues[:0] = [far_cue] if far_cue else []
    r_px, vertical = region_r[labels], other[labels]
    ground_like, standing, unknown = vertical & np.isinf(r_px), vertical & np.isfinite(r_px), vertical & np.isnan(r_px)
    depth = np.where(ground_like, ground_plane, depth)
    classes[ground_like] = GROUND
    cos_lat = np.maximum(np.cos(latitudes(h)), 1e-6)[:, None]
    depth = np.where(standing, np.minimum(np.nan_to_num(r_px, nan=1.0, posinf=1.0) / cos_lat, layout), depth)
    # indoors on the wall (paintings, shelves above the floor line); outdoors on nothing known
    return np.where(unknown, params.on_wall * layout if indoor else params.max_distance, depth)


def estimate_prior_depth(rgb: np.ndarray, params: PriorParams = PriorParams()) -> PriorResult:
    """The geometric prior of an ERP image ``rgb`` ([H, W, 3] uint8): the surfaces grown from the poles, indoors or
    out and the room, the camera height, the enclosure, then the structure standing in it (see the module's docstring)."""
    h, w = rgb.shape[:2]
    # a blue zenith is sky (rooms are not painted sky blue overhead): the scene is outdoors whatever its skyline
    zenith_b = _zenith_b(rgb, params)
    blue_sky = zenith_b <= params.blue_sky_b and params.scene == "auto"
    if blue_sky or params.scene == "outdoor":  # a cove's strip is a room's (outdoors the runs over breaks measured worse)
        params = replace(params, run_gap_deg=0.0)
    reg = _superpixels(rgb, params)
    labels, stats, pairs = reg.labels, reg.stats, reg.pairs
    upper, lower = _grow_surfaces(labels, stats, pairs, reg.centre_lat, params)
    cam_h = params.camera_height if params.camera_height is not None else params.default_camera_height
    reading, lower, floor_top, lines_cue = _read_surfaces(upper, lower, reg, room_edges.horizontal_edges(rgb), cam_h, params, blue_sky)
    lower_px = lower[labels]
    floor_lat = edge_latitude(floor_top, h)
    if reading.room is not None and params.camera_height is None and params.door_cue:  # a second scale cue: a door's height
        reading = replace(reading, room=scale_cues.with_door(reading.room, rgb, np.where(floor_top < h, floor_lat, np.nan)))
    indoor, upper = reading.indoor, reading.upper
    sky_cue = None
    if not indoor and params.outdoor_sky == "regrown":
        upper, sky_pruned = outdoor_prior.prune_sky(upper, labels, stats, pairs, h, params.grow_delta_e)
        sky_cue = None if sky_pruned is None else {"cue": "sky texture", **sky_pruned}
    upper_px = upper[labels]

    cam_h, cues, contact_r = _height_cues(reading, rgb, floor_lat, ~(upper | lower)[labels], cam_h, params, zenith_b if blue_sky else None)
    dirs = erp_pixel_directions(w, h)
    ground_plane, contact_r, tilt_cue = _ground_plane(floor_top, upper_px, dirs, cam_h, contact_r, indoor, params)
    cues = [c for c in (tilt_cue, sky_cue, lines_cue) if c is not None] + cues
    layout, surfaces, room = _enclosure(indoor, reading.room, reading.box, reading.box_from_ceiling, reading.upper_lat,
                                        ground_plane, dirs, longitudes(w), cam_h, cues, params)
    classes = np.full((h, w), VERTICAL, np.uint8)
    classes[upper_px] = CEILING if indoor else SKY
    classes[lower_px] = GROUND
    depth = np.where(lower_px, np.minimum(ground_plane, layout) if indoor else ground_plane, 0.0)
    depth = np.where(upper_px, layout if indoor else params.sky_distance, depth)
    depth = _place_structure(reg, ~(upper | lower), reading.upper_end, floor_top, contact_r, layout, ground_plane, indoor,
                             cam_h, depth, classes, cues, params)
    if sky_cue is not None and "step_limit" in sky_cue:
        fringe = outdoor_prior.sky_fringe(rgb, labels, stats, pairs, upper, ~upper & ~lower, sky_cue["step_limit"])
        classes[fringe] = SKY
        depth = np.where(fringe, params.sky_distance, depth)
        layout = np.where(fringe, params.sky_distance, layout)
        sky_cue["fringe_pixels"] = int(fringe.sum())
    depth = np.clip(depth, params.min_depth, max(params.sky_distance, params.max_distance))
    return PriorResult(depth.astype(np.float32), layout.astype(np.float32), surfaces.astype(np.uint8), classes, labels, indoor, room, float(cam_h), cues)


def refine_edge_aware(depth: np.ndarray, rgb: np.ndarray, keep: np.ndarray | None = None, lam: float = 30.0, sigma_color: float = 8.0) -> np.ndarray:
    """Edge-aware smoothing of log depth guided by the image (ximgproc fast global smoother), wrap-padded so the seam
    stays continuous; pixels in ``keep`` keep their value."""
    h, w = depth.shape
    pad = min(w // 4, 64)
    log_d = np.log(np.maximum(depth, 1e-3)).astype(np.float32)
    guide = np.ascontiguousarray(np.concatenate([rgb[:, w - pad:], rgb, rgb[:, :pad]], axis=1))
    src = np.concatenate([log_d[:, w - pad:], log_d, log_d[:, :pad]], axis=1)
    out = cv2.ximgproc.fastGlobalSmootherFilter(guide, src, lam, sigma_color)[:, pad:pad + w]
    result = np.exp(out).astype(np.float32)
    return result if keep is None else np.where(keep, depth, result)
