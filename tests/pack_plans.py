"""Helpers for the pack tests: built-in plans written to folders, a simulated pack, checks."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from rtrkit.cli._common import to_jsonable
from rtrkit.model.robot import load_robot
from rtrkit.model.state import RobotState


def _code_key(scenario: str) -> str:
    """Hash of everything a plan depends on: the scenario and the model, pack and planning
    sources (a plan cached under another version of the code is never reused)."""
    src = Path(__file__).resolve().parents[1] / "src" / "rtrkit"
    h = hashlib.sha256(scenario.encode())
    for sub in ("model", "pack", "planning"):
        for f in sorted((src / sub).glob("*.py")):
            h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()[:16]


def write_plan(scenario: str, folder: Path) -> Path:
    """Plan a built-in scenario (statics re-simulation on) into ``folder``; returns it.

    The plan is computed once per code version and copied from a cache in the temp folder
    (pytest-xdist workers would otherwise plan the same scenario each)."""
    cache = Path(tempfile.gettempdir()) / "rtrkit-test-plans" / _code_key(scenario)
    if not (cache / "program.json").is_file():
        from rtrkit.planning.planner import plan
        from rtrkit.planning.scenario import Scenario

        result = plan(Scenario.load(scenario), statics=True)
        assert result.feasible, result.reason
        assert result.program is not None
        tmp = Path(tempfile.mkdtemp(prefix="plan-", dir=cache.parent.parent))
        (tmp / "plan.json").write_text(json.dumps(to_jsonable(result.to_dict())), encoding="utf-8")
        (tmp / "program.json").write_text(
            json.dumps(to_jsonable(result.program.to_dict())), encoding="utf-8"
        )
        cache.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.replace(tmp, cache)  # atomic: a concurrent worker sees all or nothing
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)  # another worker got there first
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("plan.json", "program.json"):
        shutil.copyfile(cache / name, folder / name)
    return folder


def plan_start(folder: Path) -> tuple[Any, RobotState, dict[str, Any]]:
    data = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    rb = load_robot(data["scenario"]["robot_source"])
    return rb, RobotState.from_dict(rb, data["scenario"]["start"]), data


def resim_final_deg(plan: dict[str, Any]) -> np.ndarray:
    """The plan's statics re-simulation: predicted angles after the last step."""
    return np.asarray(plan["statics"]["steps"][-1]["theta_deg"], dtype=float)


def op_counts(op_log: list[dict[str, Any]]) -> tuple[dict[int, int], dict[int, int]]:
    """(op id -> times started, op id -> times completed) from a simulator's op log."""
    starts: dict[int, int] = {}
    dones: dict[int, int] = {}
    for r in op_log:
        if r["op"] == 0:
            continue
        if r["event"] == "start":
            starts[r["op"]] = starts.get(r["op"], 0) + 1
        elif r["event"] == "done":
            dones[r["op"]] = dones.get(r["op"], 0) + 1
    return starts, dones


def run_plan_on_simulated_pack(
    plan: Any, folder: Path, speed: float = 50.0
) -> tuple[int, dict[str, Any], np.ndarray, list[dict[str, Any]]]:
    """Write ``plan`` (a :class:`rtrkit.planning.results.Plan`) to ``folder`` and run it with
    ``rtr run --json`` on a simulated pack through a real pty (stopped in a ``finally``).
    Returns (exit code, program as written, the robot's true final angles (deg), the
    simulator's operation log); ``rtr run``'s JSON goes to standard output."""
    from rtrkit.cli import run as cli
    from rtrkit.pack.sim import PackSimulator

    prog = to_jsonable(plan.program.to_dict())
    (folder / "plan.json").write_text(json.dumps(to_jsonable(plan.to_dict())), encoding="utf-8")
    (folder / "program.json").write_text(json.dumps(prog), encoding="utf-8")
    sim = PackSimulator(plan.scenario.robot, start_state=plan.scenario.start, speed=speed).start()
    try:
        code = cli(
            [
                "run",
                str(folder),
                "--accept-unverified",
                "--port",
                sim.device,
                "--journal",
                str(folder / "j.sqlite"),
                "--json",
            ]
        )
        return code, prog, np.asarray(sim.world.theta_deg), list(sim.op_log)
    finally:
        sim.stop()
