"""The aiohttp app as it exists now: health, the viewer, scene files, safe paths."""

from __future__ import annotations

from pathlib import Path

import pytest
from yarl import URL

from strata.api.app import create_app
from strata.api.config import ServerConfig


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    scene = tmp_path / "scenes" / "s1" / "layers"
    scene.mkdir(parents=True)
    (scene / "layer-0.spz").write_bytes(b"\x1f\x8bspz")
    (tmp_path / "secret.spz").write_bytes(b"secret")
    return tmp_path


@pytest.fixture
def web_dist(tmp_path: Path) -> Path:
    dist = tmp_path / "dist"
    (dist / "assets").mkdir(parents=True)
    (dist / "index.html").write_text("<!doctype html><title>Strata</title>")
    (dist / "assets" / "app.js").write_text("console.log(1)")
    return dist


async def test_health_viewer_and_files(aiohttp_client, data_dir: Path, web_dist: Path) -> None:
    client = await aiohttp_client(create_app(ServerConfig(data_dir=data_dir, web_dist=web_dist)))
    health = await client.get("/api/health")
    assert health.status == 200 and (await health.json())["status"] == "ok"
    index = await client.get("/")
    assert index.status == 200 and "Strata" in await index.text()
    asset = await client.get("/assets/app.js")
    assert asset.status == 200
    layer = await client.get("/scenes/s1/layers/layer-0.spz")
    assert layer.status == 200 and await layer.read() == b"\x1f\x8bspz"
    assert layer.headers["Content-Type"] == "application/octet-stream"


@pytest.mark.parametrize("url,status,field", [
    ("/scenes/s1/../secret.spz", 404, None),  # aiohttp normalises the path; the file is outside the scene
    ("/scenes/s1/layers%2F..%2F..%2Fsecret.spz", 400, "file"),
    ("/scenes/S1/layers/layer-0.spz", 400, "scene_id"),
    ("/scenes/s1/layers/layer-0.exe", 400, "file"),
    ("/scenes/s1/layers/missing.spz", 404, "file"),
    ("/scenes/nope/layers/layer-0.spz", 404, "file"),
])
async def test_bad_paths_get_json_errors(aiohttp_client, data_dir: Path, url: str, status: int, field) -> None:
    client = await aiohttp_client(create_app(ServerConfig(data_dir=data_dir)))
    response = await client.get(URL(url, encoded=True))  # sent as written, not normalised
    assert response.status == status
    if field is not None:
        assert (await response.json())["error"]["field"] == field


def test_missing_viewer_build_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="viewer not built"):
        create_app(ServerConfig(data_dir=tmp_path, web_dist=tmp_path / "nothing"))


async def test_scene_files_support_etag_and_ranges(aiohttp_client, data_dir: Path) -> None:
    client = await aiohttp_client(create_app(ServerConfig(data_dir=data_dir)))
    first = await client.get("/scenes/s1/layers/layer-0.spz")
    etag = first.headers["ETag"]
    assert first.headers["Cache-Control"] == "no-cache" and "Content-Encoding" not in first.headers
    again = await client.get("/scenes/s1/layers/layer-0.spz", headers={"If-None-Match": etag})
    assert again.status == 304
    part = await client.get("/scenes/s1/layers/layer-0.spz", headers={"Range": "bytes=1-3"})
    assert part.status == 206 and await part.read() == b"\x8bsp"
