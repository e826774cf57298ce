"""The run journal: a SQLite file (WAL mode) that records a plan's executions on a pack.

A journal **never forgets**: every run into it (a new job or a resume) appends a session;
a new run into an existing file adds a job beside the earlier ones (``rtr demo``'s run
and a later ``rtr run`` of the same plan both stay in ``journal.sqlite``). Tables
(schema version 3; docs/cli.md, "Driving the actuation pack"):

* ``meta`` key/value: ``schema_version``;
* ``jobs``: one row per job (a new run): its id, program, program hash, robot, operation
  and step counts, creation time;
* ``sessions``: one row per driver run (``new`` or ``resume``) of a job, its port,
  outcome, fault, retransmission and bad-frame counters, and ``verification`` (JSON): the
  plan's dynamic verification as ``rtr run`` found it (:mod:`rtrkit.pack.verification`:
  ``verified``, ``status``, ``reason``, ``unsafe_steps``) and ``accepted_unverified``, true
  when the plan was not verified and ran by ``--accept-unverified``; null when the driver
  gave none (the library's :func:`~rtrkit.pack.execute.execute` called directly);
* ``frames``: every frame sent (``tx``) and received (``rx``) in a session, with a note
  (``retransmit``, ``bad: <why>``);
* ``ops``: every confirmed operation of a job (job, id, verb, program command, how it was
  confirmed: ``event`` = its DONE, ``poll``, ``status`` = the pack's record on resume,
  ``already``), the pack's time for it and the pack state after it (JSON).

A file of schema version 1 (one job, wiped by every new run: ``meta`` held the job's
keys, ``ops`` had no job column) is migrated when opened, in one transaction: its job
becomes a ``jobs`` row and its sessions and operations are kept under it. A file of
schema version 2 gets the ``sessions.verification`` column (null in its earlier rows).

Frames are buffered in memory and written together with the confirmation of the
operation they belong to, in **one transaction per operation**; a safe stop or the end of
a session flushes the rest. WAL with ``synchronous=NORMAL``: a committed operation
survives a crash of the driver (``kill -9``); a power loss of the *host* may lose the last
few commits (never corrupt the file). That is enough because the journal is the resume's
memory (:mod:`rtrkit.pack.execute`), never its only source of truth: the pack's
non-volatile ``op_done`` is asked first, and a journal *behind* the pack is completed from
it; only a journal *ahead* of the pack is refused, which a lost commit cannot cause.
(``synchronous=FULL`` would add an fsync, about 7 ms on the development machine, to every
operation: the benchmark's overhead budget.)
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from typing import Any

from rtrkit.model.errors import PackError

SCHEMA_VERSION = 3

#: the job's keys (``jobs`` columns besides ``id``), as :meth:`Journal.meta` returns them
JOB_KEYS = ("job", "program", "program_hash", "robot", "ops_total", "steps_total", "created")

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS jobs (
    id INTEGER PRIMARY KEY, job TEXT NOT NULL UNIQUE, program TEXT, program_hash TEXT,
    robot TEXT, ops_total INTEGER, steps_total INTEGER, created REAL);
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY, started REAL NOT NULL, kind TEXT NOT NULL, port TEXT,
    ended REAL, outcome TEXT, fault TEXT, retransmissions INTEGER DEFAULT 0,
    bad_frames INTEGER DEFAULT 0, frames INTEGER DEFAULT 0, job TEXT, verification TEXT);
CREATE TABLE IF NOT EXISTS frames (
    id INTEGER PRIMARY KEY, session INTEGER NOT NULL, t REAL NOT NULL, dir TEXT NOT NULL,
    text TEXT NOT NULL, note TEXT NOT NULL DEFAULT '');
CREATE TABLE IF NOT EXISTS ops (
    job TEXT NOT NULL, op INTEGER NOT NULL, verb TEXT NOT NULL, command INTEGER,
    step INTEGER, label TEXT, session INTEGER NOT NULL, confirmed REAL NOT NULL,
    confirmed_by TEXT NOT NULL, pack_time_s REAL, wall_time_s REAL, state TEXT,
    PRIMARY KEY (job, op));
"""

_OPS_COLUMNS = (
    "op, verb, command, step, label, session, confirmed, confirmed_by, pack_time_s,"
    " wall_time_s, state"
)


