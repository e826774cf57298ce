"""Plans run on the simulated pack through a real pty and pyserial; the fault matrix.

The simulator (rtrkit.pack.sim) runs in a thread of the test process on a pty; the
driver is the real ``rtr run`` command (in-process) with ``--port`` on that pty, so
everything below the serial port is real. Every simulator is stopped in a ``finally``.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pack_plans import op_counts, plan_start, resim_final_deg, write_plan
from rtrkit.cli import run as cli
from rtrkit.pack.driver import Pack
from rtrkit.pack.execute import expand_program, expected_locks
from rtrkit.pack.faults import VERB_MOTOR
from rtrkit.pack.operations import PackOp, rail_before
from rtrkit.pack.sim import FaultSpec, PackSimulator
from test_firmware_conformance import needs_firmware, running_pack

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

#: (fault, fault code in the result, phrase of the documented message, resumable); the code
#: is the Python pack's, which senses every motor (a firmware's: :func:`_expected`)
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

#: the motors whose stall each pack senses (docs/protocol.md, "Stalls"): the Python pack
#: all three; the reference firmware the bending motors only (absolute encoders), a stalled
#: rail or winding motor showing as the switch of the winding it spoiled not closing
SENSES = {"python": {"rail", "winding", "bending"}, "firmware": {"bending"}}

#: the matrix rows run on the firmware too: one per fault kind and per stalled motor (the
#: three stalls differ there), each at the earliest operations its row has
FIRMWARE_ROWS = {
    "no-switch:joint=1",
    "stall:motor=rail:after=4",
    "stall:motor=winding:after=9",
    "stall:motor=bending:after=14",
    "reset:after=3",
    "silent:after=9",
}

CASES = [
    pytest.param(impl, *row, id=f"{impl}-{row[0]}", marks=mark)
    for impl, mark in (("python", ()), ("firmware", needs_firmware))
    for row in MATRIX
    if impl == "python" or row[0] in FIRMWARE_ROWS
]


def _expected(impl: str, fault: str, code: str, phrase: str) -> tuple[str, str]:
    """The fault code and phrase docs/protocol.md gives for ``fault`` on ``impl``: a stall
    of a motor the pack does not sense is reported as the winding's NOSWITCH."""
    spec = FaultSpec.parse(fault)
    if spec.kind == "stall" and spec.motor not in SENSES[impl]:
        return "NOSWITCH", "microswitch did not close"
    return code, phrase


def _struck(fault: str, ops: list[PackOp]) -> int:
    """The 0-based index of the operation ``fault`` strikes on a new run: the first one
    after ``after`` completed operations that runs the stalled motor or winds the joint."""
    spec = FaultSpec.parse(fault)
    for i, o in enumerate(ops):
        if i < spec.after:
            continue
        if spec.kind == "stall" and VERB_MOTOR[o.verb] != spec.motor:
            continue
        if spec.kind == "no-switch" and not (o.verb == "WIND" and o.joint == spec.joint):
            continue
        return i
    raise AssertionError(f"{fault} strikes no operation")


class _Pack:
    """What the matrix reads of either pack: its record (``op_done``, the lock states it
    reports), the true mechanism (the joints' locks) and its own operation log."""

    def __init__(self, impl: str, pk: Any, robot: Any):
        self.impl, self.pk, self.robot = impl, pk, robot

    @property
    def op_done(self) -> int:
        return int(self.pk.op_done if self.impl == "python" else self.pk.record()["op_done"])

    @property
    def locks(self) -> str:
        if self.impl == "python":
            return "".join(self.pk.locks)
        return str(self.pk.record()["locks"])[: self.robot.n_joints]

    def truly_free(self) -> set[int]:
        if self.impl == "python":
            return {int(j) + 1 for j in np.flatnonzero(~self.pk.world.locked)}
        return {j + 1 for j, c in enumerate(self.pk.world()["locks"]) if c == "F"}

    def op_log(self) -> list[dict[str, Any]]:
        return list(self.pk.op_log if self.impl == "python" else self.pk.op_log())


