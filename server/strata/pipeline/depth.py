"""Stage "depth": ERP RGB -> radial depth in metres, with the scene's layout (enclosing surfaces).

Backends:
- ``geometric`` (default, offline): geometric priors (sky, floor plane from the camera height,
  ceiling, Manhattan walls, vertical structure standing on the ground; ``strata.ops.depth_prior``)
  refined edge-aware with ximgproc's fast global smoother;
- ``onnx``: a monocular depth network on overlapping tangent views (cube faces, or rings of narrower
  views), per-view scale / shift solved jointly (overlaps + the geometric prior as the metric anchor)
  and blended (``strata.ops.depth_fusion``); the preset ``fastdepth`` (``depth_preset``, ``--depth``)
  runs the FastDepth graph `make setup` installs;
- ``transformers``: the same on a transformers depth model (DPT / Depth-Anything) from local weights;
- ``oracle``: the generator's exact depth, for ablations only (needs ``ground_truth``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..backends.onnx.depth import OnnxDepthConfig, OnnxDepthModel, check_model_file, fastdepth_config
from ..backends.transformers.depth import TransformersDepthConfig, TransformersDepthModel
from ..ops import depth_prior
from ..ops.depth_fusion import blend_views, solve_view_alignment
from ..ops.tangent import TangentView, blend_weight, cube_views, erp_footprint, erp_to_view, view_to_erp
from .errors import StageError

BACKENDS = ("geometric", "onnx", "transformers", "oracle")


class DepthError(StageError):
    pass


@dataclass(frozen=True)
class DepthConfig:
    backend: str = "geometric"  # "geometric" | "onnx" | "transformers" | "oracle" (ground truth; ablations only)
    prior: depth_prior.PriorParams = field(default_factory=depth_prior.PriorParams)  # geometric priors (also the onnx anchor)
    smoothing: str = "fgs"  # "fgs" (edge-aware fast global smoother on log depth) | "none"
    smoothing_lambda: float = 30.0  # fgs strength
    smoothing_sigma: float = 8.0  # fgs colour sigma (0..255 scale)
    onnx: OnnxDepthConfig = field(default_factory=OnnxDepthConfig)
    transformers: TransformersDepthConfig = field(default_factory=TransformersDepthConfig)  # backend "transformers"
    view_fov: float = 100.0  # degrees; > 90: the six cube faces (they overlap); 45..90: rings of narrower views (tangent_view_set)
    view_size: int = 0  # pixels per tangent view; 0: width / 4
    anchor: str = "prior"  # onnx: "prior" aligns each view to the geometric prior (metric) | "scale": views aligned to
    # each other only, then one global scale from the prior (the network's shape kept; the prior's sky kept) | "none" (relative)

    def validate(self) -> None:
        if self.backend not in BACKENDS:
            raise DepthError("depth.backend", f"unknown '{self.backend}' (available: {', '.join(BACKENDS)})")
        if self.smoothing not in ("fgs", "none"):
            raise DepthError("depth.smoothing", f"'{self.smoothing}' must be 'fgs' or 'none'")
        if self.prior.scene not in ("auto", "indoor", "outdoor"):
            raise DepthError("depth.prior.scene", f"'{self.prior.scene}' must be auto, indoor or outdoor")
        if self.prior.camera_height is not None and not 0.1 <= self.prior.camera_height <= 100:
            raise DepthError("depth.prior.camera_height", f"{self.prior.camera_height} m is outside 0.1..100")
        if not 0.1 <= self.prior.default_camera_height <= 100:
            raise DepthError("depth.prior.default_camera_height", f"{self.prior.default_camera_height} m is outside 0.1..100")
        if not 1.5 <= self.prior.default_room_height <= 20:
            raise DepthError("depth.prior.default_room_height", f"{self.prior.default_room_height} m is outside 1.5..20")
        if self.prior.walls not in ("polygon", "box"):
            raise DepthError("depth.prior.walls", f"'{self.prior.walls}' must be 'polygon' or 'box'")
        if self.prior.outdoor_sky not in ("regrown", "grown"):
            raise DepthError("depth.prior.outdoor_sky", f"'{self.prior.outdoor_sky}' must be 'regrown' or 'grown'")
        if self.prior.unsupported not in ("beside", "far"):
            raise DepthError("depth.prior.unsupported", f"'{self.prior.unsupported}' must be 'beside' or 'far'")
        if not 0.0 < self.prior.firm_contact_deg < 90.0:
            raise DepthError("depth.prior.firm_contact_deg", f"{self.prior.firm_contact_deg} is outside (0, 90) degrees")
        if not 0.0 < self.prior.horizon_sky_deg <= 90.0:
            raise DepthError("depth.prior.horizon_sky_deg", f"{self.prior.horizon_sky_deg} is outside (0, 90] degrees")
        if not np.isfinite(self.prior.haze_delta_e) or self.prior.haze_delta_e < 0.0:
            raise DepthError("depth.prior.haze_delta_e", f"{self.prior.haze_delta_e} must be a CIELAB distance >= 0 (0: nothing is hazed)")
        if not 0.0 <= self.prior.room_lines_share <= 2.0:
            raise DepthError("depth.prior.room_lines_share", f"{self.prior.room_lines_share} is outside 0..2 (above 1: never cut)")
        if not 45.0 <= self.view_fov < 150.0:
            raise DepthError("depth.view_fov", f"{self.view_fov} must be within [45, 150) degrees")
        if self.backend == "onnx":
            try:
                check_model_file(self.onnx)
            except ValueError as exc:  # ModelError: the same field and message, as this stage's error
                raise DepthError("depth.onnx.model", str(exc).split(": ", 1)[1]) from None
        if self.anchor not in ("prior", "scale", "none"):
            raise DepthError("depth.anchor", f"'{self.anchor}' must be 'prior', 'scale' or 'none'")


@dataclass
class DepthResult:
    depth: np.ndarray  # [H, W] float32 radial metres, finite, > 0
    layout: np.ndarray  # [H, W] float32 depth of the enclosing surfaces (the background envelope)
    surfaces: np.ndarray  # [H, W] uint8 which enclosing surface (floor, ceiling, a wall; ground, sky) each pixel looks at
    classes: np.ndarray  # [H, W] uint8 strata.ops.depth_prior class per pixel
    indoor: bool
    backend: str
    seconds: float
    camera_height: float = 1.6  # metres above the floor / ground: measured (floor-ceiling ratio), given or the default
    cues: list = field(default_factory=list)  # how the camera height and the room were decided, with confidences and notes
    room: dict | None = None  # indoors: the walls (lines), ceiling planes and kind (strata.ops.room_layout)


def check_depth(depth: np.ndarray, name: str = "depth", max_distance: float = 1e4) -> np.ndarray:
    """Validate a depth map: NaN is an error (no silent repair); +inf (nothing hit, e.g. sky) is
    clamped to ``max_distance``; zero or negative depth is an error."""
    d = np.asarray(depth, np.float64)
    if d.ndim != 2:
        raise DepthError(name, f"must be a 2-D map, got shape {d.shape}")
    if np.isnan(d).any():
        raise DepthError(name, f"{int(np.isnan(d).sum())} NaN values (expected metres > 0 everywhere)")
    if (d <= 0).any() or np.isneginf(d).any():
        raise DepthError(name, f"{int((d <= 0).sum())} values <= 0 (expected metres > 0 everywhere)")
    return np.minimum(d, max_distance).astype(np.float32)


def check_rgb(rgb: np.ndarray) -> np.ndarray:
    a = np.asarray(rgb)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise DepthError("image", f"expected an [H, W, 3] uint8 RGB image, got {a.dtype} {a.shape}")
    h, w = a.shape[:2]
    if w != 2 * h or h < 32:
        raise DepthError("image", f"an equirectangular panorama is 2:1 and at least 64x32; got {w}x{h}")
    return a


DEPTH_PRESETS = ("geometric", "fastdepth")  # what `--depth NAME` (CLI) and ServerConfig.depth accept
# degrees: rings of 22 views of 65 degrees (FastDepth was trained on ~58 degree NYUv2 crops); against the cube
# faces of 100 degrees (bench/depth_backends.py, 1024 wide) outdoor AbsRel 0.41 vs 1.01, indoor 0.32 vs 0.31, 2x the time
FASTDEPTH_VIEW_FOV = 65.0


def depth_preset(name: str, base: "DepthConfig | None" = None) -> "DepthConfig":
    """A named depth setup: "geometric" (the offline priors, default) or "fastdepth" (the ONNX backend on
    the FastDepth graph `make setup` installs, fused over tangent views with the priors as metric anchor)."""
    base = base or DepthConfig()
    if name == "geometric":
        return replace(base, backend="geometric")
    if name == "fastdepth":
        config = replace(base, backend="onnx", onnx=fastdepth_config(), view_fov=FASTDEPTH_VIEW_FOV, anchor="prior")
        config.validate()  # a missing model fails here, naming depth.onnx.model and `make setup`
        return config
    raise DepthError("depth", f"unknown preset '{name}' (available: {', '.join(DEPTH_PRESETS)})")


def tangent_view_set(fov: float, overlap: float = 0.3) -> list[TangentView]:
    """Views covering the sphere with overlaps: the six cube faces when fov > 90, else rings of views
    at most ``fov * (1 - overlap)`` apart (the equator, evenly spaced +-pitch rings with fewer views as
    they shrink) and one view per pole."""
    if fov > 90.0:
        return cube_views(fov)
    step = fov * (1.0 - overlap)
    rings = math.ceil(90.0 / step) - 1  # rings per hemisphere between the equator and the pole, evenly spaced
    spacing = 90.0 / (rings + 1)
    pitches = [0.0] + [s * j * spacing for j in range(1, rings + 1) for s in (1.0, -1.0)]
    views = []
    for p in pitches:
        n = max(3, math.ceil(360.0 * math.cos(math.radians(p)) / step))
        offset = 0.0 if p == 0 else 180.0 / n  # stagger the rings so their gaps do not line up
        views += [TangentView((offset + 360.0 * i / n + 180.0) % 360.0 - 180.0, p, fov) for i in range(n)]
    return views + [TangentView(0.0, 90.0, fov), TangentView(0.0, -90.0, fov)]


def _onnx_depth(rgb: np.ndarray, prior: depth_prior.PriorResult, config: DepthConfig) -> np.ndarray:
    h, w = rgb.shape[:2]
    model = TransformersDepthModel(config.transformers) if config.backend == "transformers" else OnnxDepthModel(config.onnx)
    size = config.view_size or max(64, w // 4)
    views = tangent_view_set(config.view_fov)
    images = np.stack([erp_to_view(rgb, v, size) for v in views])
    disp = model.predict_disparity(images)
    preds, weights = [], []
    for v, d in zip(views, disp):
        fp = erp_footprint(v, size, w, h)
        preds.append(view_to_erp(d, fp))
        weights.append(blend_weight(fp))
    reference = None
    if config.anchor == "prior":
        reference = 1.0 / prior.depth.astype(np.float64)
    stride = max(1, h // 128)
    scales, shifts = solve_view_alignment(preds, weights, reference, stride=stride)
    fused = blend_views(preds, weights, scales, shifts)
    max_d = max(config.prior.sky_distance, config.prior.max_distance)
    if config.anchor == "scale":
        # one scale for the whole map, by the median ratio to the prior off the sky: the metric size of the
        # room comes from the prior (camera height), its shape from the network
        sky = prior.classes == depth_prior.SKY
        keep = ~sky & (fused > 0)
        if keep.sum() > 0.01 * fused.size:
            fused = fused * float(np.median((1.0 / prior.depth[keep]) / fused[keep]))
        fused = np.where(sky, 1.0 / prior.depth, fused)
    return np.clip(1.0 / np.maximum(fused, 1.0 / max_d), 0.05, max_d).astype(np.float32)


def estimate_depth(rgb: np.ndarray, config: DepthConfig = DepthConfig(), ground_truth: np.ndarray | None = None) -> DepthResult:
    config.validate()
    rgb = check_rgb(rgb)
    start = time.perf_counter()
    prior = depth_prior.estimate_prior_depth(rgb, config.prior)
    if config.backend == "oracle":
        if ground_truth is None:
            raise DepthError("depth.backend", "'oracle' needs the generator's ground truth depth (ablations only)")
        depth = check_depth(ground_truth, "ground_truth.depth", max(config.prior.sky_distance, config.prior.max_distance))
        if depth.shape != rgb.shape[:2]:
            raise DepthError("ground_truth.depth", f"shape {depth.shape} does not match the image {rgb.shape[:2]}")
    elif config.backend in ("onnx", "transformers"):
        depth = _onnx_depth(rgb, prior, config)
    else:
        depth = prior.depth
        if config.smoothing == "fgs":
            analytic = np.isin(prior.classes, (depth_prior.SKY, depth_prior.GROUND, depth_prior.CEILING))
            depth = depth_prior.refine_edge_aware(depth, rgb, keep=analytic, lam=config.smoothing_lambda,
                                                  sigma_color=config.smoothing_sigma)
    depth = check_depth(depth, "depth", max(config.prior.sky_distance, config.prior.max_distance))
    return DepthResult(depth, prior.layout, prior.surfaces, prior.classes, prior.indoor, config.backend, time.perf_counter() - start,
                       prior.camera_height, prior.cues, prior.room)
