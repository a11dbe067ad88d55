"""The fast CPU Gaussian rasteriser: compiled (numba), tile-based, forward and backward.

The same maths as ``strata.ops.rasterize_reference`` (EWA projection with the Jacobian clamped to
1.3x the frustum, the LOW_PASS (0.1 px^2) low-pass, alpha = min(0.99, o exp(power)) dropped below 1/255, each
Gaussian's pixel box as the reference enumerates it, front-to-back compositing that stops once T
falls below 1e-4; camera looks down -Z, +Y up), view-independent colour (SH DC only:
colour = 0.5 + C0 f_dc is linear, so d/d f_dc = C0 d/d colour), and the gradients of the
composited RGB with respect to means, log-scales, quaternions (xyzw, unnormalised), colours and
opacity logits.

How it runs: one parallel pass projects every Gaussian; the visible ones are sorted by distance from the camera
and binned into 16x16-pixel tiles (each tile's list is front to back); the forward pass runs tiles
in parallel and keeps, per pixel, the final transmittance and the last contributing list entry;
the backward pass walks each pixel's list back to front (recovering T_i = T_{i+1} / (1 - a_i)),
tiles dealt round-robin to one gradient buffer per thread (no atomics), then one parallel pass
chains the 2D gradients back through the projection. float64 throughout.

This module holds the types and the entry points (``render``, ``render_backward``, ``rasterize``);
the compiled kernels are in ``raster_project`` (projection, packed layout), ``raster_forward``
(binning, compositing) and ``raster_backward`` (the two gradient passes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .raster_backward import _backward_pixels, _backward_project
from .raster_forward import _bin, _forward, _gather
from .raster_project import _NG, _NP, NEAR, TILE, _project

__all__ = ["NEAR", "TILE", "GaussianGrads", "GaussianParams", "RasterCamera", "RasterResult", "rasterize", "render",
           "render_backward", "tiles_reached"]


@dataclass(frozen=True)
class RasterCamera:
    rotation: np.ndarray  # [3, 3] camera -> world (columns right, up, back)
    position: np.ndarray  # [3] metres
    focal: float  # pixels
    width: int
    height: int

    @staticmethod
    def from_fov(rotation: np.ndarray, position: np.ndarray, fov_y_deg: float, width: int, height: int) -> "RasterCamera":
        return RasterCamera(np.asarray(rotation, np.float64), np.asarray(position, np.float64),
                            float(height / 2 / np.tan(np.radians(fov_y_deg) / 2)), int(width), int(height))


@dataclass
class GaussianParams:
    """The optimised parameterisation (float64, C-contiguous)."""
    means: np.ndarray  # [N, 3] world metres
    log_scales: np.ndarray  # [N, 3] log sigma (metres)
    quats: np.ndarray  # [N, 4] xyzw, any length > 0
    colors: np.ndarray  # [N, 3] base colour 0.5 + C0 f_dc (clamped at 0 when rendered)
    opacity_logits: np.ndarray  # [N] logit of opacity

    @property
    def count(self) -> int:
        return len(self.means)

    @staticmethod
    def from_linear(positions, scales, rotations, colors, alphas) -> "GaussianParams":
        a = np.clip(np.asarray(alphas, np.float64), 1e-6, 1 - 1e-6)
        return GaussianParams(np.ascontiguousarray(positions, np.float64), np.ascontiguousarray(np.log(np.asarray(scales, np.float64))),
                              np.ascontiguousarray(rotations, np.float64), np.ascontiguousarray(colors, np.float64),
                              np.ascontiguousarray(np.log(a / (1 - a))))


@dataclass
class RasterResult:
    rgb: np.ndarray  # [H, W, 3]
    alpha: np.ndarray  # [H, W]
    depth: np.ndarray  # [H, W] alpha-weighted radial depth (nan where alpha == 0)
    state: tuple  # what the backward pass needs


@dataclass
class GaussianGrads:
    means: np.ndarray
    log_scales: np.ndarray
    quats: np.ndarray
    colors: np.ndarray
    opacity_logits: np.ndarray
    mean2d: np.ndarray  # [N, 2] d loss / d image mean (pixels): what densification accumulates


def _checked(params: GaussianParams) -> GaussianParams:
    n = len(params.means)
    arrays = {}
    for name, shape in (("means", (n, 3)), ("log_scales", (n, 3)), ("quats", (n, 4)), ("colors", (n, 3)), ("opacity_logits", (n,))):
        a = np.ascontiguousarray(getattr(params, name), np.float64)
        if a.shape != shape:
            raise ValueError(f"raster_fast: {name} has shape {a.shape}, expected {shape}")
        arrays[name] = a
    return GaussianParams(**arrays)


def _projected(p: GaussianParams, camera: RasterCamera):
    """Every Gaussian's packed 2D data and pixel box, its visibility and depth-order key, the distance from the camera (``raster_project._project``)."""
    n = p.count
    packed = np.zeros((n, _NP))
    box = np.zeros((n, 4), np.int64)
    visible = np.zeros(n, np.bool_)
    z = np.zeros(n)
    _project(p.means, p.log_scales, p.quats, p.colors, p.opacity_logits, np.ascontiguousarray(camera.rotation.T, np.float64),
             np.ascontiguousarray(camera.position, np.float64), camera.focal, camera.width, camera.height, NEAR, packed, box, visible, z)
    return packed, box, visible, z


def _tile_ranges(box: np.ndarray, tile: int) -> tuple[np.ndarray, ...]:  # [M, 4] pixel boxes -> tile x0, x1, y0, y1 (inclusive)
    return box[:, 0] // tile, box[:, 1] // tile, box[:, 2] // tile, box[:, 3] // tile


