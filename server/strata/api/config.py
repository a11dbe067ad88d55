"""Server configuration, read once by the CLI and passed to ``create_app``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ServerConfig:
    host: str = "127.0.0.1"  # loopback by default; anything else is an explicit choice
    port: int = 8000
    data_dir: Path = Path("data")  # scenes live in data_dir/scenes/<scene_id>/, the index in data_dir/strata.sqlite3
    web_dist: Path | None = None  # the built viewer (web/dist); None serves the API only
    workers: int = 1  # generation jobs run at once (each in its own process)
    max_queue: int = 8  # queued jobs beyond which POST /api/scenes answers 503
    job_time_limit_s: float = 1800.0  # a job running longer is stopped and failed
    max_width: int = 4096  # largest panorama width a client may ask for
    edit_token: str | None = None  # when set, editing and deleting need "Authorization: Bearer <token>"
    models: dict | None = None  # the models file's sections (strata.backends.diffusion.models_file): the learned backends' local weights
    depth: str = ""  # depth preset every job uses (strata.pipeline.depth.depth_preset: geometric | fastdepth); "": the models file's depth model, else geometric
