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
def cable_direction(
    px: float, py: float, pz: float, qx: float, qy: float, qz: float, weight: float
) -> tuple[float, float, float, float]:
    """Unit vector (ux, uy, uz) from the tip point p to the pulley point q and
    W / |q − p| (1/m · N), W = ``weight``; all zero without a payload (W = 0) or with the
    tip on the pulley (no direction). Scalars in and out: in compiled code each array
    argument costs atomic reference counting."""
    if weight == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    dx = qx - px
    dy = qy - py
    dz = qz - pz
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist < 1e-12:
        return 0.0, 0.0, 0.0, 0.0
    return dx / dist, dy / dist, dz / dist, weight / dist


@jit
def cable_force_derivative(
    ws: np.ndarray,
    o_om: int,
    o_lever: int,
    m: int,
    ux: float,
    uy: float,
    uz: float,
    w_dist: float,
) -> tuple[float, float, float]:
    """∂F/∂θ_m (3,) of the payload force: the joint axes ``om`` (n, 3) and the levers
    ``lever`` (n, 3, tip minus joint origins) row-major in ``ws`` from ``o_om`` and
    ``o_lever``, u the cable direction, ``w_dist`` = W / |P − p|."""
    a = o_om + 3 * m
    b = o_lever + 3 * m
    vx = ws[a + 1] * ws[b + 2] - ws[a + 2] * ws[b + 1]
    vy = ws[a + 2] * ws[b] - ws[a] * ws[b + 2]
    vz = ws[a] * ws[b + 1] - ws[a + 1] * ws[b]
    uv = ux * vx + uy * vy + uz * vz
    return w_dist * (ux * uv - vx), w_dist * (uy * uv - vy), w_dist * (uz * uv - vz)


@jit
def payload_jacobian(
    tipframe: int,
    n: int,
    weight: float,
    ux: float,
    uy: float,
    uz: float,
    w_dist: float,
    ws: np.ndarray,
    o_om: int,
    o_lever: int,
    jac: np.ndarray,
) -> None:
    """Subtract the payload's terms ``ω_i · (X_i × ∂F/∂θ_m)`` from ``jac`` (n, n) (the
    residual is the joint moment minus the load moment); ω (n, 3) and X (n, 3) row-major
    in ``ws`` from ``o_om`` and ``o_lever``. The load Jacobian before it treats the whole
    world force as fixed; with a tip-frame force (``tipframe`` 1) it also took ``ω_m × F``
    of the payload's share as a follower term: that part is undone here. Nothing without
    a payload (``w_dist`` 0)."""
    if w_dist == 0.0:
        return
    px = weight * ux
    py = weight * uy
    pz = weight * uz
    for m in range(n):
        dfx, dfy, dfz = cable_force_derivative(ws, o_om, o_lever, m, ux, uy, uz, w_dist)
        if tipframe == 1:
            a = o_om + 3 * m
            dfx -= ws[a + 1] * pz - ws[a + 2] * py
            dfy -= ws[a + 2] * px - ws[a] * pz
            dfz -= ws[a] * py - ws[a + 1] * px
        for i in range(n):
            x = o_lever + 3 * i
            w = o_om + 3 * i
            cx = ws[x + 1] * dfz - ws[x + 2] * dfy
            cy = ws[x + 2] * dfx - ws[x] * dfz
            cz = ws[x] * dfy - ws[x + 1] * dfx
            jac[i, m] -= ws[w] * cx + ws[w + 1] * cy + ws[w + 2] * cz
