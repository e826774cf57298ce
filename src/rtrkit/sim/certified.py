"""Plans the MuJoCo replay agrees are safe in motion: the replay in the planning loop.

The planner (:func:`rtrkit.planning.planner.plan`) certifies every step quasi-statically
(snaps as jumps). :func:`plan_certified` plans, replays the plan's motor program in MuJoCo
(:func:`rtrkit.sim.replay.replay`, default options: what ``rtr simulate`` runs) and, when a
step's least dynamic clearance is below the certification margin (``sample_spacing / 2``,
:func:`rtrkit.planning.planner.certification_margin_m`), first tries the same steps with
gentler drives — the rejected steps' bends slowed by 2, 4, then 8 (``slow_ladder``,
:mod:`rtrkit.planning.gentle`: the same postures, more pack time), keeping the cheapest
factors with which every replay clears every step — and, failing that, *forbids* that step — its start
posture, lock set and commanded angles (:class:`rtrkit.planning.forbidden.ForbiddenEdge`) —
and plans again with every edge forbidden so far, for at most ``rounds`` re-plannings (a
count).

**Across a damping range.** The replay's dynamics are assumed, not measured (the robot
file's ``dynamics:``; joint damping 1e-4 N·m·s/rad by default), and a snap's swing depends
on the damping: less damping overshoots further, more damping can make a neighbour lag
behind. So each plan is replayed at the robot file's joint damping times each of
``damping_factors`` (default :data:`DEFAULT_DAMPING_FACTORS`: ×1, ×0.1, ×10; the link
masses and everything else as in the file), in that order, and a step is clear only when
its least clearance is at or above the margin in *every* replay. A replay that rejects a
step ends the round (the later factors are not needed to forbid it); a plan that passes
has been replayed at every factor. Each step's record gives its least clearance at every
factor replayed (``min_clearance_by_damping_m``, in the order of ``damping_factors``), the
least of them (``min_clearance_m``) and the factor it came from (``worst_damping_factor``).

The first plan whose every step is dynamically clear is returned with
``dynamic["dynamically_certified"]`` True; otherwise the last plan found is returned marked
False, with the reason (the rounds ran out, the planner found no plan without the forbidden
edges, or the replay failed). The
record (:attr:`rtrkit.planning.results.Plan.dynamic`, ``plan.json`` →
``dynamic_certification``) names what produced it and lists every round.

Limits of this first version: an edge is forbidden by its start *posture* (the search
merges states that differ only in held tensions, and the dynamics of a snap depend on
those tensions: a forbidden edge may have been safe from another arrival), and the replay
is not a certificate (one simulated trajectory, frictionless, sampled at the planner's
spacing). Each round's plan has its own ``planner.time_limit_s`` safety net; the rounds
themselves are bounded by their count only, so that whether a plan is certified depends on
the input, never on how busy the machine is.

Sim layer: it may import the planning layer, not the other way round (tests/test_layers.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from rtrkit.model.errors import CommandError, RtrError
from rtrkit.planning.forbidden import ForbiddenEdge, is_forbidden
from rtrkit.planning.gentle import SETTLE_LADDER, SLOWDOWN_LADDER, gentler
from rtrkit.planning.planner import certification_margin_m
from rtrkit.planning.planner import plan as plan_quasi_static
from rtrkit.planning.results import Plan
from rtrkit.planning.scenario import Scenario, load_scenario
from rtrkit.sim.replay import ReplayOptions, ReplayResult, replay

#: ``on_progress(label, done_s, total_s)``: a replay's progress in simulated seconds
ProgressHook = Callable[[str, float, float], None]

DEFAULT_ROUNDS = 8
"""re-plannings :func:`plan_certified` may do after the first plan (a count)."""
MAX_ROUNDS = 100
DEFAULT_DAMPING_FACTORS = (1.0, 0.1, 10.0)
"""factors on the robot file's joint damping at which every plan is replayed (module
docstring): the file's own value first."""
DAMPING_FACTOR_RANGE = (1e-3, 1e3)
"""valid range of each damping factor."""
PRODUCED_BY = (
    "rtrkit.sim.certified.plan_certified: plan (rtrkit.planning.planner.plan, quasi-static "
    "certificate), replay the motor program in MuJoCo (rtrkit.sim.replay.replay, default "
    "options, as rtr simulate) at the robot file's joint damping times each of "
    "damping_factors; a step whose least dynamic clearance in any replay is below margin_m "
    "has its drive slowed along slow_ladder (rtrkit.planning.gentle: the same steps, more pack "
    "time) until every replay clears it; failing that, it is forbidden (its start posture, lock "
    "set and commanded angles) and the scenario planned again, at most max_rounds times"
)
__all__ = [
    "DAMPING_FACTOR_RANGE",
    "DEFAULT_DAMPING_FACTORS",
    "DEFAULT_ROUNDS",
    "MAX_ROUNDS",
    "PRODUCED_BY",
    "certify_plan",
    "check_damping_factors",
    "plan_certified",
    "step_records",
    "with_damping",
]


