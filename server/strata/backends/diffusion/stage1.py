"""LayerPano3D Stage I (§3.1): prompt -> a 360°x180° ERP panorama from diffusion models.

1. Anchor views: an SDXL-class text-to-image model (fine-tuned on 2x2 grids) denoises a grid
   initialised with random coloured noise and a white cross-line between the cells (img2img from
   that grid, as the paper's inference does); the grid is split into four 60°-FOV views at
   elevation 0° and azimuths 0°, 90°, 180°, 270° (row-major: top-left, top-right, bottom-left,
   bottom-right).
2. The anchors projected into an incomplete 360°x60° ERP; then 90°-FOV perspective views around the
   horizon, each with its unknown pixels pre-filled (eq. 2: LaMa as an ONNX graph when
   ``prefill_model`` is set, else OpenCV Telea), inpainted
   by a text-guided inpainting pipeline and projected back, up to the 360°x90° band.
3. Polar outpainting to 360°x180° with an ERP inpainting model, denoised in overlapping latent
   windows with circular blending (eq. 3, ``circular.py``) and decoded in circular VAE tiles.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ...ops.erp import erp_pixel_directions
from ...ops.tangent import TangentView, erp_footprint, erp_to_view, view_to_erp
from ..onnx.inpaint import OnnxInpaintConfig, OnnxInpaintModel
from ..onnx.session import ModelError
from . import circular
from .weights import load_pipeline, torch_device

ANCHOR_YAWS = (0.0, 90.0, 180.0, 270.0)  # grid order: top-left, top-right, bottom-left, bottom-right
ANCHOR_FOV = 60.0
FIELD = "panorama.diffusion"


@dataclass(frozen=True)
class DiffusionPanoramaConfig:
    anchor_model: str = ""  # SDXL-class pipeline folder (or repo id in cache_dir) that makes the 2x2 anchor grid
    inpaint_model: str = ""  # SD inpainting pipeline folder for the horizon views
    erp_model: str = ""  # ERP inpainting pipeline folder for polar outpainting (the same layout as inpaint_model)
    cache_dir: str = ""  # a local Hugging Face cache holding repo ids named above; "" = folders only
    device: str = "auto"  # "auto" (CUDA if present, else CPU) | "cpu" | "cuda[:N]"
    grid_size: int = 1024  # side of the anchor grid in pixels (SDXL's native 1024)
    cross_line: int = 8  # width of the white cross-line between the grid cells, pixels
    noise_cells: int = 16  # the coloured-noise initialisation varies over this many blocks per grid side
    anchor_strength: float = 0.98  # img2img strength on the initialised grid (1 = the grid is only noise)
    anchor_steps: int = 30  # denoising steps of the anchor grid
    view_size: int = 512  # side of the 90°-FOV horizon views, pixels
    horizon_yaws: tuple[float, ...] = (45.0, 135.0, 225.0, 315.0, 0.0, 90.0, 180.0, 270.0)  # the gaps first, then above / below the anchors
    band_latitude: float = 45.0  # degrees: the perspective stage fills |latitude| <= this (the 360°x90° panorama)
    prefill_model: str = ""  # LaMa-style ONNX graph (strata.backends.onnx.inpaint's contract) pre-filling the views; "": OpenCV Telea
    prefill_radius: int = 5  # OpenCV Telea radius of the pre-fill, pixels
    inpaint_steps: int = 30  # steps per horizon view
    erp_steps: int = 30  # steps of the polar outpainting
    guidance: float = 7.0  # classifier-free guidance scale (all three models)
    negative_prompt: str = ""
    circular: bool = True  # circular blending at the seam (off = the ablation: windows stop at the right edge)
    window: int = 64  # latent window side of the ERP denoising (64 latents = 512 px, the inpainter's native size)
    stride: int = 32  # latent stride between windows (overlap = window - stride)
    decode_tile: int = 32  # latent tile side of the tiled VAE decoding
    decode_stride: int = 24  # latent stride between decoding tiles
    weights: str = "hann"  # per-pixel adaptive window weights W_k: "hann" | "gaussian" | "uniform" (circular.window_weights)

    def validate(self, width: int) -> None:
        if width % 16:
            raise ModelError("panorama.width", f"{width} must be a multiple of 16 for the diffusion backend (latents are 1/8)")
        if self.grid_size % 16 or self.grid_size < 32:
            raise ModelError(f"{FIELD}.grid_size", f"{self.grid_size} must be a multiple of 16, at least 32")
        if not 0 <= self.cross_line < self.grid_size // 4:
            raise ModelError(f"{FIELD}.cross_line", f"{self.cross_line} must be within 0..{self.grid_size // 4 - 1}")
        if not 0.05 <= self.anchor_strength <= 1.0:
            raise ModelError(f"{FIELD}.anchor_strength", f"{self.anchor_strength} must be within 0.05..1")
        if self.view_size % 8 or self.view_size < 16:
            raise ModelError(f"{FIELD}.view_size", f"{self.view_size} must be a multiple of 8, at least 16")
        if not 30.0 <= self.band_latitude <= 80.0:
            raise ModelError(f"{FIELD}.band_latitude", f"{self.band_latitude} must be within 30..80 degrees")
        for name in ("anchor_steps", "inpaint_steps", "erp_steps"):
            if not 1 <= getattr(self, name) <= 200:
                raise ModelError(f"{FIELD}.{name}", f"{getattr(self, name)} must be within 1..200")
        for name, window, stride in (("window", self.window, self.stride), ("decode_tile", self.decode_tile, self.decode_stride)):
            if not 1 <= stride <= window:
                raise ModelError(f"{FIELD}.{name}", f"{window} with stride {stride}: need 1 <= stride <= {name}")
        if self.weights not in ("hann", "gaussian", "uniform"):
            raise ModelError(f"{FIELD}.weights", f"'{self.weights}' must be 'hann', 'gaussian' or 'uniform'")


@dataclass
class StageReport:
    seconds: float
    peak_memory_mb: float | None  # CUDA peak allocated during the stage (None on CPU)


@dataclass
class DiffusionPanoramaResult:
    rgb: np.ndarray  # [H, W, 3] uint8 ERP
    grid: np.ndarray  # [G, G, 3] uint8 the denoised anchor grid
    anchors: list[np.ndarray]  # four [A, A, 3] uint8 views at ANCHOR_YAWS
    coverage: dict[str, float] = field(default_factory=dict)  # share of the sphere known after each stage
    stages: dict[str, StageReport] = field(default_factory=dict)
    seam: dict[str, dict] = field(default_factory=dict)  # seam metrics: "polar" (outpainted rows), "panorama"


# ---------------------------------------------------------------------------------------------
# Anchor grid: initialisation and split (pure numpy)

def initial_grid(size: int, line: int, cells: int, rng: np.random.Generator) -> np.ndarray:  # [size, size, 3] uint8
    """Random coloured noise (smooth colour blobs over ``cells`` blocks per side plus per-pixel noise),
    with a white cross-line of ``line`` pixels between the four cells."""
    coarse = rng.uniform(0, 255, (cells, cells, 3)).astype(np.float32)
    smooth = cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)
    grid = np.clip(0.7 * smooth + 0.3 * rng.uniform(0, 255, (size, size, 3)), 0, 255).astype(np.uint8)
    if line:
        lo = size // 2 - line // 2
        grid[lo:lo + line] = 255
        grid[:, lo:lo + line] = 255
    return grid


def split_grid(grid: np.ndarray, line: int) -> list[np.ndarray]:
    """The four cells of a 2x2 grid without the cross-line, row-major; each made square."""
    size = grid.shape[0]
    lo = size // 2 - line // 2
    hi = lo + line
    cell = min(lo, size - hi)
    spans = [(0, cell), (size - cell, size)]
    return [np.ascontiguousarray(grid[r0:r1, c0:c1]) for (r0, r1) in spans for (c0, c1) in spans]


def project_anchors(anchors: list[np.ndarray], width: int) -> tuple[np.ndarray, np.ndarray]:
    """-> (ERP [H, W, 3] uint8 with the anchors in place, known mask [H, W] bool): the incomplete 360°x60° panorama."""
    h = width // 2
    erp = np.zeros((h, width, 3), np.uint8)
    known = np.zeros((h, width), bool)
    for yaw, view in zip(ANCHOR_YAWS, anchors):
        fp = erp_footprint(TangentView(yaw, 0.0, ANCHOR_FOV), view.shape[0], width, h)
        back = view_to_erp(view, fp)
        erp[fp.inside] = back[fp.inside]
        known |= fp.inside
    return erp, known


def latitude_band(width: int, degrees: float) -> np.ndarray:  # [H, W] bool
    lat = np.degrees(np.arcsin(np.clip(erp_pixel_directions(width, width // 2)[..., 1], -1, 1)))
    return np.abs(lat) <= degrees


# ---------------------------------------------------------------------------------------------

class DiffusionPanorama:
    """The three Stage I pipelines, loaded once from local weights."""

    def __init__(self, config: DiffusionPanoramaConfig):
        self.config = config
        self.device = torch_device(config.device, f"{FIELD}.device")
        c = config
        self.anchor = load_pipeline("StableDiffusionXLImg2ImgPipeline", c.anchor_model, f"{FIELD}.anchor_model", c.cache_dir, self.device)
        self.inpaint = load_pipeline("StableDiffusionInpaintPipeline", c.inpaint_model, f"{FIELD}.inpaint_model", c.cache_dir,
                                     self.device, safety_checker=None, requires_safety_checker=False)
        self.erp = load_pipeline("StableDiffusionInpaintPipeline", c.erp_model or c.inpaint_model,
                                 f"{FIELD}.erp_model" if c.erp_model else f"{FIELD}.inpaint_model", c.cache_dir,
                                 self.device, safety_checker=None, requires_safety_checker=False)
        self.lama = None
        if c.prefill_model:
            if not Path(c.prefill_model).is_file():
                raise ModelError(f"{FIELD}.prefill_model", f"model file not found: '{c.prefill_model}' (a local .onnx file)")
            self.lama = OnnxInpaintModel(OnnxInpaintConfig(model=c.prefill_model, input_size=c.view_size))

    def prefill(self, image: np.ndarray, hole: np.ndarray) -> np.ndarray:  # [S, S, 3] uint8, [S, S] uint8 (1 = unknown) -> uint8
        """The masked pixels cleaned up with context before the diffusion inpainter sees them (eq. 2)."""
        if self.lama is None:
            return cv2.inpaint(image, hole * 255, self.config.prefill_radius, cv2.INPAINT_TELEA)
        return np.where(hole[..., None].astype(bool), self.lama.fill_view(image, hole.astype(bool)), image)

    def with_config(self, config: DiffusionPanoramaConfig) -> DiffusionPanorama:
        """The same loaded pipelines under other settings (the weights fields are not re-read)."""
        other = copy.copy(self)
        other.config = config
        return other

    # -- stage timing -------------------------------------------------------------------------
    def _begin(self) -> float:
        import torch

        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
            torch.cuda.reset_peak_memory_stats(self.device)
        return time.perf_counter()

    def _end(self, start: float) -> StageReport:
        import torch

        peak = None
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
            peak = torch.cuda.max_memory_allocated(self.device) / 2**20
        return StageReport(time.perf_counter() - start, peak)

    def _generator(self, seed: int):
        import torch

        return torch.Generator(device="cpu").manual_seed(seed)

    # -- 1. anchors ---------------------------------------------------------------------------
    def anchor_grid(self, prompt: str, seed: int) -> np.ndarray:
        from PIL import Image

        c = self.config
        grid = initial_grid(c.grid_size, c.cross_line, c.noise_cells, np.random.default_rng(seed))
        out = self.anchor(prompt=prompt, negative_prompt=c.negative_prompt or None, image=Image.fromarray(grid),
                          strength=c.anchor_strength, num_inference_steps=c.anchor_steps, guidance_scale=c.guidance,
                          output_type="np", generator=self._generator(seed)).images[0]
        return _to_uint8(out)

    # -- 2. horizon -----------------------------------------------------------------------------
    def fill_horizon(self, erp: np.ndarray, known: np.ndarray, prompt: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
        from PIL import Image

        c = self.config
        h, w = known.shape
        band = latitude_band(w, c.band_latitude)
        erp, known = erp.copy(), known.copy()
        for i, yaw in enumerate(c.horizon_yaws):
            view = TangentView(float(yaw), 0.0, 90.0)
            unknown = (~known & band).astype(np.uint8)
            hole = erp_to_view(unknown, view, c.view_size, cv2.INTER_NEAREST)
            if not hole.any():
                continue
            image = erp_to_view(erp, view, c.view_size)
            prefilled = self.prefill(image, hole)
            out = self.inpaint(prompt=prompt, negative_prompt=c.negative_prompt or None, image=Image.fromarray(prefilled),
                               mask_image=Image.fromarray(hole * 255), height=c.view_size, width=c.view_size,
                               strength=1.0, num_inference_steps=c.inpaint_steps, guidance_scale=c.guidance,
                               output_type="np", generator=self._generator(seed + 1 + i)).images[0]
            fp = erp_footprint(view, c.view_size, w, h)
            back = view_to_erp(_to_uint8(out), fp)
            hole_back = view_to_erp(hole, fp, cv2.INTER_NEAREST).astype(bool)
            take = fp.inside & hole_back & unknown.astype(bool)
            erp[take] = back[take]
            known |= take
        return erp, known

    # -- 3. polar outpainting with circular blending --------------------------------------------
    def outpaint_erp(self, erp: np.ndarray, known: np.ndarray, prompt: str, seed: int) -> np.ndarray:
        """Fill every unknown pixel of the ERP (the poles, and any gap the views left) in one ERP-level
        denoising, windows blended by eq. 3; -> the decoded ERP (known pixels put back afterwards)."""
        import torch

        c = self.config
        pipe = self.erp
        dev, dtype = self.device, pipe.unet.dtype
        h, w = known.shape
        sf = pipe.vae_scale_factor
        do_cfg = c.guidance > 1.0
        cond, uncond = pipe.encode_prompt(prompt, dev, 1, do_cfg, c.negative_prompt or None)
        embeds = torch.cat([uncond, cond]) if do_cfg else cond

        image = torch.from_numpy(erp).to(dev, torch.float32).permute(2, 0, 1)[None] / 127.5 - 1.0
        hole = torch.from_numpy((~known).astype(np.float32)).to(dev)[None, None]
        masked = image * (1.0 - hole)
        scaling = pipe.vae.config.scaling_factor
        with torch.no_grad():
            masked_latents = pipe.vae.encode(masked.to(dtype)).latent_dist.mode() * scaling
            known_latents = pipe.vae.encode(image.to(dtype)).latent_dist.mode() * scaling
        latent_hole = torch.nn.functional.max_pool2d(hole, sf)  # a latent touching any hole pixel is filled
        nine = pipe.unet.config.in_channels == 9

        generator = self._generator(seed + 100)
        pipe.scheduler.set_timesteps(c.erp_steps, device=dev)
        noise = torch.randn(masked_latents.shape, generator=generator, dtype=torch.float32).to(dev, dtype)
        latents = noise * pipe.scheduler.init_noise_sigma
        windows = circular.plan_windows(h // sf, w // sf, c.window, c.stride, c.circular)

        for k, t in enumerate(pipe.scheduler.timesteps):
            def eps_patch(rows: slice, cols: torch.Tensor) -> torch.Tensor:
                cols = cols.to(dev)
                x = latents[:, :, rows][..., cols]
                x_in = pipe.scheduler.scale_model_input(x, t)
                if nine:
                    x_in = torch.cat([x_in, latent_hole[:, :, rows][..., cols].to(dtype), masked_latents[:, :, rows][..., cols]], 1)
                if do_cfg:
                    x_in = torch.cat([x_in, x_in])
                with torch.no_grad():
                    eps = pipe.unet(x_in, t, encoder_hidden_states=embeds).sample
                if do_cfg:
                    eps_u, eps_c = eps.chunk(2)
                    eps = eps_u + c.guidance * (eps_c - eps_u)
                return eps
            # every pixel's noise estimate is the W_k-weighted mean of its windows' estimates; a
            # scheduler step is affine in it, so this equals averaging the windows' stepped patches
            eps = circular.blend_windows(windows, eps_patch, 1, c.weights).to(dtype)
            latents = pipe.scheduler.step(eps, t, latents).prev_sample
            if not nine:  # a plain UNet: keep the known region on its noised trajectory (as diffusers does)
                if k + 1 < len(pipe.scheduler.timesteps):
                    known_t = pipe.scheduler.add_noise(known_latents, noise, pipe.scheduler.timesteps[k + 1:k + 2])
                else:
                    known_t = known_latents
                latents = (1 - latent_hole.to(dtype)) * known_t + latent_hole.to(dtype) * latents
        return self.decode_erp(latents)

    def decode_erp(self, latents) -> np.ndarray:  # [1, 4, h, w] -> [8h, 8w, 3] uint8
        import torch

        c = self.config
        vae = self.erp.vae
        sf = self.erp.vae_scale_factor
        scaling = vae.config.scaling_factor
        tiles = circular.plan_windows(latents.shape[2], latents.shape[3], c.decode_tile, c.decode_stride, c.circular)

        def decode_patch(rows: slice, cols: torch.Tensor) -> torch.Tensor:
            with torch.no_grad():
                return vae.decode(latents[:, :, rows][..., cols.to(latents.device)] / scaling).sample
        rgb = circular.blend_windows(tiles, decode_patch, sf, c.weights)
        return _to_uint8((rgb[0].permute(1, 2, 0).clamp(-1, 1).cpu().numpy() + 1.0) / 2.0)

    # -- all of Stage I -------------------------------------------------------------------------
    def generate(self, prompt: str, seed: int, width: int) -> DiffusionPanoramaResult:
        c = self.config
        c.validate(width)
        start = self._begin()
        grid = self.anchor_grid(prompt, seed)
        anchors = split_grid(grid, c.cross_line)
        erp, known = project_anchors(anchors, width)
        stages = {"anchors": self._end(start)}
        coverage = {"anchors": float(_sphere_share(known))}

        start = self._begin()
        erp, known = self.fill_horizon(erp, known, prompt, seed)
        stages["horizon"] = self._end(start)
        coverage["horizon"] = float(_sphere_share(known))

        start = self._begin()
        decoded = self.outpaint_erp(erp, known, prompt, seed)
        stages["polar"] = self._end(start)
        rgb = np.where(known[..., None], erp, decoded)
        coverage["polar"] = 1.0
        polar_rows = ~latitude_band(width, c.band_latitude)[:, 0]
        seam = {"polar": circular.seam_metric(rgb[polar_rows]).to_json(), "panorama": circular.seam_metric(rgb).to_json(),
                "decoded": circular.seam_metric(decoded).to_json()}
        return DiffusionPanoramaResult(rgb, grid, anchors, coverage, stages, seam)


def _to_uint8(image: np.ndarray) -> np.ndarray:  # float [0, 1] -> uint8
    return np.clip(np.asarray(image, np.float32) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _sphere_share(mask: np.ndarray) -> float:
    h = mask.shape[0]
    weight = np.cos(np.radians(90.0 - 180.0 * (np.arange(h) + 0.5) / h))
    return float((mask * weight[:, None]).sum() / (weight.sum() * mask.shape[1]))
