"""Server configuration, read once by the CLI and passed to ``create_app``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ServerConfig:
    host: str = "127.0.0.1"  # loopback by default; anything else is an explicit choice
    port: int = 8000
    data_dir: Path = Path("data")  # scenes live in data_dir/scenes/<scene_id>/
    web_dist: Path | None = None  # the built viewer (web/dist); None serves the API only
