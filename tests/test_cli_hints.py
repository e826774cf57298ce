"""What ``rtr run`` tells a person (issue 21): "next:" commands that work, JSON errors,
faults that cannot fire, fault messages that agree with themselves.

* every safe stop's ``next:`` line ends with a command; run literally (``shlex.split``, the
  same arguments), it resumes the run and completes the plan: with ``--port`` and
  ``--journal`` (a pack that stays up), and with ``--sim`` (the simulated pack powers up
  from the state it left beside the journal);
* with ``--json`` an exit-2 error prints a JSON object on stdout, for several commands and
  for a usage error;
* ``--fault`` naming a joint the robot does not have, or one the plan never operates, is
  refused (exit 2) naming the valid joints;
* a lossy line's message does not say "nothing received" when bytes keep coming; a stall
  names its motor.
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
from pathlib import Path

import pytest

from pack_plans import op_counts, plan_start, write_plan
from rtrkit.cli import run as cli
from rtrkit.pack.execute import expand_program
from rtrkit.pack.sim import FaultSpec, PackSimulator

SPEED = 50.0


@pytest.fixture(scope="module")
def plan_src(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plan("obstacle-avoidance", tmp_path_factory.mktemp("plan") / "oa")


@pytest.fixture
def plan_dir(plan_src: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(plan_src, tmp_path / "oa"))


def _next_command(err: str) -> list[str]:
    """The command at the end of the safe stop's ``next:`` line, as argv (without "rtr")."""
    lines = [ln for ln in err.splitlines() if ln.strip().startswith("next:")]
    assert len(lines) == 1, err
    m = re.search(r"`([^`]+)`\s*$", lines[0])
    assert m, lines[0]
    argv = shlex.split(m.group(1))
    assert argv[:2] == ["rtr", "run"], argv
    return argv[1:]


def _n_ops(folder: Path) -> int:
    rb, _, _ = plan_start(folder)
    return len(expand_program(rb, json.loads((folder / "program.json").read_text())))


