"""Robot description: validated robot files, presets and derived quantities.

A robot file is YAML with this shape (see ``docs/model.md`` for the
frames, signs and units)::

    name: planar-7
    joints:
      axes: [x, x, x, x, x, x, x]   # or "alternate" / "planar" with count: 7
      limit_deg: 54                 # scalar or one per joint
      k_free: 0.01                  # N·m/rad, scalar or per joint
      k_lock: null                  # null = rigid lock; number = stiff spring (N·m/rad)
    geometry: {d1: 0.005, d3: 0.005, r: 0.004, tip_offset: 0.01}   # metres
    friction: {mu: 0.0}
    segments: null                  # null = RTR; [3, 3] = a 2-segment TDR
    tendon_sets: null               # optional with segments: each segment's own tendons
                                    # [{pairs: planar|spatial, radius: 0.004, offset_deg: 0}]
    actuation: {rail: {pulley_pitch: 0.012}}   # optional: pack parameters (rtrkit.pack.program)
    dynamics: {link_mass: 0.001, joint_damping: 1.0e-4}   # optional: for the MuJoCo replay

:class:`Robot` is a frozen pydantic model. What the file says is kept as it was
written (so a round trip through YAML is exact); normalised per-joint arrays are
derived properties (``axis_index``, ``limit_rad``, ``k_free_per_joint`` ...).

``tendon_sets`` (issue 15, docs/coupling.md) turns a ``segments`` TDR into a TDR whose
segment s is driven by its own tendons: ``pairs: planar`` (tendons t1, t2 of docs/model.md#holes'
table, antagonistic about x) or ``pairs: spatial`` (t1..t4), at hole ``radius`` (m), the
set rotated by ``offset_deg`` about z (0 = the hole positions of docs/model.md#holes). Segment s's
tendons are named ``s<s>.t<k>`` (e.g. ``s2.t1``: segment 2's tendon from the t1 position,
rotated by its offset); they terminate at the hole plane of the last link of segment s and
pass through the holes of every proximal link. With ``tendon_sets`` the joints are
independent springs (no shared-angle constraint in the statics:
:mod:`rtrkit.model.routed_statics`); the workspace keeps one angle per segment (the ideal,
frictionless and unloaded, case, where the joints of a segment come out equal).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, Field, ValidationError, model_validator

from rtrkit.model.actuation import ActuationSpec
from rtrkit.model.errors import RobotFileError, UnknownPresetError
from rtrkit.model.plausible import RANGES, Range, merged, problem
from rtrkit.model.spec import FrozenSpec as _Spec
from rtrkit.model.spec import safe_load_yaml

AxisName = Literal["x", "y"]
AXIS_INDEX = {"x": 0, "y": 1}
TENDON_NAMES = ("t1", "t2", "t3", "t4")
MAX_JOINTS = 200


def _plausible(key: str) -> str:
    """A field description's range, read from the plausible table (so they cannot drift)."""
    r = RANGES[key]
    return r.text().removesuffix(" " + r.unit)


