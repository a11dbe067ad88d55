"""Stage "capture solve": the Gaussians' colours solved so the scene, seen from its capture point, is its panorama.

The capture-point invariant (DESIGN.md): from the capture point depth does not matter, so the composed
scene must reproduce the input panorama there. Overlapping Gaussians blur (each spans ~0.5 px sigma,
plus the rasteriser's LOW_PASS px^2 low-pass), merged blocks carry one colour, and a layer's or an object's
edge pixels blend with what lies behind: colours copied from the pixels cannot be the colours that
render back to the pixels. For fixed geometry and opacities the render is linear in the colours
(``strata.ops.raster_weights``), so this stage solves

    min_c  sum_views || W_v c - y_v ||^2 + lambda || D^(1/2) (c - c0) ||^2

for every Gaussian the capture views see (D = the diagonal of W^T W: each Gaussian is held to its
lifted colour corrected by the mean residual over the pixels it makes, in proportion to how much it is
seen; Gaussians nothing sees keep theirs), by
Jacobi-preconditioned conjugate gradients on the normal equations, the three channels at once.
The views are a cube rotated off the axes (so they are not the evaluation's views,
``strata.eval.capture``), at the panorama's angular resolution; y is the panorama resampled into them.
Colours are then clipped to [0, 1] (the renderers clamp at 0; SPZ stores about -0.44..1.44).

Geometry is what the bundle will store: positions, scales, rotations and opacities go through the SPZ
quantisation first, so the solved colours are the right ones for the file the viewer reads.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from scipy.spatial.transform import Rotation

from ..bundle.io import decode_splats, encode_splats
from ..bundle.scene_bundle import object_to_world
from ..bundle.splats import Splats
from ..bundle.spz import SpzWriteOptions, colour_level, level_colour
from ..ops import raster_fast as rf
from ..ops.keyframes import pixel_rays, view_cull
from ..ops.keyframes import subset as view_subset
from ..ops.raster_sums import weighted_sums_views
from ..ops.raster_weights import ScipyWeightProducts, WeightProducts, conjugate_gradients, render_weights_views, seen_columns
from ..ops.erp_area import pinhole_pixel_radius, sample_erp_area, summed_area
from ..ops.tangent import cube_views, view_rotation
from .errors import StageError

CLIP_LO, CLIP_HI = 0.0, 1.0  # the renderers clamp colours at 0; above 1 is clipped by the display
HELD_OUT_TILT = (-19.0, -23.0, 41.0)  # the held-out cube (yaw, pitch, roll degrees): neither the solve's nor the evaluation's views


@dataclass(frozen=True)
class CaptureSolveConfig:
    enabled: bool = True
    scale: float = 0.42  # view side per panorama width: at fov 96 a face centre pixel is then 0.85 of an ERP pixel at the equator (finer everywhere else)
    max_size: int = 640  # ... at most this many pixels a side (2048 px panoramas: 640, still finer than the 512 px evaluation views; 45 -> ~25 s)
    fov: float = 96.0  # degrees; a little past 90 so the cube's faces overlap at their edges
    tilt: tuple[float, float, float] = (27.0, 31.0, 13.0)  # the cube's rotation (yaw, pitch, roll degrees): off the evaluation's views
    regularization: float = 0.5  # lambda: the pull towards the lifted colours, relative to how much a Gaussian is seen (0.01 / 0.1 / 0.5: 30.2 / 30.6 / 30.9 dB on the living room, less ringing)
    iterations: int = 80  # most conjugate-gradient iterations
    tolerance: float = 1e-4  # stop when the residual norm falls below this share of the right-hand side's
    held_out_scale: float = 0.278  # the held-out views' side per panorama width: at fov 96 the evaluation's angular resolution (W / 4 per 90 degrees)
    min_weight: float = 1e-3  # compositing weights under this are left out (``render_weights``): ~40 % of them, 0.4 % of a pixel's colour

    def validate(self) -> None:
        if not 0.05 <= self.scale <= 1.0:
            raise StageError("capture.scale", f"{self.scale} must be within 0.05..1")
        if not 32 <= self.max_size <= 2048:
            raise StageError("capture.max_size", f"{self.max_size} must be within 32..2048")
        if not 90 <= self.fov <= 120:
            raise StageError("capture.fov", f"{self.fov} must be within 90..120 degrees (the cube must cover the sphere)")
        if not self.regularization > 0:
            raise StageError("capture.regularization", f"{self.regularization} must be > 0")
        if self.iterations < 1:
            raise StageError("capture.iterations", f"{self.iterations} must be >= 1")
        if not 0 <= self.min_weight < 0.1:
            raise StageError("capture.min_weight", f"{self.min_weight} must be within [0, 0.1)")


def solve_cameras(width: int, config: CaptureSolveConfig) -> list[rf.RasterCamera]:
    size = int(min(config.max_size, max(32, round(config.scale * width))))
    tilt = Rotation.from_euler("YXZ", config.tilt, degrees=True).as_matrix()
    return [rf.RasterCamera.from_fov(tilt @ view_rotation(f), np.zeros(3), config.fov, size, size) for f in cube_views(config.fov)]


def _camera_directions(cam: rf.RasterCamera) -> np.ndarray:  # [H, W, 3] world unit directions of the pixel centres
    return pixel_rays(cam)


QUANTISE_SPZ = SpzWriteOptions(gzip_level=0)  # the bundle's SPZ quantisation, its gzip stream left uncompressed


# SPZ stores a colour to 1/135 of the black-white range: round to nearest puts white (1.0) at 0.9978 and black at
# +0.0022, half a level of the display off, and a scene clipped to white in places holds many such Gaussians
# (the house-stairs render at 1024: 36 % of its Gaussians; the file cost 0.58 dB at the capture point). A colour at
# a bound is stored as the first level at or past it instead, which the renderers' clamp (at 0) and the display's
# (at 1) show as the bound itself.
STORED_WHITE = level_colour(np.ceil(colour_level(CLIP_HI)))  # 1.0052
STORED_BLACK = level_colour(np.floor(colour_level(CLIP_LO)))  # -0.0052


def stored_past_the_bounds(colors: np.ndarray) -> np.ndarray:
    """Colours at (or past) white / black -> the SPZ level just past that bound (STORED_WHITE / STORED_BLACK)."""
    out = np.where(colors >= CLIP_HI, STORED_WHITE, colors)
    return np.where(out <= CLIP_LO, STORED_BLACK, out)


def quantised(s: Splats, fractional_bits: int | None = None) -> Splats:
    """``s`` as the bundle will store it: an SPZ round trip (``bundle.io.as_stored``) with the same blocks in an
    uncompressed gzip stream, so the same values without the time compressing them (a 2048 scene: ~1 s).
    ``fractional_bits``: the positions' fixed point of the file ``s`` will be part of (None: ``s``'s own)."""
    options = QUANTISE_SPZ if fractional_bits is None else replace(QUANTISE_SPZ, fractional_bits=fractional_bits)
    return decode_splats(encode_splats(s, "spz", options), "stored.spz")


def solve_colors(splats: Splats, panorama: np.ndarray,  # [H, W, 3] uint8
                 config: CaptureSolveConfig = CaptureSolveConfig(), reference: bool = False) -> tuple[np.ndarray, dict]:
    """-> (colours [N, 3] in [0, 1] for ``splats`` (world space, everything the capture point shows),
    a report). Geometry is used as given: quantise it first (``quantised``) to solve for the file.
    The weights are float32 and their products compiled and parallel (``WeightProducts``); ``reference``:
    float64 weights through scipy's products (the slow path, which the tests compare)."""
    config.validate()
    start = time.perf_counter()
    n = splats.count
    c0 = np.clip(splats.colors.astype(np.float64), 0, 1)
    if n == 0:
        return c0, {"solved": 0, "seconds": 0.0}
    params = rf.GaussianParams.from_linear(splats.positions, np.maximum(splats.scales, 1e-9), splats.rotations, c0, splats.alphas)
    pano = panorama.astype(np.float32) / 255.0
    products = ScipyWeightProducts if reference else WeightProducts
    cams = solve_cameras(panorama.shape[1], config)
    w, _ = render_weights_views(params, cams, min_weight=config.min_weight, dtype=np.float64 if reference else np.float32)
    y = _targets(pano, cams)
    # only the Gaussians some view sees are unknowns: their columns, renumbered (every stored weight is > 0)
    w, seen = seen_columns(w)
    if len(seen) == 0:  # no view sees anything: every colour stays
        return c0, {"solved": 0, "pixels": int(w.shape[0]), "weights": 0, "seconds": round(time.perf_counter() - start, 3)}
    a = products(w)
    colsum, d = a.column_sums()  # sum of each column, diag(W^T W)
    lam = config.regularization * d
    x0 = c0[seen]
    # the prior each colour is held to: its lifted colour plus the mean residual over the pixels it makes
    # (weighted as it makes them), so an offset (a removed shadow, an inpainted patch the capture point
    # still sees) is corrected in full while the pull keeps the deconvolution from ringing
    prior = np.clip(x0 + a.transpose(y - a @ x0) / np.maximum(colsum, 1e-12)[:, None], CLIP_LO, CLIP_HI)
    b = a.transpose(y) + lam[:, None] * prior
    precond = 1.0 / (d + lam)
    if reference:
        x, it = _conjugate_gradients_reference(a, lam, precond, b, prior.copy(), config.iterations, config.tolerance)
    else:
        x, it = conjugate_gradients(a, lam, precond, b, prior.copy(), config.iterations, config.tolerance)
    solved = np.clip(x, CLIP_LO, CLIP_HI)
    # A solution that fits these views need not fit others (the rasteriser's low-pass dilation and its
    # depth order depend on the view): the step from the lifted colours is taken only as far as it helps
    # a second, held-out cube of views at the evaluation's resolution (closed form: the residual is
    # linear in the step), so the solve never makes the capture view worse than the lift.
    step, held_before, held_after = _held_out_step(params, seen, x0, solved, pano, config, reference)
    out = c0.copy()
    out[seen] = x0 + step * (solved - x0)
    out = stored_past_the_bounds(out)
    residual = a @ out[seen] - y
    report = {"solved": len(seen), "pixels": int(w.shape[0]), "weights": int(w.nnz), "iterations": it,
              "rms_before": round(float(np.sqrt(np.mean((a @ x0 - y) ** 2))) * 255, 3),
              "rms_after": round(float(np.sqrt(np.mean(residual**2))) * 255, 3),
              "held_out_rms_before": round(held_before * 255, 3), "held_out_rms_after": round(held_after * 255, 3),
              "step": round(step, 4), "clipped": round(float(np.mean((x < CLIP_LO) | (x > CLIP_HI))), 5),
              "seconds": round(time.perf_counter() - start, 3)}
    return out, report


