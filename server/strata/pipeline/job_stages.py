"""A server job's stages (panorama -> layered panorama -> scene bundle), each a checkpointed unit of
work (``strata.pipeline.checkpoint``), run by either job runner: all in one local process, or each
as its own Ray task (asking for a GPU where the stage needs CUDA).

A new stage joins with one line, e.g. after the layered panorama::

    JOB_STAGES.register(Stage("superres", run_superres, params=superres_params, provides="layered"), after="layered")

``run_superres(ctx)`` reads ``ctx.result("layered")``, writes its files into ``ctx.folder`` and returns
``StageOutput(info, result=new_layered)``; the scene stage then reads the newest "layered". A stage that
lives inside an existing one (a sub-step of build_layers or build_scene) needs nothing: its config is
part of that stage's params, so changing it re-runs that stage.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .checkpoint import Stage, StageContext, StageOutput, StageRegistry, file_sha256, run_stage


@dataclass(frozen=True)
class GenerateSpec:
    job_id: str
    scene_id: str
    prompt: str
    seed: int
    width: int
    backend: str  # a panorama backend, or "upload": the request stored panorama.png
    folder: str
    parent_pid: int = 0  # the server's pid (set by the local runner)
    models: dict | None = None  # the server's models file (learned backends' local weights); None = offline backends only
    depth: str = ""  # the server's depth preset (ServerConfig.depth); "": the models file's, else the default


def _build_config(spec: GenerateSpec):
    from .models_config import layered_config
    from .build import BuildConfig

    layered = layered_config(spec.models or {})
    if spec.depth:
        from .depth import depth_preset
        layered = dataclasses.replace(layered, depth=depth_preset(spec.depth, layered.depth))
    return BuildConfig(layered=layered)


def _panorama_rgb(folder: Path):
    import numpy as np
    from PIL import Image

    with Image.open(folder / "panorama.png") as im:
        return np.asarray(im.convert("RGB"))


# ---------------------------------------------------------------------------------------- panorama

def _panorama_params(spec: GenerateSpec) -> dict:
    if spec.backend == "upload":  # the stored upload is this stage's input
        return {"upload": file_sha256(Path(spec.folder) / "panorama.png")}
    from .models_config import panorama_fields
    return {"prompt": spec.prompt, "seed": spec.seed, "width": spec.width, "backend": spec.backend,
            "fields": panorama_fields(spec.backend, spec.models or {})}


def run_panorama(ctx: StageContext) -> StageOutput:
    spec = ctx.spec
    if spec.backend == "upload":
        rgb = _panorama_rgb(ctx.folder)
        return StageOutput({"width": int(rgb.shape[1]), "height": int(rgb.shape[0]), "seconds": 0.0})
    from .models_config import panorama_fields
    from .panorama import PanoramaConfig, generate_panorama, write_panorama

    ctx.progress("panorama", 0.1)
    config = PanoramaConfig(backend=spec.backend, width=spec.width, **panorama_fields(spec.backend, spec.models or {}))
    result = generate_panorama(spec.prompt, spec.seed, config)
    ctx.progress("write", 0.95)
    write_panorama(ctx.folder, result, config, spec.prompt, spec.seed)
    if result.description is not None:
        info = {"scene_type": result.description.scene_type, "notes": result.description.notes,
                "interpretation": result.description.interpretation}
    else:  # a learned panorama: no scene description, its stages' seconds instead
        info = {"stages": {k: round(v.seconds, 3) for k, v in result.diffusion.stages.items()}}
    return StageOutput({**info, "seconds": round(result.seconds, 3)})


def _panorama_cuda(spec: GenerateSpec) -> bool:
    from .panorama import LEARNED_BACKENDS
    return spec.backend in LEARNED_BACKENDS


# ---------------------------------------------------------------------------------------- layered

def _config_json(config) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(config), default=str))


def run_layered(ctx: StageContext) -> StageOutput:
    from .build import build_layers

    layered = build_layers(ctx.folder, _panorama_rgb(ctx.folder), ctx.spec.prompt, _build_config(ctx.spec),
                           progress=ctx.progress)
    return StageOutput({"layers": layered.count}, result=layered)


def _learned_cuda(spec: GenerateSpec) -> bool:
    """A learned depth / segment / complete model configured on a CUDA device."""
    return any(str((spec.models or {}).get(s, {}).get("device", "")).startswith("cuda") for s in ("depth", "segment", "complete"))


# ---------------------------------------------------------------------------------------- scene

def run_scene(ctx: StageContext) -> StageOutput:
    from .build import build_scene

    spec = ctx.spec
    rgb = _panorama_rgb(ctx.folder)
    summary = build_scene(ctx.folder, rgb, spec.scene_id, spec.prompt, {"backend": spec.backend, "width": int(rgb.shape[1])},
                          _build_config(spec), progress=lambda label, f: ctx.progress(label, (f - 0.8) / 0.2),
                          layered=ctx.result("layered"))  # build_scene's fractions after its layered panorama: 0.8 .. 1
    return StageOutput({"layers": summary["layers"], "gaussians": int(sum(summary["gaussians"])),
                        "seconds": round(sum(summary["seconds"].values()), 3)})


JOB_STAGES = StageRegistry([
    Stage("panorama", run_panorama, params=_panorama_params, cuda=_panorama_cuda, span=0.5),
    Stage("layered", run_layered, params=lambda spec: {"prompt": spec.prompt, "config": _config_json(_build_config(spec).layered)},
          cuda=_learned_cuda, span=0.35),
    Stage("scene", run_scene, params=lambda spec: {"scene_id": spec.scene_id, "prompt": spec.prompt, "backend": spec.backend,
                                                   "config": _config_json(_build_config(spec))}, span=0.15),
])


def job_result(infos: dict[str, dict]) -> dict:
    """The job's "done" result from its stages' infos: the panorama's description, layers, Gaussians, seconds."""
    out: dict = {}
    for info in infos.values():
        out.update({k: v for k, v in info.items() if k != "seconds"})
    out["seconds"] = round(sum(float(i.get("seconds", 0.0)) for i in infos.values()), 3)
    return out


def run_job_stages(spec: GenerateSpec, send: Callable[[tuple], None], names: list[str] | None = None,
                   registry: StageRegistry = JOB_STAGES) -> dict[str, dict]:
    """Run the job's stages (or only ``names``) in order, each resumed from its record; -> infos by stage."""
    ctx = StageContext(spec, Path(spec.folder), registry, send)
    return {stage.name: run_stage(ctx, stage) for stage in registry.stages if names is None or stage.name in names}
