"""The actuation pack model: motion times, rail ordering (against brute force), programs."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rtrkit.model.errors import RobotFileError
from rtrkit.model.robot import Robot
from rtrkit.pack.program import (
    StepMotion,
    bend_time,
    brute_force_rail_time,
    compile_program,
    move_time,
    operation_time,
    optimal_rail_order,
    pulley_index,
    rail_time,
)


def test_move_time_closed_forms():
    v, a = 2.0, 4.0  # triangular up to d = v²/a = 1
    assert move_time(0.25, v, a) == pytest.approx(2 * math.sqrt(0.25 / 4))  # triangle
    assert move_time(1.0, v, a) == pytest.approx(1.0)  # both forms meet: 2 sqrt(1/4) = 1/2 + 1/2
    assert move_time(3.0, v, a) == pytest.approx(3 / 2 + 2 / 4)  # trapezoid
    assert move_time(0.0, v, a) == 0.0


def test_pack_section_defaults_and_round_trip(tmp_path):
    rb = Robot.load("paper-prototype")
    assert rb.actuation.rail.pulley_pitch == 0.012  # default-constructed section
    data = yaml.safe_load(rb.to_yaml())
    data["actuation"] = {
        "rail": {"pulley_pitch": 0.02, "layout": "grouped"},
        "bending": {"drum_radius": 0.01},
    }
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(data))
    r2 = Robot.load(p)
    assert r2.actuation.rail.pulley_pitch == 0.02 and r2.actuation.winding.pulley_radius == 0.004
    again = Robot.from_yaml(r2.to_yaml())
    assert again == r2 and again.to_yaml() == r2.to_yaml()
    data["actuation"] = {"rail": {"pulley_pitch": -1}}
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotFileError, match=r"actuation\.rail\.pulley_pitch"):
        Robot.load(p)


def test_pulley_layouts():
    rb = Robot.load("planar-7")
    assert [pulley_index(rb, 2, "lock"), pulley_index(rb, 2, "unlock")] == [4, 5]
    g = rb.with_changes(actuation={"rail": {"layout": "grouped"}})
    assert [pulley_index(g, 2, "lock"), pulley_index(g, 2, "unlock")] == [2, 9]


@pytest.mark.parametrize("seed", range(12))
def test_rail_order_is_optimal_against_brute_force(seed):
    rng = np.random.default_rng(seed)
    rb = Robot.load("planar-7")
    if seed % 2:
        rb = rb.with_changes(
            actuation={"rail": {"layout": "grouped", "max_speed_m_s": 0.03, "home_pulley": 7}}
        )
    phases = []
    for _ in range(rng.integers(2, 5)):
        k = int(rng.integers(1, 4))
        phases.append(list(rng.choice(14, size=k, replace=False)))
    plan = optimal_rail_order(rb, phases)
    assert plan.optimal
    assert plan.rail_time_s == pytest.approx(brute_force_rail_time(rb, phases), rel=1e-12)
    # the returned orders realise that time and visit each phase's pulleys exactly once
    pos = rb.actuation.rail.home_pulley - 1
    total = 0.0
    for ph, order in zip(phases, plan.orders, strict=True):
        assert sorted(order) == sorted(int(p) for p in ph)
        for q in order:
            total += float(rail_time(rb, pos, q))
            pos = q
    assert total == pytest.approx(plan.rail_time_s, rel=1e-12)


def test_program_durations_follow_the_pack_parameters():
    rb = Robot.load("paper-prototype").with_changes(
        actuation={
            "bending": {"drum_radius": 0.005, "max_speed_rad_s": 4.0, "accel_rad_s2": 20.0},
            "rail": {"pulley_pitch": 0.01, "max_speed_m_s": 0.05, "accel_m_s2": 0.5},
            "winding": {
                "pulley_radius": 0.004,
                "max_speed_rad_s": 10.0,
                "accel_rad_s2": 100.0,
                "trigger_travel": 0.002,
                "slack_travel": 0.001,
            },
            "switching": {"engage_s": 0.1, "microswitch_s": 0.02, "settle_s": 0.05},
        }
    )

    # Independent closed forms (trapezoid / triangle as in move_time's docstring):
    def trap(d, v, a):
        return 2 * math.sqrt(d / a) if d <= v * v / a else d / v + v / a

    op = 0.1 + trap(0.002 / 0.004, 10, 100) + 0.02 + trap(0.001 / 0.004, 10, 100) + 0.05
    assert operation_time(rb) == pytest.approx(op, rel=1e-12)
    d_from = np.zeros(4)
    d_to = np.array([0.004, -0.003, 0.0, 0.001])
    bend = trap(0.004 / 0.005, 4, 20)  # t1 is the slowest tendon
    assert bend_time(rb, d_to - d_from) == pytest.approx(bend, rel=1e-12)
    steps = [StepMotion((1, 3), (1, 3), d_from, d_to), StepMotion((0,), (0,), d_to, d_from)]
    prog = compile_program(rb, steps)
    kinds = [(c.motor, c.action) for c in prog.commands]
    assert kinds.count(("winding", "unlock")) == 3 and kinds.count(("winding", "lock")) == 3
    assert kinds.count(("bending", "bend")) == 2
    for c in prog.commands:
        if c.motor == "winding":
            assert c.duration_s == pytest.approx(op, rel=1e-12)
            assert "microswitch" in c.waits_for and c.detail["pulley"] in c.waits_for
        elif c.motor == "rail":
            assert c.duration_s == pytest.approx(trap(c.detail["distance_m"], 0.05, 0.5), rel=1e-12)
            assert c.detail["distance_m"] == pytest.approx(
                abs(c.detail["to_pulley"] - c.detail["from_pulley"]) * 0.01
            )
    assert prog.total_time_s == pytest.approx(sum(c.duration_s for c in prog.commands), rel=1e-12)
    assert sum(prog.step_time_s) == pytest.approx(prog.total_time_s, rel=1e-12)
    # unlocks of a step come before its bend, its locks after
    first_bend = kinds.index(("bending", "bend"))
    assert all(k != ("winding", "lock") for k in kinds[:first_bend])
    # the rail moves realise the optimal order's time
    rail_total = sum(c.duration_s for c in prog.commands if c.motor == "rail")
    phases = [[3, 7], [2, 6], [1], [0]]
    assert rail_total == pytest.approx(brute_force_rail_time(rb, phases), rel=1e-12)
    assert min(
        sum(float(rail_time(rb, a, b)) for a, b in itertools.pairwise([0, *p1, *p2, *p3, *p4]))
        for p1 in itertools.permutations(phases[0])
        for p2 in itertools.permutations(phases[1])
        for p3 in [phases[2]]
        for p4 in [phases[3]]
    ) == pytest.approx(rail_total, rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.lists(st.floats(-0.05, 0.05, allow_nan=False), min_size=4, max_size=4),
        min_size=1,
        max_size=20,
    )
)
def test_bend_time_is_the_slowest_tendons_trapezoid(deltas):
    # the synchronised bend lasts as long as the slowest of the four motors' own moves
    # (bend_time takes the trapezoid of the largest distance only: the same, exactly)
    rb = Robot.load("planar-7")
    b = rb.actuation.bending
    d = np.array(deltas)
    each = [
        [float(move_time(abs(x) / b.drum_radius, b.max_speed_rad_s, b.accel_rad_s2)) for x in row]
        for row in d
    ]
    assert bend_time(rb, d).tolist() == [max(row) for row in each]
