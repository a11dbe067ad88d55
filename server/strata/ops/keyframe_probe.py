"""Probing candidate keyframes cheaply (``strata.pipeline.keyframes.choose``): a candidate view's two
thin maps from one compiled pass over the scene, without compositing.

*Holes*: accumulated alpha under ``HOLE_ALPHA``. *Stretched*: not a hole, but one without the stretched
Gaussians (they alone cover it). A Gaussian's extent across a ray (``perpendicular_extent``: the largest
sigma, metres, of its covariance projected onto the plane normal to the ray) is measured from the
candidate and from the capture point; it is stretched where the candidate sees it ``ratio`` times wider
than the capture point did *and* it covers at least ``min_px`` candidate pixels. Measured against its own
width from the capture point, a large flat block the lift made on purpose (a quadtree block of a wall or
the floor) is not stretched; a surface Gaussian the capture point saw edge-on (long along its ray, one
pixel across) and a walker sees from the side is.

Accumulated alpha does not depend on the compositing order: 1 - alpha = prod (1 - alpha_i) over every
Gaussian reaching the pixel (the rasteriser's early stop at T < 1e-4 only moves alphas above 0.9999). So
``probe_maps`` projects each Gaussian as ``raster_fast`` does (its EWA pieces, the same pixel box and
alpha rule) and multiplies its (1 - alpha) into two transmittance maps, all Gaussians and the unstretched
ones: no sort, no tile lists, no colours. ``probe_maps_reference`` renders the scene twice with
``raster_fast`` (everything; the unstretched Gaussians only), with numpy flags; the tests compare them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from . import raster_fast as rf
from .keyframes import CULL_MARGIN, CULL_PAD_PX, HOLE_ALPHA, subset
from .raster_forward import _pair_alpha, _row_span
from .raster_project import NEAR, _camera_covariance, _footprint, _to_camera
from .rasterize_reference import ALPHA_MIN, FRUSTUM_CLAMP

JIT = dict(cache=True, error_model="numpy", fastmath=False)


@dataclass(frozen=True)
class ProbeScene:
    """What every probe of one scene shares (computed once)."""
    params: rf.GaussianParams
    radius: np.ndarray  # [N] CULL_MARGIN x the largest sigma (metres): how far a Gaussian reaches
    capture_extent: np.ndarray  # [N] perpendicular_extent across the ray from the capture point (the origin), metres

    @staticmethod
    def of(params: rf.GaussianParams) -> "ProbeScene":
        """Capture extents by a compiled pass (``capture_extents_reference``: numpy)."""
        out = np.zeros(params.count)
        _capture_extents(params.means, params.log_scales, params.quats, out)
        return ProbeScene(params, CULL_MARGIN * np.exp(params.log_scales.max(axis=1)), out)


def covariances(params: rf.GaussianParams) -> np.ndarray:
    """[N, 6] world covariances R diag(sigma^2) R^T (xx, xy, xz, yy, yz, zz), metres^2."""
    q = params.quats / np.linalg.norm(params.quats, axis=1, keepdims=True)
    x, y, z, w = q.T
    rot = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                    2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                    2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1).reshape(-1, 3, 3)
    cov = np.einsum("nik,nk,njk->nij", rot, np.exp(2 * params.log_scales), rot)
    return np.stack([cov[:, 0, 0], cov[:, 0, 1], cov[:, 0, 2], cov[:, 1, 1], cov[:, 1, 2], cov[:, 2, 2]], 1)


def _quad(cov: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (cov[:, 0] * a[:, 0] * b[:, 0] + cov[:, 3] * a[:, 1] * b[:, 1] + cov[:, 5] * a[:, 2] * b[:, 2]
            + cov[:, 1] * (a[:, 0] * b[:, 1] + a[:, 1] * b[:, 0]) + cov[:, 2] * (a[:, 0] * b[:, 2] + a[:, 2] * b[:, 0])
            + cov[:, 4] * (a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1]))


def perpendicular_extent(cov: np.ndarray,  # [N, 6] world covariances
                         dirs: np.ndarray,  # [N, 3] unit ray directions
                         ) -> np.ndarray:  # [N] metres
    """The largest sigma of each covariance projected onto the plane normal to its ray: its width as seen
    along that ray (the square root of the larger eigenvalue of the 2x2 covariance in that plane)."""
    helper = np.where((np.abs(dirs[:, 0]) < 0.9)[:, None], np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    e1 = np.cross(dirs, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(dirs, e1)
    a, b, c = _quad(cov, e1, e1), _quad(cov, e1, e2), _quad(cov, e2, e2)
    return np.sqrt(np.maximum(0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b * b), 0.0))


def capture_extents_reference(params: rf.GaussianParams) -> np.ndarray:
    """[N] ``perpendicular_extent`` across the capture point's rays (numpy)."""
    dirs = params.means / np.maximum(np.linalg.norm(params.means, axis=1), 1e-9)[:, None]
    return perpendicular_extent(covariances(params), dirs)