def tiles_reached(params: GaussianParams, camera: RasterCamera, tile: int = TILE) -> np.ndarray:
    """-> [tiles_y * tiles_x] bool: the tiles some of ``params`` is binned into when rendered by ``camera``
    (its pixel box meets them): outside these a render of a scene with and without ``params`` is the same."""
    p = _checked(params)
    tiles_x, tiles_y = (camera.width + tile - 1) // tile, (camera.height + tile - 1) // tile
    hit = np.zeros((tiles_y + 1, tiles_x + 1), np.int64)
    if p.count:
        _, box, visible, _ = _projected(p, camera)
        x0, x1, y0, y1 = _tile_ranges(box[visible], tile)
        for ys, xs, sign in ((y0, x0, 1), (y0, x1 + 1, -1), (y1 + 1, x0, -1), (y1 + 1, x1 + 1, 1)):  # box corners of a 2D difference array
            np.add.at(hit, (ys, xs), sign)
    return hit.cumsum(0).cumsum(1)[:tiles_y, :tiles_x].ravel() > 0


def render(params: GaussianParams, camera: RasterCamera, background=(0.0, 0.0, 0.0), tile: int = TILE,
           tiles: np.ndarray | None = None) -> RasterResult:
    """``tiles``: [tiles_y * tiles_x] bool, draw only these tiles (their pixels exactly as a whole render draws
    them; elsewhere rgb and alpha 0, depth nan); only Gaussians binned into them are sorted and binned.
    None: every tile."""
    p = _checked(params)
    w, h = camera.width, camera.height
    tiles_x, tiles_y = (w + tile - 1) // tile, (h + tile - 1) // tile
    packed, box, visible, z = _projected(p, camera)
    if tiles is None:
        active = np.ones(tiles_x * tiles_y, np.bool_)
    else:
        active = np.ascontiguousarray(tiles, np.bool_)
        if active.shape != (tiles_x * tiles_y,):
            raise ValueError(f"raster_fast: tiles has shape {active.shape}, expected {(tiles_x * tiles_y,)}")
        table = np.zeros((tiles_y + 1, tiles_x + 1), np.int64)  # active tiles' summed-area table
        table[1:, 1:] = active.reshape(tiles_y, tiles_x).cumsum(0).cumsum(1)
        x0, x1, y0, y1 = _tile_ranges(box, tile)
        y0, y1, x0, x1 = (np.clip(a, 0, lim) for a, lim in ((y0, tiles_y - 1), (y1, tiles_y - 1), (x0, tiles_x - 1), (x1, tiles_x - 1)))
        visible &= table[y1 + 1, x1 + 1] - table[y0, x1 + 1] - table[y1 + 1, x0] + table[y0, x0] > 0
    vis = np.flatnonzero(visible)
    order = vis[np.argsort(z[vis], kind="stable")].astype(np.int64)
    spacked = np.empty((len(order), _NP))
    sbox = np.empty((len(order), 4), np.int64)
    _gather(order, packed, box, spacked, sbox)
    start, entries = _bin(np.arange(len(order), dtype=np.int64), sbox, tile, tiles_x, tiles_y)
    bg = np.asarray(background, np.float64)
    full = tiles is None
    rgb = np.empty((h, w, 3)) if full else np.zeros((h, w, 3))
    acc = np.empty((h, w)) if full else np.zeros((h, w))
    depth = np.empty((h, w)) if full else np.full((h, w), np.nan)
    t_final = np.empty((h, w)) if full else np.ones((h, w))
    last = np.empty((h, w), np.int64) if full else np.full((h, w), -1, np.int64)
    _forward(start, entries, spacked, sbox, tile, tiles_x, w, h, bg, active, rgb, acc, depth, t_final, last)
    return RasterResult(rgb, acc, depth, (p, camera, bg, tile, tiles_x, order, start, entries, spacked, sbox, t_final, last))


def render_backward(result: RasterResult, grad_rgb: np.ndarray, geometry: bool = True) -> GaussianGrads:
    """d loss / d parameters from d loss / d rgb ([H, W, 3]). ``geometry`` False: the means' and quaternions'
    gradients are not computed (left zero; every other group is the same to the bit): for an optimiser that
    never steps them (the capture refinement)."""
    p, camera, bg, tile, tiles_x, order, start, entries, spacked, sbox, t_final, last = result.state
    w, h = camera.width, camera.height
    grad_rgb = np.ascontiguousarray(grad_rgb, np.float64)
    if grad_rgb.shape != (h, w, 3):
        raise ValueError(f"raster_fast: grad_rgb has shape {grad_rgb.shape}, expected {(h, w, 3)}")
    nchunks = max(1, numba.get_num_threads())
    buf = np.zeros((nchunks, len(order), _NG))
    _backward_pixels(start, entries, spacked, sbox, tile, tiles_x, w, h, bg, t_final, last, grad_rgb, nchunks, buf)
    n = p.count
    out = GaussianGrads(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 3)), np.zeros(n), np.zeros((n, 2)))
    wc = np.ascontiguousarray(camera.rotation.T, np.float64)
    _backward_project(order, buf, p.means, p.log_scales, p.quats, p.colors, p.opacity_logits, wc,
                      np.ascontiguousarray(camera.position, np.float64), camera.focal, w, h, bool(geometry),
                      out.means, out.log_scales, out.quats, out.colors, out.opacity_logits, out.mean2d)
    return out


def rasterize(positions, scales, rotations, colors, alphas, cam_rotation, cam_position, fov_y_deg, width, height,
              background=(0.0, 0.0, 0.0)) -> RasterResult:
    """The reference's signature (linear scales, opacities; no higher SH)."""
    return render(GaussianParams.from_linear(positions, scales, rotations, colors, alphas),
                  RasterCamera.from_fov(cam_rotation, cam_position, fov_y_deg, width, height), background)
