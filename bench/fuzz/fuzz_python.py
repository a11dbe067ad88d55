"""One Python parser under one fuzz engine, bounded in inputs, time and memory (run by bench/fuzz/run.py).

    fuzz_python.py TARGET --engine atheris|mutate --runs N --seconds S --rss-mb M --out DIR

``atheris``: coverage-guided (libFuzzer through atheris; strata's modules instrumented on import), from
the target's seeds. ``mutate``: the test suite's byte mutator (overwrite, delete, insert, 32-bit words)
on the same seeds, many more mutations per input than the tests can afford. Every input that raises
anything but the target's own refusal is a finding: its bytes are saved under DIR/findings/TARGET/ by
the signature (exception type and innermost strata frame), and the run goes on, so one bug does not
hide the next. DIR/TARGET-ENGINE.json gets the counts.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def signature(exc: BaseException) -> str:
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if "/strata/" in f.filename] or traceback.extract_tb(exc.__traceback__)
    where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else "?"
    return f"{type(exc).__name__} at {where}"


class Recorder:
    def __init__(self, target, out: Path, engine: str):
        self.target, self.out, self.engine = target, out, engine
        self.inputs = self.refused = 0
        self.findings: dict[str, dict] = {}
        self.start = time.perf_counter()

    def run(self, data: bytes) -> None:
        self.inputs += 1
        try:
            self.target.call(data)
        except self.target.refusals:
            self.refused += 1
        except (Exception, RecursionError, MemoryError) as exc:  # noqa: BLE001 -- every other exception is the finding
            sig = signature(exc)
            row = self.findings.setdefault(sig, {"signature": sig, "count": 0, "message": str(exc)[:200]})
            row["count"] += 1
            if row["count"] == 1:
                folder = self.out / "findings" / self.target.name
                folder.mkdir(parents=True, exist_ok=True)
                name = hashlib.sha1(sig.encode()).hexdigest()[:12] + ".bin"
                (folder / name).write_bytes(data)
                row["file"] = str(folder / name)
                self.save()
        if self.inputs % 5000 == 0:
            self.save()

    def save(self) -> None:
        row = {"target": self.target.name, "engine": self.engine, "inputs": self.inputs, "refused": self.refused,
               "accepted": self.inputs - self.refused - sum(f["count"] for f in self.findings.values()),
               "seconds": round(time.perf_counter() - self.start, 1), "findings": list(self.findings.values())}
        tmp = self.out / f".{self.target.name}-{self.engine}.json"
        tmp.write_text(json.dumps(row, indent=1) + "\n")
        os.replace(tmp, self.out / f"{self.target.name}-{self.engine}.json")


def mutated(rng, data: bytes) -> bytes:
    import numpy as np

    buf = bytearray(data)
    for _ in range(int(rng.integers(1, 9))):
        kind, pos = int(rng.integers(0, 5)), int(rng.integers(0, max(len(buf), 1)))
        if kind == 0 and buf:
            buf[pos % len(buf)] = int(rng.integers(0, 256))
        elif kind == 1:
            del buf[pos:pos + int(rng.integers(1, 64))]
        elif kind == 2:
            buf[pos:pos] = rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8).tobytes()
        elif kind == 3 and len(buf) >= 4:
            at = min(pos, len(buf) - 4)
            buf[at:at + 4] = int(rng.choice([0, 1, 0x7FFFFFFF, 0xFFFFFFFF, int(rng.integers(0, 2**32))])).to_bytes(4, "little")
        elif buf:  # a copied span (repeats a record, a header field, a JSON key)
            n = int(rng.integers(1, 64))
            buf[pos:pos] = buf[int(rng.integers(0, len(buf))):][:n]
    return bytes(buf)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("target")
    ap.add_argument("--engine", choices=("atheris", "mutate"), default="atheris")
    ap.add_argument("--runs", type=int, default=100_000)
    ap.add_argument("--seconds", type=int, default=900)
    ap.add_argument("--rss-mb", type=int, default=3072)
    ap.add_argument("--max-len", type=int, default=65536)
    ap.add_argument("--out", type=Path, default=Path("bench/results/fuzz"))
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.engine == "atheris":
        import atheris

        with atheris.instrument_imports(include=["strata"]):
            from targets import load_targets
            targets = load_targets()
    else:
        from targets import load_targets
        targets = load_targets()
        limit = args.rss_mb * 2**20  # the address space, bounded (libFuzzer's -rss_limit_mb does it for atheris)
        resource.setrlimit(resource.RLIMIT_AS, (limit * 4, limit * 4))  # numpy / zstd reserve more than they touch
    target = targets[args.target]
    rec = Recorder(target, args.out, args.engine)
    if args.engine == "mutate":
        import numpy as np

        rng = np.random.default_rng(args.seed)
        deadline = time.perf_counter() + args.seconds
        while rec.inputs < args.runs and time.perf_counter() < deadline:
            rec.run(mutated(rng, target.seeds[rec.inputs % len(target.seeds)]))
        rec.save()
        return
    corpus = Path(__file__).resolve().parents[2] / ".cache" / "fuzz" / "corpus" / args.target  # grows with what libFuzzer keeps
    corpus.mkdir(parents=True, exist_ok=True)
    for i, seed in enumerate(target.seeds):
        (corpus / f"seed-{i}").write_bytes(seed)
    atheris.Setup([sys.argv[0], str(corpus), f"-runs={args.runs}", f"-max_total_time={args.seconds}",
                   f"-rss_limit_mb={args.rss_mb}", f"-max_len={args.max_len}", "-timeout=30", f"-seed={args.seed}",
                   "-print_final_stats=1"], rec.run)
    import atexit
    atexit.register(rec.save)
    try:
        atheris.Fuzz()
    finally:
        rec.save()


if __name__ == "__main__":
    main()
