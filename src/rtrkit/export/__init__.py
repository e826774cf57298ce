"""The export layer: robot descriptions for other tools.

MJCF (MuJoCo) and URDF export and the MuJoCo equilibrium helper (:mod:`~rtrkit.export.mjcf`).

May import: :mod:`rtrkit.model` (MuJoCo lazily).
"""

from __future__ import annotations

from rtrkit.export.mjcf import AXIS_VEC, mujoco_equilibrium, to_mjcf, to_urdf

__all__ = ["AXIS_VEC", "mujoco_equilibrium", "to_mjcf", "to_urdf"]
