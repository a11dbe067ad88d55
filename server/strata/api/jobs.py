"""Generation jobs off the event loop: one spawned process per running job (so a CPU-heavy stage
never blocks HTTP, and cancel / time limit can stop it), a bounded queue, progress as events.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import dataclasses
import os
import signal
import multiprocessing as mp
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .store import FINAL_STATES, Store


class QueueFull(Exception):
    pass


@dataclass(frozen=True)
class GenerateSpec:
    job_id: str
    scene_id: str
    prompt: str
    seed: int
    width: int
    backend: str
    folder: str
    parent_pid: int = 0  # the server's pid (set by the runner)
    models: dict | None = None  # the server's models file (learned backends' local weights); None = offline backends only
    depth: str = ""  # the server's depth preset (ServerConfig.depth); "": the models file's, else the default


def _die_with_parent(parent_pid: int) -> None:
    """Linux: have the kernel kill this worker if the server dies (even by SIGKILL), so no orphan
    keeps writing into a scene the restarted server has already marked failed."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the runner still terminates its children on a clean shutdown
    if os.getppid() != parent_pid:  # the server died before the line above took effect
        os._exit(1)


def run_generate(spec: GenerateSpec, conn) -> None:
    """Child-process entry: run the pipeline stages, report (stage, fraction) and the result on ``conn``."""
    _die_with_parent(spec.parent_pid)
    try:
        import numpy as np
        from PIL import Image

        from ..backends.diffusion.models_file import layered_config, panorama_fields
        from ..pipeline.build import BuildConfig, build_scene
        from ..pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

        models = spec.models or {}

        folder = Path(spec.folder)
        if spec.backend == "upload":  # the request stored the image; start from it
            with Image.open(folder / "panorama.png") as im:
                rgb = np.asarray(im.convert("RGB"))
            result_info: dict = {"width": int(rgb.shape[1]), "height": int(rgb.shape[0])}
            seconds = 0.0
        else:
            conn.send(("progress", "panorama", 0.05))
            config = PanoramaConfig(backend=spec.backend, width=spec.width, **panorama_fields(spec.backend, models))
            result = generate_panorama(spec.prompt, spec.seed, config)
            conn.send(("progress", "write", 0.5))
            write_panorama(folder, result, config, spec.prompt, spec.seed)
            rgb, seconds = result.rgb, result.seconds
            if result.description is not None:
                result_info = {"scene_type": result.description.scene_type, "notes": result.description.notes,
                               "interpretation": result.description.interpretation}
            else:  # a learned panorama: no scene description, its stages' seconds instead
                result_info = {"stages": {k: round(v.seconds, 3) for k, v in result.diffusion.stages.items()}}

        # the layered RGB-D panorama and its Gaussians, from the image alone (ground truth stays for evaluation)
        def progress(stage: str, fraction: float) -> None:
            conn.send(("progress", stage, 0.55 + 0.4 * fraction))
        layered = layered_config(models)
        if spec.depth:
            from dataclasses import replace

            from ..pipeline.depth import depth_preset
            layered = replace(layered, depth=depth_preset(spec.depth, layered.depth))
        summary = build_scene(folder, rgb, spec.scene_id, spec.prompt, {"backend": spec.backend, "width": int(rgb.shape[1])},
                              BuildConfig(layered=layered), progress=progress)
        conn.send(("done", {**result_info, "layers": summary["layers"], "gaussians": int(sum(summary["gaussians"])),
                            "seconds": round(seconds + sum(summary["seconds"].values()), 3)}))
    except Exception as exc:  # reported to the client as the job's error
        conn.send(("error", f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=5)))
    finally:
        conn.close()


