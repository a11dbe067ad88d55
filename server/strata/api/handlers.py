"""Thin handlers: validate the request, call the store / runner, shape the JSON."""

from __future__ import annotations

import asyncio
import hmac
import io
import json
import re
import shutil
from dataclasses import dataclass

import numpy as np
from aiohttp import web

from ..pipeline.panorama import BACKENDS, LEARNED_BACKENDS, MAX_PROMPT
from .errors import ApiError
from .jobs import GenerateSpec, QueueFull
from .keys import CONFIG, RUNNER, SCENE_EVENTS, STORE
from .store import FINAL_STATES

ID = re.compile(r"^[a-z]-[0-9a-f]{12}$")
CREATE_FIELDS = {"prompt", "seed", "width", "backend"}
MAX_JSON_BYTES = 64 * 1024
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
UPLOAD_WIDTHS = (256, 8192)
HEARTBEAT_S = 15.0
# how the home page names the panorama backends (an id missing here is shown by its id)
BACKEND_LABELS = {"procedural": ("Procedural rooms and landscapes (built in)", True)}


def _require_token(request: web.Request) -> None:
    token = request.app[CONFIG].edit_token
    if token is None:
        return
    given = request.headers.get("Authorization", "")
    if not hmac.compare_digest(given.encode(), f"Bearer {token}".encode()):
        raise ApiError(401, "unauthorized", "editing and deleting need 'Authorization: Bearer <token>'", "Authorization")


def _id(request: web.Request, name: str) -> str:
    value = request.match_info[name]
    if not ID.match(value):
        raise ApiError(400, "bad_id", f"'{value[:40]}' is not a {name.replace('_', ' ')}", name)
    return value


async def _json_body(request: web.Request) -> dict:
    """A JSON object of at most MAX_JSON_BYTES, or a 4xx naming the body."""
    if (request.content_length or 0) > MAX_JSON_BYTES:
        raise ApiError(413, "too_large", f"a JSON body is at most {MAX_JSON_BYTES} bytes", "body")
    if request.content_type != "application/json":
        raise ApiError(415, "unsupported_media_type", "send the body as application/json", "body")
    return json_object(await request.read())


def json_object(data: bytes) -> dict:
    """A request body's bytes -> the JSON object it holds (no NaN / Infinity), or a 400 naming the body."""
    try:
        body = json.loads(data.decode("utf-8"), parse_constant=_no_constant)
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ApiError(400, "bad_json", f"the body is not valid JSON ({exc})", "body") from None
    if not isinstance(body, dict):
        raise ApiError(400, "bad_json", "the body must be a JSON object", "body")
    return body


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _int(body: dict, name: str, default: int, lo: int, hi: int) -> int:
    value = body.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ApiError(400, "bad_field", f"{name} must be an integer", name)
    if not lo <= value <= hi:
        raise ApiError(400, "bad_field", f"{name} must be within {lo}..{hi}", name)
    return value


def prompt_fields(body: dict, known: set[str]) -> tuple[str, int]:
    """The fields a prompt request may carry (``known``), its prompt and its seed, or a 400 naming the field."""
    unknown = sorted(set(body) - known)
    if unknown:
        raise ApiError(400, "unknown_field", f"unknown field '{unknown[0]}' (known: {', '.join(sorted(known))})", unknown[0])
    prompt = body.get("prompt", "")
    if not isinstance(prompt, str):
        raise ApiError(400, "bad_field", "prompt must be a string", "prompt")
    if len(prompt) > MAX_PROMPT:
        raise ApiError(400, "bad_field", f"prompt is {len(prompt)} characters; at most {MAX_PROMPT}", "prompt")
    return prompt, _int(body, "seed", 0, 0, 2**32 - 1)


