"""SQLite (WAL) index of scenes and jobs, plus each job's event log (for reconnect-safe SSE).

Content files live in the data folder, written atomically by the pipeline; a scene's row
points at them only once the job that wrote them has finished.
"""

from __future__ import annotations

import json
import secrets
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path

SCHEMA = """
CREATE TABLE IF NOT EXISTS scenes (
    id TEXT PRIMARY KEY,
    prompt TEXT NOT NULL,
    seed INTEGER NOT NULL,
    settings TEXT NOT NULL,          -- JSON: backend, width, ...
    status TEXT NOT NULL,            -- pending | ready | failed
    revision INTEGER NOT NULL DEFAULT 0,
    created_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE,
    kind TEXT NOT NULL,              -- generate | import
    status TEXT NOT NULL,            -- queued | running | done | failed | cancelled
    stage TEXT NOT NULL DEFAULT '',
    progress REAL NOT NULL DEFAULT 0,
    error TEXT,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS job_events (
    job_id TEXT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    seq INTEGER NOT NULL,
    payload TEXT NOT NULL,
    PRIMARY KEY (job_id, seq)
);
CREATE TABLE IF NOT EXISTS edits (
    scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE,
    revision INTEGER NOT NULL,       -- the revision this batch produced
    seq INTEGER NOT NULL,            -- order inside the batch
    body TEXT NOT NULL,              -- JSON, validated
    undone_at INTEGER,               -- the revision that undid this batch, or NULL
    created_at REAL NOT NULL,
    PRIMARY KEY (scene_id, revision, seq)
);
CREATE INDEX IF NOT EXISTS scenes_by_time ON scenes(created_at DESC);
"""

JOB_STATES = ("queued", "running", "done", "failed", "cancelled")
FINAL_STATES = ("done", "failed", "cancelled")


def new_id(prefix: str) -> str:
    """Server-generated ids only: lower-case, URL- and path-safe (matches the manifest's id pattern)."""
    return f"{prefix}-{secrets.token_hex(6)}"


@dataclass
class Job:
    id: str
    scene_id: str
    kind: str
    status: str
    stage: str
    progress: float
    error: str | None
    created_at: float
    updated_at: float

    def public(self) -> dict:
        return {"job_id": self.id, "scene_id": self.scene_id, "kind": self.kind, "status": self.status,
                "stage": self.stage, "progress": round(self.progress, 4), "error": self.error,
                "created_at": self.created_at, "updated_at": self.updated_at}


