"""External loads whose direction depends on the posture: a payload over a fixed pulley.

The paper's static experiments (its Table III) hang a payload of mass m from the tip by a
cable that runs over a fixed pulley. docs/model.md#loads: the cable pulls the tip point p with
magnitude W = m·g along the unit vector from the tip towards the pulley point P (base
frame),

    F(θ) = W (P − p(θ)) / |P − p(θ)|.

The direction follows the posture, so this is neither a world-fixed nor a tip-fixed force.
The paper finds the resting direction by an outer iteration (fix the direction, solve,
update it); rtrkit solves it exactly inside the Newton solve: the force is evaluated at
the current tip and its derivative

    ∂F/∂θ_m = (W / |P − p|) (u uᵀ − I) (ω_m × (p − o_m)),    u = (P − p)/|P − p|,

enters the analytic Jacobian (the compiled kernel, :mod:`rtrkit.model._loads_kernel`).
The pulley is ideal (frictionless, a point) and the cable taut and massless, so the
tension is W everywhere along it. A tip on the pulley has no cable direction: the force is
then taken as zero (the solve cannot reach it in practice: the pulley lies off the robot).

See docs/statics.md ("Payload over a pulley").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import CommandError

FloatArray = NDArray[np.float64]

#: Standard gravity (m/s²), the default of :class:`Payload`.
G_STANDARD = 9.80665

__all__ = ["G_STANDARD", "Payload", "payload_force"]


@dataclass(frozen=True)
class Payload:
    """A mass hung by a cable from the tip over a fixed pulley.

    mass_kg: the payload (kg, >= 0); pulley_m (3,): the pulley point in the base frame
    (m); g_m_s2: the magnitude of gravity (m/s², default standard gravity).
    """

    mass_kg: float
    pulley_m: tuple[float, float, float]
    g_m_s2: float = G_STANDARD

    def __post_init__(self) -> None:
        m = float(self.mass_kg)
        if not math.isfinite(m) or m < 0:
            raise CommandError(f"payload mass_kg: {self.mass_kg!r}; it must be >= 0 kg")
        try:
            p = np.asarray(self.pulley_m, dtype=float)
        except (TypeError, ValueError):
            raise CommandError(
                f"payload pulley_m: {self.pulley_m!r} is not three numbers x, y, z (m)"
            ) from None
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise CommandError(
                f"payload pulley_m: {self.pulley_m!r}; give three finite numbers x, y, z (m)"
            )
        g = float(self.g_m_s2)
        if not math.isfinite(g) or g <= 0:
            raise CommandError(f"payload g_m_s2: {self.g_m_s2!r}; it must be > 0 m/s²")
        object.__setattr__(self, "mass_kg", m)
        object.__setattr__(self, "pulley_m", (float(p[0]), float(p[1]), float(p[2])))
        object.__setattr__(self, "g_m_s2", g)

    @classmethod
    def from_weight(cls, weight_n: float, pulley_m: ArrayLike) -> Payload:
        """The payload whose weight is ``weight_n`` (N) under standard gravity."""
        p = np.asarray(pulley_m, dtype=float)
        return cls(float(weight_n) / G_STANDARD, (float(p[0]), float(p[1]), float(p[2])))

    @property
    def weight_n(self) -> float:
        """m·g, the cable tension (N)."""
        return self.mass_kg * self.g_m_s2

    def force_n(self, tip_m: ArrayLike) -> FloatArray:
        """The cable's pull on the tip (..., 3) for tip positions (..., 3), base frame."""
        return payload_force(tip_m, self.pulley_m, self.weight_n)

    def packed(self) -> FloatArray:
        """``[P_x, P_y, P_z, W]`` (4,), the kernel's layout."""
        return np.array([*self.pulley_m, self.weight_n])

    def to_dict(self) -> dict[str, Any]:
        return {
            "mass_kg": self.mass_kg,
            "pulley_m": list(self.pulley_m),
            "g_m_s2": self.g_m_s2,
            "weight_n": self.weight_n,
        }


def payload_force(tip_m: ArrayLike, pulley_m: ArrayLike, weight_n: float) -> FloatArray:
    """``W (P − p)/|P − p|`` (..., 3) for tips (..., 3); zero where the tip is on P."""
    p = np.asarray(tip_m, dtype=float)
    d = np.asarray(pulley_m, dtype=float) - p
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(dist >= 1e-12, d / dist, 0.0)
    return np.asarray(float(weight_n) * u)
