"""The fuzz bench's Python half (``make fuzz``): every parser under atheris (coverage-guided) and the byte
mutator, >= 100 k inputs each, one process per (parser, engine), bounded in inputs, seconds and memory.

    .venv/bin/python bench/fuzz/run.py [--runs 100000] [--seconds 900] [--targets spz,ply,...]

-> bench/results/fuzz_python.json: per parser and engine the inputs run, refused, accepted, findings
(saved inputs under bench/results/fuzz/findings/), libFuzzer's coverage (edges, features), seconds;
with the commit, os.cpu_count() and the atheris version, read at run time. Not part of ``make test``:
each finding, once fixed, is copied to tests/fuzz_vectors/<parser>/ and replayed by
tests/test_fuzz_regressions.py.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
from run_meta import machine  # noqa: E402
from targets import load_targets  # noqa: E402

FINAL = re.compile(r"#(\d+)\s+(?:DONE|pulse|NEW|REDUCE|INITED)\s+cov: (\d+) ft: (\d+)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=100_000)
    ap.add_argument("--seconds", type=int, default=900, help="per parser and engine")
    ap.add_argument("--rss-mb", type=int, default=3072)
    ap.add_argument("--targets", default=",".join(load_targets()))
    ap.add_argument("--engines", default="atheris,mutate")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    work = args.out / "fuzz"
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    result = {"bench": "fuzz_python", "machine": machine(),
              "atheris": metadata.version("atheris"), "runs_asked": args.runs, "seconds_limit": args.seconds,
              "rss_limit_mb": args.rss_mb, "rows": rows}
    for name in args.targets.split(","):
        for engine in args.engines.split(","):
            start = time.perf_counter()
            proc = subprocess.run([sys.executable, str(HERE / "fuzz_python.py"), name, "--engine", engine, "--runs", str(args.runs),
                                   "--seconds", str(args.seconds), "--rss-mb", str(args.rss_mb), "--out", str(work)],
                                  capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"})
            row_file = work / f"{name}-{engine}.json"
            row = json.loads(row_file.read_text()) if row_file.exists() else {"target": name, "engine": engine, "inputs": 0}
            cov = FINAL.findall(proc.stderr)
            executed = re.search(r"stat::number_of_executed_units:\s*(\d+)", proc.stderr)
            if executed:  # libFuzzer's own count (the recorder saves every 5000)
                row["inputs"] = max(row["inputs"], int(executed.group(1)))
            if cov:
                row["coverage_edges"], row["coverage_features"] = int(cov[-1][1]), int(cov[-1][2])
            row["exit"] = proc.returncode
            row["wall_seconds"] = round(time.perf_counter() - start, 1)
            if proc.returncode not in (0,):  # libFuzzer's own stop (out of memory, a timeout, a native crash)
                row["stopped"] = proc.stderr.strip().splitlines()[-12:]
            rows.append(row)
            print(f"{name:10s} {engine:8s} {row['inputs']:>8d} inputs  {len(row.get('findings', []))} findings  "
                  f"{row.get('coverage_edges', '-')} edges  {row['wall_seconds']} s", flush=True)
            tmp = args.out / ".fuzz_python.json.tmp"
            tmp.write_text(json.dumps(result, indent=1) + "\n")
            os.replace(tmp, args.out / "fuzz_python.json")


if __name__ == "__main__":
    main()