async def create_scene(request: web.Request) -> web.Response:
    if request.content_type == "multipart/form-data":
        return await upload_panorama(request)
    body = await _json_body(request)
    prompt, seed = prompt_fields(body, CREATE_FIELDS)
    width = _int(body, "width", 2048, 64, request.app[CONFIG].max_width)
    if width % 2:
        raise ApiError(400, "bad_field", "width must be even (the panorama is 2:1)", "width")
    backend = body.get("backend", "procedural")
    if backend not in BACKENDS:
        models = request.app[CONFIG].models
        missing = await asyncio.to_thread(_learned_missing, backend, models) if backend in LEARNED_BACKENDS else None
        if missing is None:
            raise ApiError(400, "bad_field", f"unknown backend '{backend}' (available: {', '.join(BACKENDS + LEARNED_BACKENDS)})", "backend")
        if missing:
            raise ApiError(400, "backend_unavailable", f"backend '{backend}' cannot run on this server: {'; '.join(missing)}", "backend")
    store, runner = request.app[STORE], request.app[RUNNER]
    if runner.queue.full():
        raise ApiError(503, "queue_full", "too many scenes are being generated; try again in a minute")
    settings = {"backend": backend, "seed": seed, "width": width}
    scene_id, job_id = store.create_scene_and_job(prompt, seed, settings)
    folder = request.app[CONFIG].data_dir / "scenes" / scene_id
    try:
        runner.submit(GenerateSpec(job_id, scene_id, prompt, seed, width, backend, str(folder), models=request.app[CONFIG].models,
                                   depth=request.app[CONFIG].depth))
    except QueueFull:
        store.delete_scene(scene_id)
        raise ApiError(503, "queue_full", "too many scenes are being generated; try again in a minute") from None
    return web.json_response({"job_id": job_id, "scene_id": scene_id}, status=202,
                             headers={"Location": f"/api/jobs/{job_id}"})


INTERPRET_FIELDS = {"prompt", "seed"}


async def interpret_prompt(request: web.Request) -> web.Response:
    """What the offline generator reads in a prompt (scene type, objects with counts, words mapped or
    ignored, what it adds) and builds for this seed -- before any job, in milliseconds."""
    prompt, seed = prompt_fields(await _json_body(request), INTERPRET_FIELDS)
    return web.json_response({"prompt": prompt, "seed": seed, "interpretation": await asyncio.to_thread(_interpret, prompt, seed)})


def _interpret(prompt: str, seed: int) -> dict:
    from ..backends.procedural.layout import build_scene as describe

    return describe(prompt, seed).interpretation


def _learned_missing(backend: str, models: dict | None) -> list[str]:
    """What stops a learned panorama backend from running with this server's models file; [] = runnable."""
    from ..backends.diffusion.availability import diffusion_missing
    from ..pipeline.models_config import panorama_fields

    if not models or "panorama" not in models:
        return diffusion_missing(None)
    return diffusion_missing(panorama_fields(backend, models)["diffusion"])


async def list_backends(request: web.Request) -> web.Response:
    """What a New scene form can offer: the panorama backends this server runs, the learned ones it
    cannot run here and why (weights, libraries, CUDA), and the limits an uploaded panorama must meet."""
    from ..backends.diffusion.availability import LABELS, cuda_available
    from ..ops.panorama_input import InputConfig

    panorama = [{"id": b, "label": BACKEND_LABELS.get(b, (b, False))[0], "offline": BACKEND_LABELS.get(b, (b, False))[1]}
                for b in BACKENDS]
    unavailable = []
    for backend in LEARNED_BACKENDS:  # runnable with the weights `strata serve --models FILE` names
        missing = await asyncio.to_thread(_learned_missing, backend, request.app[CONFIG].models)
        if missing:
            unavailable.append({"id": backend, "label": LABELS[backend], "missing": missing})
        else:
            panorama.append({"id": backend, "label": LABELS[backend], "offline": False})
    upload = {"formats": ["image/png", "image/jpeg"], "aspect": 2, "aspect_tolerance": InputConfig().aspect_tolerance,
              "min_width": UPLOAD_WIDTHS[0], "max_width": UPLOAD_WIDTHS[1], "max_bytes": MAX_UPLOAD_BYTES}
    config = request.app[CONFIG]
    depth = config.depth or ("transformers" if config.models and "depth" in config.models else "geometric")
    return web.json_response({"panorama": panorama, "default": BACKENDS[0], "upload": upload, "unavailable": unavailable,
                              "depth": depth,
                              "cuda": await asyncio.to_thread(cuda_available)})