def step_records(replayed: Any, margin_m: float) -> list[dict[str, Any]]:
    """Per step of a replay: its dynamic and quasi-static least clearance (m), whether it is
    below ``margin_m``, and the contact where one was found."""
    out = []
    for s in replayed.steps:
        rec = {
            "step": s["step"],
            "min_clearance_m": s["min_clearance_m"],
            "quasi_static_min_clearance_m": s["quasi_static_min_clearance_m"],
            "unsafe": bool(s["min_clearance_m"] < margin_m),
        }
        if "collision" in s:
            rec["collision"] = s["collision"]
        out.append(rec)
    return out


def check_damping_factors(factors: Sequence[float]) -> tuple[float, ...]:
    """``factors`` as a tuple, each finite in :data:`DAMPING_FACTOR_RANGE`, at least one, no
    repeats; :class:`CommandError` naming the value and the range otherwise."""
    out = tuple(float(f) for f in factors)
    lo, hi = DAMPING_FACTOR_RANGE
    if not out:
        raise CommandError("damping_factors is empty; give at least one factor (e.g. 1)")
    for f in out:
        if not (math.isfinite(f) and lo <= f <= hi):
            raise CommandError(f"damping factor {f:g}; valid range [{lo:g}, {hi:g}]")
    if len(set(out)) != len(out):
        raise CommandError(f"damping_factors {list(out)} repeats a factor")
    return out


def with_damping(plan: Plan, factor: float) -> Plan:
    """``plan`` with its robot's joint damping (``dynamics.joint_damping``) times
    ``factor``; everything else the same (the replay reads only the robot's dynamics from
    it). ``factor`` 1: ``plan`` itself. A product outside the robot file's range
    (:class:`~rtrkit.model.robot.DynamicsSpec`): :class:`CommandError`."""
    if factor == 1.0:
        return plan
    rb = plan.scenario.robot
    c = rb.dynamics.joint_damping * factor
    try:
        robot = rb.with_changes(dynamics=rb.dynamics.model_copy(update={"joint_damping": c}))
    except (RtrError, ValueError) as exc:
        raise CommandError(
            f"damping factor {factor:g}: joint_damping {c:g} N·m·s/rad is not valid ({exc})"
        ) from None
    return replace(plan, scenario=replace(plan.scenario, robot=robot))


def _merge(
    per_factor: list[list[dict[str, Any]]], factors: Sequence[float], margin_m: float
) -> list[dict[str, Any]]:
    """Per step: the records of every factor replayed merged (least clearance over them)."""
    out = []
    for recs in zip(*per_factor, strict=True):
        by = [r["min_clearance_m"] for r in recs]
        k = int(np.argmin(by))
        rec = dict(recs[k])
        rec["min_clearance_by_damping_m"] = by
        rec["worst_damping_factor"] = factors[k]
        rec["unsafe"] = bool(by[k] < margin_m)
        out.append(rec)
    return out


def _replay_all(
    plan: Plan,
    factors: Sequence[float],
    options: ReplayOptions | None,
    margin_m: float,
    on_progress: ProgressHook | None = None,
) -> tuple[list[dict[str, Any]], ReplayResult | None, str | None, int]:
    """Replay ``plan`` at each damping factor, stopping at the first that rejects a step:
    (merged step records, the replay to show, the failure or None, factors replayed)."""
    per_factor: list[list[dict[str, Any]]] = []
    shown: ReplayResult | None = None
    for f in factors:
        hook = None
        if on_progress is not None:
            label = f"replaying in MuJoCo at joint damping ×{f:g}"

            def hook(done: float, total: float, label: str = label) -> None:
                on_progress(label, done, total)

        try:
            replayed = replay(with_damping(plan, f), options, on_progress=hook)
        except (RtrError, ImportError, OSError) as exc:
            return [], None, f"the replay at joint damping ×{f:g} failed: {exc}", len(per_factor)
        if shown is None or f == 1.0:
            shown = replayed
        per_factor.append(step_records(replayed, margin_m))
        if any(s["unsafe"] for s in per_factor[-1]):
            break  # a rejected step: forbidden whatever the other factors say
    return _merge(per_factor, factors, margin_m), shown, None, len(per_factor)


def _rungs(slow: Sequence[float], settle: Sequence[float]) -> list[tuple[float, float]]:
    """The gentler variants a rejected step climbs, cheapest first: each slowdown of
    ``slow`` at full settle (none), then each settle of ``settle`` on the slowest drive."""
    top = max((float(f) for f in slow), default=1.0)
    return [(float(f), 0.0) for f in slow] + [(top, float(d)) for d in settle]