class JointsSpec(_Spec):
    """Joint axes, limits and stiffness. Scalars apply to every joint."""

    axes: list[AxisName] | Literal["alternate", "planar"] = Field(
        description="one axis per joint (x or y, in the frame of the link below), "
        "or the shorthand 'alternate' (x, y, x, ...) / 'planar' (all x) with count. "
        "Range: a list of 1..200 axes, or a shorthand."
    )
    count: int | None = Field(
        default=None,
        ge=1,
        le=MAX_JOINTS,
        description="number of joints N; needed with a shorthand axes, and with a list it "
        "must equal the list's length",
    )
    limit_deg: float | list[float] = Field(
        default=54.0,
        description="joint limit: joint i moves in [-limit, +limit]; one number for every "
        "joint, or a list of N numbers (one per joint); plausible range limit_deg. "
        f"Unit: deg. Range: each in {_plausible('limit_deg')}.",
    )
    k_free: float | list[float] = Field(
        default=0.01,
        description="stiffness of an unlocked joint; one number for every joint, or a list "
        "of N numbers; plausible range k_free_nm_per_rad. Unit: N·m/rad. "
        f"Range: each in {_plausible('k_free_nm_per_rad')}.",
    )
    k_lock: float | list[float] | None = Field(
        default=None,
        description="stiffness of a locked joint; null = a rigid lock; one number for every "
        "joint, or a list of N numbers; plausible range k_lock_nm_per_rad. Unit: N·m/rad. "
        f"Range: each in {_plausible('k_lock_nm_per_rad')}, or null.",
    )

    @model_validator(mode="after")
    def _check(self) -> JointsSpec:
        if isinstance(self.axes, str):
            if self.count is None:
                raise ValueError(
                    f"axes {self.axes!r} needs 'count' (number of joints, 1..{MAX_JOINTS})"
                )
            n = self.count
        else:
            n = len(self.axes)
            if n == 0:
                raise ValueError("axes is empty; give at least one joint")
            if n > MAX_JOINTS:
                raise ValueError(f"{n} joints given; at most {MAX_JOINTS}")
            if self.count is not None and self.count != n:
                raise ValueError(f"count {self.count} disagrees with the {n} axes listed")
        for name in ("limit_deg", "k_free", "k_lock"):
            value = getattr(self, name)
            if isinstance(value, list) and len(value) != n:
                raise ValueError(f"{name} lists {len(value)} values but the robot has {n} joints")
        for i, lim in enumerate(_as_list(self.limit_deg, n)):
            if not (0.0 < lim <= 90.0) or not math.isfinite(lim):
                raise ValueError(
                    f"limit_deg of joint {i + 1} is {lim}; valid range is (0, 90] degrees"
                )
        for i, k in enumerate(_as_list(self.k_free, n)):
            if not (k > 0.0) or not math.isfinite(k):
                raise ValueError(f"k_free of joint {i + 1} is {k}; it must be > 0 N·m/rad")
        if self.k_lock is not None:
            for i, k in enumerate(_as_list(self.k_lock, n)):
                if not (k > 0.0) or not math.isfinite(k):
                    raise ValueError(
                        f"k_lock of joint {i + 1} is {k}; it must be > 0 N·m/rad or null (rigid)"
                    )
        return self

    @property
    def n_joints(self) -> int:
        if isinstance(self.axes, str):
            assert self.count is not None  # guaranteed by the validator
            return self.count
        return len(self.axes)

    def axis_names(self) -> list[str]:
        n = self.n_joints
        if self.axes == "alternate":
            return ["x" if i % 2 == 0 else "y" for i in range(n)]
        if self.axes == "planar":
            return ["x"] * n
        return list(self.axes)


class GeometrySpec(_Spec):
    """Link geometry in metres (docs/model.md#frames): pitch L = d1 + d3."""

    d1: float = Field(
        description="joint axis to the hole plane of the link above; plausible range "
        "link_length_m. Unit: m. "
        f"Range: {_plausible('link_length_m')}."
    )
    d3: float = Field(
        description="hole plane of a link to the next joint axis; plausible range "
        "link_length_m. Unit: m. "
        f"Range: {_plausible('link_length_m')}."
    )
    r: float = Field(
        description="radius of the tendon holes; plausible range hole_radius_m. Unit: m. "
        f"Range: {_plausible('hole_radius_m')}."
    )
    tip_offset: float | None = Field(
        default=None,
        description="tip point on link N at (0, 0, tip_offset); null = the pitch L = d1 + d3; "
        f"plausible range tip_offset_m. Unit: m. Range: {_plausible('tip_offset_m')}, or null.",
    )

    @model_validator(mode="after")
    def _check(self) -> GeometrySpec:
        for name in ("d1", "d3", "r"):
            v = getattr(self, name)
            if not (v > 0.0) or not math.isfinite(v):
                raise ValueError(f"{name} is {v}; it must be a positive length in metres")
            if v > 10.0:
                raise ValueError(f"{name} is {v} m; lengths are in metres (valid up to 10 m)")
        if self.tip_offset is not None and (
            not math.isfinite(self.tip_offset) or self.tip_offset < 0
        ):
            raise ValueError(f"tip_offset is {self.tip_offset}; it must be >= 0 m")
        return self


class FrictionSpec(_Spec):
    """Capstan friction between tendons and links (docs/model.md#friction, the exponential law)."""

    mu: float = Field(
        default=0.0,
        description="capstan friction coefficient of the tendons on the links (0 = "
        "frictionless). Unit: 1. Range: [0, 2].",
    )

    @model_validator(mode="after")
    def _check(self) -> FrictionSpec:
        if not (0.0 <= self.mu <= 2.0) or not math.isfinite(self.mu):
            raise ValueError(f"mu is {self.mu}; valid range is [0, 2]")
        return self


