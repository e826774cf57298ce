"""The sim layer: plans in motion (MuJoCo replay, its video) and what the dynamics add.

:mod:`~rtrkit.sim.replay` turns a plan's motor program into the phases that the MuJoCo
engine of :mod:`rtrkit.export.sim` runs, and measures every step (settled posture against
the statics, snaps, settling, dynamic clearance); :mod:`~rtrkit.sim.video` renders it;
:mod:`~rtrkit.sim.certified` plans with the replay in the loop (steps the replay rejects
are forbidden and the planner plans again).

May import: :mod:`rtrkit.model`, :mod:`rtrkit.pack`, :mod:`rtrkit.planning` (plans, the
collision model, the statics re-simulation) and :mod:`rtrkit.export` (the MuJoCo engine);
third party: MuJoCo (lazily, through the engine), imageio and PIL for videos.
"""
