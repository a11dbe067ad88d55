"""Shared fixtures: where the repository, the vectors and the node tools are."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
VECTORS = REPO / "shared-formats" / "vectors"
sys.path.insert(0, str(REPO / "shared-formats"))  # make_vectors: the tolerance formulas


def vector_names() -> list[str]:
    return sorted(p.stem for p in VECTORS.glob("*.json"))


def load_vector(stem: str) -> tuple[dict, bytes]:
    meta = json.loads((VECTORS / f"{stem}.json").read_text(encoding="utf-8"))
    return meta, (VECTORS / meta["file"]).read_bytes()


@pytest.fixture(scope="session")
def splat_transform() -> Path:
    tool = REPO / "node_modules" / ".bin" / "splat-transform"
    if not tool.exists():
        if shutil.which("npm"):
            pytest.fail("node_modules/.bin/splat-transform is missing: run `npm ci` (make test does)")
        pytest.skip("node / npm not installed")
    return tool


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tiny models on a shared 2-core machine: one intra-op thread. With two, OpenMP's barriers stall
    whenever another process holds a core (measured 10-45x slower under load; 1 s -> 40 s)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def ray_address() -> str:
    """One local Ray instance for the whole session (2 CPUs, no GPU, loopback only, dashboard off): every
    test app with runner="ray" shares this process's connection; subprocess servers join its address."""
    import ray

    from strata.api.config import RayConfig
    from strata.api.ray_runner import connect

    started = connect(RayConfig(num_cpus=2, object_store_mb=100))
    yield ray.get_runtime_context().gcs_address
    if started:
        ray.shutdown()


@pytest.fixture(params=["local", "ray"])
def runner(request) -> dict:
    """ServerConfig fields for each job runner: the server tests run against both."""
    if request.param == "ray":
        request.getfixturevalue("ray_address")
    return {"runner": request.param}