async def list_scenes(request: web.Request) -> web.Response:
    try:
        limit = int(request.query.get("limit", "20"))
        offset = int(request.query.get("offset", "0"))
    except ValueError:
        raise ApiError(400, "bad_query", "limit and offset must be integers", "limit") from None
    if not 1 <= limit <= 100 or offset < 0:
        raise ApiError(400, "bad_query", "limit must be 1..100 and offset >= 0", "limit" if not 1 <= limit <= 100 else "offset")
    scenes, total = request.app[STORE].scenes(limit, offset)
    return web.json_response({"scenes": [_with_files(request, s) for s in scenes], "total": total, "limit": limit, "offset": offset})


def _with_files(request: web.Request, scene: dict) -> dict:
    folder = request.app[CONFIG].data_dir / "scenes" / scene["scene_id"]
    if scene["status"] == "ready" and (folder / "panorama.png").exists():
        scene["panorama"] = f"/scenes/{scene['scene_id']}/panorama.png"
    return scene


async def get_scene(request: web.Request) -> web.Response:
    scene_id = _id(request, "scene_id")
    scene = request.app[STORE].scene(scene_id)
    if scene is None:
        raise ApiError(404, "not_found", f"no scene '{scene_id}'", "scene_id")
    return web.json_response(_with_files(request, scene))


async def delete_scene(request: web.Request) -> web.Response:
    _require_token(request)
    scene_id = _id(request, "scene_id")
    store = request.app[STORE]
    if store.scene(scene_id) is None:
        raise ApiError(404, "not_found", f"no scene '{scene_id}'", "scene_id")
    for job_id in store.job_ids_of(scene_id):
        request.app[RUNNER].cancel(job_id)
    store.delete_scene(scene_id)
    await asyncio.to_thread(shutil.rmtree, request.app[CONFIG].data_dir / "scenes" / scene_id, True)
    request.app[SCENE_EVENTS].notify(scene_id)  # its open event streams say so and end
    return web.Response(status=204)


def _job(request: web.Request):
    job_id = _id(request, "job_id")
    job = request.app[STORE].job(job_id)
    if job is None:
        raise ApiError(404, "not_found", f"no job '{job_id}'", "job_id")
    return job


async def get_job(request: web.Request) -> web.Response:
    return web.json_response(_job(request).public())


async def cancel_job(request: web.Request) -> web.Response:
    _require_token(request)
    job = _job(request)
    if not request.app[RUNNER].cancel(job.id):
        raise ApiError(409, "finished", f"job '{job.id}' already ended as {job.status}", "job_id")
    return web.json_response(request.app[STORE].job(job.id).public(), status=202)


async def job_events(request: web.Request) -> web.StreamResponse:
    """Server-Sent Events: every event after Last-Event-ID (or all), live ones as they come, until the job ends."""
    job = _job(request)
    try:
        last = int(request.headers.get("Last-Event-ID", request.query.get("last_event_id", "0")))
    except ValueError:
        raise ApiError(400, "bad_header", "Last-Event-ID must be an integer", "Last-Event-ID") from None
    store, runner = request.app[STORE], request.app[RUNNER]
    response = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache",
                                           "X-Accel-Buffering": "no"})
    await response.prepare(request)
    while True:
        waiter = runner.waiter(job.id)
        for seq, payload in store.events_after(job.id, last):
            await response.write(f"id: {seq}\nevent: {payload['type']}\ndata: {json.dumps(payload)}\n\n".encode())
            last = seq
            if payload["type"] in FINAL_STATES:
                await response.write_eof()
                return response
        try:
            await asyncio.wait_for(waiter.wait(), HEARTBEAT_S)
        except asyncio.TimeoutError:
            await response.write(b": keep-alive\n\n")


