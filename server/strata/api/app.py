"""``create_app(config)``: the aiohttp application.

The built viewer at ``/``; scene files at ``/scenes/{scene_id}/{file}``; the JSON API under
``/api/`` (scenes, jobs with Server-Sent Events, backends, health). The SQLite store and the job runner
are owned by ``cleanup_ctx``; every error leaves as {"error": {code, message, field}}.
Editing, undo and export arrive with their stages.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

from aiohttp import web

from .. import __version__
from . import handlers
from .config import ServerConfig
from .editing import reconcile
from .errors import ApiError, error_middleware
from .jobs import GenerateSpec, JobRunner
from .keys import CONFIG, EDIT_LOCKS, RUNNER, SCENE_EVENTS, STORE
from .scene_events import SceneEvents, close_streams, scene_events
from .store import Store

log = logging.getLogger("strata.api")
_SCENE_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
_FILE = re.compile(r"^([a-z0-9][a-z0-9_-]{0,63}/){0,2}[a-z0-9][a-z0-9_.-]{0,95}\.(spz|ply|splat|json|png)$")
_CONTENT_TYPES = {".json": "application/json", ".png": "image/png"}


async def health(request: web.Request) -> web.Response:
    return web.json_response({"status": "ok", "version": __version__})


async def scene_file(request: web.Request) -> web.FileResponse:
    config = request.app[CONFIG]
    scene_id, name = request.match_info["scene_id"], request.match_info["file"]
    if not _SCENE_ID.match(scene_id):
        raise ApiError(400, "bad_id", "scene id has invalid characters", "scene_id")
    if not _FILE.match(name) or ".." in name:
        raise ApiError(400, "bad_file", "file name is not a bundle file", "file")
    root = (config.data_dir / "scenes" / scene_id).resolve()
    path = (root / name).resolve()
    if root not in path.parents or not path.is_file():
        raise ApiError(404, "not_found", f"no file '{name}' in scene '{scene_id}'", "file")
    # SPZ payloads are gzip streams sent as they are (no Content-Encoding: the viewer inflates them);
    # revisions rewrite files in place, so caches revalidate (ETag / If-None-Match, answered by FileResponse)
    headers = {"Content-Type": _CONTENT_TYPES.get(path.suffix, "application/octet-stream"), "Cache-Control": "no-cache"}
    return web.FileResponse(path, headers=headers)


async def _store_and_runner(app: web.Application):
    config = app[CONFIG]
    store = Store(config.data_dir / "strata.sqlite3")
    repaired = reconcile(store, config.data_dir)
    if repaired:
        log.warning("rebuilt scene.json of %d scene(s) from the edit log", len(repaired))
    args = (store, config.data_dir, config.workers, config.max_queue, config.job_time_limit_s)
    if config.runner == "ray":
        from .ray_runner import RayJobRunner
        runner: JobRunner = RayJobRunner(*args, config.ray)
    else:
        runner = JobRunner(*args)
    runner.on_scene_change = app[SCENE_EVENTS].notify  # a finished job wrote the scene's bundle
    app[STORE], app[RUNNER] = store, runner
    runner.start()
    interrupted = store.interrupted_jobs()  # a crash left them unfinished: each resumes from its last completed stage
    for job, scene in interrupted:
        runner.resume(spec_for(config, job, scene))
    if interrupted:
        log.warning("resuming %d interrupted job(s)", len(interrupted))
    yield
    await runner.stop()
    store.close()


def spec_for(config: ServerConfig, job, scene: dict) -> GenerateSpec:
    """A stored job's spec, as the request that created it built it (the scene row keeps what it asked)."""
    settings = scene["settings"]
    backend = settings.get("backend", "procedural")
    return GenerateSpec(job.id, job.scene_id, scene["prompt"], scene["seed"], int(settings.get("width", 2048)), backend,
                        str(config.data_dir / "scenes" / job.scene_id), models=config.models, depth=config.depth)


def create_app(config: ServerConfig) -> web.Application:
    config.validate()
    app = web.Application(client_max_size=handlers.MAX_UPLOAD_BYTES + 1024**2, middlewares=[error_middleware])
    app[CONFIG] = config
    app[EDIT_LOCKS] = {}
    app[SCENE_EVENTS] = SceneEvents()
    app.on_shutdown.append(close_streams)
    app.cleanup_ctx.append(_store_and_runner)
    app.router.add_get("/api/health", health)
    app.router.add_get("/api/backends", handlers.list_backends)
    app.router.add_post("/api/interpret", handlers.interpret_prompt)
    app.router.add_post("/api/scenes", handlers.create_scene)
    app.router.add_get("/api/scenes", handlers.list_scenes)
    app.router.add_get("/api/scenes/{scene_id}", handlers.get_scene)
    app.router.add_delete("/api/scenes/{scene_id}", handlers.delete_scene)
    app.router.add_get("/api/scenes/{scene_id}/export", handlers.export_scene)
    app.router.add_get("/api/scenes/{scene_id}/events", scene_events)
    app.router.add_patch("/api/scenes/{scene_id}/objects/{object_id}", handlers.patch_object)
    app.router.add_post("/api/scenes/{scene_id}/edits", handlers.post_edits)
    app.router.add_post("/api/scenes/{scene_id}/undo", handlers.post_undo)
    app.router.add_get("/api/jobs/{job_id}", handlers.get_job)
    app.router.add_delete("/api/jobs/{job_id}", handlers.cancel_job)
    app.router.add_get("/api/jobs/{job_id}/events", handlers.job_events)
    app.router.add_get("/scenes/{scene_id}/{file:.+}", scene_file)
    if config.web_dist is not None:
        dist = Path(config.web_dist)
        if not (dist / "index.html").is_file():
            raise FileNotFoundError(f"viewer not built: {dist / 'index.html'} is missing (run `make build`)")

        async def index(request: web.Request) -> web.FileResponse:
            return web.FileResponse(dist / "index.html")

        app.router.add_get("/", index)
        app.router.add_get("/scenes/{scene_id}", index)  # a scene is a URL: the viewer reads the id from it
        app.router.add_static("/assets", dist / "assets")
    return app
