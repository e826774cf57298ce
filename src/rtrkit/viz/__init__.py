"""The viz layer: posture figures, trajectory figures and animations.

Posture and sequence figures (:mod:`~rtrkit.viz.plotting`) and plan animations
(:mod:`~rtrkit.viz.animation`).

May import: every layer below it (model, analysis, pack, planning, export); matplotlib and
imageio lazily.
"""
