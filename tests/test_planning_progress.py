"""The planning search's progress (rtrkit.planning.progress): what the command line's bar
shows is the work the search did against a true bound of it."""

from __future__ import annotations

import dataclasses

import pytest

from rtrkit.planning import plan, progress
from rtrkit.planning.scenario import load_scenario


@pytest.mark.parametrize(
    ("name", "method"), [("narrow-gap", "refine"), ("confined-channel", "continuous")]
)
def test_progress_counts_the_work_against_the_budget(name: str, method: str) -> None:
    sc = load_scenario(name)
    sc = dataclasses.replace(sc, planner=sc.planner.model_copy(update={"method": method}))
    spec = sc.planner
    budget = spec.max_expansions + spec.improve_expansions
    if method == "continuous":
        budget += spec.tree_samples
    heard: list[tuple[int, int]] = []
    with progress.listen(lambda done, total: heard.append((done, total))):
        result = plan(sc, statics=False)
    assert result.feasible
    assert heard[0] == (0, budget)  # the bound is announced before any work
    assert {total for _, total in heard} == {budget}
    done = [d for d, _ in heard]
    assert done == sorted(done)
    assert done[-1] <= budget
    if method == "refine":  # every expansion is counted (heard every 8th)
        assert result.expansions - 8 < done[-1] <= result.expansions
    # nobody listens after the block: the hook is a no-op again
    heard.clear()
    plan(sc, statics=False)
    assert heard == []
