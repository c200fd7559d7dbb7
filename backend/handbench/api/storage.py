"""Storage: SQLite (WAL) for metadata, a file store under the data directory for sessions and
results.  Files are written to a temporary name and renamed; a session folder appears only once
it is complete, so a server killed mid-upload leaves every stored session intact."""

from __future__ import annotations

import errno
import json
import os
import shutil
import sqlite3
import threading
import time
import uuid
from pathlib import Path

__all__ = ["Store"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
  id TEXT PRIMARY KEY, subject TEXT NOT NULL, created REAL NOT NULL, summary TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS studies (
  id TEXT PRIMARY KEY, name TEXT NOT NULL, params TEXT NOT NULL, status TEXT NOT NULL,
  progress REAL NOT NULL, created REAL NOT NULL, finished REAL, error TEXT);
CREATE TABLE IF NOT EXISTS optimisations (
  id TEXT PRIMARY KEY, study_id TEXT NOT NULL, status TEXT NOT NULL, params TEXT NOT NULL,
  progress REAL NOT NULL, step TEXT NOT NULL, created REAL NOT NULL, finished REAL, error TEXT);
CREATE TABLE IF NOT EXISTS runs (
  id TEXT PRIMARY KEY, session_id TEXT NOT NULL, status TEXT NOT NULL, params TEXT NOT NULL,
  progress REAL NOT NULL, step TEXT NOT NULL, created REAL NOT NULL, finished REAL, error TEXT);
"""


class Store:
    def __init__(self, data_dir: Path):
        self.root = Path(data_dir)
        (self.root / "sessions").mkdir(parents=True, exist_ok=True)
        (self.root / "results").mkdir(parents=True, exist_ok=True)
        (self.root / "tmp").mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._files = threading.RLock()  # a row and its files changed together (delete vs finish)
        self._db = sqlite3.connect(self.root / "handbench.sqlite3", check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.executescript(_SCHEMA)
        # a run that was running when the server stopped did not finish: mark it failed
        for table in ("runs", "studies", "optimisations"):
            self._db.execute(f"UPDATE {table} SET status='failed', error='interrupted: the server stopped during the run', "
                             "finished=? WHERE status IN ('queued','running')", (time.time(),))
        shutil.rmtree(self.root / "tmp", ignore_errors=True)
        (self.root / "tmp").mkdir()
        # a folder moved into place by an upload the server was killed in before its row was written
        known = {r["id"] for r in self._q("SELECT id FROM sessions")}
        for d in (self.root / "sessions").iterdir():
            if d.name not in known:
                shutil.rmtree(d, ignore_errors=True)
        # a run's result whose run is gone (deleted with its session while the server was killed)
        runs = {r["id"] for r in self._q("SELECT id FROM runs")}
        for f in (self.root / "results").glob("*.json"):
            if not f.name.startswith(("study-", "optimisation-")) and f.stem not in runs:
                f.unlink(missing_ok=True)
        for f in (self.root / "results").glob("*.tmp"):
            f.unlink(missing_ok=True)

    # ---- helpers -------------------------------------------------------------------------
    def _q(self, sql: str, args=()):
        with self._lock:
            return self._db.execute(sql, args).fetchall()

    def _update(self, table: str, key: str, fields: dict) -> None:
        cols = ", ".join(f"{k}=?" for k in fields)  # keys come from this module's callers only
        self._q(f"UPDATE {table} SET {cols} WHERE id=?", (*fields.values(), key))

    def _get(self, table: str, key: str) -> dict | None:
        rows = self._q(f"SELECT * FROM {table} WHERE id=?", (key,))
        if not rows:
            return None
        d = dict(rows[0])
        d["params"] = json.loads(d["params"])
        return d

    def tmpdir(self) -> Path:
        p = self.root / "tmp" / uuid.uuid4().hex
        p.mkdir()
        return p

    def session_dir(self, sid: str) -> Path:
        return self.root / "sessions" / sid

    # ---- sessions ------------------------------------------------------------------------
    def add_session(self, staged: Path, subject: str, summary: dict) -> str:
        sid = uuid.uuid4().hex[:12]
        os.replace(staged, self.session_dir(sid))  # atomic: the folder appears complete
        try:
            self._q("INSERT INTO sessions VALUES (?,?,?,?)", (sid, subject, time.time(), json.dumps(summary)))
        except sqlite3.OperationalError as e:  # "database or disk is full": the folder goes again
            shutil.rmtree(self.session_dir(sid), ignore_errors=True)
            raise OSError(errno.ENOSPC, str(e)) from None
        return sid

    def update_session(self, sid: str, **fields) -> None:
        """Set fields of a session's summary (its user-given name)."""
        with self._files:
            rows = self._q("SELECT summary FROM sessions WHERE id=?", (sid,))
            if rows:
                self._q("UPDATE sessions SET summary=? WHERE id=?", (json.dumps({**json.loads(rows[0]["summary"]), **fields}), sid))

    def session_with_content(self, content_hash: str) -> dict | None:
        """The first stored session whose inputs hash to ``content_hash`` (handbench.provenance)."""
        return next((s for s in self.sessions() if s.get("content_hash") == content_hash), None)

    def sessions(self) -> list[dict]:
        return [self._row_session(r) for r in self._q("SELECT * FROM sessions ORDER BY created")]

    def session(self, sid: str) -> dict | None:
        rows = self._q("SELECT * FROM sessions WHERE id=?", (sid,))
        return self._row_session(rows[0]) if rows else None

    @staticmethod
    def _row_session(r) -> dict:
        return {"id": r["id"], "subject": r["subject"], "created": r["created"], **json.loads(r["summary"])}

    def delete_session(self, sid: str) -> None:
        """The session's row, its runs' rows and results, then its folder.  A run finishing at the
        same moment stores nothing (:meth:`finish_run` holds the same lock)."""
        with self._files:  # two deletes at once: one moves the folder, the other finds it gone
            runs = [r["id"] for r in self._q("SELECT id FROM runs WHERE session_id=?", (sid,))]
            self._q("DELETE FROM sessions WHERE id=?", (sid,))
            self._q("DELETE FROM runs WHERE session_id=?", (sid,))
            for rid in runs:
                (self.root / "results" / f"{rid}.json").unlink(missing_ok=True)
            trash = self.root / "tmp" / f"deleted-{sid}-{uuid.uuid4().hex[:8]}"
            try:
                os.replace(self.session_dir(sid), trash)
            except FileNotFoundError:
                return
        shutil.rmtree(trash, ignore_errors=True)

    # ---- runs ----------------------------------------------------------------------------
    def add_run(self, sid: str, params: dict) -> str | None:
        """A new queued run of session ``sid``; None when the session is gone (deleted meanwhile:
        no run is left behind without its session)."""
        rid = uuid.uuid4().hex[:12]
        with self._files:
            if not self._q("SELECT 1 FROM sessions WHERE id=?", (sid,)):
                return None
            self._q("INSERT INTO runs VALUES (?,?,?,?,?,?,?,?,?)",
                    (rid, sid, "queued", json.dumps(params), 0.0, "queued", time.time(), None, None))
        return rid

    def finish_run(self, rid: str, result: dict) -> bool:
        """Store a run's result and mark it done — only if the run (and so its session) still
        exists; False when it was deleted meanwhile (nothing is written)."""
        with self._files:
            if self.run(rid) is None:
                return False
            self.save_result(rid, result)
            self._update("runs", rid, {"status": "done", "progress": 1.0, "step": "done", "finished": time.time()})
            return True

    def update_run(self, rid: str, **fields) -> None:
        self._update("runs", rid, fields)

    def run(self, rid: str) -> dict | None:
        return self._get("runs", rid)

    def runs(self, sid: str) -> list[dict]:
        """The session's runs, oldest first (one deleted while they are read is left out)."""
        found = (self.run(r["id"]) for r in self._q("SELECT id FROM runs WHERE session_id=? ORDER BY created", (sid,)))
        return [r for r in found if r is not None]

    # ---- studies -------------------------------------------------------------------------
    def add_study(self, name: str, params: dict) -> str:
        stid = uuid.uuid4().hex[:12]
        self._q("INSERT INTO studies VALUES (?,?,?,?,?,?,?,?)", (stid, name, json.dumps(params), "queued", 0.0,
                                                                 time.time(), None, None))
        return stid

    def update_study(self, stid: str, **fields) -> None:
        self._update("studies", stid, fields)

    def study(self, stid: str) -> dict | None:
        return self._get("studies", stid)

    def studies(self) -> list[dict]:
        return [self.study(r["id"]) for r in self._q("SELECT id FROM studies ORDER BY created")]

    # ---- gain optimisations of a study --------------------------------------------------------
    def add_optimisation(self, stid: str, params: dict) -> str:
        oid = uuid.uuid4().hex[:12]
        self._q("INSERT INTO optimisations VALUES (?,?,?,?,?,?,?,?,?)",
                (oid, stid, "queued", json.dumps(params), 0.0, "queued", time.time(), None, None))
        return oid

    def update_optimisation(self, oid: str, **fields) -> None:
        self._update("optimisations", oid, fields)

    def optimisation(self, oid: str) -> dict | None:
        return self._get("optimisations", oid)

    def optimisations(self, stid: str) -> list[dict]:
        return [self.optimisation(r["id"])
                for r in self._q("SELECT id FROM optimisations WHERE study_id=? ORDER BY created", (stid,))]

    def delete_study(self, stid: str) -> None:
        for o in self.optimisations(stid):
            self._q("DELETE FROM optimisations WHERE id=?", (o["id"],))
            for p in (self.root / "results").glob(f"optimisation-{o['id']}*"):
                p.unlink()
        self._q("DELETE FROM studies WHERE id=?", (stid,))
        for p in (self.root / "results").glob(f"study-{stid}*"):
            p.unlink()

    def save_result(self, rid: str, result: dict) -> None:
        path = self.root / "results" / f"{rid}.json"
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(result), encoding="utf-8")
        os.replace(tmp, path)

    def result(self, rid: str) -> dict | None:
        path = self.root / "results" / f"{rid}.json"
        return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None
