"""Generation jobs off the event loop: a bounded queue, progress as events, cancellation and a time
limit, the same for both runners. ``JobRunner`` (``--runner local``) runs each job in one spawned
process (so a CPU-heavy stage never blocks HTTP, and cancel / time limit can stop it);
``strata.api.ray_runner.RayJobRunner`` (``--runner ray``) runs each stage as a Ray task. Either way the
stages are checkpointed in the scene folder (``strata.pipeline.job_stages``): a job interrupted by a
crash resumes from its last completed stage, on a restarted server or after its worker died.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import dataclasses
import logging
import os
import signal
import multiprocessing as mp
import time
import traceback
from pathlib import Path
from typing import Callable

from ..pipeline.checkpoint import MAX_ATTEMPTS
from ..pipeline.job_stages import JOB_STAGES, GenerateSpec, job_result, run_job_stages
from .store import FINAL_STATES, Store

__all__ = ["GenerateSpec", "JobRunner", "QueueFull", "run_generate"]
log = logging.getLogger("strata.api")
# worker deaths (not stage errors: those are counted per stage) after which a job is failed
MAX_RESTARTS = MAX_ATTEMPTS * len(JOB_STAGES.stages)


class QueueFull(Exception):
    pass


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
    """Child-process entry: run the job's stages, report (stage, fraction) and the result on ``conn``."""
    _die_with_parent(spec.parent_pid)
    try:
        conn.send(("done", job_result(run_job_stages(spec, conn.send))))
    except Exception as exc:  # reported to the client as the job's error
        conn.send(("error", f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=5)))
    finally:
        conn.close()


