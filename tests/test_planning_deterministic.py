"""Planner results do not depend on the clock (issue 20): every stage is bounded by counts
(expansions, the sampled goal set, fixed seeds); ``planner.time_limit_s`` only stops the
planning early, and the result then says ``stopped_by: "time_limit"``.

The clock is monkeypatched rather than the machine loaded: a clock that runs 50 times
fast makes any hidden wall-clock budget bind (the retired ``improve_time_s: 0.6`` would
be 12 ms), while the test itself takes no longer than planning normally does; a clock
that jumps at a chosen moment cuts a chosen stage short, the same on any machine.
"""

from __future__ import annotations

import time
from typing import Any

import pytest

from planning_budgets import scenario
from rtrkit.model.errors import ScenarioError
from rtrkit.planning import planner as planner_mod
from rtrkit.planning.planner import plan
from rtrkit.planning.results import Plan
from rtrkit.planning.scenario import SCENARIOS
from rtrkit.planning.scenario_spec import IMPROVE_EXPANSIONS

CLOCKS = ("perf_counter", "monotonic", "time")
"""the clocks of :mod:`time` the fake replaces (every planner module calls ``time.X()``)."""


class _Clock:
    """A clock of :mod:`time` running ``rate`` times fast from now, plus a jump ``offset``."""

    def __init__(self, real: Any, rate: float) -> None:
        self.real, self.rate, self.offset = real, rate, 0.0
        self.origin = real()

    def __call__(self) -> float:
        return self.origin + self.rate * (self.real() - self.origin) + self.offset


def _fake_clocks(monkeypatch: pytest.MonkeyPatch, rate: float) -> list[_Clock]:
    clocks = [_Clock(getattr(time, name), rate) for name in CLOCKS]
    for name, clock in zip(CLOCKS, clocks, strict=True):
        monkeypatch.setattr(time, name, clock)
    return clocks


def _jump(clocks: list[_Clock], seconds: float) -> None:
    for c in clocks:
        c.offset += seconds


FLOAT_TOL = 1e-7
"""rad, s: how far the two runs' angles and costs may differ. The tip kinematics have two
backends (numpy and numba, rtrkit.model.kinematics) that agree to ~1e-15 per pose, and
``backend="auto"`` switches to numba after 1.5 s of numpy time in the process (a
wall-clock rule outside the planner); through the goal configurations' Levenberg-Marquardt
solves that moves commanded angles by ~5e-9 rad and costs by ~1e-8 s. Everything
discrete (steps, sets, expansions, stages, passes) must be exactly equal."""


def _split(p: Plan) -> tuple[dict[str, Any], list[float]]:
    """A result as (its discrete part, its floats): feasibility, reason, the steps (unlock,
    lock, which groups), the expansions, stopped_by, every stage's and pass's record (less
    the suffix stage's wall-clock ``seconds`` and the cost estimates); the floats are the
    commanded angles, the postures after each step, the cost and the passes' estimates."""
    stages = [{k: v for k, v in s.items() if k != "seconds"} for s in p.settings.get("stages", [])]
    passes = p.settings.get("passes") or []
    discrete = {
        "feasible": p.feasible,
        "reason": p.reason,
        "steps": [(s.unlock, s.lock, sorted(s.angle_rad)) for s in p.steps],
        "expansions": p.expansions,
        "stopped_by": p.stopped_by,
        "passes": [{k: v for k, v in q.items() if k != "cost_estimate_s"} for q in passes],
        "found_better": [q["cost_estimate_s"] is None for q in passes],
        "stages": stages,
        "bound": p.settings.get("suboptimality_bound"),
    }
    floats = [a for s in p.steps for _, a in sorted(s.angle_rad.items())]
    floats += [float(v) for s in p.steps for v in s.after.theta_rad]
    floats += [p.total_time_s] + [q["cost_estimate_s"] or 0.0 for q in passes]
    return discrete, floats


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_builtin_plans_are_the_same_under_a_clock_50x_fast(name, monkeypatch):
    # the default count budgets (max_expansions, improve_expansions, goal_samples, seed)
    # and a time limit that does not bind even 50x fast (3600 s: 72 s of real time)
    sc = scenario(name)
    assert sc.planner.improve_expansions == IMPROVE_EXPANSIONS
    normal = plan(sc, statics=False)
    _fake_clocks(monkeypatch, 50.0)
    slowed = plan(sc, statics=False)
    assert normal.feasible and slowed.feasible
    assert normal.stopped_by != "time_limit" and slowed.stopped_by != "time_limit"
    # the clock really ran fast: the same work took 50x the seconds on it
    assert slowed.planning_time_s > 10.0 * normal.planning_time_s
    (d_normal, f_normal), (d_slowed, f_slowed) = _split(normal), _split(slowed)
    assert d_slowed == d_normal
    assert f_slowed == pytest.approx(f_normal, rel=0, abs=FLOAT_TOL)


