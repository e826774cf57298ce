"""Physically plausible ranges for every number a user gives (issue 21): one table.

Robot files, scenario files, measurement files and command-line values are checked
against these ranges, so that a value in the wrong unit (millimetres where metres belong,
radians where degrees belong, grams where kilograms belong) is refused with a hint instead
of giving a silently absurd answer. The robots this toolkit models (the paper's prototype
and its relatives) are slender robots a few centimetres to about half a metre long, with
links of millimetres to centimetres and tendon holes of a few millimetres.

:data:`RANGES` is the table (``docs/ranges.md`` is generated from it by
``docs/gen_ranges.py``). A robot file may widen (or narrow) ranges in an explicit section::

    plausible:                     # only for a robot that really is larger than usual
      link_length_m: [0.0001, 1.0]
      robot_length_m: [0.0, 10.0]

:func:`check` returns ``None`` for a plausible value, or a message naming the field, the
value, the valid range and, where the value fits the range in another unit, that unit
("d1 = 7 m: lengths are metres; valid range is [0.0001, 0.2] m; did you mean 7 mm = 0.007?").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ["RANGES", "Range", "check", "merged", "problem", "wrong_unit_hint"]


@dataclass(frozen=True)
class Range:
    """A closed range ``[lo, hi]`` of one quantity (``symmetric``: ``|value| <= hi``)."""

    key: str
    quantity: str  # "length", "angle", "force", "tension", "stiffness", "mass", "time", ...
    unit: str
    lo: float
    hi: float
    applies_to: str
    reason: str
    symmetric: bool = False

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.symmetric:
            return abs(value) <= self.hi
        return self.lo <= value <= self.hi

    def text(self) -> str:
        if self.symmetric:
            return f"±{self.hi:g} {self.unit}"
        return f"[{self.lo:g}, {self.hi:g}] {self.unit}"


# (unit the user probably meant, factor from that unit to the range's unit, suffix form)
_ALTERNATIVES: dict[str, tuple[tuple[str, float], ...]] = {
    "m": (("mm", 1e-3), ("cm", 1e-2)),
    "deg": (("rad", 180.0 / math.pi),),
    "kg": (("g", 1e-3),),
    "N": (("mN", 1e-3),),
    "N·m/rad": (("N·mm/rad", 1e-3),),
    "s": (("ms", 1e-3),),
}

_UNIT_WORD = {
    "length": "lengths are metres",
    "position": "positions are metres",
    "angle": "angles are degrees",
    "mass": "masses are kilograms",
    "tension": "tensions are newtons",
    "force": "forces are newtons",
    "stiffness": "stiffnesses are N·m/rad",
    "time": "times are seconds",
    "damping": "damping is N·m·s/rad",
    "inertia": "inertias are kg·m²",
}


def _r(*args: object, **kw: object) -> Range:
    return Range(*args, **kw)  # type: ignore[arg-type]


#: The table: one row per quantity, with the reasoning.
RANGES: dict[str, Range] = {
    r.key: r
    for r in (
        _r(
            "link_length_m",
            "length",
            "m",
            1e-4,
            0.2,
            "geometry d1, d3",
            "the paper's links are 5 + 5 mm; below 0.1 mm no hole plane fits, above 20 cm a "
            "link is a rigid arm, not a segment of a slender robot",
        ),
        _r(
            "hole_radius_m",
            "length",
            "m",
            1e-4,
            0.05,
            "geometry r, tendon_sets radius",
            "tendon holes sit a few mm off the axis (4 mm in the paper); 5 cm would be a "
            "robot 10 cm across",
        ),
        _r(
            "tip_offset_m",
            "length",
            "m",
            0.0,
            0.5,
            "geometry tip_offset",
            "a tip point a few mm to cm above the last link; half a metre is a tool longer "
            "than the robot",
        ),
        _r(
            "robot_length_m",
            "length",
            "m",
            0.0,
            2.0,
            "total length (base hole plane to tip)",
            "robots of this kind are a few cm to about 0.5 m long; 2 m leaves a factor of 4",
        ),
        _r(
            "position_m",
            "position",
            "m",
            0.0,
            2.0,
            "scenario coordinates (obstacle centres, vertices, tip goals), marker "
            "coordinates and offsets, --target, pulley positions",
            "everything the robot touches or a tracker sees lies within reach of a robot well "
            "under 2 m long",
            True,
        ),
        _r(
            "obstacle_size_m",
            "length",
            "m",
            0.0,
            2.0,
            "scenario obstacle radii and box sizes",
            "an obstacle near the robot; larger than 2 m is a wall, give it as a box near the robot",
        ),
        _r(
            "link_radius_m",
            "length",
            "m",
            0.0,
            0.05,
            "scenario link_radius (capsule radius of the links)",
            "the links are a few mm thick (2 mm default); 5 cm would be a robot 10 cm across",
        ),
        _r(
            "tolerance_m",
            "length",
            "m",
            0.0,
            0.1,
            "scenario position_tolerance",
            "a tip goal within mm; 10 cm is a tenth of the largest plausible robot",
        ),
        _r(
            "displacement_m",
            "length",
            "m",
            0.0,
            0.2,
            "--pull, pack bend (tendon displacement)",
            "a tendon moves at most the robot's length times the bend; the robot-specific bound "
            "N·L is checked where the robot is known",
            True,
        ),
        _r(
            "limit_deg",
            "angle",
            "deg",
            2.0,
            90.0,
            "joints limit_deg",
            "a lockable joint bends tens of degrees (±54° in the paper), at most 90°; every "
            "value below 2° (π/2 = 1.571 in particular) is a limit given in radians",
        ),
        _r(
            "joint_angle_deg",
            "angle",
            "deg",
            0.0,
            90.0,
            "lock angles, start/goal theta_deg, --lock, --angle, encoder angles",
            "no joint bends beyond 90° (the robot's own limits are checked too)",
            True,
        ),
        _r(
            "tension_n",
            "tension",
            "N",
            0.0,
            50.0,
            "--tension, start tension_n, experiments tension_n",
            "the paper pulls with about 1 N; a thin tendon (Dyneema, steel wire) of such a "
            "robot breaks at tens of N",
        ),
        _r(
            "force_n",
            "force",
            "N",
            0.0,
            50.0,
            "--tip-force (each component)",
            "the paper's tip loads are grams-force (0.02 N); 50 N lifts 5 kg off a tip of a few cm",
            True,
        ),
        _r(
            "k_free_nm_per_rad",
            "stiffness",
            "N·m/rad",
            1e-5,
            100.0,
            "joints k_free",
            "the paper's free joints are 0.01 N·m/rad (an elastic backbone of mm); 100 "
            "N·m/rad would not bend under any plausible tension",
        ),
        _r(
            "k_lock_nm_per_rad",
            "stiffness",
            "N·m/rad",
            1e-3,
            1e6,
            "joints k_lock, --k-lock",
            "a lock is a stiff spring, orders of magnitude above k_free; beyond 1e6 give null "
            "(a rigid lock)",
        ),
        _r(
            "link_mass_kg",
            "mass",
            "kg",
            1e-7,
            0.2,
            "dynamics link_mass, --link-mass",
            "a link of a few mm to cm weighs grams (1 g default); 200 g per link is already a "
            "robot of kilograms (and link_mass: 1 meant in grams is caught)",
        ),
        _r(
            "payload_kg",
            "mass",
            "kg",
            0.0,
            5.0,
            "experiments payload mass_kg, --payload",
            "the paper hangs grams; 5 kg would pull any such robot straight",
        ),
        _r(
            "pack_length_m",
            "length",
            "m",
            0.0,
            0.1,
            "actuation drum_radius, pulley_pitch, pulley_radius, trigger_travel, slack_travel",
            "the pack's drums, pulleys and trigger travels are mm to cm (6 mm drums, 12 mm "
            "pulley pitch); 10 cm would be a pack of a different machine",
        ),
        _r(
            "pack_time_s",
            "time",
            "s",
            0.0,
            5.0,
            "actuation switching engage_s, microswitch_s, settle_s",
            "a gear meshes and a switch closes within tens of ms (0.1 s, 0.01 s, 0.05 s); "
            "seconds per operation would make every plan minutes long",
        ),
        _r(
            "time_s",
            "time",
            "s",
            0.0,
            3600.0,
            "planner time_limit_s, improve_time_s",
            "a plan within minutes; an hour is the planner's ceiling",
        ),
    )
}


def merged(overrides: Mapping[str, tuple[float, float] | list[float]] | None) -> dict[str, Range]:
    """The table with a robot file's ``plausible:`` overrides applied (``[lo, hi]`` each)."""
    if not overrides:
        return RANGES
    out = dict(RANGES)
    for key, (lo, hi) in overrides.items():
        base = RANGES[key]
        out[key] = Range(
            base.key,
            base.quantity,
            base.unit,
            float(lo),
            float(hi),
            base.applies_to,
            "widened by the robot file's plausible section",
            base.symmetric,
        )
    return out


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def wrong_unit_hint(rng: Range, value: float) -> str:
    """ "; did you mean 7 mm = 0.007?" where ``value`` in another unit fits ``rng``."""
    if not math.isfinite(value) or value == 0.0:
        return ""
    for unit, factor in _ALTERNATIVES.get(rng.unit, ()):
        converted = value * factor
        if rng.contains(converted):
            if rng.quantity in ("length", "position") and unit in ("mm", "cm"):
                return f"; did you mean {_fmt(value)} {unit} = {_fmt(converted)}?"
            return f"; did you mean {_fmt(value)} {unit} = {_fmt(converted)} {rng.unit}?"
    return ""


def problem(
    field: str,
    value: float,
    key: str,
    ranges: Mapping[str, Range] | None = None,
    *,
    unit_note: bool = True,
) -> str | None:
    """``None`` if ``value`` lies in the range ``key``; else the message."""
    rng = (ranges or RANGES)[key]
    if rng.contains(value):
        return None
    word = _UNIT_WORD.get(rng.quantity, "")
    note = f"{word}; " if (word and unit_note) else ""
    return (
        f"{field} = {_fmt(value)} {rng.unit}: {note}valid range is {rng.text()}"
        f"{wrong_unit_hint(rng, value)}"
    )


def check(
    field: str, value: float, key: str, ranges: Mapping[str, Range] | None = None
) -> str | None:
    """Alias of :func:`problem` (the message, or ``None`` when plausible)."""
    return problem(field, value, key, ranges)