def _conjugate_gradients_reference(a, lam: np.ndarray, precond: np.ndarray, b: np.ndarray, x: np.ndarray,
                                   iterations: int, tolerance: float) -> tuple[np.ndarray, int]:
    """``ops.raster_weights.conjugate_gradients`` in numpy: -> (x, iterations run)."""
    def apply(v: np.ndarray) -> np.ndarray:
        return a.normal(v) + lam[:, None] * v

    r = b - apply(x)
    z = precond[:, None] * r
    p = z.copy()
    rz = (r * z).sum(0)
    bnorm = np.linalg.norm(b, axis=0)
    it = 0
    for it in range(1, iterations + 1):
        ap = apply(p)
        alpha = rz / np.maximum((p * ap).sum(0), 1e-30)
        x += alpha * p
        r -= alpha * ap
        if np.all(np.linalg.norm(r, axis=0) <= tolerance * np.maximum(bnorm, 1e-30)):
            break
        z = precond[:, None] * r
        rz_new = (r * z).sum(0)
        p = z + (rz_new / np.maximum(rz, 1e-30)) * p
        rz = rz_new
    return x, it


def view_targets(pano: np.ndarray, cam: rf.RasterCamera, table: np.ndarray | None = None) -> np.ndarray:  # [H, W, 3] float32
    """The panorama resampled into ``cam`` as the capture check's reference is (``strata.eval.capture``): each
    pixel the mean of what it spans (``ops.erp_area``), bilinear where that is a pixel or less. ``table``:
    ``summed_area(pano)``, made once for every view of a solve or a refinement (0.04 CPU s at 1024, 0.16 at 2048)."""
    return sample_erp_area(pano, _camera_directions(cam), pinhole_pixel_radius(cam.focal, cam.width, cam.height), table)