class JobRunner:
    """Owns the queue, the worker tasks and the child processes; started and stopped by cleanup_ctx."""

    def __init__(self, store: Store, data_dir: Path, workers: int, max_queue: int, time_limit_s: float) -> None:
        self.store = store
        self.data_dir = data_dir
        self.queue: asyncio.Queue[GenerateSpec] = asyncio.Queue(maxsize=max_queue)
        self.workers = workers
        self.time_limit_s = time_limit_s
        self.tasks: list[asyncio.Task] = []
        self.processes: dict[str, mp.process.BaseProcess] = {}
        self.cancelled: set[str] = set()
        self.changed: dict[str, asyncio.Event] = {}
        self.on_scene_change: Callable[[str], None] | None = None  # scene id: its status or bundle changed
        self.ctx = mp.get_context("spawn")

    def start(self) -> None:
        self.tasks = [asyncio.create_task(self._work(), name=f"job-worker-{i}") for i in range(self.workers)]

    async def stop(self) -> None:
        for task in self.tasks:
            task.cancel()
        for task in self.tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        for proc in list(self.processes.values()):
            proc.terminate()
            proc.join(5)

    def submit(self, spec: GenerateSpec) -> None:
        try:
            self.queue.put_nowait(spec)
        except asyncio.QueueFull:
            raise QueueFull from None
        self._event(spec.job_id, {"type": "queued", "status": "queued", "stage": "", "progress": 0.0})

    def cancel(self, job_id: str) -> bool:
        """True when the job was queued or running (it ends as cancelled)."""
        job = self.store.job(job_id)
        if job is None or job.status in FINAL_STATES:
            return False
        self.cancelled.add(job_id)
        proc = self.processes.get(job_id)
        if proc is not None:
            proc.terminate()
        else:
            self._finish(job_id, job.scene_id, "cancelled", None)
        return True

    def submit_import(self, spec: GenerateSpec) -> None:
        """An uploaded panorama is stored by the request itself; its job builds the layered panorama."""
        self.store.update_job(spec.job_id, kind="import", stage="import")
        self.submit(spec)

    def waiter(self, job_id: str) -> asyncio.Event:
        return self.changed.setdefault(job_id, asyncio.Event())

    def _event(self, job_id: str, payload: dict) -> None:
        self.store.add_event(job_id, payload)
        event = self.changed.pop(job_id, None)
        if event is not None:
            event.set()

    def _finish(self, job_id: str, scene_id: str, status: str, error: str | None, result: dict | None = None) -> None:
        fields = {"progress": 1.0} if status == "done" else {}
        job = self.store.update_job(job_id, status=status, error=error, **fields)
        self.store.set_scene_status(scene_id, {"done": "ready", "failed": "failed", "cancelled": "failed"}[status])
        self._event(job_id, {"type": status, **job.public(), "result": result})
        if self.on_scene_change is not None:
            self.on_scene_change(scene_id)

    async def _work(self) -> None:
        while True:
            spec = await self.queue.get()
            try:
                if spec.job_id in self.cancelled:
                    continue
                await self._run(spec)
            finally:
                self.queue.task_done()

    async def _run(self, spec: GenerateSpec) -> None:
        parent, child = self.ctx.Pipe(duplex=False)
        spec = dataclasses.replace(spec, parent_pid=os.getpid())
        proc = self.ctx.Process(target=run_generate, args=(spec, child), name=f"strata-{spec.job_id}", daemon=True)
        job = self.store.update_job(spec.job_id, status="running", stage="starting")
        self._event(spec.job_id, {"type": "running", **job.public()})
        proc.start()
        child.close()
        self.processes[spec.job_id] = proc
        start = time.monotonic()
        outcome: tuple | None = None
        try:
            while outcome is None:
                while parent.poll():
                    try:
                        message = parent.recv()
                    except EOFError:
                        break
                    if message[0] == "progress":
                        job = self.store.update_job(spec.job_id, stage=message[1], progress=message[2])
                        self._event(spec.job_id, {"type": "progress", **job.public()})
                    else:
                        outcome = message
                        break
                if outcome is None and not proc.is_alive():
                    if spec.job_id in self.cancelled:
                        outcome = ("cancelled",)
                    else:
                        outcome = ("error", f"the worker process exited with code {proc.exitcode}")
                if outcome is None and time.monotonic() - start > self.time_limit_s:
                    proc.terminate()
                    outcome = ("error", f"time limit of {self.time_limit_s:.0f} s exceeded")
                if outcome is None:
                    await asyncio.sleep(0.05)
        finally:  # also on shutdown (CancelledError): the child never outlives its runner
            self.processes.pop(spec.job_id, None)
            if proc.is_alive():
                proc.terminate()
            proc.join(5)
            if proc.is_alive():
                proc.kill()
                proc.join()
            proc.close()
            parent.close()
        if outcome[0] == "done":
            self._finish(spec.job_id, spec.scene_id, "done", None, outcome[1])
        elif outcome[0] == "cancelled" or spec.job_id in self.cancelled:
            self._finish(spec.job_id, spec.scene_id, "cancelled", None)
        else:
            self._finish(spec.job_id, spec.scene_id, "failed", outcome[1])
