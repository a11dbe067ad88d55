"""Score distillation (DreamFusion's SDS, as DreamAnywhere refines its keyframes) for the keyframe stage's
refinement: a diffusers Stable Diffusion pipeline's UNet scores a rendered keyframe, and the gradient
it gives is pushed back to the render's pixels.

For a render x: z = VAE.encode(x) (scaled), a timestep t in ``t_range`` (a share of the schedule),
noise e, z_t = sqrt(a_t) z + sqrt(1 - a_t) e; the UNet's classifier-free-guided noise estimate e^ (prompt
vs the empty prompt, ``guidance``); the SDS gradient on z is w(t) (e^ - e) with w(t) = 1 - a_t, which the
VAE encoder's Jacobian carries to the pixels (autograd; the UNet's Jacobian is skipped, as SDS does).
Only the masked pixels (what the stage filled) receive it. A 9-channel inpainting UNet is fed the mask
and the masked render's latents too.

Real weights are not shipped here: ``strata.backends.diffusion.tiny.build_tiny_inpaint`` builds a
random-weight model of the real architecture for the tests (plumbing and shapes, not image quality).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .weights import load_pipeline, torch_device

FIELD = "keyframes.sds"


@dataclass(frozen=True)
class SdsConfig:
    model: str = ""  # a diffusers SD (or SD-inpainting) pipeline folder; "": no SDS
    cache_dir: str = ""
    device: str = "auto"
    prompt: str = ""  # what the keyframes should look like ("": unconditional)
    guidance: float = 7.5  # classifier-free guidance scale (DreamFusion uses 100; keyframes start from a render, so less)
    t_range: tuple[float, float] = (0.02, 0.5)  # the timesteps drawn, as shares of the schedule (low noise: refine, not regenerate)
    size: int = 512  # the side renders are resized to before the VAE (64 for the tiny test model)
    weight: float = 0.05  # the SDS term's weight against the keyframes' squared error
    seed: int = 0

    def validate(self) -> None:
        from ...pipeline.errors import StageError

        lo, hi = self.t_range
        if not 0 < lo < hi <= 1:
            raise StageError(f"{FIELD}.t_range", f"{self.t_range} must satisfy 0 < lo < hi <= 1")
        if self.size < 16 or self.size % 8:
            raise StageError(f"{FIELD}.size", f"{self.size} must be a multiple of 8, at least 16")
        if self.weight < 0:
            raise StageError(f"{FIELD}.weight", f"{self.weight} must be >= 0")


class SdsGuidance:
    """``grad(rgb, mask)`` -> d(SDS)/d rgb: the interface the keyframe refinement takes as ``guidance``."""

    def __init__(self, config: SdsConfig):
        import torch

        config.validate()
        self.config = config
        self.device = torch_device(config.device, f"{FIELD}.device")
        try:
            self.pipe = load_pipeline("StableDiffusionInpaintPipeline", config.model, f"{FIELD}.model", config.cache_dir,
                                      self.device, safety_checker=None, requires_safety_checker=False)
        except Exception:  # a plain text-to-image folder
            self.pipe = load_pipeline("StableDiffusionPipeline", config.model, f"{FIELD}.model", config.cache_dir,
                                      self.device, safety_checker=None, requires_safety_checker=False)
        self.dtype = self.pipe.unet.dtype
        self.inpainting = self.pipe.unet.config.in_channels == 9
        with torch.no_grad():
            self.text = torch.cat([self._embed(""), self._embed(config.prompt)])
        self.generator = torch.Generator().manual_seed(config.seed)
        self.alphas = self.pipe.scheduler.alphas_cumprod.to(self.device, torch.float32)
        self.calls = 0

    def _embed(self, prompt: str):
        tok = self.pipe.tokenizer(prompt, padding="max_length", max_length=self.pipe.tokenizer.model_max_length,
                                  truncation=True, return_tensors="pt")
        return self.pipe.text_encoder(tok.input_ids.to(self.device))[0]

    def grad(self, rgb: np.ndarray,  # [H, W, 3] float 0..1, the render
             mask: np.ndarray,  # [H, W] bool: the pixels the gradient may move
             ) -> np.ndarray:  # [H, W, 3] float64
        import torch
        import torch.nn.functional as F

        c = self.config
        h, w = mask.shape
        x = torch.tensor(np.ascontiguousarray(rgb.transpose(2, 0, 1))[None], dtype=torch.float32, device=self.device, requires_grad=True)
        xs = F.interpolate(x * 2 - 1, size=(c.size, c.size), mode="bilinear", align_corners=False).to(self.dtype)
        vae = self.pipe.vae
        z = vae.encode(xs).latent_dist.mean * vae.config.scaling_factor
        steps = len(self.alphas)
        t = int(torch.randint(int(c.t_range[0] * steps), int(c.t_range[1] * steps), (1,), generator=self.generator))
        noise = torch.randn(z.shape, generator=self.generator).to(self.device, z.dtype)
        a = self.alphas[t]
        with torch.no_grad():
            zt = (a.sqrt() * z + (1 - a).sqrt() * noise).to(self.dtype)
            inp = torch.cat([zt, zt])
            if self.inpainting:
                m = F.interpolate(torch.tensor(mask[None, None], dtype=torch.float32, device=self.device), size=z.shape[-2:]).to(self.dtype)
                masked = vae.encode(xs * (1 - F.interpolate(torch.tensor(mask[None, None], dtype=torch.float32, device=self.device),
                                                              size=(c.size, c.size)).to(self.dtype))).latent_dist.mean * vae.config.scaling_factor
                inp = torch.cat([inp, torch.cat([m, m]), torch.cat([masked, masked])], 1)
            eps = self.pipe.unet(inp, torch.tensor([t, t], device=self.device), encoder_hidden_states=self.text.to(self.dtype)).sample
            uncond, cond = eps.chunk(2)
            eps = uncond + c.guidance * (cond - uncond)
            g = (1 - a) * (eps.float() - noise.float())
        (z.float() * g).sum().backward()
        self.calls += 1
        out = x.grad[0].detach().cpu().numpy().transpose(1, 2, 0).astype(np.float64)
        out[~mask] = 0.0
        return np.nan_to_num(out)