def stretched_flags(scene: ProbeScene, cam: rf.RasterCamera, ratio: float, min_px: float) -> np.ndarray:
    """[N] bool: the Gaussians ``cam`` sees stretched (numpy)."""
    rel = scene.params.means - cam.position
    dist = np.linalg.norm(rel, axis=1)
    ext = perpendicular_extent(covariances(scene.params), rel / np.maximum(dist, 1e-9)[:, None])
    z = -(rel @ np.asarray(cam.rotation, np.float64))[:, 2]
    px = ext * cam.focal / np.maximum(z, 1e-3)
    return (ext >= ratio * np.maximum(scene.capture_extent, 1e-12)) & (px >= min_px) & (z > 1e-3)


def probe_maps_reference(scene: ProbeScene, cam: rf.RasterCamera, ratio: float, min_px: float) -> tuple[np.ndarray, np.ndarray]:
    """-> (holes [H, W] bool, stretched [H, W] bool) from two renders of the whole scene."""
    flags = stretched_flags(scene, cam, ratio, min_px)
    holes = rf.render(scene.params, cam).alpha < HOLE_ALPHA
    plain = rf.render(subset(scene.params, np.flatnonzero(~flags)), cam).alpha < HOLE_ALPHA
    return holes, ~holes & plain


def probe_maps(scene: ProbeScene, cam: rf.RasterCamera, ratio: float, min_px: float) -> tuple[np.ndarray, np.ndarray]:
    """``probe_maps_reference`` from one compiled pass: the Gaussians outside the frustum (the test of
    ``keyframes.view_cull``) skipped, the others' (1 - alpha) multiplied into the two transmittance maps."""
    p = scene.params
    t_all = np.ones((cam.height, cam.width))
    t_plain = np.ones((cam.height, cam.width))
    tx, ty = (cam.width / 2 + CULL_PAD_PX) / cam.focal, (cam.height / 2 + CULL_PAD_PX) / cam.focal
    _coverage(p.means, p.log_scales, p.quats, p.opacity_logits, scene.radius, scene.capture_extent,
              np.ascontiguousarray(np.asarray(cam.rotation, np.float64).T), np.asarray(cam.position, np.float64),
              cam.focal, cam.width, cam.height, tx, ty, ratio, min_px, t_all, t_plain)
    holes = 1.0 - t_all < HOLE_ALPHA
    return holes, ~holes & (1.0 - t_plain < HOLE_ALPHA)


@njit(**JIT)
def _extent_across(sig, ux, uy, uz):  # pragma: no cover - compiled; perpendicular_extent for one covariance [3, 3] and unit ray
    hx, hy, hz = (1.0, 0.0, 0.0) if abs(ux) < 0.9 else (0.0, 1.0, 0.0)
    ax, ay, az = uy * hz - uz * hy, uz * hx - ux * hz, ux * hy - uy * hx
    n = np.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / n, ay / n, az / n
    bx, by, bz = uy * az - uz * ay, uz * ax - ux * az, ux * ay - uy * ax
    qa = sig[0, 0] * ax * ax + sig[1, 1] * ay * ay + sig[2, 2] * az * az + 2 * (sig[0, 1] * ax * ay + sig[0, 2] * ax * az + sig[1, 2] * ay * az)
    qc = sig[0, 0] * bx * bx + sig[1, 1] * by * by + sig[2, 2] * bz * bz + 2 * (sig[0, 1] * bx * by + sig[0, 2] * bx * bz + sig[1, 2] * by * bz)
    qb = (sig[0, 0] * ax * bx + sig[1, 1] * ay * by + sig[2, 2] * az * bz + sig[0, 1] * (ax * by + ay * bx)
          + sig[0, 2] * (ax * bz + az * bx) + sig[1, 2] * (ay * bz + az * by))
    return np.sqrt(max(0.5 * (qa + qc) + np.sqrt(0.25 * (qa - qc) ** 2 + qb * qb), 0.0))


