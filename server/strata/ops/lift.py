"""Lifting an ERP RGB-D layer to initial 3D Gaussians.

- ``erp_points``: every pixel's 3D point (SPEC convention: direction times radial depth).
- ``stretched_points``: LayerPano3D's two outlier filters, made depth-relative because ERP point
  spacing grows with distance: (1) the nearest neighbour (a scipy KD-tree) farther than
  ``beta1`` pixel footprints; (2) fewer than ``beta2`` points in the point's cell of a grid in
  (column, row, log depth) -- a cell is 2 x 2 pixels and one pixel footprint deep at every distance.
- ``quadtree_gaussians``: the adaptive initialisation. Square blocks of 2^k pixels (k from
  ``max_level`` down to 0) become one Gaussian when every pixel is in the layer, the colours vary
  less than ``color_tol`` and the points lie on a plane within ``plane_tol`` (relative to depth);
  the Gaussian sits at the block's mean point, its axes and extents from the block's point
  covariance (flat along the surface, normal from the plane fit), its colour the block's mean.
  ``color_tol = 0`` keeps one Gaussian per pixel ("pixel-tight"): each then spans its own pixel's
  footprint on the surface, oriented by the depth gradient, so the capture view is already
  nearly exact before any fitting.
  Towards the poles (adaptive mode only) the single pixels left are merged along their rows into runs
  no wider than a pixel is high (``polar_runs``): the ERP oversamples those rows.
- ``backdrop_gaussians``: a coarse shell of camera-facing Gaussians behind the background layer, so the
  blocks' edges (a Gaussian has no flat top) show the local colour, not the empty background.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy.ndimage import maximum_filter1d
from scipy.spatial import cKDTree

from scipy.spatial.transform import Rotation

from .erp import erp_angles, erp_latitudes, erp_pixel_directions

FOOTPRINT = 0.5  # tangential sigma per pixel width: neighbours overlap (a block corner ~0.84 covered, the backdrop behind);
# 0.6 blurred the capture view (1024 px: living room -1.0 dB, street -1.9), 0.42 showed its grid magnified (bench/capture_fidelity.py zoom)
THICKNESS = 0.1  # sigma along the normal, relative to the smaller tangential sigma
BLOCK_SIGMA = FOOTPRINT * np.sqrt(12.0)  # a uniform square's std is side / sqrt(12): the same overlap for blocks
MIN_ASPECT = 1.0  # a pixel Gaussian's angular width is at least this share of its height (towards the poles)
GRAZING = 4.0  # a pixel's footprint on a grazing surface is capped at this many camera-facing footprints (blocks: their extent along the ray)


def erp_points(depth: np.ndarray) -> np.ndarray:  # [H, W] metres -> [H, W, 3]
    h, w = depth.shape
    return erp_pixel_directions(w, h) * depth[..., None].astype(np.float64)


def pixel_angle(height: int) -> float:
    return np.pi / height


@dataclass
class FilterReport:
    input: int
    nearest_neighbour: int  # removed by filter 1
    sparse_cell: int  # removed by filter 2 (of those left by filter 1)


def stretched_points(depth: np.ndarray, mask: np.ndarray, beta1: float = 4.0, beta2: int = 2) -> tuple[np.ndarray, FilterReport]:
    """-> (mask of the pixels that survive both filters, what each filter removed)."""
    h, w = depth.shape
    idx = np.flatnonzero(mask)
    if len(idx) < 2:
        return mask.copy(), FilterReport(len(idx), 0, 0)
    pts = erp_points(depth).reshape(-1, 3)[idx]
    d = depth.ravel()[idx].astype(np.float64)
    r, c = np.divmod(idx, w)
    lat = erp_latitudes(h)[r]
    foot = d * pixel_angle(h) * np.maximum(np.cos(lat), 1.0 / h)  # the smaller side of the pixel's footprint
    tree = cKDTree(pts)
    dist, _ = tree.query(pts, k=2, workers=-1)
    keep1 = dist[:, 1] <= beta1 * np.maximum(foot, d * pixel_angle(h) * 0.05)
    # filter 2 on the survivors: a grid in (column / 2, row / 2, log depth / footprint angle)
    cells = np.stack([c // 2, r // 2, np.floor(np.log(d) / (2 * pixel_angle(h))).astype(np.int64)], 1)[keep1]
    keep2 = cell_counts(cells) >= beta2
    survivors = idx[keep1][keep2]
    out = np.zeros(h * w, bool)
    out[survivors] = True
    return out.reshape(h, w), FilterReport(len(idx), int((~keep1).sum()), int((~keep2).sum()))


def cell_counts(cells: np.ndarray) -> np.ndarray:  # [N, K] int64 -> [N]: how many rows equal each row
    """``cell_counts_reference`` with each row packed into one int64 key first (the cells' ranges are small):
    a 1-D sort instead of ``np.unique(axis=0)``'s row sort, the same counts (2.6 -> ~0.3 CPU s at 2048)."""
    if len(cells) == 0:
        return np.zeros(0, np.int64)
    lo = cells.min(0)
    span = cells.max(0) - lo + 1
    if np.prod(span.astype(np.float64)) >= 2.0**62:
        return cell_counts_reference(cells)
    key = np.ravel_multi_index(tuple((cells - lo).T), tuple(int(x) for x in span))
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return counts[inverse]


def cell_counts_reference(cells: np.ndarray) -> np.ndarray:
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    return counts[inverse.ravel()]


def _frame_quaternions(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Rotation with columns x, y, z (orthonormal, right-handed) -> xyzw quaternions."""
    return Rotation.from_matrix(np.stack([x, y, z], axis=-1)).as_quat()


def _erp_tangents(rows: np.ndarray, cols: np.ndarray, h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """-> (ray, east, down) [M, 3] unit: a pixel's direction and the directions of growing column and row;
    and the latitude [M]."""
    theta, phi = erp_angles(cols, rows, w, h)
    ray = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), -np.cos(phi) * np.cos(theta)], -1)
    east = np.stack([np.cos(theta), np.zeros_like(theta), np.sin(theta)], -1)
    down = np.stack([np.sin(phi) * np.sin(theta), -np.cos(phi), -np.sin(phi) * np.cos(theta)], -1)
    return ray, east, down, phi


def pixel_gaussians(pts: np.ndarray,  # [H, W, 3] every pixel's point, metres
                    rows: np.ndarray, cols: np.ndarray,  # [M] int: the pixels to make Gaussians for
                    h: int, w: int, facing: bool = False,
                    across: np.ndarray | None = None,  # [M] int: pixels along the row from ``cols`` each one spans (default 1)
                    tall: np.ndarray | None = None,  # [M] int: pixels down the column from ``rows`` each one spans (default 1)
                    ) -> tuple[np.ndarray, np.ndarray]:  # scales [M, 3] (linear sigmas), xyzw [M, 4]
    """One Gaussian per pixel that lies on the pixel's surface and, seen from the capture point, covers
    exactly the pixel's footprint: sigma = FOOTPRINT x the pixel's angular width and height (the
    ERP pixel is pi / H high and 2 pi / W cos(latitude) wide, but never narrower than high) at its
    distance, whatever the surface's tilt.

    The surface normal comes from the one-sided differences to the neighbouring pixels' points (the
    smaller of forward and backward, so a depth edge does not tilt it). A footprint offset e in the
    plane facing the camera lands on the surface at M e, M = I - r n^T / (r . n) (the ray through the
    offset met with the tangent plane), so the Gaussian's covariance is M E S^2 E^T M^T (E: the pixel's
    east / down directions, S their sigmas) plus a thin extent THICKNESS min(S) along the normal.
    Seen from the origin this projects back to E S^2 E^T: the capture view is the same as for a disc
    facing the camera, while off-centre views see a surface. Past GRAZING (|r . n| < 1 / GRAZING: a
    depth edge, a floor at the horizon), or with ``facing``, the Gaussian faces the camera instead, so
    nothing streaks.

    With ``across`` a Gaussian spans that many pixels of its row (``polar_runs``): its ray the run's middle,
    its width the run's (still never narrower than high), its normal and distance the middle pixel's; with
    ``tall`` likewise down its column (``strata.ops.lift_merge``'s pairs and quads)."""
    mid, mid_row = cols, rows
    if across is not None:
        mid = cols + (across - 1) / 2.0
        cols = cols + across // 2  # the middle pixel (of an even run, the right one of the middle two)
    if tall is not None:
        mid_row = rows + (tall - 1) / 2.0
        rows = rows + tall // 2
    centre = pts[rows, cols]
    ray, east, down, lat = _erp_tangents(mid_row, mid, h, w)

    def side(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        fwd, back = a - centre, centre - b
        return np.where((np.linalg.norm(fwd, axis=1) < np.linalg.norm(back, axis=1))[:, None], fwd, back)
    pu = side(pts[rows, (cols + 1) % w], pts[rows, (cols - 1) % w])
    pv = side(pts[np.minimum(rows + 1, h - 1), cols], pts[np.maximum(rows - 1, 0), cols])
    d = np.linalg.norm(centre, axis=1)
    sig_v = FOOTPRINT * d * np.pi / h * (1.0 if tall is None else tall)
    # as wide as high, in angle: towards the poles a row's pixels crowd together (2 pi / W cos(latitude)
    # apart) and a footprint that narrow would be a sliver, which the rasterisers' low-pass
    # turns into a view-dependent smear (the starburst at the zenith)
    width = 2 * np.pi / w * np.cos(lat) * (1.0 if across is None else across)
    sig_h = FOOTPRINT * d * np.maximum(width, MIN_ASPECT * np.pi / h)
    normal = np.cross(pv, pu)
    nlen = np.linalg.norm(normal, axis=1)
    n = normal / np.maximum(nlen, 1e-12)[:, None]
    rn = (n * ray).sum(1)
    use = (nlen > 0) & (np.abs(rn) > 1.0 / GRAZING) & (not facing)
    n = np.where(use[:, None], n, -ray)
    rn = np.where(use, rn, -1.0)

    def onto_surface(e: np.ndarray) -> np.ndarray:  # M e for offsets e facing the camera
        return e - ray * ((n * e).sum(1) / rn)[:, None]
    a = onto_surface(east) * sig_h[:, None]
    b = onto_surface(down) * sig_v[:, None]
    thick = THICKNESS * np.minimum(sig_h, sig_v)
    cov = a[:, :, None] * a[:, None, :] + b[:, :, None] * b[:, None, :] + (thick**2)[:, None, None] * n[:, :, None] * n[:, None, :]
    evals, evecs = np.linalg.eigh(cov)  # ascending: the normal first
    evecs[:, :, 0] *= np.sign(np.linalg.det(evecs))[:, None]  # a proper rotation
    scales = np.sqrt(np.maximum(evals, (1e-3 * thick)[:, None] ** 2))
    return scales, Rotation.from_matrix(evecs).as_quat()


BLOCK_MAX_RUN = 3  # blocks only on rows whose polar run is at most this long (within ~75.5 degrees of the equator)
POLAR_DEPTH_TOL = 0.016  # a run's depths may spread by this share of their mean (4 x the blocks' plane_tol)


def polar_run_length(h: int, w: int) -> np.ndarray:  # [H] int: the most pixels of each row that together are no wider than high
    cos = np.cos(erp_latitudes(h))
    ratio = (2.0 * np.pi / w * cos) / (np.pi / h)  # a pixel's angular width per its height
    return np.clip(np.floor(MIN_ASPECT / np.maximum(ratio, 1e-9) + 1e-9), 1, w).astype(np.int64)


def polar_runs(depth: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """-> (rows, start columns, lengths) [R] of the runs of ``free`` pixels that become one Gaussian each.

    Towards the poles an ERP row's pixels crowd together (2 pi / W cos(latitude) wide against pi / H high):
    beyond 60 degrees two of them side by side are still no wider than one is high, beyond 70.5 three,
    and a pixel Gaussian is never narrower than high anyway (MIN_ASPECT), so those rows hold more
    Gaussians than the panorama has angular detail: a third of the rows, and a sixth of all pixels more
    than an equal-angle sampling needs. A row whose ``polar_run_length`` L is 2 or more is cut into
    ceil(W / L) groups as equal as they go (none longer than L, none left over at the row's end); a
    group becomes one Gaussian when all its pixels are free and their depths spread by at most
    POLAR_DEPTH_TOL of their mean (one surface). Colour is not tested: what the group's pixels differ
    by is finer than the panorama's vertical resolution, so no view at that resolution can show it.
    The seam is never crossed."""
    h, w = depth.shape
    length = polar_run_length(h, w)
    rows_out, starts_out, lens_out = [], [], []
    for r in np.flatnonzero(length > 1):
        g = -(-w // int(length[r]))
        starts = np.arange(g) * w // g
        lens = np.diff(np.append(starts, w))
        d = depth[r].astype(np.float64)
        with np.errstate(invalid="ignore"):
            ok = np.logical_and.reduceat(free[r], starts) & (lens > 1)
            ok &= np.maximum.reduceat(d, starts) - np.minimum.reduceat(d, starts) <= POLAR_DEPTH_TOL * np.add.reduceat(d, starts) / lens
        rows_out.append(np.full(int(ok.sum()), r))
        starts_out.append(starts[ok])
        lens_out.append(lens[ok])
    if not rows_out:
        z = np.zeros(0, np.int64)
        return z, z, z
    return np.concatenate(rows_out), np.concatenate(starts_out), np.concatenate(lens_out)


BACKDROP_CELL = 8  # pixels a side of the backdrop's cells
BACKDROP_SIGMA = 0.7  # ... their sigma per cell side: neighbours overlap enough that the backdrop itself is even
# ... and their distance per the farthest point within two cells, so they are behind everything their tails
# reach; far enough behind that no view's depth order (by distance along the view axis, not along each ray)
# puts one in front: towards a 120 degree view's corners a tail two cells wide at 512 px needs 1.5x
BACKDROP_PUSH = 3.0
BACKDROP_FARTHEST = 2000.0  # metres: the sky's shell no farther (SPZ keeps 0.24 mm steps up to 2048 m; the sky is at 1500)


def _farthest_within_reach(far: np.ndarray, cell: int, h: int, w: int) -> np.ndarray:
    """[rows, columns] of cells: the farthest depth of the cells a cell's Gaussian reaches (3 sigma, plus half
    a cell), so one beside a depth edge lies behind both sides. Towards the poles a row's cells crowd
    together and a Gaussian as wide as high reaches across more of them; columns wrap at the seam."""
    reach = 3.0 * BACKDROP_SIGMA + 0.5  # cells, along a row at the equator and along a column everywhere
    out = maximum_filter1d(far, size=2 * int(np.ceil(reach)) + 1, axis=0, mode="nearest")
    hs, ws = far.shape
    rows = np.arange(hs) * cell
    poleward = np.maximum(np.abs(rows - h / 2), np.abs(np.minimum(rows + cell, h) - h / 2))  # pixels from the equator to the row's edge nearest its pole
    lat_far = np.minimum((poleward + np.ceil(reach) * cell) * np.pi / h, np.pi / 2)  # ... and past it, as far as the reach
    cos = np.maximum(np.cos(lat_far), 1e-6)
    for i in range(hs):
        k = int(np.ceil(reach * max(1.0, w / (2.0 * h * cos[i]))))  # the pixels' width at that latitude, never narrower than high
        out[i] = out[i].max() if 2 * k + 1 >= ws else maximum_filter1d(out[i], size=2 * k + 1, mode="wrap")
    return out


def backdrop_gaussians(rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, cell: int = BACKDROP_CELL) -> InitGaussians:
    """A coarse shell behind a layer, facing the capture point: one Gaussian per ``cell`` x ``cell`` pixels
    with any pixel in ``mask`` (every cell, not only merged blocks': at the 0.5 footprint single pixels
    leave ~14 % open between their centres too), on
    the cell's mean ray, BACKDROP_PUSH x the farthest depth its tail reaches (``_farthest_within_reach``;
    at most BACKDROP_FARTHEST), the cell's mean colour, BACKDROP_SIGMA x the cell's angular size across
    (never narrower than high, as the pixel Gaussians).

    Why: a Gaussian's alpha falls to 0.7 at its block's side and one Gaussian cannot have a flat top, so
    where merged blocks meet, what lies behind shows through (~6-9 % of it along every block edge, more at
    the corners); behind the deepest layer that is the empty background, and every block's outline shows
    on walls, ceilings and skies. With the shell it is the local colour. Off the capture point the shell
    lies behind the layer's surfaces (a crack shows a blurred colour, not black; the keyframe stage's
    probes leave it out, so such places are still completed)."""
    h, w = depth.shape
    hs, ws = -(-h // cell), -(-w // cell)
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        z = np.zeros((0, 3))
        return InitGaussians(z, z, np.zeros((0, 4)), z, np.zeros(0))
    key = (rows // cell) * ws + cols // cell
    count = np.bincount(key, minlength=hs * ws)
    dirs = erp_pixel_directions(w, h)[rows, cols]
    d = depth[rows, cols].astype(np.float64)
    far = np.zeros(hs * ws)
    np.maximum.at(far, key, d)
    far = _farthest_within_reach(far.reshape(hs, ws), cell, h, w).ravel()
    ray = np.stack([np.bincount(key, weights=dirs[:, k], minlength=hs * ws) for k in range(3)], 1)
    colour = np.stack([np.bincount(key, weights=rgb[rows, cols, k].astype(np.float64), minlength=hs * ws) for k in range(3)], 1)
    used = np.flatnonzero(count)
    ray = ray[used] / np.linalg.norm(ray[used], axis=1, keepdims=True)
    colour = colour[used] / count[used, None] / 255.0
    dist = np.minimum(far[used] * BACKDROP_PUSH, np.maximum(BACKDROP_FARTHEST, 1.1 * far[used]))
    lat = np.arcsin(np.clip(ray[:, 1], -1.0, 1.0))
    theta = np.arctan2(ray[:, 0], -ray[:, 2])
    east = np.stack([np.cos(theta), np.zeros_like(theta), np.sin(theta)], -1)
    down = np.cross(ray, east)  # completes a right-handed frame (east, down, ray)
    sig_v = BACKDROP_SIGMA * dist * cell * np.pi / h
    sig_h = BACKDROP_SIGMA * dist * cell * np.maximum(2 * np.pi / w * np.cos(lat), MIN_ASPECT * np.pi / h)
    scales = np.stack([sig_h, sig_v, THICKNESS * np.minimum(sig_h, sig_v)], 1)
    return InitGaussians(ray * dist[:, None], scales, _frame_quaternions(east, down, ray), colour, np.zeros(len(used)))


@dataclass
class InitGaussians:
    positions: np.ndarray  # [N, 3]
    scales: np.ndarray  # [N, 3] linear sigmas
    rotations: np.ndarray  # [N, 4] xyzw
    colors: np.ndarray  # [N, 3] 0..1
    pixels: np.ndarray  # [N] pixels each Gaussian stands for
    anchors: np.ndarray | None = None  # [N, 2] int (row, column): a pixel each one stands on (a block's middle, a run's middle)
    owner: np.ndarray | None = None  # [H, W] int32: the Gaussian standing for each pixel, -1 for none (``quadtree_gaussians``)


def square_blocks(a: np.ndarray, side: int) -> np.ndarray:
    """[H, W, ...] -> [H // side, W // side, side * side, ...]: the image's whole side x side blocks, row-major
    within each (the rows and columns past the last whole block left out)."""
    hs, ws = a.shape[0] // side, a.shape[1] // side
    a = a[: hs * side, : ws * side]
    tail = a.shape[2:]
    return a.reshape(hs, side, ws, side, *tail).swapaxes(1, 2).reshape(hs, ws, side * side, *tail)


def block_mergeable(c: np.ndarray,  # [F, K, 3] a block's pixel colours, 0..255
                    p: np.ndarray,  # [F, K, 3] its pixel points, metres
                    eye: np.ndarray, color_tol: float, plane_tol: float) -> np.ndarray:
    """[F] bool: the block is one Gaussian -- its colour flat (std <= ``color_tol``, no pixel off by more than
    4x), its points on a plane (off it by <= ``plane_tol`` of the distance from ``eye``, the camera they were
    seen from) and that plane not grazing."""
    cstd = c.std(axis=1).max(axis=-1)
    mean_p = p.mean(axis=1, keepdims=True)
    q = p - mean_p
    cov = np.einsum("fki,fkj->fij", q, q) / p.shape[1]
    evals = np.linalg.eigvalsh(cov)
    rel = mean_p[:, 0] - eye
    dist = np.linalg.norm(rel, axis=-1)
    planar = np.sqrt(np.maximum(evals[:, 0], 0)) <= plane_tol * dist
    # a block seen at a grazing angle (the ground towards the horizon) would be a Gaussian long along
    # the ray, which the rasterisers' linearised projection smears across the view: its extent along
    # the ray may be at most tan(arccos(1 / GRAZING)) times its extent across (the pixel
    # Gaussians' bound), measured on its point covariance
    ray = rel / np.maximum(dist, 1e-12)[:, None]
    along = np.einsum("fi,fij,fj->f", ray, cov, ray)
    across = 0.5 * (np.trace(cov, axis1=-2, axis2=-1) - along)
    facing = along <= (GRAZING**2 - 1.0) * across
    cdev = np.abs(c - c.mean(axis=1, keepdims=True)).max(axis=(1, 2))  # one odd pixel (a road marking) keeps a block apart
    return (cstd <= color_tol) & (cdev <= 4.0 * color_tol) & planar & facing


def block_shapes(cells_p: np.ndarray, eye: np.ndarray, sigma: float = BLOCK_SIGMA) -> tuple[np.ndarray, np.ndarray]:
    """-> (scales [M, 3], rotations xyzw [M, 4]) of one Gaussian per block of points [M, K, 3]: ``sigma`` times
    its points' spread in their plane (a uniform square's std is side / sqrt(12)), thin along its normal;
    ``eye``: the camera they were seen from."""
    centre = cells_p.mean(axis=1)
    q = cells_p - centre[:, None]
    cov = np.einsum("mki,mkj->mij", q, q) / cells_p.shape[1]
    evals, evecs = np.linalg.eigh(cov)  # ascending: normal first
    n, y, x = evecs[:, :, 0], evecs[:, :, 1], evecs[:, :, 2]
    x = x * np.sign(np.einsum("mi,mi->m", np.cross(y, n), x))[:, None]  # right-handed (x = y cross n)
    floor = 1e-4 * np.linalg.norm(centre - eye, axis=1)
    sx = np.maximum(sigma * np.sqrt(np.maximum(evals[:, 2], 0)), floor)
    sy = np.maximum(sigma * np.sqrt(np.maximum(evals[:, 1], 0)), floor)
    sz = np.maximum(THICKNESS * np.minimum(sx, sy), np.sqrt(np.maximum(evals[:, 0], 0)))
    return np.stack([sx, sy, sz], 1), _frame_quaternions(x, y, n)


def quadtree_gaussians(rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, color_tol: float = 6.0,
                       plane_tol: float = 0.004, max_level: int = 5, polar: bool = True) -> InitGaussians:
    """Adaptive Gaussians for the pixels in ``mask`` (see the module docstring)."""
    h, w = depth.shape
    pts = erp_points(depth)
    col = rgb.astype(np.float64)
    covered = ~mask.copy()
    slim_rows = polar_run_length(h, w) > BLOCK_MAX_RUN  # rows where a square block would be a sliver (below)
    out: list[tuple] = []
    owner = np.full((h, w), -1, np.int32)
    made = 0  # Gaussians so far (``owner``'s next index)
    levels = range(max_level, -1, -1) if color_tol > 0 else [0]
    for level in levels:
        s = 2 ** level
        hs, ws = h // s, w // s
        if hs == 0 or ws == 0:
            continue
        crop = (slice(0, hs * s), slice(0, ws * s))
        blocks = partial(square_blocks, side=s)
        free = blocks(~covered).all(axis=2)
        if level == 0:
            if color_tol > 0 and polar:
                pr, pc, pn = polar_runs(depth, free)
                if len(pr):
                    run = np.repeat(np.arange(len(pr)), pn)
                    rr = pr[run]
                    cc = pc[run] + np.arange(len(run)) - np.repeat(np.cumsum(pn) - pn, pn)
                    means = [np.stack([np.bincount(run, weights=a[rr, cc, j]) for j in range(3)], 1) / pn[:, None] for a in (pts, col)]
                    sc, q = pixel_gaussians(pts, pr, pc, h, w, across=pn)
                    out.append((means[0], sc, q, means[1] / 255.0, pn.astype(np.float64), np.stack([pr, pc + pn // 2], 1)))
                    owner[rr, cc] = made + run
                    made += len(pr)
                    free[rr, cc] = False
                    covered[rr, cc] = True
            ok = free
        else:
            # the tests only for blocks still free (at fine levels most pixels are taken): same decisions
            fi, fj = np.nonzero(free)
            # near the poles a square block of the ERP is a radial sliver (cos(latitude) as wide as long); where
            # it is under a quarter as wide, slivers meeting at the pole made the colour solve ill-posed there (a
            # starburst of dark and light rays at the nadir): those rows are left to the polar runs
            slim = slim_rows[: hs * s].reshape(hs, s).any(axis=1)[fi]
            ok = np.zeros_like(free)
            ok[fi, fj] = block_mergeable(blocks(col)[fi, fj], blocks(pts)[fi, fj], np.zeros(3), color_tol, plane_tol) & ~slim
        if not ok.any():
            continue
        bi, bj = np.nonzero(ok)
        cells_p = blocks(pts)[bi, bj]  # [M, s*s, 3]
        cells_c = blocks(col)[bi, bj]
        centre = cells_p.mean(axis=1)
        colour = cells_c.mean(axis=1) / 255.0
        index = made + np.arange(len(bi), dtype=np.int32)
        made += len(bi)
        if level == 0:
            g = pixel_gaussians(pts, bi, bj, h, w)
            out.append((centre, g[0], g[1], colour, np.ones(len(bi)), np.stack([bi, bj], 1)))
            owner[bi, bj] = index
        else:
            scales, quats = block_shapes(cells_p, np.zeros(3))
            out.append((centre, scales, quats, colour, np.full(len(bi), s * s),
                        np.stack([bi * s + s // 2, bj * s + s // 2], 1)))
            ids = np.full((hs, ws), -1, np.int32)
            ids[bi, bj] = index
            ids = np.repeat(np.repeat(ids, s, axis=0), s, axis=1)
            owner[crop] = np.where(ids >= 0, ids, owner[crop])
        mark = np.zeros((hs, ws), bool)
        mark[bi, bj] = True
        cover = np.repeat(np.repeat(mark, s, axis=0), s, axis=1)
        covered[crop] |= cover
    # pixels past the last full block row / column (sizes not divisible by 2^max_level) are single pixels
    if (~covered).any():
        rest = ~covered
        sub = quadtree_gaussians(rgb, depth, rest, color_tol=0.0)
        out.append((sub.positions, sub.scales, sub.rotations, sub.colors, sub.pixels, sub.anchors))
        owner[rest] = made + sub.owner[rest]
    if not out:
        z = np.zeros((0, 3))
        return InitGaussians(z, z, np.zeros((0, 4)), z, np.zeros(0), np.zeros((0, 2), np.int64), owner)
    return InitGaussians(*(np.concatenate([o[k] for o in out]) for k in range(6)), owner=owner)
