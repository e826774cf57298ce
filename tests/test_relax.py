"""Relaxing before an unlock (issue 22, gentler steps): the pack pays a tendon out with every
joint locked, so the joints unlocked next snap under the spring alone.

Checked against independent references: the relaxed snap against the statics solver (a
second formulation) under the relaxed tensions; the planned example end to end — its plan
re-checked by ``tests/plan_check.py``, its program run on the simulated pack through a real
pty and pyserial (the robot's true final posture against the plan), its MuJoCo replay (no
snap, the dynamic clearance above the margin, every joint inside the step's envelope) —
and the planner's choice against the same scenario planned without relaxations.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pack_plans import run_plan_on_simulated_pack
from plan_check import check_plan
from rtrkit.cli._common import to_jsonable
from rtrkit.model import ideal, statics
from rtrkit.model.errors import CommandError, PackError, PlanningError
from rtrkit.model.robot import load_robot
from rtrkit.model.state import RobotState
from rtrkit.pack.operations import check_program_of_plan
from rtrkit.pack.program import RELAX_SLACK_M
from rtrkit.planning.planner import plan, replay
from rtrkit.planning.scenario import Scenario

SCENE = Path(__file__).resolve().parents[1] / "examples" / "relax-before-unlock.yaml"
DEG = math.pi / 180


@pytest.fixture(scope="module")
def relaxed_plan():
    sc = Scenario.load(SCENE)
    return plan(sc, statics=True)


def _bent(robot_name: str) -> RobotState:
    """Joint 1 bent to -20° (t1 holds it), every joint locked."""
    rb = load_robot(robot_name)
    return ideal.step(rb, RobotState.straight(rb), [0], angle_rad={0: -20 * DEG}).after


@pytest.mark.parametrize("robot_name", ["planar-7", "spatial-7"])
def test_relaxed_snap_is_the_statics_equilibrium_under_the_relaxed_tensions(robot_name):
    rb = load_robot(robot_name)
    st = _bent(robot_name)
    if robot_name == "spatial-7":  # the y-group holds tension too (on-axis coupling)
        st = ideal.step(rb, st, [1], angle_rad={1: 15 * DEG}).after
    x_joint = 2 if robot_name == "planar-7" else 4  # an x-joint at 0°, locked
    plain = ideal.step(rb, st, [x_joint], angle_rad={0: -10 * DEG})
    relaxed = ideal.step(rb, st, [x_joint], angle_rad={0: -10 * DEG}, relax_groups=[0])
    assert relaxed.relax == (0,) and relaxed.unlock_state.tension_n[0] == 0.0
    assert abs(math.degrees(plain.snap_rad[x_joint])) > 15  # it snaps towards -20°
    locked = np.ones(rb.n_joints, dtype=bool)
    locked[x_joint] = False
    ref = statics.solve(
        rb,
        locked=locked,
        theta_lock_rad=st.theta_rad,
        tension_n=relaxed.unlock_state.tension_n,
        mu=0.0,
    )
    # both formulations solve the same frictionless balance (Newton to 1e-12 N·m)
    assert relaxed.unlocked.theta_rad[x_joint] == pytest.approx(ref.theta_rad[x_joint], abs=1e-9)
    if robot_name == "planar-7":  # no other group: the spring's rest exactly
        assert relaxed.unlocked.theta_rad[x_joint] == 0.0
    # the relaxation changes the snap, not where the step ends nor what it holds after
    np.testing.assert_allclose(relaxed.after.theta_rad, plain.after.theta_rad, atol=1e-12)
    np.testing.assert_allclose(relaxed.after.tension_n, plain.after.tension_n, atol=1e-12)


def test_relaxations_that_cannot_be_executed_are_refused():
    rb = load_robot("planar-7")
    st = _bent("planar-7")
    with pytest.raises(CommandError, match="not commanded"):
        ideal.step(rb, st, [2], displacement_m={}, relax_groups=[0])
    rb_s = load_robot("spatial-7")
    st_s = _bent("spatial-7")
    with pytest.raises(CommandError, match="no joint unlocked"):
        ideal.step(rb_s, st_s, [1], angle_rad={1: 5 * DEG, 0: 0.0}, relax_groups=[0])
    free = ideal.snap(rb, st, [2])
    with pytest.raises(CommandError, match="free"):
        ideal.relax(rb, free, [0])
    with pytest.raises(CommandError, match="valid groups"):
        ideal.relax(rb, st, [2])


def test_the_plain_two_step_plans_are_not_certified_in_either_order():
    """What the example's comments claim, checked by the step certificate itself."""
    sc = Scenario.load(SCENE)
    a1, a5 = -20 * DEG, 15 * DEG
    for actions in (
        [((0,), (0,), {0: a1}), ((4,), (4,), {0: a5})],
        [((4,), (4,), {0: a5}), ((0,), (0,), {0: a1})],
    ):
        with pytest.raises(PlanningError, match="not certified"):
            replay(sc, actions)
    steps, _ = replay(sc, [((0,), (0,), {0: a1}), ((4,), (4,), {0: a5})], relax=[(), (0,)])
    assert steps[1].relax == (0,) and steps[1].check.clear


def test_the_planner_relaxes_and_the_plan_holds(relaxed_plan):
    p = relaxed_plan
    assert p.feasible
    relaxed = [s for s in p.steps if s.relax]
    assert len(p.steps) == 2 and len(relaxed) == 1
    st = relaxed[0]
    assert np.abs(st.snapped.theta_rad - st.before.theta_rad).max() < 1e-12  # no snap
    data = json.loads(json.dumps(to_jsonable(p.to_dict())))
    check_plan(data)  # the independent re-check of every posture and motion
    # the program pays t1 out by at least the slack margin before the step's unlocks
    cmds = [c for c in p.program.commands if c.step == p.steps.index(st) + 1]
    assert [c.action for c in cmds][:1] == ["relax"]
    r = cmds[0].detail
    assert r["relax_tendons"] == ["t1"]
    assert r["from_displacement_m"]["t1"] - r["to_displacement_m"]["t1"] >= RELAX_SLACK_M - 1e-12
    assert all(r["from_displacement_m"][t] == r["to_displacement_m"][t] for t in ("t2", "t3", "t4"))


