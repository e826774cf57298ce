"""The pack layer: the six-motor actuation pack and the programs it runs.

Motion-time laws, pulley layout, exact rail ordering and the compilation of plan steps into
motor programs (:mod:`~rtrkit.pack.program`).

May import: :mod:`rtrkit.model`. The planner (:mod:`rtrkit.planning`) builds on this layer,
because its cost is the pack's execution time; the pack reads plans as files and never
imports the planner (see docs/conventions.md, "Layers").
"""
