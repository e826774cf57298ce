"""Measurement folders: ``experiments.yaml`` and its per-experiment CSV files.

A folder holds one ``experiments.yaml``::

    robot: paper-prototype            # preset or robot file, relative to this file
    tracker_to_base: estimate         # or a 4x4 matrix (m); estimate = fit from link-0 markers
    markers:                          # marker offsets in each link's frame (docs/model.md#frames), m
      0: [[0.02, 0.0, 0.0], [0.0, 0.02, 0.0], [-0.02, -0.02, 0.0]]   # base, >= 3 markers
      1: [[0.006, 0.0, 0.005]]        # one or more per link, 1..N
    experiments:
      - id: free-t2-0.98
        locked: {}                    # joint number: lock angle in degrees
        tension_n: {t2: 0.98}
        payload: null                 # or {mass_kg: 0.002, pulley_m: [0.0, 0.12, 0.05]}
        markers_csv: free-t2-0.98.csv # columns: frame, link, marker, x_m, y_m, z_m (tracker)

``angles_csv`` (columns ``frame, joint, theta_deg``) replaces ``markers_csv`` for rigs
with joint encoders.

**Snaps** (``kind: snap``, for the dynamics fit :mod:`~rtrkit.analysis.calibration.dynamics_fit`):
a time series of one unlock. ``locked`` is the lock set *before* the unlock (every joint
it names locked at that angle), ``tension_n`` the tensions the motors hold throughout,
``snap.unlock`` the joints unlocked at the time stamp ``snap.at_s``, ``rate_hz`` the
tracker's nominal frame rate; the CSV has one more column, ``time_s`` (the frame's time
stamp, s, on the clock of ``snap.at_s``; the same for every row of a frame; increasing
with the frame number). Frames may be dropped (lost markers), but the time stamps must
keep to the rate: no interval shorter than 0.5 / rate_hz. ``snap.displacement_m`` names
tendons held in position instead (their displacement, m pulled in)::

      - id: snap-j1-t1-0.6
        kind: snap
        locked: {1: 0.0, 2: 0.0, 3: 0.0, 4: 0.0, 5: 0.0, 6: 0.0, 7: 0.0}
        tension_n: {t1: 0.6}
        snap: {unlock: [1], at_s: 0.0}
        rate_hz: 250
        markers_csv: snap-j1-t1-0.6.csv   # frame, time_s, link, marker, x_m, y_m, z_m

A posture experiment's CSV may carry ``time_s`` too (a live capture writes it); the
statics fit ignores it. Snaps are kept apart from the posture experiments
(:attr:`Measurements.snaps`): the statics fit never sees them. The YAML is read into strict pydantic models (no unknown keys, no
quoted numbers; as :mod:`rtrkit.model.robot`); what needs the robot (joint numbers, lock
angles within the limits, links that exist) is checked after it is loaded. Every error is
a :class:`MeasurementFileError` naming the file, the row (YAML line or CSV line) and the
field. In a markers CSV every frame must list every declared marker exactly once (a
tracker that lost a marker in a frame: drop that frame); frames need not be consecutive.
docs/model.md#measurements: ``x_base = R · x_tracker + t`` for ``tracker_to_base = [[R, t], [0, 1]]``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import Field, ValidationError, field_validator, model_validator

from rtrkit.analysis.calibration.errors import MeasurementFileError
from rtrkit.model.errors import RobotFileError
from rtrkit.model.loads import Payload
from rtrkit.model.plausible import Range, problem
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.spec import FrozenSpec

FloatArray = NDArray[np.float64]
EXPERIMENTS_FILE = "experiments.yaml"
MARKER_COLUMNS = ("frame", "link", "marker", "x_m", "y_m", "z_m")
ANGLE_COLUMNS = ("frame", "joint", "theta_deg")
#: The time-stamp column: required in a snap's CSV, optional (ignored) in a posture's.
TIME_COLUMN = "time_s"
#: Shortest frame interval a snap's time stamps may show, as a fraction of 1 / rate_hz.
MIN_INTERVAL_FRACTION = 0.5

__all__ = [
    "EXPERIMENTS_FILE",
    "ConditionSpec",
    "Experiment",
    "ExperimentSpec",
    "MarkerSet",
    "MeasurementSpec",
    "Measurements",
    "PayloadSpec",
    "SnapSpec",
]


# ---- the YAML schema -------------------------------------------------------------------------


def _finite3(v: list[float], what: str) -> None:
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{what} {v}: give three finite numbers x, y, z (m)")


class PayloadSpec(FrozenSpec):
    """A mass hung from the tip over a fixed pulley (base frame)."""

    mass_kg: float = Field(description="mass hung from the tip. Unit: kg. Range: finite, >= 0.")
    pulley_m: list[float] = Field(
        description="(x, y, z) of the fixed pulley the payload's string runs over, base frame. "
        "Unit: m. Range: 3 finite numbers."
    )

    @model_validator(mode="after")
    def _check(self) -> PayloadSpec:
        if not math.isfinite(self.mass_kg) or self.mass_kg < 0:
            raise ValueError(f"mass_kg {self.mass_kg}: it must be a finite mass >= 0 kg")
        _finite3(self.pulley_m, "pulley_m")
        return self


class ConditionSpec(FrozenSpec):
    """One loading condition: locks (joint: degrees), motor-side tensions, payload."""

    id: str = Field(
        min_length=1,
        pattern=r"^[A-Za-z0-9_.+-]+$",
        description="the experiment's id, unique in the file. Range: letters, digits, _ . + -.",
    )
    locked: dict[int, float] = Field(
        default_factory=dict,
        description="joint number (1..N): its lock angle; joints not listed are free. "
        "Unit: deg. Range: joints 1..N, each angle within the joint's limit.",
    )
    tension_n: dict[str, float] = Field(
        default_factory=dict,
        description="motor-side tension of each pulled tendon (t1..t4); not listed = 0. "
        "Unit: N. Range: keys t1..t4, each finite and >= 0.",
    )
    payload: PayloadSpec | None = Field(
        default=None, description="a mass hung from the tip over a pulley; null = none"
    )

    @field_validator("tension_n")
    @classmethod
    def _tensions(cls, value: dict[str, float]) -> dict[str, float]:
        for name, t in value.items():
            if name not in TENDON_NAMES:
                raise ValueError(f"tendon {name!r} is unknown; valid: {', '.join(TENDON_NAMES)}")
            if not math.isfinite(t) or t < 0:
                raise ValueError(f"tension {name} = {t} N; it must be finite and >= 0")
        return value

    @field_validator("locked")
    @classmethod
    def _locks(cls, value: dict[int, float]) -> dict[int, float]:
        for j, a in value.items():
            if not math.isfinite(a):
                raise ValueError(f"lock angle of joint {j} is {a}; it must be finite (degrees)")
        return value


class SnapSpec(FrozenSpec):
    """The protocol of a snap: which joints are unlocked when, what the motors hold."""

    unlock: list[int] = Field(
        min_length=1,
        description="joints (1..N) unlocked at at_s; each must be in the experiment's "
        "locked set (its angle before the snap). Range: >= 1 joint, no repeats.",
    )
    at_s: float = Field(
        default=0.0,
        description="time stamp of the unlock command, on the clock of the CSV's time_s "
        "column. Unit: s. Range: finite.",
    )
    displacement_m: dict[str, float] = Field(
        default_factory=dict,
        description="tendons held in position (not in tension) through the snap: their "
        "displacement, pulled in; not listed = force-held at tension_n. Unit: m. Range: keys "
        "t1..t4 not in tension_n, each finite.",
    )

    @field_validator("unlock")
    @classmethod
    def _unlock(cls, value: list[int]) -> list[int]:
        if len(set(value)) != len(value):
            raise ValueError(f"unlock {value} names a joint twice")
        return value

    @field_validator("at_s")
    @classmethod
    def _at(cls, value: float) -> float:
        if not math.isfinite(value):
            raise ValueError(f"at_s is {value}; it must be a finite time stamp (s)")
        return value

    @field_validator("displacement_m")
    @classmethod
    def _disp(cls, value: dict[str, float]) -> dict[str, float]:
        for name, d in value.items():
            if name not in TENDON_NAMES:
                raise ValueError(f"tendon {name!r} is unknown; valid: {', '.join(TENDON_NAMES)}")
            if not math.isfinite(d):
                raise ValueError(f"displacement {name} = {d} m; it must be finite")
        return value


class ExperimentSpec(ConditionSpec):
    """One loading condition and the file of its measurements (exactly one of the two)."""

    kind: Literal["posture", "snap"] = Field(
        default="posture",
        description="posture: frames of one equilibrium (the statics fit); snap: a time "
        "series of an unlock (the dynamics fit; needs snap and rate_hz, and time_s in the CSV)",
    )
    rate_hz: float | None = Field(
        default=None,
        description="the tracker's nominal frame rate (kind snap only). Unit: Hz. "
        "Range: > 0 and <= 100000.",
    )
    snap: SnapSpec | None = Field(
        default=None, description="the snap protocol (kind snap only; required there)"
    )

    markers_csv: str | None = Field(
        default=None,
        description="CSV of tracked marker positions (columns frame, link, marker, x_m, y_m, "
        "z_m), relative to the folder; exactly one of markers_csv and angles_csv",
    )
    angles_csv: str | None = Field(
        default=None,
        description="CSV of encoder angles (columns frame, joint, theta_deg), relative to the "
        "folder; exactly one of markers_csv and angles_csv",
    )

    @property
    def csv_name(self) -> str:
        return str(self.markers_csv if self.markers_csv is not None else self.angles_csv)

    @model_validator(mode="after")
    def _kind(self) -> ExperimentSpec:
        if self.kind == "snap":
            if self.snap is None:
                raise ValueError(
                    f"experiment {self.id!r} is a snap: give its protocol, snap: {{unlock: "
                    "[joint], at_s: 0.0}"
                )
            if self.rate_hz is None:
                raise ValueError(
                    f"experiment {self.id!r} is a snap: give rate_hz (the tracker's frame rate, Hz)"
                )
            if not (0 < self.rate_hz <= 100000) or not math.isfinite(self.rate_hz):
                raise ValueError(f"rate_hz {self.rate_hz}: valid range (0, 100000] Hz")
            both = sorted(set(self.snap.displacement_m) & set(self.tension_n))
            if both:
                raise ValueError(
                    f"tendon {both[0]} is in tension_n and snap.displacement_m; a motor holds "
                    "either a tension or a displacement"
                )
        elif self.snap is not None or self.rate_hz is not None:
            raise ValueError(
                f"experiment {self.id!r}: snap and rate_hz belong to kind: snap (this one is "
                "a posture)"
            )
        return self


class MeasurementSpec(FrozenSpec):
    """The whole ``experiments.yaml``."""

    robot: str = Field(
        min_length=1, description="robot preset name, or robot file relative to this file"
    )
    tracker_to_base: Literal["estimate"] | list[list[float]] = Field(
        default="estimate",
        description="'estimate' (fitted from the link-0 markers) or the rigid transform "
        "[[R, t], [0, 0, 0, 1]] from the tracker to the base frame (x_base = R x_tracker + t, "
        "t in metres). Unit: m. Range: 4x4, R a rotation to 1e-6.",
    )
    markers: dict[int, list[list[float]]] = Field(
        default_factory=dict,
        description="link number (0 = base, 1..N): its markers' [x, y, z] offsets in the "
        "link's frame; with markers_csv every link 1..N needs one, and estimate needs >= 3 "
        "base markers not on one line. Unit: m. Range: links 0..N, >= 1 marker each.",
    )
    experiments: list[ExperimentSpec] = Field(
        min_length=1,
        description="the loading conditions and their measurement files. Range: >= 1 "
        "experiment, unique ids.",
    )

    @field_validator("markers")
    @classmethod
    def _markers(cls, value: dict[int, list[list[float]]]) -> dict[int, list[list[float]]]:
        for link, offsets in value.items():
            if not offsets:
                raise ValueError(f"link {link}: no markers; give one or more [x, y, z] (m)")
            for i, v in enumerate(offsets):
                _finite3(v, f"link {link}, marker {i}:")
        return value


# ---- loaded data -----------------------------------------------------------------------------


@dataclass(frozen=True)
class MarkerSet:
    """The declared markers, flattened in (link, marker) order.

    link (M,) int; index (M,) int (the marker's number within its link); offset_m (M, 3) in
    the link's frame.
    """

    link: NDArray[np.int64]
    index: NDArray[np.int64]
    offset_m: FloatArray

    @property
    def base(self) -> NDArray[np.bool_]:
        return np.asarray(self.link == 0)

    def __len__(self) -> int:
        return int(self.link.size)


@dataclass(frozen=True)
class Experiment:
    """One experiment as loaded: its condition and its frames (a posture, or a snap's
    time series: ``kind``).

    locked (n,) bool; theta_lock_rad (n,); tension_n (4,) motor side; frames (F,) frame
    numbers; markers_tracker_m (F, M, 3) tracker-frame marker positions (markers in
    :class:`MarkerSet` order), or angles_rad (F, n) from encoders.
    """

    id: str
    locked: NDArray[np.bool_]
    theta_lock_rad: FloatArray
    tension_n: FloatArray
    payload: Payload | None
    source: str
    frames: NDArray[np.int64]
    markers_tracker_m: FloatArray | None = None
    angles_rad: FloatArray | None = None
    kind: Literal["posture", "snap"] = "posture"
    #: the frames' time stamps (F,), s (a snap's; a posture's when its CSV has time_s)
    time_s: FloatArray | None = None
    #: kind snap: the tracker's nominal rate, the unlocked joints (0-based), the unlock's
    #: time stamp, and the position-held tendons' displacements (4,), NaN = force-held
    rate_hz: float | None = None
    unlock: tuple[int, ...] = ()
    unlock_at_s: float = 0.0
    displacement_m: FloatArray | None = None

    @property
    def is_snap(self) -> bool:
        return self.kind == "snap"

    @property
    def has_locks(self) -> bool:
        return bool(np.any(self.locked))

    @property
    def has_payload(self) -> bool:
        return self.payload is not None and self.payload.mass_kg > 0

    @property
    def lock_label(self) -> str:
        return ",".join(str(j + 1) for j in np.flatnonzero(self.locked)) or "none"


@dataclass(frozen=True)
class Measurements:
    """A measurement folder, validated: the robot, the markers, the experiments."""

    folder: Path
    robot: Robot
    markers: MarkerSet
    tracker_to_base: FloatArray | None  # (4, 4), None = estimate from the base markers
    experiments: tuple[Experiment, ...]  # the postures (the statics fit's)
    snaps: tuple[Experiment, ...] = ()  # kind: snap (the dynamics fit's)

    @classmethod
    def load(cls, folder: str | Path) -> Measurements:
        return load_measurements(folder)

    def experiment(self, exp_id: str) -> Experiment:
        for e in (*self.experiments, *self.snaps):
            if e.id == exp_id:
                return e
        raise MeasurementFileError(
            f"no experiment {exp_id!r}; ids: "
            + ", ".join(e.id for e in (*self.experiments, *self.snaps)),
            source=str(self.folder / EXPERIMENTS_FILE),
        )


def _yaml_line(root: yaml.Node | None, loc: tuple[Any, ...]) -> int | None:
    """The 1-based line of the deepest YAML node on the pydantic error path ``loc``."""
    node = root
    line = None if node is None else node.start_mark.line + 1
    for p in loc:
        if isinstance(node, yaml.MappingNode):
            nxt = next((v for k, v in node.value if str(k.value) == str(p)), None)
        elif isinstance(node, yaml.SequenceNode) and isinstance(p, int) and p < len(node.value):
            nxt = node.value[p]
        else:
            nxt = None
        if nxt is None:
            break
        node = nxt
        line = node.start_mark.line + 1
    return line


def _loc_text(loc: tuple[Any, ...]) -> str:
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        elif isinstance(p, str) and (
            p.startswith(("list[", "literal[", "function-"))
            or p
            in (
                "float",
                "int",
                "str",
            )
        ):
            continue  # pydantic's union-member tags
        else:
            out += f".{p}" if out else str(p)
    return out


def _spec_error(exc: ValidationError, source: str, root: yaml.Node | None) -> MeasurementFileError:
    """Every problem of ``experiments.yaml``: one line when there is one, else a summary
    line and one indented line per problem (row, field, problem)."""
    errors = sorted(
        exc.errors(), key=lambda e: {"extra_forbidden": 0, "missing": 2}.get(e["type"], 1)
    )
    if len(errors) == 1:
        return _one_spec_error(errors[0], source, root)
    lines = []
    for err in errors:
        one = _one_spec_error(err, source, root)
        where = f"row {one.row}, " if one.row is not None else ""
        lines.append(f"  {where}field {one.field}: {one.detail}")
    return MeasurementFileError(f"{len(errors)} problems:\n" + "\n".join(lines), source=source)


def _one_spec_error(err: Any, source: str, root: yaml.Node | None) -> MeasurementFileError:
    kind = err["type"]
    if kind == "extra_forbidden":
        msg = "unknown field (check the spelling; see docs/calibration.md for the format)"
    elif kind == "missing":
        msg = "required field is missing"
    elif kind == "value_error":
        msg = str(err["msg"]).removeprefix("Value error, ")
    else:
        msg = f"{err['msg']} (got {err.get('input')!r})"
    loc = tuple(err["loc"])
    return MeasurementFileError(
        msg, source=source, row=_yaml_line(root, loc), field=_loc_text(loc) or None
    )


def _parse_yaml(
    text: str, source: str, *, whole_message: bool = False
) -> tuple[yaml.Node | None, Any]:
    """``text``'s node tree (for line numbers) and its data; a ``MeasurementFileError``
    naming the line where the YAML is malformed. The message is the parser's ``problem``,
    or else the error's first line (``whole_message``: all of it)."""
    try:
        return yaml.compose(text), yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or (
            str(exc) if whole_message else str(exc).splitlines()[0]
        )
        raise MeasurementFileError(
            f"malformed YAML: {problem}",
            source=source,
            row=None if mark is None else mark.line + 1,
        ) from None


def _read_spec(path: Path) -> tuple[MeasurementSpec, yaml.Node | None]:
    src = str(path)
    if not path.is_file():
        raise MeasurementFileError(
            f"not found; a measurement folder needs {EXPERIMENTS_FILE}", source=src
        )
    root, data = _parse_yaml(path.read_text(encoding="utf-8"), src)
    if not isinstance(data, dict):
        raise MeasurementFileError(
            f"expected a mapping with robot, markers, experiments; got {type(data).__name__}",
            source=src,
            row=1,
        )
    try:
        return MeasurementSpec.model_validate(data), root
    except ValidationError as exc:
        raise _spec_error(exc, src, root) from None


def _tracker_matrix(value: list[list[float]], src: str, row: int | None) -> FloatArray:
    m = np.array(value, dtype=float) if all(len(r) == 4 for r in value) else None
    if m is None or m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise MeasurementFileError(
            "give 'estimate' or a 4x4 matrix [[R, t], [0, 0, 0, 1]] of finite numbers (m)",
            source=src,
            row=row,
            field="tracker_to_base",
        )
    rot = m[:3, :3]
    err = float(np.abs(rot.T @ rot - np.eye(3)).max())
    if err > 1e-6 or np.linalg.det(rot) < 0 or np.abs(m[3] - [0, 0, 0, 1]).max() > 0:
        raise MeasurementFileError(
            f"not a rigid transform (|RᵀR − I| = {err:.2g}, det R = {np.linalg.det(rot):.4g}, "
            f"last row {m[3].tolist()}); R must be a rotation to 1e-6 and the last row [0, 0, 0, 1]",
            source=src,
            row=row,
            field="tracker_to_base",
        )
    return m


def _parse_int(text: str, src: str, row: int, col: str) -> int:
    try:
        return int(text.strip())
    except ValueError:
        raise MeasurementFileError(
            f"{text!r} is not an integer", source=src, row=row, field=col
        ) from None


def _parse_float(text: str, src: str, row: int, col: str) -> float:
    try:
        v = float(text.strip())
    except ValueError:
        raise MeasurementFileError(
            f"{text!r} is not a number", source=src, row=row, field=col
        ) from None
    if not math.isfinite(v):
        raise MeasurementFileError(
            f"{text.strip()!r} is not a finite number", source=src, row=row, field=col
        )
    return v


def _rows(
    path: Path, columns: tuple[str, ...], optional: tuple[str, ...] = ()
) -> list[tuple[int, dict[str, str]]]:
    src = str(path)
    if not path.is_file():
        raise MeasurementFileError("not found (named in experiments.yaml)", source=src)
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise MeasurementFileError(
                f"empty; expected the header {','.join(columns)}", source=src, row=1
            )
        header = [h.strip() for h in header]
        for col in columns:
            if col not in header:
                raise MeasurementFileError(
                    f"column missing from the header {header}; expected {','.join(columns)}",
                    source=src,
                    row=1,
                    field=col,
                )
        extra = [h for h in header if h not in columns and h not in optional]
        if extra:
            raise MeasurementFileError(
                f"unknown column; expected {','.join(columns)}"
                + (f" (and optionally {','.join(optional)})" if optional else ""),
                source=src,
                row=1,
                field=extra[0],
            )
        out = []
        for line in reader:
            if not line or all(not c.strip() for c in line):
                continue
            if len(line) != len(header):
                raise MeasurementFileError(
                    f"{len(line)} values; the header has {len(header)}",
                    source=src,
                    row=reader.line_num,
                )
            out.append((reader.line_num, dict(zip(header, line, strict=True))))
    if not out:
        raise MeasurementFileError("no data rows", source=src, row=2)
    return out


class _FrameTimes:
    """The ``time_s`` of each frame, as the rows give it (the same in every row of a frame)."""

    def __init__(self, src: str, required: bool):
        self.src = src
        self.required = required
        self.at: dict[int, tuple[float, int]] = {}

    def add(self, frame: int, rec: dict[str, str], row: int) -> None:
        if TIME_COLUMN not in rec:
            if self.required:
                raise MeasurementFileError(
                    f"column {TIME_COLUMN} missing: a snap's CSV time-stamps every frame (s)",
                    source=self.src,
                    row=1,
                    field=TIME_COLUMN,
                )
            return
        t = _parse_float(rec[TIME_COLUMN], self.src, row, TIME_COLUMN)
        seen = self.at.setdefault(frame, (t, row))
        if seen[0] != t:
            raise MeasurementFileError(
                f"frame {frame} has time stamp {t:.9g} s here and {seen[0]:.9g} s on row "
                f"{seen[1]}; every row of a frame carries the frame's time",
                source=self.src,
                row=row,
                field=TIME_COLUMN,
            )

    def array(self, frames: NDArray[np.int64]) -> FloatArray | None:
        if not self.at:
            return None
        t = np.array([self.at[int(f)][0] for f in frames])
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            f = int(frames[bad[0] + 1])
            raise MeasurementFileError(
                f"frame {f}'s time stamp {t[bad[0] + 1]:.9g} s is not after frame "
                f"{int(frames[bad[0]])}'s ({t[bad[0]]:.9g} s); time stamps increase with the "
                "frame number",
                source=self.src,
                row=self.at[f][1],
                field=TIME_COLUMN,
            )
        return t


def _read_markers(
    path: Path,
    markers: MarkerSet,
    exp_id: str = "",
    ranges: Mapping[str, Range] | None = None,
    *,
    need_time: bool = False,
) -> tuple[NDArray[np.int64], FloatArray, FloatArray | None]:
    src = str(path)
    times = _FrameTimes(src, need_time)
    slot = {
        (int(lk), int(i)): m
        for m, (lk, i) in enumerate(zip(markers.link, markers.index, strict=True))
    }
    count = {int(lk): int(np.sum(markers.link == lk)) for lk in np.unique(markers.link)}
    data: dict[int, dict[int, FloatArray]] = {}
    first_row: dict[int, int] = {}
    for row, rec in _rows(path, MARKER_COLUMNS, (TIME_COLUMN,)):
        frame = _parse_int(rec["frame"], src, row, "frame")
        times.add(frame, rec, row)
        link = _parse_int(rec["link"], src, row, "link")
        if link not in count:
            raise MeasurementFileError(
                f"link {link} has no markers declared under 'markers' in {EXPERIMENTS_FILE} "
                f"(declared links: {', '.join(str(k) for k in sorted(count))})",
                source=src,
                row=row,
                field="link",
            )
        marker = _parse_int(rec["marker"], src, row, "marker")
        if (link, marker) not in slot:
            raise MeasurementFileError(
                f"marker {marker} of link {link} is not declared in {EXPERIMENTS_FILE} "
                f"(link {link} has markers 0..{count[link] - 1})",
                source=src,
                row=row,
                field="marker",
            )
        xyz = np.array([_parse_float(rec[c], src, row, c) for c in ("x_m", "y_m", "z_m")])
        for c, v in zip(("x_m", "y_m", "z_m"), xyz, strict=True):
            msg = problem(c, float(v), "position_m", ranges)
            if msg is not None:
                raise MeasurementFileError(
                    f"experiment {exp_id!r}, link {link} marker {marker}: {msg} (a robot of "
                    "this kind is well under 2 m; a tracker exporting mm?)",
                    source=src,
                    row=row,
                    field=c,
                )
        frame_data = data.setdefault(frame, {})
        first_row.setdefault(frame, row)
        m = slot[(link, marker)]
        if m in frame_data:
            raise MeasurementFileError(
                f"frame {frame}, link {link}, marker {marker} appears twice",
                source=src,
                row=row,
                field="marker",
            )
        frame_data[m] = xyz
    frames = np.array(sorted(data), dtype=np.int64)
    out = np.empty((frames.size, len(markers), 3))
    for f_i, frame in enumerate(frames):
        got = data[int(frame)]
        for m in range(len(markers)):
            if m not in got:
                raise MeasurementFileError(
                    f"frame {frame} lacks link {markers.link[m]} marker {markers.index[m]} "
                    "(every frame lists every declared marker; drop frames with lost markers)",
                    source=src,
                    row=first_row[int(frame)],
                    field="link",
                )
            out[f_i, m] = got[m]
    return frames, out, times.array(frames)


def _read_angles(
    path: Path, n: int, *, need_time: bool = False
) -> tuple[NDArray[np.int64], FloatArray, FloatArray | None]:
    src = str(path)
    times = _FrameTimes(src, need_time)
    data: dict[int, dict[int, float]] = {}
    first_row: dict[int, int] = {}
    for row, rec in _rows(path, ANGLE_COLUMNS, (TIME_COLUMN,)):
        frame = _parse_int(rec["frame"], src, row, "frame")
        times.add(frame, rec, row)
        joint = _parse_int(rec["joint"], src, row, "joint")
        if not 1 <= joint <= n:
            raise MeasurementFileError(
                f"joint {joint} does not exist; the robot has joints 1..{n}",
                source=src,
                row=row,
                field="joint",
            )
        theta = _parse_float(rec["theta_deg"], src, row, "theta_deg")
        msg = problem("theta_deg", theta, "joint_angle_deg")
        if msg is not None:
            raise MeasurementFileError(msg, source=src, row=row, field="theta_deg")
        got = data.setdefault(frame, {})
        first_row.setdefault(frame, row)
        if joint in got:
            raise MeasurementFileError(
                f"frame {frame}, joint {joint} appears twice", source=src, row=row, field="joint"
            )
        got[joint] = math.radians(theta)
    frames = np.array(sorted(data), dtype=np.int64)
    out = np.empty((frames.size, n))
    for f_i, frame in enumerate(frames):
        got = data[int(frame)]
        for j in range(1, n + 1):
            if j not in got:
                raise MeasurementFileError(
                    f"frame {frame} lacks joint {j} (every frame lists joints 1..{n})",
                    source=src,
                    row=first_row[int(frame)],
                    field="joint",
                )
            out[f_i, j - 1] = got[j]
    return frames, out, times.array(frames)


def _check_snap_times(
    e: ExperimentSpec, time_s: FloatArray | None, frames: NDArray[np.int64], src: str
) -> None:
    """A snap's time stamps keep to its rate (no interval under MIN_INTERVAL_FRACTION of
    1 / rate_hz) and reach past the unlock."""
    if e.rate_hz is None or e.snap is None or time_s is None:  # pragma: no cover - validated
        raise MeasurementFileError(
            f"experiment {e.id!r}: a snap needs rate_hz, snap, time_s", source=src
        )
    dt = np.diff(time_s)
    short = np.flatnonzero(dt < MIN_INTERVAL_FRACTION / e.rate_hz)
    if short.size:
        i = int(short[0])
        raise MeasurementFileError(
            f"experiment {e.id!r}: frames {int(frames[i])} and {int(frames[i + 1])} are "
            f"{dt[i] * 1e3:.4g} ms apart, under half the frame interval of rate_hz "
            f"{e.rate_hz:g} Hz ({1e3 / e.rate_hz:.4g} ms); is rate_hz the tracker's rate, "
            "time_s in seconds?",
            source=src,
            field=TIME_COLUMN,
        )
    if time_s[-1] <= e.snap.at_s:
        raise MeasurementFileError(
            f"experiment {e.id!r}: the last frame's time stamp {time_s[-1]:.6g} s is not "
            f"after the unlock (snap.at_s = {e.snap.at_s:g} s); the series must record the snap",
            source=src,
            field=TIME_COLUMN,
        )


def _check_plausible(
    spec: MeasurementSpec, robot: Robot, src: str, line: Callable[..., int | None]
) -> None:
    """Marker offsets, tensions, payloads and lock angles of ``experiments.yaml`` within
    their plausible ranges (:mod:`rtrkit.model.plausible`, the robot's overrides applied);
    every problem at once."""
    rg = robot.ranges
    found: list[tuple[int | None, str, str]] = []

    def chk(loc: tuple[Any, ...], name: str, v: float, key: str) -> None:
        msg = problem(name, v, key, rg)
        if msg is not None:
            found.append((line(*loc), _loc_text(loc), msg))

    for link, offsets in spec.markers.items():
        for i, off in enumerate(offsets):
            for c, v in zip("xyz", off, strict=False):
                chk(("markers", link, i), f"marker offset {c}", v, "position_m")
    for i, e in enumerate(spec.experiments):
        for name, t in e.tension_n.items():
            chk(("experiments", i, "tension_n", name), f"tension {name}", t, "tension_n")
        for j, a in e.locked.items():
            chk(("experiments", i, "locked", j), f"lock angle of joint {j}", a, "joint_angle_deg")
        if e.payload is not None:
            chk(
                ("experiments", i, "payload", "mass_kg"), "mass_kg", e.payload.mass_kg, "payload_kg"
            )
            for c, v in zip("xyz", e.payload.pulley_m, strict=False):
                chk(("experiments", i, "payload", "pulley_m"), f"pulley {c}", v, "position_m")
    if len(found) == 1:
        row, field, msg = found[0]
        raise MeasurementFileError(msg, source=src, row=row, field=field)
    if found:
        body = "\n".join(
            f"  {'' if r is None else f'row {r}, '}field {f}: {m}" for r, f, m in found
        )
        raise MeasurementFileError(f"{len(found)} problems:\n{body}", source=src)


def load_measurements(folder: str | Path) -> Measurements:
    """Read and validate a measurement folder (see the module docstring)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise MeasurementFileError(
            f"not a folder; give the folder that holds {EXPERIMENTS_FILE}", source=str(folder)
        )
    ypath = folder / EXPERIMENTS_FILE
    src = str(ypath)
    spec, root = _read_spec(ypath)

    def line(*loc: Any) -> int | None:
        return _yaml_line(root, loc)

    robot_ref = spec.robot
    candidate = ypath.parent / robot_ref
    try:
        robot = Robot.load(candidate if candidate.is_file() else robot_ref)
    except RobotFileError as exc:
        raise MeasurementFileError(
            f"robot {robot_ref!r}: {exc}", source=src, row=line("robot"), field="robot"
        ) from None
    n = robot.n_joints
    for link in spec.markers:
        if not 0 <= link <= n:
            raise MeasurementFileError(
                f"link {link} does not exist; {robot.name} has links 0 (base)..{n}",
                source=src,
                row=line("markers", link),
                field=f"markers.{link}",
            )
    links = sorted(spec.markers)
    markers = MarkerSet(
        link=np.array([lk for lk in links for _ in spec.markers[lk]], dtype=np.int64),
        index=np.array([i for lk in links for i in range(len(spec.markers[lk]))], dtype=np.int64),
        offset_m=np.array([v for lk in links for v in spec.markers[lk]], dtype=float).reshape(
            -1, 3
        ),
    )
    _check_plausible(spec, robot, src, line)
    tracker = None
    if spec.tracker_to_base != "estimate":
        tracker = _tracker_matrix(spec.tracker_to_base, src, line("tracker_to_base"))
    uses_markers = any(e.markers_csv is not None for e in spec.experiments)
    if uses_markers:
        missing = [lk for lk in range(1, n + 1) if lk not in spec.markers]
        if missing:
            raise MeasurementFileError(
                f"link {missing[0]} has no markers; every link 1..{n} needs at least one for "
                "the joint angles to be determined",
                source=src,
                row=line("markers"),
                field="markers",
            )
        if tracker is None:
            base = markers.offset_m[markers.base]
            if base.shape[0] < 3 or np.linalg.matrix_rank(base - base.mean(axis=0), tol=1e-6) < 2:
                raise MeasurementFileError(
                    f"{base.shape[0]} base (link 0) markers; tracker_to_base: estimate needs "
                    ">= 3 markers on link 0 that are not on one line",
                    source=src,
                    row=line("markers", 0) or line("markers"),
                    field="markers.0",
                )
    seen: set[str] = set()
    for i, e in enumerate(spec.experiments):
        where_i = {"source": src, "row": line("experiments", i), "field": f"experiments[{i}]"}
        if e.id in seen:
            raise MeasurementFileError(
                f"experiment id {e.id!r} appears twice; ids must be unique",
                source=src,
                row=line("experiments", i, "id"),
                field=f"experiments[{i}].id",
            )
        seen.add(e.id)
        if (e.markers_csv is None) == (e.angles_csv is None):
            raise MeasurementFileError(
                f"experiment {e.id!r}: give exactly one of markers_csv and angles_csv",
                **where_i,  # type: ignore[arg-type]
            )
    experiments = []
    for i, e in enumerate(spec.experiments):
        locked = np.zeros(n, dtype=bool)
        theta_lock = np.zeros(n)
        for j, a in e.locked.items():
            where = dict(
                source=src,
                row=line("experiments", i, "locked", j),
                field=f"experiments[{i}].locked.{j}",
            )
            if not 1 <= j <= n:
                raise MeasurementFileError(
                    f"joint {j} does not exist; {robot.name} has joints 1..{n}",
                    **where,  # type: ignore[arg-type]
                )
            lim = math.degrees(float(robot.limit_rad[j - 1]))
            if abs(a) > lim + 1e-9:
                raise MeasurementFileError(
                    f"lock angle {a}° is beyond joint {j}'s limit ±{lim:.4g}°",
                    **where,  # type: ignore[arg-type]
                )
            locked[j - 1] = True
            theta_lock[j - 1] = math.radians(a)
        snap_kw: dict[str, Any] = {}
        if e.snap is not None:
            for j in e.snap.unlock:
                where = dict(
                    source=src,
                    row=line("experiments", i, "snap", "unlock"),
                    field=f"experiments[{i}].snap.unlock",
                )
                if not 1 <= j <= n:
                    raise MeasurementFileError(
                        f"joint {j} does not exist; {robot.name} has joints 1..{n}",
                        **where,  # type: ignore[arg-type]
                    )
                if j not in e.locked:
                    raise MeasurementFileError(
                        f"experiment {e.id!r} unlocks joint {j}, which its locked set does not "
                        f"hold; give its angle before the snap under locked (locked: {{{j}: 0.0}})",
                        **where,  # type: ignore[arg-type]
                    )
            disp = np.full(4, np.nan)
            for k, t in enumerate(TENDON_NAMES):
                if t in e.snap.displacement_m:
                    disp[k] = e.snap.displacement_m[t]
            snap_kw = dict(
                kind="snap",
                rate_hz=float(e.rate_hz or 0.0),
                unlock=tuple(j - 1 for j in e.snap.unlock),
                unlock_at_s=float(e.snap.at_s),
                displacement_m=disp,
            )
        tension = np.array([e.tension_n.get(t, 0.0) for t in TENDON_NAMES])
        payload = None
        if e.payload is not None:
            payload = Payload(e.payload.mass_kg, tuple(e.payload.pulley_m))  # type: ignore[arg-type]
        path = folder / e.csv_name
        snap = e.kind == "snap"
        xyz = ang = None
        if e.markers_csv is not None:
            frames, xyz, time_s = _read_markers(path, markers, e.id, robot.ranges, need_time=snap)
        else:
            frames, ang, time_s = _read_angles(path, n, need_time=snap)
        if snap:
            _check_snap_times(e, time_s, frames, str(path))
        experiments.append(
            Experiment(
                e.id,
                locked,
                theta_lock,
                tension,
                payload,
                str(path),
                frames,
                xyz,
                ang,
                time_s=time_s,
                **snap_kw,
            )
        )
    return Measurements(
        folder,
        robot,
        markers,
        tracker,
        tuple(x for x in experiments if not x.is_snap),
        tuple(x for x in experiments if x.is_snap),
    )
