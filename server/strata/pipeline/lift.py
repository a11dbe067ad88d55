"""Stage "lift": the layered RGB-D panorama -> initial 3D Gaussians per layer -> a scene bundle.

Layer 0 lifts the whole completed background, layer l > 0 only its own pixels (P_l inside M_l at
D_l). Stretched points (``strata.ops.lift.stretched_points``; the counts are reported) are kept out
of the quadtree and lifted as camera-facing discs of their own pixel (a dropped pixel would be a hole
or a crack at the capture point; a disc on its own ray streaks in no view), then the adaptive
quadtree builds the Gaussians: one knob, ``detail`` (the colour
tolerance of a block, 0..255), runs from one Gaussian per pixel (0) to coarse (large), so flat
walls and sky become a few large Gaussians and textured or curved places many small ones.
The default (3) is adaptive: merged blocks leave their edges partly transparent (one Gaussian has
no flat top), and at the 0.5 pixel footprint so do single pixels' Gaussians between their centres, so
the background layer gets a backdrop, a coarse shell behind it, one Gaussian per 8 x 8 pixels
(``strata.ops.lift.backdrop_gaussians``, its first Gaussians; the count is reported as "backdrop"):
the edges show the local colour instead of the empty background (living room at 512 px, after the
colour solve: 33.2 -> 35.2 dB, LPIPS 0.107 -> 0.049). The bundle is written by
``strata.pipeline.scene_writer``.

Over ``budget`` Gaussians per panorama pixel (all layers, their discs and backdrop, and the objects' Gaussians
together) the cheapest single pixels of every layer merge into pairs and quads, by one rate-distortion
multiplier bounded by the image's noise (``strata.ops.lift_merge``); within it nothing changes.

Before each layer l > 0 the Gaussian selector (``strata.ops.selector``) finds the earlier layers'
Gaussians that reach in front of its points; their count is reported here, and the fitting stage
optimises exactly those along with the new layer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

from ..bundle.splats import Splats
from ..ops.lift import BACKDROP_CELL, InitGaussians, backdrop_gaussians, erp_points, pixel_gaussians, quadtree_gaussians, stretched_points
from ..ops.lift_merge import QuadOptions, apply_merges, budget_lambda, max_lambda, mergeable_singles, noise_sigma
from ..ops.selector import blocking_gaussians
from .errors import StageError


# nearer than this a pixel's footprint (1.8 mm at 1024 px, 0.9 mm at 2048) comes within a few of SPZ's
# 0.24 mm position steps, and the stored Gaussians no longer tile their pixels (holes at the capture
# point where a misread depth put a wall 6 cm away): such a point moves out along its own ray, which
# the capture view cannot tell (the count is reported)
NEAREST = 0.3  # metres


@dataclass(frozen=True)
class LiftConfig:
    detail: float = 3.0  # quadtree colour tolerance (0..255): 0 = one Gaussian per pixel, 3 = under half of them in rooms, a twentieth on a street (fitted afterwards), larger = coarser
    plane_tol: float = 0.004  # a block is flat when its points leave their plane by less than this share of the depth
    max_level: int = 4  # largest block: 2^max_level pixels a side
    filter: bool = True  # stretched-point removal
    beta1: float = 4.0  # nearest neighbour farther than this many pixel footprints: removed
    beta2: int = 2  # fewer points than this in the point's grid cell: removed
    opacity: float = 0.99
    backdrop: bool = True  # a coarse shell behind the background layer (``strata.ops.lift.backdrop_gaussians``): block seams show it, not the empty background
    max_width: int = 2048  # wider panoramas are lifted at this width (4096 px would be ~4x the Gaussians for detail a viewer cannot resolve)
    budget: float = 0.45  # Gaussians per panorama pixel the lift may make, all layers (and ``others``) together: over it the cheapest single pixels merge into pairs and quads (``strata.ops.lift_merge``); 0: no budget

    def validate(self) -> None:
        if self.detail < 0:
            raise StageError("lift.detail", f"{self.detail} must be >= 0")
        if not 0 <= self.max_level <= 8:
            raise StageError("lift.max_level", f"{self.max_level} must be within 0..8")
        if self.max_width and (self.max_width < 64 or self.max_width % 2):
            raise StageError("lift.max_width", f"{self.max_width} must be 0 (no limit) or even and >= 64")
        if self.budget < 0:
            raise StageError("lift.budget", f"{self.budget} must be >= 0 (0: no budget)")
        if not 0 < self.opacity < 1:
            raise StageError("lift.opacity", f"{self.opacity} must be within (0, 1)")


@dataclass
class LiftedLayer:
    name: str
    splats: Splats
    depth_range: tuple[float, float]
    report: dict


def lift_layers(rgb: list[np.ndarray], depth: list[np.ndarray], own: list[np.ndarray],
                config: LiftConfig = LiftConfig(), others: int = 0) -> list[LiftedLayer]:
    """``others``: Gaussians made elsewhere (the objects) that count against ``config.budget``."""
    config.validate()
    prepared = [_prepare_layer(image, d, mask, config) for image, d, mask in zip(rgb, depth, own)]
    if prepared:
        _within_budget(prepared, config, others)
    out = []
    for layer, prep in enumerate(prepared):
        image, d, keep, stretched, g, report = prep.image, prep.depth, prep.keep, prep.stretched, prep.g, prep.report
        start = time.perf_counter()
        splats = Splats(g.positions, g.scales, g.rotations, g.colors, np.full(len(g.positions), config.opacity))
        if stretched.any():
            # a stretched point is not dropped (its pixel would be a hole at the capture point) but lifted as a
            # disc of its own footprint facing the camera: on its ray, so it streaks in no view
            rows, cols = np.nonzero(stretched)
            pts = erp_points(d)
            sc, q = pixel_gaussians(pts, rows, cols, *d.shape, facing=True)
            splats = Splats.concat([splats, Splats(pts[rows, cols], sc, q, image[rows, cols] / 255.0, np.full(len(rows), config.opacity))])
            report["stretched_as_discs"] = int(len(rows))
        if layer == 0 and config.backdrop:
            # behind every cell, not only the merged blocks': at the 0.5 pixel footprint one Gaussian a pixel
            # leaves ~14 % open between pixel centres too (mountains at 1024: 42.4 -> 44.7 dB, +0.002 per pixel)
            b = backdrop_gaussians(image, d, keep | stretched)
            splats = Splats.concat([Splats(b.positions, b.scales, b.rotations, b.colors, np.full(len(b.positions), config.opacity)), splats])
            report["backdrop"] = int(len(b.positions))
        dists = np.linalg.norm(g.positions, axis=1) if len(g.positions) else np.array([0.0, 0.0])
        if layer > 0 and out:
            # the selector: earlier Gaussians that reach in front of this layer's points (to re-activate when fitting)
            earlier_p = np.concatenate([x.splats.positions for x in out])
            earlier_s = np.concatenate([x.splats.scales for x in out])
            report["selector_active"] = int(blocking_gaussians(earlier_p, earlier_s, d, keep, refine=False).sum())
        report.update({"gaussians": int(len(g.positions)), "seconds": round(prep.seconds + time.perf_counter() - start, 3)})
        out.append(LiftedLayer("background" if layer == 0 else f"layer {layer}", splats,
                               (float(dists.min()), float(dists.max())), report))
    return out


@dataclass
class _PreparedLayer:
    """A layer up to its quadtree (``_prepare_layer``), which the budget may still merge (``_within_budget``)."""
    image: np.ndarray  # [H, W, 3] uint8, at most ``LiftConfig.max_width`` wide
    depth: np.ndarray  # [H, W] metres
    keep: np.ndarray  # [H, W] bool: the pixels the quadtree lifted
    stretched: np.ndarray  # [H, W] bool: the stretched points, lifted as discs
    g: InitGaussians  # the quadtree's Gaussians
    report: dict
    seconds: float


def _prepare_layer(image: np.ndarray, d: np.ndarray, mask: np.ndarray, config: LiftConfig) -> _PreparedLayer:
    """A layer up to its quadtree (at most ``config.max_width`` wide)."""
    if config.max_width and image.shape[1] > config.max_width:
        size = (config.max_width, config.max_width // 2)
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        d = cv2.resize(d.astype(np.float32), size, interpolation=cv2.INTER_NEAREST)  # no depths mixed across edges
        mask = cv2.resize(mask.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)
    start = time.perf_counter()
    keep = mask & np.isfinite(d) & (d > 0)
    report: dict = {"pixels": int(keep.sum())}
    near = keep & (d < NEAREST)
    if near.any():
        d = np.where(near, NEAREST, d)
        report["moved_out_to_nearest"] = int(near.sum())
    stretched = np.zeros_like(keep)
    if config.filter and keep.any():
        kept, removed = stretched_points(d, keep, config.beta1, config.beta2)
        stretched = keep & ~kept
        keep = kept
        report["removed_nearest_neighbour"] = removed.nearest_neighbour
        report["removed_sparse_cell"] = removed.sparse_cell
    g = quadtree_gaussians(image, d, keep, color_tol=config.detail, plane_tol=config.plane_tol, max_level=config.max_level)
    return _PreparedLayer(image, d, keep, stretched, g, report, time.perf_counter() - start)


def _within_budget(prepared: list[_PreparedLayer], config: LiftConfig, others: int) -> None:
    """``config.budget``: where the layers' Gaussians (with their discs, the backdrop and ``others``) exceed it,
    one rate-distortion multiplier for every layer merges the cheapest single pixels (``strata.ops.lift_merge``),
    no further than the image's own noise allows; each layer's report says what it merged."""
    if config.budget <= 0 or config.detail <= 0:
        return
    start = time.perf_counter()
    pixels = min(p.depth.size for p in prepared)  # the panorama's (super-resolved far layers are larger)
    count = others + sum(len(p.g.positions) + int(p.stretched.sum()) for p in prepared)
    if config.backdrop:
        count += backdrop_count(prepared[0].keep | prepared[0].stretched)
    excess = count - int(config.budget * pixels)
    if excess <= 0:
        return
    quads = [QuadOptions(p.image, p.depth, mergeable_singles(p.g, p.depth.shape[0])) for p in prepared]
    cap = max_lambda(noise_sigma(prepared[0].image))
    lam = budget_lambda(quads, excess, cap)
    for p, q in zip(prepared, quads):
        p.g, saved = apply_merges(p.g, p.image, p.depth, q, q.choose(lam))
        p.report["budget_merged"] = {"saved": saved, "lambda": round(lam, 2), "lambda_cap": round(cap, 2), "over_budget": int(excess)}
    prepared[0].seconds += time.perf_counter() - start


def backdrop_count(mask: np.ndarray, cell: int = BACKDROP_CELL) -> int:
    """How many Gaussians ``backdrop_gaussians`` makes for ``mask``: one per cell with any pixel in it."""
    h, w = mask.shape
    hs, ws = -(-h // cell), -(-w // cell)
    padded = np.zeros((hs * cell, ws * cell), bool)
    padded[:h, :w] = mask
    return int(padded.reshape(hs, cell, ws, cell).any(axis=(1, 3)).sum())