def test_next_command_with_port_and_journal_resumes(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rb, start, _ = plan_start(plan_dir)
    journal = tmp_path / "elsewhere" / "run.sqlite"  # not the default: the hint must say it
    sim = PackSimulator(
        rb, start_state=start, speed=SPEED, faults=[FaultSpec.parse("stall:motor=rail:after=4")]
    ).start()
    try:
        args = [
            "run",
            str(plan_dir),
            "--accept-unverified",
            "--port",
            sim.device,
            "--journal",
            str(journal),
        ]
        assert cli([*args, "--ack-timeout", "0.1"]) == 1
        argv = _next_command(capsys.readouterr().err)
        assert argv[argv.index("--port") + 1] == sim.device
        assert argv[argv.index("--journal") + 1] == str(journal)
        assert argv[argv.index("--ack-timeout") + 1] == "0.1" and argv[-1] == "--resume"
        assert cli(argv) == 0  # run literally
        assert "done:" in capsys.readouterr().out
        _, dones = op_counts(sim.op_log)
    finally:
        sim.stop()
    assert sorted(dones) == list(range(1, _n_ops(plan_dir) + 1)) and set(dones.values()) == {1}


@pytest.mark.parametrize(
    "fault, journal_opt",
    [("reset:after=12", True), ("no-switch:joint=3:after=8", False), ("silent:after=9", True)],
)
def test_next_command_with_sim_resumes(
    plan_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    fault: str,
    journal_opt: bool,
) -> None:
    """``--sim``: the in-process pack ends with the command, its state stays beside the
    journal, and the printed command (without the fault: repaired) powers it up again."""
    extra = ["--journal", str(tmp_path / "j.sqlite")] if journal_opt else []
    args = ["run", str(plan_dir), "--accept-unverified", "--sim", "--speed", f"{SPEED:g}", *extra]
    assert cli([*args, "--fault", fault, "--ack-timeout", "0.1"]) == 1
    err = capsys.readouterr().err
    argv = _next_command(err)
    assert "--sim" in argv and argv[argv.index("--speed") + 1] == f"{SPEED:g}"
    assert ("--journal" in argv) == journal_opt and "--fault" not in argv
    assert cli([*argv, "--json"]) == 0, capsys.readouterr()
    out = json.loads(capsys.readouterr().out)
    assert out["completed"] and out["ops_done"] == _n_ops(plan_dir)


def test_interrupt_hint_and_json_result_carry_the_command(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [
        "run",
        str(plan_dir),
        "--accept-unverified",
        "--sim",
        "--speed",
        "50",
        "--fault",
        "stall:after=6",
        "--json",
    ]
    assert cli(args) == 1
    out = json.loads(capsys.readouterr().out)
    argv = shlex.split(out["resume_command"])
    assert cli(argv[1:]) == 0


@pytest.mark.parametrize(
    "argv, phrase",
    [
        (["run", "{empty}", "--accept-unverified", "--sim", "--json"], "no program.json"),
        (["journal", "show", "{empty}/none.sqlite", "--json"], "no such file"),
        (["pack", "status", "--port", "/dev/nope", "--json"], "no such device"),
        (
            [
                "run",
                "{plan}",
                "--accept-unverified",
                "--sim",
                "--fault",
                "no-switch:joint=9",
                "--json",
            ],
            "1..7",
        ),
        (["run", "--json"], "Missing argument"),  # a usage error
        (["pack", "status", "--sim", "--bogus", "--json"], "No such option"),
    ],
)
def test_json_errors(
    plan_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    phrase: str,
) -> None:
    (tmp_path / "empty").mkdir()
    argv = [a.format(empty=tmp_path / "empty", plan=plan_dir) for a in argv]
    assert cli(argv) == 2
    captured = capsys.readouterr()
    err = json.loads(captured.out)
    assert set(err) >= {"error", "kind", "exit_status"} and err["exit_status"] == 2
    assert phrase in err["error"]
    assert "Traceback" not in captured.err and captured.err.strip()  # the line stays


def test_fault_on_a_joint_out_of_range_or_never_operated(
    plan_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rb, _, _ = plan_start(plan_dir)
    ops = expand_program(rb, json.loads((plan_dir / "program.json").read_text()))
    wound = sorted({o.joint for o in ops if o.verb == "WIND"})
    idle = [j for j in range(1, rb.n_joints + 1) if j not in wound]
    assert rb.n_joints == 7 and idle  # the demo plan leaves some joints alone
    run = ["run", str(plan_dir), "--accept-unverified", "--sim", "--speed", "50"]
    assert cli([*run, "--fault", "no-switch:joint=9"]) == 2
    err = capsys.readouterr().err
    assert "joint=9" in err and "1..7" in err
    assert cli([*run, "--fault", f"no-switch:joint={idle[0]}"]) == 2
    err = capsys.readouterr().err
    assert f"never operates joint {idle[0]}" in err
    assert ", ".join(map(str, wound)) in err
    assert cli([*run, "--fault", f"stall:after={len(ops)}"]) == 2
    assert "never fires" in capsys.readouterr().err
    assert cli([*run, "--fault", "stall:joint=1:motor=rail"]) == 2
    assert "winding motor" in capsys.readouterr().err
    assert cli([*run, "--fault", "corrupt:joint=1"]) == 2
    assert "not a joint" in capsys.readouterr().err
    assert cli(["pack", "serve", "paper-prototype", "--fault", "stall:joint=8"]) == 2
    assert "1..7" in capsys.readouterr().err
    # op=K names the job's operation K: one past the last is refused, as is op= on the
    # line's byte faults; kill would cut rtr run's own process with --sim
    assert cli([*run, "--fault", f"stall:op={len(ops) + 1}"]) == 2
    assert f"the plan has {len(ops)} operations" in capsys.readouterr().err
    assert cli([*run, "--fault", "corrupt:op=2"]) == 2
    assert "not an operation" in capsys.readouterr().err
    assert cli([*run, "--fault", "stall:op=0"]) == 2
    assert "op >= 1" in capsys.readouterr().err
    assert cli([*run, "--fault", "kill:op=2"]) == 2
    assert "rtr pack serve" in capsys.readouterr().err


def test_noisy_line_message_is_consistent(
    plan_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        cli(
            [
                "run",
                str(plan_dir),
                "--accept-unverified",
                "--sim",
                "--fault",
                "drop:rate=0.05",
                "--json",
            ]
        )
        == 2
    )
    msg = json.loads(capsys.readouterr().out)["error"]
    m = re.search(r"(\d+) tries of HELLO", msg)
    assert m and int(m.group(1)) == 200  # the driver's try budget, not a silence
    assert "nothing received" not in msg and "too noisy" in msg


@pytest.mark.parametrize("motor", ["bending", "rail", "winding"])
def test_stall_names_its_motor(
    plan_dir: Path, capsys: pytest.CaptureFixture[str], motor: str
) -> None:
    args = [
        "run",
        str(plan_dir),
        "--accept-unverified",
        "--sim",
        "--speed",
        "20",
        "--fault",
        f"stall:motor={motor}:after=4",
    ]
    assert cli(args) == 1
    err = capsys.readouterr().err
    assert f"check the {motor} motor" in err and "?" not in err.split("next:")[1].split(";")[0]
    assert f"the {motor} motor" in err.split("SAFE STOP:")[1].splitlines()[0]


def test_no_numpy_warning_from_the_statics_on_absurd_tensions(tmp_path: Path) -> None:
    """A plan's tensions of 1e160-1e200 N (a user's plan with odd numbers) made the plain
    Python statics kernel (rtrkit.model._statics_kernel, what runs before numba is loaded)
    square a residual past the float range: numpy's "overflow encountered in scalar
    multiply" reached the user. Now the solve reports a non-convergence, warning-free (run
    with RuntimeWarning as an error, numba off, in a fresh interpreter)."""
    import os
    import subprocess
    import sys

    code = """
import numpy as np
from rtrkit.model.errors import ConvergenceError
from rtrkit.model.robot import load_robot
from rtrkit.model import statics
rb = load_robot("paper-prototype")
n = rb.n_joints
for t in (1e160, 1e200):
    try:
        statics.solve(rb, locked=np.zeros(n, bool), theta_lock_rad=np.zeros(n),
                      tension_n=np.array([t, 0.0, 0.0, 0.0]), mu=rb.mu,
                      theta_init_rad=np.full(n, 1.5))
    except ConvergenceError as exc:
        print("not converged:", exc)
"""
    env = {**os.environ, "RTRKIT_NO_NUMBA": "1"}
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")])
    out = subprocess.run(
        [sys.executable, "-W", "error::RuntimeWarning", "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    assert "RuntimeWarning" not in out.stderr and "overflow" not in out.stderr
    assert out.stdout.count("not converged:") == 2
