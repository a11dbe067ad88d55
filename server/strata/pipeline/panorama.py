"""Stage "panorama": prompt + seed -> a 2:1 equirectangular RGB image (plus, for the procedural
backend, the exact ground truth, kept apart under ``ground_truth/`` for evaluation only).

Files written into the scene folder (atomically):
- ``panorama.png``: W x W/2 sRGB;
- ``panorama.json``: prompt, seed, backend, size, timings;
- ``ground_truth/depth.npy``: [H, W] float32 radial depth in metres;
- ``ground_truth/instances.png``: [H, W] uint16 instance ids (0 = nothing);
- ``ground_truth/instances.json``: per id: kind, label, background flag;
- ``ground_truth/scene_description.json``: the procedural scene (re-renderable from any camera).
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from ..backends.procedural.layout import build_scene
from ..backends.procedural.render import Render, render_erp
from ..backends.procedural.scene import SceneDescription
from ..bundle.atomic import write_bytes_atomic

BACKENDS = ("procedural",)
MAX_WIDTH = 4096
MAX_PROMPT = 2000


@dataclass(frozen=True)
class PanoramaConfig:
    backend: str = "procedural"  # "procedural" (offline, exact ground truth); learned backends arrive later
    width: int = 2048  # ERP width in pixels (height = width / 2); even, 64..4096
    supersample: int = 2  # anti-aliasing: supersample x supersample jittered rays per pixel (1..4)

    def validate(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: unknown '{self.backend}' (available: {', '.join(BACKENDS)})")
        if not (64 <= self.width <= MAX_WIDTH) or self.width % 2:
            raise ValueError(f"width: {self.width} must be even and within 64..{MAX_WIDTH}")
        if not 1 <= self.supersample <= 4:
            raise ValueError(f"supersample: {self.supersample} must be 1..4")


@dataclass
class PanoramaResult:
    rgb: np.ndarray  # [H, W, 3] uint8 sRGB
    description: SceneDescription  # the procedural scene (ground truth; not an input to later stages)
    ground_truth: Render  # depth + instance ids of the capture view
    seconds: float


def generate_panorama(prompt: str, seed: int, config: PanoramaConfig = PanoramaConfig()) -> PanoramaResult:
    config.validate()
    if len(prompt) > MAX_PROMPT:
        raise ValueError(f"prompt: {len(prompt)} characters, at most {MAX_PROMPT}")
    if not 0 <= seed < 2**32:
        raise ValueError(f"seed: {seed} must be within 0..2^32-1")
    start = time.perf_counter()
    description = build_scene(prompt, seed)
    render = render_erp(description, config.width, config.supersample)
    return PanoramaResult(render.rgb, description, render, time.perf_counter() - start)


def _png(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(array).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return buf.getvalue()


def write_panorama(out: Path, result: PanoramaResult, config: PanoramaConfig) -> None:
    """Ground truth first, the panorama last: a folder with panorama.json is complete."""
    out = Path(out)
    gt = out / "ground_truth"
    desc = result.description
    write_bytes_atomic(gt / "depth.npy", _npy(result.ground_truth.depth.astype(np.float32)))
    write_bytes_atomic(gt / "instances.png", _png(result.ground_truth.instance.astype(np.uint16)))
    instances = [{"id": o.id, "kind": o.kind, "label": o.label, "background": o.background} for o in desc.objects]
    write_bytes_atomic(gt / "instances.json", (json.dumps(instances, indent=1) + "\n").encode())
    write_bytes_atomic(gt / "scene_description.json", (desc.to_json() + "\n").encode())
    write_bytes_atomic(out / "panorama.png", _png(result.rgb))
    meta = {"prompt": desc.prompt, "seed": desc.seed, "scene_type": desc.scene_type, "notes": desc.notes,
            "config": asdict(config), "width": int(result.rgb.shape[1]), "height": int(result.rgb.shape[0]),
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