class JobRunner:
    """Owns the queue, the worker tasks and the running jobs; started and stopped by cleanup_ctx.
    This class runs each job in a spawned local process; RayJobRunner overrides the four methods
    between the rules below (start, stop, _attempt, _kill)."""

    runner = "local"

    def __init__(self, store: Store, data_dir: Path, workers: int, max_queue: int, time_limit_s: float) -> None:
        self.store = store
        self.data_dir = data_dir
        self.queue: asyncio.Queue[GenerateSpec] = asyncio.Queue(maxsize=max_queue)
        self.resumed: list[GenerateSpec] = []  # jobs a restart found unfinished: run before the queue, beyond its limit
        self.has_resumed = asyncio.Event()
        self.workers = workers
        self.time_limit_s = time_limit_s
        self.tasks: list[asyncio.Task] = []
        self.running: set[str] = set()
        self.cancelled: set[str] = set()
        self.changed: dict[str, asyncio.Event] = {}
        self.on_scene_change: Callable[[str], None] | None = None  # scene id: its status or bundle changed
        self.processes: dict[str, mp.process.BaseProcess] = {}
        self.ctx = mp.get_context("spawn")

    # ------------------------------------------------------------------ local processes

    def start(self) -> None:
        self._start_workers()

    async def stop(self) -> None:
        await self._stop_workers()
        for proc in list(self.processes.values()):
            proc.terminate()
            proc.join(5)

    async def _attempt(self, spec: GenerateSpec, deadline: float) -> tuple:
        """Run the job's stages once, in one process -> ("done", result) | ("error", message) | ("cancelled",)
        | ("died", message): the worker ended without a word (its completed stages are kept)."""
        parent, child = self.ctx.Pipe(duplex=False)
        spec = dataclasses.replace(spec, parent_pid=os.getpid())
        proc = self.ctx.Process(target=run_generate, args=(spec, child), name=f"strata-{spec.job_id}", daemon=True)
        proc.start()
        child.close()
        self.processes[spec.job_id] = proc
        outcome: tuple | None = None
        try:
            while outcome is None:
                while parent.poll():
                    try:
                        message = parent.recv()
                    except EOFError:
                        break
                    if message[0] == "progress":
                        self._progress(spec.job_id, message[1], message[2])
                    else:
                        outcome = message
                        break
                if outcome is None and not proc.is_alive():
                    if spec.job_id in self.cancelled:
                        outcome = ("cancelled",)
                    else:
                        outcome = ("died", f"the worker process exited with code {proc.exitcode}")
                if outcome is None and time.monotonic() > deadline:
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
        return outcome

    def _kill(self, job_id: str) -> None:
        proc = self.processes.get(job_id)
        if proc is not None:
            proc.terminate()

    # ------------------------------------------------------------------ the same for every runner

    def _start_workers(self) -> None:
        self.tasks = [asyncio.create_task(self._work(), name=f"job-worker-{i}") for i in range(self.workers)]

    async def _stop_workers(self) -> None:
        for task in self.tasks:
            task.cancel()
        for task in self.tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task

    def queue_full(self) -> bool:
        return self.queue.full()

    def submit(self, spec: GenerateSpec) -> None:
        try:
            self.queue.put_nowait(spec)
        except asyncio.QueueFull:
            raise QueueFull from None
        self._event(spec.job_id, {"type": "queued", "status": "queued", "stage": "", "progress": 0.0})

    def submit_import(self, spec: GenerateSpec) -> None:
        """An uploaded panorama is stored by the request itself; its job builds the layered panorama."""
        self.store.update_job(spec.job_id, kind="import", stage="import")
        self.submit(spec)

    def resume(self, spec: GenerateSpec) -> None:
        """A job a crash left queued or running: queued again, ahead of new ones; its completed stages are kept."""
        job = self.store.update_job(spec.job_id, status="queued", stage="resuming", error=None)
        self.resumed.append(spec)
        self.has_resumed.set()
        self._event(spec.job_id, {"type": "queued", **job.public(), "resumed": True})

    def cancel(self, job_id: str) -> bool:
        """True when the job was queued or running (it ends as cancelled)."""
        job = self.store.job(job_id)
        if job is None or job.status in FINAL_STATES:
            return False
        self.cancelled.add(job_id)
        if job_id in self.running:
            self._kill(job_id)
        else:
            self._finish(job_id, job.scene_id, "cancelled", None)
        return True

    def waiter(self, job_id: str) -> asyncio.Event:
        return self.changed.setdefault(job_id, asyncio.Event())

    def _event(self, job_id: str, payload: dict) -> None:
        self.store.add_event(job_id, payload)
        event = self.changed.pop(job_id, None)
        if event is not None:
            event.set()

    def _progress(self, job_id: str, stage: str, fraction: float) -> None:
        job = self.store.update_job(job_id, stage=stage, progress=fraction)
        self._event(job_id, {"type": "progress", **job.public()})

    def _finish(self, job_id: str, scene_id: str, status: str, error: str | None, result: dict | None = None) -> None:
        fields = {"progress": 1.0} if status == "done" else {}
        job = self.store.update_job(job_id, status=status, error=error, **fields)
        self.store.set_scene_status(scene_id, {"done": "ready", "failed": "failed", "cancelled": "failed"}[status])
        self._event(job_id, {"type": status, **job.public(), "result": result})
        if self.on_scene_change is not None:
            self.on_scene_change(scene_id)

    async def _next(self) -> GenerateSpec:
        while not self.resumed:
            get = asyncio.ensure_future(self.queue.get())
            resumed = asyncio.ensure_future(self.has_resumed.wait())
            try:
                done, _ = await asyncio.wait({get, resumed}, return_when=asyncio.FIRST_COMPLETED)
            finally:
                resumed.cancel()
                if not get.done():
                    get.cancel()
            if get in done:
                if not get.cancelled():
                    return get.result()
            self.has_resumed.clear()
        return self.resumed.pop(0)

    async def _work(self) -> None:
        while True:
            spec = await self._next()
            if spec.job_id in self.cancelled:
                continue
            self.running.add(spec.job_id)
            try:
                await self._run(spec)
            finally:
                self.running.discard(spec.job_id)

    async def _run(self, spec: GenerateSpec) -> None:
        job = self.store.update_job(spec.job_id, status="running", stage="starting")
        self._event(spec.job_id, {"type": "running", **job.public(), "runner": self.runner})
        deadline = time.monotonic() + self.time_limit_s
        for restart in range(MAX_RESTARTS + 1):
            outcome = await self._attempt(spec, deadline)
            if outcome[0] != "died" or spec.job_id in self.cancelled:
                break
            log.warning("job %s: %s; resuming from its last completed stage (%d)", spec.job_id, outcome[1], restart + 1)
        if outcome[0] == "done":
            self._finish(spec.job_id, spec.scene_id, "done", None, outcome[1])
        elif outcome[0] == "cancelled" or spec.job_id in self.cancelled:
            self._finish(spec.job_id, spec.scene_id, "cancelled", None)
        else:
            self._finish(spec.job_id, spec.scene_id, "failed", outcome[1])