class Store:
    """One connection, used from the event loop thread only (the jobs run in other processes)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(path, isolation_level=None)  # autocommit; explicit transactions below
        self.db.row_factory = sqlite3.Row
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")  # a reported-saved row survives a power cut
        self.db.execute("PRAGMA foreign_keys=ON")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    # ------------------------------------------------------------------ scenes

    def create_scene_and_job(self, prompt: str, seed: int, settings: dict) -> tuple[str, str]:
        scene_id, job_id, now = new_id("s"), new_id("j"), time.time()
        with self.db:
            self.db.execute("BEGIN")
            self.db.execute("INSERT INTO scenes (id, prompt, seed, settings, status, created_at) VALUES (?, ?, ?, ?, 'pending', ?)",
                            (scene_id, prompt, seed, json.dumps(settings), now))
            self.db.execute("INSERT INTO jobs (id, scene_id, kind, status, created_at, updated_at) VALUES (?, ?, 'generate', 'queued', ?, ?)",
                            (job_id, scene_id, now, now))
        return scene_id, job_id

    def scene(self, scene_id: str) -> dict | None:
        row = self.db.execute("SELECT * FROM scenes WHERE id = ?", (scene_id,)).fetchone()
        return None if row is None else self._scene(row)

    def scenes(self, limit: int, offset: int) -> tuple[list[dict], int]:
        rows = self.db.execute("SELECT * FROM scenes ORDER BY created_at DESC, id LIMIT ? OFFSET ?", (limit, offset)).fetchall()
        total = self.db.execute("SELECT COUNT(*) FROM scenes").fetchone()[0]
        return [self._scene(r) for r in rows], total

    def set_scene_status(self, scene_id: str, status: str) -> None:
        self.db.execute("UPDATE scenes SET status = ? WHERE id = ?", (status, scene_id))

    def set_revision(self, scene_id: str, revision: int) -> None:
        self.db.execute("UPDATE scenes SET revision = ? WHERE id = ?", (revision, scene_id))

    def active_edits(self, scene_id: str) -> list[dict]:
        rows = self.db.execute("SELECT body FROM edits WHERE scene_id = ? AND undone_at IS NULL ORDER BY revision, seq",
                               (scene_id,)).fetchall()
        return [json.loads(r["body"]) for r in rows]

    def commit_edits(self, scene_id: str, expected: int, bodies: list[dict]) -> int:
        """Append one batch as revision expected + 1, atomically; -1 if the revision moved meanwhile."""
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            current = self.db.execute("SELECT revision FROM scenes WHERE id = ?", (scene_id,)).fetchone()["revision"]
            if current != expected:
                return -1
            now = time.time()
            for seq, body in enumerate(bodies):
                self.db.execute("INSERT INTO edits (scene_id, revision, seq, body, created_at) VALUES (?, ?, ?, ?, ?)",
                                (scene_id, expected + 1, seq, json.dumps(body), now))
            self.db.execute("UPDATE scenes SET revision = ? WHERE id = ?", (expected + 1, scene_id))
        return expected + 1

    def undo_last(self, scene_id: str, expected: int) -> int | None:
        """Mark the newest active batch undone as revision expected + 1; None if there is none, -1 on a race."""
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            current = self.db.execute("SELECT revision FROM scenes WHERE id = ?", (scene_id,)).fetchone()["revision"]
            if current != expected:
                return -1
            row = self.db.execute("SELECT MAX(revision) FROM edits WHERE scene_id = ? AND undone_at IS NULL", (scene_id,)).fetchone()
            if row[0] is None:
                return None
            self.db.execute("UPDATE edits SET undone_at = ? WHERE scene_id = ? AND revision = ?", (expected + 1, scene_id, row[0]))
            self.db.execute("UPDATE scenes SET revision = ? WHERE id = ?", (expected + 1, scene_id))
        return expected + 1

    def edited_scenes(self) -> list[tuple[str, int]]:
        return [(r["id"], r["revision"]) for r in self.db.execute(
            "SELECT id, revision FROM scenes WHERE id IN (SELECT DISTINCT scene_id FROM edits)").fetchall()]

    def job_ids_of(self, scene_id: str) -> list[str]:
        return [r["id"] for r in self.db.execute("SELECT id FROM jobs WHERE scene_id = ?", (scene_id,)).fetchall()]

    def delete_scene(self, scene_id: str) -> bool:
        return self.db.execute("DELETE FROM scenes WHERE id = ?", (scene_id,)).rowcount > 0

    @staticmethod
    def _scene(row: sqlite3.Row) -> dict:
        return {"scene_id": row["id"], "prompt": row["prompt"], "seed": row["seed"], "settings": json.loads(row["settings"]),
                "status": row["status"], "revision": row["revision"], "created_at": row["created_at"]}

    # ------------------------------------------------------------------ jobs

    def job(self, job_id: str) -> Job | None:
        row = self.db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else Job(**dict(row))

    def update_job(self, job_id: str, **fields) -> Job:
        fields["updated_at"] = time.time()
        names = ", ".join(f"{k} = ?" for k in fields)
        self.db.execute(f"UPDATE jobs SET {names} WHERE id = ?", (*fields.values(), job_id))
        job = self.job(job_id)
        assert job is not None
        return job

    def add_event(self, job_id: str, payload: dict) -> int:
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            seq = self.db.execute("SELECT COALESCE(MAX(seq), 0) + 1 FROM job_events WHERE job_id = ?", (job_id,)).fetchone()[0]
            self.db.execute("INSERT INTO job_events (job_id, seq, payload) VALUES (?, ?, ?)", (job_id, seq, json.dumps(payload)))
        return seq

    def events_after(self, job_id: str, seq: int) -> list[tuple[int, dict]]:
        rows = self.db.execute("SELECT seq, payload FROM job_events WHERE job_id = ? AND seq > ? ORDER BY seq", (job_id, seq)).fetchall()
        return [(r["seq"], json.loads(r["payload"])) for r in rows]

    def interrupted_jobs(self) -> list[tuple[Job, dict]]:
        """Jobs left queued / running by a crash, oldest first, with their scenes: the restarted server resumes them."""
        rows = self.db.execute("SELECT j.id FROM jobs j JOIN scenes s ON s.id = j.scene_id WHERE j.status IN ('queued', 'running') "
                               "ORDER BY j.created_at, j.id").fetchall()
        out = []
        for row in rows:
            job = self.job(row["id"])
            assert job is not None
            out.append((job, self.scene(job.scene_id)))
        return out