class DynamicsSpec(_Spec):
    """Mass properties and joint damping, for dynamic simulation (``rtr simulate``).

    The statics do not read them (their gravity takes the link masses as an argument).
    Each link's centre of mass is at z = L/2 of its frame
    (the statics' gravity point, docs/model.md#loads); ``link_inertia`` is about that point in the link frame,
    default a slender link: ``m L² / 12`` about x and y, ``m r² / 2`` about z.
    """

    link_mass: float | list[float] = Field(
        default=1e-3,
        description="mass of each link; one number for every link, or a list of N (links "
        "1..N); plausible range link_mass_kg. Unit: kg. "
        f"Range: each in {_plausible('link_mass_kg')}.",
    )
    link_inertia: list[float] | None = Field(
        default=None,
        description="(ixx, iyy, izz) about the link's centre of mass, the same for every "
        "link; null = a slender link (m L²/12, m L²/12, m r²/2). Unit: kg·m². "
        "Range: 3 numbers, each in (0, 100], or null.",
    )
    joint_damping: float = Field(
        default=1e-4, ge=0.0, le=10.0, description="viscous joint damping. Unit: N·m·s/rad."
    )

    @model_validator(mode="after")
    def _check(self) -> DynamicsSpec:
        masses = self.link_mass if isinstance(self.link_mass, list) else [self.link_mass]
        for i, m in enumerate(masses):
            if not (0.0 < m <= 100.0) or not math.isfinite(m):
                raise ValueError(f"link_mass {m} (entry {i + 1}); valid range is (0, 100] kg")
        if self.link_inertia is not None:
            if len(self.link_inertia) != 3:
                raise ValueError(
                    f"link_inertia has {len(self.link_inertia)} values; give (ixx, iyy, izz)"
                )
            if any(not (0.0 < v <= 100.0) or not math.isfinite(v) for v in self.link_inertia):
                raise ValueError(
                    f"link_inertia {self.link_inertia}: every entry must be in (0, 100] kg·m²"
                )
        return self


#: Largest tendon-hole radius of a tendon set, as a multiple of the pitch L.
MAX_HOLE_RADIUS_PITCHES = 2.0
#: Two holes closer than this fraction of the smaller radius are one hole (refused).
_MIN_HOLE_GAP = 0.05


class TendonSetSpec(_Spec):
    """One segment's own tendons (``tendon_sets`` entry; docs/coupling.md)."""

    pairs: Literal["planar", "spatial"] = Field(
        description="planar: t1, t2 (antagonistic about x; all-x robots only); spatial: "
        "t1..t4 (two pairs)"
    )
    radius: float = Field(
        description="hole radius of this set; no two holes of the robot may coincide; "
        f"plausible range hole_radius_m. Unit: m. Range: {_plausible('hole_radius_m')}, and at most 2 L (the pitch)."
    )
    offset_deg: float = Field(
        default=0.0,
        description="rotation of the set about z; 0 = the shared tendons' hole positions; a "
        "planar pair must keep a lever of 10 % of radius (|offset| up to about 84 or from 96 "
        "to 180). Unit: deg. Range: [-180, 180].",
    )

    @model_validator(mode="after")
    def _check(self) -> TendonSetSpec:
        if not (self.radius > 0.0) or not math.isfinite(self.radius):
            raise ValueError(f"radius is {self.radius}; it must be a positive length in metres")
        if not (-180.0 <= self.offset_deg <= 180.0) or not math.isfinite(self.offset_deg):
            raise ValueError(f"offset_deg is {self.offset_deg}; valid range is [-180, 180] deg")
        return self

    @property
    def n_tendons(self) -> int:
        return 2 if self.pairs == "planar" else 4

    def hole_xy_m(self) -> np.ndarray:
        """(n_tendons, 2) hole (x, y) in every link frame: docs/model.md#holes' t1..t4 (or t1, t2)
        positions at ``radius``, rotated by ``offset_deg`` about z."""
        unit = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])[: self.n_tendons]
        c, s = math.cos(math.radians(self.offset_deg)), math.sin(math.radians(self.offset_deg))
        rot = np.array([[c, -s], [s, c]])
        return np.asarray(self.radius * unit @ rot.T)


