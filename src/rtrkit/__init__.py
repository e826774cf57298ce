"""rtrkit: a toolkit for reconfigurable tendon-driven robots (RTRs) with lockable joints.

Conventions: ``docs/conventions.md`` and the project's MODEL.md.
"""

from __future__ import annotations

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
    "load_robot",
]
