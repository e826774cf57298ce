"""The statics residual and its analytic Jacobian, in scalar-loop form for numba.

:func:`evaluate` computes, for packed inputs ``ip``/``fp`` (layout in
:mod:`rtrkit.model._statics_kernel`), the joint residuals (docs/model.md#moment-balance) ``r`` (n,), their
Jacobian ``∂r/∂θ`` (n, n) and ``∂r/∂T`` (n, 4), the tendon path lengths (4,) and their
derivatives (n, 4): the closed-form tendon length derivatives (:func:`form_derivs`), the
capstan friction along the chain, and the moments of the tip force and of gravity
(:func:`_cross_dot`). This module also chooses the compiler (:data:`jit`:
``numba.njit(cache=True, nogil=True)``, or the identity when numba is missing or
``RTRKIT_NO_NUMBA`` is set); the Newton / active-set loop in
:mod:`rtrkit.model._statics_kernel` calls these functions from compiled code.
"""

from __future__ import annotations

import math

import numpy as np

from rtrkit.model import _loads_kernel as _ld
from rtrkit.model._jit import kernel_group, numba_available

__all__ = ["COMPILED", "HDR_F", "HDR_I", "Scratch", "evaluate", "jit", "workspace_size"]

HDR_I = 4
HDR_F = 8

# res, jac, dres_dt, length, dlen: the outputs of :func:`evaluate` (see :func:`_scratch`)
Scratch = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


#: numba compiles the statics kernels lazily (rtrkit.model._jit): one solve runs them as
#: plain Python, batches and PreparedSolve load the compiled versions
KERNELS = kernel_group("statics")
jit = KERNELS.jit
COMPILED = numba_available()


@jit
def form_derivs(
    theta: float, form: int, d1: float, d3: float, r: float
) -> tuple[float, float, float]:
    """Length, first and second derivative of one tendon across one joint."""
    if form == 0:
        c = math.cos(theta)
        s = math.sin(theta)
        f = math.sqrt(d1 * d1 + d3 * d3 + 2.0 * d1 * d3 * c)
        f1 = -d1 * d3 * s / f
        f2 = (-d1 * d3 * c - f1 * f1) / f
        return f, f1, f2
    t = form * theta
    c = math.cos(t)
    s = math.sin(t)
    u = d3 + d1 * c + r * s
    v = d1 * s - r * c + r
    du = -d1 * s + r * c
    dv = d1 * c + r * s
    ddu = -d1 * c - r * s
    ddv = -d1 * s + r * c
    f = math.sqrt(u * u + v * v)
    f1 = (u * du + v * dv) / f
    f2 = (du * du + u * ddu + dv * dv + v * ddv - f1 * f1) / f
    # chain rule for t = form * theta (form = ±1): d/dθ = form d/dt, d²/dθ² = d²/dt²
    return f, form * f1, f2


@jit
def _on_axis_form(c: float, s: float, d1: float, d3: float) -> tuple[float, float, float]:
    """:func:`form_derivs` of the on-axis form (0) from c = cos θ, s = sin θ."""
    f = math.sqrt(d1 * d1 + d3 * d3 + 2.0 * d1 * d3 * c)
    f1 = -d1 * d3 * s / f
    f2 = (-d1 * d3 * c - f1 * f1) / f
    return f, f1, f2


@jit
def _bent_form(
    c: float, s: float, form: int, d1: float, d3: float, r: float
) -> tuple[float, float, float]:
    """:func:`form_derivs` of a bent form (±1) from c = cos θ, s = sin θ: the cosine and
    sine of form·θ are c and form·s."""
    s = form * s
    u = d3 + d1 * c + r * s
    v = d1 * s - r * c + r
    du = -d1 * s + r * c
    dv = d1 * c + r * s
    ddu = -d1 * c - r * s
    ddv = -d1 * s + r * c
    f = math.sqrt(u * u + v * v)
    f1 = (u * du + v * dv) / f
    f2 = (du * du + u * ddu + dv * dv + v * ddv - f1 * f1) / f
    return f, form * f1, f2


@jit
def _cross_dot(
    w0: float, w1: float, w2: float, a: np.ndarray, i: int, b: np.ndarray, j: int
) -> float:
    """w · (a[i] × b[j]) for rows of (., 3) arrays: the moment of w about axis a[i] at
    lever b[j]."""
    cx = a[i, 1] * b[j, 2] - a[i, 2] * b[j, 1]
    cy = a[i, 2] * b[j, 0] - a[i, 0] * b[j, 2]
    cz = a[i, 0] * b[j, 1] - a[i, 1] * b[j, 0]
    return w0 * cx + w1 * cy + w2 * cz


