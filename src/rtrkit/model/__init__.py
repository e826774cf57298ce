"""The model layer: what an RTR is and how it moves and balances.

Robot files and presets (:mod:`~rtrkit.model.robot`, :mod:`~rtrkit.model.spec`), the pack's
parameters as a value type (:mod:`~rtrkit.model.actuation`), tendon geometry
(:mod:`~rtrkit.model.tendons`), kinematics (:mod:`~rtrkit.model.kinematics`), robot state
(:mod:`~rtrkit.model.state`), the ideal lock-aware step (:mod:`~rtrkit.model.ideal`), statics
(:mod:`~rtrkit.model.statics` and its compiled kernel), tip stiffness
(:mod:`~rtrkit.model.stiffness`) and the exception family (:mod:`~rtrkit.model.errors`).

May import: numpy, scipy, pydantic, PyYAML (and numba, lazily, for the compiled kernels);
nothing else of rtrkit. Every other layer builds on this one.
"""
