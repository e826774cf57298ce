"""MuJoCo replay of plans: settled postures against the statics, locks under the plan's
largest tension, a snap against the closed-form torsion spring, dynamic clearance flags."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rtrkit.model import ideal, statics
from rtrkit.model.robot import Robot
from rtrkit.planning.certify import certify_step
from rtrkit.planning.collision import backbone_points
from rtrkit.planning.planner import plan
from rtrkit.planning.resimulate import resimulate
from rtrkit.planning.scenario import Scenario, demo_scenario

pytest.importorskip("mujoco")  # the `sim` extra; make test installs it

from rtrkit.export.sim import (
    Phase,
    ReplayModel,
    trapezoid_progress,
    trapezoid_ramp_s,
)
from rtrkit.sim.replay import ReplayOptions, lock_drift_rad, replay

PROTO = Robot.load("paper-prototype")


@pytest.fixture(scope="module")
def demo_plan():
    """The demo's quasi-static plan (the planner's energy envelope off): two-joint and 90°
    snaps, and a step that hits the bar in motion."""
    import rtrkit.planning.certify as certify

    old = certify.DYNAMIC_ENVELOPE
    certify.DYNAMIC_ENVELOPE = False
    try:
        return plan(demo_scenario(), statics=False)
    finally:
        certify.DYNAMIC_ENVELOPE = old


# ---- settled postures against the statics --------------------------------------------------


# A representative subset of the six built-in plans (a spatial plan with two-joint and
# 90° snaps, a planar one in a gap, a planar one from a bent start); the benchmark
# (benchmarks/bench_simulate.py) runs all six: worst 0.0043° there.
@pytest.mark.parametrize("name", ["obstacle-avoidance", "narrow-gap", "confined-channel"])
def test_settled_postures_equal_mu0_statics(name, demo_plan):
    p = demo_plan if name == "obstacle-avoidance" else plan(name, statics=False)
    calls: list[tuple[float, float]] = []
    res = replay(p, ReplayOptions(bend_slowdown=5.0), on_progress=lambda d, t: calls.append((d, t)))
    ref = resimulate(p, mu=0.0).statics  # the statics, solved independently of MuJoCo
    # the progress feed (the CLI's bar): one call per phase, rising to the simulated time
    done = np.array([c[0] for c in calls])
    assert len(calls) == len(res.trajectory.phases) and np.all(np.diff(done) >= 0)
    assert {c[1] for c in calls} == {calls[-1][1]} and done[-1] == calls[-1][1]
    assert done[-1] == pytest.approx(res.trajectory.time_s[-1] - res.trajectory.time_s[0], abs=1e-3)
    assert len(res.steps) == len(p.steps) == len(ref["steps"])
    for s, q in zip(res.steps, ref["steps"], strict=True):
        dev = np.abs(np.asarray(s["theta_deg"]) - np.asarray(q["theta_deg"])).max()
        assert dev < 0.05, (name, s["step"], dev)
    # the replay's own step-end postures are the trajectory's samples at the step ends
    tr = res.trajectory
    last = max(k for k, ph in enumerate(tr.phases) if ph.step == len(p.steps) and ph.kind != "hold")
    np.testing.assert_allclose(
        np.degrees(tr.theta_rad[int(tr.phase_start[last + 1]) - 1]), res.steps[-1]["theta_deg"]
    )
    assert res.realtime_ratio > 0 and res.simulated_time_s > p.total_time_s


def test_settled_postures_with_gravity():
    """Gravity across a planar robot (its own link masses at L/2, as the statics): the
    snapped postures (at the start of each bend) and the step ends against the statics."""
    p = plan("narrow-gap", statics=False)
    g = (0.0, -9.81, 0.0)
    res = replay(p, ReplayOptions(bend_slowdown=5.0, gravity_m_s2=g))
    rb = p.scenario.robot
    ref = resimulate(p, mu=0.0, gravity_m_s2=g, link_mass_kg=rb.link_mass_kg).statics
    tr = res.trajectory
    sag = 0.0
    for i, (s, q) in enumerate(zip(res.steps, ref["steps"], strict=True)):
        assert np.abs(np.asarray(s["theta_deg"]) - np.asarray(q["theta_deg"])).max() < 0.05
        k = next(k for k, ph in enumerate(tr.phases) if ph.step == i + 1 and ph.kind == "bend")
        at_bend = np.degrees(tr.theta_rad[int(tr.phase_start[k])])
        snapped = np.asarray(q["theta_after_unlock_deg"])
        assert np.abs(at_bend - snapped).max() < 0.05
        sag = max(sag, float(np.abs(snapped - p.steps[i].snapped.theta_deg).max()))
    assert sag > 0.1  # gravity does move the snaps off the ideal model's


def test_schedule_follows_the_program(demo_plan):
    """The phases add up to the program's time; locks toggle at the microswitch times."""
    res = replay(demo_plan, ReplayOptions(hold_s=0.0))
    tr = res.trajectory
    assert tr.time_s[-1] == pytest.approx(demo_plan.total_time_s, abs=len(tr.phases) * 2e-4)
    # every unlock of the program unlocks its joint in the replay, every lock locks it
    for st_i, st in enumerate(demo_plan.steps, start=1):
        toggled_u = [j for ph in tr.phases if ph.step == st_i for j in ph.unlock]
        toggled_l = [j for ph in tr.phases if ph.step == st_i for j in ph.lock]
        assert sorted(toggled_u) == sorted(st.unlock) and sorted(toggled_l) == sorted(st.lock)
    assert tr.locked[-1].all()
    # and the locks hold through the whole plan, snaps of neighbours included
    assert max(s["lock_drift_deg"] for s in res.steps) < 0.01


