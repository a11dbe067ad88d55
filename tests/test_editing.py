"""Edits: optimistic concurrency (409 on a stale revision), undo, validation, and repair after a crash."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from strata.api.app import create_app
from strata.api.config import ServerConfig
from strata.api.store import Store
from strata.bundle import random_splats
from strata.bundle.scene_bundle import write_layer_bundle

IDENTITY = [0.0, 0.0, 0.0, 1.0]


def make_scene(data: Path) -> str:
    store = Store(data / "strata.sqlite3")
    scene_id, job_id = store.create_scene_and_job("a room", 1, {"backend": "procedural"})
    store.update_job(job_id, status="done")
    store.set_scene_status(scene_id, "ready")
    store.close()
    objects = [{"id": f"obj-{k}", "label": k, "layer": "layer-1", "splats": random_splats(50, 0, seed=i, extent=0.4),
                "transform": {"translation": [float(i), -1.6, -2.0], "rotation": IDENTITY, "scale": 1.0},
                "support_plane": {"kind": "floor", "normal": [0.0, 1.0, 0.0], "offset": -1.6}}
               for i, k in enumerate(("sofa", "lamp"))]
    layers = [("background", random_splats(100, 0, seed=5), (3.0, 9.0)), ("near", random_splats(60, 0, seed=6), (1.0, 3.0))]
    write_layer_bundle(data / "scenes" / scene_id, scene_id, "a room", {}, layers, objects=objects)
    return scene_id


@pytest.fixture
async def client_and_scene(aiohttp_client, tmp_path: Path):
    scene_id = make_scene(tmp_path)
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    return client, scene_id, tmp_path


async def test_move_conflict_and_undo(client_and_scene) -> None:
    client, scene_id, data = client_and_scene
    original = json.loads((data / "scenes" / scene_id / "scene.json").read_text())
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa",
                           json={"base_revision": 1, "transform": {"translation": [0.5, -1.6, -3.0]}})
    assert r.status == 200, await r.text()
    body = await r.json()
    assert body["revision"] == 2
    on_disk = json.loads((data / "scenes" / scene_id / "scene.json").read_text())
    sofa = next(o for o in on_disk["objects"] if o["id"] == "obj-sofa")
    assert on_disk["revision"] == 2 and sofa["transform"]["translation"] == [0.5, -1.6, -3.0]
    # a second editor still on revision 1 is refused, and told the current revision
    stale = await client.patch(f"/api/scenes/{scene_id}/objects/obj-lamp", json={"base_revision": 1, "visible": False})
    assert stale.status == 409 and (await stale.json())["revision"] == 2
    batch = await client.post(f"/api/scenes/{scene_id}/edits", json={"base_revision": 2, "edits": [
        {"object": "obj-lamp", "visible": False}, {"layer": "layer-1", "visible": False}]})
    assert (await batch.json())["revision"] == 3
    assert (await (await client.get(f"/api/scenes/{scene_id}")).json())["revision"] == 3
    for expected_rev in (4, 5):
        r = await client.post(f"/api/scenes/{scene_id}/undo", json={"base_revision": expected_rev - 1})
        assert r.status == 200 and (await r.json())["revision"] == expected_rev
    restored = json.loads((data / "scenes" / scene_id / "scene.json").read_text())
    assert {**restored, "revision": 1} == original, "undoing every edit restores the original scene"
    r = await client.post(f"/api/scenes/{scene_id}/undo", json={"base_revision": 5})
    assert r.status == 409 and (await r.json())["error"]["code"] == "nothing_to_undo"


@pytest.mark.parametrize("path,body,field", [
    ("objects/obj-nope", {"base_revision": 1, "visible": False}, "object"),
    ("objects/obj-sofa", {"base_revision": 1, "transform": {"scale": 0}}, "transform.scale"),
    ("objects/obj-sofa", {"base_revision": 1, "transform": {"scale": -2}}, "transform.scale"),
    ("objects/obj-sofa", {"base_revision": 1, "transform": {"translation": [0, 1e9, 0]}}, "transform.translation"),
    ("objects/obj-sofa", {"base_revision": 1, "transform": {"rotation": [0, 0, 0, 3]}}, "transform.rotation"),
    ("objects/obj-sofa", {"base_revision": 1, "transform": {"shear": 1}}, "transform.shear"),
    ("objects/obj-sofa", {"base_revision": 1, "visible": "yes"}, "visible"),
    ("objects/obj-sofa", {"base_revision": "1", "visible": True}, "base_revision"),
    ("objects/obj-sofa", {"base_revision": 1}, "edit"),
    ("objects/obj-sofa", {"base_revision": 1, "colour": "red"}, "colour"),
    ("edits", {"base_revision": 1, "edits": [{"object": "obj-sofa", "visible": True}, {"layer": "layer-1", "transform": {"scale": 2}}]}, "edits[1].transform"),
    ("edits", {"base_revision": 1, "edits": []}, "edits"),
])
async def test_bad_edits_change_nothing(client_and_scene, path, body, field) -> None:
    client, scene_id, data = client_and_scene
    before = (data / "scenes" / scene_id / "scene.json").read_bytes()
    method = client.patch if path.startswith("objects") else client.post
    r = await method(f"/api/scenes/{scene_id}/{path}", json=body)
    assert r.status == 400, await r.text()
    assert (await r.json())["error"]["field"] == field
    assert (data / "scenes" / scene_id / "scene.json").read_bytes() == before
    assert (await (await client.get(f"/api/scenes/{scene_id}")).json())["revision"] in (0, 1)


async def test_nan_in_the_body_is_rejected(client_and_scene) -> None:
    client, scene_id, _ = client_and_scene
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", data='{"base_revision": 1, "transform": {"scale": NaN}}',
                           headers={"Content-Type": "application/json"})
    assert r.status == 400 and (await r.json())["error"]["field"] == "body"


async def test_a_crash_after_the_commit_is_repaired_at_start(aiohttp_client, tmp_path: Path) -> None:
    scene_id = make_scene(tmp_path)
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", json={"base_revision": 1, "transform": {"scale": 2.0}})
    assert (await r.json())["revision"] == 2
    await client.close()
    # simulate dying between the database commit and the file write: scene.json is one revision behind
    path = tmp_path / "scenes" / scene_id / "scene.json"
    path.write_bytes((tmp_path / "scenes" / scene_id / "scene.base.json").read_bytes())
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    await client.get("/api/health")
    repaired = json.loads(path.read_text())
    assert repaired["revision"] == 2 and next(o for o in repaired["objects"] if o["id"] == "obj-sofa")["transform"]["scale"] == 2.0


async def test_editing_needs_the_token_when_one_is_set(aiohttp_client, tmp_path: Path) -> None:
    scene_id = make_scene(tmp_path)
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path, edit_token="t0k")))
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", json={"base_revision": 1, "visible": False})
    assert r.status == 401
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", json={"base_revision": 1, "visible": False},
                           headers={"Authorization": "Bearer t0k"})
    assert r.status == 200


async def test_the_api_snaps_clamps_rebuilds_the_shadow_and_undoes_to_identical_files(aiohttp_client, tmp_path: Path) -> None:
    from test_compose import FLOOR_Y, make_room, room_points

    from strata.ops.planes import PlaneFitConfig, fit_planes

    store = Store(tmp_path / "strata.sqlite3")
    scene_id, job_id = store.create_scene_and_job("a box in a room", 1, {"backend": "procedural"})
    store.update_job(job_id, status="done")
    store.set_scene_status(scene_id, "ready")
    store.close()
    folder = tmp_path / "scenes" / scene_id
    base = make_room(folder, fit_planes(room_points(), PlaneFitConfig(distance=0.02)))
    files_before = {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*.spz")}
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-box",
                           json={"base_revision": 1, "transform": {"translation": [1.0, FLOOR_Y + 0.3, -0.5]}})
    assert r.status == 200, await r.text()
    body = await r.json()
    assert body["snapped"]["translation"] == pytest.approx([1.0, FLOOR_Y, -0.5], abs=0.01) and body["clamped"] is None
    assert body["results"][0]["support"] is not None
    shadow = body["scene"]["objects"][0]["shadow"]["file"]
    assert shadow != base["objects"][0]["shadow"]["file"] and (folder / shadow).is_file()
    r = await client.patch(f"/api/scenes/{scene_id}/objects/obj-box",
                           json={"base_revision": 2, "transform": {"translation": [9.0, FLOOR_Y, -0.5]}})
    body = await r.json()
    assert "wall" in body["clamped"] and body["snapped"]["translation"][0] < 3.0
    for revision in (3, 4):
        r = await client.post(f"/api/scenes/{scene_id}/undo", json={"base_revision": revision})
        assert r.status == 200
    restored = json.loads((folder / "scene.json").read_text())
    assert {**restored, "revision": 1} == base
    for name in [restored["objects"][0]["file"], restored["objects"][0]["shadow"]["file"], restored["layers"][0]["file"]]:
        assert (folder / name).read_bytes() == files_before[Path(name)]