@jit
def workspace_size(n: int) -> int:
    """Scratch floats :func:`evaluate` needs for n joints."""
    return 12 * (n + 1) + 16 * n + 9


@jit
def _frames(
    theta: np.ndarray,
    axis: np.ndarray,
    d3: float,
    pitch: float,
    tip: float,
    tipframe: int,
    force: np.ndarray,
    mass: np.ndarray,
    rot: np.ndarray,
    org: np.ndarray,
    om: np.ndarray,
    lever: np.ndarray,
    dmass: np.ndarray,
    ptip: np.ndarray,
    fw: np.ndarray,
    wsum: np.ndarray,
) -> None:
    """Frames of links 0..n (``rot`` (n+1, 3, 3), ``org`` (n+1, 3)), the joint axes in the
    world ``om`` (n, 3), the tip point ``ptip`` (3,), the tip force in the world ``fw``
    (3,), and per joint b the tip-force lever ``lever[b] = P − o_b`` and the mass moment
    ``dmass[b] = Σ_{j>=b} m_j (c_j − o_b)`` (n, 3); ``wsum`` (3,) is scratch."""
    n = om.shape[0]
    for a in range(3):
        for b in range(3):
            rot[0, a, b] = 1.0 if a == b else 0.0
        org[0, a] = 0.0
    for j in range(n):
        step = d3 if j == 0 else pitch
        c = math.cos(theta[j])
        s = math.sin(theta[j])
        for a in range(3):
            org[j + 1, a] = org[j, a] + step * rot[j, a, 2]
            x = rot[j, a, 0]
            y = rot[j, a, 1]
            z = rot[j, a, 2]
            if axis[j] == 0:
                rot[j + 1, a, 0] = x
                rot[j + 1, a, 1] = c * y + s * z
                rot[j + 1, a, 2] = c * z - s * y
            else:
                rot[j + 1, a, 0] = c * x - s * z
                rot[j + 1, a, 1] = y
                rot[j + 1, a, 2] = s * x + c * z
    # joint axes in the world, tip point, world force
    for j in range(n):
        for a in range(3):
            om[j, a] = rot[j + 1, a, axis[j]]
    for a in range(3):
        ptip[a] = org[n, a] + tip * rot[n, a, 2]
    if tipframe == 1:
        for a in range(3):
            fw[a] = rot[n, a, 0] * force[0] + rot[n, a, 1] * force[1] + rot[n, a, 2] * force[2]
    else:
        for a in range(3):
            fw[a] = force[a]
    # X[b] = P - o_b (lever of the tip force about joint b); D[b] = Σ_{j>=b} m_j (c_j - o_b)
    msum = 0.0
    for a in range(3):
        wsum[a] = 0.0
    for b in range(n - 1, -1, -1):
        msum += mass[b]
        for a in range(3):
            wsum[a] += mass[b] * (org[b + 1, a] + 0.5 * pitch * rot[b + 1, a, 2])
        for a in range(3):
            lever[b, a] = ptip[a] - org[b + 1, a]
            dmass[b, a] = wsum[a] - msum * org[b + 1, a]


