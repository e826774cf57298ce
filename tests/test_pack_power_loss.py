"""Power loss of the simulated pack: ``kill -9`` of ``rtr pack serve``, serve again, resume.

Issue 21: the simulated pack's "non-volatile" memory used to die with its process, so after
a power loss ``--resume`` was refused ("the pack's last job is none") and so was a fresh
run (the robot was no longer in the start posture). Now the pack keeps it in a state file
(``rtr pack serve --state FILE``; default beside ``--link``), written atomically.

End to end with real processes: the pack (``rtr pack serve``) and the driver (``rtr run
--port``) each in its own process. The pack is killed (SIGKILL, by pid) at seeded points
chosen by operation count (during operation K, or between K and K + 1), served again on the same state file, and the run
resumed with the exact command its safe stop printed. A kill *during* operation K is the
pack's own ``--fault kill:op=K`` (it sends itself SIGKILL half-way through K, so the cut
falls inside K however loaded the machine is); a kill *between* operations is sent from
here once the log shows K done (it may land in K + 1 as it begins, which the checks allow). The pack's operation log must show
every operation completed exactly once and none started more than twice (an operation
the power cut is started again: the protocol's only repetition, docs/protocol.md); the
robot must end where the plan's statics re-simulation puts it. Every process is stopped
by its pid in ``finally``.
"""

from __future__ import annotations

import json
import os
import random
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pack_plans import op_counts, plan_start, resim_final_deg, write_plan
from rtrkit.model.robot import load_robot
from rtrkit.pack.driver import Pack
from rtrkit.pack.execute import expand_program
from rtrkit.pack.journal import Journal
from rtrkit.pack.sim import PackSimulator

HERE = Path(__file__).resolve().parent
SEED = 20261222
KILLS = 4
SPEED = 1.0
RTR = [sys.executable, "-c", "from rtrkit.cli import main; main()"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE.parent / "src"), env.get("PYTHONPATH", "")])
    return env


def _kill(proc: subprocess.Popen[bytes] | None, sig: int = signal.SIGTERM) -> None:
    if proc is None or proc.poll() is not None:
        return
    os.kill(proc.pid, sig)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


def _records(oplog: Path) -> list[dict[str, Any]]:
    if not oplog.exists():
        return []
    return [json.loads(x) for x in oplog.read_text().splitlines() if x.strip()]


def _seen(oplog: Path, op: int, event: str) -> bool:
    return any(r["op"] == op and r["event"] == event for r in _records(oplog))


def test_state_file_survives_and_refuses_another_robot(tmp_path: Path) -> None:
    """In-process: the state a pack leaves is what a new pack on the file powers up with;
    a pack of another geometry refuses the file; --fresh starts over."""
    rb = load_robot("planar-7")
    state = tmp_path / "pack.state.json"
    with PackSimulator(rb, speed=50, state=state) as sim, Pack(sim.device) as pk:
        pk.hello(rb)
        pk.open_job("job-a")
        pk.home(op=1)
        pk.rail(14, op=2)  # planar-7, paired: pulley 14 unlocks joint 7
        pk.wind(14, 0.02, 10.0, op=3)
    d = json.loads(state.read_text())
    assert (d["job"], d["op_done"], d["op_run"], d["locks"]) == ("job-a", 3, 0, "LLLLLLF")
    again = PackSimulator(rb, speed=50, state=state)
    assert again.restored and (again.job, again.op_done, again.locks) == (
        "job-a",
        3,
        list("LLLLLLF"),
    )
    assert again.rail is None  # volatile: unknown until HOME
    assert again.world.locked.tolist() == [True] * 6 + [False]
    with pytest.raises(Exception, match="not planar-6"):
        PackSimulator(load_robot("planar-6"), state=state)
    assert not PackSimulator(rb, state=state, fresh=True).restored


