"""The result of one static equilibrium (:func:`rtrkit.model.statics.solve`): the solved
angles and tensions, the tip pose, the residual, the stability verdict, the active stops
and slack tendons, and every input that produced it (read-only arrays)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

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
    went slack. The remaining fields are the inputs.
    """

    theta_rad: FloatArray
    tension_n: FloatArray
    segment_tension_n: FloatArray
    displacement_m: FloatArray
    tip_position_m: FloatArray
    tip_z_axis: FloatArray
    residual_nm: float
    converged: bool
    stable: bool
    stiffness_eigenvalues: tuple[float, ...]
    at_stop: tuple[int, ...]
    slack: tuple[str, ...]
    iterations: int
    mu: float
    tol: float
    force_frame: str
    locked: NDArray[np.bool_] = field(repr=False)
    theta_lock_rad: FloatArray = field(repr=False)
    controlled: tuple[str, ...] = ()
    tip_force_n: FloatArray = field(default_factory=lambda: _ro(np.zeros(3)), repr=False)
    gravity_m_s2: FloatArray = field(default_factory=lambda: _ro(np.zeros(3)), repr=False)
    link_mass_kg: FloatArray = field(default_factory=lambda: _ro(np.zeros(0)), repr=False)
    motion_sign: NDArray[np.int8] = field(
        default_factory=lambda: _ro(np.ones(4), np.int8), repr=False
    )
    stop_moment_nm: FloatArray = field(default_factory=lambda: _ro(np.zeros(0)), repr=False)
    status: str = "converged"
    payload: Payload | None = field(default=None, repr=False)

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
