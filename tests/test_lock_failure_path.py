"""The lock-failure clearance is the least clearance along the whole slip path.

Every failure of ``rtrkit.planning.safety.analyse`` is checked against the slip path rebuilt
here: the instant's posture (from the plan's steps), the slipped posture (a direct
``statics.solve`` with that joint free), the straight joint-space motion between them
sampled at :data:`SAMPLES` points, and the scene's clearance function
(``CollisionModel.min_clearance``). The reported figure must be a clearance the path really
has (not above the independent minimum by more than :data:`TOL_M`) and may lie below the
independent samples only by the certification margin (half the planner's sample spacing):
the true minimum between samples can be lower than any sample.
"""

from __future__ import annotations

import numpy as np
import pytest

import rtrkit.planning.certify as certify
from planning_budgets import scenario
from rtrkit.model import statics
from rtrkit.model.robot import Robot
from rtrkit.planning.collision import CollisionModel, Sphere, motion_bound_m
from rtrkit.planning.planner import plan
from rtrkit.planning.safety import analyse, link_motion_bounds_m, slip_clearance

SAMPLES = 2000
"""Points of the independent sampling of every slip path."""
TOL_M = 1e-6 + 1e-9
"""m: the analysis finds the path's minimum to 1e-6 m (its stated tolerance); 1e-9 m more
for the slipped posture, which agrees with the direct solve here to 1e-9° (a joint within
0.1 m of everything it moves: < 2e-12 m)."""


@pytest.fixture(scope="module")
def plans():
    """The built-ins' plans of the quasi-static search (the planner's energy envelope off,
    :data:`rtrkit.planning.certify.DYNAMIC_ENVELOPE`): the tester's figures are of those
    plans, and the envelope changes the demo's."""
    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            old = certify.DYNAMIC_ENVELOPE
            certify.DYNAMIC_ENVELOPE = False
            try:
                p = plan(scenario(name), statics=False)
            finally:
                certify.DYNAMIC_ENVELOPE = old
            assert p.feasible, name
            cache[name] = (p, analyse(p))
        return cache[name]

    return get


def _instant(p, i, name):
    """(posture, locked, tensions, motion signs) of instant ``name`` of step i, from the
    plan's step records."""
    st = p.steps[i]
    if name == "before":
        return st.before.theta_rad, st.before.locked, st.before.tension_n, st.before.motion_sign
    if name == "after_unlock":
        free = np.zeros(p.scenario.robot.n_joints, dtype=bool)
        free[list(st.lock)] = True
        return st.snapped.theta_rad, ~free, st.unlock_state.tension_n, st.before.motion_sign
    return st.after.theta_rad, st.after.locked, st.after.tension_n, st.after.motion_sign


def _path(p, i, f):
    """The slip path of failure ``f`` of step i rebuilt: (instant posture, slipped posture)."""
    rb = p.scenario.robot
    theta, locked, tension, sign = _instant(p, i, f["instant"])
    lk = np.asarray(locked, dtype=bool).copy()
    lk[f["joint"] - 1] = False
    direct = statics.solve(rb, lk, theta, tension_n=tension, motion_sign=sign, mu=rb.mu, tol=1e-13)
    return np.asarray(theta, dtype=float), np.asarray(direct.theta_rad, dtype=float)


def _sampled(model, a, b):
    u = np.linspace(0.0, 1.0, SAMPLES)[:, None]
    return model.min_clearance(a + u * (b - a))


def _check_failure(p, i, f):
    """One failure against the independent sampling of its slip path; returns the sampled
    minimum (m)."""
    model = p.scenario.model
    margin_m = 0.5 * p.scenario.planner.sample_spacing
    a, b = _path(p, i, f)
    c = _sampled(model, a, b)
    indep = float(c.min())
    rep = f["min_clearance_m"]
    where = f"step {i + 1} joint {f['joint']} {f['instant']}: reported {rep * 1e3:.4f} mm, "
    where += f"sampled {indep * 1e3:.4f} mm"
    assert rep <= indep + TOL_M, where
    assert rep >= indep - margin_m, where
    # both ends of the path belong to it (the reported figure is at most theirs)
    assert rep <= min(c[0], c[-1]) + TOL_M, where
    # the figure is the clearance of a posture on the path, at the fraction it names
    u = f["min_clearance_at"]
    assert 0.0 <= u <= 1.0
    assert float(model.min_clearance(a + u * (b - a))) == pytest.approx(rep, abs=TOL_M)
    # a collision along the path is never certified clear
    if indep <= 0.0:
        assert not f["certified_clear"], where
    if f["certified_clear"]:
        assert rep > 0.0
    return indep


