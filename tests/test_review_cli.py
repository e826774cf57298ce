"""Review regressions: user errors through the CLI, figure paths, robots whose joints are all
y-joints, legends that must not hide the posture.

Each case here was found by using the CLI as a new user would; the expected values come from
closed forms written out below, not from the code under test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rtrkit import Robot
from rtrkit.cli import run

ALL_Y = """\
name: all-y
joints: {axes: [y, y, y]}
geometry: {d1: 0.005, d3: 0.005, r: 0.004}
"""


def _one_line_error(capsys, argv: list[str]) -> str:
    rc = run(argv)
    out = capsys.readouterr()
    assert rc == 2, (rc, out.out, out.err)
    lines = out.err.strip().splitlines()
    assert len(lines) == 1, out.err
    assert lines[0].startswith("error: ") and "Traceback" not in out.err
    return lines[0]


@pytest.fixture
def all_y(tmp_path):
    p = tmp_path / "all-y.yaml"
    p.write_text(ALL_Y)
    return str(p)


# ---- files the user names: one line, exit status 2 ------------------------------------------


def test_unwritable_output_files_are_one_line_errors(capsys, tmp_path):
    d = tmp_path / "adir"
    d.mkdir()
    msg = _one_line_error(capsys, ["export", "planar-7", "--mjcf", str(d)])
    assert str(d) in msg
    blocker = tmp_path / "file"
    blocker.write_text("x")
    # --out below a plain file: mkdir fails with an OSError inside the demo
    msg = _one_line_error(capsys, ["demo", "--out", str(blocker / "sub")])
    assert "file" in msg


@pytest.mark.parametrize(
    "command",
    [
        ["pose", "planar-7", "--pull", "t1=1mm"],
        ["statics", "planar-7", "--tension", "t1=0.3"],
        ["stiffness", "planar-7", "--pattern", "none"],
    ],
)
def test_figure_with_unsupported_suffix_or_a_directory(capsys, tmp_path, command):
    msg = _one_line_error(capsys, [*command, "--plot", str(tmp_path / "out.txt")])
    assert "'.txt'" in msg and ".png" in msg
    assert not (tmp_path / "out.txt").exists()
    msg = _one_line_error(capsys, [*command, "--plot", str(tmp_path)])
    assert "is a directory" in msg


def test_figure_without_suffix_reports_the_file_it_wrote(capsys, tmp_path):
    rc = run(["pose", "planar-7", "--pull", "t1=1mm", "--plot", str(tmp_path / "fig"), "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    written = json.loads(out.out)["plot"]
    assert written == str(tmp_path / "fig.png")
    assert (tmp_path / "fig.png").is_file()


# ---- command-line values --------------------------------------------------------------------


def test_a_joint_locked_twice_at_different_angles_is_an_error(capsys):
    msg = _one_line_error(capsys, ["pose", "planar-7", "--lock", "3=16deg,3=10deg"])
    assert "joint 3 given twice" in msg
    assert run(["pose", "planar-7", "--lock", "3,3", "--json"]) == 0  # same angle: harmless
    capsys.readouterr()


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_tension_names_the_option(capsys, value):
    msg = _one_line_error(capsys, ["statics", "planar-7", "--tension", f"t1={value}"])
    assert msg.startswith("error: --tension t1:") and "finite" in msg


def test_unreachable_displacement_message_lists_plain_joint_numbers(capsys):
    msg = _one_line_error(capsys, ["pose", "planar-7", "--pull", "t1=-60mm"])
    assert "np.int64" not in msg and "[1, 2, 3, 4, 5, 6, 7]" in msg


def test_statics_with_every_joint_locked_says_so_instead_of_nan(capsys):
    rc = run(["statics", "planar-7", "--lock", "1,2,3,4,5,6,7", "--tension", "t1=1"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "nan" not in out.out and "no joint free to move" in out.out


# ---- a robot whose joints are all y-joints (planar, bending in x-z) ------------------------


def _planar_tip(theta_rad: np.ndarray, d3: float, pitch: float, tip: float) -> np.ndarray:
    """Tip of a planar chain in its bending plane: (lateral, z), closed form."""
    phi = np.cumsum(theta_rad)
    lat = pitch * np.sin(phi[:-1]).sum() + tip * math.sin(phi[-1])
    z = d3 + pitch * np.cos(phi[:-1]).sum() + tip * math.cos(phi[-1])
    return np.array([lat, z])


def test_all_y_robot_can_be_driven_and_bends_toward_plus_x(capsys, all_y):
    rc = run(["pose", all_y, "--angle", "y=10deg", "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    data = json.loads(out.out)
    assert data["theta_deg"] == pytest.approx([10.0] * 3, abs=1e-12)
    lat, z = _planar_tip(np.radians([10.0] * 3), 0.005, 0.01, 0.01)
    # docs/model.md#frames: Rot(y, θ > 0) tips +z toward +x; closed form agrees to rounding (1e-12 m)
    assert data["tip_position_m"] == pytest.approx([lat, 0.0, z], abs=1e-12)
    assert data["displacement_m"]["t3"] > 0  # t3 (+x hole) is the tendon that shortens
    msg = _one_line_error(capsys, ["pose", all_y, "--pull", "t1=1mm"])
    assert "has none" in msg and "yyy" in msg
    msg = _one_line_error(capsys, ["pose", "planar-7", "--angle", "y=5deg"])
    assert "no y-joints" in msg


def test_all_y_robot_is_drawn_in_the_x_z_plane(all_y):
    from rtrkit.viz.plotting import projections

    assert projections(Robot.load(all_y)) == [(0, 2, "x-z plane")]
    assert projections(Robot.load("planar-7")) == [(1, 2, "y-z plane")]


def test_all_y_robot_compliance_is_in_the_x_z_plane(all_y):
    from rtrkit.model import statics

    rb = Robot.load(all_y)
    res = statics.solve(rb, np.zeros(3, bool), np.zeros(3))
    comp = statics.tip_compliance(rb, res)
    assert comp.labels == ("x", "z", "rot y")
    # straight, all free: C_xx = Σ (z_tip − z_j)² / K with arms 30, 20, 10 mm and K = 0.01
    c_xx = (0.03**2 + 0.02**2 + 0.01**2) / 0.01
    assert comp.matrix[0, 0] == pytest.approx(c_xx, rel=1e-9)  # linear algebra only: 1e-9
    # rotation about y: Σ 1/K, and the coupling x–rot y: Σ arm/K (δx = arm·δθ)
    assert comp.matrix[2, 2] == pytest.approx(3 / 0.01, rel=1e-9)
    assert comp.matrix[0, 2] == pytest.approx((0.03 + 0.02 + 0.01) / 0.01, rel=1e-9)


# ---- legends -------------------------------------------------------------------------------


def test_posture_legend_lies_outside_the_axes():
    from rtrkit.viz.plotting import _legend_handles, new_posture_figure, place_legend, pyplot

    rb = Robot.load("planar-7")
    fig, axs = new_posture_figure(rb)
    place_legend(axs[0], _legend_handles())
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    leg = axs[0].get_legend().get_window_extent(renderer)
    box = axs[0].get_window_extent(renderer)
    pyplot().close(fig)
    assert leg.y1 <= box.y0  # entirely below the panel: it cannot cover the robot


def test_export_says_that_friction_is_not_exported(capsys, tmp_path):
    assert run(["export", "paper-prototype", "--mjcf", str(tmp_path / "m.xml")]) == 0
    out = capsys.readouterr().out
    assert "frictionless" in out and "0.085" in out
    assert run(["export", "planar-7", "--mjcf", str(tmp_path / "p.xml")]) == 0
    assert "frictionless" not in capsys.readouterr().out  # μ = 0: nothing dropped


TDR = """\
name: tdr-2
joints: {axes: planar, count: 6}
geometry: {d1: 0.005, d3: 0.005, r: 0.004}
segments: [3, 3]
"""


def test_tdr_locks_must_hold_whole_segments(capsys, tmp_path):
    p = tmp_path / "tdr.yaml"
    p.write_text(TDR)
    for command in (
        ["pose", str(p), "--pull", "t1=1mm"],
        ["statics", str(p), "--tension", "t1=0.3"],
    ):
        msg = _one_line_error(capsys, [*command, "--lock", "2"])
        assert "segment 1" in msg and "[1, 2, 3]" in msg
        msg = _one_line_error(capsys, [*command, "--lock", "1,2,3=5deg"])  # unequal angles
        assert "one angle" in msg
    rc = run(["pose", str(p), "--lock", "1,2,3", "--pull", "t1=1mm", "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    th = json.loads(out.out)["theta_deg"]
    assert th[:3] == [0.0, 0.0, 0.0] and th[3] == th[4] == th[5] < 0  # segment 2 bends as one
    msg = _one_line_error(capsys, ["stiffness", str(p), "--pattern", "2"])
    assert "--pattern 2" in msg
    # the default patterns keep only those a TDR can take
    rc = run(["stiffness", str(p), "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    names = [q["name"] for q in json.loads(out.out)["patterns"]]
    assert names == ["all free", "proximal half locked", "distal half locked"]