class Robot(_Spec):
    """A validated robot description (an RTR, or a TDR when ``segments`` is set)."""

    name: str = Field(
        min_length=1, description="the robot's name, shown in tables, plots and plans"
    )
    description: str = Field(default="", description="free text for people")
    joints: JointsSpec = Field(description="joint axes, limits and stiffness")
    geometry: GeometrySpec = Field(
        description="link geometry (pitch L = d1 + d3); the total length d3 + (N - 1) L + "
        f"tip_offset lies in {_plausible('robot_length_m')} m (plausible range robot_length_m)"
    )
    friction: FrictionSpec = Field(
        default=FrictionSpec(), description="friction between the tendons and the links"
    )
    segments: list[int] | None = Field(
        default=None,
        description="TDR: consecutive joint counts per segment (joints of a segment share "
        "one angle per axis group); null for an RTR. Range: each >= 1, adding up to N.",
    )
    tendon_sets: list[TendonSetSpec] | None = Field(
        default=None,
        description="with segments: each segment's own tendon set, proximal first "
        "(docs/coupling.md); null = the shared-angle TDR (or an RTR). Range: one set per "
        "segment.",
    )
    actuation: ActuationSpec = Field(
        default_factory=ActuationSpec,
        description="six-motor actuation pack parameters (rtrkit.pack.program); defaults apply",
    )
    dynamics: DynamicsSpec = Field(
        default_factory=DynamicsSpec,
        description="link masses, inertias and joint damping for the MuJoCo replay",
    )
    plausible: dict[str, list[float]] | None = Field(
        default=None,
        description="explicit [lo, hi] overrides of rtrkit.model.plausible's ranges for a "
        "robot that really is larger than usual (docs/ranges.md); null = the defaults",
    )

    @model_validator(mode="after")
    def _check(self) -> Robot:
        _check_plausible(self)
        if self.segments is not None:
            if any(s < 1 for s in self.segments):
                raise ValueError(f"segments {self.segments}: every segment needs >= 1 joint")
            if sum(self.segments) != self.joints.n_joints:
                raise ValueError(
                    f"segments {self.segments} add up to {sum(self.segments)} joints; "
                    f"the robot has {self.joints.n_joints}"
                )
        if self.tendon_sets is not None:
            self._check_tendon_sets(self.tendon_sets)
        m = self.dynamics.link_mass
        if isinstance(m, list) and len(m) != self.joints.n_joints:
            raise ValueError(
                f"dynamics.link_mass lists {len(m)} values but the robot has "
                f"{self.joints.n_joints} links"
            )
        return self

    def _check_tendon_sets(self, sets: list[TendonSetSpec]) -> None:
        if self.segments is None:
            raise ValueError(
                "tendon_sets needs segments (joint counts per segment, proximal first)"
            )
        if len(sets) != len(self.segments):
            raise ValueError(
                f"tendon_sets lists {len(sets)} sets but segments {self.segments} has "
                f"{len(self.segments)} segments; give one set per segment, proximal first"
            )
        pitch = self.geometry.d1 + self.geometry.d3
        axes = set(self.joints.axis_names())
        holes: list[tuple[str, np.ndarray, float]] = []
        for i, ts in enumerate(sets):
            where = f"tendon_sets[{i}] (segment {i + 1})"
            if ts.radius > MAX_HOLE_RADIUS_PITCHES * pitch:
                raise ValueError(
                    f"{where}: radius {ts.radius} m; valid range is (0, "
                    f"{MAX_HOLE_RADIUS_PITCHES * pitch:.4g}] m ({MAX_HOLE_RADIUS_PITCHES:g} "
                    f"pitches L = {pitch:.4g} m)"
                )
            xy = ts.hole_xy_m()
            if ts.pairs == "planar":
                if axes != {"x"}:
                    raise ValueError(
                        f"{where}: pairs 'planar' (one pair, antagonistic about x) on a robot "
                        f"with {''.join(self.joints.axis_names())} axes; a planar pair bends "
                        "only x-joints: use pairs 'spatial' or an all-x robot"
                    )
                if abs(xy[0, 1]) < 0.1 * ts.radius:
                    raise ValueError(
                        f"{where}: offset_deg {ts.offset_deg} puts the planar pair within "
                        f"{abs(xy[0, 1]):.3g} m of the x axis (lever < 10 % of radius); "
                        "valid: |offset_deg| up to about 84 or from 96 to 180"
                    )
            for k in range(ts.n_tendons):
                name = f"s{i + 1}.t{k + 1}"
                for other, q, rad in holes:
                    gap = float(np.hypot(*(xy[k] - q)))
                    if gap < _MIN_HOLE_GAP * min(rad, ts.radius):
                        raise ValueError(
                            f"{where}: tendon {name}'s hole ({xy[k][0]:.4g}, {xy[k][1]:.4g}) m "
                            f"coincides with {other}'s ({gap:.3g} m apart); give the sets "
                            "different radii or offset_deg"
                        )
                holes.append((name, xy[k], ts.radius))

    # ---- constructors -------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "<dict>") -> Robot:
        """Validate a mapping; errors become :class:`RobotFileError` naming the field."""
        if not isinstance(data, dict):
            raise RobotFileError(
                f"expected a mapping of robot fields, got {type(data).__name__}", source=source
            )
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise _file_error(exc, source) from None

    @classmethod
    def from_yaml(cls, text: str, *, source: str = "<yaml>") -> Robot:
        data = safe_load_yaml(text, source=source, error=RobotFileError)
        return cls.from_dict(data, source=source)

    @classmethod
    def load(cls, name_or_path: str | Path) -> Robot:
        """A preset name (see :data:`PRESETS`) or the path of a YAML robot file."""
        key = str(name_or_path)
        if key in PRESETS:
            return cls.from_yaml(PRESETS[key], source=f"preset {key}")
        path = Path(key)
        if not path.exists():
            raise UnknownPresetError(
                f"no such file, and not a preset (presets: {', '.join(sorted(PRESETS))})",
                source=key,
            )
        if path.is_dir():
            raise RobotFileError("is a directory, expected a YAML robot file", source=key)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise RobotFileError(f"cannot read: {exc}", source=key) from None
        return cls.from_yaml(text, source=key)

    # ---- serialisation ------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        out = self.model_dump(mode="json")
        if out.get("tendon_sets") is None:
            out.pop("tendon_sets", None)  # files without the section stay as they were
        if out.get("plausible") is None:
            out.pop("plausible", None)
        return out

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_yaml(), encoding="utf-8")

    def with_changes(self, **changes: Any) -> Robot:
        """A validated copy with top-level fields replaced (nested specs as dicts or specs)."""
        data = self.to_dict()
        for k, v in changes.items():
            data[k] = v.model_dump(mode="json") if isinstance(v, BaseModel) else v
        return Robot.from_dict(data, source=f"{self.name} (modified)")

    def as_tdr(self, segments: Sequence[int], name: str | None = None) -> Robot:
        """The traditional TDR with the same structure, divided into ``segments``."""
        label = name or f"{self.name}-tdr-" + "-".join(str(s) for s in segments)
        return self.with_changes(segments=list(segments), name=label, tendon_sets=None)

    def as_rtr(self) -> Robot:
        return self.with_changes(segments=None, tendon_sets=None)

    @functools.cached_property
    def ranges(self) -> dict[str, Range]:
        """The plausible ranges for this robot: the defaults with the file's overrides."""
        return merged(
            None if self.plausible is None else {k: (v[0], v[1]) for k, v in self.plausible.items()}
        )

    @property
    def has_tendon_sets(self) -> bool:
        """True for a TDR whose segments have their own tendons (``tendon_sets``)."""
        return self.tendon_sets is not None

    # ---- derived quantities (SI, per joint) ------------------------------------------------

    @property
    def n_joints(self) -> int:
        return self.joints.n_joints

    @functools.cached_property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(self.joints.axis_names())

    @functools.cached_property
    def axis_index(self) -> np.ndarray:
        """(n_joints,) int: 0 for an x-joint, 1 for a y-joint."""
        return _ro(np.array([AXIS_INDEX[a] for a in self.axis_names], dtype=np.int64))

    @property
    def is_planar(self) -> bool:
        return bool(np.all(self.axis_index == 0)) or bool(np.all(self.axis_index == 1))

    @property
    def is_tdr(self) -> bool:
        return self.segments is not None

    @functools.cached_property
    def limit_rad(self) -> np.ndarray:
        """(n_joints,) joint limits: each joint lies in [-limit, +limit]."""
        return _ro(np.radians(np.array(_as_list(self.joints.limit_deg, self.n_joints))))

    @functools.cached_property
    def k_free_per_joint(self) -> np.ndarray:
        """(n_joints,) free stiffness, N·m/rad."""
        return _ro(np.array(_as_list(self.joints.k_free, self.n_joints), dtype=float))

    @functools.cached_property
    def k_lock_per_joint(self) -> np.ndarray | None:
        """(n_joints,) lock stiffness N·m/rad, or None for rigid locks."""
        if self.joints.k_lock is None:
            return None
        return _ro(np.array(_as_list(self.joints.k_lock, self.n_joints), dtype=float))

    @functools.cached_property
    def link_mass_kg(self) -> np.ndarray:
        """(n_joints,) mass of links 1..N, kg (``dynamics.link_mass``)."""
        return _ro(np.array(_as_list(self.dynamics.link_mass, self.n_joints), dtype=float))

    @functools.cached_property
    def link_inertia_kgm2(self) -> np.ndarray:
        """(n_joints, 3) principal inertias (ixx, iyy, izz) of each link about its centre of
        mass (z = L/2 of its frame), kg·m²; default a slender link (m L²/12, m L²/12, m r²/2)."""
        m = self.link_mass_kg
        if self.dynamics.link_inertia is not None:
            out = np.tile(np.asarray(self.dynamics.link_inertia, dtype=float), (self.n_joints, 1))
        else:
            t = m * self.pitch_m**2 / 12.0
            out = np.stack([t, t, m * self.r**2 / 2.0], axis=1)
        return _ro(out)

    @property
    def d1(self) -> float:
        return self.geometry.d1

    @property
    def d3(self) -> float:
        return self.geometry.d3

    @property
    def r(self) -> float:
        return self.geometry.r

    @property
    def pitch_m(self) -> float:
        """Axis-to-axis pitch L = d1 + d3."""
        return self.geometry.d1 + self.geometry.d3

    @property
    def tip_offset_m(self) -> float:
        t = self.geometry.tip_offset
        return self.pitch_m if t is None else t

    @property
    def total_length_m(self) -> float:
        """Straight length from the base hole plane to the tip point."""
        return self.d3 + (self.n_joints - 1) * self.pitch_m + self.tip_offset_m

    @property
    def mu(self) -> float:
        return self.friction.mu

    @functools.cached_property
    def groups(self) -> tuple[np.ndarray, ...]:
        """Joint indices (0-based) of each axis group present: (x-joints, y-joints)."""
        return tuple(_ro(np.flatnonzero(self.axis_index == g)) for g in (0, 1))

    @functools.cached_property
    def segment_index(self) -> np.ndarray:
        """(n_joints,) 0-based segment of each joint (every joint its own for an RTR)."""
        if self.segments is None:
            return _ro(np.arange(self.n_joints))
        return _ro(np.repeat(np.arange(len(self.segments)), self.segments))

    def max_bend_deg(self) -> dict[str, float]:
        """Largest total bend per axis group (sum of joint limits), degrees."""
        lim = np.degrees(self.limit_rad)
        return {a: float(lim[self.axis_index == AXIS_INDEX[a]].sum()) for a in ("x", "y")}

    def summary(self) -> dict[str, Any]:
        """Parameters and derived quantities, for ``rtr info``."""
        bend = self.max_bend_deg()
        return {
            "name": self.name,
            "kind": "TDR" if self.is_tdr else "RTR",
            "segments": self.segments,
            "tendon_sets": None
            if self.tendon_sets is None
            else [ts.model_dump(mode="json") for ts in self.tendon_sets],
            "n_joints": self.n_joints,
            "axes": "".join(self.axis_names),
            "planar": self.is_planar,
            "pitch_m": self.pitch_m,
            "d1_m": self.d1,
            "d3_m": self.d3,
            "r_m": self.r,
            "tip_offset_m": self.tip_offset_m,
            "total_length_m": self.total_length_m,
            "limit_deg": [float(v) for v in np.degrees(self.limit_rad)],
            "k_free_nm_per_rad": [float(v) for v in self.k_free_per_joint],
            "k_lock_nm_per_rad": None
            if self.k_lock_per_joint is None
            else [float(v) for v in self.k_lock_per_joint],
            "mu": self.mu,
            "max_bend_per_joint_deg": float(np.degrees(self.limit_rad).max()),
            "max_bend_x_deg": bend["x"],
            "max_bend_y_deg": bend["y"],
            "link_mass_kg": [float(v) for v in self.link_mass_kg],
            "joint_damping_nms_per_rad": self.dynamics.joint_damping,
        }


