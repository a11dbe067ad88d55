"""Stage "fit": the lifted Gaussians optimised against perspective views of each layer's panorama.

LayerPano3D's schedule (section 3.3), sized to 2 CPU cores:
- the base model (layer 0) is fitted to views of the completed background P_0;
- then each layer l > 0: the Gaussians of layers 0..l are rendered against views of P_l (the
  panorama with every asset of layers > l removed); only layer l's Gaussians are optimised, earlier
  layers are frozen **except** the ones the Gaussian selector (``strata.ops.selector``) finds in
  front of layer l's points, which are optimised too, so they can be pushed away or made transparent;
- loss (1 - lambda) L1 + lambda D-SSIM with lambda = 0.2 (3DGS), Adam (numpy, per parameter group;
  the position step is relative to the Gaussian's distance from the capture point, since ERP
  Gaussians span metres to hundreds of metres);
- views: cube faces (fov slightly past 90 so faces overlap) around the capture point. Off-centre
  targets would need the layer's own RGB-D re-rendered (not done: centre views are the honest
  minimum; the lift's geometry carries the parallax);
- densify / prune where the loss says so: Gaussians whose accumulated screen-space position
  gradient is in the top of the layer and above a threshold are split (large) or cloned (small),
  at most ``densify_max`` of the layer per round; Gaussians whose opacity fell below
  ``prune_opacity`` are removed (selector-active earlier ones included: that is how a blocker goes);
- early stop once a pass over all views lowers the loss by less than ``plateau_tol``.

The renderer is ``strata.ops.raster_fast`` (compiled, CPU). With CUDA and gsplat importable,
``backend="gsplat"`` (or ``"auto"``) renders with gsplat on the GPU behind the same step interface.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from ..bundle.splats import Splats
from ..ops import raster_fast as rf
from ..ops.rasterize_reference import LOW_PASS
from ..ops.selector import blocking_gaussians
from ..ops.tangent import TangentView, cube_views, erp_to_view, view_rotation
from .errors import StageError


@dataclass(frozen=True)
class FitConfig:
    enabled: bool = True  # False: the lifted Gaussians are written as they are
    iterations: int = 36  # most iterations per layer (one view each); early stop may end sooner
    view_size: int = 128  # square target views, pixels
    fov: float = 100.0  # degrees; cube faces past 90 overlap so seams are seen twice
    lr_position: float = 2e-4  # metres per metre of distance from the capture point
    lr_log_scale: float = 0.01
    lr_rotation: float = 0.004
    lr_color: float = 0.01
    lr_opacity: float = 0.08  # on the logit
    ssim_lambda: float = 0.2  # (1 - lambda) L1 + lambda (1 - SSIM), as 3DGS
    plateau_tol: float = 0.005  # stop when a pass over all views lowers the mean loss by less than this share
    densify: bool = True
    densify_at: float = 0.5  # one densify round at this share of the iterations
    densify_grad: float = 1e-5  # mean |d loss / d image mean| in pixels (per view seen) above which a Gaussian is split / cloned (~ the top 2 % on a room at 128 px)
    densify_max: float = 0.05  # at most this share of the layer's Gaussians added per round
    prune_opacity: float = 0.02  # optimised Gaussians below this opacity are removed
    selector: bool = True  # optimise the earlier Gaussians that block a new layer (False: all earlier frozen)
    backend: str = "cpu"  # "cpu" (raster_fast), "gsplat" (CUDA), "auto" (gsplat when available)
    seed: int = 0

    def validate(self) -> None:
        if self.iterations < 0:
            raise StageError("fit.iterations", f"{self.iterations} must be >= 0")
        if not 16 <= self.view_size <= 2048:
            raise StageError("fit.view_size", f"{self.view_size} must be within 16..2048")
        if not 60 <= self.fov <= 150:
            raise StageError("fit.fov", f"{self.fov} must be within 60..150 degrees")
        if not 0 <= self.ssim_lambda <= 1:
            raise StageError("fit.ssim_lambda", f"{self.ssim_lambda} must be within 0..1")
        if self.backend not in ("cpu", "gsplat", "auto"):
            raise StageError("fit.backend", f"{self.backend!r} must be 'cpu', 'gsplat' or 'auto'")
        if not 0 <= self.densify_max <= 1:
            raise StageError("fit.densify_max", f"{self.densify_max} must be within 0..1")
        for name in ("lr_position", "lr_log_scale", "lr_rotation", "lr_color", "lr_opacity"):
            if getattr(self, name) < 0:
                raise StageError(f"fit.{name}", f"{getattr(self, name)} must be >= 0")


def fit_views(fov: float) -> list[TangentView]:
    return cube_views(fov)


# ---------------------------------------------------------------- the loss

def _ssim_kernel(dtype) -> torch.Tensor:  # [11] the 11 px, sigma 1.5 Gaussian of SSIM
    x = torch.arange(11, dtype=dtype) - 5
    g = torch.exp(-x**2 / (2 * 1.5**2))
    return g / g.sum()


def _blur(a: torch.Tensor) -> torch.Tensor:  # [1, C, H, W] -> same, separable Gaussian with zero padding
    c = a.shape[1]
    g = _ssim_kernel(a.dtype)
    a = torch.nn.functional.conv2d(a, g.view(1, 1, 1, 11).expand(c, 1, 1, 11), padding=(0, 5), groups=c)
    return torch.nn.functional.conv2d(a, g.view(1, 1, 11, 1).expand(c, 1, 11, 1), padding=(5, 0), groups=c)


def l1_dssim(render: torch.Tensor, target: torch.Tensor, lam: float, weight: torch.Tensor | None = None) -> torch.Tensor:
    """(1 - lam) mean |render - target| + lam (1 - mean SSIM); images [H, W, 3] in [0, 1]; SSIM with an 11 px,
    sigma 1.5 window. ``weight`` [H, W]: per-pixel weights of both means (0: the pixel does not count)."""
    x = render.permute(2, 0, 1)[None]
    y = target.permute(2, 0, 1)[None]
    if weight is None:
        weight = torch.ones(render.shape[:2], dtype=render.dtype, device=render.device)
    wsum = torch.clamp(weight.sum(), min=1e-9)
    l1 = ((x - y).abs().mean(1)[0] * weight).sum() / wsum
    if lam == 0:
        return l1
    blurred = _blur(torch.cat([x, y, x * x, y * y, x * y], 1))  # the five local moments in one pass
    mx, my, xx, yy, xy = blurred.split(3, 1)
    sxx = xx - mx * mx
    syy = yy - my * my
    sxy = xy - mx * my
    c1, c2 = 0.01**2, 0.03**2
    ssim = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return (1 - lam) * l1 + lam * (1 - (ssim.mean(1)[0] * weight).sum() / wsum)


def mse(render: torch.Tensor, target: torch.Tensor, lam: float = 0.0, weight: torch.Tensor | None = None) -> torch.Tensor:
    """Mean squared error over pixels and channels (``lam`` unused: the same signature as ``l1_dssim``),
    the loss PSNR measures: the capture refinement's (``strata.pipeline.capture``)."""
    sq = ((render - target) ** 2).mean(-1)
    if weight is None:
        return sq.mean()
    return (sq * weight).sum() / torch.clamp(weight.sum(), min=1e-9)


