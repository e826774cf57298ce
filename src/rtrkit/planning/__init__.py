"""The planning layer: scenarios, collisions and plans over unlock-bend-lock steps.

Scenario files (:mod:`~rtrkit.planning.scenario`), the collision model
(:mod:`~rtrkit.planning.collision`), the planner (:mod:`~rtrkit.planning.planner`) and the
statics re-simulation of a plan (:mod:`~rtrkit.planning.resimulate`).

May import: :mod:`rtrkit.model`, :mod:`rtrkit.pack` (the pack's timing is the planner's cost).

``from rtrkit.planning import plan, Plan`` keeps working as before the layout by layer;
other names of the former module ``rtrkit.planning`` are reached through it with a
``DeprecationWarning`` naming their new module.
"""

from __future__ import annotations

from typing import Any

from rtrkit._deprecated import moved_attribute
from rtrkit.planning.planner import Plan, PlanStep, plan, replay

__all__ = ["Plan", "PlanStep", "plan", "replay"]


def __getattr__(name: str) -> Any:
    return moved_attribute(__name__, name, "rtrkit.planning.planner")
