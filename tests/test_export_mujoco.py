"""MJCF / URDF export and the independent physics check: MuJoCo stepped to rest."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rtrkit import Robot, statics
from rtrkit.cli import run
from rtrkit.export.mjcf import mujoco_equilibrium, to_mjcf, to_urdf
from rtrkit.model.tendons import tendon_lengths

mujoco = pytest.importorskip("mujoco")  # the `sim` extra; make test installs it

SPATIAL = Robot.load("spatial-7")
PLANAR = Robot.load("planar-7")
SOFT = SPATIAL.with_changes(joints={**SPATIAL.joints.model_dump(), "k_lock": 0.5})

# MuJoCo is stepped until the angles change by < 1e-10 rad over 200 steps; the statics
# converge to 1e-10 N·m (1e-8 rad). The issue asks for 0.01°; observed agreement is ~1e-7°.
TOL_DEG = 0.01

CASES = [
    # robot, locked, lock angles (deg), tensions (N), tip force (N), frame, gravity
    (
        PLANAR,
        [0, 0, 1, 0, 0, 0, 0],
        [0, 0, 10, 0, 0, 0, 0],
        [0.5, 0, 0, 0],
        [0, 0.01, 0],
        "world",
        None,
    ),
    (
        SPATIAL,
        [0, 1, 1, 1, 0, 1, 0],
        [0, 0, 16, 0, 0, 0, 0],
        [0.7085, 0, 0, 0],
        [0, 0, 0],
        "world",
        None,
    ),
    (
        SPATIAL,
        [0, 0, 1, 0, 0, 1, 0],
        [0, 0, -8, 0, 0, 5, 0],
        [0.3, 0, 0.4, 0],
        [0.005, 0.01, 0],
        "tip",
        None,
    ),
    (
        SOFT,
        [1, 0, 0, 1, 0, 0, 0],
        [10, 0, 0, -10, 0, 0, 0],
        [0, 0.4, 0, 0.2],
        [0, 0, -0.01],
        "world",
        [0, -9.81, 0],
    ),
]


@pytest.mark.parametrize(
    "case", CASES, ids=["planar-world", "table2", "spatial-tip", "compliant-gravity"]
)
def test_mujoco_rest_matches_statics(case):
    robot, locked, lock_deg, tension, force, frame, gravity = case
    locked = np.array(locked, bool)
    theta_lock = np.radians(lock_deg)
    mass = 0.002
    res = statics.solve(
        robot,
        locked,
        theta_lock,
        tension_n=tension,
        tip_force_n=force,
        force_frame=frame,
        mu=0.0,
        gravity_m_s2=gravity,
        link_mass_kg=mass if gravity is not None else 0.0,
    )
    q, _ = mujoco_equilibrium(
        robot,
        locked=locked,
        theta_lock_rad=theta_lock,
        tension_n=tension,
        tip_force_n=force,
        force_frame=frame,
        gravity_m_s2=(0, 0, 0) if gravity is None else gravity,
        link_mass_kg=mass,
    )
    assert np.degrees(np.abs(q - res.theta_rad)).max() < TOL_DEG
    if robot.k_lock_per_joint is not None:
        assert np.any(np.abs(q[locked] - theta_lock[locked]) > 1e-5)  # compliant locks do yield


def test_mjcf_structure_and_tendon_lengths():
    locked = np.array([0, 1, 0, 0, 0, 1, 0], bool)
    theta_lock = np.radians([0, 12, 0, 0, 0, -7, 0])
    model = mujoco.MjModel.from_xml_string(
        to_mjcf(SPATIAL, locked=locked, theta_lock_rad=theta_lock)
    )
    # rigid locks are removed joints
    assert model.njnt == 5 and model.ntendon == 4 and model.nu == 4
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    theta = np.where(locked, theta_lock, rng.uniform(-0.8, 0.8, 7))
    data.qpos[:] = theta[~locked]
    mujoco.mj_forward(model, data)
    # MuJoCo's spatial tendon lengths (site to site) equal the closed forms (docs/model.md#tendon-lengths)
    np.testing.assert_allclose(data.ten_length, tendon_lengths(SPATIAL, theta), atol=1e-12)
    tip = data.site_xpos[model.site("tip").id]
    np.testing.assert_allclose(
        tip, statics.solve(SPATIAL, np.ones(7, bool), theta).tip_position_m, atol=1e-12
    )


def test_urdf_is_well_formed():
    locked = np.array([0, 1, 0, 0, 0, 0, 0], bool)
    root = ET.fromstring(
        to_urdf(SPATIAL, locked=locked, theta_lock_rad=np.radians([0, 5, 0, 0, 0, 0, 0]))
    )
    joints = root.findall("joint")
    assert [j.get("type") for j in joints].count("revolute") == 6
    assert [j.get("type") for j in joints].count("fixed") == 2  # the lock and the tip
    axes = [j.find("axis").get("xyz") for j in joints if j.get("type") == "revolute"]
    # joints 1, 3, 4, 5, 6, 7 (joint 2 locked): x, x, y, x, y, x
    assert axes == ["1 0 0", "1 0 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0"]


def test_export_cli_writes_both(tmp_path, capsys):
    mj, ur = tmp_path / "r.xml", tmp_path / "r.urdf"
    assert (
        run(
            ["export", "paper-prototype", "--lock", "3=16deg", "--mjcf", str(mj), "--urdf", str(ur)]
        )
        == 0
    )
    model = mujoco.MjModel.from_xml_path(str(mj))
    assert model.njnt == 6
    ET.parse(ur)
    assert run(["export", "planar-7"]) == 2
    assert "--mjcf" in capsys.readouterr().err