@pytest.mark.parametrize(
    ("name", "step", "joint", "instant", "expected_mm"),
    [
        # the slip of joint 4 after step 2 swings deeper into the gap's wall than either end:
        # the least clearance is inside the path (the certifier reported -0.459 mm)
        ("narrow-gap", 2, 4, "after", -5.5),
        # the slipped posture itself has 16.910 mm (the certifier reported 18.751 mm)
        ("obstacle-avoidance", 2, 3, "after", 16.91),
    ],
)
def test_the_known_understatements(plans, name, step, joint, instant, expected_mm):
    p, info = plans(name)
    s = info["steps"][step - 1]
    (f,) = [f for f in s["failures"] if f["joint"] == joint and f["instant"] == instant]
    indep = _check_failure(p, step - 1, f)
    assert indep * 1e3 == pytest.approx(expected_mm, abs=0.01)
    for g in s["failures"]:
        _check_failure(p, step - 1, g)
    assert s["worst"]["min_clearance_m"] <= f["min_clearance_m"]


@pytest.mark.parametrize("name", ["tip-behind-obstacle", "confined-channel"])
def test_every_failure_of_two_more_builtins(plans, name):
    """Every step, every joint locked through it, every instant."""
    p, info = plans(name)
    count = 0
    for i, s in enumerate(info["steps"]):
        for f in s["failures"]:
            _check_failure(p, i, f)
            count += 1
        assert s["worst"] == min(
            s["failures"], key=lambda f: (f["min_clearance_m"], -f["tip_displacement_m"])
        )
        assert s["collision_free"] == all(f["certified_clear"] for f in s["failures"])
    assert count == sum(3 * len(s["locked_joints"]) for s in info["steps"])


def test_random_paths_on_a_spatial_scene():
    """slip_clearance on random straight paths among balls (clearance below -link radius,
    down to the floor): within TOL_M above the dense minimum, never above either end."""
    rb = Robot.load("spatial-7")
    model = CollisionModel(
        rb,
        (
            Sphere((0.0, -0.012, 0.03), 0.006, name="ball-a"),
            Sphere((0.004, 0.01, 0.045), 0.004, name="ball-b"),
        ),
        0.002,
    )
    rng = np.random.default_rng(20260122)
    for _ in range(12):
        a = rng.uniform(-0.6, 0.6, rb.n_joints)
        b = rng.uniform(-0.6, 0.6, rb.n_joints)
        r = slip_clearance(model, a, b, 0.0005)
        c = _sampled(model, a, b)
        # the dense sampling can miss the minimum by at most half its spacing bound
        gap = 0.5 * float(motion_bound_m(model, b - a)) / (SAMPLES - 1)
        assert c.min() - gap - 1e-12 <= r.min_clearance_m <= c.min() + 1e-6 + 1e-12
        assert r.min_clearance_m <= min(c[0], c[-1])
        if c.min() <= 0.0:
            assert not r.certified_clear


def test_link_motion_bounds_against_finite_differences():
    """Each link's bound is at least how far its end points move under small moves of
    every joint (finite differences of the backbone), and the distal link's bound equals
    the whole-robot bound of the collision module."""
    from rtrkit.planning.collision import backbone_points

    rb = Robot.load("spatial-7")
    model = CollisionModel(rb, (), 0.002)
    rng = np.random.default_rng(7)
    for _ in range(20):
        th = rng.uniform(-0.8, 0.8, rb.n_joints)
        d = rng.uniform(-1.0, 1.0, rb.n_joints) * 1e-4
        bound = link_motion_bounds_m(rb, d)
        p0 = backbone_points(rb, th)
        p1 = backbone_points(rb, th + d)
        moved = np.linalg.norm(p1 - p0, axis=-1)  # (n + 2,): base, joints, tip
        for k in range(rb.n_joints + 1):
            # link k runs from point k to point k + 1
            assert max(moved[k], moved[k + 1]) <= bound[k] * (1 + 1e-3) + 1e-15
        assert bound[0] == 0.0
        assert bound[-1] == pytest.approx(float(motion_bound_m(model, d)), rel=1e-12)
