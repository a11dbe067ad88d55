"""Server configuration, read once by the CLI and passed to ``create_app``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..pipeline.job_stages import JOB_STAGES


@dataclass(frozen=True)
class RayConfig:
    address: str | None = None  # an existing cluster ("HOST:PORT" of its head); None = start a local instance on 127.0.0.1
    num_cpus: int | None = None  # the local instance's CPUs (None: all of this machine's); ignored with an address
    object_store_mb: int = 256  # the local instance's object store (stage outputs go through the scene folder, not here)
    stage_cpus: float = 1.0  # CPUs each stage task asks for
    cuda_gpus: float = 1.0  # GPUs a stage that needs CUDA asks for (fractions share a GPU)
    cuda_stages: tuple[str, ...] = ()  # stages that ask for GPUs whatever the job (e.g. "scene" for gsplat refinement)
    gpu_resource: str = ""  # a custom Ray resource CUDA stages also ask 1 of (e.g. "A100"); "" = none

    def validate(self) -> None:
        unknown = sorted(set(self.cuda_stages) - set(JOB_STAGES.names()))
        if unknown:
            raise ValueError(f"ray.cuda_stages: no stage {unknown[0]!r} (stages: {', '.join(JOB_STAGES.names())})")
        if self.stage_cpus < 0 or self.cuda_gpus < 0:
            raise ValueError("ray.stage_cpus and ray.cuda_gpus must be >= 0")
        if self.object_store_mb < 80:
            raise ValueError("ray.object_store_mb must be at least 80 (Ray's minimum)")


@dataclass(frozen=True)
class ServerConfig:
    host: str = "127.0.0.1"  # loopback by default; anything else is an explicit choice
    port: int = 8000
    data_dir: Path = Path("data")  # scenes live in data_dir/scenes/<scene_id>/, the index in data_dir/strata.sqlite3
    web_dist: Path | None = None  # the built viewer (web/dist); None serves the API only
    workers: int = 1  # generation jobs run at once (local: each in its own process; ray: each stage a Ray task)
    max_queue: int = 8  # queued jobs beyond which POST /api/scenes answers 503
    job_time_limit_s: float = 1800.0  # a job running longer is stopped and failed
    max_width: int = 4096  # largest panorama width a client may ask for
    edit_token: str | None = None  # when set, editing and deleting need "Authorization: Bearer <token>"
    models: dict | None = None  # the models file's sections (strata.backends.diffusion.models_file): the learned backends' local weights
    depth: str = ""  # depth preset every job uses (strata.pipeline.depth.depth_preset: geometric | fastdepth); "": the models file's depth model, else geometric
    runner: str = "local"  # how jobs run: "local" (a process per job) or "ray" (a Ray task per stage; see RayConfig)
    ray: RayConfig = field(default_factory=RayConfig)  # used with runner="ray"

    def validate(self) -> None:
        if self.runner not in ("local", "ray"):
            raise ValueError(f"runner: {self.runner!r} must be 'local' or 'ray'")
        if self.workers < 1 or self.max_queue < 1 or self.job_time_limit_s <= 0:
            raise ValueError("workers and max_queue must be >= 1 and job_time_limit_s > 0")
        self.ray.validate()
