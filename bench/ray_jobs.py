"""Scenes per hour and queue latency of the server's job runners: Ray with 1, 2 and 4 worker processes
(a local Ray instance with that many CPUs; each stage task asks for one), and the local runner with one
job at a time as the baseline. The real app (create_app), the real stages, N jobs posted at once.

    .venv/bin/python bench/ray_jobs.py [--jobs 4] [--width 128] [--out bench/results/ray_jobs.json]

Per configuration: wall seconds from the first POST to the last job done, scenes per hour (and as a
ratio of Ray with one worker), the queue latency of each job (POST -> its first progress event from a
worker: waiting for a free worker plus Ray's dispatch), and the latency of the first job (an idle
cluster: dispatch overhead alone). Also the stage outputs' sizes (what passes between stages, through
the scene folder). The commit, os.cpu_count() and the load average are recorded at run time.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from aiohttp.test_utils import TestClient, TestServer

from strata.api.app import create_app
from strata.api.config import RayConfig, ServerConfig
from strata.api.ray_runner import connect


async def run_jobs(config: ServerConfig, jobs: int, width: int) -> dict:
    client = TestClient(TestServer(create_app(config)))
    await client.start_server()
    try:
        posted, first_progress, done, ids = {}, {}, {}, []
        start = time.monotonic()
        for seed in range(jobs):
            t = time.monotonic()
            response = await client.post("/api/scenes", json={"prompt": "a living room with a sofa and a lamp", "seed": seed, "width": width})
            assert response.status == 202, await response.text()
            job_id = (await response.json())["job_id"]
            posted[job_id] = t
            ids.append(job_id)
        while len(done) < jobs:
            for job_id in ids:
                if job_id in done:
                    continue
                job = await (await client.get(f"/api/jobs/{job_id}")).json()
                now = time.monotonic()
                if job_id not in first_progress and (job["progress"] > 0 or job["status"] in ("done", "failed")):
                    first_progress[job_id] = now
                if job["status"] in ("done", "failed", "cancelled"):
                    assert job["status"] == "done", job
                    done[job_id] = now
            await asyncio.sleep(0.05)
        wall = max(done.values()) - start
        latency = [first_progress[j] - posted[j] for j in ids]
        sizes = stage_sizes(config.data_dir / "scenes")
        return {"wall_s": round(wall, 2), "scenes_per_hour": round(jobs / wall * 3600, 1),
                "queue_latency_s": {"first_job": round(latency[0], 3), "median": round(statistics.median(latency), 3),
                                    "max": round(max(latency), 3), "per_job": [round(x, 3) for x in latency]},
                "job_seconds": [round(done[j] - first_progress[j], 2) for j in ids], "stage_output_bytes": sizes}
    finally:
        await client.close()


def transfer_costs(scenes: Path, repeats: int = 3) -> dict:
    """What handing the layered panorama to the next stage costs: through the scene folder (write the
    pickle atomically + hash it; then hash-check + load it: what the stages do) against Ray's object
    store (ray.put + ray.get in this driver), best of ``repeats``, on one scene's real result."""
    import pickle

    import ray

    from strata.bundle.atomic import write_bytes_atomic
    from strata.pipeline.checkpoint import file_sha256

    path = next(scenes.glob("*/stages/layered.pkl"))
    value = pickle.loads(path.read_bytes())
    folder_s, store_s = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        write_bytes_atomic(path.parent / "transfer.pkl", data)
        digest = file_sha256(path.parent / "transfer.pkl")
        assert file_sha256(path.parent / "transfer.pkl") == digest
        pickle.loads((path.parent / "transfer.pkl").read_bytes())
        folder_s.append(time.perf_counter() - t)
        t = time.perf_counter()
        ray.get(ray.put(value))
        store_s.append(time.perf_counter() - t)
    (path.parent / "transfer.pkl").unlink()
    return {"bytes": path.stat().st_size, "scene_folder_s": round(min(folder_s), 4), "object_store_s": round(min(store_s), 4)}


def stage_sizes(scenes: Path) -> dict:
    """Median bytes each stage wrote (its records' files), over the scenes."""
    per_stage: dict[str, list[int]] = {}
    for record in scenes.glob("*/stages/*.json"):
        r = json.loads(record.read_text())
        per_stage.setdefault(r["stage"], []).append(sum((record.parent.parent / f).stat().st_size for f in r["files"]))
    return {k: int(statistics.median(v)) for k, v in sorted(per_stage.items())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument("--width", type=int, default=128)
    parser.add_argument("--workers", default="1,2,4", help="Ray worker processes per configuration")
    parser.add_argument("--no-local", action="store_true", help="skip the local-runner baseline")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "ray_jobs.json"))
    args = parser.parse_args()
    import ray

    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        configs = [("local", 1)] * (not args.no_local) + [("ray", int(w)) for w in args.workers.split(",")]
        for runner, workers in configs:
            load = os.getloadavg()[0]
            started = time.monotonic()
            if runner == "ray":
                connect(RayConfig(num_cpus=workers))
            ray_start = time.monotonic() - started
            config = ServerConfig(data_dir=Path(tmp) / f"{runner}-{workers}", runner=runner, workers=workers, max_queue=args.jobs)
            row = {"runner": runner, "workers": workers, "jobs": args.jobs, "width": args.width, "load_before": round(load, 2),
                   "ray_start_s": round(ray_start, 2) if runner == "ray" else None, **asyncio.run(run_jobs(config, args.jobs, args.width))}
            row["load_after"] = round(os.getloadavg()[0], 2)
            if runner == "ray":
                row["layered_handover"] = transfer_costs(config.data_dir / "scenes")
                ray.shutdown()
            rows.append(row)
            print(json.dumps(row), flush=True)
            write_result(Path(args.out), commit, rows, complete=len(rows) == len(configs))  # each row as it comes
    print(f"wrote {args.out}")
    return 0


def write_result(out: Path, commit: str, rows: list[dict], complete: bool) -> None:
    import ray

    base = next((r for r in rows if r["runner"] == "ray" and r["workers"] == 1), rows[0])
    for r in rows:
        r["throughput_vs_ray_1"] = round(r["scenes_per_hour"] / base["scenes_per_hour"], 3)
    result = {"bench": "ray_jobs", "commit": commit, "cpu_count": os.cpu_count(), "python": sys.version.split()[0],
              "ray": ray.__version__, "complete": complete, "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
