"""``strata serve --runner ray``: each stage of a job is a Ray task (``strata.pipeline.job_stages``).

The API, progress events, cancellation, time and queue limits and errors are JobRunner's; only how
a job's stages run differs. A stage task streams its progress back (a Ray streaming generator), asks
for the CPUs and, where the stage needs CUDA, the GPUs that ``RayConfig`` names, and reads and writes
the scene folder, which every Ray worker must see (a shared path: see the README).

Without an address the server starts a Ray instance of its own on loopback: dashboard off (so no
metrics agent either), usage stats off, every port bound to 127.0.0.1. With one it joins that cluster.
"""

from __future__ import annotations

import asyncio
import os
import queue
import threading
import time
import traceback
from pathlib import Path

from ..pipeline.job_stages import JOB_STAGES, GenerateSpec, job_result, run_job_stages
from .config import RayConfig
from .jobs import JobRunner
from .store import Store

# read by Ray when it is imported: bind the local instance to loopback only (Ray's own switch, named for
# the platforms where that is its default)
LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}


def stage_options(config: RayConfig, stage: str, spec: GenerateSpec) -> dict:
    """The Ray task options of one stage of one job: CPU stages hold no GPU."""
    cuda = stage in config.cuda_stages or JOB_STAGES.get(stage).cuda(spec)
    options = {"num_cpus": config.stage_cpus, "num_gpus": config.cuda_gpus if cuda else 0, "max_retries": 0,
               "name": f"strata-{spec.job_id}-{stage}"}
    if cuda and config.gpu_resource:
        options["resources"] = {config.gpu_resource: 1}
    return options


def is_loopback(address: str | None) -> bool:
    host = (address or "").rsplit(":", 1)[0].strip("[]")
    return address is None or host in ("127.0.0.1", "localhost", "::1")


def connect(config: RayConfig) -> bool:
    """Start or join Ray in this process; -> True when this call did it (so the caller shuts it down)."""
    if is_loopback(config.address):
        for key, value in LOOPBACK_ENV.items():
            os.environ.setdefault(key, value)
    import ray

    if ray.is_initialized():  # one instance per process (a test session shares one)
        return False
    common = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if config.address is None:
        ray.init(address="local", num_cpus=config.num_cpus, num_gpus=None, object_store_memory=config.object_store_mb * 2**20,
                 _node_ip_address="127.0.0.1", **common)
    else:
        ray.init(address=config.address, **{k: v for k, v in common.items() if k != "include_dashboard"})
    return True


def ray_stage(spec: GenerateSpec, stage: str):
    """The Ray task of one stage: yields ("progress", label, fraction) ..., then ("stage_done", info) or
    ("error", message, traceback). The stage runs in a thread so its progress callbacks can be yielded."""
    messages: queue.Queue = queue.Queue()

    def work() -> None:
        try:
            messages.put(("stage_done", run_job_stages(spec, messages.put, names=[stage])[stage]))
        except Exception as exc:  # reported to the client as the job's error
            messages.put(("error", f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=5)))

    threading.Thread(target=work, name=f"strata-{stage}", daemon=True).start()
    while True:
        message = messages.get()
        yield message
        if message[0] != "progress":
            return


class RayJobRunner(JobRunner):
    runner = "ray"

    def __init__(self, store: Store, data_dir: Path, workers: int, max_queue: int, time_limit_s: float,
                 config: RayConfig = RayConfig()) -> None:
        super().__init__(store, data_dir, workers, max_queue, time_limit_s)
        config.validate()
        self.config = config
        self.owns_ray = False
        self.generators: dict[str, object] = {}  # job id -> its running stage task
        self.remote = None

    def start(self) -> None:
        self.owns_ray = connect(self.config)  # first: it sets the loopback switch that importing ray reads
        import ray

        self.remote = ray.remote(num_returns="streaming")(ray_stage)
        self._start_workers()

    async def stop(self) -> None:
        import ray

        await self._stop_workers()
        for generator in list(self.generators.values()):
            ray.cancel(generator, force=True)
        if self.owns_ray:
            ray.shutdown()

    def _kill(self, job_id: str) -> None:
        import ray

        generator = self.generators.get(job_id)
        if generator is not None:
            ray.cancel(generator, force=True)

    async def _attempt(self, spec: GenerateSpec, deadline: float) -> tuple:
        import ray

        infos: dict[str, dict] = {}
        for stage in JOB_STAGES.names():
            if spec.job_id in self.cancelled:
                return ("cancelled",)
            generator = self.remote.options(**stage_options(self.config, stage, spec)).remote(spec, stage)
            self.generators[spec.job_id] = generator
            try:
                outcome = await asyncio.wait_for(self._stream(spec, generator), max(deadline - time.monotonic(), 0.001))
            except asyncio.TimeoutError:
                ray.cancel(generator, force=True)
                return ("error", f"time limit of {self.time_limit_s:.0f} s exceeded")
            except asyncio.CancelledError:  # shutdown: the task never outlives its runner
                ray.cancel(generator, force=True)
                raise
            finally:
                self.generators.pop(spec.job_id, None)
            if outcome[0] != "stage_done":
                return outcome
            infos[stage] = outcome[1]
        return ("done", job_result(infos))

    async def _stream(self, spec: GenerateSpec, generator) -> tuple:
        from ray.exceptions import RayError, TaskCancelledError

        try:
            async for ref in generator:
                message = await ref
                if message[0] == "progress":
                    self._progress(spec.job_id, message[1], message[2])
                else:
                    return message
        except TaskCancelledError:
            if spec.job_id in self.cancelled:
                return ("cancelled",)
            return ("died", "the Ray task was cancelled")
        except RayError as exc:  # the worker died (killed, out of memory, its node lost)
            if spec.job_id in self.cancelled:
                return ("cancelled",)
            return ("died", f"the Ray worker died: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
        return ("died", "the Ray task ended without a result")
