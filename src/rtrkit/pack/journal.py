"""The run journal: a SQLite file (WAL mode) that records a plan's execution on a pack.

Tables (docs/protocol.md, "Journal"):

* ``meta`` key/value: job id, program hash, plan and robot, operation count;
* ``sessions``: one row per driver run (new or resume), its port, outcome, fault,
  retransmission and bad-frame counters;
* ``frames``: every frame sent (``tx``) and received (``rx``), with a note
  (``retransmit``, ``bad: <why>``);
* ``ops``: every confirmed operation (id, verb, program command, how it was confirmed:
  ``event`` = its DONE, ``poll``, ``status`` = the pack's record on resume, ``already``),
  the pack's time for it and the pack state after it (JSON).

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

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY, started REAL NOT NULL, kind TEXT NOT NULL, port TEXT,
    ended REAL, outcome TEXT, fault TEXT, retransmissions INTEGER DEFAULT 0,
    bad_frames INTEGER DEFAULT 0, frames INTEGER DEFAULT 0);
CREATE TABLE IF NOT EXISTS frames (
    id INTEGER PRIMARY KEY, session INTEGER NOT NULL, t REAL NOT NULL, dir TEXT NOT NULL,
    text TEXT NOT NULL, note TEXT NOT NULL DEFAULT '');
CREATE TABLE IF NOT EXISTS ops (
    op INTEGER PRIMARY KEY, verb TEXT NOT NULL, command INTEGER, step INTEGER, label TEXT,
    session INTEGER NOT NULL, confirmed REAL NOT NULL, confirmed_by TEXT NOT NULL,
    pack_time_s REAL, wall_time_s REAL, state TEXT);
"""


class Journal:
    """One journal file. ``Journal(path)`` creates or opens it; ``close()`` when done."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(str(self.path), isolation_level=None, timeout=5.0)
            mode = self._db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise PackError(f"journal {self.path}: not a usable SQLite file ({exc})") from None
        if str(mode).lower() != "wal":
            raise PackError(f"journal {self.path}: SQLite refused WAL mode (got {mode})")
        self.session: int | None = None
        self._pending: list[tuple[int, float, str, str, str]] = []

    def close(self) -> None:
        self.flush()
        self._db.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- meta -------------------------------------------------------------------------------

    def meta(self) -> dict[str, str]:
        return dict(self._db.execute("SELECT key, value FROM meta").fetchall())

    def set_meta(self, values: dict[str, Any]) -> None:
        with self._tx():
            self._db.executemany(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                [(k, str(v)) for k, v in values.items()],
            )

    def reset(self) -> None:
        """Empty the journal (a new run into an existing file)."""
        with self._tx():
            for t in ("meta", "sessions", "frames", "ops"):
                self._db.execute(f"DELETE FROM {t}")

    # ---- sessions and frames ----------------------------------------------------------------

    def start_session(self, kind: str, port: str) -> int:
        with self._tx():
            cur = self._db.execute(
                "INSERT INTO sessions (started, kind, port) VALUES (?, ?, ?)",
                (time.time(), kind, port),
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
                "INSERT OR REPLACE INTO ops (op, verb, command, step, label, session, confirmed,"
                " confirmed_by, pack_time_s, wall_time_s, state) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                (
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

    def confirmed(self) -> dict[int, dict[str, Any]]:
        rows = self._db.execute(
            "SELECT op, verb, command, step, label, session, confirmed_by, pack_time_s,"
            " wall_time_s, state FROM ops ORDER BY op"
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
            "SELECT id, started, kind, port, ended, outcome, fault, retransmissions, bad_frames,"
            " frames FROM sessions ORDER BY id"
        ).fetchall()
        keys = (
            "id",
            "started",
            "kind",
            "port",
            "ended",
            "outcome",
            "fault",
            "retransmissions",
            "bad_frames",
            "frames",
        )
        out = []
        for r in rows:
            d = dict(zip(keys, r, strict=True))
            d["fault"] = json.loads(d["fault"]) if d["fault"] else None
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
        ops = self.confirmed()
        meta = self.meta()
        last = ops[max(ops)] if ops else None
        return {
            "journal": str(self.path),
            "meta": meta,
            "ops_confirmed": len(ops),
            "ops_total": int(meta.get("ops_total", 0) or 0),
            "last_op": last,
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
