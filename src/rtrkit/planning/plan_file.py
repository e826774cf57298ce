"""Plan folders: what ``rtr plan`` / ``rtr demo`` write so that a plan can be loaded again.

A plan folder holds ``plan.json`` (the plan, :meth:`rtrkit.planning.plan.Plan.to_dict`)
and, written beside it by :func:`save_inputs`, ``scenario.yaml`` (the scenario's own
spec) and ``robot.yaml`` (the robot file the scenario refers to, so the folder stands on
its own). :func:`load_plan` reads the scenario back and re-executes the steps of
``plan.json`` (their unlock sets, joints and commanded group angles) with the planner's
:func:`~rtrkit.planning.planner.replay` — the ideal states, the motor program and the
certificates are recomputed, not trusted — and checks that the postures agree with the
file (to ``1e-6`` degrees: the file stores degrees in decimal).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rtrkit.model.errors import ScenarioError
from rtrkit.planning.results import GROUP_NAMES, Plan
from rtrkit.planning.scenario import Scenario

SCENARIO_FILE = "scenario.yaml"
ROBOT_FILE = "robot.yaml"
PLAN_FILE = "plan.json"
MATCH_TOL_DEG = 1e-6


def save_inputs(plan: Plan, folder: Path) -> dict[str, str]:
    """Write ``scenario.yaml`` and ``robot.yaml`` into ``folder``; returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    sc = plan.scenario
    spec = sc.spec.model_dump(mode="json", exclude_defaults=False)
    spec["robot"] = ROBOT_FILE
    (folder / ROBOT_FILE).write_text(sc.robot.to_yaml(), encoding="utf-8")
    (folder / SCENARIO_FILE).write_text(
        yaml.safe_dump(spec, sort_keys=False, default_flow_style=None), encoding="utf-8"
    )
    return {"scenario": str(folder / SCENARIO_FILE), "robot": str(folder / ROBOT_FILE)}


def load_plan(path: str | Path) -> Plan:
    """The plan of a plan folder (or of its ``plan.json``), re-executed and checked."""
    from rtrkit.planning.planner import replay

    p = Path(path)
    folder = p if p.is_dir() else p.parent
    plan_path = folder / PLAN_FILE if p.is_dir() else p
    scen_path = folder / SCENARIO_FILE
    for f in (plan_path, scen_path):
        if not f.exists():
            raise ScenarioError(
                f"missing {f.name}; a plan folder is what `rtr plan --out DIR` or `rtr demo` writes",
                source=str(folder),
            )
    try:
        data = json.loads(plan_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"cannot read the plan: {exc}", source=str(plan_path)) from None
    if not isinstance(data, dict) or "steps" not in data or "feasible" not in data:
        raise ScenarioError("not a plan file (no 'steps' / 'feasible')", source=str(plan_path))
    if not data["feasible"]:
        raise ScenarioError(
            f"the plan is not feasible: {data.get('reason')}", source=str(plan_path)
        )
    sc = Scenario.load(scen_path)
    actions: list[tuple[tuple[int, ...], tuple[int, ...], dict[int, float]]] = []
    try:
        for s in data["steps"]:
            angles = {
                GROUP_NAMES.index(g): math.radians(float(v))
                for g, v in s["commanded_angle_deg"].items()
            }
            actions.append(
                (
                    tuple(int(j) - 1 for j in s["unlock"]),
                    tuple(int(j) - 1 for j in s["lock"]),
                    angles,
                )
            )
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(f"malformed step in the plan: {exc}", source=str(plan_path)) from None
    steps, program = replay(sc, actions)
    for i, (st, s) in enumerate(zip(steps, data["steps"], strict=True), start=1):
        dev = np.abs(st.after.theta_deg - np.asarray(s["theta_deg"], dtype=float)).max()
        if dev > MATCH_TOL_DEG:
            raise ScenarioError(
                f"step {i} re-executed gives postures {dev:.3g}° from plan.json; the plan does "
                f"not belong to {SCENARIO_FILE} (re-plan it)",
                source=str(plan_path),
            )
    settings: dict[str, Any] = data.get("planner") or {}
    return Plan(
        sc,
        True,
        None,
        tuple(steps),
        program,
        float(data.get("planning_time_s", 0.0)),
        int(data.get("expansions", 0)),
        settings,
        notes=(f"loaded from {plan_path}",),
    )
