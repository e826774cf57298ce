"""rtrkit: a toolkit for reconfigurable tendon-driven robots (RTRs) with lockable joints.

The package is organised by layer: :mod:`rtrkit.model` (robot, tendons, kinematics, statics),
:mod:`rtrkit.analysis`, :mod:`rtrkit.pack`, :mod:`rtrkit.export`, :mod:`rtrkit.planning`,
:mod:`rtrkit.sim`, :mod:`rtrkit.viz` and :mod:`rtrkit.cli`. The root re-exports what most
scripts need: :class:`Robot`, :class:`RobotState`, the error family, and the two model modules
users call most, ``rtrkit.ideal`` (:mod:`rtrkit.model.ideal`) and ``rtrkit.statics``
(:mod:`rtrkit.model.statics`), imported on first use. Frames, signs and tendon numbering:
``docs/model.md``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from rtrkit.model.errors import (
    CommandError,
    ConvergenceError,
    DomainError,
    JointLimitError,
    RobotFileError,
    RtrError,
)
from rtrkit.model.robot import PRESETS, Robot, load_robot
from rtrkit.model.state import RobotState

__version__ = "0.1.0"

#: Model modules reachable from the root (``from rtrkit import ideal, statics``), loaded lazily.
_MODULES = {"ideal": "rtrkit.model.ideal", "statics": "rtrkit.model.statics"}

__all__ = [
    "PRESETS",
    "CommandError",
    "ConvergenceError",
    "DomainError",
    "JointLimitError",
    "Robot",
    "RobotFileError",
    "RobotState",
    "RtrError",
    "__version__",
    "ideal",
    "load_robot",
    "statics",
]


def __getattr__(name: str) -> ModuleType:
    if name in _MODULES:
        module = importlib.import_module(_MODULES[name])
        globals()[name] = module
        return module
    raise AttributeError(f"module 'rtrkit' has no attribute {name!r}")