def loss_and_grad(rgb: np.ndarray, target: np.ndarray, lam: float, weight: np.ndarray | None = None,
                  loss_fn=l1_dssim) -> tuple[float, np.ndarray]:
    r = torch.tensor(rgb, dtype=torch.float32, requires_grad=True)
    loss = loss_fn(r, torch.from_numpy(np.ascontiguousarray(target, np.float32)), lam, None if weight is None else torch.from_numpy(weight))
    loss.backward()
    return float(loss.detach()), r.grad.numpy().astype(np.float64)


# ---------------------------------------------------------------- one step, two renderers

@dataclass
class StepResult:
    loss: float
    grads: rf.GaussianGrads  # of the parameters given (a view's subset)


def cpu_step(params: rf.GaussianParams, camera: rf.RasterCamera, target: np.ndarray, lam: float,
             weight: np.ndarray | None = None, loss_fn=l1_dssim) -> StepResult:
    out = rf.render(params, camera)
    loss, grad_rgb = loss_and_grad(out.rgb, target, lam, weight, loss_fn)
    return StepResult(loss, rf.render_backward(out, grad_rgb))


def gsplat_available() -> bool:
    if not torch.cuda.is_available():
        return False
    try:
        import gsplat  # noqa: F401
    except ImportError:
        return False
    return True


