"""Stage "panorama": prompt + seed -> a 2:1 equirectangular RGB image (plus, for the procedural
backend, the exact ground truth, kept apart under ``ground_truth/`` for evaluation only).

Backends: ``procedural`` (offline, ray-cast analytic scenes) and ``diffusion`` (LayerPano3D Stage I
from local diffusers weights, ``strata.backends.diffusion.stage1``; it has no ground truth and also
writes ``anchors.png``, the denoised 2x2 anchor grid).

Files written into the scene folder (atomically):
- ``panorama.png``: W x W/2 sRGB;
- ``panorama.json``: prompt, seed, backend, size, timings;
- ``ground_truth/depth.npy``: [H, W] float32 radial depth in metres;
- ``ground_truth/instances.png``: [H, W] uint16 instance ids (0 = nothing);
- ``ground_truth/instances.json``: per id: kind, label, background flag;
- ``ground_truth/scene_description.json``: the procedural scene (re-renderable from any camera).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from ..backends.diffusion.stage1 import DiffusionPanorama, DiffusionPanoramaConfig, DiffusionPanoramaResult
from ..backends.procedural.layout import build_scene
from ..backends.procedural.render import Render, render_erp
from ..backends.procedural.scene import SceneDescription
from ..bundle.atomic import write_bytes_atomic, write_npy_atomic, write_png_atomic
from .errors import StageError

BACKENDS = ("procedural",)  # offline: what every server runs
LEARNED_BACKENDS = ("diffusion",)  # need local weights (PanoramaConfig.diffusion): the CLI's and the server's --models file
MAX_WIDTH = 4096
MAX_PROMPT = 2000


@dataclass(frozen=True)
class PanoramaConfig:
    backend: str = "procedural"  # "procedural" (offline, exact ground truth) | "diffusion" (Stage I from local weights)
    width: int = 2048  # ERP width in pixels (height = width / 2); even, 64..4096 (diffusion: a multiple of 16)
    supersample: int = 2  # procedural anti-aliasing: supersample x supersample jittered rays per pixel (1..4)
    diffusion: DiffusionPanoramaConfig = field(default_factory=DiffusionPanoramaConfig)  # weights and settings of "diffusion"

    def validate(self) -> None:
        if self.backend not in BACKENDS + LEARNED_BACKENDS:
            raise StageError("backend", f"unknown '{self.backend}' (available: {', '.join(BACKENDS + LEARNED_BACKENDS)})")
        if not (64 <= self.width <= MAX_WIDTH) or self.width % 2:
            raise StageError("width", f"{self.width} must be even and within 64..{MAX_WIDTH}")
        if not 1 <= self.supersample <= 4:
            raise StageError("supersample", f"{self.supersample} must be 1..4")


@dataclass
class PanoramaResult:
    rgb: np.ndarray  # [H, W, 3] uint8 sRGB
    description: SceneDescription | None  # the procedural scene (ground truth; not an input to later stages); None for diffusion
    ground_truth: Render | None  # depth + instance ids of the capture view; None for diffusion
    seconds: float
    diffusion: DiffusionPanoramaResult | None = None  # anchors, per-stage time / memory, seam metrics


def generate_panorama(prompt: str, seed: int, config: PanoramaConfig = PanoramaConfig()) -> PanoramaResult:
    config.validate()
    if len(prompt) > MAX_PROMPT:
        raise StageError("prompt", f"{len(prompt)} characters, at most {MAX_PROMPT}")
    if not 0 <= seed < 2**32:
        raise StageError("seed", f"{seed} must be within 0..2^32-1")
    start = time.perf_counter()
    if config.backend == "diffusion":
        result = DiffusionPanorama(config.diffusion).generate(prompt, seed, config.width)
        return PanoramaResult(result.rgb, None, None, time.perf_counter() - start, result)
    description = build_scene(prompt, seed)
    render = render_erp(description, config.width, config.supersample)
    return PanoramaResult(render.rgb, description, render, time.perf_counter() - start)




def write_panorama(out: Path, result: PanoramaResult, config: PanoramaConfig, prompt: str = "", seed: int = 0) -> None:
    """Ground truth first, the panorama last: a folder with panorama.json is complete."""
    out = Path(out)
    if result.description is None:  # diffusion: no ground truth; the anchor grid and the stage report
        d = result.diffusion
        write_png_atomic(out / "anchors.png", d.grid)
        write_png_atomic(out / "panorama.png", result.rgb)
        meta = {"prompt": prompt, "seed": seed, "backend": config.backend, "config": asdict(config),
                "width": int(result.rgb.shape[1]), "height": int(result.rgb.shape[0]), "seconds": round(result.seconds, 3),
                "stages": {k: asdict(v) for k, v in d.stages.items()}, "coverage": d.coverage, "seam": d.seam}
        write_bytes_atomic(out / "panorama.json", (json.dumps(meta, indent=1) + "\n").encode())
        return
    gt = out / "ground_truth"
    desc = result.description
    write_npy_atomic(gt / "depth.npy", result.ground_truth.depth.astype(np.float32))
    write_png_atomic(gt / "instances.png", result.ground_truth.instance.astype(np.uint16))
    instances = [{"id": o.id, "kind": o.kind, "label": o.label, "background": o.background} for o in desc.objects]
    write_bytes_atomic(gt / "instances.json", (json.dumps(instances, indent=1) + "\n").encode())
    write_bytes_atomic(gt / "scene_description.json", (desc.to_json() + "\n").encode())
    write_png_atomic(out / "panorama.png", result.rgb)
    meta = {"prompt": desc.prompt, "seed": desc.seed, "scene_type": desc.scene_type, "notes": desc.notes,
            "interpretation": desc.interpretation, "config": asdict(config), "width": int(result.rgb.shape[1]), "height": int(result.rgb.shape[0]),
            "seconds": round(result.seconds, 3)}
    write_bytes_atomic(out / "panorama.json", (json.dumps(meta, indent=1) + "\n").encode())


def read_ground_truth(folder: Path) -> tuple[SceneDescription, np.ndarray, np.ndarray]:
    """-> (scene description, depth [H, W] float32, instance ids [H, W] int32) written by write_panorama."""
    gt = Path(folder) / "ground_truth"
    desc = SceneDescription.from_json((gt / "scene_description.json").read_text())
    depth = np.load(gt / "depth.npy", allow_pickle=False)
    with Image.open(gt / "instances.png") as im:
        instances = np.asarray(im, np.int32)
    return desc, depth, instances
