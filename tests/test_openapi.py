"""The OpenAPI document and the app agree: same routes and methods, and real responses fit its schemas."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jsonschema

from strata.api.app import create_app
from strata.api.config import ServerConfig

SPEC = json.loads((Path(__file__).resolve().parent.parent / "server" / "strata" / "api" / "openapi.json").read_text())


def schema(name: str) -> dict:
    return {"$ref": f"#/components/schemas/{name}", "components": SPEC["components"]}


def check(instance, name: str) -> None:
    jsonschema.Draft202012Validator(schema(name)).validate(instance)


def test_routes_match_the_document(tmp_path: Path) -> None:
    app = create_app(ServerConfig(data_dir=tmp_path))
    routes = set()
    for route in app.router.routes():
        path = re.sub(r"\{(\w+)(:[^}]*)?\}", r"{\1}", route.resource.canonical)
        if route.method != "HEAD" and (path.startswith("/api/") or path.startswith("/scenes/")):
            routes.add((path, route.method.lower()))
    documented = {(p, m) for p, ops in SPEC["paths"].items() for m in ops if m != "parameters"}
    assert routes == documented


async def test_responses_fit_their_schemas(aiohttp_client, tmp_path: Path) -> None:
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    check(await (await client.get("/api/health")).json(), "Health")
    check(await (await client.get("/api/backends")).json(), "Backends")
    created = await (await client.post("/api/scenes", json={"prompt": "a desert", "width": 64})).json()
    check(created, "Created")
    check(await (await client.get(f"/api/jobs/{created['job_id']}")).json(), "Job")
    async for _ in (await client.get(f"/api/jobs/{created['job_id']}/events")).content:
        pass
    check(await (await client.get(f"/api/scenes/{created['scene_id']}")).json(), "Scene")
    check(await (await client.get("/api/scenes")).json(), "ScenePage")
    check(await (await client.post("/api/scenes", json={"seed": -5})).json(), "Error")
    jsonschema.Draft202012Validator(schema("CreateScene")).validate({"prompt": "x", "seed": 1, "width": 64, "backend": "procedural"})


async def test_edit_responses_fit_their_schemas(aiohttp_client, tmp_path: Path) -> None:
    from test_editing import make_scene

    scene_id = make_scene(tmp_path)
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    body = {"base_revision": 1, "transform": {"translation": [0, -1.6, -2.5], "scale": 1.5}}
    jsonschema.Draft202012Validator(schema("ObjectEdit")).validate(body)
    check(await (await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", json=body)).json(), "Edited")
    check(await (await client.post(f"/api/scenes/{scene_id}/undo", json={"base_revision": 2})).json(), "Edited")
    check(await (await client.patch(f"/api/scenes/{scene_id}/objects/obj-sofa", json=body)).json(), "Error")


async def test_interpret_answers_before_any_job(aiohttp_client, tmp_path: Path) -> None:
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path)))
    jsonschema.Draft202012Validator(schema("Interpret")).validate({"prompt": "a patio", "seed": 2})
    answer = await (await client.post("/api/interpret", json={"prompt": "a sunny patio with two chairs", "seed": 2})).json()
    check(answer, "Interpreted")
    i = answer["interpretation"]
    assert i["scene_type"] == "terrace" and {"kind": "chair", "count": 2, "words": "chairs"} in i["objects"]
    assert any(m["word"] == "patio" and m["source"] == "wordnet" for m in i["mapped"]) and i["added"] == [{"kind": "house", "count": 1}]
    bad = await client.post("/api/interpret", json={"prompt": 5})
    assert bad.status == 400 and (await bad.json())["error"]["field"] == "prompt"
    check(await (await client.post("/api/interpret", json={"prompt": "x", "colour": 1})).json(), "Error")
    assert not (tmp_path / "scenes").exists() or not any((tmp_path / "scenes").iterdir()), "no scene is made"
