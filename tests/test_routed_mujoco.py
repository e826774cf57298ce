"""Routed statics (TDRs with their own tendons per segment) against MuJoCo stepped to rest.

MuJoCo computes a spatial tendon's force on each link from the site-to-site polyline of
the exported MJCF (:func:`rtrkit.export.mjcf.to_mjcf`), the hinges' springs and the
applied tip force, and integrates to rest: an independent formulation of the moment
balance that :func:`rtrkit.model.routed_statics.solve_routed` solves by Newton (the
lever ``g = a·(p × q)/l`` per joint, docs/coupling.md). MuJoCo's spatial tendons are
frictionless, so every comparison runs at μ = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtrkit.analysis.coupling import coupling_matrix, coupling_report
from rtrkit.cli import run
from rtrkit.export.mjcf import mujoco_equilibrium, to_mjcf
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.model.routed_statics import RoutedProblem, solve_routed
from rtrkit.model.routing import Routing

mujoco = pytest.importorskip("mujoco")  # the `sim` extra; make test installs it

TDR2 = Robot.load("tdr2-planar")
TDR3 = Robot.load("tdr3-spatial")
MASS_KG = 0.002  # MuJoCo needs a mass; without gravity it does not enter the rest posture
MAX_TIME_S = 20.0

# Rest-posture tolerance. mujoco_equilibrium stops when the angles change by < 1e-10 rad
# over a window of 200 steps (0.1 s) and |qvel| < 1e-10 rad/s. These robots settle from
# ~0.1 rad to that criterion in 7-11 s of simulated time, a decay rate of about
# ln(1e9)/10 s ≈ 2/s (time constant τ ≈ 0.5 s): what is left to go at the stop is about
# the last window's change times τ/window ≈ 5 × 1e-10 rad = 5e-10 rad (3e-8°). The statics
# converge to 1e-12 N·m, 1e-10 rad at k = 0.01 N·m/rad. Together ≲ 4e-8°; 1e-6° leaves a
# margin of 25 for the decay estimate. (Measured: ≤ 3.5e-9°.) The RTR test's 0.01° is the
# issue's requirement, not a bound on the error.
TOL_DEG = 1e-6

CASES = {
    # robot, tensions (M,) in Routing order, world tip force (N), locked joints (1-based)
    "tdr2-distal-only": (TDR2, [0, 0, 0.3, 0], (0, 0, 0), ()),
    "tdr2-distal-large": (TDR2, [0, 0, 0.9, 0], (0, 0, 0), ()),
    "tdr2-distal+proximal": (TDR2, [0, 0.35, 0.6, 0], (0, 0, 0), ()),
    "tdr2-tip-force": (TDR2, [0, 0.1, 0.3, 0], (0, 0.01, 0.003), ()),
    "tdr2-rigid-lock": (TDR2, [0.2, 0, 0.3, 0], (0, 0, 0), (2,)),
    "tdr3-distal-offset": (TDR3, [0] * 8 + [0.3, 0, 0.15, 0], (0, 0, 0), ()),
    "tdr3-all-sets-tip": (
        TDR3,
        [0.1, 0, 0, 0.05, 0, 0.2, 0, 0, 0.25, 0, 0.1, 0],
        (0.005, -0.004, 0),
        (),
    ),
}


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_routed_statics_match_mujoco_rest(case):
    robot, tension, force, locked_joints = case
    locked = np.zeros(robot.n_joints, bool)
    locked[[j - 1 for j in locked_joints]] = True
    theta_lock = np.where(locked, math.radians(5.0), 0.0)
    eq = solve_routed(
        robot,
        locked=locked,
        theta_lock_rad=theta_lock,
        tension_n=tension,
        tip_force_n=force,
        mu=0.0,
    )
    assert eq.converged and eq.stable and eq.at_stop == ()  # MuJoCo's limits are soft
    q, t_rest = mujoco_equilibrium(
        robot,
        locked=locked,
        theta_lock_rad=theta_lock,
        tension_n=tension,
        tip_force_n=force,
        link_mass_kg=MASS_KG,
        max_time_s=MAX_TIME_S,
    )
    assert t_rest < MAX_TIME_S - 1.0  # it came to rest, not to the time limit
    assert np.degrees(np.abs(q - eq.theta_rad)).max() < TOL_DEG
    assert np.degrees(np.abs(q[~locked])).max() > 3.0  # a real bend, not the straight pose


def test_distal_tendon_bends_the_proximal_segment_in_mujoco():
    """The coupling itself, in MuJoCo alone: only s2.t1 pulls, and segment 1 (joints 1..3,
    which s2.t1 only passes through) bends as much per joint as segment 2."""
    q, _ = mujoco_equilibrium(TDR2, tension_n=[0, 0, 0.3, 0], link_mass_kg=MASS_KG)
    assert np.degrees(q[:3]).max() < -5.0
    np.testing.assert_allclose(q[:3], q[3:].mean(), atol=1e-9)


def test_offset_set_bends_both_axis_groups_in_mujoco():
    """tdr3-spatial's third set is rotated 60°: s3.t1 alone has lever arms about x and y."""
    tension = np.zeros(12)
    tension[8] = 0.3
    q, _ = mujoco_equilibrium(TDR3, tension_n=tension, link_mass_kg=MASS_KG)
    x_joints, y_joints = TDR3.axis_index == 0, TDR3.axis_index == 1
    assert np.abs(np.degrees(q[x_joints])).min() > 2.0
    assert np.abs(np.degrees(q[y_joints])).min() > 2.0


