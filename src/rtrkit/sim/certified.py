"""Plans the MuJoCo replay agrees are safe in motion: the replay in the planning loop.

The planner (:func:`rtrkit.planning.planner.plan`) certifies every step quasi-statically
(snaps as jumps). :func:`plan_certified` plans, replays the plan's motor program in MuJoCo
(:func:`rtrkit.sim.replay.replay`, default options: what ``rtr simulate`` runs) and, when a
step's least dynamic clearance is below the certification margin (``sample_spacing / 2``,
:func:`rtrkit.planning.planner.certification_margin_m`), *forbids* that step — its start
posture, lock set and commanded angles (:class:`rtrkit.planning.forbidden.ForbiddenEdge`) —
and plans again with every edge forbidden so far, for at most ``rounds`` re-plannings (a
count). The first plan whose every step is dynamically clear is returned with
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

import time
from dataclasses import replace
from typing import Any

import numpy as np

from rtrkit.model.errors import CommandError, RtrError
from rtrkit.planning.forbidden import ForbiddenEdge, is_forbidden
from rtrkit.planning.planner import certification_margin_m
from rtrkit.planning.planner import plan as plan_quasi_static
from rtrkit.planning.results import Plan
from rtrkit.planning.scenario import Scenario, load_scenario
from rtrkit.sim.replay import ReplayOptions, replay

DEFAULT_ROUNDS = 8
"""re-plannings :func:`plan_certified` may do after the first plan (a count)."""
MAX_ROUNDS = 100
PRODUCED_BY = (
    "rtrkit.sim.certified.plan_certified: plan (rtrkit.planning.planner.plan, quasi-static "
    "certificate), replay the motor program in MuJoCo (rtrkit.sim.replay.replay, default "
    "options, as rtr simulate), forbid every step whose least dynamic clearance is below "
    "margin_m (its start posture, lock set and commanded angles) and plan again, at most "
    "max_rounds times"
)
__all__ = ["DEFAULT_ROUNDS", "MAX_ROUNDS", "PRODUCED_BY", "plan_certified", "step_records"]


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


def plan_certified(
    scenario: str | Scenario,
    *,
    rounds: int = DEFAULT_ROUNDS,
    statics: bool = True,
    options: ReplayOptions | None = None,
) -> Plan:
    """Plan ``scenario`` until the MuJoCo replay finds every step clear by the certification
    margin, forbidding the steps it rejects, for at most ``rounds`` re-plannings (module
    docstring). The result's :attr:`~rtrkit.planning.results.Plan.dynamic` says whether it
    holds (``dynamically_certified``) and why not; an infeasible first plan is returned as
    it is (with the record). ``rounds`` outside 0..MAX_ROUNDS: :class:`CommandError`."""
    if not (isinstance(rounds, int) and 0 <= rounds <= MAX_ROUNDS):
        raise CommandError(f"rounds is {rounds!r}; valid range 0..{MAX_ROUNDS} (an integer)")
    sc = load_scenario(scenario)
    margin_m = certification_margin_m(sc)
    forbidden: list[ForbiddenEdge] = []
    history: list[dict[str, Any]] = []
    plan_s = replay_s = 0.0
    last: Plan | None = None
    last_steps: list[dict[str, Any]] = []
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
        try:
            replayed = replay(result, options)
        except (RtrError, ImportError, OSError) as exc:
            replay_s += time.perf_counter() - t
            last, last_steps = result, []
            reason = f"the replay failed: {exc}"
            break
        replay_s += time.perf_counter() - t
        steps = step_records(replayed, margin_m)
        last, last_steps = result, steps
        unsafe = [s["step"] for s in steps if s["unsafe"]]
        entry.update(
            {
                "total_time_s": result.total_time_s,
                "steps": len(result.steps),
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
            reason = (
                f"steps {unsafe} of the last plan are below the {margin_m * 1e3:.4g} mm margin "
                f"in the replay and the {rounds} re-planning rounds allowed are used up"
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
        "max_rounds": rounds,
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
    return replace(last, dynamic=record)