def _targets(pano: np.ndarray, cams: list[rf.RasterCamera]) -> np.ndarray:  # [sum H*W, 3] float64: the panorama resampled into cams
    table = summed_area(pano)
    return np.concatenate([view_targets(pano, cam, table).reshape(-1, 3) for cam in cams]).astype(np.float64)


def _held_out_step(params: rf.GaussianParams, seen: np.ndarray, x0: np.ndarray, solved: np.ndarray, pano: np.ndarray,
                   config: CaptureSolveConfig, reference: bool = False) -> tuple[float, float, float]:
    """-> (the step t in [0, 1] along solved - x0 that best fits the held-out views, their rms before, after).
    ``seen``: the indices of the solved Gaussians."""
    held = replace(config, tilt=HELD_OUT_TILT, scale=config.held_out_scale)
    cams = solve_cameras(pano.shape[1], held)
    y = _targets(pano, cams)
    delta = np.zeros_like(params.colors)
    delta[seen] = solved - x0
    if reference:
        w, _ = render_weights_views(params, cams, min_weight=config.min_weight, dtype=np.float64)
        a = ScipyWeightProducts(w)  # every Gaussian's column: what only these views see counts too
        r0, dr = a @ params.colors - y, a @ delta
    else:  # the two products without the matrix (the float32 weights' sums to the bit: ``ops.raster_sums``)
        both = weighted_sums_views(params, cams, np.concatenate([params.colors, delta], axis=1), min_weight=config.min_weight,
                                   dtype=np.float32)
        r0, dr = both[:, :3] - y, both[:, 3:]
    denom = float((dr * dr).sum())
    step = float(np.clip(-(r0 * dr).sum() / denom, 0.0, 1.0)) if denom > 0 else 0.0
    return step, float(np.sqrt(np.mean(r0**2))), float(np.sqrt(np.mean((r0 + step * dr) ** 2)))