def test_trapezoid_profile_matches_move_time():
    from rtrkit.pack.program import move_time

    for d, v, a in [(0.5, 6.0, 40.0), (3.0, 6.0, 40.0)]:
        dur, ramp = trapezoid_ramp_s(d, v, a)
        assert dur == pytest.approx(float(move_time(d, v, a)))
        t = np.linspace(0, dur, 2001)
        s = trapezoid_progress(t, dur, ramp)
        assert s[0] == 0 and s[-1] == pytest.approx(1.0)
        speed = np.gradient(s, t) * d
        assert speed.max() <= v * (1 + 1e-3)
        assert np.all(np.diff(s) >= -1e-15)


# ---- locks ------------------------------------------------------------------------------------


def _plan_max_tension(p):
    return max(float(np.max(s.after.tension_n)) for s in p.steps)


@pytest.mark.parametrize(
    "locked_joint, tendon, what",
    [
        (2, 0, "x-joint, its own group bends"),
        (2, 2, "x-joint, the y-group bends"),
        (3, 0, "y-joint, the x-group bends"),
    ],
)
def test_lock_holds_under_the_plans_largest_tension(demo_plan, locked_joint, tendon, what):
    """One joint locked at 20°, every other free; tendon driven (position control along the
    pack's trapezoid) until it holds the plan's largest tension; the lock drifts < 0.01°."""
    t_max = _plan_max_tension(demo_plan)
    n = PROTO.n_joints
    lk = np.zeros(n, dtype=bool)
    lk[locked_joint] = True
    th0 = np.zeros(n)
    th0[locked_joint] = math.radians(20.0)
    ten = np.zeros(4)
    ten[tendon] = t_max * 1.02
    target = statics.solve(PROTO, lk, th0, tension_n=ten, mu=0.0)
    d_to = np.zeros(4)
    d_to[tendon] = target.displacement_m[tendon]
    b = PROTO.actuation.bending
    dur, ramp = trapezoid_ramp_s(d_to[tendon] / b.drum_radius, b.max_speed_rad_s, b.accel_rad_s2)
    tension = np.zeros(4)
    tension[tendon] = np.nan
    phase = Phase(
        dur + 1.0,
        tension,
        displacement_from_m=np.full(4, np.nan),
        displacement_to_m=d_to,
        profile_s=dur,
        ramp_s=ramp,
    )
    with ReplayModel(PROTO, theta_rad=th0, locked=lk) as m:
        tr = m.run([phase])
    assert tr.tension_n[:, tendon].max() >= t_max  # the plan's largest tension was reached
    drift = np.degrees(lock_drift_rad(tr)[:, locked_joint].max())
    assert drift < 0.01, (what, drift)
    # and the free joints settle on the statics (rigid lock there)
    assert np.degrees(np.abs(tr.theta_rad[-1] - target.theta_rad)).max() < 0.01
    # MuJoCo's default solver settings do not hold it: the tuning is what makes the lock
    with ReplayModel(
        PROTO, theta_rad=th0, locked=lk, solref=(0.02, 1.0), solimp=(0.9, 0.95, 0.001, 0.5, 2.0)
    ) as m:
        soft = m.run([phase])
    assert np.degrees(lock_drift_rad(soft)[:, locked_joint].max()) > 1.0


# ---- a snap against the closed form -----------------------------------------------------------