def _check_plausible(robot: Robot) -> None:
    """Every length, angle, stiffness and mass of the file within its plausible range
    (:mod:`rtrkit.model.plausible`, with the file's ``plausible`` overrides); every problem
    at once, one line each (``field: message``)."""
    over = robot.plausible or {}
    bad = []
    for key, pair in over.items():
        if key not in RANGES:
            bad.append(f"plausible.{key}: unknown range; valid keys: {', '.join(sorted(RANGES))}")
        elif len(pair) != 2 or not all(math.isfinite(v) for v in pair) or pair[0] > pair[1]:
            bad.append(f"plausible.{key}: {pair}; give [lo, hi] with finite lo <= hi")
    if bad:
        raise ValueError("\n".join(bad))
    ranges = merged({k: (v[0], v[1]) for k, v in over.items()})
    n = robot.joints.n_joints
    g = robot.geometry
    checks: list[tuple[str, str, float, str]] = [
        ("geometry.d1", "d1", g.d1, "link_length_m"),
        ("geometry.d3", "d3", g.d3, "link_length_m"),
        ("geometry.r", "r", g.r, "hole_radius_m"),
    ]
    if g.tip_offset is not None:
        checks.append(("geometry.tip_offset", "tip_offset", g.tip_offset, "tip_offset_m"))
    for name, key in (("limit_deg", "limit_deg"), ("k_free", "k_free_nm_per_rad")):
        value = getattr(robot.joints, name)
        for i, v in enumerate(_as_list(value, n if isinstance(value, list) else 1)):
            checks.append(_per_joint(f"joints.{name}", name, v, key, i, value))
    k_lock = robot.joints.k_lock
    if k_lock is not None:
        for i, v in enumerate(_as_list(k_lock, n if isinstance(k_lock, list) else 1)):
            checks.append(_per_joint("joints.k_lock", "k_lock", v, "k_lock_nm_per_rad", i, k_lock))
    mass = robot.dynamics.link_mass
    for i, v in enumerate(mass if isinstance(mass, list) else [mass]):
        where = "" if not isinstance(mass, list) else f"[{i}]"
        checks.append((f"dynamics.link_mass{where}", "link_mass", v, "link_mass_kg"))
    for i, ts in enumerate(robot.tendon_sets or []):
        checks.append((f"tendon_sets.{i}.radius", "radius", ts.radius, "hole_radius_m"))
    act = robot.actuation
    for part, name in (
        ("bending", "drum_radius"),
        ("rail", "pulley_pitch"),
        ("winding", "pulley_radius"),
        ("winding", "trigger_travel"),
        ("winding", "slack_travel"),
    ):
        v = getattr(getattr(act, part), name)
        checks.append((f"actuation.{part}.{name}", name, v, "pack_length_m"))
    for name in ("engage_s", "microswitch_s", "settle_s"):
        v = getattr(act.switching, name)
        checks.append((f"actuation.switching.{name}", name, v, "pack_time_s"))
    lines = []
    for field, name, v, key in checks:
        msg = problem(name, v, key, ranges)
        if msg is not None:
            lines.append(f"{field}: {msg}")
    if not lines:
        total = (
            g.d3 + (n - 1) * (g.d1 + g.d3) + (g.d1 + g.d3 if g.tip_offset is None else g.tip_offset)
        )
        msg = problem("total length d3 + (N - 1) L + tip_offset", total, "robot_length_m", ranges)
        if msg is not None:
            lines.append(
                f"geometry: {msg} ({n} joints of pitch L = {g.d1 + g.d3:g} m); "
                "a larger robot: widen robot_length_m in a plausible section (docs/ranges.md)"
            )
    if lines:
        raise ValueError("\n".join(lines))


