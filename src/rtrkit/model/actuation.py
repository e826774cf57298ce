"""The actuation pack's parameters: the robot file's ``actuation:`` section (value types).

What the parameters mean, the motion-time laws and the compilation of plans into motor
programs are in :mod:`rtrkit.pack.program`; this module holds only the frozen specs, so
that a robot file (:mod:`rtrkit.model.robot`) can carry them without importing the pack.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from rtrkit.model.spec import FrozenSpec as _Spec


class BendingSpec(_Spec):
    """The four bending motors (one per tendon)."""

    drum_radius: float = Field(default=0.006, gt=0, le=1.0, description="m")
    max_speed_rad_s: float = Field(default=6.0, gt=0, le=1e4)
    accel_rad_s2: float = Field(default=40.0, gt=0, le=1e6)


class RailSpec(_Spec):
    """The belt-driven rail and its carriage."""

    pulley_pitch: float = Field(default=0.012, gt=0, le=1.0, description="m between pulleys")
    max_speed_m_s: float = Field(default=0.08, gt=0, le=100.0)
    accel_m_s2: float = Field(default=0.8, gt=0, le=1e4)
    layout: Literal["paired", "grouped"] = "paired"
    home_pulley: int = Field(default=1, ge=1, description="1-based pulley the carriage starts at")


class WindingSpec(_Spec):
    """The winding motor on the carriage and the trigger tendons it winds."""

    pulley_radius: float = Field(default=0.004, gt=0, le=1.0, description="m")
    max_speed_rad_s: float = Field(default=12.0, gt=0, le=1e4)
    accel_rad_s2: float = Field(default=150.0, gt=0, le=1e6)
    trigger_travel: float = Field(
        default=0.002, gt=0, le=1.0, description="m wound until the microswitch closes"
    )
    slack_travel: float = Field(
        default=0.0015, ge=0, le=1.0, description="m paid out after it closes"
    )


class SwitchingSpec(_Spec):
    """Fixed times of one lock/unlock operation."""

    engage_s: float = Field(default=0.1, ge=0, le=60, description="gear meshing with the pulley")
    microswitch_s: float = Field(default=0.01, ge=0, le=60, description="switch latency")
    settle_s: float = Field(default=0.05, ge=0, le=60, description="after slackening")


class ActuationSpec(_Spec):
    """Parameters of the six-motor actuation pack (robot file section ``actuation:``)."""

    bending: BendingSpec = BendingSpec()
    rail: RailSpec = RailSpec()
    winding: WindingSpec = WindingSpec()
    switching: SwitchingSpec = SwitchingSpec()
