"""One exception family for rtrkit.

Every error a user can cause derives from :class:`RtrError`. Messages name the
field, the value and the valid range, so the command line can print them as a
single line (exit status 2) without a traceback.
"""

from __future__ import annotations

from typing import Any


class RtrError(Exception):
    """Base class of every rtrkit error."""


class RobotFileError(RtrError):
    """A robot or scenario description is malformed or physically impossible.

    ``source`` is the file (or preset name) it came from, ``field`` the dotted
    path of the offending key.
    """

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        self.detail = message
        where = ""
        if source:
            where += f"{source}: "
        if field:
            where += f"{field}: "
        super().__init__(where + message)


class UnknownPresetError(RobotFileError):
    """A name is neither a built-in preset nor an existing file."""


class DomainError(RtrError):
    """An inverse is asked for outside its domain (e.g. ``asin`` argument beyond ±1)."""


class JointLimitError(RtrError):
    """A commanded or solved joint angle lies beyond the joint's mechanical limit.

    Carries the 1-based joint numbers and the angles (degrees) that were needed.
    """

    def __init__(
        self, message: str, *, joints: list[int], theta_deg: list[float], limit_deg: list[float]
    ):
        self.joints = joints
        self.theta_deg = theta_deg
        self.limit_deg = limit_deg
        super().__init__(message)


class CommandError(RtrError):
    """A command (lock, pull, angle, unlock set) is inconsistent with the robot or its state."""


class ConvergenceError(RtrError):
    """A solver did not converge. Carries the residual and the best iterate."""

    def __init__(self, message: str, *, residual: float, best: Any = None, iterations: int = 0):
        self.residual = residual
        self.best = best
        self.iterations = iterations
        super().__init__(f"{message} (residual {residual:.3g} after {iterations} iterations)")


class ScenarioError(RobotFileError):
    """A scenario description is malformed."""


class PlanningError(RtrError):
    """No plan exists within the planner's limits; ``reason`` says why."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


class HardwareError(RtrError):
    """A device stopped answering or answered nonsense."""


class PackError(HardwareError):
    """The actuation pack (real or simulated) refused a command, reported a fault, or a
    program cannot run on it (another robot's program, a pack of another geometry)."""


class ProtocolError(PackError):
    """A frame of the pack protocol is malformed, fails its CRC, or answers out of turn."""


class LinkLostError(PackError):
    """The pack stopped answering: no valid acknowledgement after every retransmission."""


class PackFault(PackError):
    """The pack reported a fault (``code``, e.g. ``NOSWITCH``) during operation ``op``."""

    def __init__(
        self, message: str, *, code: str, op: int = 0, fields: dict[str, str] | None = None
    ):
        self.code = code
        self.op = op
        self.fields = dict(fields or {})
        super().__init__(message)
