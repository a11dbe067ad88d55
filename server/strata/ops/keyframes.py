"""Keyframe numerics for the disocclusion stage (``strata.pipeline.keyframes``): where a walker's view is
thin, what depth its missing pixels get, and the Gaussians that fill them.

A keyframe is a pinhole camera (``raster_fast.RasterCamera``: camera -> world rotation, position) off the
capture point. Its *holes* are pixels whose accumulated alpha is under ``FILL_ALPHA``: what gets filled.
(Where the view shows stretched Gaussians, the other way a view is thin, is measured while probing:
``strata.ops.keyframe_probe``.)

Depth of a hole (``hole_depth``): a disocclusion is what a nearer edge hid, so each hole component takes
its depth from the *far* side of its rim only (the rim's depths split at the widest gap in log depth when
they span more than ``split_ratio``; the near side is a barrier), interpolated harmonically in inverse
view depth (exact for a plane seen through the hole); where most of that far rim lies on one layout plane
(floor, a wall, a ceiling plane), the ray's hit with that plane is used instead, and where a fifth of it
does, for the pixels whose interpolated depth comes within 15 % of that plane. Nothing is put under the
floor or over a ceiling plane. A filled depth is never nearer than what the keyframe already shows at
that pixel (the partial coverage's own depth), unless that would put it under the floor.
"""

from __future__ import annotations

from functools import partial

import cv2
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit, prange
from scipy.spatial.transform import Rotation

from . import raster_fast as rf
from .erp import directions_to_erp
from .fill import laplace_fill
from .lift import block_mergeable, block_shapes, square_blocks

HOLE_ALPHA = 0.9  # accumulated alpha under this: the scene is thin there (the threshold: where the probes look)
# ... and under this, a keyframe fills the pixel: the backdrop (left out of the keyframes' renders) shows
# through most of it. Between the two lie the merged blocks' own edges (a corner where four meet is ~0.84
# covered), where the backdrop shows a sixth of the colour, as at the capture point: filling those put
# 14-35 k Gaussians behind every block edge, which the capture point saw through them (-0.3..-1 dB)
FILL_ALPHA = 0.5
FOOTPRINT = 0.6  # a new Gaussian's tangential sigma per keyframe pixel footprint (the lift's before it went to 0.5 for the capture view; these are seen only off-centre, not re-measured)
THICKNESS = 0.1  # sigma along the normal, relative to the tangential one
# a merged block's tangential sigma per block side: where four meet they cover ~0.98 (0.5, the lift's, leaves
# 0.94 and the lift has its backdrop behind; these may have nothing behind them)
BLOCK_FOOTPRINT = 0.7
GRAZING = 0.25  # |ray . normal| under this: the Gaussian faces the keyframe instead of lying on the surface
CULL_MARGIN = 3.5  # sigmas of a Gaussian's largest scale it can reach a view from (alpha 1/255 at 3.33 for opacity 0.99)
CULL_PAD_PX = 4.0  # pixels the cull widens a view's frustum by (the rasteriser's low-pass)


def pixel_rays(cam: rf.RasterCamera) -> np.ndarray:
    """[H, W, 3] unit world directions of the pixel centres (the camera looks down its -Z, +Y up)."""
    xs = (np.arange(cam.width) + 0.5 - cam.width / 2) / cam.focal
    ys = (np.arange(cam.height) + 0.5 - cam.height / 2) / cam.focal
    x, y = np.meshgrid(xs, -ys)
    d = np.stack([x, y, -np.ones_like(x)], -1) @ np.asarray(cam.rotation, np.float64).T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def view_cull_reference(params: rf.GaussianParams, cam: rf.RasterCamera, margin: float = CULL_MARGIN, pad_px: float = CULL_PAD_PX) -> np.ndarray:
    """Indices of the Gaussians that can reach ``cam``'s image: in front of it and inside its frustum widened
    by ``pad_px`` pixels (the rasteriser's low-pass) and ``margin`` sigmas of each one's largest scale (an
    opacity-0.99 Gaussian falls under alpha 1/255 at 3.33 sigma). Numpy; the slower path still: render everything."""
    local = (params.means - cam.position) @ np.asarray(cam.rotation, np.float64)  # camera frame
    z = -local[:, 2]
    r = margin * np.exp(params.log_scales.max(axis=1))
    tx, ty = (cam.width / 2 + pad_px) / cam.focal, (cam.height / 2 + pad_px) / cam.focal
    ok = (z + r > 1e-3) & (np.abs(local[:, 0]) <= tx * np.maximum(z, 0) + r * np.sqrt(1 + tx * tx)) \
        & (np.abs(local[:, 1]) <= ty * np.maximum(z, 0) + r * np.sqrt(1 + ty * ty))
    return np.flatnonzero(ok)