def gsplat_step(params: rf.GaussianParams, camera: rf.RasterCamera, target: np.ndarray, lam: float,
                weight: np.ndarray | None = None, loss_fn=l1_dssim) -> StepResult:
    """The same step on the GPU: gsplat's rasterisation (its own projection and tiles, same EWA maths) and autograd."""
    import gsplat

    dev = torch.device("cuda")
    t = {k: torch.tensor(getattr(params, k), dtype=torch.float32, device=dev, requires_grad=True)
         for k in ("means", "log_scales", "quats", "colors", "opacity_logits")}
    means2d_holder = {}
    # Strata's camera looks down -Z with +Y up; gsplat's (OpenCV) looks down +Z with +Y down
    flip = np.diag([1.0, -1.0, -1.0])
    r_cv = flip @ camera.rotation.T
    view = np.eye(4)
    view[:3, :3] = r_cv
    view[:3, 3] = -r_cv @ camera.position
    k = np.array([[camera.focal, 0, camera.width / 2], [0, camera.focal, camera.height / 2], [0, 0, 1.0]])
    quats_wxyz = torch.cat([t["quats"][:, 3:4], t["quats"][:, :3]], 1)
    rgb, _, meta = gsplat.rasterization(
        t["means"], quats_wxyz, torch.exp(t["log_scales"]), torch.sigmoid(t["opacity_logits"]), torch.clamp(t["colors"], min=0),
        torch.tensor(view, dtype=torch.float32, device=dev)[None], torch.tensor(k, dtype=torch.float32, device=dev)[None],
        camera.width, camera.height, near_plane=rf.NEAR, eps2d=LOW_PASS, packed=False)
    meta["means2d"].retain_grad()
    means2d_holder["m"] = meta["means2d"]
    loss = loss_fn(rgb[0], torch.tensor(target, dtype=torch.float32, device=dev), lam, None if weight is None else torch.tensor(weight, device=dev))
    loss.backward()
    g = {name: v.grad.detach().double().cpu().numpy() for name, v in t.items()}
    mean2d = gsplat_mean2d(means2d_holder["m"].grad, meta["radii"], params.count)
    return StepResult(float(loss), rf.GaussianGrads(g["means"], g["log_scales"], g["quats"], g["colors"], g["opacity_logits"], mean2d))


def gsplat_mean2d(grad,  # torch [1, N, 2] d loss / d means2d (pixels), or None when autograd gave none
                  radii,  # torch [1, N] or [1, N, 2] int: gsplat's screen radii, 0 where a Gaussian is culled
                  count: int) -> np.ndarray:  # [N, 2] float64
    """The view's mean2d gradient, what densification accumulates. No gradient at all is exact zeros only
    when no Gaussian reached the view (nothing the loss depends on); with Gaussians drawn it means the
    gradient was lost, and zeros would switch densification off without a word, so it is an error."""
    if grad is not None:
        return grad[0].detach().double().cpu().numpy()
    drawn = int((radii.reshape(radii.shape[0], radii.shape[1], -1) > 0).any(-1).sum())
    if drawn:
        raise RuntimeError(f"fit.backend: gsplat gave no means2d gradient with {drawn} Gaussians in view "
                           "(densification would silently stop); use backend 'cpu'")
    return np.zeros((count, 2))


def step_for(config: FitConfig):
    if config.backend == "gsplat" or (config.backend == "auto" and gsplat_available()):
        if not gsplat_available():
            raise RuntimeError("fit.backend: 'gsplat' needs CUDA and the gsplat package; use 'cpu' or 'auto'")
        return gsplat_step
    return cpu_step


def backend_name(step) -> str:
    """What the fit ran on, for the record ("auto" resolved): "gsplat", "cpu" or a caller's own step."""
    return "gsplat" if step is gsplat_step else "cpu" if step is cpu_step else getattr(step, "__name__", "custom")


# ---------------------------------------------------------------- Adam over the Gaussians

_GROUPS = ("means", "log_scales", "quats", "colors", "opacity_logits")


