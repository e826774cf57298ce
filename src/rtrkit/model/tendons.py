"""Tendon geometry: per-joint lengths, their inverses, totals and motor displacements.

Conventions (docs/model.md#holes, #tendon-lengths): tendon holes at radius ``r`` in every link frame,
t1 (0, +r), t2 (0, -r), t3 (+r, 0), t4 (-r, 0). Across one joint of angle θ, a
tendon's length is the distance from its hole on link n-1 (at z = -d3 below the
joint axis) to its hole on link n (at z = d1 above it, rotated by θ).

Per joint there are three closed forms (the paper's ``l1``, ``l2``, ``l3``):

* lengthening form (t1 on x-joints, t4 on y-joints)::

      f+(θ) = sqrt((d3 + d1 cosθ + r sinθ)² + (d1 sinθ − r cosθ + r)²)

* shortening form (t2 on x-joints, t3 on y-joints): ``f−(θ) = f+(−θ)``
* on-axis form (the other group's tendons): ``f0(θ) = sqrt(d1² + d3² + 2 d1 d3 cosθ)``

All functions are pure and vectorised; shapes are given as ``(...)`` for any
leading batch shape.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import DomainError
from rtrkit.model.robot import TENDON_NAMES, Robot

FloatArray = NDArray[np.float64]

#: FORM[axis, tendon]: +1 lengthening form, -1 shortening form, 0 on-axis form.
FORM = np.array([[+1, -1, 0, 0], [0, 0, -1, +1]], dtype=np.int64)
FORM.setflags(write=False)

#: Hole (x, y) of each tendon in its link frame, in units of r.  Shape (4, 2).
HOLE_XY_UNIT = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])
HOLE_XY_UNIT.setflags(write=False)

#: Group (axis index) each tendon drives: t1, t2 bend x-joints; t3, t4 bend y-joints.
TENDON_GROUP = np.array([0, 0, 1, 1], dtype=np.int64)
TENDON_GROUP.setflags(write=False)


def tendon_index(name: str) -> int:
    """0-based index of a tendon name ``t1``..``t4``."""
    try:
        return TENDON_NAMES.index(name.strip().lower())
    except ValueError:
        raise DomainError(f"tendon {name!r} is unknown; valid tendons are t1, t2, t3, t4") from None


# ---- closed forms --------------------------------------------------------------------------


def lengthening_length(theta_rad: ArrayLike, d1: float, d3: float, r: float) -> FloatArray:
    """``f+(θ)``, the t1 form on x-joints (t4 on y-joints). Shape of ``theta_rad``."""
    t = np.asarray(theta_rad, dtype=float)
    c, s = np.cos(t), np.sin(t)
    return np.sqrt((d3 + d1 * c + r * s) ** 2 + (d1 * s - r * c + r) ** 2)


def shortening_length(theta_rad: ArrayLike, d1: float, d3: float, r: float) -> FloatArray:
    """``f−(θ)``, the t2 form on x-joints (t3 on y-joints). Shape of ``theta_rad``."""
    t = np.asarray(theta_rad, dtype=float)
    c, s = np.cos(t), np.sin(t)
    return np.sqrt((d3 + d1 * c - r * s) ** 2 + (d1 * s + r * c - r) ** 2)


def on_axis_length(theta_rad: ArrayLike, d1: float, d3: float) -> FloatArray:
    """``f0(θ)``, the length of a tendon whose holes lie on the joint axis."""
    t = np.asarray(theta_rad, dtype=float)
    return np.sqrt(d1 * d1 + d3 * d3 + 2.0 * d1 * d3 * np.cos(t))


def _lengthening_derivative(theta: FloatArray, d1: float, d3: float, r: float) -> FloatArray:
    c, s = np.cos(theta), np.sin(theta)
    u = d3 + d1 * c + r * s
    v = d1 * s - r * c + r
    # d(u² + v²)/dθ = 2u(−d1 s + r c) + 2v(d1 c + r s);  d f/dθ = that / (2 f)
    return (u * (-d1 * s + r * c) + v * (d1 * c + r * s)) / np.sqrt(u * u + v * v)


def _on_axis_derivative(theta: FloatArray, d1: float, d3: float) -> FloatArray:
    return -d1 * d3 * np.sin(theta) / np.sqrt(d1 * d1 + d3 * d3 + 2.0 * d1 * d3 * np.cos(theta))


def form_length(
    theta_rad: ArrayLike, form: ArrayLike, d1: float, d3: float, r: float
) -> FloatArray:
    """Length for a per-element form code (+1, -1, 0); broadcasts ``theta_rad`` with ``form``."""
    t = np.asarray(theta_rad, dtype=float)
    f = np.asarray(form)
    signed = lengthening_length(np.where(f == 0, 0.0, f * t), d1, d3, r)
    return np.where(f == 0, on_axis_length(t, d1, d3), signed)


def form_length_derivative(
    theta_rad: ArrayLike, form: ArrayLike, d1: float, d3: float, r: float
) -> FloatArray:
    """``d l / d θ`` for a per-element form code; analytic."""
    t = np.asarray(theta_rad, dtype=float)
    f = np.asarray(form)
    signed = f * _lengthening_derivative(np.where(f == 0, 0.0, f * t), d1, d3, r)
    return np.where(f == 0, _on_axis_derivative(t, d1, d3), signed)


def joint_tendon_lengths(
    theta_rad: ArrayLike, axis_index: ArrayLike, d1: float, d3: float, r: float
) -> FloatArray:
    """Closed-form length of every tendon across every joint.

    theta_rad: (..., n_joints); axis_index: (n_joints,). Returns (..., n_joints, 4).
    """
    t = np.asarray(theta_rad, dtype=float)[..., None]
    forms = FORM[np.asarray(axis_index)]  # (n_joints, 4)
    return form_length(t, forms, d1, d3, r)


def joint_tendon_length_derivatives(
    theta_rad: ArrayLike, axis_index: ArrayLike, d1: float, d3: float, r: float
) -> FloatArray:
    """``∂ l_{n,k} / ∂ θ_n``, shape (..., n_joints, 4)."""
    t = np.asarray(theta_rad, dtype=float)[..., None]
    forms = FORM[np.asarray(axis_index)]
    return form_length_derivative(t, forms, d1, d3, r)


def joint_tendon_lengths_geometric(
    theta_rad: ArrayLike, axis_index: ArrayLike, d1: float, d3: float, r: float
) -> FloatArray:
    """Hole-to-hole length of every tendon across every joint, from the frames.

    Independent of the closed forms: builds each hole's position explicitly. Shape
    (..., n_joints, 4).
    """
    t = np.asarray(theta_rad, dtype=float)
    ax = np.asarray(axis_index)
    c, s = np.cos(t)[..., None], np.sin(t)[..., None]
    hx = r * HOLE_XY_UNIT[:, 0]
    hy = r * HOLE_XY_UNIT[:, 1]
    # Hole on link n in the joint frame: Rot(a, θ) @ (hx, hy, d1); on link n-1: (hx, hy, -d3).
    is_x = (ax == 0)[:, None]
    # Rot_x: (x, y c - z s, y s + z c); Rot_y: (x c + z s, y, -x s + z c)
    px = np.where(is_x, hx, hx * c + d1 * s)
    py = np.where(is_x, hy * c - d1 * s, hy)
    pz = np.where(is_x, hy * s + d1 * c, -hx * s + d1 * c)
    return np.sqrt((px - hx) ** 2 + (py - hy) ** 2 + (pz + d3) ** 2)


# ---- inverses --------------------------------------------------------------------------------


def _inverse_constants(d1: float, d3: float, r: float) -> tuple[float, float, float]:
    m = d1 * d1 + d3 * d3 + 2.0 * r * r
    a = np.sqrt(4 * d1**2 * d3**2 + 4 * r**4 + 4 * r**2 * d3**2 + 4 * r**2 * d1**2)
    phi = float(np.arcsin((2 * d1 * d3 - 2 * r * r) / a))
    return float(m), float(a), phi


def _asin_arg(length_m: ArrayLike, d1: float, d3: float, r: float, what: str) -> FloatArray:
    m, a, _ = _inverse_constants(d1, d3, r)
    arg = (np.asarray(length_m, dtype=float) ** 2 - m) / a
    bad = ~(np.abs(arg) <= 1.0 + 1e-12)
    if np.any(bad):
        lo = np.sqrt(max(m - a, 0.0))
        hi = np.sqrt(m + a)
        worst = np.asarray(length_m, dtype=float)[bad].ravel()[0]
        raise DomainError(
            f"{what}: length {worst:.6g} m is outside the asin domain of the inverse; "
            f"valid lengths are [{lo:.6g}, {hi:.6g}] m for d1={d1}, d3={d3}, r={r}"
        )
    return np.clip(arg, -1.0, 1.0)


def theta_from_shortening_length(length_m: ArrayLike, d1: float, d3: float, r: float) -> FloatArray:
    """Inverse of :func:`shortening_length`: ``θ = φ − asin((l² − m)/a)`` (the paper's eq.)."""
    _, _, phi = _inverse_constants(d1, d3, r)
    return phi - np.arcsin(_asin_arg(length_m, d1, d3, r, "shortening-form inverse"))


def theta_from_lengthening_length(
    length_m: ArrayLike, d1: float, d3: float, r: float
) -> FloatArray:
    """Inverse of :func:`lengthening_length`: ``θ = asin((l² − m)/a) − φ``."""
    _, _, phi = _inverse_constants(d1, d3, r)
    return np.arcsin(_asin_arg(length_m, d1, d3, r, "lengthening-form inverse")) - phi


def theta_from_form_length(
    length_m: ArrayLike, form: int, d1: float, d3: float, r: float
) -> FloatArray:
    """Inverse for form +1 (lengthening) or -1 (shortening); on-axis has no sign, so refuse it."""
    if form == -1:
        return theta_from_shortening_length(length_m, d1, d3, r)
    if form == +1:
        return theta_from_lengthening_length(length_m, d1, d3, r)
    raise DomainError("an on-axis tendon length does not determine the joint angle's sign")


# ---- whole robot -------------------------------------------------------------------------------


def tendon_lengths(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Total length of each tendon from the base hole plane to link N.

    theta_rad: (..., n_joints). Returns (..., 4), tendons t1..t4.
    """
    per_joint = joint_tendon_lengths(theta_rad, robot.axis_index, robot.d1, robot.d3, robot.r)
    return per_joint.sum(axis=-2)


def straight_lengths(robot: Robot) -> FloatArray:
    """(4,) total tendon lengths of the straight robot: N · L for every tendon."""
    return np.full(4, robot.n_joints * robot.pitch_m)


def displacements(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Motor displacement of each tendon (positive = pulled in), (..., 4)."""
    return straight_lengths(robot) - tendon_lengths(robot, theta_rad)


def displacement_jacobian(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """``∂Δ_k / ∂θ_n``, shape (..., 4, n_joints)."""
    d = joint_tendon_length_derivatives(theta_rad, robot.axis_index, robot.d1, robot.d3, robot.r)
    return -np.swapaxes(d, -1, -2)