def _slow_until_clear(
    plan: Plan,
    unsafe: Sequence[int],
    factors: Sequence[float],
    options: ReplayOptions | None,
    margin_m: float,
    ladder: Sequence[float],
    on_progress: ProgressHook | None = None,
    settle_ladder: Sequence[float] = (),
) -> tuple[dict[int, tuple[float, float]], dict[str, Any]]:
    """Make the ``unsafe`` steps gentler along the rungs of ``ladder`` (slowdowns) then
    ``settle_ladder`` (settles on the slowest drive), cheapest first: a step rejected again
    climbs to the next rung, a newly rejected step joins, until every step is clear in
    every replay. Returns ((slowdown, settle) kept per step, a record with the clear
    ``plan``, its ``steps`` and ``shown`` replay, or ``plan`` None when the rungs ran out or
    a replay failed, and ``tried``: the slowdowns (and settles) tried per round)."""
    rungs = _rungs(ladder, settle_ladder)
    rung = {i: -1 for i in unsafe}
    tried: list[dict[str, Any]] = []
    trial = plan
    pending = list(unsafe)
    want: dict[int, tuple[float, float]] = {}
    while pending:
        for i in pending:
            rung[i] = rung.get(i, -1) + 1
            if rung[i] >= len(rungs):
                return {}, {"plan": None, "tried": tried}
        want = {i: rungs[k] for i, k in rung.items()}
        tried.append(
            {
                str(i): (f if d == 0.0 else {"bend_slowdown": f, "settle_s": d})
                for i, (f, d) in want.items()
            }
        )
        trial = gentler(
            plan,
            slowdown={i: f for i, (f, _) in want.items()},
            settle_s={i: d for i, (_, d) in want.items()},
        )
        steps, shown, failed, _ = _replay_all(trial, factors, options, margin_m, on_progress)
        if failed is not None:
            return {}, {"plan": None, "tried": tried}
        pending = [s["step"] for s in steps if s["unsafe"]]
    return want, {"plan": trial, "steps": steps, "shown": shown, "tried": tried}


def plan_certified(
    scenario: str | Scenario,
    *,
    rounds: int = DEFAULT_ROUNDS,
    statics: bool = True,
    options: ReplayOptions | None = None,
    damping_factors: Sequence[float] = DEFAULT_DAMPING_FACTORS,
    slow_ladder: Sequence[float] = SLOWDOWN_LADDER,
    settle_ladder: Sequence[float] = SETTLE_LADDER,
) -> Plan:
    """:func:`certify_plan`'s plan (without its replay)."""
    return certify_plan(
        scenario,
        rounds=rounds,
        statics=statics,
        options=options,
        damping_factors=damping_factors,
        slow_ladder=slow_ladder,
        settle_ladder=settle_ladder,
    )[0]


