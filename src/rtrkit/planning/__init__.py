"""The planning layer: scenarios, collisions and plans over unlock-bend-lock steps.

Scenario files (:mod:`~rtrkit.planning.scenario`), the collision model
(:mod:`~rtrkit.planning.collision`), the planner (:mod:`~rtrkit.planning.planner`) and the
statics re-simulation of a plan (:mod:`~rtrkit.planning.resimulate`).

May import: :mod:`rtrkit.model`, :mod:`rtrkit.pack` (the pack's timing is the planner's cost).

``from rtrkit.planning import plan, Plan`` gives the planner's entry points; everything else
lives in its own module.
"""

from __future__ import annotations

from rtrkit.planning.planner import Plan, PlanStep, plan, replay

__all__ = ["Plan", "PlanStep", "plan", "replay"]