@jit
def _load_jacobian(
    tipframe: int,
    fw: np.ndarray,
    grav: np.ndarray,
    om: np.ndarray,
    lever: np.ndarray,
    dmass: np.ndarray,
    fo: np.ndarray,
    fx: np.ndarray,
    go: np.ndarray,
    gd: np.ndarray,
    jac: np.ndarray,
) -> None:
    """Subtract the Jacobian of the tip-force and gravity moments from ``jac`` (n, n);
    ``fo``, ``fx``, ``go``, ``gd`` (n,) are scratch."""
    n = om.shape[0]
    # ---- Jacobian of the load moments ------------------------------------------------------
    # world-fixed force F at lever X_b: ∂τ_n/∂θ_m = (F·ω_b)(ω_a·X_b) − (F·X_b)(ω_a·ω_b),
    # a = min(n, m), b = max(n, m); the same with (g, D_b) for gravity.
    for b in range(n):
        fo[b] = fw[0] * om[b, 0] + fw[1] * om[b, 1] + fw[2] * om[b, 2]
        fx[b] = fw[0] * lever[b, 0] + fw[1] * lever[b, 1] + fw[2] * lever[b, 2]
        go[b] = grav[0] * om[b, 0] + grav[1] * om[b, 1] + grav[2] * om[b, 2]
        gd[b] = grav[0] * dmass[b, 0] + grav[1] * dmass[b, 1] + grav[2] * dmass[b, 2]
    for i in range(n):
        # without the follower term the entry depends on min(i, m), max(i, m) only: each
        # pair once, written to both places (tip frame: every entry)
        for m in range(i if tipframe == 0 else 0, n):
            a = i if i < m else m
            b = m if i < m else i
            oo = om[a, 0] * om[b, 0] + om[a, 1] * om[b, 1] + om[a, 2] * om[b, 2]
            ox = om[a, 0] * lever[b, 0] + om[a, 1] * lever[b, 1] + om[a, 2] * lever[b, 2]
            od = om[a, 0] * dmass[b, 0] + om[a, 1] * dmass[b, 1] + om[a, 2] * dmass[b, 2]
            d = fo[b] * ox - fx[b] * oo + go[b] * od - gd[b] * oo
            if tipframe == 0:
                jac[i, m] -= d
                if m != i:
                    jac[m, i] -= d
                continue
            if tipframe == 1:
                # follower force F = R_N f: ∂F/∂θ_m = ω_m × F, moment lever ω_i × X_i
                wx = om[m, 1] * fw[2] - om[m, 2] * fw[1]
                wy = om[m, 2] * fw[0] - om[m, 0] * fw[2]
                wz = om[m, 0] * fw[1] - om[m, 1] * fw[0]
                d += _cross_dot(wx, wy, wz, om, i, lever, i)
            jac[i, m] -= d