class Adam:
    """Adam (Kingma & Ba) with per-row learning rates, stepping only the rows a view sees (the others keep
    their moments, as gsplat's visible Adam does); rows can be added and removed with the Gaussians."""

    def __init__(self, params: rf.GaussianParams, lrs: dict[str, np.ndarray | float], b1=0.9, b2=0.999, eps=1e-15):
        self.lrs, self.b1, self.b2, self.eps = lrs, b1, b2, eps
        self.m = {k: np.zeros_like(getattr(params, k)) for k in _GROUPS}
        self.v = {k: np.zeros_like(getattr(params, k)) for k in _GROUPS}
        self.t = 0

    def step(self, params: rf.GaussianParams, grads: dict[str, np.ndarray], rows: np.ndarray | None) -> None:
        """``grads[k]``: the gradients of ``rows`` only (``rows`` None: of every row, through a slice). A group
        whose learning rate is the scalar 0 is never stepped (its parameters could not move), so it needs no
        gradient."""
        self.t += 1
        c1, c2 = 1 - self.b1**self.t, 1 - self.b2**self.t
        sel = slice(None) if rows is None else rows  # a slice: no gather / scatter copies of every row
        for k in _GROUPS:
            lr = self.lrs[k]
            if not isinstance(lr, np.ndarray) and lr == 0:
                continue
            g = grads[k]
            m = self.b1 * self.m[k][sel] + (1 - self.b1) * g
            v = self.b2 * self.v[k][sel] + (1 - self.b2) * g * g
            self.m[k][sel] = m
            self.v[k][sel] = v
            if isinstance(lr, np.ndarray):
                lr = lr[sel].reshape(-1, *([1] * (g.ndim - 1)))
            getattr(params, k)[sel] -= lr * (m / c1) / (np.sqrt(v / c2) + self.eps)

    def reindex(self, index: np.ndarray, added: int) -> None:
        for state in (self.m, self.v):
            for k in _GROUPS:
                kept = state[k][index]
                state[k] = np.concatenate([kept, np.zeros((added,) + kept.shape[1:])])


# ---------------------------------------------------------------- the schedule

@dataclass
class FitState:
    params: rf.GaussianParams  # every layer so far
    layer: np.ndarray  # [N] int: which layer each Gaussian belongs to


def _concat(a: rf.GaussianParams, b: rf.GaussianParams) -> rf.GaussianParams:
    return rf.GaussianParams(*(np.concatenate([getattr(a, k), getattr(b, k)]) for k in _GROUPS))


def _subset(p: rf.GaussianParams, index: np.ndarray) -> rf.GaussianParams:
    return rf.GaussianParams(*(np.ascontiguousarray(getattr(p, k)[index]) for k in _GROUPS))


def _view_cameras(config: FitConfig) -> list[tuple[TangentView, rf.RasterCamera]]:
    out = []
    for view in fit_views(config.fov):
        out.append((view, rf.RasterCamera.from_fov(view_rotation(view), np.zeros(3), view.fov, config.view_size, config.view_size)))
    return out


def _cull(params: rf.GaussianParams, cameras) -> list[np.ndarray]:
    """Per view, the Gaussians that can reach it (a cone past the view's corners by each one's 3-sigma angular size)."""
    d = np.linalg.norm(params.means, axis=1)
    dirs = params.means / np.maximum(d, 1e-9)[:, None]
    reach = np.arcsin(np.clip(3.0 * np.exp(params.log_scales.max(axis=1)) / np.maximum(d, 1e-9), 0, 1))
    out = []
    for view, cam in cameras:
        half_diag = np.arctan(np.sqrt(2) * cam.width / 2 / cam.focal)
        fwd = -cam.rotation[:, 2]
        ang = np.arccos(np.clip(dirs @ fwd, -1, 1))
        out.append(np.flatnonzero(ang <= half_diag + reach + np.radians(3.0)))
    return out


