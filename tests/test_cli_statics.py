"""``rtr statics`` and ``rtr stiffness`` in-process."""

from __future__ import annotations

import json

import numpy as np

from rtrkit.cli import run

KEYS = {
    "theta_deg",
    "tension_n",
    "segment_tension_n",
    "displacement_m",
    "tip_position_m",
    "tip_z_axis",
    "residual_nm",
    "converged",
    "stable",
    "at_stop",
    "slack",
}


def _json(capsys, argv):
    rc = run(argv)
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def test_statics_json_keys_and_table2(capsys):
    data = _json(
        capsys,
        ["statics", "spatial-7", "--lock", "3=16deg,2,4,6", "--tension", "t1=0.7085", "--json"],
    )
    assert KEYS <= set(data)
    # Table II case 1 (the paper prints two decimals)
    np.testing.assert_allclose(data["theta_deg"], [-19.43, 0, 16, 0, -19.43, 0, -19.43], atol=0.005)
    assert data["converged"] and data["stable"] and data["at_stop"] == [] and data["slack"] == []
    assert set(data["tension_n"]) == {"t1", "t2", "t3", "t4"}
    assert len(data["segment_tension_n"]["t1"]) == 7


def test_statics_pull_matches_rtr_pose(capsys):
    # μ = 0 and no load: displacement control through the statics equals the ideal pose
    args = ["spatial-7", "--lock", "3=16deg,2,4,6", "--pull", "t1=2mm", "--json"]
    st = _json(capsys, ["statics", *args])
    pose = _json(capsys, ["pose", *args])
    np.testing.assert_allclose(st["theta_deg"], pose["theta_deg"], atol=1e-5)  # 1e-7 rad
    assert st["tension_n"]["t1"] > 0 and st["displacement_controlled"] == ["t1"]


def test_statics_loads_friction_and_plot(capsys, tmp_path):
    out = tmp_path / "st.png"
    data = _json(
        capsys,
        [
            "statics",
            "paper-prototype",
            "--lock",
            "3=16deg,2,4",
            "--tension",
            "t1=0.7085",
            "--paying-out",
            "t1",
            "--tip-force",
            "0,-0.0196,0",
            "--force-frame",
            "tip",
            "--gravity",
            "0,0,-9.81",
            "--link-mass",
            "0.001",
            "--plot",
            str(out),
            "--json",
        ],
    )
    assert out.stat().st_size > 10_000
    assert data["force_frame"] == "tip" and data["motion_sign"]["t1"] == -1
    assert data["mu"] == 0.085 and data["residual_nm"] <= 1e-10
    # paying out: the tension grows toward the tip
    assert data["segment_tension_n"]["t1"][-1] > data["tension_n"]["t1"]


def test_statics_table_output(capsys):
    assert run(["statics", "planar-7", "--tension", "t2=3"]) == 0
    text = capsys.readouterr().out
    assert "at stop" in text and "tip position" in text


def test_statics_bad_input_is_one_line(capsys):
    assert run(["statics", "planar-7", "--tip-force", "0,1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --tip-force") and err.count("\n") == 1
    assert run(["statics", "planar-7", "--tension", "t1=1", "--pull", "t1=1mm"]) == 2
    assert "either --tension or --pull" in capsys.readouterr().err


def test_stiffness_closed_form_and_cli(capsys, tmp_path):
    from rtrkit import Robot
    from rtrkit.model.stiffness import lock_pattern_stiffness

    rb = Robot.load("planar-7")
    # straight, unloaded, all free: lateral compliance Σ (tip z − joint z)² / K
    z_tip = rb.total_length_m
    z_joint = rb.d3 + rb.pitch_m * np.arange(7)
    closed = 1.0 / (np.sum((z_tip - z_joint) ** 2) / 0.01)
    rows = lock_pattern_stiffness(
        rb,
        {
            "free": {},
            "1-5 locked": {j: 0.0 for j in range(1, 6)},
            "all": {j: 0.0 for j in range(1, 8)},
        },
    )
    np.testing.assert_allclose(rows[0].directional_stiffness[0], closed, rtol=1e-12)
    closed_2 = 1.0 / (np.sum((z_tip - z_joint[5:]) ** 2) / 0.01)
    np.testing.assert_allclose(rows[1].directional_stiffness[0], closed_2, rtol=1e-12)
    assert np.all(np.isinf(rows[2].directional_stiffness))  # every joint rigidly locked
    out = tmp_path / "k.png"
    data = _json(
        capsys,
        ["stiffness", "paper-prototype", "--tension", "t1=0.3", "--plot", str(out), "--json"],
    )
    assert out.stat().st_size > 10_000 and len(data["patterns"]) == 5
    assert data["patterns"][0]["axes"] == ["x", "y", "z", "rot x", "rot y", "rot z"]
    assert run(["stiffness", "planar-7", "--pattern", "none", "--pattern", "2,4"]) == 0
    assert "tip stiffness" in capsys.readouterr().out