def _final_mechanism_is_the_programs(
    fw: Any, robot: Any, start: Any, ops: list[PackOp], plan_folder: Path
) -> None:
    """The firmware's mechanism at the end (the harness's, from the step pulses and the
    switches): each bending motor within one step of the last BEND's target (the firmware
    rounds targets in single precision), the carriage at the last operation's pulley, every
    joint's true lock state the plan's."""
    w, cfg = fw.world(), fw.config
    last_bend = [o for o in ops if o.verb == "BEND"][-1]
    want = [round(last_bend.fields[f"t{i}_nm"] * 1e-9 * cfg.bend_steps_per_m) for i in (1, 2, 3, 4)]
    assert max(abs(a - b) for a, b in zip(w["bend"], want, strict=True)) <= 1, (w, want)
    assert w["carriage"] == (rail_before(robot, ops, len(ops) + 1) - 1) * cfg.rail_steps_per_pitch
    locks = "".join("L" if v else "F" for v in expected_locks(start, ops, len(ops)))
    assert w["locks"] == locks


@pytest.mark.parametrize("impl, fault, code, phrase, resumable", CASES)
def test_fault_matrix(
    plans: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    impl: str,
    fault: str,
    code: str,
    phrase: str,
    resumable: bool,
) -> None:
    """Each fault of the matrix in an ``rtr run`` of the demo plan: a safe stop whose
    journal agrees with the pack, no joint unlocked that the plan had not unlocked, then
    (where the fault is one-shot) ``--resume`` to completion with every operation done
    exactly once by the pack's own log.

    Where: every row on the Python pack (at 50 x speed); on the firmware in simavr, which
    runs in real time (a resumed run of the demo plan is ~15 s), the rows of
    ``FIRMWARE_ROWS``: one per fault kind (dead switch, reset, silent line) and one per
    stalled motor, since the firmware senses only the bending motors' stalls (``SENSES``),
    so its rail and winding stalls take another path (``NOSWITCH`` at the winding the
    stall spoiled, the rail unknown after it). The rows left to the Python pack strike the
    same code paths later in the plan. The firmware's end state is its mechanism (the
    harness's step pulses and switches), the Python pack's its joint angles against the
    plan's statics re-simulation."""
    folder = plans["obstacle-avoidance"]
    rb, start, plan = plan_start(folder)
    ops = expand_program(rb, json.loads((folder / "program.json").read_text()))
    journal = tmp_path / "j.sqlite"
    want_code, want_phrase = _expected(impl, fault, code, phrase)
    speed = SPEED if impl == "python" else 1.0
    with running_pack(impl, rb, tmp_path / "fw", start=start, fault=(fault,), speed=speed) as pk:
        pack = _Pack(impl, pk, rb)
        rc = _run(folder, pk.device, journal, "--ack-timeout", "0.1")
        err = capsys.readouterr().err
        assert rc == 1, err
        assert "SAFE STOP" in err and want_phrase in err and "--resume" in err
        assert "locked joints:" in err or want_code == "LINK"
        # the journal agrees with the pack
        db = sqlite3.connect(journal)
        confirmed = [r[0] for r in db.execute("SELECT op FROM ops ORDER BY op")]
        outcome, fault_json = db.execute(
            "SELECT outcome, fault FROM sessions ORDER BY id DESC LIMIT 1"
        ).fetchone()
        db.close()
        # a restart is POWER when the host sees the pack's RESET event while it waits, and
        # NOSESSION when its next command meets the restarted pack first (which comes first
        # is the pack's boot time against the host's poll: the firmware sends its RESET at
        # once, the Python pack is deaf for 0.2 s): the same fault, the same message
        same = {"NOSESSION", "POWER"} if want_code == "NOSESSION" else {want_code}
        assert outcome == "safe-stop" and json.loads(fault_json)["code"] in same
        done = pack.op_done
        assert confirmed == list(range(1, len(confirmed) + 1))
        if want_code == "LINK":  # the pack may finish the operation the lost link was waiting for
            assert done - 1 <= confirmed[-1] <= done
        else:
            assert confirmed[-1] == done
        faulted = ops[done]  # the operation that was running
        if FaultSpec.parse(fault).kind in ("stall", "no-switch"):
            struck = _struck(fault, ops)
            if want_code == "NOSWITCH" and FaultSpec.parse(fault).kind == "stall":
                # unseen: the pack completed the stalled operation; the first winding from
                # it on found no switch (a stalled rail left the carriage short of its pulley)
                struck = next(i for i in range(struck, len(ops)) if ops[i].verb == "WIND")
            assert done == struck, (done, struck)
        # no joint unlocked that the plan had not unlocked at that point
        allowed_free = {j + 1 for j, lk in enumerate(expected_locks(start, ops, done)) if not lk}
        if faulted.verb == "WIND" and faulted.action == "unlock":
            allowed_free.add(faulted.joint)
        assert pack.truly_free() <= allowed_free
        assert all(c in "LF?" for c in pack.locks)
        if want_code == "NOSWITCH":
            assert faulted.verb == "WIND" and f"joint {faulted.joint}" in err
            assert pack.locks[faulted.joint - 1] == "?"
        if resumable:
            rc2 = _run(folder, pk.device, journal, "--resume", "--json")
            out = json.loads(capsys.readouterr().out)
            assert rc2 == 0 and out["completed"], out
            if impl == "python":
                np.testing.assert_allclose(
                    pk.world.theta_deg, resim_final_deg(plan), atol=TOL_DEG, rtol=0
                )
            else:
                _final_mechanism_is_the_programs(pk, rb, start, ops, folder)
            _, dones = op_counts(pack.op_log())
            assert sorted(dones) == list(range(1, len(ops) + 1)) and set(dones.values()) == {1}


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