@njit(**JIT)
def _capture_extents(means, log_scales, quats, out):  # pragma: no cover - compiled
    eye = np.eye(3)
    rot, m, sig, tmp, sigc = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for i in range(means.shape[0]):
        _camera_covariance(i, log_scales, quats, eye, rot, m, sig, tmp, sigc)
        d = max(np.sqrt(means[i, 0] ** 2 + means[i, 1] ** 2 + means[i, 2] ** 2), 1e-9)
        out[i] = _extent_across(sig, means[i, 0] / d, means[i, 1] / d, means[i, 2] / d)


def probe_maps_many(scene: ProbeScene, cams: list[rf.RasterCamera], ratio: float, min_px: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """``probe_maps`` for several cameras of one size, the probes spread over the threads; each probe's
    pass is ``probe_maps``'s own (the same maps, bit for bit)."""
    if not cams:
        return []
    h, w = cams[0].height, cams[0].width
    if any((c.height, c.width) != (h, w) for c in cams):
        raise ValueError("probe_maps_many: the cameras must share one size")
    p = scene.params
    t_all, t_plain = np.ones((len(cams), h, w)), np.ones((len(cams), h, w))
    wcs = np.ascontiguousarray(np.stack([np.asarray(c.rotation, np.float64).T for c in cams]))
    pos = np.ascontiguousarray(np.stack([np.asarray(c.position, np.float64) for c in cams]))
    focals = np.array([c.focal for c in cams], np.float64)
    tx, ty = (w / 2 + CULL_PAD_PX) / focals, (h / 2 + CULL_PAD_PX) / focals
    _coverage_many(p.means, p.log_scales, p.quats, p.opacity_logits, scene.radius, scene.capture_extent, wcs, pos, focals,
                   w, h, tx, ty, ratio, min_px, t_all, t_plain)
    out = []
    for k in range(len(cams)):
        holes = 1.0 - t_all[k] < HOLE_ALPHA
        out.append((holes, ~holes & (1.0 - t_plain[k] < HOLE_ALPHA)))
    return out


@njit(parallel=True, **JIT)
def _coverage_many(means, log_scales, quats, logits, radius, capture_extent, wcs, campos, focals, width, height,
                   tx, ty, ratio, min_px, t_all, t_plain):  # pragma: no cover - compiled
    for k in prange(wcs.shape[0]):
        _coverage(means, log_scales, quats, logits, radius, capture_extent, wcs[k], campos[k], focals[k], width, height,
                  tx[k], ty[k], ratio, min_px, t_all[k], t_plain[k])


@njit(**JIT)
def _coverage(means, log_scales, quats, logits, radius, capture_extent, wc, campos, focal, width, height,
              tx, ty, ratio, min_px, t_all, t_plain):  # pragma: no cover - compiled
    lim_x = FRUSTUM_CLAMP * (width / 2) / focal
    lim_y = FRUSTUM_CLAMP * (height / 2) / focal
    sx, sy = np.sqrt(1 + tx * tx), np.sqrt(1 + ty * ty)
    rot, m, sig, tmp, sigc = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for i in range(means.shape[0]):
        d0, d1, d2, p0, p1, p2 = _to_camera(i, means, campos, wc)
        zp = max(-p2, 0.0)
        r = radius[i]
        if not (-p2 + r > 1e-3 and abs(p0) <= tx * zp + r * sx and abs(p1) <= ty * zp + r * sy):
            continue  # outside the frustum (view_cull's test)
        ok, u, v, ca, cb, cc, o, x0, x1, y0, y1, z = _footprint(i, means, log_scales, quats, logits, wc, campos, focal, width,
                                                                height, NEAR, lim_x, lim_y, True, rot, m, sig, tmp, sigc)
        if not ok:
            continue
        dist = max(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2), 1e-9)
        ext = _extent_across(sig, d0 / dist, d1 / dist, d2 / dist)
        stretched = ext >= ratio * max(capture_extent[i], 1e-12) and ext * focal / max(z, 1e-3) >= min_px
        floor = np.log(ALPHA_MIN / o) - 1e-9
        for py in range(y0, y1 + 1):
            dy = py + 0.5 - v
            xa, xb = _row_span(dy, u, ca, cb, cc, floor, x0, x1)
            for px in range(xa, xb + 1):
                a = _pair_alpha(px + 0.5 - u, dy, ca, cb, cc, o, floor)
                if a == 0.0:
                    continue
                t_all[py, px] *= 1.0 - a
                if not stretched:
                    t_plain[py, px] *= 1.0 - a