def _densify(state: FitState, trainable: np.ndarray, grad_acc: np.ndarray, seen: np.ndarray, config: FitConfig,
             rng: np.random.Generator) -> tuple[np.ndarray, rf.GaussianParams, np.ndarray]:
    """-> (rows kept, new Gaussians, their layer): split / clone where the position gradient is large, prune the transparent."""
    p = state.params
    mean_grad = np.where(seen > 0, grad_acc / np.maximum(seen, 1), 0.0)
    opacity = 1 / (1 + np.exp(-p.opacity_logits))
    keep = ~(trainable & (opacity < config.prune_opacity))
    cand = np.flatnonzero(trainable & keep & (mean_grad > config.densify_grad))
    budget = int(config.densify_max * max(1, int((state.layer == state.layer.max()).sum())))
    cand = cand[np.argsort(-mean_grad[cand])][:budget]
    if not len(cand):
        z = np.zeros(0, np.int64)
        return np.flatnonzero(keep), _subset(p, z), z
    scales = np.exp(p.log_scales[cand])
    d = np.linalg.norm(p.means[cand], axis=1)
    # "large" against the pixel footprint of the fitting views at that distance
    footprint = d * np.radians(config.fov) / config.view_size
    big = scales.max(axis=1) > 2.0 * footprint
    new = _subset(p, cand)
    # split: the copy moves to a sample inside the parent (along its axes), both shrink by 1.6 (3DGS);
    # clone: an identical copy, which the next steps pull apart
    from ..ops.rasterize_reference import quaternion_to_matrix
    rot = quaternion_to_matrix(p.quats[cand])
    offset = np.einsum("nij,nj->ni", rot, rng.normal(size=(len(cand), 3)) * scales)
    new.means[big] += offset[big]
    shrink = np.where(big, np.log(1.6), 0.0)[:, None]
    new.log_scales -= shrink
    p.log_scales[cand] -= shrink
    return np.flatnonzero(keep), new, state.layer[cand]


