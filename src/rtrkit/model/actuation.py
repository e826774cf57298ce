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

    drum_radius: float = Field(
        default=0.006, gt=0, le=1.0, description="radius of the tendon drums. Unit: m."
    )
    max_speed_rad_s: float = Field(
        default=6.0, gt=0, le=1e4, description="top speed of a bending motor. Unit: rad/s."
    )
    accel_rad_s2: float = Field(
        default=40.0, gt=0, le=1e6, description="acceleration of a bending motor. Unit: rad/s²."
    )


class RailSpec(_Spec):
    """The belt-driven rail and its carriage."""

    pulley_pitch: float = Field(
        default=0.012, gt=0, le=1.0, description="distance between neighbouring pulleys. Unit: m."
    )
    max_speed_m_s: float = Field(
        default=0.08, gt=0, le=100.0, description="top speed of the carriage. Unit: m/s."
    )
    accel_m_s2: float = Field(
        default=0.8, gt=0, le=1e4, description="acceleration of the carriage. Unit: m/s²."
    )
    layout: Literal["paired", "grouped"] = Field(
        default="paired",
        description="paired: J1-lock, J1-unlock, J2-lock, ...; grouped: every lock pulley, "
        "then every unlock pulley",
    )
    home_pulley: int = Field(
        default=1,
        ge=1,
        description="1-based pulley the carriage starts at. Range: 1..2N (2 pulleys a joint).",
    )


class WindingSpec(_Spec):
    """The winding motor on the carriage and the trigger tendons it winds."""

    pulley_radius: float = Field(
        default=0.004, gt=0, le=1.0, description="radius of the winding pulleys. Unit: m."
    )
    max_speed_rad_s: float = Field(
        default=12.0, gt=0, le=1e4, description="top speed of the winding motor. Unit: rad/s."
    )
    accel_rad_s2: float = Field(
        default=150.0,
        gt=0,
        le=1e6,
        description="acceleration of the winding motor. Unit: rad/s².",
    )
    trigger_travel: float = Field(
        default=0.002,
        gt=0,
        le=1.0,
        description="trigger tendon wound until the microswitch closes. Unit: m.",
    )
    slack_travel: float = Field(
        default=0.0015, ge=0, le=1.0, description="tendon paid out after it closes. Unit: m."
    )


class SwitchingSpec(_Spec):
    """Fixed times of one lock/unlock operation."""

    engage_s: float = Field(
        default=0.1, ge=0, le=60, description="gear meshing with the pulley. Unit: s."
    )
    microswitch_s: float = Field(
        default=0.01, ge=0, le=60, description="microswitch latency. Unit: s."
    )
    settle_s: float = Field(
        default=0.05, ge=0, le=60, description="settling after slackening. Unit: s."
    )


class ActuationSpec(_Spec):
    """Parameters of the six-motor actuation pack (robot file section ``actuation:``)."""

    bending: BendingSpec = Field(
        default=BendingSpec(), description="the four bending motors (one per tendon)"
    )
    rail: RailSpec = Field(default=RailSpec(), description="the rail and its carriage")
    winding: WindingSpec = Field(
        default=WindingSpec(), description="the winding motor on the carriage"
    )
    switching: SwitchingSpec = Field(
        default=SwitchingSpec(), description="fixed times of one lock or unlock operation"
    )