def view_cull(params: rf.GaussianParams, cam: rf.RasterCamera, margin: float = CULL_MARGIN, pad_px: float = CULL_PAD_PX,
              rect: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """``view_cull_reference`` in one compiled pass. ``rect``: (x0, x1, y0, y1), the image pixels (inclusive) to
    reach instead of the whole image (the frustum through that rectangle, widened the same way)."""
    keep = np.zeros(params.count, np.bool_)
    x0, x1, y0, y1 = rect if rect is not None else (0, cam.width - 1, 0, cam.height - 1)
    # the frustum's side planes as tangents: x / z within [lo_x, hi_x] (right +), y / z within [lo_y, hi_y] (up +);
    # the whole image gives -tx, tx, -ty, ty exactly (the reference's symmetric test)
    lo_x, hi_x = (x0 - pad_px - cam.width / 2) / cam.focal, (x1 + 1 + pad_px - cam.width / 2) / cam.focal
    lo_y, hi_y = (cam.height / 2 - y1 - 1 - pad_px) / cam.focal, (cam.height / 2 - y0 + pad_px) / cam.focal
    _cull(params.means, params.log_scales, np.asarray(cam.rotation, np.float64), np.asarray(cam.position, np.float64),
          margin, lo_x, hi_x, lo_y, hi_y, keep)
    return np.flatnonzero(keep)


@njit(parallel=True, cache=True, error_model="numpy", fastmath=False)
def _cull(means, log_scales, rot, pos, margin, lo_x, hi_x, lo_y, hi_y, keep):  # pragma: no cover - compiled
    # a sphere of radius r reaches the side plane x = t z where x <= t z + r sqrt(1 + t^2) (and the lower ones alike)
    s_lx, s_hx, s_ly, s_hy = np.sqrt(1 + lo_x * lo_x), np.sqrt(1 + hi_x * hi_x), np.sqrt(1 + lo_y * lo_y), np.sqrt(1 + hi_y * hi_y)
    for i in prange(means.shape[0]):  # each Gaussian on its own: the same result on any number of threads
        d0, d1, d2 = means[i, 0] - pos[0], means[i, 1] - pos[1], means[i, 2] - pos[2]
        lx = d0 * rot[0, 0] + d1 * rot[1, 0] + d2 * rot[2, 0]
        ly = d0 * rot[0, 1] + d1 * rot[1, 1] + d2 * rot[2, 1]
        z = -(d0 * rot[0, 2] + d1 * rot[1, 2] + d2 * rot[2, 2])
        r = margin * np.exp(max(log_scales[i, 0], log_scales[i, 1], log_scales[i, 2]))
        zp = max(z, 0.0)
        keep[i] = (z + r > 1e-3 and lo_x * zp - r * s_lx <= lx <= hi_x * zp + r * s_hx
                   and lo_y * zp - r * s_ly <= ly <= hi_y * zp + r * s_hy)


def subset(params: rf.GaussianParams, index: np.ndarray) -> rf.GaussianParams:
    return rf.GaussianParams(*(np.ascontiguousarray(getattr(params, k)[index])
                               for k in ("means", "log_scales", "quats", "colors", "opacity_logits")))


def view_render(params: rf.GaussianParams, cam: rf.RasterCamera) -> tuple[rf.RasterResult, np.ndarray]:
    """-> (the render of what can reach ``cam`` (``view_cull``), holes [H, W] bool: alpha < FILL_ALPHA)."""
    out = rf.render(subset(params, view_cull(params, cam)), cam)
    return out, out.alpha < FILL_ALPHA


def mosaic_fill(fill, images: list[np.ndarray], masks: list[np.ndarray], gap: int = 8) -> list[np.ndarray]:
    """``fill(image, mask)`` (an inpainting network: one call costs the same for one view or four) run once
    on a mosaic of the views. Each tile is its view with the holes pre-filled by the membrane (so no
    masked colour bleeds in) and ``gap`` pixels of its own reflection around it, so no hole borrows from a
    neighbouring tile. -> the filled views (pixels outside each mask unchanged). The slow path: one call a view."""
    from .inpaint import inpaint_view

    if not images:
        return []
    h, w = images[0].shape[:2]
    if any(im.shape[:2] != (h, w) for im in images):
        raise ValueError("mosaic_fill: the views must share one size")
    cols = int(np.ceil(np.sqrt(len(images))))
    rows = int(np.ceil(len(images) / cols))
    th, tw = h + 2 * gap, w + 2 * gap
    canvas = np.zeros((rows * th, cols * tw, 3), np.uint8)
    cmask = np.zeros(canvas.shape[:2], bool)
    for i, (im, m) in enumerate(zip(images, masks)):
        r, c = divmod(i, cols)
        pre = inpaint_view(im, m, "membrane") if m.any() else im
        canvas[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = cv2.copyMakeBorder(pre, gap, gap, gap, gap, cv2.BORDER_REFLECT)
        cmask[r * th + gap:r * th + gap + h, c * tw + gap:c * tw + gap + w] = m
    out = fill(canvas, cmask) if cmask.any() else canvas
    result = []
    for i, (im, m) in enumerate(zip(images, masks)):
        r, c = divmod(i, cols)
        tile = out[r * th + gap:r * th + gap + h, c * tw + gap:c * tw + gap + w]
        result.append(np.where(m[..., None], tile, im))
    return result


def layout_planes(camera_height: float, room: dict | None) -> list[tuple[np.ndarray, float, str]]:
    """The layout's planes as (unit normal n, offset d, name) with n . p = d (world metres, RUB, camera at
    the origin): the floor y = -camera_height; indoors each wall line (nx, nz, rho) and each ceiling plane
    y = a + b x + c z of ``strata.ops.room_layout``."""
    planes = [(np.array([0.0, 1.0, 0.0]), -float(camera_height), "floor")]
    for k, line in enumerate((room or {}).get("lines") or []):
        nx, nz, rho = (float(v) for v in line)
        norm = np.hypot(nx, nz)
        if norm > 0:
            planes.append((np.array([nx, 0.0, nz]) / norm, rho / norm, f"wall {k}"))
    for k, plane in enumerate((room or {}).get("ceiling_planes") or []):
        a, b, c = (float(v) for v in plane)
        n = np.array([-b, 1.0, -c])
        planes.append((n / np.linalg.norm(n), a / np.linalg.norm(n), f"ceiling {k}"))
    return planes


def _far_rim(depths: np.ndarray, split_ratio: float) -> np.ndarray:
    """[K] bool: the rim pixels on the far side of the widest gap in log depth (all when the rim spans
    less than ``split_ratio``)."""
    logs = np.log(np.maximum(depths, 1e-6))
    order = np.sort(logs)
    if order[-1] - order[0] < np.log(split_ratio):
        return np.ones(len(depths), bool)
    gaps = np.diff(order)
    cut = order[int(np.argmax(gaps))]
    return logs > cut


def _supported(planes, pts: np.ndarray, origin: np.ndarray, tol: float, least: float = 0.2):
    """The planes holding at least ``least`` of ``pts`` (within ``tol`` x (1 + distance)), most held first:
    (n, d, share)."""
    if not planes:
        return []
    normals = np.array([n for n, _, _ in planes])
    offsets = np.array([d for _, d, _ in planes])
    bound = tol * (1 + np.linalg.norm(pts - origin, axis=1))
    shares = np.mean(np.abs(pts @ normals.T - offsets) <= bound[:, None], axis=0)
    found = [(normals[i], offsets[i], float(shares[i])) for i in range(len(planes)) if shares[i] >= least]
    return sorted(found, key=lambda t: -t[2])


def far_membrane(inv_z: np.ndarray,  # [H, W] float: the known inverse view depths (boundary values)
                 labels: np.ndarray,  # [H, W] int: hole components (0: none)
                 far_pixels: np.ndarray,  # [F] flat pixel indices of the far rims ...
                 far_labels: np.ndarray,  # [F] ... and the component each belongs to (a pixel may serve several)
                 ) -> np.ndarray:  # [H, W]: inv_z with every component that has a far rim filled
    """Every component's membrane (``laplace_fill`` over the component, its far rim the boundary, all else a
    barrier) as one sparse solve: each pixel's equation reads its own component's far rim only, so the
    system is block-diagonal and equals one solve per component (``hole_depth(joint=False)``)."""
    h, w = labels.shape
    flat_labels = labels.ravel()
    solve = np.zeros(int(flat_labels.max()) + 1, bool)
    solve[far_labels] = True
    solve[0] = False
    idx = np.flatnonzero(solve[flat_labels])
    out = np.asarray(inv_z, np.float64).copy()
    if len(idx) == 0:
        return out
    flat_v = out.ravel()
    pos = np.full(h * w, -1, np.int64)
    pos[idx] = np.arange(len(idx))
    lab = flat_labels[idx]
    n_lab = len(solve)
    keys = np.unique(far_pixels.astype(np.int64) * n_lab + far_labels)
    rows, cols, diag, rhs = [], [], np.zeros(len(idx)), np.zeros(len(idx))
    r, c = np.divmod(idx, w)
    for nb, ok in ((idx + 1, c < w - 1), (idx - 1, c > 0), (idx - w, r > 0), (idx + w, r < h - 1)):
        nbc = np.where(ok, nb, 0)
        same = ok & (flat_labels[nbc] == lab)
        key = nbc * n_lab + lab
        at = np.minimum(np.searchsorted(keys, key), len(keys) - 1)
        far = ok & ~same & (keys[at] == key)
        diag += same | far
        rows.append(np.flatnonzero(same))
        cols.append(pos[nbc[same]])
        rhs[far] += flat_v[nbc[far]]
    # laplace_fill's weak pull to the mean boundary value (of each component's far rim)
    eps = 1e-8
    sums = np.bincount(far_labels, flat_v[far_pixels], n_lab)
    counts = np.bincount(far_labels, None, n_lab)
    means = sums / np.maximum(counts, 1)
    diag += eps
    rhs += eps * means[lab]
    rows.append(np.arange(len(idx)))
    cols.append(np.arange(len(idx)))
    data = [-np.ones(len(x)) for x in rows[:-1]] + [diag]
    a = sp.csc_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(len(idx), len(idx)))
    flat_v[idx] = spla.splu(a).solve(rhs)
    return out


def hole_depth(cam: rf.RasterCamera, alpha: np.ndarray, depth: np.ndarray, holes: np.ndarray,
               planes: list[tuple[np.ndarray, float, str]], rim_px: int = 2, split_ratio: float = 1.15,
               plane_tol: float = 0.05, snap: float = 0.15, joint: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """-> (radial depth [H, W] (nan where none could be given), source [H, W] int8: 0 none, 1 the far rim's
    membrane, 2 a layout plane). ``depth``: the render's radial depth (nan where nothing shows).
    ``joint``: every component's membrane in one solve (``far_membrane``); False: one ``laplace_fill`` a
    component (the slow reference)."""
    rays = pixel_rays(cam)
    forward = -np.asarray(cam.rotation, np.float64)[:, 2]
    cosang = rays @ forward  # radial -> view depth
    known = ~holes & np.isfinite(depth)
    inv_z = np.where(known, 1.0 / np.maximum(np.nan_to_num(depth, nan=1.0) * cosang, 1e-6), 0.0)
    out = np.full(holes.shape, np.nan)
    source = np.zeros(holes.shape, np.int8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(holes.astype(np.uint8), connectivity=8)
    kernel = np.ones((2 * rim_px + 1, 2 * rim_px + 1), np.uint8)
    h, w = holes.shape
    comps, far_pixels, far_labels = [], [], []
    for k in range(1, count):
        bx, by, bw, bh = stats[k, :4]
        y0, y1 = max(0, by - rim_px - 1), min(h, by + bh + rim_px + 1)
        x0, x1 = max(0, bx - rim_px - 1), min(w, bx + bw + rim_px + 1)
        c = labels[y0:y1, x0:x1] == k
        rim = cv2.dilate(c.astype(np.uint8), kernel).astype(bool) & ~c & known[y0:y1, x0:x1]
        if not rim.any():
            continue
        far = np.zeros_like(rim)
        far[rim] = _far_rim(depth[y0:y1, x0:x1][rim], split_ratio)
        fy, fx = np.nonzero(far)
        far_pixels.append((fy + y0) * w + fx + x0)
        far_labels.append(np.full(len(fy), k))
        comps.append((k, y0, y1, x0, x1, c, far))
    if joint and comps:
        filled_all = far_membrane(inv_z, labels, np.concatenate(far_pixels), np.concatenate(far_labels))
    for k, y0, y1, x0, x1, c, far in comps:
        if joint:
            filled = filled_all[y0:y1, x0:x1]
        else:  # the membrane: unknown = the component, boundary = the far rim, barrier = everything else
            filled = laplace_fill(inv_z[y0:y1, x0:x1], c, wrap=False, ignore=~c & ~far)
        z = 1.0 / np.maximum(filled[c], 1e-6)
        radial = z / np.maximum(cosang[y0:y1, x0:x1][c], 1e-6)
        src = np.ones(len(radial), np.int8)
        far_pts = cam.position + rays[y0:y1, x0:x1][far] * depth[y0:y1, x0:x1][far][:, None]
        r = rays[y0:y1, x0:x1][c]
        for n, d, share in _supported(planes, far_pts, cam.position, plane_tol):
            denom = r @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (d - cam.position @ n) / np.where(np.abs(denom) > 1e-6, denom, np.nan)
            # most of the far rim on the plane: the whole hole is that plane; else the pixels whose
            # membrane depth comes within ``snap`` of it (a floor seen between a wall and the edge)
            use = np.isfinite(t) & (t > 0) & ((share >= 0.6) | (np.abs(t - radial) <= snap * radial)) & (src == 1)
            radial = np.where(use, t, radial)
            src = np.where(use, 2, src).astype(np.int8)
        block = out[y0:y1, x0:x1]
        block[c] = radial
        sblock = source[y0:y1, x0:x1]
        sblock[c] = src
    # never in front of what the keyframe already shows (partial coverage keeps its own depth) ...
    partial = holes & np.isfinite(depth) & (alpha > 0.02)
    out[partial] = np.maximum(out[partial], depth[partial])
    # ... and nothing under the floor or over the ceiling (each ceiling plane: the ceiling is their lower envelope;
    # a partial pixel's depth is an alpha-weighted mean, past the floor only where it mixes surfaces);
    # walls are not clamped (a wall line of the layout is a segment, not a plane through the whole room)
    holes_at = holes & np.isfinite(out)
    for n, d, name in planes:
        if name.startswith("wall"):
            continue
        side = float(cam.position @ n - d)
        denom = rays[holes_at] @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(denom * side < 0, (d - cam.position @ n) / denom, np.inf)
        clamp = t < out[holes_at]
        vals = out[holes_at]
        vals[clamp] = t[clamp]
        out[holes_at] = vals
        src = source[holes_at]
        src[clamp] = 2
        source[holes_at] = src
    return out, source


def hidden_from_capture(points: np.ndarray, front_depth: np.ndarray, margin: float = 0.03,
                        slack: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """-> (behind [N] bool: the capture point's frontmost surface hides the point; on_surface [N] bool: it
    lies on that surface (within ``margin`` of its depth, plus ``slack`` metres)). ``front_depth``: the
    reference panorama's depth [H, W], metres, the frontmost layer; a point nearer than it would show
    at the capture point and so break its invariant."""
    h, w = front_depth.shape
    u, v = directions_to_erp(points, w, h)
    ui = np.mod(np.floor(u).astype(np.int64), w)
    vi = np.clip(np.floor(v).astype(np.int64), 0, h - 1)
    f = front_depth[vi, ui].astype(np.float64)
    r = np.linalg.norm(points, axis=1)
    behind = r > f * (1 + margin) + slack
    on_surface = ~behind & (r >= f * (1 - margin) - slack)
    return behind, on_surface


def surface_gaussians(cam: rf.RasterCamera, radial: np.ndarray,  # [H, W] radial depth (nan: none)
                      rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """-> (positions [M, 3], scales [M, 3], rotations xyzw [M, 4]) of one Gaussian per keyframe pixel
    (rows, cols): on the surface the depth map describes (its normal from the one-sided differences to the
    neighbours, the smaller side, so a depth edge does not tilt it), seen from the keyframe covering its
    pixel's footprint (sigma FOOTPRINT x depth / focal); past GRAZING it faces the keyframe."""
    rays = pixel_rays(cam)
    pts = cam.position + rays * np.nan_to_num(radial, nan=0.0)[..., None]
    h, w = radial.shape
    centre = pts[rows, cols]

    def side(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        fwd, back = a - centre, centre - b
        return np.where((np.linalg.norm(fwd, axis=1) < np.linalg.norm(back, axis=1))[:, None], fwd, back)
    right = side(pts[rows, np.minimum(cols + 1, w - 1)], pts[rows, np.maximum(cols - 1, 0)])
    down = side(pts[np.minimum(rows + 1, h - 1), cols], pts[np.maximum(rows - 1, 0), cols])
    ray = rays[rows, cols]
    normal = np.cross(down, right)
    nlen = np.linalg.norm(normal, axis=1)
    n = normal / np.maximum(nlen, 1e-12)[:, None]
    rn = (n * ray).sum(1)
    use = (nlen > 0) & (np.abs(rn) > GRAZING)
    n = np.where(use[:, None], n, -ray)
    rn = np.where(use, rn, -1.0)
    rot = np.asarray(cam.rotation, np.float64)
    sig = FOOTPRINT * np.linalg.norm(centre - cam.position, axis=1) / cam.focal

    def onto_surface(e: np.ndarray) -> np.ndarray:
        return e - ray * ((n * e).sum(1) / rn)[:, None]
    a = onto_surface(np.broadcast_to(rot[:, 0], centre.shape)) * sig[:, None]
    b = onto_surface(np.broadcast_to(rot[:, 1], centre.shape)) * sig[:, None]
    thick = THICKNESS * sig
    cov = a[:, :, None] * a[:, None, :] + b[:, :, None] * b[:, None, :] + (thick**2)[:, None, None] * n[:, :, None] * n[:, None, :]
    evals, evecs = np.linalg.eigh(cov)
    evecs[:, :, 0] *= np.sign(np.linalg.det(evecs))[:, None]
    scales = np.sqrt(np.maximum(evals, (1e-3 * thick)[:, None] ** 2))
    return centre, scales, Rotation.from_matrix(evecs).as_quat()


def hidden_blocks(cam: rf.RasterCamera, radial: np.ndarray,  # [H, W] radial depth (nan: none)
                  colors: np.ndarray,  # [H, W, 3] 0..1: the keyframe's completed image
                  mask: np.ndarray,  # [H, W] bool: the pixels that may merge (holes the capture point cannot see)
                  color_tol: float, plane_tol: float, max_level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """-> (positions [M, 3], scales [M, 3], rotations xyzw [M, 4], colours [M, 3], covered [H, W] bool): the
    ``mask`` pixels merged, as the lift merges a panorama (``strata.ops.lift``'s quadtree tests, seen from the
    keyframe), into one Gaussian per square block of 2^level pixels (``max_level`` down to 1) that is flat in
    colour (``color_tol``, 0..255), planar (``plane_tol`` of its distance) and not grazing; ``covered``: the
    pixels the blocks stand for (the rest stay one Gaussian a pixel, ``surface_gaussians``)."""
    h, w = radial.shape
    pts = cam.position + pixel_rays(cam) * np.nan_to_num(radial, nan=0.0)[..., None]
    col = np.asarray(colors, np.float64) * 255.0
    covered = ~(mask & np.isfinite(radial))
    out = []
    for level in range(max_level, 0, -1):
        s = 2**level
        hs, ws = h // s, w // s
        if hs == 0 or ws == 0:
            continue
        blocks = partial(square_blocks, side=s)
        fi, fj = np.nonzero(blocks(~covered).all(axis=2))
        if len(fi) == 0:
            continue
        cells_p, cells_c = blocks(pts)[fi, fj], blocks(col)[fi, fj]
        ok = block_mergeable(cells_c, cells_p, cam.position, color_tol, plane_tol)
        if not ok.any():
            continue
        cells_p, cells_c = cells_p[ok], cells_c[ok]
        scales, quats = block_shapes(cells_p, cam.position, sigma=BLOCK_FOOTPRINT * np.sqrt(12.0))
        out.append((cells_p.mean(axis=1), scales, quats, cells_c.mean(axis=1) / 255.0))
        mark = np.zeros((hs, ws), bool)
        mark[fi[ok], fj[ok]] = True
        covered[: hs * s, : ws * s] |= np.repeat(np.repeat(mark, s, axis=0), s, axis=1)
    merged = covered & mask & np.isfinite(radial)
    if not out:
        z = np.zeros((0, 3))
        return z, z, np.zeros((0, 4)), z, merged
    return (*(np.concatenate([o[k] for o in out]) for k in range(4)), merged)


def already_filled(points: np.ndarray, cam: rf.RasterCamera, holes: np.ndarray, radial: np.ndarray,
                   tolerance: float = 0.1) -> np.ndarray:
    """[N] bool: the points land on one of ``cam``'s hole pixels that its own fill (``radial``) covers at
    about their distance or nearer -- a keyframe of the same batch already made them (no duplicates)."""
    local = (points - cam.position) @ np.asarray(cam.rotation, np.float64)
    z = -local[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        col = np.floor(local[:, 0] / z * cam.focal + cam.width / 2).astype(np.int64)
        row = np.floor(-local[:, 1] / z * cam.focal + cam.height / 2).astype(np.int64)
    inside = (z > 1e-3) & (col >= 0) & (col < cam.width) & (row >= 0) & (row < cam.height)
    out = np.zeros(len(points), bool)
    r, c = row[inside], col[inside]
    dist = np.linalg.norm(points[inside] - cam.position, axis=1)
    fill = radial[r, c]
    out[inside] = holes[r, c] & np.isfinite(fill) & (fill <= dist * (1 + tolerance))
    return out


def look_rotation(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """[3, 3] camera -> world for a camera looking at (yaw, pitch) degrees (yaw 0: -z, 90: +x), level roll."""
    yaw, pitch = np.radians(yaw_deg), np.radians(pitch_deg)
    fwd = np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), -np.cos(yaw) * np.cos(pitch)])
    right = np.array([np.cos(yaw), 0.0, np.sin(yaw)])
    up = np.cross(right, fwd)
    return np.stack([right, up, -fwd], 1)
