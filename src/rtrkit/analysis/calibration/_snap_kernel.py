"""Scalar-loop integrator of the reduced snap model and its forward sensitivities.

The model of :mod:`rtrkit.analysis.calibration.dynamics_fit`,
``I θ'' + c θ' = τ(θ) + τ_b``, with the sensitivities of θ to (c, m, θ0, τ_b) carried
along (state ``θ, θ', ∂θ/∂c, ∂θ'/∂c, ∂θ/∂m, ∂θ'/∂m, ∂θ/∂θ0, ∂θ'/∂θ0, ∂θ/∂τ_b,
∂θ'/∂τ_b``), integrated by the
classical fourth-order Runge-Kutta method from one output time to the next in equal
substeps of at most ``h_max`` (every output time is reached exactly: no interpolation).
Compiled with numba like the statics kernels (:mod:`rtrkit.model._jit`; same switch,
``RTRKIT_NO_NUMBA``); the plain-Python twin gives the same numbers more slowly.
"""

from __future__ import annotations

import math

import numpy as np

from rtrkit.model._jit import kernel_group

jit = kernel_group("snaps").jit


@jit
def torque(
    th: float,
    k: float,
    forms: np.ndarray,
    tensions: np.ndarray,
    d1: float,
    d3: float,
    r: float,
) -> float:
    """τ(θ) = −k θ − Σ_k T_k ∂l_k/∂θ (N·m); ``forms`` (4,) the tendons' length forms
    across the joint (+1 lengthening, −1 shortening, 0 on the axis; rtrkit.model.tendons)."""
    out = -k * th
    for i in range(forms.shape[0]):
        t_n = tensions[i]
        if t_n == 0.0:
            continue
        f = forms[i]
        if f == 0:
            dl = -d1 * d3 * math.sin(th) / math.sqrt(d1 * d1 + d3 * d3 + 2 * d1 * d3 * math.cos(th))
        else:
            x = f * th
            c = math.cos(x)
            s = math.sin(x)
            u = d3 + d1 * c + r * s
            v = d1 * s - r * c + r
            dl = f * (u * (-d1 * s + r * c) + v * (d1 * c + r * s)) / math.sqrt(u * u + v * v)
        out -= t_n * dl
    return out


@jit
def _rhs(
    y: np.ndarray,
    dy: np.ndarray,
    c: float,
    inertia: float,
    a: float,
    k: float,
    forms: np.ndarray,
    tensions: np.ndarray,
    d1: float,
    d3: float,
    r: float,
    bias: float,
) -> None:
    th = y[0]
    w = y[1]
    h = 1e-6
    tau = torque(th, k, forms, tensions, d1, d3, r) + bias
    dtau = (
        torque(th + h, k, forms, tensions, d1, d3, r)
        - torque(th - h, k, forms, tensions, d1, d3, r)
    ) / (2 * h)
    acc = (tau - c * w) / inertia
    dy[0] = w
    dy[1] = acc
    dy[2] = y[3]
    dy[3] = (dtau * y[2] - w - c * y[3]) / inertia
    dy[4] = y[5]
    dy[5] = (dtau * y[4] - c * y[5]) / inertia - acc * a / inertia
    dy[6] = y[7]
    dy[7] = (dtau * y[6] - c * y[7]) / inertia
    dy[8] = y[9]
    dy[9] = (dtau * y[8] - c * y[9] + 1.0) / inertia


@jit(batch=True)
def integrate(
    t_out: np.ndarray,
    th0: float,
    c: float,
    inertia: float,
    a: float,
    k: float,
    forms: np.ndarray,
    tensions: np.ndarray,
    d1: float,
    d3: float,
    r: float,
    bias: float,
    h_max: float,
    out: np.ndarray,
) -> int:
    """Fill ``out`` (F, 10) with the state at the times ``t_out`` (F,) (increasing, >= 0)
    from θ(0) = th0, θ'(0) = 0 under the torque bias ``bias`` (N·m); returns the number of
    RK4 steps taken."""
    ns = 10
    y = np.zeros(ns)
    y[0] = th0
    y[6] = 1.0
    k1 = np.zeros(ns)
    k2 = np.zeros(ns)
    k3 = np.zeros(ns)
    k4 = np.zeros(ns)
    tmp = np.zeros(ns)
    t = 0.0
    steps = 0
    for f in range(t_out.shape[0]):
        span = t_out[f] - t
        if span > 0.0:
            n_sub = math.ceil(span / h_max)
            h = span / n_sub
            for _ in range(n_sub):
                _rhs(y, k1, c, inertia, a, k, forms, tensions, d1, d3, r, bias)
                for i in range(ns):
                    tmp[i] = y[i] + 0.5 * h * k1[i]
                _rhs(tmp, k2, c, inertia, a, k, forms, tensions, d1, d3, r, bias)
                for i in range(ns):
                    tmp[i] = y[i] + 0.5 * h * k2[i]
                _rhs(tmp, k3, c, inertia, a, k, forms, tensions, d1, d3, r, bias)
                for i in range(ns):
                    tmp[i] = y[i] + h * k3[i]
                _rhs(tmp, k4, c, inertia, a, k, forms, tensions, d1, d3, r, bias)
                for i in range(ns):
                    y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                steps += 1
            t = t_out[f]
        for i in range(ns):
            out[f, i] = y[i]
    return steps
