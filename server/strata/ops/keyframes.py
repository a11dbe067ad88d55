"""Keyframe numerics for the disocclusion stage (``strata.pipeline.keyframes``): where a walker's view is
thin, what depth its missing pixels get, and the Gaussians that fill them.

A keyframe is a pinhole camera (``raster_fast.RasterCamera``: camera -> world rotation, position) off the
capture point. Its *holes* are pixels whose accumulated alpha is under ``HOLE_ALPHA``; its *stretched*
pixels are covered only by Gaussians whose projected size exceeds ``stretch_px`` keyframe pixels (the
capture point saw that surface at a grazing angle or from afar: one ERP pixel smeared over many here).
Both make the view thin; holes are what gets filled.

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

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from . import raster_fast as rf
from .erp import directions_to_erp
from .fill import laplace_fill

HOLE_ALPHA = 0.9  # accumulated alpha under this: the pixel is missing (the threshold)
FOOTPRINT = 0.6  # a new Gaussian's tangential sigma per keyframe pixel footprint (as the lift's)
THICKNESS = 0.1  # sigma along the normal, relative to the tangential one
GRAZING = 0.25  # |ray . normal| under this: the Gaussian faces the keyframe instead of lying on the surface


def pixel_rays(cam: rf.RasterCamera) -> np.ndarray:
    """[H, W, 3] unit world directions of the pixel centres (the camera looks down its -Z, +Y up)."""
    xs = (np.arange(cam.width) + 0.5 - cam.width / 2) / cam.focal
    ys = (np.arange(cam.height) + 0.5 - cam.height / 2) / cam.focal
    x, y = np.meshgrid(xs, -ys)
    d = np.stack([x, y, -np.ones_like(x)], -1) @ np.asarray(cam.rotation, np.float64).T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def view_cull(params: rf.GaussianParams, cam: rf.RasterCamera, margin: float = 3.5, pad_px: float = 4.0) -> np.ndarray:
    """Indices of the Gaussians that can reach ``cam``'s image: in front of it and inside its frustum widened
    by ``pad_px`` pixels (the rasteriser's low-pass) and ``margin`` sigmas of each one's largest scale (an
    opacity-0.99 Gaussian falls under alpha 1/255 at 3.33 sigma). The slow path: render everything."""
    local = (params.means - cam.position) @ np.asarray(cam.rotation, np.float64)  # camera frame
    z = -local[:, 2]
    r = margin * np.exp(params.log_scales.max(axis=1))
    tx, ty = (cam.width / 2 + pad_px) / cam.focal, (cam.height / 2 + pad_px) / cam.focal
    ok = (z + r > 1e-3) & (np.abs(local[:, 0]) <= tx * np.maximum(z, 0) + r * np.sqrt(1 + tx * tx)) \
        & (np.abs(local[:, 1]) <= ty * np.maximum(z, 0) + r * np.sqrt(1 + ty * ty))
    return np.flatnonzero(ok)


def subset(params: rf.GaussianParams, index: np.ndarray) -> rf.GaussianParams:
    return rf.GaussianParams(*(np.ascontiguousarray(getattr(params, k)[index])
                               for k in ("means", "log_scales", "quats", "colors", "opacity_logits")))


def projected_sigma_px(params: rf.GaussianParams, cam: rf.RasterCamera) -> np.ndarray:
    """[N] the largest sigma of each Gaussian in ``cam``'s pixels at its view depth (inf behind the camera)."""
    z = -((params.means - cam.position) @ np.asarray(cam.rotation, np.float64))[:, 2]
    return np.where(z > 1e-3, np.exp(params.log_scales.max(axis=1)) * cam.focal / np.maximum(z, 1e-3), np.inf)


def thin_maps(params: rf.GaussianParams, cam: rf.RasterCamera, stretch_px: float) -> tuple[rf.RasterResult, np.ndarray, np.ndarray]:
    """-> (the render, holes [H, W] bool (alpha < HOLE_ALPHA), stretched [H, W] bool: covered, and what shows
    is Gaussians larger than ``stretch_px`` pixels: they alone cover at least half of the pixel and lie no
    deeper than the render's depth there (a second render of only those, usually few)."""
    sel = view_cull(params, cam)
    part = subset(params, sel)
    out = rf.render(part, cam)
    holes = out.alpha < HOLE_ALPHA
    large = np.flatnonzero(projected_sigma_px(part, cam) > stretch_px)
    if len(large) == 0:
        return out, holes, np.zeros_like(holes)
    big = rf.render(subset(part, large), cam)
    with np.errstate(invalid="ignore"):
        front = np.nan_to_num(big.depth, nan=np.inf) <= np.nan_to_num(out.depth, nan=np.inf) * 1.02
    return out, holes, ~holes & (big.alpha >= 0.5) & front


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
    found = []
    for n, d, _ in planes:
        share = float(np.mean(np.abs(pts @ n - d) <= tol * (1 + np.linalg.norm(pts - origin, axis=1))))
        if share >= least:
            found.append((n, d, share))
    return sorted(found, key=lambda t: -t[2])


def hole_depth(cam: rf.RasterCamera, alpha: np.ndarray, depth: np.ndarray, holes: np.ndarray,
               planes: list[tuple[np.ndarray, float, str]], rim_px: int = 2, split_ratio: float = 1.15,
               plane_tol: float = 0.05, snap: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """-> (radial depth [H, W] (nan where none could be given), source [H, W] int8: 0 none, 1 the far rim's
    membrane, 2 a layout plane). ``depth``: the render's radial depth (nan where nothing shows)."""
    rays = pixel_rays(cam)
    forward = -np.asarray(cam.rotation, np.float64)[:, 2]
    cosang = rays @ forward  # radial -> view depth
    known = ~holes & np.isfinite(depth)
    inv_z = np.where(known, 1.0 / np.maximum(np.nan_to_num(depth, nan=1.0) * cosang, 1e-6), 0.0)
    out = np.full(holes.shape, np.nan)
    source = np.zeros(holes.shape, np.int8)
    count, labels = cv2.connectedComponents(holes.astype(np.uint8), connectivity=8)
    kernel = np.ones((2 * rim_px + 1, 2 * rim_px + 1), np.uint8)
    for k in range(1, count):
        comp = labels == k
        ys, xs = np.nonzero(comp)
        y0, y1 = max(0, ys.min() - rim_px - 1), min(comp.shape[0], ys.max() + rim_px + 2)
        x0, x1 = max(0, xs.min() - rim_px - 1), min(comp.shape[1], xs.max() + rim_px + 2)
        c = comp[y0:y1, x0:x1]
        rim = cv2.dilate(c.astype(np.uint8), kernel).astype(bool) & ~c & known[y0:y1, x0:x1]
        if not rim.any():
            continue
        rim_depth = depth[y0:y1, x0:x1][rim]
        far = np.zeros_like(rim)
        far[rim] = _far_rim(rim_depth, split_ratio)
        # the membrane: unknown = the component, boundary = the far rim, barrier = everything else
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
