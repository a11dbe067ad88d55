"""Stage "keyframes": what a walker uncovers, filled in 3D (DreamAnywhere's keyframe completion).

Layers fill what the assets hide from the capture point; a walker still sees regions nothing in the
panorama saw (the side of a sofa, the floor behind it seen from the side, a wall behind a door jamb).
After the layered fit and the capture solve (the capture refinement runs after it) this stage

1. places candidate keyframes on straight paths out of the capture point inside the walkable region
   (``strata.ops.walkable``; without one, where the panorama's own depth leaves room), at ``distances``
   0.5 / 1.0 / 1.5 m, at the capture height, each looking in ``yaws`` directions a little downwards; the
   ``probe_rings`` farthest positions of each path are candidates (1: the farthest, which sees the most);
2. probes each at ``probe_size`` pixels (one compiled coverage pass, no compositing:
   ``strata.ops.keyframe_probe``) and keeps the ``count`` that see the most of a thin scene, holes first
   (accumulated alpha < 0.9), then, weighted by ``stretch_weight``, stretched pixels (covered only by
   Gaussians seen ``stretch_ratio`` times wider than the capture point saw them), at most
   ``per_position`` from one position;
3. for each keyframe in turn (later ones see the earlier ones' Gaussians): renders it, inpaints its holes
   (MI-GAN in the view, or the membrane), gives them depth from the far side of their rim or the layout
   plane there (``strata.ops.keyframes.hole_depth``: never in front of what the view shows), and lifts
   the hole pixels into the layer of the nearest existing Gaussian: one Gaussian a pixel, except that what
   the capture point cannot see merges into blocks where it is flat and planar (``detail``, the lift's
   tests). A point the capture point would see in front of its panorama is dropped (it would break the
   capture-point invariant); one on the capture point's visible surface takes the panorama's colour there;
4. refines the new Gaussians' colours, opacities and sizes (means and rotations fixed) for a few Adam
   steps over the keyframes (their completed images) and the capture cube (the panorama), each view
   rendered from only the Gaussians that meet a pixel the new ones reach (the same gradients:
   ``keyframe_probe.reaching_new``).

The build checks the capture point after it; where the new Gaussians it sees cost it, it solves the
colours again over everything (``capture.solve_parts``), checks again and undoes the stage if the check
still falls (``build.keep_or_undo``).
Every new Gaussian's keyframe is recorded: per layer, (keyframe, first index, count) runs of the
Gaussians appended to it.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..backends.diffusion.sds import SdsConfig
from ..bundle.spz import choose_fractional_bits
from ..bundle.splats import Splats
from ..ops import keyframes as kf
from ..ops.keyframe_probe import ProbeScene, probe_maps_many, reaching_new
from ..ops import raster_fast as rf
from ..ops.erp import directions_to_erp
from ..ops.inpaint import inpaint_view
from ..ops.tangent import cube_views, sample_erp, view_rotation
from .capture import CLIP_HI, CLIP_LO, OPACITY_RANGE, ScenePart, quantised
from .errors import StageError

METHODS = ("migan", "membrane")


@dataclass(frozen=True)
class KeyframeConfig:
    count: int = -1  # keyframes kept; -1: automatic (AUTO_COUNT from AUTO_MIN_WIDTH px panoramas, else 0); 0: off
    distances: tuple[float, ...] = (0.5, 1.0, 1.5)  # metres from the capture point along each path
    paths: int = 8  # straight paths out of the capture point (azimuths)
    yaws: int = 4  # view directions probed at each position (level yaws 0, 90, 180, 270)
    pitch: float = -20.0  # degrees: walkers look a little down (the floor is where most disocclusions are)
    fov: float = 90.0
    size: int = 0  # keyframe side, pixels; 0: the panorama width / 4 (its angular resolution), within 64..256
    probe_rings: int = 1  # positions probed on each path, the farthest first (0: every distance; the farthest see the most holes)
    probe_size: int = 96  # the probes' side, pixels (at 48 the low-pass closes the cracks a 256 px keyframe sees)
    per_position: int = 2  # keyframes at most from one position
    batch: int = 8  # keyframes rendered, inpainted (one MI-GAN call on their mosaic) and lifted together; a next batch sees them
    min_thin: float = 0.002  # a keyframe must see at least this share of thin pixels
    stretch_ratio: float = 2.0  # a Gaussian seen this many times wider across the probe's ray than across the capture point's is stretched ...
    stretch_px: float = 1.0  # ... if it also covers this many keyframe pixels (sigma)
    stretch_weight: float = 0.25  # a probe's score: its hole share + this x its stretched share (holes first)
    method: str = "migan"  # "migan" (MI-GAN in the view; the membrane where it is not installed) | "membrane"
    opacity: float = 0.99  # the new Gaussians' opacity (as the lift's)
    detail: float = 3.0  # what the capture point cannot see merges into blocks flat to this colour tolerance (0..255, the lift's ``detail``); 0: one Gaussian a pixel
    max_level: int = 3  # largest block: 2^max_level keyframe pixels a side
    iterations: int = 2  # refinement steps over the keyframes and the capture cube; 0: none
    lr_color: float = 0.02
    lr_opacity: float = 0.1
    lr_log_scale: float = 0.02
    body_radius: float = 0.3  # metres a position keeps from the panorama's surfaces (no walkable region)
    sds: SdsConfig = field(default_factory=SdsConfig)  # score distillation in the refinement (a diffusers model; "": off)

    def validate(self) -> None:
        if self.count < -1:
            raise StageError("keyframes.count", f"{self.count} must be -1 (automatic), 0 (off) or more")
        if not self.distances or any(not 0.05 <= d <= 10 for d in self.distances):
            raise StageError("keyframes.distances", f"{self.distances} must be metres within 0.05..10")
        if self.probe_rings < 0:
            raise StageError("keyframes.probe_rings", f"{self.probe_rings} must be >= 0 (0: every distance)")
        for name in ("paths", "yaws", "per_position", "batch"):
            if getattr(self, name) < 1:
                raise StageError(f"keyframes.{name}", f"{getattr(self, name)} must be >= 1")
        if not 30 <= self.fov <= 120:
            raise StageError("keyframes.fov", f"{self.fov} must be within 30..120 degrees")
        if self.size and not 32 <= self.size <= 1024:
            raise StageError("keyframes.size", f"{self.size} must be 0 (automatic) or within 32..1024")
        if not 16 <= self.probe_size <= 256:
            raise StageError("keyframes.probe_size", f"{self.probe_size} must be within 16..256")
        if self.method not in METHODS:
            raise StageError("keyframes.method", f"unknown '{self.method}' (available: {', '.join(METHODS)})")
        if not 0 < self.opacity < 1:
            raise StageError("keyframes.opacity", f"{self.opacity} must be within (0, 1)")
        if self.iterations < 0:
            raise StageError("keyframes.iterations", f"{self.iterations} must be >= 0")
        if not self.detail >= 0:
            raise StageError("keyframes.detail", f"{self.detail} must be >= 0")
        if not 0 <= self.max_level <= 6:
            raise StageError("keyframes.max_level", f"{self.max_level} must be within 0..6")
        for name in ("stretch_ratio", "stretch_px"):
            if not getattr(self, name) > 0:
                raise StageError(f"keyframes.{name}", f"{getattr(self, name)} must be > 0")
        if not self.stretch_weight >= 0:
            raise StageError("keyframes.stretch_weight", f"{self.stretch_weight} must be >= 0")
        self.sds.validate()


    def resolved(self, width: int) -> int:
        """-> the keyframes this panorama width gets (``count``, or automatic)."""
        if self.count >= 0:
            return self.count
        return AUTO_COUNT if width >= AUTO_MIN_WIDTH else 0


AUTO_COUNT = 8
PLANE_TOL = 0.004  # a block of keyframe pixels is flat when its points leave their plane by less than this share of the distance (the lift's)
AUTO_MIN_WIDTH = 512  # narrower panoramas are previews (keyframes under 128 px): automatic is off there (--keyframes N runs it)


@dataclass
class Keyframe:
    index: int
    camera: rf.RasterCamera
    position: tuple[float, float, float]
    yaw: float
    thin: float  # the probe's score: holes + stretch_weight x stretched
    probe_holes: float = 0.0  # the probe's hole share
    probe_stretched: float = 0.0  # the probe's stretched share
    target: np.ndarray | None = None  # [S, S, 3] float 0..1: the completed keyframe (the refinement's target)
    holes: np.ndarray | None = None  # [S, S] bool: what the stage filled


def positions(front_depth: np.ndarray, region, config: KeyframeConfig) -> list[np.ndarray]:
    """Points at capture height along ``config.paths`` straight paths, at each of ``config.distances``
    while the path so far stays inside ``region`` (a WalkableRegion; None: while the panorama's level depth
    in that direction leaves ``body_radius``); of each path only its ``probe_rings`` farthest (0: all)."""
    h, w = front_depth.shape
    out = []
    for k in range(config.paths):
        az = 2 * np.pi * k / config.paths
        d = np.array([np.sin(az), 0.0, -np.cos(az)])
        u, _ = directions_to_erp(d, w, h)
        room = float(front_depth[h // 2, int(np.floor(u)) % w])
        path = []
        for dist in sorted(config.distances):
            steps = np.linspace(0.0, dist, max(2, int(np.ceil(dist / 0.1)) + 1))
            if region is not None:
                if not np.all(region.contains(d[0] * steps, d[2] * steps)):
                    break
            elif dist + config.body_radius > room:
                break
            path.append(d * dist)
        out.extend(path[-config.probe_rings:] if config.probe_rings else path)
    return out


def keyframe_size(width: int, config: KeyframeConfig) -> int:
    """The keyframes' side: config.size, or the panorama's angular resolution (width / 4 per 90 degrees) within 64..256."""
    return config.size or int(np.clip(width // 4, 64, 256))


def choose(params: rf.GaussianParams, front_depth: np.ndarray, region, config: KeyframeConfig) -> list[Keyframe]:
    """The ``config.count`` probes that see the most of a thin scene (at most ``per_position`` a position):
    holes first, stretched weighted by ``stretch_weight`` (``strata.ops.keyframe_probe``: one render each)."""
    scene = ProbeScene.of(params)
    min_px = config.stretch_px * config.probe_size / keyframe_size(front_depth.shape[1], config)
    candidates = [(p, pos, 360.0 * j / config.yaws) for p, pos in enumerate(positions(front_depth, region, config))
                  for j in range(config.yaws)]
    cams = [rf.RasterCamera.from_fov(kf.look_rotation(yaw, config.pitch), pos, config.fov, config.probe_size, config.probe_size)
            for _, pos, yaw in candidates]
    probes = []
    for (p, pos, yaw), (holes, stretched) in zip(candidates, probe_maps_many(scene, cams, config.stretch_ratio, min_px)):
        h, st = float(holes.mean()), float(stretched.mean())
        probes.append((h + config.stretch_weight * st, h, st, p, pos, yaw))
    probes.sort(key=lambda t: -t[0])
    chosen: list[Keyframe] = []
    used: dict[int, int] = {}
    for thin, h, st, p, pos, yaw in probes:
        if len(chosen) >= config.count or thin < config.min_thin:
            break
        if used.get(p, 0) >= config.per_position:
            continue
        used[p] = used.get(p, 0) + 1
        chosen.append(Keyframe(len(chosen), None, tuple(float(v) for v in pos), yaw, round(thin, 5), round(h, 5), round(st, 5)))
    return chosen


def _inpainter(config: KeyframeConfig):
    """-> (fill(images [uint8], masks [bool]) -> filled images, the method's name, a note or None). MI-GAN
    (it measures better on the keyframes' holes: bench/keyframes.py "fill_comparison") runs once per
    batch on a mosaic of its keyframes (``strata.ops.keyframes.mosaic_fill``); the membrane per view."""
    def membrane(images, masks):
        return [inpaint_view(im, m, "membrane") if m.any() else im for im, m in zip(images, masks)]
    if config.method == "migan":
        from ..backends.onnx.migan import MiganInpaintModel
        from ..backends.onnx.session import ModelError
        try:
            model = MiganInpaintModel()
        except ModelError as err:
            return membrane, "membrane", f"MI-GAN unavailable ({err}): the membrane filled the keyframes"
        return (lambda images, masks: kf.mosaic_fill(model.fill_view, images, masks)), "migan", None
    return membrane, "membrane", None


def complete_keyframes(parts: list[ScenePart], layers: int, panorama: np.ndarray,  # [H, W, 3] uint8 reference
                       front_depth: np.ndarray,  # [H, W] metres, the reference (frontmost) depth
                       camera_height: float, room: dict | None, region,
                       config: KeyframeConfig = KeyframeConfig(), inpainter=None, backdrop: int = 0) -> tuple[list[ScenePart], dict]:
    """-> (the parts with the new Gaussians appended to their layers (the first ``layers`` parts: world
    frame); objects untouched, the report). ``inpainter``: (fill, name, note) to use instead of config's.
    ``backdrop``: the background layer's first Gaussians that are its backdrop (``strata.ops.lift.
    backdrop_gaussians``): left out of the probes and keyframe renders, so what the backdrop would show
    through a disocclusion (a blurred, far shell) still counts as a hole to complete."""
    config.validate()
    start = time.perf_counter()
    report: dict = {"keyframes": [], "added": 0, "method": None}
    count = config.resolved(panorama.shape[1])
    config = replace(config, count=count)
    if count == 0 or layers == 0:
        return parts, {**report, "seconds": 0.0}
    from .capture import merged

    probed = parts
    if backdrop and parts[0].splats.count:
        probed = [ScenePart(parts[0].splats.subset(np.arange(backdrop, parts[0].splats.count)), parts[0].transform)] + parts[1:]
    scene = merged(probed)
    params = rf.GaussianParams.from_linear(scene.positions, np.maximum(scene.scales, 1e-9), scene.rotations,
                                           np.clip(scene.colors, 0, 1), scene.alphas)
    frames = choose(params, front_depth, region, config)
    fill, method, note = inpainter or _inpainter(config)
    report["method"], report["probed_seconds"] = method, round(time.perf_counter() - start, 3)
    if note:
        report["note"] = note
    if not frames:
        return parts, {**report, "seconds": round(time.perf_counter() - start, 3)}
    layer_pos = [p.splats.positions for p in parts[:layers]]
    tree = cKDTree(np.concatenate(layer_pos)) if sum(len(x) for x in layer_pos) else None
    bounds = np.cumsum([len(x) for x in layer_pos])
    planes = kf.layout_planes(camera_height, room)
    pano = panorama.astype(np.float32) / 255.0
    size = keyframe_size(panorama.shape[1], config)
    new: list[dict] = []  # per keyframe: layer [M], positions, scales, rotations, colours
    added = [params]
    for first in range(0, len(frames), config.batch):
        batch = frames[first:first + config.batch]
        current = added[0] if len(added) == 1 else _concat(added)
        added = [current]  # a batch's keyframes see the earlier batches' Gaussians
        renders = []
        for frame in batch:
            frame.camera = rf.RasterCamera.from_fov(kf.look_rotation(frame.yaw, config.pitch), np.array(frame.position), config.fov, size, size)
            renders.append(kf.view_render(current, frame.camera))
        images = [np.clip(out.rgb * 255 + 0.5, 0, 255).astype(np.uint8) for out, _ in renders]
        fills = fill(images, [h for _, h in renders])
        made = []
        for frame, (out, holes), filled in zip(batch, renders, fills):
            row = {"keyframe": frame.index, "position": [round(v, 3) for v in frame.position], "yaw": round(frame.yaw, 1),
                   "pitch": config.pitch, "probe_thin": frame.thin, "probe_holes": frame.probe_holes,
                   "probe_stretched": frame.probe_stretched, "holes": round(float(holes.mean()), 5), "added": 0}
            report["keyframes"].append(row)
            frame.target = np.where(holes[..., None], filled.astype(np.float64) / 255.0, out.rgb)
            frame.holes = holes
            if not holes.any():
                continue
            radial, source = kf.hole_depth(frame.camera, out.alpha, out.depth, holes, planes)
            rows, cols = np.nonzero(holes & np.isfinite(radial))
            if len(rows) == 0:
                continue
            pos, scales, quats = kf.surface_gaussians(frame.camera, radial, rows, cols)
            behind, on_surface = kf.hidden_from_capture(pos, front_depth)
            keep = behind | on_surface
            for cam, earlier_holes, earlier_radial in made:  # what an earlier keyframe of this batch filled
                keep &= ~kf.already_filled(pos, cam, earlier_holes, earlier_radial)
            made.append((frame.camera, holes, radial))
            colors = frame.target[rows, cols]
            if on_surface.any():
                colors[on_surface] = sample_erp(pano, pos[on_surface]).reshape(-1, 3)  # the capture point sees it: its panorama colour
            dropped = int((~keep).sum())
            blocks = None
            if config.detail > 0 and config.max_level > 0:
                # what the capture point cannot see is only ever seen off-centre, mostly inpainted: flat there, it
                # need not be a Gaussian a pixel (those on its visible surface stay pixels: it compares them with the panorama)
                hidden = np.zeros(holes.shape, bool)
                hidden[rows[keep & behind], cols[keep & behind]] = True
                *blocks, merged_px = kf.hidden_blocks(frame.camera, radial, frame.target, hidden, config.detail, PLANE_TOL, config.max_level)
                keep &= ~merged_px[rows, cols]
                row["merged_pixels"] = int(merged_px.sum())
            from_plane = int((source[rows, cols][keep] == 2).sum())
            pos, scales, quats, colors = pos[keep], scales[keep], quats[keep], colors[keep]
            if blocks is not None and len(blocks[0]):
                pos, scales, quats, colors = (np.concatenate([b, x]) for b, x in zip(blocks, (pos, scales, quats, colors)))
            layer = np.searchsorted(bounds, tree.query(pos)[1], side="right") if tree is not None else np.zeros(len(pos), int)
            new.append({"keyframe": frame.index, "layer": layer, "positions": pos, "scales": scales, "rotations": quats, "colors": colors})
            added.append(rf.GaussianParams.from_linear(pos, scales, quats, colors, np.full(len(pos), config.opacity)))
            row.update({"added": len(pos), "dropped": dropped, "on_capture_surface": int(on_surface[keep].sum()),
                        "from_plane": from_plane})
    current = added[0] if len(added) == 1 else _concat(added)
    n_old = params.count
    if current.count > n_old and config.iterations:
        guidance = None
        if config.sds.model:
            from ..backends.diffusion.sds import SdsGuidance
            guidance = SdsGuidance(config.sds)
        report["refine"] = refine_new(current, n_old, frames, pano, size, config, guidance)
    # hand the (refined) new Gaussians to their layers, recording which keyframe made them
    alphas = 1.0 / (1.0 + np.exp(-current.opacity_logits[n_old:]))
    offset = 0
    for batch in new:
        m = len(batch["positions"])
        batch["scales"] = np.exp(current.log_scales[n_old + offset:n_old + offset + m])
        batch["colors"] = current.colors[n_old + offset:n_old + offset + m]
        batch["alphas"] = alphas[offset:offset + m]
        offset += m
    out_parts = list(parts)
    runs: dict[str, list] = {}
    beyond = 0
    for l in range(layers):
        pieces = [parts[l].splats]
        at = parts[l].splats.count
        # never coarsen the layer's stored precision: SPZ's fixed-point positions take fewer fractional bits when a
        # coordinate grows past 2^(23 - bits) m, which moves every Gaussian already solved for the capture point
        # (a hole's depth from a far ground plane can land kilometres out)
        bits = choose_fractional_bits(parts[l].splats.positions, None) if parts[l].splats.count else None
        reach = (2**23 - 1) / 2**bits if bits is not None else np.inf
        for batch in new:
            sel = batch["layer"] == l
            far = sel & (np.abs(batch["positions"]).max(axis=1) > reach)
            beyond += int(far.sum())
            sel &= ~far
            if not sel.any():
                continue
            # as the bundle will store them, on the layer's own fixed point (the rows already there are, since the
            # capture solve): by distance from the capture point the Gaussians of a surface tie with their
            # neighbours, and a sub-millimetre move in the file would flip the order the build's check judged
            pieces.append(quantised(Splats(batch["positions"][sel], batch["scales"][sel], batch["rotations"][sel], batch["colors"][sel],
                                           batch["alphas"][sel], np.zeros((int(sel.sum()), parts[l].splats.sh.shape[1], 3), np.float32)),
                                    bits))
            runs.setdefault(str(l), []).append([batch["keyframe"], at, int(sel.sum())])
            at += int(sel.sum())
        if len(pieces) > 1:
            out_parts[l] = ScenePart(Splats.concat(pieces), parts[l].transform)
    report.update({"added": int(current.count - n_old) - beyond, "beyond_range": beyond, "layers": runs,
                   "seconds": round(time.perf_counter() - start, 3)})
    return out_parts, report


def _concat(items: list[rf.GaussianParams]) -> rf.GaussianParams:
    return rf.GaussianParams(*(np.concatenate([getattr(p, k) for p in items])
                               for k in ("means", "log_scales", "quats", "colors", "opacity_logits")))


def refine_new(params: rf.GaussianParams, first_new: int, frames: list[Keyframe], pano: np.ndarray, size: int,
               config: KeyframeConfig, guidance=None) -> dict:
    """Adam on the Gaussians from ``first_new`` on (colours, opacity logits, log scales; in place) over
    the keyframes' completed images and the capture cube (the panorama), the mean squared error.
    ``guidance``: an object with ``grad(rgb, mask)`` -> d/d rgb of a prior on the keyframes' filled pixels
    (``strata.backends.diffusion.sds.SdsGuidance``), added with weight ``config.sds.weight``."""
    from .fit import Adam

    start = time.perf_counter()
    views = [(f.camera, f.target) for f in frames if f.target is not None]
    masks = [f.holes for f in frames if f.target is not None]
    for face in cube_views(90.0):  # at half the keyframes' size: they only keep the new Gaussians out of the capture view
        cam = rf.RasterCamera.from_fov(view_rotation(face), np.zeros(3), 90.0, max(32, size // 2), max(32, size // 2))
        views.append((cam, sample_erp(pano, kf.pixel_rays(cam))))
    lo, hi = (np.log(a / (1 - a)) for a in OPACITY_RANGE)
    # per view: only what meets a pixel the new Gaussians reach (their scales can grow by at most about a
    # learning rate a step): those pixels render exactly as in the whole scene, so the gradients are the same
    grow = 2.0 * config.iterations * config.lr_log_scale
    reach = []
    for j, (cam, target) in enumerate(views):
        culled = kf.view_cull(params, cam)
        first = int(np.searchsorted(culled, first_new))
        if first == len(culled):
            continue  # no new Gaussian can reach this view
        index, mask = reaching_new(kf.subset(params, culled), first, cam, grow)
        reach.append((j, cam, target, culled[index], mask))
    history: list = []
    if not reach:
        return {"iterations": 0, "views": 0, "sds_calls": 0, "psnr_first": None, "psnr_last": None,
                "seconds": round(time.perf_counter() - start, 3)}
    # the optimisation runs on the Gaussians some view uses (the new ones last), then writes the new ones back
    union = np.unique(np.concatenate([sel for _, _, _, sel, _ in reach]))
    local = kf.subset(params, union)
    first_local = int(np.searchsorted(union, first_new))
    rows = np.arange(first_local, len(union))
    reach = [(j, cam, target, np.searchsorted(union, sel), mask) for j, cam, target, sel, mask in reach]
    adam = Adam(local, {"means": 0.0, "quats": 0.0, "colors": config.lr_color, "opacity_logits": config.lr_opacity,
                        "log_scales": config.lr_log_scale})
    keys = ("means", "log_scales", "quats", "colors", "opacity_logits")
    for _ in range(config.iterations):
        grads = {k: np.zeros_like(getattr(local, k)) for k in keys}
        loss, pixels = 0.0, 0
        for k, cam, target, sel, mask in reach:
            out = rf.render(kf.subset(local, sel), cam)
            diff = np.where(mask[..., None], out.rgb - target, 0.0)
            loss += float(np.sum(diff * diff))
            pixels += int(mask.sum()) * 3
            pixel_grad = 2.0 * diff / diff.size
            if guidance is not None and k < len(masks) and masks[k] is not None and masks[k].any():
                pixel_grad = pixel_grad + config.sds.weight * mask[..., None] * guidance.grad(out.rgb, masks[k]) / diff.size
            g = rf.render_backward(out, pixel_grad)
            for key in keys:
                grads[key][sel] += getattr(g, key)
        adam.step(local, {k: v[rows] for k, v in grads.items()}, rows)
        np.clip(local.opacity_logits, lo, hi, out=local.opacity_logits)
        np.clip(local.colors, CLIP_LO, CLIP_HI, out=local.colors)
        history.append(round(float(10 * np.log10(pixels / max(loss, 1e-12))), 3) if pixels else None)
    for key in keys:
        getattr(params, key)[union[first_local:]] = getattr(local, key)[first_local:]
    return {"iterations": config.iterations, "views": len(reach), "sds_calls": getattr(guidance, "calls", 0), "psnr_first": history[0], "psnr_last": history[-1],
            "seconds": round(time.perf_counter() - start, 3)}


def run_keyframes(parts: list[ScenePart], layers: int, layered, depth_config, walkable_config,
                  config: KeyframeConfig = KeyframeConfig(), folder=None, backdrop: int = 0) -> tuple[list[ScenePart], dict]:
    """The build's entry: the walkable region, the camera height and the room layout from the layered
    panorama (``strata.pipeline.walkable``), then ``complete_keyframes``; the per-keyframe record goes to
    ``folder``/keyframes.json when a folder is given."""
    from ..ops.walkable import walkable_region
    from .walkable import camera_height_of

    config.validate()
    if config.resolved(layered.rgb[-1].shape[1]) == 0:
        return parts, {"added": 0, "keyframes": [], "seconds": 0.0}
    cam_h = camera_height_of(layered, depth_config)
    depth = layered.depth_result
    region = None
    if walkable_config.enabled:
        try:
            region = walkable_region(layered.depth[0], layered.depth[-1], depth.classes, cam_h, depth.indoor, walkable_config)
        except ValueError as exc:
            raise StageError("keyframes.walkable", str(exc)) from None
    room = depth.room if depth.indoor else None
    out, report = complete_keyframes(parts, layers, layered.rgb[-1], layered.depth[-1], cam_h, room, region, config, backdrop=backdrop)
    report["walkable"] = region is not None
    if folder is not None:
        write_record(Path(folder) / RECORD, report)
    return out, report


RECORD = "keyframes.json"


def write_record(path: Path, report: dict) -> None:
    """The stage's report as JSON, atomically (a temporary file renamed over the old one)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(report, indent=1) + "\n")
    os.replace(tmp, path)


def summary(report: dict) -> dict:
    """scene.json's flat metrics: keyframes, Gaussians added, seconds, the method."""
    return {"count": len(report.get("keyframes", [])), "added": report.get("added", 0),
            "method": report.get("method"), "seconds": report.get("seconds")}
