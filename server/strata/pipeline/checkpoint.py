"""Stage checkpoints: a job's stages as units of work that a crashed or retried job resumes from.

Each stage writes its files into the scene folder (every file atomically: temp file + rename), then its
record ``stages/<name>.json``: the content hash of its inputs (its own parameters and the hashes of
every file the earlier stages wrote), the sha256 of each file it wrote, what it reports (``info``) and
its attempts. The record is written last, so a stage with a record is complete; a stage without one
(killed, failed) runs again and overwrites what it had half written. A stage's in-memory result, when
a later stage needs it, is kept as ``stages/<name>.pkl`` (one of its hashed files: it is loaded only
when its hash matches the record, so a torn or foreign file is never unpickled).

Attempts are counted in the record before a stage starts, so a stage that kills its process (out of
memory, a native crash, the server killed with kill -9) counts too: a stage is tried ``max_attempts``
times, then the job fails with that stage's error.

Adding a stage is one line: ``JOB_STAGES.register(Stage("superres", run_superres, provides="layered"),
after="layered")`` (``strata.pipeline.job_stages``).
"""

from __future__ import annotations

import hashlib
import json
import pickle
import secrets
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..bundle.atomic import write_bytes_atomic

RECORDS = "stages"  # the records' folder inside the scene folder
MAX_ATTEMPTS = 2


class StageFailed(Exception):
    """A stage failed ``max_attempts`` times; the message is its last error."""

    def __init__(self, stage: str, attempts: int, error: str) -> None:
        super().__init__(f"stage '{stage}' failed {'twice' if attempts == 2 else f'{attempts} times'}: {error}")
        self.stage, self.attempts, self.error = stage, attempts, error


@dataclass(frozen=True)
class StageOutput:
    info: dict = field(default_factory=dict)  # JSON: what the job reports (merged into the job's result)
    result: Any = None  # picklable, kept for later stages (StageContext.result); None: nothing to keep


@dataclass(frozen=True)
class Stage:
    name: str  # [a-z_]+, unique in its registry; also the record's file name
    run: Callable[["StageContext"], StageOutput]  # writes its files into ctx.folder
    params: Callable[[Any], Any] = lambda spec: {}  # what its output depends on besides earlier stages (JSON-able)
    provides: str = ""  # the key later stages read its result by (StageContext.result); "" = its name
    cuda: Callable[[Any], bool] = lambda spec: False  # True: it needs a GPU for this job (Ray asks for one)
    span: float = 1.0  # its share of the job's progress bar (relative to the other stages)

    @property
    def key(self) -> str:
        return self.provides or self.name


class StageRegistry:
    """The ordered stages of a job."""

    def __init__(self, stages: list[Stage] | None = None) -> None:
        self.stages: list[Stage] = []
        for stage in stages or []:
            self.register(stage)

    def register(self, stage: Stage, after: str | None = None) -> Stage:
        if not stage.name.replace("_", "").isalpha() or not stage.name.islower():
            raise ValueError(f"stage name {stage.name!r} must be lower-case letters and '_'")
        if any(s.name == stage.name for s in self.stages):
            raise ValueError(f"stage {stage.name!r} is already registered")
        names = [s.name for s in self.stages]
        if after is not None and after not in names:
            raise ValueError(f"stage {stage.name!r}: no stage {after!r} to follow (stages: {', '.join(names)})")
        self.stages.insert(names.index(after) + 1 if after is not None else len(names), stage)
        return stage

    def names(self) -> list[str]:
        return [s.name for s in self.stages]

    def get(self, name: str) -> Stage:
        for stage in self.stages:
            if stage.name == name:
                return stage
        raise KeyError(f"no stage {name!r} (stages: {', '.join(self.names())})")

    def spans(self) -> dict[str, tuple[float, float]]:
        """Each stage's [start, end) of the job's progress, in order."""
        total, at, out = sum(s.span for s in self.stages) or 1.0, 0.0, {}
        for s in self.stages:
            out[s.name] = (at / total, (at + s.span) / total)
            at += s.span
        return out


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def canonical_hash(value: Any) -> str:
    """sha256 of a JSON rendering with sorted keys (dataclasses and paths by their str form)."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str, separators=(",", ":")).encode()).hexdigest()


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under the folder except the records: relative path -> (size, mtime_ns)."""
    out = {}
    for path in folder.rglob("*"):
        rel = path.relative_to(folder).as_posix()
        if path.is_file() and not rel.startswith(f"{RECORDS}/") and ".tmp" not in path.name:
            st = path.stat()
            out[rel] = (st.st_size, st.st_mtime_ns)
    return out