def pixel_boxes(params: rf.GaussianParams, cam: rf.RasterCamera, grow: float = 0.0, opacity_test: bool = True) -> np.ndarray:
    """[N, 4] int64 (x0, x1, y0, y1), inclusive: the pixels ``raster_fast.render`` evaluates each Gaussian
    over (x0 = -1: none), with its log-scales ``grow`` larger (a box only grows with the scales);
    ``opacity_test`` False: also the Gaussians too faint to render now."""
    box = np.full((params.count, 4), -1, np.int64)
    _boxes(params.means, params.log_scales + grow, params.quats, params.opacity_logits,
           np.ascontiguousarray(np.asarray(cam.rotation, np.float64).T), np.asarray(cam.position, np.float64),
           cam.focal, cam.width, cam.height, opacity_test, box)
    return box


def reaching_new(params: rf.GaussianParams, first_new: int, cam: rf.RasterCamera, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """-> (index: the Gaussians whose pixel box meets a pixel that a Gaussian from ``first_new`` on reaches,
    with its log-scales up to ``grow`` larger; those pixels [H, W] bool). Rendered alone, they give every
    such pixel exactly as the whole scene does (a pixel's value depends only on the Gaussians evaluated
    there), so the new Gaussians' gradients are the same. The slow path: render everything."""
    h, w = cam.height, cam.width
    old = pixel_boxes(subset(params, np.arange(first_new)), cam)
    new = pixel_boxes(subset(params, np.arange(first_new, params.count)), cam, grow, opacity_test=False)
    reach = np.zeros((h + 1, w + 1), np.int64)  # box corners, summed into the reached mask
    on = new[new[:, 0] >= 0]
    np.add.at(reach, (on[:, 2], on[:, 0]), 1)
    np.add.at(reach, (on[:, 2], on[:, 1] + 1), -1)
    np.add.at(reach, (on[:, 3] + 1, on[:, 0]), -1)
    np.add.at(reach, (on[:, 3] + 1, on[:, 1] + 1), 1)
    mask = reach.cumsum(0).cumsum(1)[:h, :w] > 0
    sat = np.zeros((h + 1, w + 1), np.int64)  # summed-area table of the mask: does an old box meet it?
    sat[1:, 1:] = mask.cumsum(0).cumsum(1)
    x0, x1, y0, y1 = old.T
    hit = (x0 >= 0) & ((sat[np.maximum(y1, 0) + 1, np.maximum(x1, 0) + 1] - sat[np.maximum(y0, 0), np.maximum(x1, 0) + 1]
                        - sat[np.maximum(y1, 0) + 1, np.maximum(x0, 0)] + sat[np.maximum(y0, 0), np.maximum(x0, 0)]) > 0)
    return np.concatenate([np.flatnonzero(hit), np.arange(first_new, params.count)]), mask


@njit(**JIT)
def _boxes(means, log_scales, quats, logits, wc, campos, focal, width, height, opacity_test, box):  # pragma: no cover - compiled
    lim_x = FRUSTUM_CLAMP * (width / 2) / focal
    lim_y = FRUSTUM_CLAMP * (height / 2) / focal
    rot, m, sig, tmp, sigc = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for i in range(means.shape[0]):
        ok, _, _, _, _, _, _, x0, x1, y0, y1, _ = _footprint(i, means, log_scales, quats, logits, wc, campos, focal, width,
                                                             height, NEAR, lim_x, lim_y, opacity_test, rot, m, sig, tmp, sigc)
        if ok:
            box[i, 0], box[i, 1], box[i, 2], box[i, 3] = x0, x1, y0, y1
