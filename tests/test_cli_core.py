"""The core commands, in-process: info, pose, reproduce table2, demo, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from demo_run import DemoRun
from rtrkit import Robot
from rtrkit.cli import run
from rtrkit.model.tendons import displacements


def _json(capsys, argv):
    rc = run(argv)
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def test_info_yaml_is_a_valid_robot_file(capsys, tmp_path):
    assert run(["info", "paper-prototype", "--yaml"]) == 0
    text = capsys.readouterr().out
    p = tmp_path / "proto.yaml"
    p.write_text(text)
    assert Robot.load(p) == Robot.load("paper-prototype")
    data = _json(capsys, ["info", str(p), "--json"])
    assert data["joints"]["axes"] == "alternate" and data["geometry"]["d1"] == 0.005
    assert run(["info", "planar-6"]) == 0
    assert "total length" in capsys.readouterr().out


def test_pose_json_and_plot(capsys, tmp_path):
    png = tmp_path / "pose.png"
    data = _json(
        capsys,
        [
            "pose",
            "spatial-7",
            "--lock",
            "3=16deg,2,4,6",
            "--pull",
            "t2=3mm",
            "--json",
            "--plot",
            str(png),
        ],
    )
    assert png.stat().st_size > 10_000
    theta = np.array(data["theta_deg"])
    assert data["locked"] == [False, True, True, True, False, True, False]
    assert theta[2] == pytest.approx(16.0) and theta[[1, 3, 5]].tolist() == [0, 0, 0]
    np.testing.assert_allclose(theta[[0, 4, 6]], theta[0], atol=1e-12)
    # --pull counts from the start posture: t2's displacement grew by exactly 3 mm.
    robot = Robot.load("spatial-7")
    start = np.zeros(7)
    start[2] = np.radians(16.0)
    d_start = displacements(robot, start)[1]
    assert data["displacement_m"]["t2"] - d_start == pytest.approx(0.003, abs=1e-12)
    assert set(data) >= {"theta_deg", "locked", "displacement_m", "tip_position_m", "tip_z_axis"}
    assert np.linalg.norm(data["tip_z_axis"]) == pytest.approx(1.0)


def test_pose_angle_and_both_groups(capsys):
    data = _json(capsys, ["pose", "planar-7", "--angle", "x=-19.43deg", "--json"])
    np.testing.assert_allclose(data["theta_deg"], -19.43)
    data = _json(capsys, ["pose", "spatial-7", "--pull", "t1=2mm", "--pull", "t3=1mm", "--json"])
    th = np.array(data["theta_deg"])
    assert th[0] < 0 and th[1] > 0
    assert data["displacement_m"]["t1"] == pytest.approx(0.002, abs=1e-12)
    assert data["displacement_m"]["t3"] == pytest.approx(0.001, abs=1e-12)
    # Paying out t1 from the straight robot bends nothing: nothing pulls, t1 goes slack
    # (as the statics says). Bare numbers are metres.
    data = _json(capsys, ["pose", "planar-7", "--pull", "t1=-0.002", "--json"])
    assert data["slack"] == ["t1"] and data["theta_deg"] == [0.0] * 7
    assert data["displacement_m"]["t1"] == pytest.approx(-0.002)
    # Paying out t1 from a posture t1 holds bends the free joints back toward 0°.
    args = ["pose", "planar-7", "--lock", "1=-20deg", "--angle", "x=-30deg", "--json"]
    assert _json(capsys, args)["slack"] == []


def test_reproduce_table2(capsys):
    data = _json(capsys, ["reproduce", "table2", "--json"])
    for case in data["cases"]:
        np.testing.assert_allclose(case["theta_deg"], case["paper_theta_deg"], atol=0.005)
    assert run(["reproduce", "table2"]) == 0
    assert "-19.43" in capsys.readouterr().out


@pytest.mark.xdist_group("demo")
def test_demo_writes_figures(demo_run: DemoRun):
    # the session's one `rtr demo --out DIR` (tests/demo_run.py), read only
    out, d = demo_run.out, demo_run.folder
    pngs = sorted(p.name for p in d.glob("*.png"))
    assert "summary.png" in pngs and len(pngs) >= 3
    assert str(d) in out.replace("\n", "")
    # ... and ran the plan on the simulated pack, saying where its journal is
    assert "locked joints 1, 2, 3, 4, 5, 6, 7" in out.replace("\n", " ").replace(",  ", ", ")
    assert (d / "journal.sqlite").is_file()
    assert f"journal: {d / 'journal.sqlite'}" in out.replace("\n", "")


def _bad(capsys, tmp_path, mutate):
    data = yaml.safe_load(Robot.load("planar-7").to_yaml())
    mutate(data)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    rc = run(["info", str(p)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "Traceback" not in err and err.count("\n") == 1, err
    return err


@pytest.mark.parametrize(
    ("mutate", "needles"),
    [
        (lambda d: d["joints"].update(limt_deg=40), ["joints.limt_deg", "unknown field"]),
        (lambda d: d.pop("geometry"), ["geometry", "missing"]),
        (lambda d: d["geometry"].update(d3=-0.002), ["geometry", "d3", "-0.002"]),
        (lambda d: d["geometry"].update(d1=0), ["d1 is 0"]),
        (lambda d: d["joints"].update(axes=["x", "q"], count=None), ["joints.axes", "'q'"]),
        (lambda d: d["joints"].update(limit_deg=120), ["limit_deg", "120", "(0, 90]"]),
        (lambda d: d["joints"].update(k_free=[0.01] * 3), ["k_free lists 3", "7 joints"]),
    ],
)
def test_bad_robot_files_exit_2_with_one_line(capsys, tmp_path, mutate, needles):
    err = _bad(capsys, tmp_path, mutate)
    assert "bad.yaml" in err
    for n in needles:
        assert n in err, err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["info", "no-such-robot"], "not a preset"),
        (["pose", "planar-7", "--pull", "t5=3mm"], "t5"),
        (["pose", "planar-7", "--pull", "t1=3 furlongs"], "not a length"),
        (["pose", "planar-7", "--lock", "9"], "joint 9 does not exist"),
        (["pose", "planar-7", "--lock", "2=70deg"], "limit"),
        (["pose", "planar-7", "--angle", "x=80deg"], "limit"),
        (["pose", "planar-7", "--pull", "t1=40mm"], "limit"),
        (["pose", "planar-7", "--pull", "t3=1mm"], "planar"),
        (["pose", "planar-7", "--pull", "t1=1mm", "--pull", "t2=1mm"], "antagonistic"),
    ],
)
def test_bad_commands_exit_2(capsys, argv, needle):
    rc = run(argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and "Traceback" not in err


def test_malformed_yaml_cli(capsys, tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("name: [oops\n")
    assert run(["info", str(p)]) == 2
    assert "malformed YAML" in capsys.readouterr().err


def test_usage_error_is_status_2(capsys):
    assert run(["pose"]) == 2
    assert run(["frobnicate"]) == 2
