"""Edits: validate against the current manifest, append to the log with optimistic concurrency
(a stale base revision is a 409), recompose the new revision (``strata.pipeline.compose``: objects
snapped to their support planes and kept out of walls, contact shadows rebuilt where they now stand)
and write its files (the moved objects' shadow files, then scene.json).

SQLite is the source of truth; scene.json is derived from scene.base.json + the active edits,
so a crash between the commit and the file write is repaired at start-up (``reconcile``).
A response carries, per edit, the transform the object was placed at and why it differs from
the request (``results``; a single-object PATCH also has them as ``snapped`` / ``clamped``).
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from aiohttp import web

from ..bundle.errors import BundleFormatError
from ..bundle.manifest import read_manifest
from ..bundle.atomic import write_bytes_atomic
from ..pipeline.compose import EditError, compose, edit_from_json, parse_edit, rebake_shadows, write_revision
from .errors import ApiError
from .keys import CONFIG, EDIT_LOCKS, SCENE_EVENTS, STORE
from .store import Store

BASE = "scene.base.json"
MANIFEST = "scene.json"


def _folder(request: web.Request, scene_id: str) -> Path:
    return request.app[CONFIG].data_dir / "scenes" / scene_id


def base_manifest(folder: Path) -> dict:
    """The manifest the pipeline wrote (kept aside at the first edit)."""
    base = folder / BASE
    if not base.exists():
        if not (folder / MANIFEST).exists():
            raise ApiError(409, "no_bundle", "this scene has no 3D bundle to edit yet (only its panorama)", "scene_id")
        write_bytes_atomic(base, (folder / MANIFEST).read_bytes())
    try:
        return read_manifest(base)
    except BundleFormatError as exc:
        raise ApiError(500, "bad_bundle", f"the stored scene is unreadable: {exc}", exc.field) from None


def current_revision(store: Store, scene_id: str, base: dict) -> int:
    revision = store.scene(scene_id)["revision"]
    if revision == 0:  # first edit of a generated scene: adopt the pipeline's revision
        store.set_revision(scene_id, base["revision"])
        revision = base["revision"]
    return revision


def recompose(folder: Path, base: dict, edits: list, revision: int):
    """Compose the revision and write its files (blocking: shadow baking and fsync; run off the loop)."""
    composition = compose(base, edits, revision)
    writes = rebake_shadows(composition.manifest, folder, base=base)
    write_revision(folder, composition.manifest, writes, MANIFEST)
    return composition


def rebuild(folder: Path, store: Store, scene_id: str, revision: int) -> dict:
    base = read_manifest(folder / BASE)
    return recompose(folder, base, [edit_from_json(e) for e in store.active_edits(scene_id)], revision).manifest


def scene_lock(request: web.Request, scene_id: str) -> asyncio.Lock:
    """Edits of one scene are serialised (commit, then the file write); other requests go on meanwhile."""
    return request.app[EDIT_LOCKS].setdefault(scene_id, asyncio.Lock())


def reconcile(store: Store, data_dir: Path) -> list[str]:
    """At start-up: every edited scene's scene.json matches the revision the database reports saved."""
    fixed = []
    for scene_id, revision in store.edited_scenes():
        folder = data_dir / "scenes" / scene_id
        try:
            on_disk = json.loads((folder / MANIFEST).read_text())["revision"]
        except (OSError, ValueError, KeyError):
            on_disk = None
        if on_disk != revision and (folder / BASE).exists():
            rebuild(folder, store, scene_id, revision)
            fixed.append(scene_id)
    return fixed


def _check_revision(request: web.Request, scene_id: str, body: dict) -> tuple[dict, int, bool]:
    """-> (base manifest, current revision, whether the client's base_revision is stale)."""
    store = request.app[STORE]
    if store.scene(scene_id) is None:
        raise ApiError(404, "not_found", f"no scene '{scene_id}'", "scene_id")
    base_revision = body.get("base_revision")
    if isinstance(base_revision, bool) or not isinstance(base_revision, int):
        raise ApiError(400, "bad_field", "base_revision (the revision the edit was made on) must be an integer", "base_revision")
    base = base_manifest(_folder(request, scene_id))
    current = current_revision(store, scene_id, base)
    return base, current, base_revision != current


def _conflict(current: int) -> web.Response:
    return web.json_response({"error": {"code": "stale_revision", "field": "base_revision",
                                        "message": f"the scene is at revision {current}; reload it and edit again"},
                              "revision": current}, status=409)


async def apply_edits(request: web.Request, scene_id: str, body: dict, raw_edits: list) -> web.Response:
    async with scene_lock(request, scene_id):
        return await _apply_edits(request, scene_id, body, raw_edits)


async def _apply_edits(request: web.Request, scene_id: str, body: dict, raw_edits: list) -> web.Response:
    """Check and commit on the loop (SQLite), then validate + write scene.json off the loop (fsync)."""
    store = request.app[STORE]
    folder = _folder(request, scene_id)
    base, current, stale = _check_revision(request, scene_id, body)
    if stale:
        return _conflict(current)
    active = [edit_from_json(e) for e in store.active_edits(scene_id)]
    manifest_now = compose(base, active, current).manifest
    parsed = []
    for i, raw in enumerate(raw_edits):
        try:
            parsed.append(parse_edit(raw, manifest_now))
        except EditError as exc:
            prefix = f"edits[{i}]." if len(raw_edits) > 1 or "edits" in body else ""
            raise ApiError(400, "bad_edit", str(exc), prefix + exc.field) from None
    revision = store.commit_edits(scene_id, current, [e.to_json() for e in parsed])
    if revision < 0:
        return _conflict(store.scene(scene_id)["revision"])
    composition = await asyncio.to_thread(recompose, folder, base, active + parsed, revision)
    request.app[SCENE_EVENTS].notify(scene_id)  # scene.json holds the revision: push it to the other windows
    results = [r.to_json() for r in composition.results[len(active):]]
    body_out = {"scene_id": scene_id, "revision": revision, "scene": composition.manifest, "results": results}
    if len(parsed) == 1 and parsed[0].target == "object" and "edits" not in body:
        body_out.update(snapped=results[0]["transform"], clamped=results[0]["clamped"])
    return web.json_response(body_out)


async def undo(request: web.Request, scene_id: str, body: dict) -> web.Response:
    async with scene_lock(request, scene_id):
        return await _undo(request, scene_id, body)


async def _undo(request: web.Request, scene_id: str, body: dict) -> web.Response:
    store = request.app[STORE]
    folder = _folder(request, scene_id)
    base, current, stale = _check_revision(request, scene_id, body)
    if stale:
        return _conflict(current)
    revision = store.undo_last(scene_id, current)
    if revision is None:
        raise ApiError(409, "nothing_to_undo", "there is no edit to undo", "base_revision")
    if revision < 0:
        return _conflict(store.scene(scene_id)["revision"])
    composition = await asyncio.to_thread(recompose, folder, base, [edit_from_json(e) for e in store.active_edits(scene_id)], revision)
    request.app[SCENE_EVENTS].notify(scene_id)
    return web.json_response({"scene_id": scene_id, "revision": revision, "scene": composition.manifest})