@dataclass
class ScenePart:
    """One splat set of the scene as the bundle stores it: a layer (world frame) or an object (local
    frame + ``transform``)."""
    splats: Splats
    transform: dict | None = None  # translation, rotation (xyzw), scale; None: world frame


def world(part: ScenePart) -> Splats:
    return part.splats if part.transform is None else object_to_world(part.splats, part.transform)


def merged(parts: list[ScenePart]) -> Splats:
    return Splats.concat([world(p) for p in parts if p.splats.count])


def solve_parts(parts: list[ScenePart], panorama: np.ndarray, config: CaptureSolveConfig = CaptureSolveConfig()) -> tuple[list[ScenePart], dict]:
    """Quantise every part as the bundle will store it, solve the colours of the whole scene at once
    (``solve_colors``), and give each part its own. -> (new parts, the report)."""
    stored = stored_parts(parts)
    colors, report = solve_colors(merged(stored), panorama, config)
    return give_back(stored, colors), report


def stored_parts(parts: list[ScenePart]) -> list[ScenePart]:
    """Every part as the bundle will store it (SPZ round trip), in its own frame."""
    return [ScenePart(quantised(p.splats) if p.splats.count else p.splats, p.transform) for p in parts]


def give_back(stored: list[ScenePart], colors: np.ndarray, alphas: np.ndarray | None = None,
              scale_factor: np.ndarray | None = None) -> list[ScenePart]:
    """The whole scene's per-Gaussian results (``merged(stored)``'s order) split back into the parts: their
    colours, opacities (None: as stored) and scales times ``scale_factor`` (None: as stored; an object's local
    scales by the same factor as its world ones, its transform scaling uniformly)."""
    out, at = [], 0
    for p in stored:
        s, sl = p.splats, slice(at, at + p.splats.count)
        scales = s.scales if scale_factor is None else s.scales * scale_factor[sl]
        out.append(ScenePart(Splats(s.positions, scales, s.rotations, colors[sl], s.alphas if alphas is None else alphas[sl]), p.transform))
        at += s.count
    return out


# ---------------------------------------------------------------- the capture refinement

