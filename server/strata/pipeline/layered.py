"""The layered panorama: depth -> segment -> layers -> complete -> align, and its files on disk.

``build_layered_panorama`` runs the five stages on an ERP image; ``write_layered`` stores the
RGB-D stack under ``layers/`` in the scene folder (each file atomically; ``layers.json`` last, so a
folder with it is complete); ``read_layered`` loads it for lifting. Ground truth enters only through
``oracle`` (a callable set up by the caller for ablations), never by default.

Files (l = 0..N; layer 0 the completed background, N the reference panorama):
- ``layers/layer_{l}.png`` RGB, ``layers/layer_{l}_depth.npy`` float32 metres,
  ``layers/layer_{l}_mask.png`` (255 where the layer's own content is, undilated; all of layer 0);
- ``layers/depth.npy`` (reference depth), ``layers/layout.npy`` (enclosing-surface depth),
  ``layers/segmentation.png`` (uint16 instance ids), ``layers/contact_sheet.png``;
- ``layers/layers.json``: layer count, how N was chosen, per layer its assets and depth range,
  per instance its label / background flag / depth / layer, per filled hole the method that filled it
  (and why, where a network left it to the membrane), the configs and seconds per stage.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from ..bundle.atomic import write_bytes_atomic, write_npy_atomic, write_png_atomic
from .align import AlignConfig, align_layers
from .complete import CompleteConfig, complete_layers
from .depth import DepthConfig, DepthResult, check_rgb, estimate_depth
from .errors import StageError
from .layers import LayerConfig, LayerPlan, plan_layers
from .segment import SegmentConfig, Segmentation, segment

FORMAT = "strata.layers/1"


@dataclass(frozen=True)
class LayeredConfig:
    depth: DepthConfig = field(default_factory=DepthConfig)
    segment: SegmentConfig = field(default_factory=SegmentConfig)
    layers: LayerConfig = field(default_factory=LayerConfig)
    complete: CompleteConfig = field(default_factory=CompleteConfig)
    align: AlignConfig = field(default_factory=AlignConfig)


@dataclass
class Oracle:
    """Ground truth for ablations: any field left None is estimated as usual."""
    depth: np.ndarray | None = None  # [H, W] metres
    instances: tuple[np.ndarray, list[dict]] | None = None  # ids [H, W], instances.json rows
    completion: Any = None  # callable (plan, layer l) -> P_l rendered without the assets of layers > l


@dataclass
class LayeredPanorama:
    rgb: list[np.ndarray]  # P_0..P_N [H, W, 3] uint8
    depth: list[np.ndarray]  # D_0..D_N [H, W] float32 metres
    masks: list[np.ndarray]  # M_0..M_N [H, W] bool, dilated as completion used them (M_0 all True)
    plan: LayerPlan
    segmentation: Segmentation
    depth_result: DepthResult
    seconds: dict[str, float]
    holes: list[dict] = field(default_factory=list)  # per filled hole: layer, pixels, the method that filled it (and why)

    @property
    def count(self) -> int:
        return self.plan.count

    @property
    def own(self) -> list[np.ndarray]:  # [N + 1] bool [H, W]: each layer's own pixels (undilated; layer 0 all)
        return self.plan.raw_masks


def build_layered_panorama(rgb: np.ndarray, config: LayeredConfig = LayeredConfig(), oracle: Oracle | None = None,
                           progress=None) -> LayeredPanorama:
    rgb = check_rgb(rgb)
    oracle = oracle or Oracle()
    seconds: dict[str, float] = {}

    def report(stage: str, fraction: float) -> None:
        if progress is not None:
            progress(stage, fraction)

    report("depth", 0.0)
    depth = estimate_depth(rgb, config.depth, oracle.depth)
    seconds["depth"] = depth.seconds
    report("segment", 0.2)
    seg = segment(rgb, depth, config.segment, oracle.instances)
    seconds["segment"] = seg.seconds
    report("layers", 0.4)
    start = time.perf_counter()
    plan = plan_layers(seg, depth.depth, config.layers)
    seconds["layers"] = time.perf_counter() - start
    report("complete", 0.5)
    completion = None
    if oracle.completion is not None:
        completion = lambda layer: oracle.completion(plan, layer)  # noqa: E731
    filled = complete_layers(rgb, plan, config.complete, completion, depth.surfaces)
    panoramas = filled.panoramas
    seconds["complete"] = sum(filled.seconds)
    report("align", 0.8)
    depths, align_s = align_layers(depth.depth, depth.layout, plan, config.align)
    seconds["align"] = sum(align_s)
    report("done", 1.0)
    return LayeredPanorama(panoramas, depths, plan.masks, plan, seg, depth, {k: round(v, 3) for k, v in seconds.items()},
                           filled.holes)




def depth_image(depth: np.ndarray, far: float = 1500.0) -> np.ndarray:
    """Log-depth visualisation (turbo colour map: near red, far blue) as RGB uint8."""
    from matplotlib import colormaps

    t = np.clip(np.log(np.maximum(depth, 0.3) / 0.3) / np.log(far / 0.3), 0, 1)
    return (colormaps["turbo"](1.0 - t)[..., :3] * 255).astype(np.uint8)


def instance_image(ids: np.ndarray, background: set[int]) -> np.ndarray:
    rng = np.random.default_rng(1)
    palette = rng.integers(60, 255, size=(int(ids.max()) + 1, 3)).astype(np.uint8)
    for i in background:
        if i < len(palette):
            palette[i] = (40, 40, 48)
    return palette[ids]


def contact_sheet(layered: LayeredPanorama, width: int = 512) -> np.ndarray:
    """One row per layer (RGB | depth | mask), plus the reference row with its segmentation."""
    h = width // 2
    label = 14

    def fit(a: np.ndarray) -> Image.Image:
        return Image.fromarray(a).resize((width, h), Image.BILINEAR)

    rows = []
    seg = layered.segmentation
    bg = {i.id for i in seg.instances if i.background}
    rows.append((f"reference + segmentation ({len(seg.assets())} assets)", [layered.rgb[-1], instance_image(seg.ids, bg),
                                                                          depth_image(layered.depth_result.layout)]))
    for layer in range(layered.count - 1, -1, -1):
        mask = (layered.masks[layer].astype(np.uint8) * 255)
        centre = "background" if layer == 0 else f"~{layered.plan.centres[layer - 1]:.1f} m"
        rows.append((f"layer {layer} ({centre})", [layered.rgb[layer], depth_image(layered.depth[layer]), np.stack([mask] * 3, -1)]))
    canvas = Image.new("RGB", (3 * width, len(rows) * (h + label)), (20, 22, 26))
    draw = ImageDraw.Draw(canvas)
    for r, (text, images) in enumerate(rows):
        y = r * (h + label)
        draw.text((4, y + 1), text, fill=(230, 230, 230))
        for c, im in enumerate(images):
            canvas.paste(fit(im), (c * width, y + label))
    return np.asarray(canvas)


def layers_manifest(layered: LayeredPanorama, config: LayeredConfig) -> dict:
    plan = layered.plan
    layers = []
    for layer in range(layered.count):
        m = layered.masks[layer]
        d = layered.depth[layer][m] if m.any() else np.zeros(1)
        layers.append({"index": layer, "name": "background" if layer == 0 else f"layer {layer}",
                       "assets": sorted(i for i, l in plan.asset_layer.items() if l == layer),
                       "centre_m": None if layer == 0 else round(plan.centres[layer - 1], 3),
                       "depth_range_m": [round(float(d.min()), 3), round(float(d.max()), 3)],
                       "pixels": int(m.sum()), "rgb": f"layer_{layer}.png", "depth": f"layer_{layer}_depth.npy",
                       "mask": f"layer_{layer}_mask.png"})
    instances = [{**row, "depth_m": round(plan.asset_depth[row["id"]], 3) if row["id"] in plan.asset_depth else None,
                  "layer": plan.asset_layer.get(row["id"], 0)} for row in layered.segmentation.to_json()]
    d = layered.depth_result
    return {"format": FORMAT, "count": layered.count, "indoor": layered.depth_result.indoor,
            "geometry": {"camera_height_m": round(float(d.camera_height), 4), "cues": d.cues, "room": d.room},
            "backends": {"depth": layered.depth_result.backend, "segment": layered.segmentation.backend,
                         "complete": config.complete.method},
            "holes": layered.holes, "choice": plan.choice, "layers": layers, "instances": instances, "seconds": layered.seconds,
            "config": json.loads(json.dumps(asdict(config), default=str))}


def write_layered(folder: Path, layered: LayeredPanorama, config: LayeredConfig) -> Path:
    out = Path(folder) / "layers"
    for layer in range(layered.count):
        write_png_atomic(out / f"layer_{layer}.png", layered.rgb[layer])
        write_npy_atomic(out / f"layer_{layer}_depth.npy", layered.depth[layer].astype(np.float32))
        write_png_atomic(out / f"layer_{layer}_mask.png", layered.plan.raw_masks[layer].astype(np.uint8) * 255)
    write_npy_atomic(out / "depth.npy", layered.depth_result.depth)
    write_npy_atomic(out / "layout.npy", layered.depth_result.layout)
    write_png_atomic(out / "segmentation.png", layered.segmentation.ids.astype(np.uint16))
    write_png_atomic(out / "contact_sheet.png", contact_sheet(layered))
    manifest = layers_manifest(layered, config)
    write_bytes_atomic(out / "layers.json", (json.dumps(manifest, indent=1) + "\n").encode())
    return out


@dataclass
class StoredLayers:
    rgb: list[np.ndarray]
    depth: list[np.ndarray]
    masks: list[np.ndarray]
    manifest: dict


def read_layered(folder: Path) -> StoredLayers:
    src = Path(folder) / "layers"
    manifest_path = src / "layers.json"
    if not manifest_path.is_file():
        raise FileNotFoundError(f"{manifest_path}: no layered panorama here (run `strata layers` first)")
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("format") != FORMAT:
        raise StageError("format", f"{manifest_path} has format {manifest.get('format')!r}, expected {FORMAT!r}")
    rgb, depth, masks = [], [], []
    for layer in manifest["layers"]:
        with Image.open(src / layer["rgb"]) as im:
            rgb.append(np.asarray(im.convert("RGB")))
        depth.append(np.load(src / layer["depth"], allow_pickle=False))
        with Image.open(src / layer["mask"]) as im:
            masks.append(np.asarray(im) > 127)
    return StoredLayers(rgb, depth, masks, manifest)
