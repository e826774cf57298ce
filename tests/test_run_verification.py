"""``rtr run`` refuses a plan that is not dynamically verified (issue 22, part 5).

A plan's dynamic check is the MuJoCo replay in the planning loop (``plan.json`` →
``dynamic_certification``, :mod:`rtrkit.sim.certified`). ``rtr run`` refuses, with one line
and exit status 2, a plan whose check failed (naming the step and its dynamic clearance) or
was not run (``--no-replay``), and a program.json without its plan; ``--accept-unverified``
runs it and the journal's session says so. The expectations come from the issue (the
demo's quasi-static step 4 passes 3.47 mm into the bar in the replay) and from what each
test wrote, and the journal is read with :mod:`sqlite3` from the file itself, not through
rtrkit's reader.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from pack_plans import write_plan
from rtrkit.cli import run as cli

pytest.importorskip("mujoco")


def _sessions(journal: Path) -> list[dict]:
    """The sessions table of the SQLite file, by plain SQL."""
    db = sqlite3.connect(journal)
    try:
        rows = db.execute("SELECT kind, outcome, verification FROM sessions ORDER BY id").fetchall()
    finally:
        db.close()
    return [
        {"kind": k, "outcome": o, "verification": json.loads(v) if v else None} for k, o, v in rows
    ]


def _refusal(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    capsys.readouterr()
    assert cli(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def failed_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo scenario planned with the replay but no re-planning round and without the
    planner's energy envelope (:data:`rtrkit.planning.certify.DYNAMIC_ENVELOPE`, which now
    keeps the search off that step): the quasi-static plan of the issue, its step 4
    rejected by the replay (``dynamically_certified: false``)."""
    out = tmp_path_factory.mktemp("failed") / "oa"
    argv = ["plan", "obstacle-avoidance", "--replay-rounds", "0", "--no-animation"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("rtrkit.planning.certify.DYNAMIC_ENVELOPE", False)
        assert cli([*argv, "--no-statics", "--json", "--out", str(out)]) == 0
    data = json.loads((out / "plan.json").read_text())
    assert data["dynamically_certified"] is False
    return out


def test_a_failed_dynamic_check_is_refused_then_accepted_and_journaled(
    failed_plan: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = Path(shutil.copytree(failed_plan, tmp_path / "oa"))
    journal = tmp_path / "j.sqlite"
    base = ["run", str(folder), "--sim", "--speed", "50", "--journal", str(journal)]
    line = _refusal(capsys, base)
    # the figure: the demo's step 4 passes 3.47 mm into the bar in the replay
    assert "dynamic check failed" in line and "step 4: dynamic clearance -3.47 mm" in line
    assert "--accept-unverified" in line
    assert not journal.exists()  # refused before anything was opened or sent
    # --json: the same refusal as a JSON error
    capsys.readouterr()
    assert cli([*base, "--json"]) == 2
    err = json.loads(capsys.readouterr().out)  # the --json form of an exit-2 error
    assert err["exit_status"] == 2 and "step 4: dynamic clearance" in err["error"]
    capsys.readouterr()
    assert cli([*base, "--accept-unverified"]) == 0
    out = capsys.readouterr().out
    assert "--accept-unverified: ran a plan that is not dynamically verified" in out
    (s,) = _sessions(journal)
    assert s["kind"] == "new" and s["outcome"] == "completed"
    v = s["verification"]
    assert v["accepted_unverified"] is True and v["verified"] is False
    assert v["status"] == "failed" and [u["step"] for u in v["unsafe_steps"]] == [4]
    assert v["unsafe_steps"][0]["min_clearance_m"] < 0  # into the bar
    assert cli(["journal", "show", str(journal)]) == 0
    assert "no (failed), accepted" in capsys.readouterr().out


def test_a_plan_never_replayed_or_without_plan_json_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = write_plan("narrow-gap", tmp_path / "ng")  # planned quasi-statically only
    line = _refusal(capsys, ["run", str(folder), "--sim"])
    assert "not run (planned with --no-replay" in line
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copyfile(folder / "program.json", alone / "program.json")
    line = _refusal(capsys, ["run", str(alone / "program.json"), "--sim", "--robot", "planar-7"])
    assert "without its plan.json" in line


def test_a_verified_plan_runs_and_the_journal_says_verified(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cc"
    argv = ["plan", "confined-channel", "--no-animation", "--no-statics", "--json"]
    assert cli([*argv, "--out", str(out)]) == 0
    assert json.loads((out / "plan.json").read_text())["dynamically_certified"] is True
    journal = tmp_path / "j.sqlite"
    capsys.readouterr()
    assert cli(["run", str(out), "--sim", "--speed", "50", "--journal", str(journal)]) == 0
    assert "--accept-unverified" not in capsys.readouterr().out
    (s,) = _sessions(journal)
    assert s["verification"]["verified"] is True
    assert s["verification"]["accepted_unverified"] is False
    assert s["verification"]["status"] == "certified"
    # the verification speaks for that plan's motion only: another program beside it (a
    # planar-7 program of another scenario, or this one edited) is refused before it runs
    other = write_plan("narrow-gap", tmp_path / "ng")
    mine = json.loads((out / "program.json").read_text())
    for name, program in (
        ("swapped", json.loads((other / "program.json").read_text())),
        ("edited", _edited(mine)),
    ):
        folder = Path(shutil.copytree(out, tmp_path / name))
        (folder / "program.json").write_text(json.dumps(program))
        (folder / "journal.sqlite").unlink(missing_ok=True)
        line = _refusal(capsys, ["run", str(folder), "--sim", "--speed", "50"])
        assert "is not the program of" in line and "plan.json" in line, (name, line)
        assert not (folder / "journal.sqlite").exists()


def _edited(program: dict) -> dict:
    """``program`` with its first drive ending 0.5 mm further on t2 (as by hand)."""
    out = json.loads(json.dumps(program))
    steps = [c["step"] for c in out["commands"] if c.get("action") == "bend"]
    last = max(
        i
        for i, c in enumerate(out["commands"])
        if c.get("action") == "bend" and c["step"] == steps[0]
    )
    out["commands"][last]["to_displacement_m"]["t2"] += 5e-4
    return out


#: schema version 2 of the journal, verbatim (before sessions.verification)
SCHEMA_V2_SESSIONS = """CREATE TABLE sessions (
    id INTEGER PRIMARY KEY, started REAL NOT NULL, kind TEXT NOT NULL, port TEXT,
    ended REAL, outcome TEXT, fault TEXT, retransmissions INTEGER DEFAULT 0,
    bad_frames INTEGER DEFAULT 0, frames INTEGER DEFAULT 0, job TEXT)"""


def test_a_schema_2_journal_gets_the_column(tmp_path: Path) -> None:
    from rtrkit.pack.journal import Journal

    path = tmp_path / "v2.sqlite"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    db.execute("INSERT INTO meta VALUES ('schema_version', '2')")
    db.execute(SCHEMA_V2_SESSIONS)
    db.execute("INSERT INTO sessions (started, kind, port, job) VALUES (1.0, 'new', 'p', 'j1')")
    db.commit()
    db.close()
    with Journal(path) as j:
        assert j.sessions()[0]["verification"] is None
        assert j.sessions()[0]["job"] == "j1"
    db = sqlite3.connect(path)
    cols = {r[1] for r in db.execute("PRAGMA table_info(sessions)")}
    version = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0]
    db.close()
    assert "verification" in cols and version == "3"