REFINE_GPU_ITERATIONS = 300  # the automatic count where gsplat runs (CUDA): seconds there, minutes on 2 CPU cores
# ... and on the CPU, REFINE_CPU_ITERATIONS for panoramas up to REFINE_CPU_MAX_WIDTH px wide (~2.3 CPU s an
# iteration at 1024 with views at 1.5x, ``scale``; 2048: ~4x the Gaussians and pixels, past the build's budget). Fitted on views at the capture
# views' own resolution (6b3fe08's 5 iterations) it gained 0.9..2.8 dB there on all 19 bench inputs but lost up to
# 3.3 dB on the same views magnified 3x (15 of 19); at 1.5x, 3 iterations, it gained on all 19 at both (+1.24..2.66 dB
# at the capture views, +0.87..2.21 magnified; bench/results/capture_fidelity_refine.json, README "capture refinement").
# It runs after the keyframes (build.py): before them, their second colour solve (03d6cac) scored a refined scene below
# the refine stage's check and the keyframes were undone (living room at 256: refine 40.54 dB, re-solved 40.10)
REFINE_CPU_ITERATIONS = 3
REFINE_CPU_MAX_WIDTH = 1024
OPACITY_RANGE = (0.02, 0.995)  # a refined opacity stays within this (never gone: the pixel it stands for is seen)
REFINED = ("log_scales", "colors", "opacity_logits")  # what the refinement steps (means and rotations never)


@dataclass(frozen=True)
class CaptureRefineConfig:
    """Stage "capture refine": colours, opacities and sizes optimised together against the panorama.

    The colour solve is linear and so cannot change how much of a pixel each Gaussian covers: one Gaussian
    per ERP pixel, opaque, under the rasterisers' depth order and LOW_PASS low-pass, reproduces the
    panorama only to ~32-34 dB even with colours solved on the evaluation's own views. Letting opacities
    and sizes move as well (Adam on the rendered views, the loss PSNR measures) goes past that bound
    (the master-bedroom photo at 512 px, one Gaussian per pixel: 30.5 -> 34.9 dB in 150 iterations). Means and
    rotations are never stepped, so every Gaussian stays on its own pixel's ray (the capture-point
    invariant cannot be traded for the loss) and off-centre views keep the lifted geometry.

    Views: each iteration a cube at a fresh random rotation (seeded), 90 degrees, ``scale`` x the panorama width a
    side: never the evaluation's fixed views, and finer than the panorama. The rasterisers' LOW_PASS (0.1 px^2) is
    0.4 of a lifted Gaussian's own variance (sigma ~0.5 px) at one view pixel per ERP pixel; fitted there, the loss pays the
    low-pass back by sharpening (sizes shrunk, colours and opacities contrasted), which a screen that magnifies
    the same Gaussians shows as a grid of dots (granite lake photo at 1024, 5 iterations at 1x: capture views
    37.16 -> 38.42 dB, magnified 3x 37.82 -> 35.52; a floor on the sizes at their start still lost 0.67 dB
    magnified, colours and opacities alone 1.21). At 1.5x the low-pass is 0.044 px^2 of an ERP pixel and
    what the loss rewards holds magnified too (3 iterations: 38.68 / 39.23 dB)."""
    # -1: automatic (REFINE_GPU_ITERATIONS with gsplat and CUDA, else REFINE_CPU_ITERATIONS up to REFINE_CPU_MAX_WIDTH
    # px wide, none wider); 0: off
    iterations: int = -1
    # view side per panorama width (fov 90; 0.25: a view's centre pixel spans an ERP pixel at the equator, the
    # capture views' own resolution): 1.5x finer. Lake / procedural street at 1024 (capture views / magnified 3x, dB,
    # from 37.16 / 37.82 and 40.15 / 40.62): 0.25 x 5 iterations 38.42 / 35.52 and 41.59 / 38.95; 0.375 x 3
    # 38.68 / 39.23 and 41.98 / 42.12; 0.5 x 3 38.01 / 39.96 and 41.42 / 42.78 (1.5x the CPU seconds of 0.375)
    scale: float = 0.375
    max_size: int = 1024  # px a side at most (2048 px panoramas: 768, 1.5x too)
    # Adam's rates: colours start at the solve's optimum (a large colour step only adds noise), the gain is in
    # opacities and sizes. Granite lake photo at 1024, 10 iterations, (colour, opacity, log-scale) x (0.02, 0.1,
    # 0.02): (1, 1, 1) 34.65 dB / worst 25.77, (0.25, 2, 2) 36.56, (0.25, 4, 4) 36.77 / 26.99, (0.1, 4, 4) 36.83,
    # (0.5, 4, 4) 36.35, (0.25, 8, 8) 36.34 / 27.52; (1, 1, 1) 37.29 / 27.40 at 39 iterations, (0.25, 4, 4) 39.21 / 29.66 at 34
    lr_color: float = 0.005
    lr_opacity: float = 0.4  # on the logit
    lr_log_scale: float = 0.08
    backend: str = "auto"  # "cpu" (raster_fast), "gsplat" (CUDA), "auto" (gsplat when available)
    seed: int = 0

    def validate(self) -> None:
        if self.iterations < -1:
            raise StageError("refine.iterations", f"{self.iterations} must be -1 (automatic), 0 (off) or more")
        if not 0.05 <= self.scale <= 1.0:
            raise StageError("refine.scale", f"{self.scale} must be within 0.05..1")
        if not 32 <= self.max_size <= 2048:
            raise StageError("refine.max_size", f"{self.max_size} must be within 32..2048")
        for name in ("lr_color", "lr_opacity", "lr_log_scale"):
            if not getattr(self, name) >= 0:
                raise StageError(f"refine.{name}", f"{getattr(self, name)} must be >= 0")
        if self.backend not in ("cpu", "gsplat", "auto"):
            raise StageError("refine.backend", f"{self.backend!r} must be 'cpu', 'gsplat' or 'auto'")

    def resolved(self, width: int | None = None) -> tuple[int, str]:
        """-> (iterations, backend) this machine runs on a panorama ``width`` px wide (None: at most
        REFINE_CPU_MAX_WIDTH)."""
        from .fit import gsplat_available

        gpu = self.backend == "gsplat" or (self.backend == "auto" and gsplat_available())
        if self.backend == "gsplat" and not gsplat_available():
            raise StageError("refine.backend", "'gsplat' needs CUDA and the gsplat package; use 'cpu' or 'auto'")
        if self.iterations >= 0:
            iterations = self.iterations
        elif gpu:
            iterations = REFINE_GPU_ITERATIONS
        else:
            iterations = REFINE_CPU_ITERATIONS if width is None or width <= REFINE_CPU_MAX_WIDTH else 0
        return iterations, "gsplat" if gpu else "cpu"


