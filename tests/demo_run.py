"""One ``rtr demo`` for the whole test session (the ``demo_run`` fixture of tests/conftest.py).

``rtr demo`` plans the demo scenario with the MuJoCo replay in the loop, writes every figure
and the animation (~40 s of CPU, most of it the GIF) and runs the plan on the simulated
pack. Three tests read what it wrote and printed (tests/test_cli_core.py, the figures and
the pack run; tests/test_cli_plan_claims.py, the dynamic-clearance claims;
tests/test_figure_contract.py, the figure contract): they share this one run instead of
running the demo three times. They carry ``@pytest.mark.xdist_group("demo")`` (``make test``
runs ``pytest -n 2 --dist loadgroup``) so that one worker runs it once for all three.

The run is the command as a user runs it (pack run and replay on), with the tests' generous
planning time limit (tests/planning_budgets.py: the plan must not depend on the machine's
speed). :attr:`DemoRun.folder` is shared: a test must not change it (copy it first).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
from pathlib import Path
from typing import Any

import pytest

from planning_budgets import GENEROUS_TIME_LIMIT_S


@dataclasses.dataclass(frozen=True)
class DemoRun:
    folder: Path
    """the --out folder (plan.json, program.json, motion.json, figures, journal.sqlite)"""
    out: str
    """what the command printed on stdout"""
    figures: dict[str, list[str]]
    """figure file name -> its figure-contract problems (tests/test_figure_contract.py),
    checked on the very figures the command wrote, as they were written"""
    scenario: Any
    """the scenario the demo planned (the demo's, with the generous time limit)"""


def run_demo(tmp_path_factory: pytest.TempPathFactory) -> DemoRun:
    import rtrkit.planning.scenario as scenario_module
    from rtrkit.cli import run
    from rtrkit.viz.plotting import capture_figures, pyplot
    from test_figure_contract import Captured

    demo_scenario = scenario_module.demo_scenario

    def generous(robot: str = "paper-prototype") -> Any:
        sc = demo_scenario(robot)
        return dataclasses.replace(
            sc, planner=sc.planner.model_copy(update={"time_limit_s": GENEROUS_TIME_LIMIT_S})
        )

    sc = generous()
    cap = Captured(sc)
    folder = tmp_path_factory.mktemp("demo") / "d"
    buf = io.StringIO()
    with (
        pytest.MonkeyPatch.context() as mp,
        capture_figures(cap),
        contextlib.redirect_stdout(buf),
    ):
        mp.setattr(scenario_module, "demo_scenario", generous)
        rc = run(["demo", "--out", str(folder)])
    pyplot().close("all")
    assert rc == 0, buf.getvalue()
    return DemoRun(folder=folder, out=buf.getvalue(), figures=cap.figures, scenario=sc)