def _per_joint(
    field: str, name: str, v: float, key: str, i: int, value: object
) -> tuple[str, str, float, str]:
    if isinstance(value, list):
        return (f"{field}[{i}]", f"{name} of joint {i + 1}", v, key)
    return (field, name, v, key)


def _as_list(value: float | list[float] | None, n: int) -> list[float]:
    if value is None:
        return []
    if isinstance(value, list):
        return [float(v) for v in value]
    return [float(value)] * n


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _file_error(
    exc: ValidationError,
    source: str,
    *,
    unknown_hint: str = "see `rtr info planar-7 --yaml` for a valid robot file",
    error: type[RobotFileError] = RobotFileError,
) -> RobotFileError:
    """Every validation problem of a file: one line when there is one
    (``source: field: problem``), else a summary line ``source: N problems:`` followed by
    one indented line per problem (field path, problem, offending value)."""
    lines = file_problems(exc, unknown_hint=unknown_hint)
    if len(lines) == 1:
        field, msg = lines[0]
        return error(msg, source=source, field=field)
    body = "\n".join(f"  {f}: {m}" if f else f"  {m}" for f, m in lines)
    return error(f"{len(lines)} problems:\n{body}", source=source)


def file_problems(
    exc: ValidationError,
    *,
    unknown_hint: str = "see `rtr info planar-7 --yaml` for a valid robot file",
) -> list[tuple[str | None, str]]:
    """(field path, message) for every problem of ``exc``: a misspelt key (unknown, named
    first) before the rest, the members of a union merged into one line, a multi-line
    validator message split into its lines."""
    # A misspelt key shows up twice (unknown + missing): name the unknown one first.
    errors = sorted(
        exc.errors(), key=lambda e: {"extra_forbidden": 0, "missing": 2}.get(e["type"], 1)
    )
    groups: dict[str, list[Any]] = {}
    order: list[str] = []
    for err in errors:
        loc = tuple(err["loc"])
        cut = next((i for i, p in enumerate(loc) if _is_union_tag(p)), None)
        key = ".".join(str(p) for p in (loc if cut is None else loc[:cut]))
        if cut is None:
            key += "#" + str(len(order))  # not a union: its own line
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append((err, cut))
    out: list[tuple[str | None, str]] = []
    for key in order:
        members = groups[key]
        deeper = [(e, c) for e, c in members if c is not None and len(e["loc"]) > c + 1]
        if deeper:
            members = deeper
        if len(members) > 1 and all(c is not None and len(e["loc"]) == c + 1 for e, c in members):
            first = members[0][0]
            where = ".".join(str(p) for p in first["loc"] if not _is_union_tag(p))
            msgs: list[str] = []
            for e, _ in members:
                m = str(e["msg"])
                msgs.append(m if not msgs else m.removeprefix("Input should be "))
            out.append((where or None, f"{' or '.join(msgs)} (got {first.get('input')!r})"))
            continue
        for err, _ in members:
            out.extend(_problem_lines(err, unknown_hint))
    return out