@pytest.mark.slow
def test_kill_pack_at_seeded_operations_then_resume(tmp_path: Path) -> None:
    folder = write_plan("obstacle-avoidance", tmp_path / "plan")
    rb, _, plan = plan_start(folder)
    n_ops = len(expand_program(rb, json.loads((folder / "program.json").read_text())))
    ops = expand_program(rb, json.loads((folder / "program.json").read_text()))
    rng = random.Random(SEED)
    # seeded, by operation count: during a winding (its lock uncertain), a bend, a rail
    # move (the rail lost), and between two operations
    by_verb = {v: [o.op for o in ops if o.verb == v and o.op > 1] for v in ("WIND", "BEND", "RAIL")}
    kills = sorted(
        [(rng.choice(by_verb[v]), "start") for v in ("WIND", "BEND", "RAIL")]
        + [(rng.randrange(2, n_ops), "done")]
    )
    assert len({k for k, _ in kills}) == KILLS
    # a kill between K and K + 1 may land as K + 1 begins (started twice); a cut of K + 1
    # then would start it a third time: the seeded kills are not so placed
    assert not {k + 1 for k, e in kills if e == "done"} & {k for k, e in kills if e == "start"}
    link, oplog, state = tmp_path / "pack", tmp_path / "ops.jsonl", tmp_path / "pack.state"
    journal = tmp_path / "j.sqlite"
    server: subprocess.Popen[bytes] | None = None
    driver: subprocess.Popen[bytes] | None = None

    def serve(fault: list[str]) -> subprocess.Popen[bytes]:
        if link.is_symlink():
            link.unlink()  # the killed pack's link points at its dead pty
        proc = subprocess.Popen(
            [
                *RTR,
                *("pack", "serve", "paper-prototype", "--speed", str(SPEED)),
                *("--link", str(link), "--start", str(folder), "--op-log", str(oplog)),
                *("--state", str(state), *fault),
            ],
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        t_end = time.monotonic() + 120  # a safety net, not a measurement
        while not link.exists():
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < t_end, "the simulated pack did not start"
            time.sleep(0.05)
        return proc

    command = shlex.join(
        [
            "rtr",
            "run",
            str(folder),
            "--accept-unverified",
            "--port",
            str(link),
            "--journal",
            str(journal),
        ]
    )
    try:
        for k, event in kills:
            server = serve(["--fault", f"kill:op={k}"] if event == "start" else [])
            argv = shlex.split(command)
            assert argv[:2] == ["rtr", "run"]
            driver = subprocess.Popen(
                [*RTR, *argv[1:], "--json"],
                env=_env(),
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
            if event == "start":  # the pack cuts its own power half-way through k
                try:
                    assert server.wait(timeout=120) == -signal.SIGKILL  # a safety net
                except subprocess.TimeoutExpired:
                    raise AssertionError(f"the pack was not cut during operation {k}") from None
                assert _seen(oplog, k, "power-cut") and not _seen(oplog, k, "done")
            else:
                t_end = time.monotonic() + 120
                while not _seen(oplog, k, event):
                    assert driver.poll() is None, b"\n".join(driver.communicate()).decode()
                    assert time.monotonic() < t_end, f"operation {k} never reached {event}"
                    time.sleep(0.002)
                os.kill(server.pid, signal.SIGKILL)  # the power loss
                server.wait(timeout=10)
            out, err = driver.communicate(timeout=60)
            assert driver.returncode == 1, err.decode()
            res = json.loads(out)
            assert not res["completed"] and res["fault"]["code"] == "LINK", res
            # the complete command to run next, as the safe stop prints it
            command = res["resume_command"]
            assert "--resume" in command and f"--port {link}" in command
            driver = None
        server = serve([])
        final = subprocess.run(
            [*RTR, *shlex.split(command)[1:], "--json"],
            env=_env(),
            capture_output=True,
            timeout=120,
        )
        assert final.returncode == 0, final.stderr.decode()
        out = json.loads(final.stdout)
        assert out["completed"] and out["locked"] == list(range(1, rb.n_joints + 1))
        with Pack(str(link)) as pk:
            pk.hello(rb)
            truth = np.asarray(pk.sim_theta_deg())
    finally:
        _kill(driver, signal.SIGKILL)
        _kill(server)
    starts, dones = op_counts(_records(oplog))
    assert sorted(dones) == list(range(1, n_ops + 1)), "an operation was skipped"
    assert set(dones.values()) == {1}, "an operation completed twice"
    # only an operation a power cut interrupted is started again: the one killed during
    # it, or, for a kill between operations, the next one if it had just begun
    twice = {k for k, n in starts.items() if n == 2}
    assert max(starts.values()) <= 2
    assert twice <= {k for k, _ in kills} | {k + 1 for k, e in kills if e == "done"}
    assert all(starts[k] == 2 for k, e in kills if e == "start"), "a cut operation not redone"
    with Journal(journal) as j:
        sessions = j.sessions()
        assert sorted(j.confirmed()) == list(range(1, n_ops + 1))
    assert [s["kind"] for s in sessions] == ["new"] + ["resume"] * KILLS
    np.testing.assert_allclose(truth, resim_final_deg(plan), atol=0.01, rtol=0)