def test_single_snap_matches_damped_torsion_spring():
    """Joint 5 of a straight planar-7 unlocked from 20° with slack tendons: links 5..7 swing
    as one rigid body on the spring k_free with small damping. Closed form (underdamped):
    θ(t) = θ0 e^{-ζωt} (cos ω_d t + ζ/√(1-ζ²) sin ω_d t), ω = √(k/I), ζ = c / (2√(kI)),
    I = Σ (i_xx + m d²) over links 5..7 about joint 5's axis (COMs at d = L/2, 3L/2, 5L/2)."""
    c = 2e-6
    rb = Robot.load("planar-7")
    rb = rb.with_changes(dynamics={"link_mass": 1e-3, "joint_damping": c})
    j = 4
    m_link, pitch = 1e-3, rb.pitch_m
    ixx = float(rb.link_inertia_kgm2[0, 0])
    inertia = sum(ixx + m_link * ((k + 0.5) * pitch) ** 2 for k in range(rb.n_joints - j))
    k_free = float(rb.k_free_per_joint[j])
    omega = math.sqrt(k_free / inertia)
    zeta = c / (2 * math.sqrt(k_free * inertia))
    assert 0 < zeta < 0.05  # small damping
    wd = omega * math.sqrt(1 - zeta**2)
    th0 = np.zeros(rb.n_joints)
    th0[j] = math.radians(20.0)
    period = 2 * math.pi / wd
    with ReplayModel(rb, theta_rad=th0, timestep_s=5e-5) as m:
        tr = m.run([Phase(2.5 * period, np.zeros(4), unlock=(j,))])
    t = tr.time_s - tr.time_s[0]
    th = tr.theta_rad[:, j]
    closed = (
        th0[j]
        * np.exp(-zeta * omega * t)
        * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    )
    # period from the downward zero crossings, first overshoot, peak speed: each to 5 %
    cross = np.flatnonzero((th[:-1] > 0) & (th[1:] <= 0))
    t_cross = t[cross] - th[cross] / (th[cross + 1] - th[cross]) * (t[cross + 1] - t[cross])
    assert t_cross.size >= 2
    assert (t_cross[1] - t_cross[0]) == pytest.approx(period, rel=0.05)
    half = t <= period
    overshoot = -th[half].min()
    overshoot_closed = th0[j] * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert overshoot == pytest.approx(overshoot_closed, rel=0.05)
    peak = np.abs(tr.omega_rad_s[half, j]).max()
    assert peak == pytest.approx(np.abs(np.gradient(closed, t))[half].max(), rel=0.05)
    assert np.abs(th - closed).max() < 0.05 * th0[j]
    # the other joints stay locked
    assert np.degrees(np.abs(np.delete(tr.theta_rad, j, axis=1)).max()) < 0.01


# ---- dynamic clearance ------------------------------------------------------------------------


def _snap_past_pin(damping: float) -> Scenario:
    """planar-7 holding t2 at 1 N, every joint locked at 0; goal: joint 7 at its free angle
    under that tension (one step: unlock joint 7, it snaps there). A pin stands 20° beyond,
    0.8 mm from the link at rest: quasi-statically clear, within reach of the overshoot."""
    rb = Robot.load("planar-7").with_changes(dynamics={"joint_damping": damping})
    tension = [0.0, 1.0, 0.0, 0.0]
    a = ideal.free_angle_under_tension(rb, 0, tension, joints=[6])
    th = np.zeros(7)
    th[6] = a + math.radians(20.0)
    centre = backbone_points(rb, th)[-1][1:]
    at_rest = np.zeros(7)
    at_rest[6] = a
    from rtrkit.planning.collision import Circle, CollisionModel

    probe = CollisionModel(rb, (Circle((centre[0], centre[1]), 1e-9, "p"),), 0.002)
    radius = float(probe.min_clearance(at_rest)) + 1e-9 - 0.0008
    data = {
        "name": "snap-past-pin",
        "robot": "planar-7",
        "start": {"tension_n": tension},
        "obstacles": [
            {
                "type": "circle",
                "name": "pin",
                "centre": [float(centre[0]), float(centre[1])],
                "radius": radius,
            }
        ],
        "goal": {"theta_deg": [0, 0, 0, 0, 0, 0, math.degrees(a)], "tolerance_deg": 0.5},
    }
    sc = Scenario.from_dict(data, source="snap-past-pin")
    model = dataclasses.replace(sc.model, robot=rb)
    return dataclasses.replace(sc, robot=rb, model=model)


def test_quasi_statically_clear_plan_flagged_dynamically(monkeypatch):
    # the quasi-static search: the planner's energy envelope would refuse this snap (checked
    # below), and the point here is the replay's flag on a plan certified without it
    monkeypatch.setattr("rtrkit.planning.certify.DYNAMIC_ENVELOPE", False)
    p = plan(_snap_past_pin(2e-6), statics=False)
    assert p.feasible and len(p.steps) == 1
    qs = p.steps[0].check
    assert qs.clear and 0.0 < qs.min_clearance_m < 0.001
    monkeypatch.setattr("rtrkit.planning.certify.DYNAMIC_ENVELOPE", True)
    st, sc = p.steps[0], p.scenario
    env = certify_step(
        sc.model,
        st.before.theta_rad,
        st.snapped.theta_rad,
        st.after.theta_rad,
        sc.planner.sample_spacing,
        tension_n=st.unlock_state.tension_n,
        unlock=st.unlock,
    )
    assert env.dynamic_clear is False  # the envelope sees the overshoot into the pin
    monkeypatch.setattr("rtrkit.planning.certify.DYNAMIC_ENVELOPE", False)
    res = replay(p)
    s = res.steps[0]
    assert s["overshoot_deg"] > 5.0  # the snap overshoots its rest angle
    assert s["min_clearance_m"] < 0.0 and s["dynamic_collision"]
    assert res.flagged_steps == [1] and s["collision"]["obstacle"] == "pin"
    # the same plan on a heavily damped robot does not overshoot and is not flagged
    damped = plan(_snap_past_pin(1e-3), statics=False)
    r2 = replay(damped)
    assert r2.steps[0]["overshoot_deg"] < 0.01 and not r2.steps[0]["dynamic_collision"]
    assert r2.steps[0]["min_clearance_m"] == pytest.approx(qs.min_clearance_m, abs=2e-5)
