"""Tracker-to-base registration: the rigid transform from the base (link-0) markers.

Given K pairs of a marker's tracker-frame position ``x_i`` and its known base-frame offset
``b_i`` (docs/model.md#measurements: ``x_base = R · x_tracker + t``), the least-squares rigid transform

    min_{R ∈ SO(3), t} Σ_i |R x_i + t − b_i|²

is Kabsch's (Umeyama's without scale): with the centroids x̄, b̄ and the cross-covariance
``H = Σ (x_i − x̄)(b_i − b̄)ᵀ = U S Vᵀ``, ``R = V diag(1, 1, det(V Uᵀ)) Uᵀ`` (the sign
term keeps R a rotation, not a reflection) and ``t = b̄ − R x̄``. The residual (RMS and
largest marker distance after the transform) is reported with the transform: it is the
tracker's noise plus any error in the declared base offsets. So is the covariance of the
estimate (as a small base-side twist, σ² (AᵀA)⁻¹ with A the twist Jacobian of the base
points, σ² pooled from the residual): the registration error is shared by every frame of
every experiment, and the calibration carries it into the angles' covariance. All frames of all marker
experiments are pooled (the tracker and the base stay put during a session; one
registration per folder). Needs three or more base markers not on one line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.analysis.calibration.errors import CalibrationError

FloatArray = NDArray[np.float64]

__all__ = ["Registration", "kabsch", "to_base", "twist_jacobian"]


@dataclass(frozen=True)
class Registration:
    """``T_base_tracker`` (4, 4) and its residual over ``n_points`` marker observations:
    residual_rms_m, residual_max_m (m). ``estimated``: False when the file gave the matrix.
    cov_twist (6, 6): covariance of the estimate's error as a small base-side twist (ω, v),
    ``x_base ↦ x_base + ω × x_base + v``, from the linearised fit and the noise pooled from
    its residual; None for a given (not estimated) transform."""

    T_base_tracker: FloatArray
    residual_rms_m: float
    residual_max_m: float
    n_points: int
    estimated: bool = True
    cov_twist: FloatArray | None = None

    @property
    def rotation(self) -> FloatArray:
        return self.T_base_tracker[:3, :3]

    @property
    def translation_m(self) -> FloatArray:
        return self.T_base_tracker[:3, 3]

    def to_dict(self) -> dict[str, object]:
        return {
            "T_base_tracker": self.T_base_tracker.tolist(),
            "residual_rms_m": self.residual_rms_m,
            "residual_max_m": self.residual_max_m,
            "n_points": self.n_points,
            "estimated": self.estimated,
        }


def to_base(T_base_tracker: ArrayLike, x_tracker_m: ArrayLike) -> FloatArray:
    """Tracker-frame points (..., 3) in the base frame: ``R x + t``."""
    t = np.asarray(T_base_tracker, dtype=float)
    x = np.asarray(x_tracker_m, dtype=float)
    return np.asarray(x @ t[:3, :3].T + t[:3, 3])


def kabsch(x_tracker_m: ArrayLike, b_base_m: ArrayLike) -> Registration:
    """The rigid ``T_base_tracker`` that best maps points ``x_tracker_m`` (K, 3) onto
    ``b_base_m`` (K, 3), with its residual."""
    x = np.asarray(x_tracker_m, dtype=float).reshape(-1, 3)
    b = np.asarray(b_base_m, dtype=float).reshape(-1, 3)
    if x.shape != b.shape:
        raise CalibrationError(
            f"registration: {x.shape[0]} tracker points, {b.shape[0]} base points"
        )
    if x.shape[0] < 3 or np.linalg.matrix_rank(b - b.mean(axis=0), tol=1e-9) < 2:
        raise CalibrationError("registration needs >= 3 base markers that are not on one line")
    xc, bc = x.mean(axis=0), b.mean(axis=0)
    h = (x - xc).T @ (b - bc)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = bc - rot @ xc
    dist = np.linalg.norm(to_base(t, x) - b, axis=1)
    # linearised: a twist (ω, v) moves each predicted point by ω × b + v = [−[b]×, I] ξ
    a = twist_jacobian(b).reshape(-1, 6)
    dof = a.shape[0] - 6
    sigma2 = float(np.sum(dist**2) / dof) if dof > 0 else 0.0
    return Registration(
        T_base_tracker=t,
        residual_rms_m=float(np.sqrt(np.mean(dist**2))),
        residual_max_m=float(dist.max()),
        n_points=int(x.shape[0]),
        cov_twist=np.asarray(sigma2 * np.linalg.inv(a.T @ a), dtype=float),
    )


def twist_jacobian(p_m: ArrayLike) -> FloatArray:
    """∂(ω × p + v)/∂(ω, v) = [−[p]×, I] for points (..., 3): (..., 3, 6)."""
    p = np.asarray(p_m, dtype=float)
    out = np.zeros((*p.shape[:-1], 3, 6))
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    # −[p]× = [[0, z, −y], [−z, 0, x], [y, −x, 0]]
    out[..., 0, 1], out[..., 0, 2] = z, -y
    out[..., 1, 0], out[..., 1, 2] = -z, x
    out[..., 2, 0], out[..., 2, 1] = y, -x
    out[..., 0, 3] = out[..., 1, 4] = out[..., 2, 5] = 1.0
    return out