# Coupling ∂θ/∂T against MuJoCo central differences of step h = 2e-3 N in the distal
# tension. The quotient's truncation h²/6 · θ''' is measured by the same quotient of the
# statics: 1.2e-5 °/N (T0 = 0.2 N) and 6.5e-6 °/N (0.6 N) on the proximal-segment sum.
# Each rest posture carries up to 5e-10 rad of settling error (above), so the quotient up
# to 2 × 5e-10 / (2h) = 2.5e-7 rad/N = 1.4e-5 °/N per joint, 4.3e-5 °/N on the sum of
# three joints. Bound ≈ 6e-5 °/N on the sum: tolerance 2e-4 °/N (3e-6 of the ~70 °/N
# coupling); per joint the same estimate gives ≈ 2e-5 °/N: tolerance 1e-4 °/N.
FD_STEP_N = 2e-3
COUPLING_TOL_DEG_PER_N = 2e-4
COUPLING_JOINT_TOL_DEG_PER_N = 1e-4


@pytest.mark.parametrize("t0_n", [0.2, 0.6])
def test_coupling_per_newton_matches_mujoco_differences(t0_n):
    m = Routing.from_robot(TDR2).index("s2.t1")
    base = np.zeros(4)
    base[m] = t0_n
    rep = coupling_report(
        TDR2, "s2.t1", base_tension_n={"s2.t1": t0_n}, mu=0.0, steps=2, max_tension_n=0.1
    )
    prob = RoutedProblem.build(TDR2, tension_n=base, mu=0.0)
    column = np.degrees(coupling_matrix(prob, solve_routed(prob))[:, m])  # (N,) °/N
    q = []
    for sign in (1.0, -1.0):
        t = base.copy()
        t[m] += sign * FD_STEP_N
        q.append(mujoco_equilibrium(TDR2, tension_n=t, link_mass_kg=MASS_KG)[0])
    fd = np.degrees(q[0] - q[1]) / (2 * FD_STEP_N)  # (N,) °/N
    held = np.array(rep.held_joints) - 1
    assert list(held) == [0, 1, 2]
    assert rep.per_newton_deg["tdr"] < -50.0  # strongly coupled (the RTR gives 0)
    assert abs(rep.per_newton_deg["tdr"] - fd[held].sum()) < COUPLING_TOL_DEG_PER_N
    np.testing.assert_allclose(column, fd, rtol=0, atol=COUPLING_JOINT_TOL_DEG_PER_N)


def test_mjcf_of_routed_tendons_geometry():
    """Sites at the hand-derived holes, only on the links a tendon reaches, and MuJoCo's
    tendon lengths equal the routed statics' path lengths at random postures."""
    model = mujoco.MjModel.from_xml_string(to_mjcf(TDR2))
    names = [model.tendon(i).name for i in range(model.ntendon)]
    assert names == ["s1_t1", "s1_t2", "s2_t1", "s2_t2"] and model.nu == 4
    r, phi = 0.004, math.radians(20.0)
    # docs/model.md#holes' t1 hole (0, r) rotated 20° about z; joint 1 at d3 = 5 mm above the base
    np.testing.assert_allclose(
        model.site("base_s2_t1").pos, [-r * math.sin(phi), r * math.cos(phi), 0], atol=1e-12
    )
    np.testing.assert_allclose(
        model.site("link7_s2_t2").pos, [r * math.sin(phi), -r * math.cos(phi), 0.005], atol=1e-12
    )
    site_names = {model.site(i).name for i in range(model.nsite)}
    assert "link3_s1_t1" in site_names and "link4_s1_t1" not in site_names
    data = mujoco.MjData(model)
    prob = RoutedProblem.build(TDR3, mu=0.0)
    model3 = mujoco.MjModel.from_xml_string(to_mjcf(TDR3))
    data3 = mujoco.MjData(model3)
    rng = np.random.default_rng(7)
    for _ in range(3):
        theta = rng.uniform(-0.8, 0.8, 7)
        data.qpos[:] = theta
        mujoco.mj_forward(model, data)
        lengths, _ = RoutedProblem.build(TDR2, mu=0.0).path_lengths(theta)
        np.testing.assert_allclose(data.ten_length, lengths, atol=1e-12)
        data3.qpos[:] = theta
        mujoco.mj_forward(model3, data3)
        np.testing.assert_allclose(data3.ten_length, prob.path_lengths(theta)[0], atol=1e-12)


def test_mujoco_equilibrium_checks_the_tension_shape():
    with pytest.raises(CommandError, match=r"\(4,\) finite tensions in N for s1.t1"):
        mujoco_equilibrium(TDR2, tension_n=[0.1, 0, 0, 0, 0, 0])


def test_export_cli_writes_a_routed_tdr(tmp_path, capsys):
    out = tmp_path / "tdr2.xml"
    assert run(["export", "tdr2-planar", "--mjcf", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.njnt == 7 and model.ntendon == 4
    assert run(["export", "tdr2-planar", "--mjcf", str(out), "--lock", "2=5deg"]) == 2
    assert "no lockable joints" in capsys.readouterr().err
    shared = TDR2.with_changes(tendon_sets=None)  # the shared-angle TDR: still refused
    with pytest.raises(CommandError, match="shared-angle TDR"):
        to_mjcf(shared)
