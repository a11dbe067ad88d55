"""Revisions pushed: ``GET /api/scenes/{scene_id}/events``, Server-Sent Events, one per new revision.

Every writer of a scene's scene.json (an edit, an undo, the generation job that wrote the first bundle)
calls ``SceneEvents.notify`` once the file is written; deleting a scene notifies too. A stream sends
``revision`` events (id = the revision, data = {scene_id, revision, status, scene: scene.json}) whenever
scene.json holds a revision newer than the last one sent. It starts with the current revision, or, on a
reconnect with ``Last-Event-ID: N``, with the current revision only if it is newer than N: revisions are
whole states, so the newest replays everything missed (the ones in between are superseded). A deleted
scene gets a ``deleted`` event and the stream ends; a server shutting down ends every stream.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from aiohttp import web

from .errors import ApiError

HEARTBEAT_S = 15.0


class SceneEvents:
    """Per scene, an event set (and replaced) at each change: every waiting stream wakes and looks again."""

    def __init__(self) -> None:
        self._changed: dict[str, asyncio.Event] = {}
        self.closed = False

    def waiter(self, scene_id: str) -> asyncio.Event:
        return self._changed.setdefault(scene_id, asyncio.Event())

    def notify(self, scene_id: str) -> None:
        event = self._changed.pop(scene_id, None)
        if event is not None:
            event.set()

    def close(self) -> None:
        """Shutdown: wake every stream so it ends (aiohttp would otherwise wait for them)."""
        self.closed = True
        for scene_id in list(self._changed):
            self.notify(scene_id)


async def close_streams(app: web.Application) -> None:  # on_shutdown
    from .keys import SCENE_EVENTS

    app[SCENE_EVENTS].close()


def _current(folder: Path) -> dict | None:
    """scene.json as written (atomically, so whole), or None while the scene has none."""
    try:
        manifest = json.loads((folder / "scene.json").read_bytes())
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return None  # unreadable now: the next change looks again
    return manifest if isinstance(manifest, dict) and isinstance(manifest.get("revision"), int) else None


def _last_event_id(request: web.Request) -> int:
    raw = request.headers.get("Last-Event-ID", request.query.get("last_event_id"))
    if raw is None:
        return -1
    try:
        value = int(raw)
    except ValueError:
        value = -1
    if value < 0 or value > 2**53:
        raise ApiError(400, "bad_header", "Last-Event-ID must be a revision (an integer >= 0)", "Last-Event-ID")
    return value


async def scene_events(request: web.Request) -> web.StreamResponse:
    from .handlers import _id
    from .keys import CONFIG, SCENE_EVENTS, STORE

    scene_id = _id(request, "scene_id")
    store, events = request.app[STORE], request.app[SCENE_EVENTS]
    if store.scene(scene_id) is None:
        raise ApiError(404, "not_found", f"no scene '{scene_id}'", "scene_id")
    last = _last_event_id(request)
    folder = request.app[CONFIG].data_dir / "scenes" / scene_id
    response = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache",
                                           "X-Accel-Buffering": "no"})
    await response.prepare(request)
    try:
        await _stream(response, store, events, scene_id, folder, last)
    except ConnectionResetError:  # the viewer went away
        pass
    return response


async def _stream(response: web.StreamResponse, store, events: SceneEvents, scene_id: str, folder: Path, last: int) -> None:
    await response.write(b"retry: 2000\n\n")  # the browser reconnects after 2 s (with Last-Event-ID)
    while not events.closed:
        waiter = events.waiter(scene_id)  # before looking: a change while we look wakes the next wait
        scene = store.scene(scene_id)
        if scene is None:
            await response.write(f"event: deleted\ndata: {json.dumps({'scene_id': scene_id})}\n\n".encode())
            break
        manifest = await asyncio.to_thread(_current, folder)
        if manifest is not None and manifest["revision"] > last:
            last = manifest["revision"]
            payload = {"scene_id": scene_id, "revision": last, "status": scene["status"], "scene": manifest}
            await response.write(f"id: {last}\nevent: revision\ndata: {json.dumps(payload)}\n\n".encode())
        try:
            await asyncio.wait_for(waiter.wait(), HEARTBEAT_S)
        except asyncio.TimeoutError:
            await response.write(b": keep-alive\n\n")
    await response.write_eof()