async def upload_panorama(request: web.Request) -> web.Response:
    """multipart/form-data with an ``image`` part (PNG or JPEG, 2:1 or within 2 % of it) and an optional
    ``prompt`` part; the panorama is normalised (strata.ops.panorama_input) before the job starts."""
    reader = await request.multipart()
    image: bytes | None = None
    prompt = ""
    while (part := await reader.next()) is not None:
        if part.name == "image":
            chunks, size = [], 0
            while chunk := await part.read_chunk(1 << 20):
                size += len(chunk)
                if size > MAX_UPLOAD_BYTES:
                    raise ApiError(413, "too_large", f"the image is larger than {MAX_UPLOAD_BYTES // 2**20} MiB", "image")
                chunks.append(chunk)
            image = b"".join(chunks)
        elif part.name == "prompt":
            prompt = (await part.text())[: MAX_PROMPT + 1]
            if len(prompt) > MAX_PROMPT:
                raise ApiError(400, "bad_field", f"prompt is longer than {MAX_PROMPT} characters", "prompt")
        else:
            raise ApiError(400, "unknown_field", f"unknown form field '{str(part.name)[:40]}' (known: image, prompt)", str(part.name)[:40])
    if image is None:
        raise ApiError(400, "missing_field", "the form needs an 'image' file", "image")
    upload = await asyncio.to_thread(_validated_panorama, image)
    store, runner = request.app[STORE], request.app[RUNNER]
    width = int(upload.rgb.shape[1])
    settings = {"backend": "upload", "width": width}
    scene_id, job_id = store.create_scene_and_job(prompt, 0, settings)
    folder = request.app[CONFIG].data_dir / "scenes" / scene_id
    await asyncio.to_thread(_store_upload, folder, upload, prompt)
    try:
        runner.submit_import(GenerateSpec(job_id, scene_id, prompt, 0, width, "upload", str(folder),
                                          models=request.app[CONFIG].models, depth=request.app[CONFIG].depth))
    except QueueFull:
        store.delete_scene(scene_id)
        await asyncio.to_thread(shutil.rmtree, folder, True)
        raise ApiError(503, "queue_full", "too many scenes are being processed; try again in a minute") from None
    return web.json_response({"job_id": job_id, "scene_id": scene_id}, status=202, headers={"Location": f"/api/jobs/{job_id}"})


@dataclass(frozen=True)
class _Upload:
    rgb: np.ndarray  # [H, 2H, 3] uint8: the normalised panorama the job starts from
    original: np.ndarray | None  # [h, w, 3] uint8 as uploaded, when normalising changed it
    notes: list[str]  # what normalising did (strata.ops.panorama_input)


def _validated_panorama(data: bytes) -> _Upload:
    from PIL import Image

    from ..ops.panorama_input import PanoramaInputError, normalise_panorama, panorama_size

    if not (data[:8] == b"\x89PNG\r\n\x1a\n" or data[:3] == b"\xff\xd8\xff"):
        raise ApiError(415, "unsupported_media_type", "the image must be a PNG or JPEG file", "image")
    try:
        with Image.open(io.BytesIO(data)) as probe:
            width, height = probe.size
            try:
                size = panorama_size(width, height)  # refused before decoding
            except PanoramaInputError as exc:
                raise ApiError(400, "bad_image", str(exc), exc.field) from None
            if not UPLOAD_WIDTHS[0] <= size[0] <= UPLOAD_WIDTHS[1]:
                made = "" if size == (width, height) else f" ({width}x{height} made 2:1)"
                raise ApiError(400, "bad_image", f"width {size[0]}{made} must be within {UPLOAD_WIDTHS[0]}..{UPLOAD_WIDTHS[1]}", "image")
            probe.verify()
        with Image.open(io.BytesIO(data)) as img:
            original = np.asarray(img.convert("RGB"))
    except ApiError:
        raise
    except Exception as exc:  # noqa: BLE001 -- Pillow's failures on hostile bytes are not one type (fuzzed: ValueError on a cut
        # IHDR, IndexError from verify() on a PNG without image data, besides OSError / SyntaxError): all mean "not an image"
        raise ApiError(400, "bad_image", f"the image cannot be decoded ({type(exc).__name__}: {exc})", "image") from None
    try:
        rgb, unknown, notes = normalise_panorama(original)
    except PanoramaInputError as exc:
        raise ApiError(400, "bad_image", str(exc), exc.field) from None
    changed = rgb.shape != original.shape or bool(unknown.any())
    return _Upload(rgb, original if changed else None, notes)


