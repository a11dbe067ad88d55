"""Crash safety: SIGKILL the real server process during a job, restart it, nothing is stuck or half-visible."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(data: Path, port: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "strata.cli", "serve", "--port", str(port), "--data-dir", str(data),
                             "--no-viewer"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=1):
                return proc
        except OSError:
            time.sleep(0.1)
    proc.kill()
    raise AssertionError(f"server did not start: {proc.stdout.read().decode()[-2000:]}")


def call(port: int, method: str, path: str, body: dict | None = None) -> tuple[int, dict]:
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", method=method,
                                 data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read() or b"{}")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"{}")


def children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def test_sigkill_during_a_job_then_restart(tmp_path: Path) -> None:
    port = free_port()
    server = start(tmp_path, port)
    try:
        status, done = call(port, "POST", "/api/scenes", {"prompt": "a kitchen", "width": 128})
        assert status == 202
        deadline = time.monotonic() + 60
        while call(port, "GET", f"/api/jobs/{done['job_id']}")[1]["status"] != "done":
            assert time.monotonic() < deadline
            time.sleep(0.1)
        status, ids = call(port, "POST", "/api/scenes", {"prompt": "a forest", "width": 4096})
        while call(port, "GET", f"/api/jobs/{ids['job_id']}")[1]["stage"] != "panorama":  # the worker is rendering
            assert time.monotonic() < deadline
            time.sleep(0.05)
        workers = children_of(server.pid)
        server.send_signal(signal.SIGKILL)
        server.wait(10)
    finally:
        if server.poll() is None:
            server.kill()
        server.stdout.close()
    def alive(pid: int) -> bool:
        try:
            return "State:\tZ" not in Path(f"/proc/{pid}/status").read_text()
        except FileNotFoundError:
            return False

    deadline = time.monotonic() + 10
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    # the rendering worker died with its server (PR_SET_PDEATHSIG): no orphan keeps writing
    assert not any(alive(p) for p in workers), [Path(f"/proc/{p}/cmdline").read_bytes()[:80] for p in workers if alive(p)]
    server = start(tmp_path, port)
    try:
        job = call(port, "GET", f"/api/jobs/{ids['job_id']}")[1]
        assert job["status"] == "failed" and "server stopped" in job["error"]
        assert call(port, "GET", f"/api/scenes/{ids['scene_id']}")[1]["status"] == "failed"
        kept = call(port, "GET", f"/api/scenes/{done['scene_id']}")[1]
        assert kept["status"] == "ready" and "panorama" in kept, "what was reported saved is still there"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{kept['panorama']}", timeout=10) as r:
            assert r.read()[:4] == b"\x89PNG"
    finally:
        server.terminate()
        server.wait(10)
        server.stdout.close()


def test_sigkill_during_edits_keeps_every_acknowledged_edit(tmp_path: Path) -> None:
    import threading

    from test_editing import make_scene

    scene_id = make_scene(tmp_path)
    port = free_port()
    server = start(tmp_path, port)
    acked: list[tuple[int, float]] = []
    stop = threading.Event()

    def edit_forever() -> None:
        revision, n = 1, 1
        while not stop.is_set():
            try:
                status, body = call(port, "PATCH", f"/api/scenes/{scene_id}/objects/obj-sofa",
                                    {"base_revision": revision, "transform": {"translation": [0.0, -1.6, -float(n)]}})
            except OSError:
                return  # the server is gone
            if status == 200:
                acked.append((body["revision"], -float(n)))
                revision, n = body["revision"], n + 1
            elif status == 409:
                revision = body["revision"]

    thread = threading.Thread(target=edit_forever)
    thread.start()
    try:
        deadline = time.monotonic() + 30
        while len(acked) < 25 and time.monotonic() < deadline:
            time.sleep(0.01)
        server.send_signal(signal.SIGKILL)  # mid-stream: some request may be in flight
        server.wait(10)
    finally:
        stop.set()
        thread.join(30)
        if server.poll() is None:
            server.kill()
        server.stdout.close()
    assert len(acked) >= 25
    server = start(tmp_path, port)
    try:
        scene = call(port, "GET", f"/api/scenes/{scene_id}")[1]
        last_revision, last_z = acked[-1]
        assert scene["revision"] in (last_revision, last_revision + 1), "an edit in flight may or may not have landed"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/scenes/{scene_id}/scene.json", timeout=10) as r:
            manifest = json.loads(r.read())
        assert manifest["revision"] == scene["revision"]
        sofa = next(o for o in manifest["objects"] if o["id"] == "obj-sofa")
        if scene["revision"] == last_revision:
            assert sofa["transform"]["translation"][2] == last_z
    finally:
        server.terminate()
        server.wait(10)
        server.stdout.close()
