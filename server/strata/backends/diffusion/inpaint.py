"""Diffusion inpainting for layer completion (LayerPano3D §3.2: the occluded background filled with
the prompt "empty scene, nothing"), behind ``OnnxInpaintModel``'s interface: the same cut of each
ERP hole into a tangent view and back, a diffusers inpainting pipeline in place of LaMa."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..onnx.inpaint import OnnxInpaintConfig, OnnxInpaintModel
from .weights import load_pipeline, torch_device

FIELD = "complete.diffusion"


@dataclass(frozen=True)
class DiffusionInpaintConfig:
    model: str = ""  # SD inpainting pipeline folder (model_index.json) or a repo id in cache_dir (required)
    cache_dir: str = ""  # local Hugging Face cache for repo ids; "" = folders only
    device: str = "auto"  # "auto" | "cpu" | "cuda[:N]"
    prompt: str = "empty scene, nothing"  # what fills the hole (the paper's layer-completion prompt)
    negative_prompt: str = "object, person, furniture, text"
    steps: int = 30
    guidance: float = 7.0
    input_size: int = 512  # square view side the pipeline runs at
    margin: float = 1.6  # the view spans this many times the hole's angular size
    max_fov: float = 120.0  # degrees; wider holes go to the fallback
    seed: int = 0


class DiffusionInpaintModel(OnnxInpaintModel):
    def __init__(self, config: DiffusionInpaintConfig):
        self.diffusion = config
        self.config = OnnxInpaintConfig(model=config.model, input_size=config.input_size, margin=config.margin,
                                        max_fov=config.max_fov)
        device = torch_device(config.device, f"{FIELD}.device")
        self.pipe = load_pipeline("StableDiffusionInpaintPipeline", config.model, f"{FIELD}.model", config.cache_dir, device,
                                  safety_checker=None, requires_safety_checker=False)
        self.calls = 0

    def fill_view(self, image: np.ndarray, mask: np.ndarray) -> np.ndarray:  # [S, S, 3] uint8, [S, S] bool -> uint8
        import torch
        from PIL import Image

        c = self.diffusion
        s = c.input_size
        size = image.shape[0]
        im = cv2.resize(image, (s, s), interpolation=cv2.INTER_AREA)
        m = cv2.resize(mask.astype(np.uint8) * 255, (s, s), interpolation=cv2.INTER_NEAREST)
        im = cv2.inpaint(im, m, 5, cv2.INPAINT_TELEA)  # pre-fill, so the masked pixels carry context colours
        out = self.pipe(prompt=c.prompt, negative_prompt=c.negative_prompt or None, image=Image.fromarray(im),
                        mask_image=Image.fromarray(m), height=s, width=s, strength=1.0, num_inference_steps=c.steps,
                        guidance_scale=c.guidance, output_type="np",
                        generator=torch.Generator().manual_seed(c.seed + self.calls)).images[0]
        self.calls += 1
        rgb = np.clip(out * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return cv2.resize(rgb, (size, size), interpolation=cv2.INTER_LINEAR)
