"""The export layer: robot descriptions for other tools.

MJCF (MuJoCo) and URDF export and the MuJoCo equilibrium helper (:mod:`~rtrkit.export.mjcf`).

May import: :mod:`rtrkit.model` (MuJoCo lazily). ``from rtrkit.export import to_mjcf`` works
as before the layout by layer.
"""

from __future__ import annotations

from typing import Any

from rtrkit._deprecated import moved_attribute
from rtrkit.export.mjcf import AXIS_VEC, mujoco_equilibrium, to_mjcf, to_urdf

__all__ = ["AXIS_VEC", "mujoco_equilibrium", "to_mjcf", "to_urdf"]


def __getattr__(name: str) -> Any:
    return moved_attribute(__name__, name, "rtrkit.export.mjcf")
