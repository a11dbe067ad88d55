"""``create_app(config)``: the aiohttp application.

What exists so far: the built viewer at ``/``, scene bundle files at
``/scenes/{scene_id}/{file}`` and ``/api/health``. Jobs, SQLite and edits come
with the server issue.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from aiohttp import web

from .. import __version__
from .config import ServerConfig
from .keys import CONFIG

_SCENE_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
_FILE = re.compile(r"^([a-z0-9][a-z0-9_-]{0,63}/){0,2}[a-z0-9][a-z0-9_.-]{0,95}\.(spz|ply|splat|json|png)$")
_CONTENT_TYPES = {".json": "application/json", ".png": "image/png"}


def _error(status: type[web.HTTPException], code: str, message: str, field: str | None = None) -> web.HTTPException:
    return status(text=json.dumps({"error": {"code": code, "message": message, "field": field}}),
                  content_type="application/json")


async def health(request: web.Request) -> web.Response:
    return web.json_response({"status": "ok", "version": __version__})


async def scene_file(request: web.Request) -> web.FileResponse:
    config = request.app[CONFIG]
    scene_id, name = request.match_info["scene_id"], request.match_info["file"]
    if not _SCENE_ID.match(scene_id):
        raise _error(web.HTTPBadRequest, "bad_id", "scene id has invalid characters", "scene_id")
    if not _FILE.match(name) or ".." in name:
        raise _error(web.HTTPBadRequest, "bad_file", "file name is not a bundle file", "file")
    root = (config.data_dir / "scenes" / scene_id).resolve()
    path = (root / name).resolve()
    if root not in path.parents or not path.is_file():
        raise _error(web.HTTPNotFound, "not_found", f"no file '{name}' in scene '{scene_id}'", "file")
    headers = {"Content-Type": _CONTENT_TYPES.get(path.suffix, "application/octet-stream")}
    return web.FileResponse(path, headers=headers)


def create_app(config: ServerConfig) -> web.Application:
    app = web.Application(client_max_size=1024**2)
    app[CONFIG] = config
    app.router.add_get("/api/health", health)
    app.router.add_get("/scenes/{scene_id}/{file:.+}", scene_file)
    if config.web_dist is not None:
        dist = Path(config.web_dist)
        if not (dist / "index.html").is_file():
            raise FileNotFoundError(f"viewer not built: {dist / 'index.html'} is missing (run `make build`)")

        async def index(request: web.Request) -> web.FileResponse:
            return web.FileResponse(dist / "index.html")

        app.router.add_get("/", index)
        app.router.add_static("/assets", dist / "assets")
    return app
