"""Stage checkpoints (strata.pipeline.checkpoint): resume, input hashes, verification, two failures, and
the Ray resource requests of the real job stages (GPU placement tested as configuration: CI has no GPU)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from strata.api.config import RayConfig, ServerConfig
from strata.api.ray_runner import is_loopback, stage_options
from strata.bundle.atomic import write_bytes_atomic
from strata.pipeline.checkpoint import Stage, StageContext, StageFailed, StageOutput, StageRegistry, run_stage
from strata.pipeline.job_stages import JOB_STAGES, GenerateSpec, run_job_stages


class Counting:
    """Two stages: 'numbers' writes a file and keeps a list for 'total', which writes their sum."""

    def __init__(self, fail_total: int = 0) -> None:
        self.calls: list[str] = []
        self.fail_total = fail_total

    def numbers(self, ctx: StageContext) -> StageOutput:
        self.calls.append("numbers")
        values = list(range(ctx.spec.seed, ctx.spec.seed + 5))
        write_bytes_atomic(ctx.folder / "numbers.json", json.dumps(values).encode())
        return StageOutput({"count": len(values)}, result=values)

    def total(self, ctx: StageContext) -> StageOutput:
        self.calls.append("total")
        if self.fail_total:
            self.fail_total -= 1
            raise ValueError("total: the sum overflowed")
        write_bytes_atomic(ctx.folder / "out" / "total.txt", str(sum(ctx.result("numbers"))).encode())
        return StageOutput({"total": sum(ctx.result("numbers"))})

    def registry(self) -> StageRegistry:
        return StageRegistry([Stage("numbers", self.numbers, params=lambda spec: {"seed": spec.seed}), Stage("total", self.total)])


def spec_in(folder: Path, seed: int = 3) -> GenerateSpec:
    return GenerateSpec("j-000000000001", "s-000000000001", "", seed, 64, "procedural", str(folder))


def test_a_second_run_resumes_every_completed_stage(tmp_path: Path) -> None:
    job = Counting()
    infos = run_job_stages(spec_in(tmp_path), lambda m: None, registry=job.registry())
    assert infos == {"numbers": {"count": 5}, "total": {"total": 3 + 4 + 5 + 6 + 7}}
    record = json.loads((tmp_path / "stages" / "numbers.json").read_text())
    assert set(record["files"]) == {"numbers.json", "stages/numbers.pkl"} and record["attempts"] == 1
    messages: list[tuple] = []
    again = run_job_stages(spec_in(tmp_path), messages.append, registry=job.registry())  # a new process would do the same
    assert again == infos and job.calls == ["numbers", "total"]
    assert messages == [("progress", "numbers", 0.5), ("progress", "total", 1.0)]


def test_a_later_stage_reads_an_earlier_result_from_disk(tmp_path: Path) -> None:
    job = Counting()
    run_job_stages(spec_in(tmp_path), lambda m: None, names=["numbers"], registry=job.registry())
    (tmp_path / "stages" / "total.json").unlink(missing_ok=True)
    fresh = Counting()  # another process (a Ray task) runs the next stage: the result comes from stages/numbers.pkl
    assert run_job_stages(spec_in(tmp_path), lambda m: None, names=["total"], registry=fresh.registry()) == {"total": {"total": 25}}
    assert fresh.calls == ["total"]


def test_changed_inputs_or_files_rerun_what_depends_on_them(tmp_path: Path) -> None:
    job = Counting()
    run_job_stages(spec_in(tmp_path), lambda m: None, registry=job.registry())
    run_job_stages(spec_in(tmp_path, seed=10), lambda m: None, registry=job.registry())  # new params: both stages again
    assert job.calls == ["numbers", "total"] * 2
    assert (tmp_path / "out" / "total.txt").read_text() == str(sum(range(10, 15)))
    (tmp_path / "out" / "total.txt").write_text("tampered")  # an output no longer matching its record
    run_job_stages(spec_in(tmp_path, seed=10), lambda m: None, registry=job.registry())
    assert job.calls[-1] == "total" and job.calls.count("numbers") == 2
    (tmp_path / "numbers.json").write_text("[1]")  # an earlier stage's file changed: it runs again; what follows
    run_job_stages(spec_in(tmp_path, seed=10), lambda m: None, registry=job.registry())  # sees the same content: kept
    assert job.calls[-2:] == ["total", "numbers"]
    assert json.loads((tmp_path / "numbers.json").read_text()) == list(range(10, 15))


def test_a_stage_failing_twice_fails_with_its_error(tmp_path: Path) -> None:
    job = Counting(fail_total=1)  # fails once, then works: one retry
    assert run_job_stages(spec_in(tmp_path), lambda m: None, registry=job.registry())["total"] == {"total": 25}
    assert json.loads((tmp_path / "stages" / "total.json").read_text())["attempts"] == 2
    other = tmp_path / "other"
    job = Counting(fail_total=5)
    with pytest.raises(StageFailed) as failed:
        run_job_stages(spec_in(other), lambda m: None, registry=job.registry())
    assert str(failed.value) == "stage 'total' failed twice: ValueError: total: the sum overflowed"
    assert job.calls == ["numbers", "total", "total"]
    with pytest.raises(StageFailed):  # a resumed job does not try it a third time
        run_job_stages(spec_in(other), lambda m: None, registry=job.registry())
    assert job.calls.count("total") == 2


def test_a_stage_whose_process_died_twice_is_not_tried_again(tmp_path: Path) -> None:
    job = Counting()
    registry = job.registry()
    ctx = StageContext(spec_in(tmp_path), tmp_path, registry, lambda m: None)
    run_stage(ctx, registry.get("numbers"))

    def killed(ctx: StageContext) -> StageOutput:
        raise SystemExit  # what the record sees of a process killed mid-stage: begun, never ended

    dying = StageRegistry([registry.get("numbers"), Stage("total", killed)])
    for _ in range(2):
        with pytest.raises(SystemExit):
            run_job_stages(spec_in(tmp_path), lambda m: None, registry=dying)
    with pytest.raises(StageFailed, match="stage 'total' failed twice: its worker process died during it"):
        run_job_stages(spec_in(tmp_path), lambda m: None, registry=job.registry())
    assert "total" not in job.calls


def test_registering_a_stage_is_one_line_and_checked() -> None:
    job = Counting()
    registry = job.registry()
    registry.register(Stage("double", lambda ctx: StageOutput(result=[2 * v for v in ctx.result("numbers")]), provides="numbers"),
                      after="numbers")
    assert registry.names() == ["numbers", "double", "total"]
    spans = registry.spans()
    assert spans["numbers"] == (0.0, 1 / 3) and spans["total"][1] == 1.0
    with pytest.raises(ValueError, match="already registered"):
        registry.register(Stage("total", job.total))
    with pytest.raises(ValueError, match="no stage 'nope' to follow"):
        registry.register(Stage("later", job.total), after="nope")
    with pytest.raises(ValueError, match="lower-case"):
        registry.register(Stage("Bad-Name", job.total))


def test_a_provider_stage_replaces_the_result_later_stages_read(tmp_path: Path) -> None:
    job = Counting()
    registry = job.registry()
    registry.register(Stage("double", lambda ctx: StageOutput(result=[2 * v for v in ctx.result("numbers")]), provides="numbers"),
                      after="numbers")
    assert run_job_stages(spec_in(tmp_path), lambda m: None, registry=registry)["total"] == {"total": 50}


def test_cuda_stages_ask_ray_for_a_gpu_and_cpu_stages_do_not() -> None:
    assert JOB_STAGES.names() == ["panorama", "layered", "scene"]
    offline = spec_in(Path("/nonexistent"))
    learned = GenerateSpec("j-000000000002", "s-000000000002", "a room", 1, 2048, "diffusion", "/nonexistent",
                           models={"depth": {"device": "cuda:0"}})
    config = RayConfig()
    for stage in JOB_STAGES.names():
        assert stage_options(config, stage, offline)["num_gpus"] == 0
        assert stage_options(config, stage, offline)["num_cpus"] == 1.0 and stage_options(config, stage, offline)["max_retries"] == 0
    assert [stage_options(config, s, learned)["num_gpus"] for s in JOB_STAGES.names()] == [1.0, 1.0, 0]
    custom = RayConfig(stage_cpus=2, cuda_gpus=0.5, cuda_stages=("scene",), gpu_resource="A100")
    options = stage_options(custom, "scene", offline)
    assert (options["num_cpus"], options["num_gpus"], options["resources"]) == (2, 0.5, {"A100": 1})
    assert "resources" not in stage_options(custom, "layered", offline)


@pytest.mark.parametrize("config,field", [
    (ServerConfig(runner="celery"), "runner"),
    (ServerConfig(ray=RayConfig(cuda_stages=("fit",))), "ray.cuda_stages"),
    (ServerConfig(ray=RayConfig(cuda_gpus=-1)), "ray.cuda_gpus"),
    (ServerConfig(ray=RayConfig(object_store_mb=10)), "ray.object_store_mb"),
])
def test_bad_runner_settings_name_the_field(config: ServerConfig, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        config.validate()


def test_only_loopback_addresses_keep_ray_on_loopback() -> None:
    assert is_loopback(None) and is_loopback("127.0.0.1:6379") and is_loopback("localhost:1") and is_loopback("[::1]:6379")
    assert not is_loopback("10.0.0.5:6379") and not is_loopback("head.cluster:6379")
