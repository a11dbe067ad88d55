"""The viewer's edit round trip on loopback (run: .venv/bin/python bench/edit_roundtrip.py): drag release ->
the server's recomposed revision drawn, in the same headless Chromium the browser tests use (SwiftShader:
software WebGPU on the CPU). A real `strata serve` holds the editing tests' scene (e2e/fixtures/edit_scene.py:
a room with its support planes, a crate with a contact shadow); bench/edit_roundtrip.mjs drags the crate
back and forth and then undoes, and the viewer records each round trip and the part spent waiting for the
server (its recomposition: placement, shadow re-bake, atomic writes). The rest is the viewer's: the changed
files' ETags (HEAD), the new shadow file fetched and decoded, the frame drawn.
Writes bench/results/edit_roundtrip.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_meta import machine  # noqa: E402
from viewer_render import free_port, wait_for_health  # noqa: E402  (one way to start and wait for strata serve)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
DRAGS = int(os.environ.get("STRATA_BENCH_DRAGS", "20"))
UNDOS = int(os.environ.get("STRATA_BENCH_UNDOS", "8"))


def stats(v: list[float]) -> dict:
    a = np.asarray(v, np.float64)
    return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)), "min_ms": float(a.min()), "max_ms": float(a.max())}


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="strata-bench-edit-") as tmp:
        subprocess.run([sys.executable, str(ROOT / "e2e" / "fixtures" / "edit_scene.py"), "make", tmp], check=True, stdout=subprocess.DEVNULL)
        meta = json.loads((Path(tmp) / "edit-scenes.json").read_text())
        port = free_port()
        server = subprocess.Popen([str(ROOT / ".venv" / "bin" / "strata"), "serve", "--port", str(port), "--data-dir", tmp],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            wait_for_health(port, server)
            out = subprocess.run(["node", str(ROOT / "bench" / "edit_roundtrip.mjs"), f"http://127.0.0.1:{port}", meta["scenes"]["drag"],
                                  json.dumps(meta["pose"]), str(meta["width"]), str(meta["height"]), str(DRAGS), str(UNDOS)],
                                 cwd=ROOT, capture_output=True, text=True, timeout=1800)
        finally:
            server.terminate()
            server.wait()
    if out.returncode != 0:
        sys.exit(f"edit benchmark failed:\n{out.stderr}")
    lines = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    environment = next(x["environment"] for x in lines if "environment" in x)  # read from the page: browser, adapter
    run = next(x for x in lines if "environment" not in x)
    trips, server_ms = run["roundTrips"], run["serverTimes"]
    client = [t - s for t, s in zip(trips, server_ms)]
    kinds = {"drag": slice(0, DRAGS), "undo": slice(DRAGS, DRAGS + UNDOS)}
    applied = run["applyTimes"]
    rows = {k: {"count": len(trips[s]), "round_trip": stats(trips[s]), "server": stats(server_ms[s]), "viewer": stats(client[s]),
                "viewer_etags": stats([a["tags"] for a in applied[s]]), "viewer_files": stats([a["files"] for a in applied[s]]),
                "viewer_frame": stats([a["frame"] for a in applied[s]])} for k, s in kinds.items()}
    rows["idle_frame"] = {"count": len(run["idleFrames"]), "frame": stats(run["idleFrames"])}
    for k, r in rows.items():
        if k == "idle_frame":
            print(f"a frame with nothing edited (viewer.frame()): median {r['frame']['median_ms']:.0f} ms")
            continue
        print(f"{k:>5} x{r['count']}: round trip median {r['round_trip']['median_ms']:.0f} ms (p90 {r['round_trip']['p90_ms']:.0f}),"
              f" server {r['server']['median_ms']:.0f} ms, viewer {r['viewer']['median_ms']:.0f} ms (ETags {r['viewer_etags']['median_ms']:.0f},"
              f" files {r['viewer_files']['median_ms']:.0f}, frame {r['viewer_frame']['median_ms']:.0f})")
    RESULTS.mkdir(parents=True, exist_ok=True)
    report = {"benchmark": "edit_roundtrip", "canvas": [meta["width"], meta["height"]], "drags": DRAGS, "undos": UNDOS,
              "final_revision": run["revision"], "messages": run["messages"],
              "device": environment, "machine": machine(),
              "note": "loopback; round trip = drag release (or Ctrl+Z) -> the server's revision drawn (the viewer's own clock); server = PATCH / undo sent -> answer;"
                      " viewer = the rest (ETag checks, the re-baked shadow file fetched and decoded, the frame); idle_frame = viewer.frame() with nothing changed. Shared 2-core machine: noisy.",
              "rows": rows, "raw": {"round_trip_ms": trips, "server_ms": server_ms, "viewer_apply_ms": applied}}
    (RESULTS / "edit_roundtrip.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
