"""kill -9 of the driver at seeded random moments, then ``rtr run --resume``.

The simulated pack runs in its own process (``rtr pack serve``), the driver in another
(forked from the test process, running the library's driver as ``rtr run`` does), so that
``kill -9`` kills the driver alone, as a crash would. After 20 kills a real ``rtr run PLAN --resume`` finishes the
plan; the pack's operation log must show every operation started once and completed once
(nothing run twice, nothing skipped), and the pack's ground truth must match the plan's
statics re-simulation. Both processes are stopped by pid in ``finally``.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pack_plans import op_counts, plan_start, resim_final_deg, write_plan
from rtrkit.pack.driver import Pack
from rtrkit.pack.execute import execute, expand_program, load_run_input
from rtrkit.pack.journal import Journal

HERE = Path(__file__).resolve().parent
KILLS = 20
SEED = 20261215
SPEED = 5.0  # the demo plan's 12 s of pack time take 2.4 s: 20 kills land inside it


def _env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(HERE.parent / "src")
    env["PYTHONPATH"] = os.pathsep.join([src, str(HERE), env.get("PYTHONPATH", "")])
    return env


def _stop(proc: subprocess.Popen[bytes] | None) -> None:
    if proc is None or proc.poll() is not None:
        return
    os.kill(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


def _drive(folder: Path, link: Path, journal_path: Path, go: Any) -> None:
    """The driver process (forked from the test: no start-up cost): what ``rtr run`` does,
    resuming when the journal holds a run, as an operator would after a crash."""
    inp = load_run_input(folder)
    with Journal(journal_path) as journal, Pack(str(link)) as pack:
        resume = bool(journal.meta())
        go.set()
        execute(pack, inp, journal, resume=resume)


def _dones(oplog: Path) -> int:
    """The highest operation id the pack has completed (0: none yet)."""
    if not oplog.exists():
        return 0
    recs = [json.loads(x) for x in oplog.read_text().splitlines() if x.strip()]
    return max((r["op"] for r in recs if r["event"] == "done"), default=0)


def _starts(oplog: Path) -> int:
    if not oplog.exists():
        return 0
    return oplog.read_text().count('"event": "start"')


@pytest.mark.slow
def test_kill_driver_at_random_moments_then_resume(tmp_path: Path) -> None:
    folder = write_plan("obstacle-avoidance", tmp_path / "plan")
    rb, _, plan = plan_start(folder)
    n_ops = len(expand_program(rb, json.loads((folder / "program.json").read_text())))
    link, oplog, journal = tmp_path / "pack", tmp_path / "ops.jsonl", tmp_path / "j.sqlite"
    rtr = [sys.executable, "-c", "from rtrkit.cli import main; main()"]
    server: subprocess.Popen[bytes] | None = None
    ctx = multiprocessing.get_context("fork")
    driver: Any = None
    rng = random.Random(SEED)
    try:
        server = subprocess.Popen(
            [
                *rtr,
                "pack",
                "serve",
                "paper-prototype",
                "--speed",
                str(SPEED),
                "--link",
                str(link),
                "--start",
                str(folder),
                "--op-log",
                str(oplog),
            ],
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        t_end = time.monotonic() + 120
        while not link.exists():
            assert server.poll() is None, server.stderr.read().decode() if server.stderr else ""
            assert time.monotonic() < t_end, "the simulated pack did not start"
            time.sleep(0.1)
        progressed = mid_plan = 0
        last_done = 0
        for _ in range(KILLS):
            go = ctx.Event()
            driver = ctx.Process(target=_drive, args=(folder, link, journal, go))
            driver.start()
            assert go.wait(30), "the driver did not start"
            if rng.random() < 0.75:
                # mostly while operations run: wait for the pack to start one for this
                # driver, then a random moment (mid-operation, between acknowledgement and
                # journal commit, between operations)
                started = _starts(oplog)
                t_wait = time.monotonic() + 10
                while _starts(oplog) == started and time.monotonic() < t_wait:
                    if not driver.is_alive():
                        break
                    time.sleep(0.005)
                time.sleep(rng.uniform(0.0, 0.15))
            else:  # during the handshake and the reconciliation
                time.sleep(rng.uniform(0.0, 0.1))
            assert driver.pid is not None
            mid_plan += _dones(oplog) < n_ops  # the plan not yet finished at this kill
            os.kill(driver.pid, signal.SIGKILL)
            driver.join(timeout=10)
            driver = None
            done_now = _dones(oplog)
            progressed += done_now > last_done
            last_done = done_now
        final = subprocess.run(
            [
                *rtr,
                "run",
                str(folder),
                "--accept-unverified",  # the quasi-static plan of pack_plans (no replay)
                "--port",
                str(link),
                "--journal",
                str(journal),
                "--resume",
                "--json",
            ],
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
        if driver is not None and driver.is_alive() and driver.pid is not None:
            os.kill(driver.pid, signal.SIGKILL)
            driver.join(timeout=10)
        _stop(server)
    recs = [json.loads(x) for x in oplog.read_text().splitlines()]
    starts, dones = op_counts(recs)
    assert sorted(dones) == list(range(1, n_ops + 1)), "an operation was skipped"
    assert set(dones.values()) == {1}, "an operation completed twice"
    assert set(starts.values()) == {1}, "an operation was started twice"
    # the kills fell while the plan ran, not all before or after it: most before its last
    # operation was done (counted at each kill, so however fast or slow the machine ran
    # the drivers), and the plan went on between kills
    assert mid_plan >= KILLS // 2 and progressed >= 1, (mid_plan, progressed)
    np.testing.assert_allclose(truth, resim_final_deg(plan), atol=0.01, rtol=0)