def _problem_lines(err: Any, unknown_hint: str) -> list[tuple[str | None, str]]:
    loc = ".".join(str(p) for p in err["loc"] if not _is_union_tag(p))
    kind = err["type"]
    value = err.get("input")
    if kind == "extra_forbidden":
        return [(loc or None, f"unknown field (check the spelling; {unknown_hint})")]
    if kind == "missing":
        return [(loc or None, "required field is missing")]
    if kind == "value_error":
        text = str(err["msg"]).removeprefix("Value error, ")
        lines: list[tuple[str | None, str]] = []
        for line in text.splitlines():
            head, sep, rest = line.partition(": ")
            if sep and not loc and " " not in head and head[:1].isalpha():
                lines.append((head, rest))
            else:
                lines.append((loc or None, line))
        return lines
    return [(loc or None, f"{err['msg']} (got {value!r})")]


def _is_union_tag(p: object) -> bool:
    # pydantic inserts the union member's type into the location ("list[...]", "float").
    return isinstance(p, str) and (
        p.startswith(("list[", "literal[", "function-", "float", "int", "str"))
        or p in {"float", "int", "str"}
    )


def _preset(
    name: str,
    description: str,
    *,
    axes: str,
    count: int,
    mu: float = 0.0,
    pitch_cm: float | None = None,
    segments: list[int] | None = None,
    tendon_sets: list[dict[str, Any]] | None = None,
) -> str:
    d = 0.005 if pitch_cm is None else pitch_cm / 200.0
    extra: dict[str, Any] = {} if tendon_sets is None else {"tendon_sets": tendon_sets}
    return yaml.safe_dump(
        {
            "name": name,
            "description": description,
            "joints": {
                "axes": axes,
                "count": count,
                "limit_deg": 54.0,
                "k_free": 0.01,
                "k_lock": None,
            },
            "geometry": {"d1": d, "d3": d, "r": 0.004, "tip_offset": 2 * d},
            "friction": {"mu": mu},
            "segments": segments,
            **extra,
        },
        sort_keys=False,
    )