@pytest.mark.parametrize("cut", [0.5, 1.0])
def test_a_bend_stalled_at_its_end_then_resumed_ends_where_the_plan_does(
    plans: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    cut: float,
) -> None:
    """A bending stall cut at ``cut`` of the BEND's pack time (``_Op.cut_frac``: the
    scheduled point, not the wall clock when the phase ran, so a loaded machine cuts it
    where an idle one does), then ``--resume``: the robot ends where the plan's statics
    re-simulation puts it. At 1.0 the motors are at the goal already when the BEND comes
    again; that BEND completes the stopped step (its twin committed) and is no dwell: taken
    for one, it left the next steps' twin behind and the demo's last bend singular, joint 1
    at 0° instead of -20.1° (seen under load, when the cut phase ran late)."""
    from rtrkit.pack import sim as sim_mod
    from rtrkit.pack import sim_ops

    real = sim_ops.strike_midway

    def at(sim: Any, o: Any, pack_dt: float) -> None:
        real(sim, o, pack_dt)
        if o.cut_frac is not None:
            o.cut_frac = cut

    monkeypatch.setattr(sim_mod, "strike_midway", at)
    folder = plans["obstacle-avoidance"]
    _, _, plan = plan_start(folder)
    journal = tmp_path / "j.sqlite"
    sim = _sim(folder, ("stall:motor=bending:after=14",))
    try:
        assert _run(folder, sim.device, journal, "--ack-timeout", "0.1") == 1
        assert "motor stalled" in capsys.readouterr().err
        assert _run(folder, sim.device, journal, "--resume", "--json") == 0
        assert json.loads(capsys.readouterr().out)["completed"]
        np.testing.assert_allclose(sim.world.theta_deg, resim_final_deg(plan), atol=TOL_DEG, rtol=0)
        assert not sim.world.stopped_bend
    finally:
        sim.stop()
