"""Scalar-loop pieces of the payload-over-a-pulley load for the statics kernel.

A payload of weight W = m·g hangs from a cable that runs from the tip point p over a
fixed pulley at the base-frame point P. The cable pulls the tip with

    F = W u,    u = (P − p) / |P − p|.

Its change with a joint angle θ_m moves the tip by ∂p/∂θ_m = ω_m × (p − o_m)
(ω_m, o_m: joint m's axis and origin in the base frame), so

    ∂F/∂θ_m = (W / |P − p|) (u uᵀ − I) ∂p/∂θ_m,

the derivative of a unit vector, scaled. The statics kernel
(:mod:`rtrkit.model._statics_kernel`) adds W u to the world-fixed tip force and
:func:`payload_jacobian` this derivative's moments to its Jacobian; :mod:`rtrkit.model.loads` is the checked, vectorised
numpy interface. Compiled with numba like the kernel (same switch, ``RTRKIT_NO_NUMBA``).
"""

from __future__ import annotations

import math

import numpy as np

from rtrkit.model._jit import kernel_group

jit = kernel_group("statics").jit  # the statics kernels call these (rtrkit.model._jit)


@jit
def cable_direction(ptip: np.ndarray, pay: np.ndarray) -> tuple[float, float, float, float]:
    """Unit vector (ux, uy, uz) from the tip ``ptip`` (3,) to the pulley ``pay[:3]`` and
    W / |P − p| (1/m · N), with ``pay[3]`` = W; all zero without a payload (W = 0) or
    with the tip on the pulley (no direction)."""
    if pay[3] == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    dx = pay[0] - ptip[0]
    dy = pay[1] - ptip[1]
    dz = pay[2] - ptip[2]
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist < 1e-12:
        return 0.0, 0.0, 0.0, 0.0
    return dx / dist, dy / dist, dz / dist, pay[3] / dist


@jit
def cable_force_derivative(
    om: np.ndarray,
    lever: np.ndarray,
    m: int,
    ux: float,
    uy: float,
    uz: float,
    w_dist: float,
) -> tuple[float, float, float]:
    """∂F/∂θ_m (3,) of the payload force: ``om`` (n, 3) joint axes, ``lever`` (n, 3) tip
    minus joint origins, u the cable direction, ``w_dist`` = W / |P − p|."""
    vx = om[m, 1] * lever[m, 2] - om[m, 2] * lever[m, 1]
    vy = om[m, 2] * lever[m, 0] - om[m, 0] * lever[m, 2]
    vz = om[m, 0] * lever[m, 1] - om[m, 1] * lever[m, 0]
    uv = ux * vx + uy * vy + uz * vz
    return w_dist * (ux * uv - vx), w_dist * (uy * uv - vy), w_dist * (uz * uv - vz)


@jit
def payload_jacobian(
    tipframe: int,
    weight: float,
    ux: float,
    uy: float,
    uz: float,
    w_dist: float,
    om: np.ndarray,
    lever: np.ndarray,
    jac: np.ndarray,
) -> None:
    """Subtract the payload's terms ``ω_i · (X_i × ∂F/∂θ_m)`` from ``jac`` (n, n) (the
    residual is the joint moment minus the load moment). The load Jacobian before it
    treats the whole world force as fixed; with a tip-frame force (``tipframe`` 1) it
    also took ``ω_m × F`` of the payload's share as a follower term: that part is undone
    here. Nothing without a payload (``w_dist`` 0)."""
    if w_dist == 0.0:
        return
    n = om.shape[0]
    px = weight * ux
    py = weight * uy
    pz = weight * uz
    for m in range(n):
        dfx, dfy, dfz = cable_force_derivative(om, lever, m, ux, uy, uz, w_dist)
        if tipframe == 1:
            dfx -= om[m, 1] * pz - om[m, 2] * py
            dfy -= om[m, 2] * px - om[m, 0] * pz
            dfz -= om[m, 0] * py - om[m, 1] * px
        for i in range(n):
            cx = lever[i, 1] * dfz - lever[i, 2] * dfy
            cy = lever[i, 2] * dfx - lever[i, 0] * dfz
            cz = lever[i, 0] * dfy - lever[i, 1] * dfx
            jac[i, m] -= om[i, 0] * cx + om[i, 1] * cy + om[i, 2] * cz
