"""The API against the real app factory, a real temporary SQLite database and real worker processes."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path

import aiohttp
import pytest

from strata.api.app import create_app
from strata.api.config import ServerConfig
from strata.api.store import Store


# an event stream lasts as long as its job: on two cores shared with other work that can pass aiohttp's 300 s default
SSE_TIMEOUT = aiohttp.ClientTimeout(total=None, sock_read=None)


def app_for(tmp_path: Path, runner: dict, **kw):
    return create_app(ServerConfig(data_dir=tmp_path, **runner, **kw))


async def read_events(response) -> list[tuple[int, str, dict]]:
    events, current = [], {}
    async for raw in response.content:
        line = raw.decode().rstrip("\n")
        if not line:
            if "data" in current:
                events.append((int(current["id"]), current["event"], json.loads(current["data"])))
            current = {}
        elif not line.startswith(":"):
            key, _, value = line.partition(": ")
            current[key] = value
    return events


async def test_generate_streams_progress_to_a_ready_scene(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    client = await aiohttp_client(app_for(tmp_path, runner))
    created = await client.post("/api/scenes", json={"prompt": "a beach at sunset", "seed": 3, "width": 64})
    assert created.status == 202
    ids = await created.json()
    assert set(ids) == {"job_id", "scene_id"}
    events = await read_events(await client.get(f"/api/jobs/{ids['job_id']}/events", timeout=SSE_TIMEOUT))
    kinds = [e[1] for e in events]
    assert kinds[0] == "queued" and kinds[-1] == "done" and "running" in kinds and "progress" in kinds
    assert [e[0] for e in events] == list(range(1, len(events) + 1))
    assert events[-1][2]["result"]["scene_type"] == "beach"
    job = await (await client.get(f"/api/jobs/{ids['job_id']}")).json()
    assert (job["status"], job["progress"], job["error"]) == ("done", 1.0, None)
    scene = await (await client.get(f"/api/scenes/{ids['scene_id']}")).json()
    assert scene["status"] == "ready" and scene["panorama"].endswith("/panorama.png")
    png = await client.get(scene["panorama"])
    assert png.status == 200 and (await png.read())[:4] == b"\x89PNG"
    listing = await (await client.get("/api/scenes?limit=5")).json()
    assert listing["total"] == 1 and listing["scenes"][0]["scene_id"] == ids["scene_id"]
    # reconnecting with Last-Event-ID replays only what came after it
    again = await client.get(f"/api/jobs/{ids['job_id']}/events", headers={"Last-Event-ID": str(len(events) - 1)})
    assert [e[1] for e in await read_events(again)] == ["done"]
    deleted = await client.delete(f"/api/scenes/{ids['scene_id']}")
    assert deleted.status == 204 and not (tmp_path / "scenes" / ids["scene_id"]).exists()
    assert (await client.get(f"/api/scenes/{ids['scene_id']}")).status == 404


@pytest.mark.parametrize("body,field,status", [
    ("not json", "body", 400),
    ([1, 2], "body", 400),
    ({"prompt": 5}, "prompt", 400),
    ({"prompt": "x" * 2001}, "prompt", 400),
    ({"seed": -1}, "seed", 400),
    ({"seed": 1.5}, "seed", 400),
    ({"seed": True}, "seed", 400),
    ({"width": 65}, "width", 400),
    ({"width": 100000}, "width", 400),
    ({"backend": "diffusion"}, "backend", 400),
    ({"prompt": "x", "colour": "red"}, "colour", 400),
])
async def test_bad_requests_name_the_field(aiohttp_client, tmp_path: Path, runner: dict, body, field, status) -> None:
    client = await aiohttp_client(app_for(tmp_path, runner))
    data = body if isinstance(body, str) else json.dumps(body)
    response = await client.post("/api/scenes", data=data, headers={"Content-Type": "application/json"})
    assert response.status == status
    error = (await response.json())["error"]
    assert error["field"] == field and error["message"]
    assert (await (await client.get("/api/scenes")).json())["total"] == 0, "a rejected request stores nothing"


async def test_wrong_content_type_ids_and_routes(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    client = await aiohttp_client(app_for(tmp_path, runner))
    assert (await client.post("/api/scenes", data="prompt=x")).status == 415
    bad = await client.get("/api/jobs/../../etc")
    assert bad.status in (400, 404)
    r = await client.get("/api/jobs/j-zzzz")
    assert r.status == 400 and (await r.json())["error"]["field"] == "job_id"
    r = await client.get("/api/jobs/j-0123456789ab")
    assert r.status == 404 and (await r.json())["error"]["code"] == "not_found"
    r = await client.get("/api/nothing-here")
    assert r.status == 404 and (await r.json())["error"]["code"] == "not_found"
    r = await client.get("/api/scenes?limit=1000")
    assert r.status == 400 and (await r.json())["error"]["field"] == "limit"


async def test_cancel_a_running_job(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    client = await aiohttp_client(app_for(tmp_path, runner))
    ids = await (await client.post("/api/scenes", json={"prompt": "a forest", "width": 4096})).json()
    deadline = time.monotonic() + 60
    while (await (await client.get(f"/api/jobs/{ids['job_id']}")).json())["status"] != "running":
        assert time.monotonic() < deadline
        await asyncio.sleep(0.05)
    cancel = await client.delete(f"/api/jobs/{ids['job_id']}")
    assert cancel.status == 202
    events = await read_events(await client.get(f"/api/jobs/{ids['job_id']}/events", timeout=SSE_TIMEOUT))
    assert events[-1][1] == "cancelled"
    assert (await (await client.get(f"/api/scenes/{ids['scene_id']}")).json())["status"] == "failed"
    again = await client.delete(f"/api/jobs/{ids['job_id']}")
    assert again.status == 409


async def test_full_queue_answers_503(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    client = await aiohttp_client(app_for(tmp_path, runner, max_queue=1))
    statuses = [(await client.post("/api/scenes", json={"width": 2048})).status for _ in range(4)]
    assert statuses[0] == 202 and 503 in statuses


async def test_interrupted_jobs_resume_on_restart(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    store = Store(tmp_path / "strata.sqlite3")
    scene_id, job_id = store.create_scene_and_job("a kitchen", 1, {"backend": "procedural", "seed": 1, "width": 64})
    store.update_job(job_id, status="running", stage="panorama", progress=0.3)
    store.close()
    client = await aiohttp_client(app_for(tmp_path, runner))
    events = await read_events(await client.get(f"/api/jobs/{job_id}/events", timeout=SSE_TIMEOUT))
    kinds = [e[1] for e in events]
    assert kinds[0] == "queued" and events[0][2]["resumed"] is True and kinds[-1] == "done", events[-1]
    assert kinds.index("running") < kinds.index("progress")
    job = await (await client.get(f"/api/jobs/{job_id}")).json()
    assert (job["status"], job["error"]) == ("done", None)
    assert (await (await client.get(f"/api/scenes/{scene_id}")).json())["status"] == "ready"


async def test_a_stage_failing_twice_fails_the_job_with_its_error(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    """An import whose stored panorama is unreadable: the panorama stage fails, is tried once more, then
    the job fails with that stage's error (and its record says two attempts)."""
    store = Store(tmp_path / "strata.sqlite3")
    scene_id, job_id = store.create_scene_and_job("", 0, {"backend": "upload", "width": 256})
    store.update_job(job_id, kind="import")
    store.close()
    folder = tmp_path / "scenes" / scene_id
    folder.mkdir(parents=True)
    (folder / "panorama.png").write_bytes(b"\x89PNG\r\n\x1a\n but no image")
    client = await aiohttp_client(app_for(tmp_path, runner))
    events = await read_events(await client.get(f"/api/jobs/{job_id}/events", timeout=SSE_TIMEOUT))
    assert events[-1][1] == "failed"
    job = await (await client.get(f"/api/jobs/{job_id}")).json()
    assert job["error"].startswith("StageFailed: stage 'panorama' failed twice: UnidentifiedImageError"), job["error"]
    assert json.loads((folder / "stages" / "panorama.json").read_text())["attempts"] == 2
    assert (await (await client.get(f"/api/scenes/{scene_id}")).json())["status"] == "failed"