def test_improvement_passes_are_bounded_by_their_expansion_count():
    # both-sides: the first plan (weight 2) needs 203 lattice expansions; the 1.5 pass
    # needs more than 200, so a budget of 50 is spent in it and it does not complete
    p = plan(scenario("both-sides", improve_expansions=50), statics=False)
    passes = p.settings["passes"]
    assert [q["weight"] for q in passes] == [2.0, 1.5]
    assert passes[1]["expansions"] == 50 and not passes[1]["completed"]
    assert p.expansions == p.settings["stages"][0]["expansions"] + 50
    assert p.stopped_by == "improve_expansions"
    assert p.settings["suboptimality_bound"] == 2.0
    none = plan(scenario("both-sides", improve_expansions=0), statics=False)
    assert none.settings["passes"] == [passes[0]] and none.stopped_by is None
    assert none.expansions == p.settings["stages"][0]["expansions"]


def test_time_limit_cuts_the_improvement_passes_short_and_says_so(monkeypatch):
    # The clock jumps past the 20 s default the moment the improvement passes begin: the
    # first plan stands (as with no passes at all), no pass runs, and the result says the
    # clock stopped it
    clocks = _fake_clocks(monkeypatch, 1.0)
    improve = planner_mod._improve

    def late(*args: Any, **kwargs: Any) -> Any:
        _jump(clocks, 1e6)
        return improve(*args, **kwargs)

    monkeypatch.setattr(planner_mod, "_improve", late)
    sc = scenario("narrow-gap", time_limit_s=20.0)
    cut = plan(sc, statics=False)
    monkeypatch.undo()
    first = plan(scenario("narrow-gap", improve_expansions=0), statics=False)
    assert cut.feasible and cut.stopped_by == "time_limit"
    assert cut.to_dict()["stopped_by"] == "time_limit"
    assert len(cut.settings["passes"]) == 1 and cut.settings["suboptimality_bound"] == 2.0
    assert [(s.lock, s.angle_rad) for s in cut.steps] == [
        (s.lock, s.angle_rad) for s in first.steps
    ]


@pytest.mark.parametrize("name", ["narrow-gap", "obstacle-avoidance"])
def test_time_limit_stops_the_search_and_says_so(name, monkeypatch):
    # the clock jumps past the limit as the search begins (a tip goal with refine, a
    # configuration goal): no plan, the reason names planner.time_limit_s, stopped_by says so
    clocks = _fake_clocks(monkeypatch, 1.0)
    staged = planner_mod._staged_search

    def late(*args: Any, **kwargs: Any) -> Any:
        _jump(clocks, 1e6)
        return staged(*args, **kwargs)

    monkeypatch.setattr(planner_mod, "_staged_search", late)
    p = plan(scenario(name, time_limit_s=20.0), statics=False)
    assert not p.feasible and p.stopped_by == "time_limit" and p.expansions == 0
    assert "planner.time_limit_s = 20 s" in p.reason


def test_retired_improve_time_s():
    # 0 still means no improvement passes; another value is ignored (the count bounds the
    # passes) and the plan's notes say so; beside a non-zero improve_expansions, 0 is refused
    assert scenario("narrow-gap", improve_time_s=0).planner.improve_expansions == 0
    sc = scenario("narrow-gap", improve_time_s=0.6)
    assert sc.planner.improve_expansions == IMPROVE_EXPANSIONS
    assert "improve_time_s" not in sc.planner.model_dump()  # not written back to files
    p = plan(sc, statics=False)
    assert any("improve_time_s = 0.6 s is retired and was ignored" in n for n in p.notes)
    assert any(f"improve_expansions = {IMPROVE_EXPANSIONS}" in n for n in p.notes)
    with pytest.raises(ScenarioError, match="improve_expansions = 5"):
        scenario("narrow-gap", improve_time_s=0, improve_expansions=5)


_TWICE = r"""
import json, sys
from rtrkit.model import kinematics
from rtrkit.planning import planner
if sys.argv[1] == "unpinned":
    planner._pin_fk_backend = lambda: None  # the planner before the pin
def fp():
    d = planner.plan("narrow-gap", statics=False).to_dict()
    d.pop("planning_time_s", None)
    return json.dumps(d, sort_keys=True, default=repr)
first = fp()
# this process has now made as many numpy FK calls as tip_pose_batch's auto backend allows
kinematics._numpy_calls = kinematics.NUMPY_BUDGET_CALLS
print(json.dumps(first == fp()))
"""


@pytest.mark.skipif(
    not planner_mod.compiled(), reason="numba is not installed: the numpy FK runs always"
)
def test_a_second_plan_in_one_process_is_the_first():
    """A plan does not depend on what the process did before it: the FK backend is pinned
    (compiled from a plan's first pose on), where ``tip_pose_batch``'s ``auto`` backend
    would switch from numpy to numba after a count of calls, and the two agree to ~1 ulp,
    not bitwise. Each case in a fresh interpreter (this test's own process may have loaded
    the FK kernel already); the unpinned planner shows the test can fail."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}

    def same(mode: str) -> bool:
        out = subprocess.run(
            [sys.executable, "-c", _TWICE, mode],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
            check=True,
        )
        return bool(json.loads(out.stdout.strip().splitlines()[-1]))

    assert same("pinned")
    assert not same("unpinned")  # narrow-gap's tip position differs in its last bits