def _target_view(erp: np.ndarray, view: TangentView, size: int, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """A view of an ERP image sampled at twice the size and area-averaged down: views coarser than the
    panorama would alias otherwise, and the Gaussians would learn the aliasing."""
    fine = erp_to_view(erp, view, 2 * size, interpolation)
    return cv2.resize(fine, (size, size), interpolation=cv2.INTER_AREA)


def fit_layer(state: FitState, layer: int, target_erp: np.ndarray, active: np.ndarray, config: FitConfig,
              step=None, ignore: np.ndarray | None = None) -> dict:
    """Fit layer ``layer`` (and the earlier Gaussians marked in ``active``) in place; -> report.
    ``ignore`` [H, W] bool: ERP pixels that carry no loss (objects cut out into their own assets)."""
    step = step or step_for(config)
    rng = np.random.default_rng(config.seed + layer)
    cameras = _view_cameras(config)
    target_f = target_erp.astype(np.float32) / 255.0 if target_erp.dtype == np.uint8 else target_erp.astype(np.float32)
    targets = [np.clip(_target_view(target_f, view, config.view_size), 0, 1).astype(np.float32) for view, _ in cameras]
    weights = [None] * len(cameras)
    if ignore is not None and ignore.any():
        weights = [1.0 - _target_view(ignore.astype(np.float32), view, config.view_size, cv2.INTER_NEAREST) for view, _ in cameras]

    def trainable_mask() -> np.ndarray:
        return (state.layer == layer) | active

    def make_adam() -> Adam:
        d = np.linalg.norm(state.params.means, axis=1)
        return Adam(state.params, {"means": config.lr_position * d, "log_scales": config.lr_log_scale, "quats": config.lr_rotation,
                                   "colors": config.lr_color, "opacity_logits": config.lr_opacity})
    adam = make_adam()
    subsets = _cull(state.params, cameras)
    n0 = state.params.count
    grad_acc = np.zeros(n0)
    seen = np.zeros(n0)
    losses: list[float] = []
    passes: list[float] = []
    stopped_early = False
    densified = pruned = 0
    densify_it = int(config.densify_at * config.iterations) if config.densify else -1
    order = rng.permutation(len(cameras))
    start = time.perf_counter()
    it = 0
    for it in range(config.iterations):
        v = order[it % len(cameras)]
        if it % len(cameras) == len(cameras) - 1:
            order = rng.permutation(len(cameras))
        sel = subsets[v]
        train = trainable_mask()
        sel_t = sel[train[sel]]
        if len(sel_t) == 0:
            losses.append(np.nan)
            continue
        res = step(_subset(state.params, sel), cameras[v][1], targets[v], config.ssim_lambda, weights[v])
        losses.append(res.loss)
        t_in_sel = train[sel]  # earlier layers stay frozen (but for the selector's)
        norm2d = np.linalg.norm(res.grads.mean2d[t_in_sel], axis=1)
        grad_acc[sel_t] += norm2d
        seen[sel_t] += norm2d > 0
        adam.step(state.params, {k: getattr(res.grads, k)[t_in_sel] for k in _GROUPS}, sel_t)
        if (it + 1) % len(cameras) == 0:
            passes.append(float(np.nanmean(losses[-len(cameras):])))
            if len(passes) >= 2 and passes[-2] - passes[-1] < config.plateau_tol * passes[-2]:
                stopped_early = True
                break
        if it == densify_it:
            keep, new, new_layer = _densify(state, train, grad_acc, seen, config, rng)
            pruned += state.params.count - len(keep)
            densified += new.count
            active = np.concatenate([active[keep], np.zeros(new.count, bool)])
            state.params = _concat(_subset(state.params, keep), new)
            state.layer = np.concatenate([state.layer[keep], new_layer])
            adam.reindex(keep, new.count)
            d = np.linalg.norm(state.params.means, axis=1)
            adam.lrs["means"] = config.lr_position * d
            subsets = _cull(state.params, cameras)
            grad_acc = np.zeros(state.params.count)
            seen = np.zeros(state.params.count)
            passes.clear()  # a split / clone costs loss before it pays: judge the plateau afresh
    # the end: drop what was optimised to transparency
    opacity = 1 / (1 + np.exp(-state.params.opacity_logits))
    keep = np.flatnonzero(~(trainable_mask() & (opacity < config.prune_opacity)))
    pruned += state.params.count - len(keep)
    removed_active = int((active & ~np.isin(np.arange(len(active)), keep)).sum())
    state.params = _subset(state.params, keep)
    state.layer = state.layer[keep]
    valid = [x for x in losses if np.isfinite(x)]
    return {"iterations": it + 1 if config.iterations else 0, "seconds": round(time.perf_counter() - start, 3),
            "loss_first": round(valid[0], 5) if valid else None, "loss_last": round(float(np.mean(valid[-len(cameras):])), 5) if valid else None,
            "stopped_early": stopped_early, "densified": int(densified), "pruned": int(pruned), "backend": backend_name(step),
            "selector_active": int(active.sum()), "selector_removed": removed_active}


def params_from_splats(s: Splats) -> rf.GaussianParams:
    return rf.GaussianParams.from_linear(s.positions, np.maximum(s.scales, 1e-9), s.rotations, s.colors, s.alphas)


def splats_from_params(p: rf.GaussianParams) -> Splats:
    q = p.quats / np.maximum(np.linalg.norm(p.quats, axis=1, keepdims=True), 1e-12)
    return Splats(p.means, np.exp(p.log_scales), q, p.colors, 1 / (1 + np.exp(-p.opacity_logits)))


def fit_lifted(splats: list[Splats], rgb: list[np.ndarray], depth: list[np.ndarray], own: list[np.ndarray],
               config: FitConfig = FitConfig(), step=None, ignore: list[np.ndarray] | None = None) -> tuple[list[Splats], list[dict]]:
    """The schedule over all layers: -> (fitted splats per layer, a report per layer). ``ignore``: per layer,
    ERP pixels without loss."""
    config.validate()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the loss is small; torch's threads would spin against numba's
    torch.set_flush_denormal(True)  # SSIM's backward on flat or noisy views meets denormals, ~10x slower on CPU
    try:
        return _fit_lifted(splats, rgb, depth, own, config, step, ignore)
    finally:
        torch.set_num_threads(threads)
        torch.set_flush_denormal(False)


def _fit_lifted(splats, rgb, depth, own, config, step, ignore):
    state = FitState(rf.GaussianParams(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0)),
                     np.zeros(0, np.int64))
    reports = []
    for layer, s in enumerate(splats):
        active = np.zeros(state.params.count, bool)
        if layer > 0 and config.selector and state.params.count:
            d = depth[layer]
            mask = own[layer] & np.isfinite(d) & (d > 0)
            if d.shape != rgb[layer].shape[:2]:
                raise StageError(f"depth[{layer}]", f"shape {d.shape} differs from rgb[{layer}]'s {rgb[layer].shape[:2]}")
            active = blocking_gaussians(state.params.means, np.exp(state.params.log_scales), d, mask, refine=False)
        state.params = _concat(state.params, params_from_splats(s))
        state.layer = np.concatenate([state.layer, np.full(s.count, layer)])
        active = np.concatenate([active, np.zeros(s.count, bool)])
        if config.iterations == 0 or not config.enabled:
            reports.append({"iterations": 0})
            continue
        reports.append(fit_layer(state, layer, rgb[layer], active, config, step, None if ignore is None else ignore[layer]))
    out = [splats_from_params(_subset(state.params, np.flatnonzero(state.layer == layer))) for layer in range(len(splats))]
    return out, reports

