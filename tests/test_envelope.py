"""The energy envelope of an unlock (rtrkit.planning.envelope, issue 22) against independent
references: closed forms without tension, the ideal model's free equilibrium, and MuJoCo
trajectories of random unlocks and of a built-in plan's steps.

The MuJoCo cases are a representative sample of ``benchmarks/run.py envelope`` (which runs
240 random unlocks and every built-in step): the replay's angle of every free joint, at every
time step of the unlock phase, must lie inside the envelope's interval.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planning_budgets import scenario
from rtrkit.model import ideal
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import load_robot
from rtrkit.planning.certify import certify_step
from rtrkit.planning.envelope import STOP_ALLOWANCE_RAD, snap_envelope


def test_no_tension_is_the_spring_alone_closed_form() -> None:
    """Without tension v_j = ½ k θ²: ΔU = Σ ½ k θ0², and each joint may reach
    ±sqrt(2 ΔU / k) (the whole energy in it), capped by its stop (+ the allowance)."""
    rb = load_robot("planar-7")
    k = float(rb.k_free_per_joint[0])
    th0 = np.zeros(7)
    th0[[1, 4]] = [0.2, -0.35]
    env = snap_envelope(rb, th0, np.zeros(4), [1, 4, 6])
    du = 0.5 * k * (0.2**2 + 0.35**2)
    # the least of v is lowered by at most k h²/4 per joint (h the grid step), see the module
    h = float(env.grid_step_rad[0])
    assert env.released_energy_j == pytest.approx(du, abs=3 * k * h * h)
    reach = min(math.sqrt(2 * du / k), float(rb.limit_rad[0]) + STOP_ALLOWANCE_RAD)
    # interval ends are widened to the first grid point outside: within one grid step
    np.testing.assert_allclose(env.hi_rad, reach, atol=1.01 * h)
    np.testing.assert_allclose(env.lo_rad, -reach, atol=1.01 * h)
    assert np.all(env.hi_rad >= reach - 1e-12) and np.all(env.lo_rad <= -reach + 1e-12)
    np.testing.assert_allclose(env.rest_rad, 0.0, atol=h)


def test_single_joint_rest_is_the_free_equilibrium_and_the_swing_is_symmetric() -> None:
    """One joint under one pulling tendon: the envelope's rest is the ideal model's free
    equilibrium (a root of the equilibrium residual, another code path), and with the start
    at 0 the interval runs from 0 to past the rest (a nearly quadratic well)."""
    rb = load_robot("planar-7")
    t = np.array([0.0, 0.3, 0.0, 0.0])
    eq = ideal.free_angle_under_tension(rb, 0, t)
    env = snap_envelope(rb, np.zeros(7), t, [3])
    h = float(env.grid_step_rad[0])
    assert env.rest_rad[0] == pytest.approx(eq, abs=h)
    assert env.lo_rad[0] <= 0.0 <= env.hi_rad[0]
    assert env.lo_rad[0] == pytest.approx(0.0, abs=1.01 * h)
    # the well is not exactly quadratic: the far end within 10 % of the mirror image
    assert env.hi_rad[0] == pytest.approx(2 * eq, rel=0.1)


def test_bad_inputs_name_the_field() -> None:
    rb = load_robot("planar-7")
    with pytest.raises(CommandError, match="tension_n"):
        snap_envelope(rb, np.zeros(7), [0.0, -1.0, 0.0, 0.0], [0])
    with pytest.raises(CommandError, match="free joints"):
        snap_envelope(rb, np.zeros(7), np.zeros(4), [7])
    with pytest.raises(CommandError, match="theta_before_rad"):
        snap_envelope(rb, np.zeros(6), np.zeros(4), [0])


mujoco = pytest.importorskip("mujoco", reason="the sim extra (mujoco) is not installed")

from rtrkit.export.sim import Phase, ReplayModel  # noqa: E402

# the replay's angles are recorded every 0.2 ms step; the envelope's ends are conservative
# to the grid already, so the only tolerance is rounding (1e-9 rad)
TOL_RAD = 1e-9


def _inside(env, theta: np.ndarray) -> None:
    lo = env.lo_rad - TOL_RAD
    hi = env.hi_rad + TOL_RAD
    bad = (theta < lo) | (theta > hi)
    assert not bad.any(), (
        f"joints {[env.joints[j] + 1 for j in np.flatnonzero(bad.any(axis=0))]} left the "
        f"envelope: range {np.degrees(theta.min(0))}..{np.degrees(theta.max(0))} deg, "
        f"envelope {np.degrees(env.lo_rad)}..{np.degrees(env.hi_rad)} deg"
    )


@pytest.mark.parametrize("robot_name", ["planar-7", "spatial-7"])
def test_random_unlocks_stay_inside_the_envelope_in_mujoco(robot_name: str) -> None:
    """Five seeded random unlocks per robot (a random locked posture and held tensions,
    1–4 joints unlocked one by one with random gaps, then 0.6 s of hold): MuJoCo's
    trajectory stays in the envelope, and at least one of them uses most of it (the test
    could fail: the bound is not vacuous)."""
    rb = load_robot(robot_name)
    rng = np.random.default_rng(7 if robot_name == "planar-7" else 8)
    most = 0.0
    for _ in range(5):
        th0 = rng.uniform(-0.8, 0.8, 7) * rb.limit_rad
        t = np.zeros(4)
        t[rng.integers(2)] = rng.uniform(0.1, 1.0)
        if not rb.is_planar:
            t[2 + rng.integers(2)] = rng.uniform(0.0, 0.8)
        order = [int(j) for j in rng.permutation(7)[: rng.integers(1, 5)]]
        phases = [Phase(0.02, t)]
        phases += [Phase(float(rng.uniform(0, 0.2)), t, unlock=(j,)) for j in order]
        phases.append(Phase(0.6, t))
        with ReplayModel(rb, theta_rad=th0, locked=np.ones(7)) as m:
            tr = m.run(phases)
        env = snap_envelope(rb, th0, t, order)
        theta = tr.theta_rad[int(tr.phase_start[1]) :][:, list(env.joints)]
        _inside(env, theta)
        far = np.abs(theta - env.rest_rad).max(axis=0) / np.maximum(env.swing_bound_rad, 1e-12)
        most = max(most, float(far.max()))
    assert most > 0.5


def test_the_demo_plan_stays_inside_and_the_envelope_sees_its_collision() -> None:
    """The demo's quasi-static plan (obstacle-avoidance planned without the envelope)
    replayed in MuJoCo: every step's unlock stays in its envelope; the step the replay shows
    hitting the bar (unlock 1 and 3 together) has its colliding posture inside the envelope
    box, and certify_step rejects it in motion while its quasi-static certificate is clear."""
    import rtrkit.planning.certify as certify
    from rtrkit.planning.planner import plan
    from rtrkit.sim.replay import replay

    old = certify.DYNAMIC_ENVELOPE
    certify.DYNAMIC_ENVELOPE = False
    try:
        q = plan(scenario("obstacle-avoidance"), statics=False)
    finally:
        certify.DYNAMIC_ENVELOPE = old
    sc = q.scenario
    rq = replay(q)
    tr = rq.trajectory
    for i, s in enumerate(q.steps):
        env = snap_envelope(sc.robot, s.before.theta_rad, s.unlock_state.tension_n, s.unlock)
        ph = [k for k, p in enumerate(tr.phases) if p.step == i + 1]
        a = int(tr.phase_start[next(k for k in ph if tr.phases[k].unlock)])
        b = int(tr.phase_start[next(k for k in ph if tr.phases[k].kind == "bend")])
        _inside(env, tr.theta_rad[a:b][:, list(env.joints)])
    hits = [h for h in rq.steps if h["min_clearance_m"] <= 0.0]
    assert hits, "the quasi-static demo plan no longer collides in the replay"
    for h in hits:
        s = q.steps[h["step"] - 1]
        env = snap_envelope(sc.robot, s.before.theta_rad, s.unlock_state.tension_n, s.unlock)
        hit = np.radians(h["collision"]["theta_deg"])
        js = list(env.joints)
        assert np.all(hit[js] >= env.lo_rad - TOL_RAD) and np.all(hit[js] <= env.hi_rad + TOL_RAD)
        args = (s.before.theta_rad, s.snapped.theta_rad, s.after.theta_rad)
        spacing = sc.planner.sample_spacing
        assert certify_step(sc.model, *args, spacing).clear  # quasi-statically clear
        chk = certify_step(
            sc.model, *args, spacing, tension_n=s.unlock_state.tension_n, unlock=s.unlock
        )
        assert chk.dynamic_clear is False and not chk.clear