class Journal:
    """One journal file. ``Journal(path)`` creates or opens it (never truncates it; a
    schema-1 or -2 file is migrated); ``close()`` when done. The *current job* is the latest
    one (:meth:`new_job` adds one, :meth:`use_job` picks an earlier one for a resume).
    ``verification`` (a JSON-able dict, see the module docstring) is written into every
    session this object starts."""

    def __init__(self, path: str | Path, *, verification: dict[str, Any] | None = None):
        self.path = Path(path)
        self.verification = verification
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(str(self.path), isolation_level=None, timeout=5.0)
            mode = self._db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._open_schema()
        except sqlite3.DatabaseError as exc:
            raise PackError(f"journal {self.path}: not a usable SQLite file ({exc})") from None
        if str(mode).lower() != "wal":
            raise PackError(f"journal {self.path}: SQLite refused WAL mode (got {mode})")
        self.session: int | None = None
        self._pending: list[tuple[int, float, str, str, str]] = []
        row = self._db.execute("SELECT job FROM jobs ORDER BY id DESC LIMIT 1").fetchone()
        self.job: str | None = row[0] if row else None

    def _open_schema(self) -> None:
        """Create the tables, or migrate a schema-1 file; one transaction."""
        with self._tx():
            tables = {
                r[0]
                for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            }
            if "ops" in tables:
                cols = {r[1] for r in self._db.execute("PRAGMA table_info(ops)")}
                if "job" not in cols:
                    self._migrate_v1()
            for stmt in SCHEMA.split(";"):
                if stmt.strip():
                    self._db.execute(stmt)
            cols = {r[1] for r in self._db.execute("PRAGMA table_info(sessions)")}
            if "verification" not in cols:  # schema 2 -> 3
                self._db.execute("ALTER TABLE sessions ADD COLUMN verification TEXT")
            version = self._db.execute(
                "SELECT value FROM meta WHERE key = 'schema_version'"
            ).fetchone()
            if version is not None and int(version[0]) > SCHEMA_VERSION:
                raise PackError(
                    f"journal {self.path}: schema version {version[0]} is newer than this "
                    f"rtrkit's ({SCHEMA_VERSION}); open it with a newer rtrkit"
                )
            self._db.execute(
                "INSERT OR REPLACE INTO meta (key, value) VALUES ('schema_version', ?)",
                (str(SCHEMA_VERSION),),
            )

    def _migrate_v1(self) -> None:
        """Schema 1 -> 2 (inside the caller's transaction): the one job of ``meta`` becomes
        a ``jobs`` row; sessions and operations keep their rows under its id."""
        old = dict(self._db.execute("SELECT key, value FROM meta").fetchall())
        job = old.get("job") or "v1-job"
        self._db.execute(
            "CREATE TABLE jobs (id INTEGER PRIMARY KEY, job TEXT NOT NULL UNIQUE, program TEXT,"
            " program_hash TEXT, robot TEXT, ops_total INTEGER, steps_total INTEGER,"
            " created REAL)"
        )
        if old or self._db.execute("SELECT COUNT(*) FROM ops").fetchone()[0]:
            self._db.execute(
                "INSERT INTO jobs (job, program, program_hash, robot, ops_total, steps_total,"
                " created) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    job,
                    old.get("program"),
                    old.get("program_hash"),
                    old.get("robot"),
                    int(old.get("ops_total", 0) or 0),
                    int(old.get("steps_total", 0) or 0),
                    float(old.get("created", 0.0) or 0.0),
                ),
            )
        self._db.execute("ALTER TABLE sessions ADD COLUMN job TEXT")
        self._db.execute("UPDATE sessions SET job = ?", (job,))
        self._db.execute("ALTER TABLE ops RENAME TO ops_v1")
        self._db.execute(SCHEMA.split(";")[4])  # CREATE TABLE ops (job, op, ...)
        self._db.execute(
            f"INSERT INTO ops (job, {_OPS_COLUMNS}) SELECT ?, {_OPS_COLUMNS} FROM ops_v1",
            (job,),
        )
        self._db.execute("DROP TABLE ops_v1")
        self._db.execute("DELETE FROM meta")

    def close(self) -> None:
        self.flush()
        self._db.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- meta -------------------------------------------------------------------------------

    def meta(self, job: str | None = None) -> dict[str, str]:
        """The keys of ``job`` (default the current job) as strings (:data:`JOB_KEYS`);
        empty when the journal holds no job."""
        job = self.job if job is None else job
        if job is None:
            return {}
        row = self._db.execute(
            f"SELECT {', '.join(JOB_KEYS)} FROM jobs WHERE job = ?", (job,)
        ).fetchone()
        if row is None:
            return {}
        return {k: str(v) for k, v in zip(JOB_KEYS, row, strict=True) if v is not None}

    def jobs(self) -> list[dict[str, Any]]:
        """Every job, oldest first, with its session and confirmed-operation counts."""
        rows = self._db.execute(
            f"SELECT {', '.join(JOB_KEYS)}, (SELECT COUNT(*) FROM sessions s WHERE s.job ="
            " jobs.job), (SELECT COUNT(*) FROM ops o WHERE o.job = jobs.job) FROM jobs"
            " ORDER BY id"
        ).fetchall()
        return [dict(zip((*JOB_KEYS, "sessions", "ops_confirmed"), r, strict=True)) for r in rows]

    def new_job(self, values: dict[str, Any]) -> None:
        """Add job ``values["job"]`` (keys :data:`JOB_KEYS`) and make it current; earlier
        jobs, their sessions and operations stay."""
        with self._tx():
            self._db.execute(
                f"INSERT INTO jobs ({', '.join(JOB_KEYS)}) VALUES ({', '.join('?' * len(JOB_KEYS))})",
                tuple(values.get(k) for k in JOB_KEYS),
            )
        self.job = str(values["job"])

    def latest_job(self, program_hash: str) -> str | None:
        """The latest job of the program with ``program_hash``, None if there is none."""
        row = self._db.execute(
            "SELECT job FROM jobs WHERE program_hash = ? ORDER BY id DESC LIMIT 1",
            (program_hash,),
        ).fetchone()
        return row[0] if row else None

    def use_job(self, job: str) -> None:
        """Make ``job`` (one of :meth:`jobs`) the current job (a resume of it)."""
        if not self.meta(job):
            raise PackError(f"journal {self.path}: holds no job {job}")
        self.job = job

    # ---- sessions and frames ----------------------------------------------------------------

    def start_session(self, kind: str, port: str) -> int:
        """Open a session (``kind`` ``new`` or ``resume``) of the current job, with the
        journal's ``verification`` record."""
        ver = json.dumps(self.verification) if self.verification is not None else None
        with self._tx():
            cur = self._db.execute(
                "INSERT INTO sessions (started, kind, port, job, verification)"
                " VALUES (?, ?, ?, ?, ?)",
                (time.time(), kind, port, self.job, ver),
            )
        self.session = int(cur.lastrowid or 0)
        return self.session

    def frame(self, direction: str, text: str, note: str = "") -> None:
        """Buffer one frame; written with the next confirmation or flush."""
        self._pending.append((self.session or 0, time.time(), direction, text, note))

    def _write_frames(self) -> None:
        if self._pending:
            self._db.executemany(
                "INSERT INTO frames (session, t, dir, text, note) VALUES (?, ?, ?, ?, ?)",
                self._pending,
            )
            self._pending = []

    def flush(self) -> None:
        if self._pending:
            with self._tx():
                self._write_frames()

    def confirm(
        self,
        op: int,
        verb: str,
        *,
        command: int | None,
        step: int | None,
        label: str,
        by: str,
        pack_time_s: float | None,
        wall_time_s: float | None,
        state: dict[str, Any] | None,
        counters: dict[str, int] | None = None,
    ) -> None:
        """Record operation ``op`` as done, its frames and the pack state after it: one
        transaction."""
        with self._tx():
            self._write_frames()
            self._db.execute(
                f"INSERT OR REPLACE INTO ops (job, {_OPS_COLUMNS})"
                " VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
                (
                    self._require_job(),
                    op,
                    verb,
                    command,
                    step,
                    label,
                    self.session or 0,
                    time.time(),
                    by,
                    pack_time_s,
                    wall_time_s,
                    json.dumps(state) if state is not None else None,
                ),
            )
            if counters:
                self._update_counters(counters)

    def _update_counters(self, counters: dict[str, int]) -> None:
        self._db.execute(
            "UPDATE sessions SET retransmissions = ?, bad_frames = ?, frames = ? WHERE id = ?",
            (
                counters.get("retransmissions", 0),
                counters.get("bad_frames", 0),
                counters.get("frames", 0),
                self.session,
            ),
        )

    def end_session(
        self, outcome: str, fault: dict[str, Any] | None, counters: dict[str, int]
    ) -> None:
        with self._tx():
            self._write_frames()
            self._update_counters(counters)
            self._db.execute(
                "UPDATE sessions SET ended = ?, outcome = ?, fault = ? WHERE id = ?",
                (time.time(), outcome, json.dumps(fault) if fault else None, self.session),
            )

    # ---- reading ----------------------------------------------------------------------------

    def _require_job(self) -> str:
        if self.job is None:
            raise PackError(f"journal {self.path}: no job opened (internal: new_job first)")
        return self.job

    def confirmed(self, job: str | None = None) -> dict[int, dict[str, Any]]:
        """The confirmed operations of ``job`` (default the current job), by id."""
        rows = self._db.execute(
            "SELECT op, verb, command, step, label, session, confirmed_by, pack_time_s,"
            " wall_time_s, state FROM ops WHERE job = ? ORDER BY op",
            (self.job if job is None else job,),
        ).fetchall()
        keys = (
            "op",
            "verb",
            "command",
            "step",
            "label",
            "session",
            "confirmed_by",
            "pack_time_s",
            "wall_time_s",
            "state",
        )
        out = {}
        for r in rows:
            d = dict(zip(keys, r, strict=True))
            d["state"] = json.loads(d["state"]) if d["state"] else None
            out[int(d["op"])] = d
        return out

    def sessions(self) -> list[dict[str, Any]]:
        rows = self._db.execute(
            "SELECT id, job, started, kind, port, ended, outcome, fault, retransmissions,"
            " bad_frames, frames, verification FROM sessions ORDER BY id"
        ).fetchall()
        keys = (
            "id",
            "job",
            "started",
            "kind",
            "port",
            "ended",
            "outcome",
            "fault",
            "retransmissions",
            "bad_frames",
            "frames",
            "verification",
        )
        out = []
        for r in rows:
            d = dict(zip(keys, r, strict=True))
            d["fault"] = json.loads(d["fault"]) if d["fault"] else None
            d["verification"] = json.loads(d["verification"]) if d["verification"] else None
            out.append(d)
        return out

    def frame_count(self) -> dict[str, int]:
        rows = self._db.execute(
            "SELECT dir, note LIKE 'retransmit%', note LIKE 'bad%', COUNT(*) FROM frames"
            " GROUP BY 1, 2, 3"
        ).fetchall()
        out = {"tx": 0, "rx": 0, "retransmit": 0, "bad": 0}
        for d, retx, bad, n in rows:
            out[d] = out.get(d, 0) + n
            if retx:
                out["retransmit"] += n
            if bad:
                out["bad"] += n
        return out

    def summary(self) -> dict[str, Any]:
        """The current job (``meta``, its operation counts, its last operation), every job
        and every session of the file, frame counts over the file."""
        ops = self.confirmed()
        meta = self.meta()
        last = ops[max(ops)] if ops else None
        return {
            "journal": str(self.path),
            "schema_version": SCHEMA_VERSION,
            "meta": meta,
            "ops_confirmed": len(ops),
            "ops_total": int(meta.get("ops_total", 0) or 0),
            "last_op": last,
            "jobs": self.jobs(),
            "sessions": self.sessions(),
            "frames": self.frame_count(),
        }

    # ---- transactions -----------------------------------------------------------------------

    def _tx(self) -> _Tx:
        return _Tx(self._db)


class _Tx:
    def __init__(self, db: sqlite3.Connection):
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, *rest: object) -> None:
        self.db.execute("COMMIT" if exc_type is None else "ROLLBACK")


def open_existing(path: str | Path) -> Journal:
    """Open a journal that must exist (``rtr journal show``, ``--resume``)."""
    p = Path(path)
    if not p.is_file():
        raise PackError(f"journal {p}: no such file")
    return Journal(p)
