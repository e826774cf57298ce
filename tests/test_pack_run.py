"""Plans run on the simulated pack through a real pty and pyserial; the fault matrix.

The simulator (rtrkit.pack.sim) runs in a thread of the test process on a pty; the
driver is the real ``rtr run`` command (in-process) with ``--port`` on that pty, so
everything below the serial port is real. Every simulator is stopped in a ``finally``.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from pack_plans import op_counts, plan_start, resim_final_deg, write_plan
from rtrkit.cli import run as cli
from rtrkit.pack.driver import Pack
from rtrkit.pack.execute import expand_program, expected_locks
from rtrkit.pack.sim import FaultSpec, PackSimulator

SPEED = 50.0
TOL_DEG = 0.01  # the bound; the simulator follows the re-simulation's motion model


@pytest.fixture(scope="module")
def plans(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("plans")
    return {
        name: write_plan(name, root / name)
        for name in ("obstacle-avoidance", "narrow-gap", "confined-channel")
    }


def _sim(folder: Path, faults: tuple[str, ...] = (), speed: float = SPEED) -> PackSimulator:
    rb, start, _ = plan_start(folder)
    return PackSimulator(
        rb, start_state=start, speed=speed, faults=[FaultSpec.parse(f) for f in faults]
    ).start()


def _run(folder: Path, device: str, journal: Path, *extra: str) -> int:
    return cli(
        [
            "run",
            str(folder),
            "--accept-unverified",
            "--port",
            device,
            "--journal",
            str(journal),
            *extra,
        ]
    )


@pytest.mark.parametrize("name", ["obstacle-avoidance", "narrow-gap", "confined-channel"])
def test_plan_completes_and_matches_the_resimulation(
    plans: dict[str, Path], name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = plans[name]
    rb, _, plan = plan_start(folder)
    sim = _sim(folder)
    try:
        code = _run(folder, sim.device, tmp_path / "j.sqlite", "--json")
        out = json.loads(capsys.readouterr().out)
        truth = np.asarray(sim.world.theta_deg)
        with Pack(sim.device) as pk:
            pk.hello(rb)
            truth_wire = np.asarray(pk.sim_theta_deg())
    finally:
        sim.stop()
    assert code == 0 and out["completed"] is True
    assert out["steps_done"] == out["steps_total"] == len(plan["steps"])
    assert out["locked"] == list(range(1, rb.n_joints + 1)) and sim.world.locked.all()
    assert set(out) >= {
        "completed",
        "steps_done",
        "steps_total",
        "locked",
        "motor_positions",
        "fault",
        "journal",
        "pack_time_s",
        "wall_time_s",
    }
    np.testing.assert_allclose(truth, resim_final_deg(plan), atol=TOL_DEG, rtol=0)
    np.testing.assert_allclose(truth_wire, truth, atol=1e-6)  # µdeg on the wire
    # the ideal plan differs from the friction prediction by more than the tolerance on the
    # demo (mu = 0.085), so the match above is not the ideal model agreeing with itself
    if rb.mu > 0:
        ideal = np.asarray(plan["steps"][-1]["theta_deg"])
        assert np.abs(ideal - resim_final_deg(plan)).max() > 10 * TOL_DEG
    _starts, dones = op_counts(sim.op_log)
    n_ops = len(expand_program(rb, json.loads((folder / "program.json").read_text())))
    assert sorted(dones) == list(range(1, n_ops + 1)) and set(dones.values()) == {1}
    assert out["pack_time_s"] == pytest.approx(
        json.loads((folder / "program.json").read_text())["total_time_s"], rel=0.01
    )


# ---- the fault matrix --------------------------------------------------------------------------

#: (fault, fault code in the result, phrase of the documented message, resumable)
MATRIX = [
    ("no-switch:joint=1", "NOSWITCH", "microswitch did not close", False),
    ("no-switch:joint=5:after=8", "NOSWITCH", "microswitch did not close", False),
    ("no-switch:joint=3:after=24", "NOSWITCH", "microswitch did not close", False),
    ("stall:motor=rail:after=4", "STALL", "motor stalled", True),
    ("stall:motor=winding:after=9", "STALL", "motor stalled", True),
    ("stall:motor=bending:after=14", "STALL", "motor stalled", True),
    ("reset:after=3", "NOSESSION", "restarted", True),
    ("reset:after=12", "NOSESSION", "restarted", True),
    ("reset:after=14", "NOSESSION", "restarted", True),
    ("silent:after=9", "LINK", "does not answer", False),
]


@pytest.mark.parametrize("fault, code, phrase, resumable", MATRIX)
def test_fault_matrix(
    plans: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    fault: str,
    code: str,
    phrase: str,
    resumable: bool,
) -> None:
    folder = plans["obstacle-avoidance"]
    rb, start, plan = plan_start(folder)
    ops = expand_program(rb, json.loads((folder / "program.json").read_text()))
    journal = tmp_path / "j.sqlite"
    sim = _sim(folder, (fault,))
    try:
        rc = _run(folder, sim.device, journal, "--ack-timeout", "0.1")
        err = capsys.readouterr().err
        assert rc == 1, err
        assert "SAFE STOP" in err and phrase in err and "--resume" in err
        assert "locked joints:" in err or code == "LINK"
        # the journal agrees with the pack
        db = sqlite3.connect(journal)
        confirmed = [r[0] for r in db.execute("SELECT op FROM ops ORDER BY op")]
        outcome, fault_json = db.execute(
            "SELECT outcome, fault FROM sessions ORDER BY id DESC LIMIT 1"
        ).fetchone()
        db.close()
        assert outcome == "safe-stop" and json.loads(fault_json)["code"] == code
        done = sim.op_done
        assert confirmed == list(range(1, len(confirmed) + 1))
        if code == "LINK":  # the pack may finish the operation the lost link was waiting for
            assert done - 1 <= confirmed[-1] <= done
        else:
            assert confirmed[-1] == done
        faulted = ops[done]  # the operation that was running
        # no joint unlocked that the plan had not unlocked at that point
        allowed_free = {j + 1 for j, lk in enumerate(expected_locks(start, ops, done)) if not lk}
        if faulted.verb == "WIND" and faulted.action == "unlock":
            allowed_free.add(faulted.joint)
        truly_free = {j + 1 for j in np.flatnonzero(~sim.world.locked)}
        assert truly_free <= allowed_free
        assert all(c in "LF?" for c in sim.locks)
        if fault.startswith("no-switch"):
            assert faulted.verb == "WIND" and f"joint {faulted.joint}" in err
        if resumable:
            rc2 = _run(folder, sim.device, journal, "--resume", "--json")
            out = json.loads(capsys.readouterr().out)
            assert rc2 == 0 and out["completed"], out
            np.testing.assert_allclose(
                sim.world.theta_deg, resim_final_deg(plan), atol=TOL_DEG, rtol=0
            )
            _, dones = op_counts(sim.op_log)
            assert sorted(dones) == list(range(1, len(ops) + 1)) and set(dones.values()) == {1}
    finally:
        sim.stop()


@pytest.mark.parametrize("fault", ["corrupt:rate=0.01:seed=3", "drop:rate=0.005:seed=5"])
def test_noisy_line_completes_with_retransmissions(
    plans: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], fault: str
) -> None:
    folder = plans["obstacle-avoidance"]
    _rb, _, plan = plan_start(folder)
    journal = tmp_path / "j.sqlite"
    sim = _sim(folder, (fault,))
    try:
        rc = _run(folder, sim.device, journal, "--json", "--ack-timeout", "0.05")
        out = json.loads(capsys.readouterr().out)
    finally:
        sim.stop()
    assert rc == 0 and out["completed"], out
    assert sim.bytes_corrupted + sim.bytes_dropped > 20
    db = sqlite3.connect(journal)
    (retx,) = db.execute("SELECT retransmissions FROM sessions").fetchone()
    (retx_frames,) = db.execute("SELECT COUNT(*) FROM frames WHERE note = 'retransmit'").fetchone()
    db.close()
    assert retx > 0 and retx == retx_frames == out["retransmissions"]
    np.testing.assert_allclose(sim.world.theta_deg, resim_final_deg(plan), atol=TOL_DEG, rtol=0)
    _, dones = op_counts(sim.op_log)
    assert set(dones.values()) == {1}
