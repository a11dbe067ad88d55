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
        while call(port, "GET", f"/api/jobs/{ids['job_id']}")[1]["status"] != "running":
            assert time.monotonic() < deadline
            time.sleep(0.05)
        workers = children_of(server.pid)
        server.send_signal(signal.SIGKILL)
        server.wait(10)
    finally:
        if server.poll() is None:
            server.kill()
        server.stdout.close()
    time.sleep(0.5)
    for pid in workers:  # the worker died with its server (PR_SET_PDEATHSIG), no orphan keeps rendering
        try:
            os.kill(pid, 0)
            alive = Path(f"/proc/{pid}/status").read_text().find("State:\tZ") < 0
        except (ProcessLookupError, FileNotFoundError):
            alive = False
        assert not alive, f"worker {pid} outlived the killed server"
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
