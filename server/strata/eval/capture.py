"""The capture-point invariant, measured: a scene drawn from its capture point against its own panorama.

From the capture point depth does not matter (a Gaussian on its own pixel's ray reproduces that pixel
at any depth), so every stage must leave the composed scene reproducing the input panorama. The views
cover the whole sphere: the six cube faces (the back face holds the ERP seam, up and down the poles)
and eight oblique views between them (yaw 45 + 90 k, pitch +-40), square, 90 degrees, at about the
panorama's own angular resolution (``size_for``: a quarter of its width, so a view's pixels span on
average what an ERP pixel spans at the equator). The reference is the panorama resampled into each view,
every view pixel the mean of the ERP over what it spans (``strata.ops.erp_area``: bilinear where that is
a pixel or less, integrated where more -- towards the poles, where a row's W samples crowd a short
circle and a bilinear point sample keeps an aliased grain of them; ``CaptureConfig.reference = "point"``
keeps the bilinear sample everywhere, as before 2026-12-25); the render is the fast rasteriser
(``strata.ops.raster_fast``, checked against the reference rasteriser by its tests) on a black
background, so anything the scene leaves empty counts against it.

Per view: PSNR, SSIM, holes (accumulated alpha < 0.5), LPIPS when the weights are installed
(``strata.eval.lpips``); the summary is the mean and the worst view. ``magnified_fidelity``: the same
views at ZOOM x their size (sharpness and grids a screen shows, which the panorama's own resolution hides).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from ..bundle.splats import Splats
from ..ops import raster_fast as rf
from ..ops.erp_area import erp_to_view_area, summed_area
from ..ops.keyframes import subset as view_subset
from ..ops.keyframes import view_cull
from ..ops.tangent import TangentView, cube_views, erp_to_view, view_rotation

REFERENCES = ("area", "point")
OBLIQUE_PITCH = 40.0  # degrees: halfway between the horizon ring and the poles' faces


@dataclass(frozen=True)
class CaptureConfig:
    size: int = 0  # view side in pixels; 0 = from the panorama's width (``size_for``)
    max_size: int = 512  # ... at most this (2048 px panoramas: 512 px views)
    fov: float = 90.0  # degrees, every view
    lpips: bool = True  # score LPIPS too where the weights are installed (``make setup``)
    reference: str = "area"  # "area": each view pixel the ERP's mean over its footprint; "point": bilinear samples

    def validate(self) -> None:
        if self.size and not 32 <= self.size <= 2048:
            raise ValueError(f"capture.size: {self.size} must be 0 (automatic) or within 32..2048")
        if not 32 <= self.max_size <= 2048:
            raise ValueError(f"capture.max_size: {self.max_size} must be within 32..2048")
        if not 30 <= self.fov <= 120:
            raise ValueError(f"capture.fov: {self.fov} must be within 30..120 degrees")
        if self.reference not in REFERENCES:
            raise ValueError(f"capture.reference: {self.reference!r} must be one of {', '.join(REFERENCES)}")


def capture_views(fov: float = 90.0) -> list[TangentView]:
    """14 views: the cube faces, then the oblique ones."""
    faces = cube_views(fov)
    oblique = [TangentView(yaw, pitch, fov) for pitch in (OBLIQUE_PITCH, -OBLIQUE_PITCH) for yaw in (45, 135, -135, -45)]
    return faces + oblique


def size_for(width: int, config: CaptureConfig = CaptureConfig()) -> int:
    if config.size:
        return config.size
    return int(min(config.max_size, max(64, width // 4)))


def reference_views(panorama: np.ndarray,  # [H, W, 3] uint8
                    views: list[TangentView], size: int, reference: str = "area") -> list[np.ndarray]:  # [size, size, 3] uint8 each
    if reference not in REFERENCES:
        raise ValueError(f"reference: {reference!r} must be one of {', '.join(REFERENCES)}")
    pano = panorama.astype(np.float32)
    if reference == "area":
        table = summed_area(pano)
        return [np.clip(erp_to_view_area(pano, view, size, table) + 0.5, 0, 255).astype(np.uint8) for view in views]
    return [np.clip(erp_to_view(pano, view, size) + 0.5, 0, 255).astype(np.uint8) for view in views]


def render_views(splats: Splats, views: list[TangentView], size: int,
                 since: tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray] | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """-> per view (rgb uint8 [size, size, 3], accumulated alpha [size, size]). ``since``: (the renders of these
    views of an earlier scene, [N] bool: the rows of ``splats`` added since; every other row unchanged and in the
    same order): only the tiles the added rows reach are drawn again, the rest is the earlier render's (the
    same pixels as drawing every view whole, ``since=None``, which the tests compare)."""
    out = []
    if splats.count == 0:
        return [(np.zeros((size, size, 3), np.uint8), np.zeros((size, size))) for _ in views]
    params = rf.GaussianParams.from_linear(splats.positions, np.maximum(splats.scales, 1e-9), splats.rotations,
                                           splats.colors, splats.alphas)
    if since is not None and (len(since[0]) != len(views) or since[1].shape != (splats.count,)):
        raise ValueError(f"render_views: since holds {len(since[0])} renders and {since[1].shape} rows for {len(views)} views, {splats.count} rows")
    new = np.flatnonzero(since[1]) if since is not None else None
    for i, view in enumerate(views):
        cam = rf.RasterCamera.from_fov(view_rotation(view), np.zeros(3), view.fov, size, size)
        tiles = None
        if new is None:
            # only what can reach the view (a cube face sees a sixth of the sphere): the same pixels as rendering
            # everything (``ops.keyframes.view_cull`` is conservative and the depth order is stable), 1.6-1.9x cheaper
            culled = view_cull(params, cam)
        else:  # only what can reach the tiles the added rows reach (the frustum through their bounding rectangle)
            added = view_subset(params, new)
            tiles = rf.tiles_reached(view_subset(added, view_cull(added, cam)), cam)
            if not tiles.any():
                out.append(since[0][i])
                continue
            ty, tx = np.nonzero(tiles.reshape((size + rf.TILE - 1) // rf.TILE, -1))
            culled = view_cull(params, cam, rect=(tx.min() * rf.TILE, min(size, (tx.max() + 1) * rf.TILE) - 1,
                                                  ty.min() * rf.TILE, min(size, (ty.max() + 1) * rf.TILE) - 1))
        r = rf.render(view_subset(params, culled), cam, tiles=tiles)
        rgb = np.clip(r.rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
        alpha = r.alpha
        if tiles is not None:  # the tiles not drawn again are the earlier render's
            drawn = np.repeat(np.repeat(tiles.reshape((size + rf.TILE - 1) // rf.TILE, -1), rf.TILE, 0), rf.TILE, 1)[:size, :size]
            rgb = np.where(drawn[..., None], rgb, since[0][i][0])
            alpha = np.where(drawn, alpha, since[0][i][1])
        out.append((rgb, alpha))
    return out


SSIM_WINDOW = 7  # skimage's default: a uniform 7 x 7 window, sample covariance, K1 = 0.01, K2 = 0.03


def ssim(a: np.ndarray, b: np.ndarray) -> float:  # a, b [H, W, 3] uint8
    """skimage's ``structural_similarity(a, b, channel_axis=2, data_range=255)`` (its defaults; the reference the
    tests compare) with the window means taken by OpenCV's box filter, all channels at once: ~5x faster."""
    x, y = a.astype(np.float64), b.astype(np.float64)
    k = (SSIM_WINDOW, SSIM_WINDOW)

    def mean(img: np.ndarray) -> np.ndarray:
        return cv2.blur(img, k, borderType=cv2.BORDER_REFLECT)  # the border is cropped below: its mode never counts
    ux, uy = mean(x), mean(y)
    norm = SSIM_WINDOW**2 / (SSIM_WINDOW**2 - 1)
    vx, vy, vxy = norm * (mean(x * x) - ux * ux), norm * (mean(y * y) - uy * uy), norm * (mean(x * y) - ux * uy)
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    s = ((2 * ux * uy + c1) * (2 * vxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
    pad = (SSIM_WINDOW - 1) // 2
    return float(s[pad:-pad, pad:-pad].mean())


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 100.0 if mse == 0 else min(100.0, float(10 * np.log10(255.0**2 / mse)))  # identical: 100 dB (JSON has no infinity)


@functools.lru_cache(maxsize=1)
def _lpips_model():
    """-> (the LPIPS model, None) or (None, why not): loaded once, on first use."""
    from .lpips import Lpips, load_lpips

    try:
        return Lpips(load_lpips()), None
    except (FileNotFoundError, ValueError) as err:
        return None, str(err)


ZOOM = 3  # the magnified views' side per the capture views' (``magnified_fidelity``)


def magnified_fidelity(splats: Splats, panorama: np.ndarray, zoom: int = ZOOM) -> dict:
    """The capture views magnified ``zoom`` x (at most 2048 px a side): what a screen shows (a 90 degree view
    of a 2048 px panorama on a 1920 px display is ~3.7 screen pixels an ERP pixel), where a grid of Gaussians
    too small to overlap, or detail blurred away, shows. -> {"psnr", "psnr_min", "ssim", "lpips", "size", "zoom"}."""
    if not 1 <= zoom <= 8:
        raise ValueError(f"zoom: {zoom} must be within 1..8")
    out = capture_fidelity(splats, panorama, CaptureConfig(size=min(2048, zoom * size_for(panorama.shape[1])), max_size=2048))
    return {**{k: out[k] for k in ("psnr", "psnr_min", "ssim", "lpips", "size") if k in out}, "zoom": zoom}


def capture_fidelity(splats: Splats, panorama: np.ndarray, config: CaptureConfig = CaptureConfig(),
                     references: list[np.ndarray] | None = None, keep_images: bool = False, keep_renders: bool = False,
                     since: tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray] | None = None) -> dict:
    """-> {"psnr", "psnr_min", "ssim", "holes", "lpips", "views", "size", ...}: ``splats`` (world space,
    everything visible at the current revision) from the origin against ``panorama`` [H, W, 3] uint8.
    ``references``: the reference views already made for this panorama (the build scores one panorama
    after every stage). With ``keep_images`` the result carries ``images``: (reference, render) pairs; with
    ``keep_renders`` ``renders``: (rgb, alpha) per view, what ``since`` takes in a later check of the same views
    (``render_views``: a scene that only gained rows since is drawn again only where they reach)."""
    config.validate()
    views = capture_views(config.fov)
    size = size_for(panorama.shape[1], config)
    refs = references if references is not None else reference_views(panorama, views, size, config.reference)
    renders = render_views(splats, views, size, since=since)
    model, why = _lpips_model() if config.lpips else (None, "off")
    rows = []
    distances = model.distances([(ref, img) for ref, (img, _) in zip(refs, renders)]) if model is not None else None
    for i, (view, ref, (img, alpha)) in enumerate(zip(views, refs, renders)):
        row = {"yaw": view.yaw, "pitch": view.pitch, "psnr": round(psnr(ref, img), 3),
               "ssim": round(ssim(ref, img), 4),
               "holes": round(float((alpha < 0.5).mean()), 5)}
        if distances is not None:
            row["lpips"] = round(float(distances[i]), 4)
        rows.append(row)
    out = {"psnr": round(float(np.mean([r["psnr"] for r in rows])), 3),
           "psnr_min": round(float(min(r["psnr"] for r in rows)), 3),
           "ssim": round(float(np.mean([r["ssim"] for r in rows])), 4),
           "holes": round(float(np.mean([r["holes"] for r in rows])), 5),
           "lpips": round(float(np.mean([r["lpips"] for r in rows])), 4) if model is not None else None,
           "views": len(rows), "size": size, "fov": config.fov, "reference": config.reference, "gaussians": int(splats.count),
           "gaussians_per_pixel": round(splats.count / float(panorama.shape[0] * panorama.shape[1]), 4),
           "per_view": rows}
    if model is None:
        out["lpips_note"] = why
    if keep_images:
        out["images"] = [(ref, img) for ref, (img, _) in zip(refs, renders)]
    if keep_renders:
        out["renders"] = renders
    return out
