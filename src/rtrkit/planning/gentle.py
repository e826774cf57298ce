"""Gentler steps: the same plan with some drives slowed, at a known cost in pack time.

A step's drive moves the four bending motors on one synchronised trapezoid; the chain
follows it with a lag that grows with the drive's speed and shrinks with the joints'
damping (docs/model.md#step). Slowing a drive by ``s`` (top speed ``v/s``, acceleration
``a/s²``: the same profile stretched, ``s`` times as long) leaves every posture of the
quasi-static certificate unchanged — the steps, their snaps and their clearances along the
quasi-static path are the same — and only lengthens the step's time on the pack. It does
not change an unlock's snap (that happens before the drive, at the motors' rest), so it
cannot repair a step whose contact happens while a joint snaps.

A step can also **settle**: a dwell of ``settle_s`` after each of its unlocks, the motors
holding, so the unlocked joints' swing decays before the next unlock and before the drive
(the pack unlocks one joint at a time, in the rail's optimal order). It costs
``settle_s`` per unlock and changes no posture. It buys no certified safety for the unlock
itself: the energy envelope holds for every unlocking order and every gap (docs/model.md,
"Dynamic envelope"), so the planner's certificate is the same with or without it. It can
help the drive, which then starts from a chain at rest instead of a swinging one.

:func:`gentler` rebuilds a plan with chosen slowdowns and settles (re-executing and
re-certifying every step, :func:`rtrkit.planning.planner.replay`, and recompiling the motor
program); :data:`SLOWDOWN_LADDER` is the sequence of factors the replay in the loop
(:func:`rtrkit.sim.certified.plan_certified`) tries on a step it rejects before it forbids
the step: the cheapest factor that makes the step clear in every replay is kept. When none
does, :data:`SETTLE_LADDER`'s settles are tried on top of the slowest drive.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from rtrkit.model.errors import CommandError
from rtrkit.pack.program import MAX_BEND_SLOWDOWN, MAX_SETTLE_S
from rtrkit.planning.results import Plan

__all__ = ["SETTLE_LADDER", "SLOWDOWN_LADDER", "gentler", "slow_bends"]

SLOWDOWN_LADDER: tuple[float, ...] = (2.0, 4.0, 8.0)
"""the drive slowdowns tried, cheapest first (a step's drive time times 2, 4, 8)."""


SETTLE_LADDER: tuple[float, ...] = (0.5, 1.0)
"""the settles tried (s after each unlock) when no slowdown of the ladder clears a step: on
top of the slowest drive, longest last (:func:`gentler`)."""


def slow_bends(plan: Plan, slowdown: Mapping[int, float]) -> Plan:
    """``plan`` with the drive of step ``i`` (1-based) slowed by ``slowdown[i]`` (>= 1; the
    other steps keep theirs): :func:`gentler` with drives only."""
    return gentler(plan, slowdown=slowdown)


def gentler(
    plan: Plan,
    *,
    slowdown: Mapping[int, float] | None = None,
    settle_s: Mapping[int, float] | None = None,
) -> Plan:
    """``plan`` with the drive of step ``i`` (1-based) slowed by ``slowdown[i]`` (>= 1) and a
    dwell of ``settle_s[i]`` seconds (>= 0) after each of its unlocks; the other steps keep
    theirs. The steps are re-executed and re-certified and the program recompiled, so the
    pack time and the per-step durations are the new ones. A step number or a value out of
    range: :class:`CommandError` naming it."""
    if not plan.feasible:
        raise CommandError("cannot make the steps of an infeasible plan gentler")
    n = len(plan.steps)
    factors = [s.bend_slowdown for s in plan.steps]
    settles = [s.settle_s for s in plan.steps]
    for what, given, out, lo, hi in (
        ("slowdown", slowdown or {}, factors, 1.0, MAX_BEND_SLOWDOWN),
        ("settle", settle_s or {}, settles, 0.0, MAX_SETTLE_S),
    ):
        for i, f in given.items():
            if not (isinstance(i, int) and 1 <= i <= n):
                raise CommandError(f"{what} step {i!r}; valid steps are 1..{n}")
            f = float(f)
            if not (math.isfinite(f) and lo <= f <= hi):
                raise CommandError(f"{what} of step {i} is {f!r}; valid range [{lo:g}, {hi:g}]")
            out[i - 1] = f
    from rtrkit.planning.planner import replay  # the planner imports the step model

    actions = [(s.unlock, s.lock, dict(s.angle_rad)) for s in plan.steps]
    steps, program = replay(
        plan.scenario,
        actions,
        factors,
        [s.relax_groups for s in plan.steps],
        settles,
    )
    return dataclasses.replace(plan, steps=tuple(steps), program=program)
