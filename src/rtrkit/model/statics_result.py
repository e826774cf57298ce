"""The result of one static equilibrium (:func:`rtrkit.model.statics.solve`): the solved
angles and tensions, the tip pose, the residual, the stability verdict, the active stops
and slack tendons, and every input that produced it (read-only arrays).

Only the angles, tensions, residual and status are made by the solve itself; the other
fields (the stiffness eigenvalues and stability, the tip pose, the segment tensions, the
stops and slack tendons, the input arrays) are computed from the solve's packed problem
on first access and then kept, so a loop that reads ``theta_rad`` alone does not pay for
them. Their values are those an eager computation would give (the same code, on the
same inputs); ``repr``, ``==``, pickling and :meth:`StaticsResult.to_dict` compute them
all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.loads import Payload
from rtrkit.model.robot import TENDON_NAMES

FloatArray = NDArray[np.float64]
__all__ = ["StaticsResult"]


def _ro(a: ArrayLike, dtype: Any = float) -> NDArray[Any]:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


class _Source(Protocol):
    """What a result's lazy fields are computed from (:mod:`rtrkit.model.statics`)."""

    def derive(self, name: str) -> dict[str, Any]:
        """The value of field ``name`` and of those computed with it, by name."""
        ...


class _Lazy:
    """A field computed from the result's ``_source`` on first access, then kept in the
    instance (a non-data descriptor: the kept value shadows it; frozen: nothing else
    writes it)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        if obj is None:
            return self
        source = obj.__dict__.get("_source")
        if source is None:
            raise AttributeError(f"StaticsResult.{self.name}: this result has no source")
        obj.__dict__.update(source.derive(self.name))
        return obj.__dict__[self.name]


#: the fields computed on first access (module docstring)
LAZY_FIELDS = (
    "segment_tension_n",
    "displacement_m",
    "tip_position_m",
    "tip_z_axis",
    "stable",
    "stiffness_eigenvalues",
    "at_stop",
    "slack",
    "locked",
    "theta_lock_rad",
    "controlled",
    "tip_force_n",
    "gravity_m_s2",
    "link_mass_kg",
    "motion_sign",
    "stop_moment_nm",
)


@dataclass(frozen=True)
class StaticsResult:
    """One static equilibrium and what produced it.

    theta_rad (n,); tension_n (4,) motor-side tensions t1..t4 (solved for
    displacement-controlled tendons, 0 when slack); segment_tension_n (4, n) tension of each
    tendon in the segment crossing each joint; displacement_m (4,) motor displacement
    (the commanded one for displacement-controlled tendons, the taut-path one otherwise);
    tip_position_m (3,), tip_z_axis (3,) in the base frame; residual_nm the largest
    equation residual (N·m; length equations scaled by mean K / r); stiffness_eigenvalues
    (real parts, N·m/rad) of the reduced stiffness; at_stop 1-based joints resting on a
    stop, stop_moment_nm (n,) the moment each stop supplies; slack the tendon names that
    went slack. The remaining fields are the inputs. Made by
    :func:`rtrkit.model.statics.solve`; the fields named in :data:`LAZY_FIELDS` are
    computed on first access (module docstring).
    """

    theta_rad: FloatArray
    tension_n: FloatArray
    segment_tension_n: FloatArray = field(init=False)
    displacement_m: FloatArray = field(init=False)
    tip_position_m: FloatArray = field(init=False)
    tip_z_axis: FloatArray = field(init=False)
    residual_nm: float
    converged: bool
    stable: bool = field(init=False)
    stiffness_eigenvalues: tuple[float, ...] = field(init=False)
    at_stop: tuple[int, ...] = field(init=False)
    slack: tuple[str, ...] = field(init=False)
    iterations: int
    mu: float
    tol: float
    force_frame: str
    locked: NDArray[np.bool_] = field(init=False, repr=False)
    theta_lock_rad: FloatArray = field(init=False, repr=False)
    controlled: tuple[str, ...] = field(init=False)
    tip_force_n: FloatArray = field(init=False, repr=False)
    gravity_m_s2: FloatArray = field(init=False, repr=False)
    link_mass_kg: FloatArray = field(init=False, repr=False)
    motion_sign: NDArray[np.int8] = field(init=False, repr=False)
    stop_moment_nm: FloatArray = field(init=False, repr=False)
    status: str = "converged"
    payload: Payload | None = field(default=None, repr=False)
    _source: _Source | None = field(default=None, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        """Every lazy field computed, the source left behind (pickle, copy)."""
        for name in LAZY_FIELDS:
            getattr(self, name)
        return {**self.__dict__, "_source": None}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    @property
    def payload_force_n(self) -> FloatArray:
        """The payload cable's pull on the tip at this equilibrium (3,), base frame."""
        if self.payload is None:
            return np.zeros(3)
        return self.payload.force_n(self.tip_position_m)

    @property
    def theta_deg(self) -> FloatArray:
        return np.degrees(self.theta_rad)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (issue 3's keys; angles in degrees, joints 1-based)."""
        names = TENDON_NAMES
        return {
            "theta_deg": [float(v) for v in self.theta_deg],
            "locked": [bool(v) for v in self.locked],
            "tension_n": {k: float(v) for k, v in zip(names, self.tension_n, strict=True)},
            "segment_tension_n": {
                k: [float(x) for x in row]
                for k, row in zip(names, self.segment_tension_n, strict=True)
            },
            "displacement_m": {
                k: float(v) for k, v in zip(names, self.displacement_m, strict=True)
            },
            "tip_position_m": [float(v) for v in self.tip_position_m],
            "tip_z_axis": [float(v) for v in self.tip_z_axis],
            "residual_nm": float(self.residual_nm),
            "converged": bool(self.converged),
            "stable": bool(self.stable),
            "stiffness_eigenvalues_nm_per_rad": [float(v) for v in self.stiffness_eigenvalues],
            "at_stop": list(self.at_stop),
            "stop_moment_nm": [float(v) for v in self.stop_moment_nm],
            "slack": list(self.slack),
            "displacement_controlled": list(self.controlled),
            "iterations": int(self.iterations),
            "mu": float(self.mu),
            "tol": float(self.tol),
            "force_frame": self.force_frame,
            "tip_force_n": [float(v) for v in self.tip_force_n],
            "gravity_m_s2": [float(v) for v in self.gravity_m_s2],
            "motion_sign": {k: int(v) for k, v in zip(names, self.motion_sign, strict=True)},
            "status": self.status,
            "payload": None
            if self.payload is None
            else {
                **self.payload.to_dict(),
                "force_n": [float(v) for v in self.payload_force_n],
            },
        }


for _name in LAZY_FIELDS:
    setattr(StaticsResult, _name, _Lazy(_name))
del _name
