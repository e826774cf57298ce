"""A settle (dwell) on the simulated pack: a BEND whose four targets are where the motors
are, with ``dur_us > 0``, holds for its duration and changes nothing (issue 22, gentle
steps: unlock one joint, let it settle, unlock the next).

Checked in process on :class:`rtrkit.pack.sim.PackSimulator`'s operation planner (the
same code the pty loop runs): in the middle of a step (a joint unlocked under tension,
free), the dwell's pack time is its duration, and after its phases ran the robot's
angles, lock states, motor positions, the step's ideal twin and its start state are
unchanged; one nanometre off on one motor it is a bend (a drive, which finishes the step).
"""

from __future__ import annotations

import numpy as np

from planning_budgets import scenario
from rtrkit.pack import protocol as P
from rtrkit.pack.sim import PackSimulator
from rtrkit.pack.sim_ops import _Op, is_dwell, plan_operation


def _bend(goal_nm: list[int], dur_us: int) -> P.Frame:
    t = dict(zip(("t1_nm", "t2_nm", "t3_nm", "t4_nm"), goal_nm, strict=True))
    return P.Frame.make(1, "BEND", op=2, **t, dur_us=dur_us)


def _op() -> _Op:
    return _Op(2, "BEND", {}, 0.0, 0.0, [])


def test_a_zero_delta_bend_mid_step_is_a_hold() -> None:
    sc = scenario("obstacle-avoidance")  # joint 1 starts at 20° held by its tendon
    sim = PackSimulator(sc.robot, start_state=sc.start)
    w = sim.world
    w.unlock(0)  # the step's first unlock: joint 1 snaps under the held tension
    assert not w.locked[0]
    snapshot = (
        w.theta_rad.copy(),
        w.locked.copy(),
        w.motor_m.copy(),
        w.twin,
        w._step_before,
    )
    here_nm = [int(v) for v in np.rint(w.motor_m * 1e9)]
    o = _op()
    dur_s = plan_operation(sim, _bend(here_nm, 250_000), o)
    assert dur_s == 0.25  # the dwell's own duration, no bend profile (0.25 s exactly: 250000 us)
    for _, fn in o.phases:
        fn()
    theta, locked, motor, twin, before = snapshot
    np.testing.assert_array_equal(sim.world.theta_rad, theta)
    np.testing.assert_array_equal(sim.world.locked, locked)
    np.testing.assert_array_equal(sim.world.motor_m, motor)
    assert sim.world.twin is twin and sim.world._step_before is before


def test_one_nanometre_off_or_no_duration_is_not_a_dwell() -> None:
    here = np.array([0.001, 0.0, 0.0002, 0.0])
    nm = [1_000_000, 0, 200_000, 0]
    assert is_dwell(here, nm, 1)
    assert not is_dwell(here, nm, 0)  # dur_us = 0: a (zero-length) bend, not a hold
    assert not is_dwell(here, [1_000_001, 0, 200_000, 0], 1000)
