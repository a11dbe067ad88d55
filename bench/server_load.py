"""Load on loopback (run: make bench): 50 clients fetching a scene's files, 10 clients reading the
API and 10 concurrent editors (each moving its own object, retrying on 409 with the current
revision) for a bounded time, against a real `strata serve` process. Reports throughput and
latency percentiles; fails on any error and on any lost or reordered edit.
Writes bench/results/server_load.json.
"""

from __future__ import annotations

import asyncio
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import aiohttp
import numpy as np

from strata.bundle import random_splats
from strata.bundle.scene_bundle import write_layer_bundle

RESULTS = Path(__file__).resolve().parent / "results"
DURATION_S = 10.0
FETCHERS = 50
READERS = 10
EDITORS = 10


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def wait_ready(base: str) -> None:
    async with aiohttp.ClientSession() as session:
        for _ in range(300):
            try:
                async with session.get(f"{base}/api/health") as r:
                    if r.status == 200:
                        return
            except aiohttp.ClientError:
                pass
            await asyncio.sleep(0.1)
    raise RuntimeError("server did not start")


async def client(session: aiohttp.ClientSession, urls: list[str], stop: float, latencies: list[float], errors: list[str]) -> None:
    i = 0
    while time.perf_counter() < stop:
        url = urls[i % len(urls)]
        i += 1
        t0 = time.perf_counter()
        try:
            async with session.get(url) as r:
                await r.read()
                if r.status not in (200, 304):
                    errors.append(f"{url}: {r.status}")
        except aiohttp.ClientError as exc:
            errors.append(f"{url}: {exc}")
        latencies.append(time.perf_counter() - t0)


async def editor(session: aiohttp.ClientSession, base: str, scene_id: str, k: int, stop: float,
                 latencies: list[float], accepted: list[tuple[int, int, int]], errors: list[str]) -> None:
    """Move obj-k to z = -n for n = 1, 2, ...; on 409 retry the same n on the revision the server reports."""
    revision, n, conflicts = 1, 1, 0
    url = f"{base}/api/scenes/{scene_id}/objects/obj-{k}"
    while time.perf_counter() < stop:
        t0 = time.perf_counter()
        async with session.patch(url, json={"base_revision": revision, "transform": {"translation": [float(k), -1.6, -float(n)]}}) as r:
            body = await r.json()
        latencies.append(time.perf_counter() - t0)
        if r.status == 200:
            accepted.append((body["revision"], k, n))
            revision, n = body["revision"], n + 1
        elif r.status == 409:
            revision = body["revision"]
            conflicts += 1
        else:
            errors.append(f"edit {k}: {r.status} {body}")
            return


async def run(base: str, scene_id: str, job_id: str) -> dict:
    files = [f"{base}/scenes/{scene_id}/{name}" for name in ("panorama.png", "scene.json", "layers/layer-0.spz")]
    api = [f"{base}/api/scenes", f"{base}/api/scenes/{scene_id}", f"{base}/api/jobs/{job_id}", f"{base}/api/health"]
    fetch_lat: list[float] = []
    api_lat: list[float] = []
    errors: list[str] = []
    edit_lat: list[float] = []
    accepted: list[tuple[int, int, int]] = []
    async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(limit=FETCHERS + READERS + EDITORS)) as session:
        stop = time.perf_counter() + DURATION_S
        await asyncio.gather(*[client(session, files, stop, fetch_lat, errors) for _ in range(FETCHERS)],
                             *[client(session, api, stop, api_lat, errors) for _ in range(READERS)],
                             *[editor(session, base, scene_id, k, stop, edit_lat, accepted, errors) for k in range(EDITORS)])
        async with session.get(f"{base}/scenes/{scene_id}/scene.json") as r:
            final = await r.json()
    # no lost or reordered edits: revisions 2..N each accepted once, and each object holds its editor's last move
    revisions = sorted(rev for rev, _, _ in accepted)
    lost = revisions != list(range(2, 2 + len(accepted))) or final["revision"] != 1 + len(accepted)
    last = {k: n for _, k, n in sorted(accepted)}
    for obj in final["objects"]:
        k = int(obj["id"].split("-")[1])
        if k in last and obj["transform"]["translation"][2] != -float(last[k]):
            lost = True

    def stats(lat: list[float]) -> dict:
        a = np.asarray(lat) * 1000
        return {"requests": len(a), "per_s": round(len(a) / DURATION_S, 1), "p50_ms": round(float(np.percentile(a, 50)), 2),
                "p95_ms": round(float(np.percentile(a, 95)), 2), "max_ms": round(float(a.max()), 2)}

    return {"fetchers": stats(fetch_lat), "api_readers": stats(api_lat), "editors": stats(edit_lat),
            "edits_accepted": len(accepted), "lost_or_reordered_edits": bool(lost),
            "errors": len(errors), "error_samples": errors[:5]}


def main() -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        server = subprocess.Popen([sys.executable, "-m", "strata.cli", "serve", "--port", str(port), "--data-dir", tmp, "--no-viewer"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            asyncio.run(wait_ready(base))

            async def create() -> tuple[str, str]:
                async with aiohttp.ClientSession() as s:
                    async with s.post(f"{base}/api/scenes", json={"prompt": "a cozy living room", "width": 512}) as r:
                        ids = await r.json()
                    async with s.get(f"{base}/api/jobs/{ids['job_id']}/events") as r:
                        await r.read()
                return ids["scene_id"], ids["job_id"]

            scene_id, job_id = asyncio.run(create())
            splats = random_splats(100_000, 0, seed=1)
            objects = [{"id": f"obj-{k}", "label": "crate", "layer": "layer-0", "splats": random_splats(500, 0, seed=k, extent=0.3),
                        "transform": {"translation": [float(k), -1.6, 0.0], "rotation": [0.0, 0.0, 0.0, 1.0], "scale": 1.0}}
                       for k in range(EDITORS)]
            write_layer_bundle(Path(tmp) / "scenes" / scene_id, scene_id, "load", {}, [("layer", splats, (1.0, 50.0))], objects=objects)
            report = asyncio.run(run(base, scene_id, job_id))
        finally:
            server.terminate()
            server.wait(10)
    report["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count()}
    report["duration_s"] = DURATION_S
    (RESULTS / "server_load.json").write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report, indent=1))
    if report["errors"] or report["lost_or_reordered_edits"]:
        sys.exit("errors or lost edits under load")


if __name__ == "__main__":
    main()