def test_without_relaxations_the_plan_is_longer(relaxed_plan):
    sc = Scenario.load(SCENE)
    sc = dataclasses.replace(sc, planner=sc.planner.model_copy(update={"relax": False}))
    plain = plan(sc)
    assert plain.feasible and not any(s.relax for s in plain.steps)
    assert len(plain.steps) > 2
    assert plain.total_time_s > 1.5 * relaxed_plan.total_time_s


def test_a_program_without_the_plans_relaxation_is_refused(relaxed_plan):
    plan_d = json.loads(json.dumps(to_jsonable(relaxed_plan.to_dict())))
    prog = json.loads(json.dumps(to_jsonable(relaxed_plan.program.to_dict())))
    check_program_of_plan(prog, plan_d, "program.json", "plan.json")  # its own: accepted
    dropped = dict(prog, commands=[c for c in prog["commands"] if c["action"] != "relax"])
    with pytest.raises(PackError, match="relaxes"):
        check_program_of_plan(dropped, plan_d, "program.json", "plan.json")


def test_the_mujoco_replay_has_no_snap_and_stays_in_the_envelope(relaxed_plan):
    pytest.importorskip("mujoco")
    from rtrkit.sim.replay import replay as mj_replay

    p = relaxed_plan
    res = mj_replay(p)
    i = next(k for k, s in enumerate(p.steps) if s.relax)
    rec = res.to_dict()["steps"][i]
    margin = 0.5 * p.scenario.planner.sample_spacing
    assert rec["min_clearance_m"] >= margin
    assert rec["peak_speed_deg_s"] < 1.0  # joint 5 unlocks at its rest: nothing swings
    # the unlock phases of the relaxed step (up to its drive) stay inside its envelope
    env = p.steps[i].check.envelope
    from rtrkit.planning.envelope import snap_envelope

    st = p.steps[i]
    plain = snap_envelope(p.scenario.robot, st.before.theta_rad, st.before.tension_n, st.unlock)
    # unlocked at its rest, the joint releases only the grid's conservative allowance
    assert env is not None and env.released_energy_j < 1e-3 * plain.released_energy_j
    tr = res.trajectory
    mine = [k for k, ph in enumerate(tr.phases) if ph.step == i + 1]
    bend = [k for k in mine if tr.phases[k].kind == "bend"]
    seg = tr.theta_rad[tr.phase_start[mine[0]] : tr.phase_start[bend[0]]]
    for j, a, b in zip(env.joints, env.lo_rad, env.hi_rad, strict=True):
        assert a - 1e-9 <= seg[:, j].min() and seg[:, j].max() <= b + 1e-9


def test_the_simulated_pack_runs_the_relaxed_program_through_a_pty(relaxed_plan, tmp_path):
    """program → simulated pack (real pty, pyserial, the ``rtr run`` driver) → the robot's
    true posture at the end against the plan's statics re-simulation (0.01°, the pack
    tests' bound); the relaxation's BEND is one of the operations it ran."""
    from rtrkit.pack.execute import expand_program

    p = relaxed_plan
    rb = p.scenario.robot
    code, prog, truth, log = run_plan_on_simulated_pack(p, tmp_path)
    assert code == 0
    want = np.asarray(p.statics["steps"][-1]["theta_deg"], dtype=float)
    np.testing.assert_allclose(truth, want, atol=0.01, rtol=0)
    ops = expand_program(rb, prog)
    relax_ops = [o for o in ops if o.label == "relax"]
    assert len(relax_ops) == 1
    done = {r["op"] for r in log if r["event"] == "done"}
    assert relax_ops[0].op in done and relax_ops[0].verb == "BEND"
    assert sorted(done - {0}) == [o.op for o in ops]


def test_the_pack_world_slackens_a_tendon_paid_out_with_every_joint_locked(relaxed_plan):
    """The simulated pack's robot (rtrkit.pack.world, solved by the statics with the robot
    file's friction): after the relaxation's BEND, joint 5 unlocks without a snap (to within
    the friction's hysteresis); without it, it snaps towards joint 1's -20°."""
    from rtrkit.pack.world import World

    p = relaxed_plan
    i = next(k for k, s in enumerate(p.steps) if s.relax)
    st = p.steps[i]
    j = st.unlock[0]
    relax_to = np.asarray(st.relax_displacement_m, dtype=float)
    plain, relaxed = World(p.scenario.robot, st.before), World(p.scenario.robot, st.before)
    relaxed.bend(relax_to)
    np.testing.assert_array_equal(relaxed.theta_rad, st.before.theta_rad)  # nothing moves
    assert relaxed.twin.tension_n[0] == 0.0 and plain.twin.tension_n[0] > 0
    plain.unlock(j)
    relaxed.unlock(j)
    assert abs(math.degrees(relaxed.theta_rad[j])) < 0.5
    assert math.degrees(plain.theta_rad[j]) < -15.0
    assert relaxed.motor_m[0] == pytest.approx(relax_to[0], abs=1e-15)  # still paid out
    relaxed.bend(np.asarray(st.displacement_m, dtype=float))
    np.testing.assert_allclose(
        np.degrees(relaxed.theta_rad), p.statics["steps"][i]["theta_deg"], atol=0.01
    )