#: Built-in robots, usable by name wherever a robot file is accepted.
PRESETS: dict[str, str] = {
    "paper-prototype": _preset(
        "paper-prototype",
        "The paper's 7-joint spatial prototype (alternating x/y axes). The paper gives no "
        "dimensions; assumed: the reference parameters d1 = d3 = 5 mm (L = 10 mm), "
        "r = 4 mm, k_free = 0.01 N·m/rad, ±54° limits, and the calibrated friction mu = 0.085.",
        axes="alternate",
        count=7,
        mu=0.085,
    ),
    "planar-6": _preset(
        "planar-6",
        "The paper's workspace study: 6 planar joints, links of 1 cm, ±54°.",
        axes="planar",
        count=6,
    ),
    "planar-7": _preset(
        "planar-7", "7 planar joints with the reference parameters.", axes="planar", count=7
    ),
    "spatial-7": _preset(
        "spatial-7",
        "7 joints with alternating x/y axes and the reference parameters, frictionless.",
        axes="alternate",
        count=7,
    ),
    "tdr2-planar": _preset(
        "tdr2-planar",
        "A planar 2-segment TDR with its own tendons (issue 15): planar-7's geometry, "
        "segments [3, 4]; segment 1's pair at r = 4 mm, segment 2's at r = 4 mm rotated 20° "
        "about z (its own holes; lever arm 3.76 mm). Its distal tendons also bend segment 1.",
        axes="planar",
        count=7,
        segments=[3, 4],
        tendon_sets=[
            {"pairs": "planar", "radius": 0.004, "offset_deg": 0.0},
            {"pairs": "planar", "radius": 0.004, "offset_deg": 20.0},
        ],
    ),
    "tdr3-spatial": _preset(
        "tdr3-spatial",
        "A spatial 3-segment TDR with its own tendons (issue 15): spatial-7's geometry "
        "(alternating x/y), segments [2, 2, 3], two antagonistic pairs per segment at "
        "r = 4 mm, each set rotated 30° further about z (0°, 30°, 60°).",
        axes="alternate",
        count=7,
        segments=[2, 2, 3],
        tendon_sets=[
            {"pairs": "spatial", "radius": 0.004, "offset_deg": 0.0},
            {"pairs": "spatial", "radius": 0.004, "offset_deg": 30.0},
            {"pairs": "spatial", "radius": 0.004, "offset_deg": 60.0},
        ],
    ),
}


def load_robot(robot: str | Path | Robot) -> Robot:
    """Accept a :class:`Robot`, a preset name or a YAML path."""
    if isinstance(robot, Robot):
        return robot
    return Robot.load(robot)