def refine_cameras(width: int, config: CaptureRefineConfig, rng: np.random.Generator) -> list[rf.RasterCamera]:
    size = int(min(config.max_size, max(32, round(config.scale * width))))
    tilt = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    return [rf.RasterCamera.from_fov(tilt @ view_rotation(f), np.zeros(3), 90.0, size, size) for f in cube_views(90.0)]


def refine_splats(splats: Splats, panorama: np.ndarray,  # [H, W, 3] uint8
                  config: CaptureRefineConfig = CaptureRefineConfig(), iterations: int | None = None,
                  backend: str | None = None, callback=None, views_grads=None) -> tuple[Splats, dict]:
    """-> (``splats`` with colours, opacities and scales refined; means and rotations as given), a report
    (per-iteration loss as PSNR, seconds, the backend). World space, everything the capture point shows.
    ``callback(i, current)`` after iteration i (``current()`` -> the Splats so far): the bench's checkpoints.
    ``views_grads(params, cams, pano)`` -> (loss, grads): the step (None: the backend's; the bench's baselines)."""
    from .fit import Adam

    config.validate()
    auto_iterations, auto_backend = config.resolved(panorama.shape[1])
    iterations = auto_iterations if iterations is None else iterations
    backend = backend or auto_backend
    start = time.perf_counter()
    report: dict = {"iterations": int(iterations), "backend": backend}
    if splats.count == 0 or iterations == 0:
        return splats, {**report, "seconds": 0.0}
    params = rf.GaussianParams.from_linear(splats.positions, np.maximum(splats.scales, 1e-9), splats.rotations,
                                           np.clip(splats.colors, 0, 1), np.clip(splats.alphas, *OPACITY_RANGE))
    adam = Adam(params, {"means": 0.0, "quats": 0.0, "colors": config.lr_color, "opacity_logits": config.lr_opacity,
                         "log_scales": config.lr_log_scale})
    lo, hi = (np.log(a / (1 - a)) for a in OPACITY_RANGE)
    pano = panorama.astype(np.float32) / 255.0
    rng = np.random.default_rng(config.seed)
    if views_grads is None:  # the panorama's summed-area table made once, not once a view an iteration
        table = summed_area(pano)
        views_grads = (partial(gsplat_views_grads, table=table) if backend == "gsplat"
                       else partial(cpu_views_grads, groups=REFINED, table=table))
    history = []
    for _ in range(iterations):
        loss, grads = views_grads(params, refine_cameras(panorama.shape[1], config, rng), pano)
        adam.step(params, grads, None)
        np.clip(params.opacity_logits, lo, hi, out=params.opacity_logits)
        np.clip(params.colors, CLIP_LO, CLIP_HI, out=params.colors)
        history.append(round(float(10 * np.log10(1.0 / max(loss, 1e-12))), 3))
        if callback is not None:
            callback(len(history), lambda: _current(splats, params))
    out = _current(splats, params)
    report.update({"psnr_first": history[0], "psnr_last": history[-1], "seconds": round(time.perf_counter() - start, 3)})
    return out, report


