"""Revisions pushed: GET /api/scenes/{id}/events against the real app (edits, undo, a generation job, delete,
reconnect with Last-Event-ID, shutdown)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from test_editing import make_scene

from strata.api.app import create_app
from strata.api.config import ServerConfig

MOVE = {"base_revision": 1, "transform": {"translation": [0.5, -1.6, -2.5]}}


class Stream:
    """An open event stream, read event by event (each read bounded in time: a missing push fails)."""

    def __init__(self, response) -> None:
        self.response = response
        self.retry = None

    async def next(self, timeout: float = 10.0) -> dict:
        event: dict = {}
        while True:
            raw = await asyncio.wait_for(self.response.content.readline(), timeout)
            if raw == b"":
                return {"event": "eof"}
            line = raw.decode().rstrip("\n")
            if line == "":
                if "data" in event:
                    event["data"] = json.loads(event["data"])
                    return event
                event = {}
            elif line.startswith("retry: "):
                self.retry = int(line[7:])
            elif not line.startswith(":"):
                key, _, value = line.partition(": ")
                event[key] = value

    async def nothing_for(self, seconds: float) -> bool:
        try:
            await self.next(seconds)
        except asyncio.TimeoutError:
            return True
        return False


async def open_stream(client, scene_id: str, last: int | None = None) -> Stream:
    headers = {} if last is None else {"Last-Event-ID": str(last)}
    r = await client.get(f"/api/scenes/{scene_id}/events", headers=headers)
    assert r.status == 200 and r.headers["Content-Type"].startswith("text/event-stream")
    return Stream(r)


async def test_each_revision_is_pushed_to_every_open_stream(aiohttp_client, tmp_path: Path) -> None:
    scene_id = make_scene(tmp_path)
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    a, b = await open_stream(client, scene_id), await open_stream(client, scene_id)
    for s in (a, b):
        first = await s.next()
        assert (first["event"], first["id"], first["data"]["revision"]) == ("revision", "1", 1)
        assert first["data"]["scene"]["revision"] == 1 and first["data"]["status"] == "ready" and s.retry == 2000
    assert await a.nothing_for(0.3)  # nothing new: nothing sent
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", json=MOVE)
    assert r.status == 200
    moved = (await r.json())["scene"]
    for s in (a, b):
        e = await s.next()
        assert (e["event"], e["id"]) == ("revision", "2") and e["data"]["scene"] == moved  # the file as written
    assert (await client.post(f"/api/scenes/{scene_id}/undo", json={"base_revision": 2})).status == 200
    e = await a.next()
    assert e["id"] == "3" and e["data"]["scene"]["objects"][0]["transform"]["translation"] == [0.0, -1.6, -2.0]
    stale = await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", json=MOVE)  # a 409 makes no revision
    assert stale.status == 409
    assert (await b.next())["id"] == "3" and await b.nothing_for(0.3)


async def test_reconnect_with_last_event_id_gets_only_what_it_missed(aiohttp_client, tmp_path: Path) -> None:
    scene_id = make_scene(tmp_path)
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    up_to_date = await open_stream(client, scene_id, last=1)
    assert await up_to_date.nothing_for(0.3)
    for base in (1, 2):  # two revisions while "away"
        body = {"base_revision": base, "transform": {"translation": [0.2 * base, -1.6, -2.5]}}
        assert (await client.patch(f"/api/scenes/{scene_id}/objects/obj-lamp", json=body)).status == 200
    back = await open_stream(client, scene_id, last=1)
    e = await back.next()
    assert e["id"] == "3" and e["data"]["scene"]["revision"] == 3  # the newest state replays both
    assert await back.nothing_for(0.3)
    assert await (await open_stream(client, scene_id, last=3)).nothing_for(0.3)
    bad = await client.get(f"/api/scenes/{scene_id}/events", headers={"Last-Event-ID": "soon"})
    assert bad.status == 400 and (await bad.json())["error"]["field"] == "Last-Event-ID"
    missing = await client.get("/api/scenes/s-000000000000/events")
    assert missing.status == 404 and (await missing.json())["error"]["field"] == "scene_id"


async def test_delete_ends_the_stream(aiohttp_client, tmp_path: Path) -> None:
    scene_id = make_scene(tmp_path)
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    s = await open_stream(client, scene_id)
    await s.next()
    assert (await client.delete(f"/api/scenes/{scene_id}")).status == 204
    e = await s.next()
    assert e["event"] == "deleted" and e["data"] == {"scene_id": scene_id}
    assert (await s.next())["event"] == "eof"


async def test_a_generated_scene_pushes_its_first_bundle(aiohttp_client, tmp_path: Path) -> None:
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    ids = await (await client.post("/api/scenes", json={"prompt": "a beach", "width": 64})).json()
    s = await open_stream(client, ids["scene_id"])  # opened while the job runs: nothing to show yet
    e = await s.next(timeout=240)
    # the job writes scene.json (manifest last) just before it reports done: either status may come with it
    assert e["event"] == "revision" and e["data"]["revision"] >= 1 and e["data"]["status"] in ("pending", "ready")
    assert e["data"]["scene"]["layers"]


async def test_shutdown_ends_open_streams(aiohttp_server, aiohttp_client, tmp_path: Path) -> None:
    scene_id = make_scene(tmp_path)
    app = create_app(ServerConfig(data_dir=tmp_path))
    client = await aiohttp_client(app)
    s = await open_stream(client, scene_id)
    await s.next()
    await app.shutdown()  # on_shutdown wakes the stream, which ends
    assert (await s.next(timeout=5))["event"] == "eof"
