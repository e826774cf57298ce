"""The frictionless potential of routed tendons, and its minimiser under the joint limits.

At μ = 0, with tension-controlled tendons and conservative loads, the routed statics'
residual (:mod:`rtrkit.model.routed_statics`) is the gradient of a potential: virtual work
gives the moment of tendon m about joint n as ``−T_m ∂l_mn/∂θ_n``, so

    V(θ) = Σ_n ½ K_n (θ_n − θ0_n)² + Σ_m T_m Σ_n c_mn l_mn(θ_n) − F·P_tip(θ) − Σ_k m_k g·c_k(θ)

(J; l_mn the hole-to-hole length of tendon m across joint n, P_tip the tip point, c_k link
k's centre of mass) has ``∂V/∂θ_n = r_n``. Under the bounds |θ_n| ≤ limit_n the
equilibria with stops are the KKT points of V: a joint on its upper bound has ``r_n ≤ 0``
(the stop pushes back), which is the routed solver's sign condition. A local minimiser is
therefore a *stable* equilibrium with its stops' active set, found by a globally
convergent descent (scipy's L-BFGS-B with this analytic gradient) where Newton on the
active-set system cycles (a released stop at a joint of negative stiffness is pushed
into again) or stalls (zero net stiffness: a singular Newton system).

It is used as Newton's *start*, never as the answer: the routed solver polishes it to
``tol`` with its own Newton on the full problem. The surrogate used here therefore may
differ from the problem where the problem is not a gradient: friction (μ > 0, followed by
a continuation in μ from this start), a tip-frame force (here the world force it has at
the start posture), a displacement-controlled tendon (here held at its start tension).
docs/coupling.md, "Robust solve".
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.kinematics import link_frames

#: a :class:`rtrkit.model.routed_statics.RoutedProblem` (not imported: that module imports
#: this one, and the layer test forbids import cycles, type-checking ones included)
RoutedProblem = Any
FloatArray = NDArray[np.float64]
__all__ = ["frictionless_surrogate", "minimise_potential", "potential"]

#: The step (rad, largest joint) that restarts L-BFGS-B from a saddle of V.
_ESCAPE_RAD = 0.05
#: A joint this close (rad) to its limit, pushed towards it, starts Newton on its stop.
_SNAP_RAD = 1e-6


def frictionless_surrogate(prob: RoutedProblem, theta_rad: FloatArray) -> RoutedProblem:
    """``prob`` with μ = 0, every tendon tension-controlled at its ``tension_n`` entry and a
    tip-frame force replaced by its world value at ``theta_rad`` (N,): a gradient problem."""
    force = prob.tip_force_n
    if prob.force_frame == "tip":
        force = link_frames(prob.robot, theta_rad)[-1, :3, :3] @ force
    return dataclasses.replace(
        prob,
        mu=0.0,
        tip_force_n=np.array(force, dtype=float),
        force_frame="world",
        displacement_m=np.full(prob.routing.n_tendons, np.nan),
    )


def potential(prob: RoutedProblem, theta_rad: FloatArray) -> float:
    """V(θ) (J) of a frictionless, tension-controlled, world-force ``prob`` at ``theta_rad``
    (N,) (module docstring); its gradient is ``prob.evaluate(θ)[0]``."""
    rb = prob.robot
    theta = np.asarray(theta_rad, dtype=float)
    spring = 0.5 * float(np.sum(prob.k_nm_per_rad * (theta - prob.theta_rest_rad) ** 2))
    length, _ = prob.path_lengths(theta)
    work = float(prob.tension_n @ length)
    frames = link_frames(rb, theta)
    tip = frames[-1, :3, 3] + rb.tip_offset_m * frames[-1, :3, 2]
    com = frames[1:, :3, 3] + 0.5 * rb.pitch_m * frames[1:, :3, 2]
    load = float(prob.tip_force_n @ tip) + float(prob.link_mass_kg @ (com @ prob.gravity_m_s2))
    return spring + work - load


def minimise_potential(prob: RoutedProblem, theta_start_rad: FloatArray) -> FloatArray:
    """A local minimiser (N,) rad of the frictionless surrogate's V under the joint limits
    (rigid joints held at their lock angles), by L-BFGS-B from ``theta_start_rad`` (N,)
    with the analytic gradient; V is scaled by 1/mean(K) (rad²) for the tolerances."""
    from scipy.optimize import (
        minimize,
    )  # lazy: the fallback is rare; `import rtrkit.cli` stays light

    lim = prob.robot.limit_rad
    start = np.array(theta_start_rad, dtype=float)
    free = ~prob.rigid
    start[free] = np.clip(start[free], -lim[free], lim[free])
    sur = frictionless_surrogate(prob, start)
    scale = 1.0 / float(np.mean(sur.k_nm_per_rad))
    if not np.any(free):
        return start

    def fun(x: FloatArray) -> tuple[float, FloatArray]:
        theta = start.copy()
        theta[free] = x
        res = sur.evaluate(theta)[0]
        return scale * potential(sur, theta), scale * res[free]

    bounds = list(zip(-lim[free], lim[free], strict=True))
    opts = {"maxiter": 2000, "ftol": 1e-15, "gtol": 1e-12, "maxcor": 20}
    x = minimize(fun, start[free], jac=True, method="L-BFGS-B", bounds=bounds, options=opts).x
    # L-BFGS-B may stop at a saddle (zero gradient, e.g. straight under balanced antagonists):
    # leave it along the negative curvature of the joints off their bounds, both ways
    for _ in range(int(free.sum())):
        theta = start.copy()
        theta[free] = x
        off = free & (np.abs(theta) < lim * (1 - 1e-12))
        if not np.any(off):
            break
        hess = sur.evaluate(theta)[1][np.ix_(off, off)]
        w, v = np.linalg.eigh(0.5 * (hess + hess.T))
        if w[0] >= 0.0:
            break
        step = v[:, w < 0.0].sum(axis=1)  # every direction of negative curvature at once
        d = np.zeros(free.sum())
        d[off[free]] = _ESCAPE_RAD * step / np.abs(step).max()
        tries = [
            minimize(
                fun,
                np.clip(x + sd, -lim[free], lim[free]),
                jac=True,
                method="L-BFGS-B",
                bounds=bounds,
                options=opts,
            )
            for sd in (d, -d)
        ]
        x = min(tries, key=lambda o: float(o.fun)).x
    theta = start.copy()
    theta[free] = np.clip(x, -lim[free], lim[free])
    # L-BFGS-B may stop a hair inside a bound: put a joint pressed there onto its stop
    pressed = free & (np.abs(theta) >= lim - _SNAP_RAD)
    pressed &= np.sign(theta) * sur.evaluate(theta)[0] <= 0.0
    theta[pressed] = np.sign(theta[pressed]) * lim[pressed]
    return theta
