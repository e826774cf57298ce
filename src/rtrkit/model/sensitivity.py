"""Sensitivity of a static equilibrium to the model's parameters (implicit differentiation).

At an equilibrium the residual vanishes, ``r(θ, T; p) = 0`` (the joint moments of docs/model.md#moment-balance,
:mod:`rtrkit.model.statics`), together with the length equations ``g(θ) = 0`` of the
taut displacement-controlled tendons. Differentiating both with respect to a parameter p
at fixed active set (joints on their stops and rigidly locked joints stay where they are,
slack tendons stay slack):

    [ A  B ] [ dθ/dp ]     [ ∂r/∂p ]
    [ G  0 ] [ dT/dp ] = − [   0   ]

with ``A = ∂r/∂θ`` (the reduced stiffness over the free unknowns), ``B = ∂r/∂T`` and
``G = ∂g/∂θ``: the same matrices the Newton solve uses (:func:`rtrkit.model.linearisation.linearise`). The
right-hand sides are closed forms, per joint j (0-based; ``w_j = Σ_{i=1..j} |θ_i|`` the
friction wrap, ``f_kj = ∂l_kj/∂θ_j``, ``T_kj = T_k exp(−s_k μ w_j)``):

* friction μ:            ``∂r_j/∂μ   = −Σ_k s_k w_j T_kj f_kj``
* free stiffness k_free: ``∂r_j/∂k   = θ_j`` on free joints (``K_j = k``, ``θ0 = 0``)
* tension offset δ_k:    ``∂r_j/∂δ_k = exp(−s_k μ w_j) f_kj`` (a constant added to the
  motor-side tension ``T_k`` of a force-controlled tendon)

This is exact for the equilibrium's own branch (no finite-difference step), costs one
linear solve, and is what :mod:`rtrkit.analysis.calibration` uses for the Jacobian of its
least-squares fit (checked there and in tests against central differences of the solve).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import statics
from rtrkit.model.errors import CommandError
from rtrkit.model.linearisation import linearise
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.tendons import joint_tendon_length_derivatives

FloatArray = NDArray[np.float64]

#: Parameter names :func:`theta_sensitivity` knows.
PARAMETERS = ("mu", "k_free", "offset_t1", "offset_t2", "offset_t3", "offset_t4")

__all__ = ["PARAMETERS", "residual_parameter_derivatives", "theta_sensitivity"]


def residual_parameter_derivatives(
    robot: Robot, result: statics.StaticsResult, names: Sequence[str]
) -> FloatArray:
    """∂r/∂p (n, len(names)) at ``result``'s angles and tensions (N·m per unit of p)."""
    theta = np.asarray(result.theta_rad, dtype=float)
    n = robot.n_joints
    sgn = np.asarray(result.motion_sign, dtype=float)
    wrap = np.concatenate([[0.0], np.cumsum(np.abs(theta[1:]))])  # (n,)
    decay = np.exp(-sgn[None, :] * result.mu * wrap[:, None])  # (n, 4)
    dl = joint_tendon_length_derivatives(theta, robot.axis_index, robot.d1, robot.d3, robot.r)
    tseg = np.asarray(result.tension_n)[None, :] * decay  # (n, 4)
    free = ~np.asarray(result.locked, dtype=bool)
    out = np.zeros((n, len(names)))
    for c, name in enumerate(names):
        if name == "mu":
            out[:, c] = -np.sum(sgn[None, :] * wrap[:, None] * tseg * dl, axis=1)
        elif name == "k_free":
            out[:, c] = np.where(free, theta, 0.0)
        elif name.startswith("offset_") and name[7:] in TENDON_NAMES:
            k = TENDON_NAMES.index(name[7:])
            out[:, c] = decay[:, k] * dl[:, k]
        else:
            raise CommandError(f"parameter {name!r}; known: {', '.join(PARAMETERS)}")
    return out


def theta_sensitivity(
    robot: Robot, result: statics.StaticsResult, names: Sequence[str]
) -> FloatArray:
    """dθ/dp (n, len(names)) of the equilibrium ``result`` (rad per unit of p), at fixed
    active set: rigidly locked joints and joints on their stops have zero rows.

    ``k_free`` needs a robot with one k_free for every joint; a tension offset of a
    displacement-controlled tendon has no meaning (its tension is solved) and is refused.
    """
    names = list(names)
    if "k_free" in names and np.ptp(robot.k_free_per_joint) != 0:
        raise CommandError(
            f"k_free: {robot.name} has per-joint k_free values; the k_free parameter is one "
            "value for every joint"
        )
    for name in names:
        if name.startswith("offset_") and name[7:] in result.controlled:
            raise CommandError(
                f"{name}: tendon {name[7:]} is displacement-controlled here (its tension is "
                "solved); an offset applies to force-controlled tendons"
            )
    lin = linearise(robot, result)
    prob, free_vars = lin.problem, lin.free_vars
    n = robot.n_joints
    p, c = lin.n_free, lin.n_constraints
    out = np.zeros((n, len(names)))
    if p == 0:
        return out
    # reduce the per-joint right-hand side to the free unknowns (TDR: sum over a group)
    col = np.full(max(prob.nvar, 1), -1)
    col[free_vars] = np.arange(free_vars.size)
    joint_col = np.where(prob.var_index >= 0, col[np.maximum(prob.var_index, 0)], -1)
    rows = np.flatnonzero(joint_col >= 0)
    e = np.zeros((n, p))
    e[rows, joint_col[rows]] = 1.0
    rhs = np.zeros((p + c, len(names)))
    rhs[:p] = e.T @ residual_parameter_derivatives(robot, result, names)
    sol = lin.solve(-rhs, "theta_sensitivity")
    return e @ sol[:p]