@jit
def evaluate(
    theta: np.ndarray,
    tension: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    want_jac: bool,
    res: np.ndarray,
    jac: np.ndarray,
    dres_dt: np.ndarray,
    length: np.ndarray,
    dlen: np.ndarray,
    ws: np.ndarray,
) -> None:
    """Joint residuals (n,), their Jacobian (n, n; accumulated into, zero it first),
    ∂res/∂T (n, 4), tendon lengths (4,) and ∂length/∂θ (n, 4) at ``theta`` (n,) with
    motor tensions ``tension`` (4,). ``ws``: scratch of :func:`workspace_size` floats."""
    n = ip[0]
    tipframe = ip[2]
    axis = ip[HDR_I : HDR_I + n]
    d1 = fp[0]
    d3 = fp[1]
    r = fp[2]
    pitch = fp[3]
    tip = fp[4]
    mu = fp[5]
    o = HDR_F
    kk = fp[o : o + n]
    th0 = fp[o + n : o + 2 * n]
    sgn = fp[o + 2 * n : o + 2 * n + 4]
    force = fp[o + 2 * n + 4 : o + 2 * n + 7]
    grav = fp[o + 2 * n + 7 : o + 2 * n + 10]
    mass = fp[o + 2 * n + 10 : o + 3 * n + 10]

    # ---- frames: rotation columns of link j (j = 0..n) and origins --------------------
    o1 = 9 * (n + 1)
    o2 = o1 + 3 * (n + 1)
    o3 = o2 + 3 * n
    o4 = o3 + 3 * n
    o5 = o4 + 3 * n
    rot = ws[:o1].reshape((n + 1, 3, 3))
    org = ws[o1:o2].reshape((n + 1, 3))
    om = ws[o2:o3].reshape((n, 3))
    lever = ws[o3:o4].reshape((n, 3))
    dmass = ws[o4:o5].reshape((n, 3))
    fo = ws[o5 : o5 + n]
    fx = ws[o5 + n : o5 + 2 * n]
    go = ws[o5 + 2 * n : o5 + 3 * n]
    gd = ws[o5 + 3 * n : o5 + 4 * n]
    ptip = ws[o5 + 4 * n : o5 + 4 * n + 3]
    fw = ws[o5 + 4 * n + 3 : o5 + 4 * n + 6]
    wsum = ws[o5 + 4 * n + 6 : o5 + 4 * n + 9]
    _frames(
        theta,
        axis,
        d3,
        pitch,
        tip,
        tipframe,
        force,
        mass,
        rot,
        org,
        om,
        lever,
        dmass,
        ptip,
        fw,
        wsum,
    )
    # payload over a pulley: W u, u the unit vector from the tip to the pulley
    pay = _payload(ip, fp)
    ux, uy, uz, w_dist = _ld.cable_direction(ptip, pay)
    fw[0] += pay[3] * ux
    fw[1] += pay[3] * uy
    fw[2] += pay[3] * uz

    # ---- tendons with the exponential friction law ------------------------------------
    # per joint one cos and one sin (the bent forms take cos and sin of ±θ: c, ±s, exact),
    # one on-axis form for the other axis's two tendons, and one exp per motion sign
    # present (exp(−s μ w) for s = ±1 is exp(∓μ w), bit for bit)
    for k in range(4):
        length[k] = 0.0
    has_pos = False
    has_neg = False
    for k in range(4):
        if sgn[k] == 1.0:
            has_pos = True
        elif sgn[k] == -1.0:
            has_neg = True
    wrap = 0.0  # Σ_{j=2..n} |θ_j| up to the current joint (the whole wrap on the next joint)
    for j in range(n):
        if j > 0:
            wrap += abs(theta[j])
        rj = kk[j] * (theta[j] - th0[j])
        djj = kk[j]
        c = math.cos(theta[j])
        s = math.sin(theta[j])
        f0, f01, f02 = _on_axis_form(c, s, d1, d3)
        fa, fa1, fa2 = _bent_form(c, s, 1, d1, d3, r)
        fb, fb1, fb2 = _bent_form(c, s, -1, d1, d3, r)
        e_pos = math.exp(-mu * wrap) if has_pos else 1.0
        e_neg = math.exp(mu * wrap) if has_neg else 1.0
        ax = axis[j]
        gsum = 0.0
        for k in range(4):
            # the form of tendon k across this joint (rtrkit.model.tendons.FORM)
            form = 0
            if ax == 0:
                if k == 0:
                    form = 1
                elif k == 1:
                    form = -1
            else:
                if k == 2:
                    form = -1
                elif k == 3:
                    form = 1
            if form == 0:
                f, f1, f2 = f0, f01, f02
            elif form == 1:
                f, f1, f2 = fa, fa1, fa2
            else:
                f, f1, f2 = fb, fb1, fb2
            length[k] += f
            dlen[j, k] = f1
            sk = sgn[k]
            if sk == 1.0:
                e = e_pos
            elif sk == -1.0:
                e = e_neg
            else:
                e = math.exp(-sk * mu * wrap)
            tseg = tension[k] * e
            rj += tseg * f1
            dres_dt[j, k] = e * f1
            if want_jac:
                djj += tseg * f2
                gsum += -sk * mu * tseg * f1
        if want_jac and mu != 0.0:
            # friction: ∂T_{k,j}/∂θ_m = −s_k μ sign(θ_m) T_{k,j} for 2 <= m <= j (1-based),
            # summed over k first (sign(θ_m) is ±1 or 0: the same sum, exactly)
            for m in range(1, j + 1):
                sm = 1.0 if theta[m] > 0 else (-1.0 if theta[m] < 0 else 0.0)
                jac[j, m] += gsum * sm
        # external and gravity moments about joint j
        tau = 0.0
        tau += _cross_dot(fw[0], fw[1], fw[2], om, j, lever, j)
        tau += _cross_dot(grav[0], grav[1], grav[2], om, j, dmass, j)
        res[j] = rj - tau
        if want_jac:
            jac[j, j] += djj
    if not want_jac:
        return
    _load_jacobian(tipframe, fw, grav, om, lever, dmass, fo, fx, go, gd, jac)
    # payload over a pulley: its direction follows the tip (rtrkit.model._loads_kernel)
    _ld.payload_jacobian(tipframe, pay[3], ux, uy, uz, w_dist, om, lever, jac)


@jit
def _var_lim(ip: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Stop angle of each unknown (nvar,): a view into ``fp``."""
    o = HDR_F + 3 * ip[0] + 10
    return fp[o : o + ip[1]]


@jit
def _avail(ip: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Available length of each tendon (4,): a view into ``fp``."""
    o = HDR_F + 3 * ip[0] + 10 + ip[1]
    return fp[o : o + 4]


@jit
def _payload(ip: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Pulley point (3,) and payload weight m·g (N) as (4,): a view into ``fp``."""
    o = HDR_F + 3 * ip[0] + 10 + ip[1] + 4
    return fp[o : o + 4]


@jit
def _scratch(n: int) -> Scratch:
    """Buffers :func:`evaluate` fills for n joints: res (n,), jac (n, n), dres_dt (n, 4),
    length (4,), dlen (n, 4)."""
    return np.empty(n), np.zeros((n, n)), np.empty((n, 4)), np.empty(4), np.empty((n, 4))
