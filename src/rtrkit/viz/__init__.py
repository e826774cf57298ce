"""The viz layer: posture figures, trajectory figures and animations.

Two parts. Figures: posture and sequence figures (:mod:`~rtrkit.viz.plotting`), analysis
figures (``analysis_plots``, ``calibration_plots``, ``coupling_plots``,
``service_ball_plot``) and plan animations (:mod:`~rtrkit.viz.animation`), all matplotlib.
The browser viewer (:mod:`rtrkit.viz.viewer`, viser): its scene values, targets and
timeline, and the server that draws them.

May import: every layer below it (model, analysis, pack, planning, export); matplotlib,
imageio and viser lazily.
"""
