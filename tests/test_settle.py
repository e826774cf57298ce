"""Settling between unlocks (issue 22, gentler steps): a dwell after each of a step's
unlocks, the bending motors holding, so the swing decays before the next unlock and the
drive.

End to end: the program's ``settle`` commands, their run on the simulated pack through a
real pty and pyserial (each a BEND to where the pack's motors are: a dwell, nothing moves),
the MuJoCo replay (the swing at the drive's start against the same plan unsettled), the
program/plan match, and the replay in the loop choosing a settle when no slowdown clears a
step.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pack_plans import run_plan_on_simulated_pack
from planning_budgets import scenario
from rtrkit.cli._common import to_jsonable
from rtrkit.model.errors import CommandError, PackError
from rtrkit.pack.operations import check_program_of_plan, expand_program
from rtrkit.planning.gentle import gentler
from rtrkit.planning.planner import plan
from rtrkit.sim import certified
from rtrkit.sim.certified import plan_certified


@pytest.fixture(scope="module")
def narrow():
    return plan(scenario("narrow-gap"), statics=True)


def _snapping_step(p) -> int:
    """The first step (1-based) whose unlock snaps a joint by more than 1°."""
    for i, s in enumerate(p.steps, start=1):
        if np.abs(s.snapped.theta_deg - s.before.theta_deg).max() > 1.0:
            return i
    raise AssertionError("no snapping step")


def test_settles_are_in_the_program_after_each_unlock(narrow):
    i = _snapping_step(narrow)
    settled = gentler(narrow, settle_s={i: 0.4})
    st = settled.steps[i - 1]
    cmds = [c for c in settled.program.commands if c.step == i]
    acts = [c.action for c in cmds]
    # every unlock is followed by its settle, and the drive comes after the last one
    for k, a in enumerate(acts):
        if a == "unlock":
            assert acts[k + 1] == "settle" and cmds[k + 1].duration_s == 0.4
    assert acts.count("settle") == len(st.unlock)
    assert acts.index("bend") > max(k for k, a in enumerate(acts) if a == "settle")
    extra = settled.total_time_s - narrow.total_time_s
    assert extra == pytest.approx(0.4 * len(st.unlock), abs=1e-12)
    # same postures: a dwell moves nothing
    for a, b in zip(settled.steps, narrow.steps, strict=True):
        np.testing.assert_array_equal(a.after.theta_rad, b.after.theta_rad)
    with pytest.raises(CommandError, match="settle of step"):
        gentler(narrow, settle_s={i: -1.0})


def test_a_program_that_settles_otherwise_than_its_plan_is_refused(narrow):
    i = _snapping_step(narrow)
    settled = gentler(narrow, settle_s={i: 0.4})
    plan_d = json.loads(json.dumps(to_jsonable(settled.to_dict())))
    prog = json.loads(json.dumps(to_jsonable(settled.program.to_dict())))
    check_program_of_plan(prog, plan_d, "program.json", "plan.json")
    plain = json.loads(json.dumps(to_jsonable(narrow.program.to_dict())))
    with pytest.raises(PackError, match="settles"):
        check_program_of_plan(plain, plan_d, "program.json", "plan.json")
    # a hand-edited plan.json with a settle out of range, and no settle in its program
    bad = json.loads(json.dumps(to_jsonable(narrow.to_dict())))
    bad["steps"][i - 1]["settle_s"] = -1.0
    with pytest.raises(PackError, match=r"settle_s is -1.0; valid range \[0, 60\] s"):
        check_program_of_plan(plain, bad, "program.json", "plan.json")


def test_the_simulated_pack_dwells_through_a_pty(narrow, tmp_path, capsys, monkeypatch):
    """program → simulated pack (real pty, the ``rtr run`` driver): every settle is a BEND
    the pack executes as a dwell (to its own motor positions, nothing moves), the run
    ends at the plan's statics re-simulation (0.01°) and its pack time is the program's."""
    from rtrkit.pack import sim_ops

    dwells: list[int] = []
    real = sim_ops.is_dwell

    def spy(motor_m, goal_nm, dur_us):  # the pack's own verdict on each BEND
        yes = real(motor_m, goal_nm, dur_us)
        if yes:
            dwells.append(int(dur_us))
        return yes

    monkeypatch.setattr(sim_ops, "is_dwell", spy)
    i = _snapping_step(narrow)
    p = gentler(narrow, settle_s={i: 0.3})
    rb = p.scenario.robot
    code, prog, truth, log = run_plan_on_simulated_pack(p, tmp_path)
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["completed"] is True
    np.testing.assert_allclose(
        truth, np.asarray(p.statics["steps"][-1]["theta_deg"], dtype=float), atol=0.01, rtol=0
    )
    ops = expand_program(rb, prog)
    settles = [o for o in ops if o.action == "settle"]
    assert len(settles) == len(p.steps[i - 1].unlock)
    assert dwells == [300_000] * len(settles)  # each settle held: a dwell, not a drive
    done = [r for r in log if r["event"] == "done"]
    assert sorted(r["op"] for r in done if r["op"]) == [o.op for o in ops]
    # the dwells took their time on the pack: the run's pack time is the program's
    assert out["pack_time_s"] == pytest.approx(p.total_time_s, rel=0.01)
    assert out["pack_time_s"] > narrow.total_time_s + 0.2 * len(settles)


def test_in_the_replay_the_swing_has_decayed_when_the_drive_starts():
    """The demo's plan in MuJoCo: its step 1's snap still rings when the drive starts (over
    50 °/s); with a second of settling after the unlock, at the file's damping, it has
    decayed to below a hundredth of that (a damped chain: the replay's own physics)."""
    pytest.importorskip("mujoco")
    from rtrkit.sim.replay import replay

    demo = plan(scenario("obstacle-avoidance"), statics=False)

    def at_drive_start(res, i: int) -> float:
        tr = res.trajectory
        k = next(k for k, ph in enumerate(tr.phases) if ph.step == i and ph.kind == "bend")
        return math.degrees(float(np.abs(tr.omega_rad_s[int(tr.phase_start[k])]).max()))

    plain = replay(demo)
    ringing = [i for i in range(1, len(demo.steps) + 1) if at_drive_start(plain, i) > 50.0]
    assert ringing, "no step of the demo rings at its drive"
    i = ringing[0]
    settled = replay(gentler(demo, settle_s={i: 1.0}))
    kinds = [ph.kind for ph in settled.trajectory.phases if ph.step == i]
    assert kinds.count("settle") == len(demo.steps[i - 1].unlock)
    assert at_drive_start(settled, i) < 0.01 * at_drive_start(plain, i)


def test_the_loop_settles_a_step_no_slowdown_clears(monkeypatch):
    """A stand-in replay that rejects step 1 unless it settles: the loop climbs the
    slowdowns (2, 4, 8: still rejected), then settles 0.5 s on the slowest drive, keeps
    the plan, and records it."""

    class Fake:
        def __init__(self, p):
            self.steps = tuple(
                {
                    "step": k + 1,
                    "min_clearance_m": -1.0 if (k == 0 and s.settle_s == 0.0) else 1.0,
                    "quasi_static_min_clearance_m": 0.0,
                }
                for k, s in enumerate(p.steps)
            )

    monkeypatch.setattr(certified, "replay", lambda p, options=None, on_progress=None: Fake(p))
    sc = scenario("narrow-gap")
    alone = plan(sc, statics=False)
    looped = plan_certified(sc, statics=False)
    rec = looped.dynamic
    assert rec["dynamically_certified"] is True and rec["rounds"] == 0
    assert rec["forbidden_edges"] == []
    assert rec["bend_slowdown"][0] == 8.0 and rec["settle_s"][0] == 0.5
    assert rec["history"][0]["settled_s"] == {"1": 0.5}
    n_unlock = len(alone.steps[0].unlock)
    drive = next(c for c in alone.program.commands if c.step == 1 and c.action == "bend")
    assert looped.total_time_s - alone.total_time_s == pytest.approx(
        7.0 * drive.duration_s + 0.5 * n_unlock, rel=1e-9
    )
