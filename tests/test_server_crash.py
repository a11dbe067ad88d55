"""Crash safety: SIGKILL the real server process during a job, restart it, nothing is stuck or half-visible."""

from __future__ import annotations

import hashlib
import json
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


def start(data: Path, port: int, runner: dict | None = None) -> subprocess.Popen:
    extra = []
    if (runner or {}).get("runner") == "ray":
        extra = ["--runner", "ray", "--ray-address", runner["address"]]
    proc = subprocess.Popen([sys.executable, "-m", "strata.cli", "serve", "--port", str(port), "--data-dir", str(data),
                             "--no-viewer", *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=1):
                return proc
        except OSError:
            if proc.poll() is not None:
                break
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


def wait_done(port: int, job_id: str, seconds: float) -> dict:
    deadline = time.monotonic() + seconds
    while (job := call(port, "GET", f"/api/jobs/{job_id}")[1])["status"] not in ("done", "failed", "cancelled"):
        assert time.monotonic() < deadline, job
        time.sleep(0.1)
    return job


def folder_state(folder: Path) -> dict[str, tuple[int, int]]:
    return {p.relative_to(folder).as_posix(): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()}


def without_timings(value, ids: dict[str, str]):
    """A JSON document with every timing and timestamp dropped (keys naming seconds, created_at) and one
    scene's id written as the other's."""
    if isinstance(value, dict):
        return {k: without_timings(v, ids) for k, v in value.items()
                if "seconds" not in k and not k.endswith("_s") and k not in ("created_at", "updated_at")}
    if isinstance(value, list):
        return [without_timings(v, ids) for v in value]
    return ids.get(value, value) if isinstance(value, str) else value


def same_result(a: Path, b: Path, ids: dict[str, str]) -> None:
    """Same files, same hashes (JSON compared without its timings; stage records are the runs' own)."""
    files = sorted(p.relative_to(a).as_posix() for p in a.rglob("*") if p.is_file() and not p.relative_to(a).as_posix().startswith("stages/"))
    assert files == sorted(p.relative_to(b).as_posix() for p in b.rglob("*") if p.is_file() and not p.relative_to(b).as_posix().startswith("stages/"))
    for rel in files:
        if rel.endswith(".json"):
            assert without_timings(json.loads((a / rel).read_text()), ids) == without_timings(json.loads((b / rel).read_text()), {}), rel
        else:
            assert hashlib.sha256((a / rel).read_bytes()).digest() == hashlib.sha256((b / rel).read_bytes()).digest(), rel


def stage_running(folder: Path) -> str | None:
    """The stage after the panorama that has begun (its record says running), if any."""
    records = {p.stem: json.loads(p.read_text())["status"] for p in (folder / "stages").glob("*.json")} if (folder / "stages").is_dir() else {}
    if records.get("panorama") != "done":
        return None
    return next((name for name, status in records.items() if status == "running"), None)


def test_sigkill_during_a_job_then_restart_resumes_it(tmp_path: Path, runner: dict) -> None:
    if runner["runner"] == "ray":
        runner = {**runner, "address": __import__("ray").get_runtime_context().gcs_address}
    port = free_port()
    server = start(tmp_path, port, runner)
    body = {"prompt": "a kitchen", "seed": 2, "width": 64}
    try:
        status, done = call(port, "POST", "/api/scenes", body)
        assert status == 202
        assert wait_done(port, done["job_id"], 600)["status"] == "done"  # the uninterrupted run
        status, ids = call(port, "POST", "/api/scenes", body)
        deadline = time.monotonic() + 600
        while stage_running(tmp_path / "scenes" / ids["scene_id"]) is None:  # the panorama done, a later stage begun
            assert time.monotonic() < deadline and call(port, "GET", f"/api/jobs/{ids['job_id']}")[1]["status"] == "running"
            time.sleep(0.02)
        workers = children_of(server.pid)
        server.send_signal(signal.SIGKILL)
        server.wait(10)
    finally:
        if server.poll() is None:
            server.kill()
        server.stdout.close()
    folder = tmp_path / "scenes" / ids["scene_id"]
    records = {p.name: p.read_text() for p in (folder / "stages").glob("*.json")}
    completed = {name for name, text in records.items() if json.loads(text)["status"] == "done"}
    killed = next(name[:-5] for name, text in records.items() if json.loads(text)["status"] == "running")

    def alive(pid: int) -> bool:
        try:
            return "State:\tZ" not in Path(f"/proc/{pid}/status").read_text()
        except FileNotFoundError:
            return False

    deadline = time.monotonic() + 10
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    # the worker died with its server (local: PR_SET_PDEATHSIG; Ray: the dead driver's tasks are killed): no orphan keeps writing
    assert not any(alive(p) for p in workers), [Path(f"/proc/{p}/cmdline").read_bytes()[:80] for p in workers if alive(p)]
    before = folder_state(folder)
    time.sleep(3)
    assert folder_state(folder) == before
    server = start(tmp_path, port, runner)
    try:
        job = wait_done(port, ids["job_id"], 600)
        assert (job["status"], job["error"]) == ("done", None), job
        events = [json.loads(line[6:]) for line in urllib.request.urlopen(
            f"http://127.0.0.1:{port}/api/jobs/{ids['job_id']}/events", timeout=10).read().decode().splitlines() if line.startswith("data: ")]
        resumed = next(i for i, e in enumerate(events) if e.get("resumed"))
        assert [e["type"] for e in events[resumed:]][:2] == ["queued", "running"] and events[-1]["type"] == "done"
        assert call(port, "GET", f"/api/scenes/{ids['scene_id']}")[1]["status"] == "ready"
        kept = call(port, "GET", f"/api/scenes/{done['scene_id']}")[1]
        assert kept["status"] == "ready" and "panorama" in kept, "what was reported saved is still there"
    finally:
        server.terminate()
        server.wait(30)
        server.stdout.close()
    # resumed from its last completed stage: those were not run again; the killed one ran a second time
    assert "panorama.json" in completed and "scene.json" not in completed
    assert {name: (folder / "stages" / name).read_text() for name in completed} == {name: records[name] for name in completed}
    assert json.loads((folder / "stages" / f"{killed}.json").read_text())["attempts"] == 2
    same_result(tmp_path / "scenes" / done["scene_id"], folder, {done["scene_id"]: ids["scene_id"]})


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


def test_a_local_ray_instance_listens_on_loopback_only(tmp_path: Path) -> None:
    """strata serve --runner ray without an address: every socket its Ray processes listen on is 127.0.0.1."""
    import psutil

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "strata.cli", "serve", "--port", str(port), "--data-dir", str(tmp_path),
                             "--no-viewer", "--runner", "ray", "--ray-cpus", "1"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while call_ok(port) is False:
            assert time.monotonic() < deadline and proc.poll() is None, proc.stdout.read().decode()[-2000:] if proc.poll() is not None else "no answer"
            time.sleep(0.2)
        tree = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)]
        listening = [(p.name(), c.laddr.ip, c.laddr.port) for p in tree for c in p.net_connections(kind="inet")
                     if c.status == psutil.CONN_LISTEN]
        assert {"gcs_server", "raylet"} <= {name for name, _, _ in listening}, listening
        assert all(ip in ("127.0.0.1", "::ffff:127.0.0.1", "::1") for _, ip, _ in listening), listening
    finally:
        proc.terminate()
        proc.wait(60)
        proc.stdout.close()


def call_ok(port: int) -> bool:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=1):
            return True
    except OSError:
        return False