class StageJournal:
    """The records of one scene folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    def _path(self, name: str) -> Path:
        return self.folder / RECORDS / f"{name}.json"

    def load(self, name: str) -> dict | None:
        try:
            return json.loads(self._path(name).read_text())
        except (FileNotFoundError, json.JSONDecodeError):  # a torn record cannot exist (atomic); a foreign one is ignored
            return None

    def _write(self, name: str, record: dict) -> None:
        write_bytes_atomic(self._path(name), (json.dumps(record, indent=1, sort_keys=True) + "\n").encode())

    def expected_files(self, registry: StageRegistry, upto: str) -> dict[str, str]:
        """The files the completed stages before ``upto`` wrote, each with the hash its newest writer recorded."""
        files: dict[str, str] = {}
        for stage in registry.stages:
            if stage.name == upto:
                break
            record = self.load(stage.name)
            if record is not None and record.get("status") == "done":
                files.update(record["files"])
        return files

    def verified(self, record: dict, later_files: dict[str, str]) -> bool:
        """Every file the record names is on disk with its hash (unless a later completed stage rewrote it)."""
        for rel, digest in record["files"].items():
            path = self.folder / rel
            if not path.is_file() or file_sha256(path) != later_files.get(rel, digest):
                return False
        return True


class StageContext:
    """What a running stage sees: the job's spec, its folder, progress, and earlier stages' results."""

    def __init__(self, spec: Any, folder: Path, registry: StageRegistry, send: Callable[[tuple], None]) -> None:
        self.spec, self.folder, self.registry, self.send = spec, Path(folder), registry, send
        self.journal = StageJournal(self.folder)
        self.results: dict[str, Any] = {}
        self.stage = ""

    def progress(self, label: str, fraction: float) -> None:
        """``fraction`` of the current stage done; ``label`` is what the progress bar names (e.g. "depth")."""
        lo, hi = self.registry.spans()[self.stage]
        self.send(("progress", label, round(lo + (hi - lo) * min(max(fraction, 0.0), 1.0), 4)))

    def result(self, key: str) -> Any:
        """The in-memory result of the newest completed stage that provides ``key``."""
        if key in self.results:
            return self.results[key]
        for stage in reversed(self.registry.stages):
            record = self.journal.load(stage.name)
            if stage.key == key and record is not None and record.get("status") == "done" and record.get("result"):
                path = self.folder / record["result"]
                if file_sha256(path) != record["files"][record["result"]]:
                    raise StageFailed(stage.name, 0, f"{record['result']} does not match its record")
                with open(path, "rb") as f:
                    self.results[key] = pickle.load(f)  # our own file, verified against the record's hash
                return self.results[key]
        raise KeyError(f"no completed stage provides {key!r}")


def inputs_hash(ctx: StageContext, stage: Stage) -> str:
    return canonical_hash({"stage": stage.name, "params": stage.params(ctx.spec),
                           "files": ctx.journal.expected_files(ctx.registry, stage.name)})


def run_stage(ctx: StageContext, stage: Stage, max_attempts: int = MAX_ATTEMPTS) -> dict:
    """Run ``stage`` unless its record says it is complete for these inputs; -> its info.
    Raises StageFailed once it has failed ``max_attempts`` times (across processes and restarts)."""
    ctx.stage = stage.name
    digest = inputs_hash(ctx, stage)
    while True:
        record = ctx.journal.load(stage.name)
        if record is not None and record.get("inputs") == digest and record.get("status") == "done":
            later = {}
            for s in ctx.registry.stages[ctx.registry.names().index(stage.name) + 1:]:
                r = ctx.journal.load(s.name)
                if r is not None and r.get("status") == "done":
                    later.update(r["files"])
            if ctx.journal.verified(record, later):
                ctx.progress(stage.name, 1.0)
                return record["info"]
        attempts = record["attempts"] if record is not None and record.get("inputs") == digest and record.get("status") != "done" else 0
        if attempts >= max_attempts:
            raise StageFailed(stage.name, attempts, record.get("error") or "its worker process died during it")
        owner = secrets.token_hex(8)
        ctx.journal._write(stage.name, {"stage": stage.name, "inputs": digest, "status": "running", "attempts": attempts + 1,
                                        "owner": owner, "error": record.get("error") if record else None, "started": time.time()})
        before = _snapshot(ctx.folder)
        start = time.perf_counter()
        try:
            out = stage.run(ctx)
        except Exception as exc:  # counted; tried again below until max_attempts
            ctx.journal._write(stage.name, {"stage": stage.name, "inputs": digest, "status": "failed", "attempts": attempts + 1,
                                            "owner": owner, "error": f"{type(exc).__name__}: {exc}"})
            continue
        result_file = ""
        if out.result is not None:
            result_file = f"{RECORDS}/{stage.name}.pkl"
            write_bytes_atomic(ctx.folder / result_file, pickle.dumps(out.result, protocol=pickle.HIGHEST_PROTOCOL))
            ctx.results[stage.key] = out.result
        after = _snapshot(ctx.folder)
        written = sorted(rel for rel, st in after.items() if before.get(rel) != st)
        if result_file:
            written.append(result_file)
        current = ctx.journal.load(stage.name)
        if current is None or current.get("owner") != owner:
            raise StageFailed(stage.name, attempts + 1, "another worker took this stage over (a restarted server resumed the job)")
        ctx.journal._write(stage.name, {"stage": stage.name, "inputs": digest, "status": "done", "attempts": attempts + 1,
                                        "owner": owner, "files": {rel: file_sha256(ctx.folder / rel) for rel in written},
                                        "result": result_file, "info": out.info,
                                        "seconds": round(time.perf_counter() - start, 3)})
        ctx.progress(stage.name, 1.0)
        return out.info
