"""``rtr run`` bad input, ``rtr journal show``, manual ``rtr pack`` control, Ctrl-C."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pack_plans import plan_start, write_plan
from rtrkit.cli import run as cli
from rtrkit.model.robot import load_robot
from rtrkit.pack.driver import Pack
from rtrkit.pack.execute import execute, load_run_input
from rtrkit.pack.journal import Journal
from rtrkit.pack.sim import PackSimulator


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plan("narrow-gap", tmp_path_factory.mktemp("plan") / "narrow-gap")


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_bad_input_exits_2_naming_the_problem(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert "no such device" in _error(
        capsys, ["run", str(plan_dir), "--accept-unverified", "--port", "/dev/nope"]
    )
    assert "--port DEVICE (a pack) or --sim" in _error(
        capsys, ["run", str(plan_dir), "--accept-unverified"]
    )
    assert "not both" in _error(
        capsys, ["run", str(plan_dir), "--accept-unverified", "--sim", "--port", "/dev/null"]
    )
    assert "unknown kind" in _error(
        capsys, ["run", str(plan_dir), "--accept-unverified", "--sim", "--fault", "fire"]
    )
    assert "out of range" in _error(
        capsys, ["run", str(plan_dir), "--accept-unverified", "--sim", "--fault", "corrupt:rate=2"]
    )
    assert "no program.json" in _error(
        capsys, ["run", str(tmp_path), "--accept-unverified", "--sim"]
    )
    err = _error(
        capsys,
        [
            "run",
            str(plan_dir),
            "--accept-unverified",
            "--sim",
            "--resume",
            "--journal",
            str(tmp_path / "x"),
        ],
    )
    assert "does not exist" in err
    # a program for another robot: planar-7's program on paper-prototype
    err = _error(
        capsys, ["run", str(plan_dir), "--accept-unverified", "--sim", "--robot", "paper-prototype"]
    )
    assert "planned for planar-7, not paper-prototype" in err and "another robot" in err


def test_program_for_another_robot_is_refused(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    program = json.loads((plan_dir / "program.json").read_text())
    program["parameters"]["rail"]["pulley_pitch"] = 0.02
    bad = tmp_path / "program.json"
    bad.write_text(json.dumps(program))
    err = _error(capsys, ["run", str(bad), "--accept-unverified", "--sim", "--robot", "planar-7"])
    assert "another actuation pack" in err and "rail" in err
    assert "does not name its robot" in _error(
        capsys, ["run", str(bad), "--accept-unverified", "--sim"]
    )


def test_pack_of_another_geometry_is_refused(
    plan_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with PackSimulator(load_robot("planar-6")) as sim:
        err = _error(capsys, ["run", str(plan_dir), "--accept-unverified", "--port", sim.device])
    assert "does not fit planar-7" in err and "GEOMETRY" in err and "joints=6" in err


def test_robot_not_in_the_start_posture_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = write_plan("confined-channel", tmp_path / "cc")  # starts bent, joints 1-4 at 20°
    with PackSimulator(load_robot("planar-7")) as sim:  # powered up straight
        err = _error(capsys, ["run", str(folder), "--accept-unverified", "--port", sim.device])
    assert "not in the plan's start posture" in err


def test_journal_show(plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    journal = tmp_path / "j.sqlite"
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
                str(journal),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert cli(["journal", "show", str(journal), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ops_confirmed"] == data["ops_total"] == len(data["ops"]) > 5
    assert data["sessions"][0]["outcome"] == "completed"
    assert data["frames"]["tx"] > data["ops_total"] and data["frames"]["rx"] > data["ops_total"]
    assert cli(["journal", "show", str(journal)]) == 0
    out = capsys.readouterr().out
    assert "operations confirmed" in out and "bend" in out
    assert "no such file" in _error(capsys, ["journal", "show", str(tmp_path / "none")])


def test_manual_control(capsys: pytest.CaptureFixture[str]) -> None:
    rb = load_robot("planar-7")
    with PackSimulator(rb, speed=50) as sim:
        port = ["--port", sim.device, "--robot", "planar-7"]
        assert cli(["pack", "unlock", "7", *port]) == 0
        assert "LLLLLLF" in capsys.readouterr().out
        assert cli(["pack", "bend", "t2=+1mm", *port]) == 0
        assert "t2=+1.0000mm" in capsys.readouterr().out
        theta_free = float(sim.world.theta_deg[6])
        assert cli(["pack", "lock", "7", *port]) == 0
        assert "LLLLLLL" in capsys.readouterr().out
        assert cli(["pack", "status", *port, "--json"]) == 0
        st = json.loads(capsys.readouterr().out)
    assert st["locks"] == "LLLLLLL" and st["motor_positions_m"]["t2"] == pytest.approx(1e-3)
    # 1 mm of t2 over one free joint bends it positively (t2 shortens for theta > 0)
    assert theta_free > 5.0 and np.allclose(sim.world.theta_deg[:6], 0.0)
    assert cli(["pack", "status", "--sim", "--robot", "planar-7"]) == 0
    assert "locks" in capsys.readouterr().out


def test_ctrl_c_makes_a_safe_stop(plan_dir: Path, tmp_path: Path) -> None:
    rb, start, _ = plan_start(plan_dir)
    inp = load_run_input(plan_dir)

    def interrupt(op: object, left_s: float) -> None:
        if getattr(op, "op", 0) == 6:
            raise KeyboardInterrupt

    with (
        PackSimulator(rb, start_state=start, speed=50) as sim,
        Journal(tmp_path / "j.sqlite") as journal,
        Pack(sim.device) as pk,
    ):
        res = execute(pk, inp, journal, on_progress=interrupt)
        assert sim.state == "estop"
    assert not res.completed and res.fault is not None and res.fault["code"] == "INTERRUPT"
    assert res.ops_done == 5 and res.fault["op"] == 6


def test_resume_refuses_motors_moved_outside_the_job(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rb, start, _ = plan_start(plan_dir)
    journal = tmp_path / "j.sqlite"
    from rtrkit.pack.sim import FaultSpec

    with PackSimulator(
        rb, start_state=start, speed=50, faults=[FaultSpec.parse("stall:motor=rail:after=6")]
    ) as sim:
        args = [
            "run",
            str(plan_dir),
            "--accept-unverified",
            "--port",
            sim.device,
            "--journal",
            str(journal),
        ]
        assert cli(args) == 1
        capsys.readouterr()
        with Pack(sim.device) as pk:  # someone moves a motor on the bench
            pk.hello(rb)
            pk.clear()
            st = pk.status()
            pk.bend([st.motor_m[0], st.motor_m[1] + 1e-3, *st.motor_m[2:]], 0.5)
        err = _error(capsys, [*args, "--resume"])
        assert "bending motors moved since operation" in err and "t2" in err


def test_run_view_follows_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``rtr run --view``: a real viewer draws the plan at the pack time of each operation,
    ends on the program's last instant, and stops with the run (its port is closed after)."""
    import socket
    from urllib.parse import urlparse

    from rtrkit.cli.plan import write_outputs
    from rtrkit.planning.planner import plan

    folder = tmp_path / "narrow-gap"
    write_outputs(plan("narrow-gap", statics=True), folder, animation=False, progress=False)
    args = [
        "run",
        str(folder),
        "--accept-unverified",
        "--sim",
        "--speed",
        "20",
        "--journal",
        str(tmp_path / "j.sqlite"),
    ]
    assert cli([*args, "--view", "--json"]) == 0
    captured = capsys.readouterr()
    res = json.loads(captured.out)
    view = res["view"]
    assert res["completed"] and f"viewer: {view['url']}" in captured.err
    assert view["updates"] >= res["ops_total"]  # one per operation, and the end
    total = json.loads((folder / "program.json").read_text())["total_time_s"]
    assert view["time_s"] == pytest.approx(total, abs=1e-9)
    with socket.socket() as s, pytest.raises(OSError):
        s.settimeout(2)
        s.connect(("127.0.0.1", int(urlparse(view["url"]).port or 0)))
    # a program alone has no postures to draw: refused before the pack starts
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "program.json").write_text((folder / "program.json").read_text())
    err = _error(
        capsys, ["run", str(alone), "--accept-unverified", "--robot", "planar-7", "--sim", "--view"]
    )
    assert "--view" in err and "no plan.json" in err