def cpu_views_grads(params: rf.GaussianParams, cams: list[rf.RasterCamera], pano: np.ndarray,  # [H, W, 3] float 0..1
                    cull: bool = True, groups: tuple[str, ...] | None = None,
                    table: np.ndarray | None = None) -> tuple[float, dict[str, np.ndarray]]:
    """-> (the mean squared error over ``cams``, its gradient per parameter group: ``groups``, default all) on
    raster_fast. With ``cull`` each view renders only the Gaussians that can reach it (``ops.keyframes.view_cull``:
    its frustum, padded; a cube face sees ~1/6 of the sphere); without, every Gaussian (the reference).
    ``table``: ``summed_area(pano)`` (``view_targets``), else made here."""
    from .fit import _GROUPS

    grads = {k: np.zeros_like(getattr(params, k)) for k in (groups or _GROUPS)}
    geometry = "means" in grads or "quats" in grads  # else the backward pass skips their chain (``render_backward``)
    loss = 0.0
    every = np.arange(params.count)
    table = summed_area(pano) if table is None else table
    for cam in cams:
        sel = view_cull(params, cam) if cull else every
        out = rf.render(view_subset(params, sel), cam)
        diff = out.rgb - view_targets(pano, cam, table)
        loss += float(np.mean(diff * diff)) / len(cams)
        g = rf.render_backward(out, 2.0 * diff / diff.size, geometry)
        for k in grads:
            grads[k][sel] += getattr(g, k)
    return loss, grads


def gsplat_views_grads(params: rf.GaussianParams, cams: list[rf.RasterCamera], pano: np.ndarray,
                       table: np.ndarray | None = None) -> tuple[float, dict[str, np.ndarray]]:
    """``cpu_views_grads`` on the GPU: every Gaussian through gsplat (the fit's step, with the squared error)."""
    from .fit import _GROUPS, gsplat_step, mse

    grads = {k: np.zeros_like(getattr(params, k)) for k in _GROUPS}
    loss = 0.0
    table = summed_area(pano) if table is None else table
    for cam in cams:
        res = gsplat_step(params, cam, view_targets(pano, cam, table), 0.0, None, mse)
        loss += res.loss / len(cams)
        for k in grads:
            grads[k] += getattr(res.grads, k)
    return loss, grads


def _current(splats: Splats, params: rf.GaussianParams) -> Splats:
    return Splats(splats.positions, np.exp(params.log_scales), splats.rotations, params.colors.copy(),
                  1.0 / (1.0 + np.exp(-params.opacity_logits)))


def refine_parts(parts: list[ScenePart], panorama: np.ndarray, config: CaptureRefineConfig = CaptureRefineConfig(),
                 iterations: int | None = None) -> tuple[list[ScenePart], dict]:
    """``refine_splats`` over the whole scene (the parts as the bundle stores them), each part given back
    its own: colours and opacities as refined, its scales times the refined factor (an object's local
    scales by the same factor as its world ones: its transform scales uniformly). With an automatic count
    (``config.iterations`` -1) that is none for this panorama's width (CPU, wider than REFINE_CPU_MAX_WIDTH) the
    parts come back as given, whatever ``iterations`` says (a caller that passes a count resolved without the width
still gets none there; the build resolves it with the width)."""
    _, backend = config.resolved()
    if iterations == 0 or config.iterations == -1 and backend == "cpu" and panorama.shape[1] > REFINE_CPU_MAX_WIDTH:
        return parts, {"iterations": 0, "backend": backend, "seconds": 0.0}
    stored = stored_parts(parts)
    whole = merged(stored)
    refined, report = refine_splats(whole, panorama, config, iterations)
    if refined is whole:
        return stored, report
    return give_back(stored, stored_past_the_bounds(refined.colors), refined.alphas, refined.scales / np.maximum(whole.scales, 1e-12)), report