def png_bytes(width: int, height: int) -> bytes:
    import io

    import numpy as np
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (height, width, 3), dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


async def test_upload_a_panorama(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    from aiohttp import FormData

    client = await aiohttp_client(app_for(tmp_path, runner))
    form = FormData()
    form.add_field("image", png_bytes(512, 256), filename="pano.png", content_type="image/png")
    form.add_field("prompt", "my garden")
    created = await client.post("/api/scenes", data=form)
    assert created.status == 202, await created.text()
    ids = await created.json()
    events = await read_events(await client.get(f"/api/jobs/{ids['job_id']}/events", timeout=SSE_TIMEOUT))
    assert events[-1][1] == "done" and events[-1][2]["kind"] == "import"
    scene = await (await client.get(f"/api/scenes/{ids['scene_id']}")).json()
    assert scene["status"] == "ready" and scene["prompt"] == "my garden" and scene["settings"]["backend"] == "upload"
    assert (await client.get(scene["panorama"])).status == 200


@pytest.mark.parametrize("payload,filename,field,status", [
    (png_bytes(300, 200), "a.png", "image", 400),  # not 2:1
    (png_bytes(128, 64), "a.png", "image", 400),  # too small
    (b"GIF89a" + b"\0" * 100, "a.gif", "image", 415),
    (b"\x89PNG\r\n\x1a\n" + b"\0" * 100, "a.png", "image", 400),  # truncated / corrupt
])
async def test_bad_uploads_name_the_field(aiohttp_client, tmp_path: Path, runner: dict, payload, filename, field, status) -> None:
    from aiohttp import FormData

    client = await aiohttp_client(app_for(tmp_path, runner))
    form = FormData()
    form.add_field("image", payload, filename=filename, content_type="application/octet-stream")
    response = await client.post("/api/scenes", data=form)
    assert response.status == status, await response.text()
    assert (await response.json())["error"]["field"] == field
    form = FormData()
    form.add_field("colour", "red")
    form.add_field("image", png_bytes(512, 256), filename="a.png", content_type="image/png")  # makes it multipart
    response = await client.post("/api/scenes", data=form)
    assert response.status == 400 and (await response.json())["error"]["field"] == "colour"
    assert (await (await client.get("/api/scenes")).json())["total"] == 0


async def test_backends_lists_what_create_accepts(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    from strata.pipeline.panorama import BACKENDS

    client = await aiohttp_client(app_for(tmp_path, runner))
    response = await client.get("/api/backends")
    assert response.status == 200
    body = await response.json()
    assert [b["id"] for b in body["panorama"]] == list(BACKENDS)
    assert body["default"] == BACKENDS[0]
    procedural = body["panorama"][0]
    assert procedural["id"] == "procedural" and procedural["offline"] is True and procedural["label"]
    assert body["upload"]["aspect"] == 2 and body["upload"]["min_width"] <= 256 <= body["upload"]["max_width"]
    # every listed id is accepted by POST /api/scenes
    for backend in body["panorama"]:
        created = await client.post("/api/scenes", json={"prompt": "a desert", "width": 64, "backend": backend["id"]})
        assert created.status == 202
        job = (await created.json())["job_id"]
        await read_events(await client.get(f"/api/jobs/{job}/events", timeout=SSE_TIMEOUT))


async def test_deleting_needs_the_token_when_one_is_set(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    client = await aiohttp_client(app_for(tmp_path, runner, edit_token="s3cret"))
    ids = await (await client.post("/api/scenes", json={"width": 64})).json()
    for headers in ({}, {"Authorization": "Bearer wrong"}):
        r = await client.delete(f"/api/scenes/{ids['scene_id']}", headers=headers)
        assert r.status == 401 and (await r.json())["error"]["field"] == "Authorization"
    assert (await client.get(f"/api/scenes/{ids['scene_id']}")).status == 200
    await read_events(await client.get(f"/api/jobs/{ids['job_id']}/events", timeout=SSE_TIMEOUT))
    r = await client.delete(f"/api/scenes/{ids['scene_id']}", headers={"Authorization": "Bearer s3cret"})
    assert r.status == 204


async def test_export_merges_the_bundle(aiohttp_client, tmp_path: Path, runner: dict) -> None:
    from strata.bundle import decode_splats, random_splats
    from strata.bundle.scene_bundle import write_layer_bundle

    client = await aiohttp_client(app_for(tmp_path, runner))
    ids = await (await client.post("/api/scenes", json={"width": 64})).json()
    await read_events(await client.get(f"/api/jobs/{ids['job_id']}/events", timeout=SSE_TIMEOUT))
    folder = tmp_path / "scenes" / ids["scene_id"]
    r = await client.get(f"/api/scenes/{ids['scene_id']}/export")  # the job wrote a layered bundle
    manifest = json.loads((folder / "scene.json").read_text())
    expected = sum(l["splat_count"] for l in manifest["layers"]) + sum(  # layers, objects and their contact shadows
        o["splat_count"] + (o["shadow"]["splat_count"] if o.get("shadow") else 0) for o in manifest["objects"])
    assert r.status == 200 and decode_splats(await r.read(), "x.ply").count == expected
    (folder / "scene.json").unlink()
    r = await client.get(f"/api/scenes/{ids['scene_id']}/export")
    assert r.status == 409 and (await r.json())["error"]["code"] == "no_bundle"
    layers = [("background", random_splats(300, 0, seed=1), (5.0, 50.0)), ("near", random_splats(200, 0, seed=2), (1.0, 5.0))]
    write_layer_bundle(tmp_path / "scenes" / ids["scene_id"], ids["scene_id"], "x", {}, layers)
    for fmt in ("ply", "splat", "spz", "glb"):
        r = await client.get(f"/api/scenes/{ids['scene_id']}/export?format={fmt}")
        assert r.status == 200 and f".{fmt}" in r.headers["Content-Disposition"]
        assert decode_splats(await r.read(), f"x.{fmt}").count == 500
    assert r.content_type == "model/gltf-binary"
    r = await client.get(f"/api/scenes/{ids['scene_id']}/export?format=obj")
    assert r.status == 400 and (await r.json())["error"]["field"] == "format"
