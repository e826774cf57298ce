"""The result of one routed equilibrium (:func:`rtrkit.model.routed_statics.solve_routed`):
angles, tensions per tendon and per crossed joint, stops, locks, slack tendons, stability,
and what produced it (tolerance, residual, iterations, μ, motion signs; read-only arrays)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
__all__ = ["RoutedStaticsResult"]


def _ro(a: ArrayLike, dtype: Any = float) -> NDArray[Any]:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class RoutedStaticsResult:
    """One equilibrium of routed tendons and what produced it.

    theta_rad (N,); tension_n (M,) motor side, named ``tendon_names``; segment_tension_n
    (M, N) (0 beyond a tendon's end); tip_position_m (3,) base frame; residual_nm max |r|
    over the free joints not at a stop; at_stop 1-based joints on a stop, stop_moment_nm
    (N,) the moment each stop supplies (0 elsewhere); lock_moment_nm (N,) what each rigid
    lock carries; stiffness_eigenvalues (N·m/rad) of the symmetric part of ∂r/∂θ over the
    free joints not at a stop (restricted to the motions that keep taut
    displacement-controlled tendons at their length), ``stable`` iff all > 0;
    displacement_m (M,) each tendon's motor displacement (commanded for the controlled
    ones, the path's otherwise); controlled, slack: tendon names; method: how it was
    found ("newton"; "newton after minimisation" when Newton from the start failed and
    started again from the frictionless potential's minimiser; "... and μ continuation").
    """

    theta_rad: FloatArray
    tension_n: FloatArray
    tendon_names: tuple[str, ...]
    segment_tension_n: FloatArray
    tip_position_m: FloatArray
    residual_nm: float
    converged: bool
    iterations: int
    tol: float
    mu: float
    motion_sign: FloatArray
    at_stop: tuple[int, ...]
    stop_moment_nm: FloatArray
    lock_moment_nm: FloatArray
    stiffness_eigenvalues: tuple[float, ...]
    stable: bool
    locked: NDArray[np.bool_] = field(repr=False)
    rigid: NDArray[np.bool_] = field(repr=False)
    tip_force_n: FloatArray = field(repr=False)
    force_frame: str = "world"
    displacement_m: FloatArray = field(default_factory=lambda: _ro(np.zeros(0)), repr=False)
    controlled: tuple[str, ...] = ()
    slack: tuple[str, ...] = ()
    method: str = "newton"

    @property
    def theta_deg(self) -> FloatArray:
        return np.degrees(self.theta_rad)

    @property
    def free_mask(self) -> NDArray[np.bool_]:
        """(N,) joints that are neither rigidly locked nor resting on a stop."""
        mask = ~self.rigid.copy()
        for j in self.at_stop:
            mask[j - 1] = False
        return mask

    def to_dict(self) -> dict[str, Any]:
        names = self.tendon_names
        return {
            "theta_deg": [float(v) for v in self.theta_deg],
            "tension_n": {k: float(v) for k, v in zip(names, self.tension_n, strict=True)},
            "tip_position_m": [float(v) for v in self.tip_position_m],
            "residual_nm": float(self.residual_nm),
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "tol": float(self.tol),
            "mu": float(self.mu),
            "motion_sign": {k: int(v) for k, v in zip(names, self.motion_sign, strict=True)},
            "at_stop": list(self.at_stop),
            "stop_moment_nm": [float(v) for v in self.stop_moment_nm],
            "lock_moment_nm": [float(v) for v in self.lock_moment_nm],
            "stiffness_eigenvalues_nm_per_rad": [float(v) for v in self.stiffness_eigenvalues],
            "stable": bool(self.stable),
            "locked": [bool(v) for v in self.locked],
            "force_frame": self.force_frame,
            "tip_force_n": [float(v) for v in self.tip_force_n],
            "displacement_m": {
                k: float(v) for k, v in zip(names, self.displacement_m, strict=True)
            },
            "displacement_controlled": list(self.controlled),
            "slack": list(self.slack),
            "method": self.method,
        }