def _store_upload(folder, upload: _Upload, prompt: str) -> None:
    from ..bundle.atomic import write_bytes_atomic, write_png_atomic

    height, width = upload.rgb.shape[:2]
    meta = {"prompt": prompt, "source": "upload", "width": width, "height": height, "input_notes": upload.notes}
    if upload.original is not None:  # keep what was given beside what is built from
        write_png_atomic(folder / "panorama.original.png", upload.original)
        meta["original_size"] = [int(upload.original.shape[1]), int(upload.original.shape[0])]
    write_png_atomic(folder / "panorama.png", upload.rgb)
    write_bytes_atomic(folder / "panorama.json", (json.dumps(meta, indent=1) + "\n").encode())


EXPORT_TYPES = {"ply": "application/octet-stream", "splat": "application/octet-stream", "spz": "application/octet-stream",
                "glb": "model/gltf-binary"}


async def export_scene(request: web.Request) -> web.Response:
    """One merged splat file of every visible layer and object, for other tools (SuperSplat opens the PLY);
    glb keeps them apart: a glTF node per layer, object (its transform) and shadow (bundle/gltf.py)."""
    from ..bundle.errors import BundleFormatError
    from ..bundle.io import encode_splats
    from ..bundle.scene_bundle import MANIFEST, load_bundle_splats

    scene_id = _id(request, "scene_id")
    fmt = request.query.get("format", "ply")
    if fmt not in EXPORT_TYPES:
        raise ApiError(400, "bad_query", f"format must be one of {', '.join(EXPORT_TYPES)}", "format")
    if request.app[STORE].scene(scene_id) is None:
        raise ApiError(404, "not_found", f"no scene '{scene_id}'", "scene_id")
    folder = request.app[CONFIG].data_dir / "scenes" / scene_id
    if not (folder / MANIFEST).exists():
        raise ApiError(409, "no_bundle", "this scene has no 3D bundle yet (only its panorama)", "scene_id")

    def build() -> bytes:
        if fmt == "glb":
            from ..bundle.gltf import export_bundle_glb

            return export_bundle_glb(folder)
        return encode_splats(load_bundle_splats(folder)[1], fmt)

    try:
        data = await asyncio.to_thread(build)
    except BundleFormatError as exc:
        raise ApiError(500, "bad_bundle", f"the stored bundle is unreadable: {exc}", exc.field) from None
    return web.Response(body=data, content_type=EXPORT_TYPES[fmt],
                        headers={"Content-Disposition": f'attachment; filename="{scene_id}.{fmt}"'})


OBJECT_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")


async def patch_object(request: web.Request) -> web.Response:
    """{"base_revision", "transform": {"translation", "rotation", "scale"}, "visible"} (any subset)."""
    from . import editing

    _require_token(request)
    scene_id = _id(request, "scene_id")
    oid = request.match_info["object_id"]
    if not OBJECT_ID.match(oid):
        raise ApiError(400, "bad_id", "object id has invalid characters", "object_id")
    body = await _json_body(request)
    unknown = sorted(set(body) - {"base_revision", "transform", "visible"})
    if unknown:
        raise ApiError(400, "unknown_field", f"unknown field '{unknown[0]}'", unknown[0])
    edit = {"object": oid, **{k: body[k] for k in ("transform", "visible") if k in body}}
    return await editing.apply_edits(request, scene_id, body, [edit])


async def post_edits(request: web.Request) -> web.Response:
    """{"base_revision", "edits": [{"object" | "layer", "transform"?, "visible"?}, ...]} as one revision."""
    from . import editing

    _require_token(request)
    scene_id = _id(request, "scene_id")
    body = await _json_body(request)
    unknown = sorted(set(body) - {"base_revision", "edits"})
    if unknown:
        raise ApiError(400, "unknown_field", f"unknown field '{unknown[0]}'", unknown[0])
    edits = body.get("edits")
    if not isinstance(edits, list) or not 1 <= len(edits) <= 256:
        raise ApiError(400, "bad_field", "edits must be a list of 1..256 edits", "edits")
    return await editing.apply_edits(request, scene_id, body, edits)


async def post_undo(request: web.Request) -> web.Response:
    from . import editing

    _require_token(request)
    return await editing.undo(request, _id(request, "scene_id"), await _json_body(request))
