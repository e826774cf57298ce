"""The run journal never forgets: runs append jobs and sessions, a schema-1 file is migrated.

Issue 21: a second ``rtr run PLAN --sim`` used to empty ``PLAN/journal.sqlite``, so the
record of the first run (the one ``rtr demo`` wrote) was gone. The expectations below are
counted by hand from what the tests do (two runs = two jobs, two sessions) and from the
program's expansion (:func:`rtrkit.pack.execute.expand_program`), not from the journal.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from pack_plans import plan_start, write_plan
from rtrkit.cli import run as cli
from rtrkit.pack.execute import expand_program
from rtrkit.pack.journal import SCHEMA_VERSION, Journal
from rtrkit.pack.sim import PackSimulator

#: the schema that rtrkit wrote before issue 21 (schema 1), verbatim
SCHEMA_V1 = """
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


@pytest.fixture(scope="module")
def plan_src(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plan("narrow-gap", tmp_path_factory.mktemp("plan") / "narrow-gap")


@pytest.fixture
def plan_dir(plan_src: Path, tmp_path: Path) -> Path:
    """A fresh copy of the plan folder (its default journal is written beside it)."""
    return Path(shutil.copytree(plan_src, tmp_path / "narrow-gap"))


def _n_ops(plan_dir: Path) -> int:
    rb, _, _ = plan_start(plan_dir)
    return len(expand_program(rb, json.loads((plan_dir / "program.json").read_text())))


def _show(capsys: pytest.CaptureFixture[str], journal: Path) -> dict:
    capsys.readouterr()
    assert cli(["journal", "show", str(journal), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_second_run_keeps_the_first(plan_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    n_ops = _n_ops(plan_dir)
    run = ["run", str(plan_dir), "--accept-unverified", "--sim", "--speed", "50", "--json"]
    assert cli(run) == 0  # the default journal: journal.sqlite beside the plan
    assert cli(run) == 0
    data = _show(capsys, plan_dir / "journal.sqlite")
    assert data["schema_version"] == SCHEMA_VERSION
    assert len(data["jobs"]) == 2 and data["jobs"][0]["job"] != data["jobs"][1]["job"]
    assert [s["outcome"] for s in data["sessions"]] == ["completed", "completed"]
    assert [s["kind"] for s in data["sessions"]] == ["new", "new"]
    assert [s["job"] for s in data["sessions"]] == [j["job"] for j in data["jobs"]]
    # the first job's operations are all still there, and the second's
    assert [j["ops_confirmed"] for j in data["jobs"]] == [n_ops, n_ops]
    assert data["meta"]["job"] == data["jobs"][1]["job"]  # the latest one is current
    with Journal(plan_dir / "journal.sqlite") as j:
        assert sorted(j.confirmed(data["jobs"][0]["job"])) == list(range(1, n_ops + 1))
    # the table lists every session
    assert cli(["journal", "show", str(plan_dir / "journal.sqlite")]) == 0
    out = capsys.readouterr().out
    assert "2 job(s), 2 session(s)" in out
    assert out.count("completed") >= 2


def test_an_existing_file_is_opened_never_truncated(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_bytes(b"my notes, not a journal\n" * 20)
    before = notes.read_bytes()
    assert (
        cli(
            [
                "run",
                str(plan_dir),
                "--accept-unverified",
                "--sim",
                "--speed",
                "50",
                "--journal",
                str(notes),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "not a usable SQLite file" in err and str(notes) in err
    assert notes.read_bytes() == before


def _write_v1(path: Path, n_ops: int) -> None:
    """A journal as schema-1 rtrkit left it after one completed run of ``n_ops`` ops."""
    db = sqlite3.connect(path)
    db.executescript(SCHEMA_V1)
    meta = {
        "job": "0badc0de1234",
        "program": "old/program.json",
        "program_hash": "0badc0de" * 8,
        "robot": "planar-7",
        "ops_total": str(n_ops),
        "steps_total": "3",
        "created": "1765000000.0",
    }
    db.executemany("INSERT INTO meta VALUES (?, ?)", list(meta.items()))
    db.execute(
        "INSERT INTO sessions (id, started, kind, port, ended, outcome) VALUES "
        "(1, 1765000001.0, 'new', '/dev/pts/9', 1765000013.0, 'completed')"
    )
    db.executemany(
        "INSERT INTO frames (session, t, dir, text) VALUES (1, 1765000002.0, ?, ?)",
        [("tx", "1 STATUS"), ("rx", "1 ACK STATUS")],
    )
    db.executemany(
        "INSERT INTO ops (op, verb, command, step, label, session, confirmed, confirmed_by,"
        " pack_time_s, wall_time_s, state) VALUES (?, 'RAIL', 1, 1, ?, 1, 1765000003.0,"
        " 'event', 0.5, 0.51, NULL)",
        [(k, f"op {k}") for k in range(1, n_ops + 1)],
    )
    db.commit()
    db.close()


def test_schema_1_file_is_migrated_and_kept(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "old.sqlite"
    _write_v1(path, 5)
    with Journal(path) as j:
        jobs = j.jobs()
        assert [(x["job"], x["robot"], x["ops_total"], x["sessions"]) for x in jobs] == [
            ("0badc0de1234", "planar-7", 5, 1)
        ]
        assert j.meta()["program"] == "old/program.json"
        assert sorted(j.confirmed()) == [1, 2, 3, 4, 5]
        assert j.confirmed()[3]["label"] == "op 3"
        assert [s["job"] for s in j.sessions()] == ["0badc0de1234"]
        assert j.frame_count()["tx"] == 1 and j.frame_count()["rx"] == 1
    # a run into it adds a job beside the old one
    n_ops = _n_ops(plan_dir)
    run = [
        "run",
        str(plan_dir),
        "--accept-unverified",
        "--sim",
        "--speed",
        "50",
        "--journal",
        str(path),
        "--json",
    ]
    assert cli(run) == 0
    data = _show(capsys, path)
    assert data["jobs"][0]["job"] == "0badc0de1234"
    assert [j["ops_confirmed"] for j in data["jobs"]] == [5, n_ops]
    assert len(data["sessions"]) == 2 and data["sessions"][0]["outcome"] == "completed"
    # opening it again changes nothing (the migration ran once)
    with Journal(path) as j:
        assert len(j.jobs()) == 2 and sorted(j.confirmed("0badc0de1234")) == [1, 2, 3, 4, 5]


def test_resume_finds_its_job_among_others(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two programs in one journal: a resume picks the job of its own program, and a
    program the journal never ran is refused by name."""
    path = tmp_path / "shared.sqlite"
    _write_v1(path, 5)  # an older job of another program
    with Journal(path) as j:
        assert j.latest_job("0badc0de" * 8) == "0badc0de1234"
    from rtrkit.pack.execute import load_run_input

    inp = load_run_input(str(plan_dir))
    with Journal(path) as j:
        assert j.latest_job(inp.program_hash) is None
    rb, start, _ = plan_start(plan_dir)
    with PackSimulator(rb, start_state=start, speed=50) as sim:
        args = [
            "run",
            str(plan_dir),
            "--accept-unverified",
            "--port",
            sim.device,
            "--journal",
            str(path),
            "--resume",
        ]
        assert cli(args) == 2
    assert "holds no job of this program" in capsys.readouterr().err
