"""The viz layer: posture figures, trajectory figures and animations.

Posture and sequence figures (:mod:`~rtrkit.viz.plotting`), plan animations
(:mod:`~rtrkit.viz.animation`), and the browser viewer (:mod:`~rtrkit.viz.viewer`, viser;
its scene nodes, statics controls, plan timeline controls and workspace layer in
``viewer_draw``, ``viewer_statics``, ``viewer_plan``, ``viewer_workspace``) with its
scene values (:mod:`~rtrkit.viz.scene`), plan timeline (:mod:`~rtrkit.viz.timeline`) and
targets (:mod:`~rtrkit.viz.view_target`).

May import: every layer below it (model, analysis, pack, planning, export); matplotlib,
imageio and viser lazily.
"""