def certify_plan(
    scenario: str | Scenario,
    *,
    rounds: int = DEFAULT_ROUNDS,
    statics: bool = True,
    options: ReplayOptions | None = None,
    damping_factors: Sequence[float] = DEFAULT_DAMPING_FACTORS,
    slow_ladder: Sequence[float] = SLOWDOWN_LADDER,
    settle_ladder: Sequence[float] = SETTLE_LADDER,
    on_progress: ProgressHook | None = None,
) -> tuple[Plan, ReplayResult | None]:
    """(plan, its replay): plan ``scenario`` until the MuJoCo replays (at the robot's joint damping times each
    of ``damping_factors``) find every step clear by the certification margin, forbidding
    the steps they reject, for at most ``rounds`` re-plannings (module docstring). The
    result's :attr:`~rtrkit.planning.results.Plan.dynamic` says whether it holds
    (``dynamically_certified``) and why not; an infeasible first plan is returned as it is
    (with the record). ``rounds`` outside 0..MAX_ROUNDS, or a bad factor:
    :class:`CommandError`. The replay returned is the returned plan's at the robot file's
    own damping (factor 1, else the first factor), for the motion it shows
    (:mod:`rtrkit.sim.motion`); None when it was not replayed. ``on_progress(label, done_s,
    total_s)`` reports each replay as it runs (simulated seconds; a progress bar's feed)."""
    if not (isinstance(rounds, int) and 0 <= rounds <= MAX_ROUNDS):
        raise CommandError(f"rounds is {rounds!r}; valid range 0..{MAX_ROUNDS} (an integer)")
    factors = check_damping_factors(damping_factors)
    sc = load_scenario(scenario)
    margin_m = certification_margin_m(sc)
    forbidden: list[ForbiddenEdge] = []
    history: list[dict[str, Any]] = []
    plan_s = replay_s = 0.0
    last: Plan | None = None
    last_steps: list[dict[str, Any]] = []
    last_replay: ReplayResult | None = None
    certified = False
    reason: str | None = None
    for r in range(rounds + 1):
        t = time.perf_counter()
        result = plan_quasi_static(sc, statics=statics, forbidden=tuple(forbidden))
        plan_s += time.perf_counter() - t
        entry: dict[str, Any] = {
            "round": r,
            "feasible": result.feasible,
            "planning_time_s": result.planning_time_s,
            "expansions": result.expansions,
        }
        history.append(entry)
        if not result.feasible:
            entry["reason"] = result.reason
            reason = (
                f"no plan without the {len(forbidden)} forbidden steps: {result.reason}"
                if r
                else f"no plan: {result.reason}"
            )
            if last is None:
                last = result
            break
        t = time.perf_counter()
        steps, shown, failed, n_replayed = _replay_all(
            result, factors, options, margin_m, on_progress
        )
        unsafe = [s["step"] for s in steps if s["unsafe"]]
        if failed is None and unsafe and (slow_ladder or settle_ladder):
            # gentler steps first (rtrkit.planning.gentle): the same steps, slower, settled
            slowed, trial = _slow_until_clear(
                result,
                unsafe,
                factors,
                options,
                margin_m,
                slow_ladder,
                on_progress,
                settle_ladder,
            )
            entry["slowdown_tried"] = trial["tried"]
            if trial["plan"] is not None:
                result, steps, shown = trial["plan"], trial["steps"], trial["shown"]
                entry["slowed"] = {str(i): f for i, (f, d) in slowed.items()}
                settled = {str(i): d for i, (_, d) in slowed.items() if d > 0}
                if settled:
                    entry["settled_s"] = settled
                unsafe = []
        replay_s += time.perf_counter() - t
        if failed is not None:
            last, last_steps, last_replay = result, [], None
            reason = failed
            break
        last, last_steps, last_replay = result, steps, shown
        entry.update(
            {
                "total_time_s": result.total_time_s,
                "steps": len(result.steps),
                "damping_factors": list(factors[:n_replayed]),
                "min_clearance_m": [s["min_clearance_m"] for s in steps],
                "unsafe_steps": unsafe,
            }
        )
        if not unsafe:
            certified = True
            break
        new = [ForbiddenEdge.from_step(result.steps[i - 1]) for i in unsafe]
        again = [
            e
            for e in new
            if is_forbidden(forbidden, np.asarray(e.theta_before_rad), e.lock, dict(e.angle_rad))
        ]
        if again:  # the planner took a forbidden edge: it cannot honour the set
            reason = f"round {r}: the plan takes a forbidden step again (internal)"
            break
        if r == rounds:
            at = ", ×".join(f"{steps[i - 1]['worst_damping_factor']:g}" for i in unsafe)
            reason = (
                f"steps {unsafe} of the last plan are below the {margin_m * 1e3:.4g} mm margin "
                f"in the replay (at joint damping ×{at}) and the {rounds} re-planning rounds "
                "allowed are used up"
            )
            break
        entry["forbidden"] = [e.to_dict() for e in new]
        forbidden.extend(new)
    assert last is not None
    record: dict[str, Any] = {
        "dynamically_certified": certified,
        "reason": None if certified else reason,
        "produced_by": PRODUCED_BY,
        "margin_m": margin_m,
        "damping_factors": list(factors),
        "joint_damping_nms_per_rad": [float(sc.robot.dynamics.joint_damping) * f for f in factors],
        # per factor, the least over the steps; None for a factor the last plan was not
        # replayed at (an earlier one rejected a step)
        "least_clearance_by_damping_m": [
            min(s["min_clearance_by_damping_m"][k] for s in last_steps)
            if last_steps and len(last_steps[0]["min_clearance_by_damping_m"]) > k
            else None
            for k in range(len(factors))
        ],
        "max_rounds": rounds,
        "slow_ladder": [float(f) for f in slow_ladder],
        "bend_slowdown": [float(st.bend_slowdown) for st in last.steps],
        "settle_ladder_s": [float(d) for d in settle_ladder],
        "settle_s": [float(st.settle_s) for st in last.steps],
        "rounds": len(history) - 1,
        "forbidden_edges": [e.to_dict() for e in forbidden],
        "steps": last_steps,
        "min_clearance_m": [s["min_clearance_m"] for s in last_steps],
        "unsafe_steps": [s["step"] for s in last_steps if s["unsafe"]],
        "least_clearance_m": min((s["min_clearance_m"] for s in last_steps), default=None),
        "history": history,
        "planning_time_s": plan_s,
        "replay_time_s": replay_s,
        "first_total_time_s": history[0].get("total_time_s"),
    }
    return replace(last, dynamic=record), last_replay
