"""Gentler steps: the same plan with some drives slowed, at a known cost in pack time.

A step's drive moves the four bending motors on one synchronised trapezoid; the chain
follows it with a lag that grows with the drive's speed and shrinks with the joints'
damping (docs/model.md#step). Slowing a drive by ``s`` (top speed ``v/s``, acceleration
``a/s²``: the same profile stretched, ``s`` times as long) leaves every posture of the
quasi-static certificate unchanged — the steps, their snaps and their clearances along the
quasi-static path are the same — and only lengthens the step's time on the pack. It does
not change an unlock's snap (that happens before the drive, at the motors' rest), so it
cannot repair a step whose contact happens while a joint snaps.

:func:`slow_bends` rebuilds a plan with chosen slowdowns (re-executing and re-certifying
every step, :func:`rtrkit.planning.planner.replay`, and recompiling the motor program);
:data:`SLOWDOWN_LADDER` is the sequence of factors the replay in the loop
(:func:`rtrkit.sim.certified.plan_certified`) tries on a step it rejects before it forbids
the step: the cheapest factor that makes the step clear in every replay is kept.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from rtrkit.model.errors import CommandError
from rtrkit.pack.program import MAX_BEND_SLOWDOWN
from rtrkit.planning.results import Plan

__all__ = ["SLOWDOWN_LADDER", "slow_bends"]

SLOWDOWN_LADDER: tuple[float, ...] = (2.0, 4.0, 8.0)
"""the drive slowdowns tried, cheapest first (a step's drive time times 2, 4, 8)."""


def slow_bends(plan: Plan, slowdown: Mapping[int, float]) -> Plan:
    """``plan`` with the drive of step ``i`` (1-based) slowed by ``slowdown[i]`` (>= 1; the
    other steps keep theirs). The steps are re-executed and re-certified and the program
    recompiled, so the pack time and the per-step durations are the new ones. A step
    number or a factor out of range: :class:`CommandError` naming it."""
    if not plan.feasible:
        raise CommandError("cannot slow the drives of an infeasible plan")
    n = len(plan.steps)
    factors = [s.bend_slowdown for s in plan.steps]
    for i, f in slowdown.items():
        if not (isinstance(i, int) and 1 <= i <= n):
            raise CommandError(f"slowdown step {i!r}; valid steps are 1..{n}")
        f = float(f)
        if not (math.isfinite(f) and 1.0 <= f <= MAX_BEND_SLOWDOWN):
            raise CommandError(
                f"slowdown of step {i} is {f!r}; valid range [1, {MAX_BEND_SLOWDOWN:g}]"
            )
        factors[i - 1] = f
    from rtrkit.planning.planner import replay  # the planner imports the step model

    actions = [(s.unlock, s.lock, dict(s.angle_rad)) for s in plan.steps]
    steps, program = replay(plan.scenario, actions, factors, [s.relax_groups for s in plan.steps])
    return dataclasses.replace(plan, steps=tuple(steps), program=program)
