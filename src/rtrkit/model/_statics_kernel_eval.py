"""The statics residual and its analytic Jacobian, in scalar-loop form for numba.

:func:`evaluate` computes, for packed inputs ``ip``/``fp`` (layout in
:mod:`rtrkit.model._statics_kernel`), the joint residuals (docs/model.md#moment-balance) ``r`` (n,), their
Jacobian ``∂r/∂θ`` (n, n) and ``∂r/∂T`` (n, 4), the tendon path lengths (4,) and their
derivatives (n, 4): the closed-form tendon length derivatives (:func:`form_derivs`), the
capstan friction along the chain, and the moments of the tip force and of gravity
(:func:`_cross3`). This module also chooses the compiler (:data:`jit`:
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


#: sha256 of :mod:`rtrkit.model._loads_kernel`'s source, whose kernels :func:`evaluate` calls:
#: numba's on-disk cache keys a compiled function by its own file's text, so a cached
#: :func:`evaluate` would keep an edited payload kernel's old code (or crash on it) until this
#: file changes too (tests/test_lazy_kernels.py checks the value)
LOADS_KERNEL_SHA256 = "f0a8ec5a690d8be70d8154c3df70e117e19bf171d4e9ecf46b7e85e4aa61bc15"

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
def _cross3(
    w0: float,
    w1: float,
    w2: float,
    a0: float,
    a1: float,
    a2: float,
    b0: float,
    b1: float,
    b2: float,
) -> float:
    """w · (a × b): the moment of w about axis a at lever b."""
    cx = a1 * b2 - a2 * b1
    cy = a2 * b0 - a0 * b2
    cz = a0 * b1 - a1 * b0
    return w0 * cx + w1 * cy + w2 * cz


@jit
def workspace_size(n: int) -> int:
    """Scratch floats :func:`evaluate` needs for n joints."""
    return 12 * (n + 1) + 16 * n + 9


@jit
def ws_offsets(n: int) -> tuple[int, int, int, int, int, int]:
    """Where :func:`evaluate`'s scratch ``ws`` keeps, for n joints, each (row-major) block:
    the link rotations (n+1, 3, 3) at 0, then the link origins (n+1, 3), the joint axes in
    the world ``om`` (n, 3), the tip-force levers ``lever`` (n, 3), the mass moments
    ``dmass`` (n, 3), and (o5) the load-Jacobian scratch fo, fx, go, gd (n each), the tip
    point (3), the world tip force ``fw`` (3), a sum (3) and (cos θ_j, sin θ_j) per joint
    (2n). Flat offsets instead of views: in compiled code every view (and every array
    argument) costs an atomic reference count increment and decrement, which made up a
    fifth of a solve."""
    o1 = 9 * (n + 1)
    o2 = o1 + 3 * (n + 1)
    o3 = o2 + 3 * n
    o4 = o3 + 3 * n
    o5 = o4 + 3 * n
    return o1, o2, o3, o4, o5, o5 + 4 * n


@jit
def _frames(theta: np.ndarray, ip: np.ndarray, fp: np.ndarray, ws: np.ndarray) -> None:
    """Into ``ws`` (:func:`ws_offsets`): the frames of links 0..n (rotations, origins), the
    joint axes in the world ``om``, the tip point, the tip force in the world ``fw``, and
    per joint b the tip-force lever ``lever[b] = P − o_b`` and the mass moment
    ``dmass[b] = Σ_{j>=b} m_j (c_j − o_b)``."""
    n = ip[0]
    tipframe = ip[2]
    d3 = fp[1]
    pitch = fp[3]
    tip = fp[4]
    of = HDR_F + 2 * n + 4  # force (3)
    om_ = HDR_F + 2 * n + 10  # mass (n)
    o1, o2, o3, o4, _, ot = ws_offsets(n)
    for a in range(3):
        for b in range(3):
            ws[3 * a + b] = 1.0 if a == b else 0.0
        ws[o1 + a] = 0.0
    for j in range(n):
        step = d3 if j == 0 else pitch
        c = math.cos(theta[j])
        s = math.sin(theta[j])
        ws[ot + 9 + 2 * j] = c  # kept for the tendon terms (evaluate)
        ws[ot + 10 + 2 * j] = s
        ax = ip[HDR_I + j]
        r0 = 9 * j
        r1 = r0 + 9
        for a in range(3):
            ws[o1 + 3 * j + 3 + a] = ws[o1 + 3 * j + a] + step * ws[r0 + 3 * a + 2]
            x = ws[r0 + 3 * a]
            y = ws[r0 + 3 * a + 1]
            z = ws[r0 + 3 * a + 2]
            if ax == 0:
                ws[r1 + 3 * a] = x
                ws[r1 + 3 * a + 1] = c * y + s * z
                ws[r1 + 3 * a + 2] = c * z - s * y
            else:
                ws[r1 + 3 * a] = c * x - s * z
                ws[r1 + 3 * a + 1] = y
                ws[r1 + 3 * a + 2] = s * x + c * z
    # joint axes in the world, tip point, world force
    for j in range(n):
        ax = ip[HDR_I + j]
        for a in range(3):
            ws[o2 + 3 * j + a] = ws[9 * (j + 1) + 3 * a + ax]
    rn = 9 * n
    for a in range(3):
        ws[ot + a] = ws[o1 + 3 * n + a] + tip * ws[rn + 3 * a + 2]
    if tipframe == 1:
        for a in range(3):
            ws[ot + 3 + a] = (
                ws[rn + 3 * a] * fp[of]
                + ws[rn + 3 * a + 1] * fp[of + 1]
                + ws[rn + 3 * a + 2] * fp[of + 2]
            )
    else:
        for a in range(3):
            ws[ot + 3 + a] = fp[of + a]
    # X[b] = P - o_b (lever of the tip force about joint b); D[b] = Σ_{j>=b} m_j (c_j - o_b)
    msum = 0.0
    for a in range(3):
        ws[ot + 6 + a] = 0.0
    for b in range(n - 1, -1, -1):
        mb = fp[om_ + b]
        msum += mb
        for a in range(3):
            ws[ot + 6 + a] += mb * (
                ws[o1 + 3 * b + 3 + a] + 0.5 * pitch * ws[9 * b + 9 + 3 * a + 2]
            )
        for a in range(3):
            ws[o3 + 3 * b + a] = ws[ot + a] - ws[o1 + 3 * b + 3 + a]
            ws[o4 + 3 * b + a] = ws[ot + 6 + a] - msum * ws[o1 + 3 * b + 3 + a]


@jit
def _load_jacobian(ip: np.ndarray, fp: np.ndarray, ws: np.ndarray, jac: np.ndarray) -> None:
    """Subtract the Jacobian of the tip-force and gravity moments from ``jac`` (n, n),
    from the frames :func:`_frames` left in ``ws`` (its fo, fx, go, gd: scratch)."""
    n = ip[0]
    tipframe = ip[2]
    og = HDR_F + 2 * n + 7  # gravity (3)
    g0 = fp[og]
    g1 = fp[og + 1]
    g2 = fp[og + 2]
    _, o2, o3, o4, o5, ot = ws_offsets(n)
    f0 = ws[ot + 3]
    f1 = ws[ot + 4]
    f2 = ws[ot + 5]
    # ---- Jacobian of the load moments ------------------------------------------------------
    # world-fixed force F at lever X_b: ∂τ_n/∂θ_m = (F·ω_b)(ω_a·X_b) − (F·X_b)(ω_a·ω_b),
    # a = min(n, m), b = max(n, m); the same with (g, D_b) for gravity.
    for b in range(n):
        ob = o2 + 3 * b
        xb = o3 + 3 * b
        db = o4 + 3 * b
        ws[o5 + b] = f0 * ws[ob] + f1 * ws[ob + 1] + f2 * ws[ob + 2]
        ws[o5 + n + b] = f0 * ws[xb] + f1 * ws[xb + 1] + f2 * ws[xb + 2]
        ws[o5 + 2 * n + b] = g0 * ws[ob] + g1 * ws[ob + 1] + g2 * ws[ob + 2]
        ws[o5 + 3 * n + b] = g0 * ws[db] + g1 * ws[db + 1] + g2 * ws[db + 2]
    for i in range(n):
        # without the follower term the entry depends on min(i, m), max(i, m) only: each
        # pair once, written to both places (tip frame: every entry)
        for m in range(i if tipframe == 0 else 0, n):
            a = i if i < m else m
            b = m if i < m else i
            oa = o2 + 3 * a
            ob = o2 + 3 * b
            xb = o3 + 3 * b
            db = o4 + 3 * b
            oo = ws[oa] * ws[ob] + ws[oa + 1] * ws[ob + 1] + ws[oa + 2] * ws[ob + 2]
            ox = ws[oa] * ws[xb] + ws[oa + 1] * ws[xb + 1] + ws[oa + 2] * ws[xb + 2]
            od = ws[oa] * ws[db] + ws[oa + 1] * ws[db + 1] + ws[oa + 2] * ws[db + 2]
            d = (
                ws[o5 + b] * ox
                - ws[o5 + n + b] * oo
                + ws[o5 + 2 * n + b] * od
                - ws[o5 + 3 * n + b] * oo
            )
            if tipframe == 0:
                jac[i, m] -= d
                if m != i:
                    jac[m, i] -= d
                continue
            if tipframe == 1:
                # follower force F = R_N f: ∂F/∂θ_m = ω_m × F, moment lever ω_i × X_i
                om0 = ws[o2 + 3 * m]
                om1 = ws[o2 + 3 * m + 1]
                om2 = ws[o2 + 3 * m + 2]
                wx = om1 * f2 - om2 * f1
                wy = om2 * f0 - om0 * f2
                wz = om0 * f1 - om1 * f0
                oi = o2 + 3 * i
                xi = o3 + 3 * i
                d += _cross3(
                    wx, wy, wz, ws[oi], ws[oi + 1], ws[oi + 2], ws[xi], ws[xi + 1], ws[xi + 2]
                )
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
    motor tensions ``tension`` (4,). ``ws``: scratch of :func:`workspace_size` floats
    (layout: :func:`ws_offsets`). The packed inputs are read by offset, not through
    views (see :func:`ws_offsets`)."""
    n = ip[0]
    d1 = fp[0]
    d3 = fp[1]
    r = fp[2]
    mu = fp[5]
    o = HDR_F  # K (n), theta0 (n), sgn (4), force (3), gravity (3), mass (n)
    osg = o + 2 * n
    og = o + 2 * n + 7
    g0 = fp[og]
    g1 = fp[og + 1]
    g2 = fp[og + 2]
    _, o2, o3, o4, _, ot = ws_offsets(n)
    # ---- frames: rotation columns of link j (j = 0..n) and origins --------------------
    _frames(theta, ip, fp, ws)
    # payload over a pulley: W u, u the unit vector from the tip to the pulley
    op = _payload_offset(ip)
    weight = fp[op + 3]
    ux, uy, uz, w_dist = _ld.cable_direction(
        ws[ot], ws[ot + 1], ws[ot + 2], fp[op], fp[op + 1], fp[op + 2], weight
    )
    ws[ot + 3] += weight * ux
    ws[ot + 4] += weight * uy
    ws[ot + 5] += weight * uz
    fw0 = ws[ot + 3]
    fw1 = ws[ot + 4]
    fw2 = ws[ot + 5]

    # ---- tendons with the exponential friction law ------------------------------------
    # per joint one cos and one sin, those of the frames (the bent forms take cos and sin
    # of ±θ: c, ±s, exact),
    # one on-axis form for the other axis's two tendons, and one exp per motion sign
    # present (exp(−s μ w) for s = ±1 is exp(∓μ w), bit for bit)
    for k in range(4):
        length[k] = 0.0
    has_pos = False
    has_neg = False
    for k in range(4):
        if fp[osg + k] == 1.0:
            has_pos = True
        elif fp[osg + k] == -1.0:
            has_neg = True
    wrap = 0.0  # Σ_{j=2..n} |θ_j| up to the current joint (the whole wrap on the next joint)
    for j in range(n):
        if j > 0:
            wrap += abs(theta[j])
        kj = fp[o + j]
        rj = kj * (theta[j] - fp[o + n + j])
        djj = kj
        c = ws[ot + 9 + 2 * j]  # cos θ_j, sin θ_j (from _frames)
        s = ws[ot + 10 + 2 * j]
        f0, f01, f02 = _on_axis_form(c, s, d1, d3)
        fa, fa1, fa2 = _bent_form(c, s, 1, d1, d3, r)
        fb, fb1, fb2 = _bent_form(c, s, -1, d1, d3, r)
        # (exp(±0) = 1 exactly: no exp before the first wrap)
        e_pos = math.exp(-mu * wrap) if has_pos and wrap != 0.0 else 1.0
        e_neg = math.exp(mu * wrap) if has_neg and wrap != 0.0 else 1.0
        ax = ip[HDR_I + j]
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
            sk = fp[osg + k]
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
        oj = o2 + 3 * j
        xj = o3 + 3 * j
        dj = o4 + 3 * j
        tau = 0.0
        tau += _cross3(
            fw0, fw1, fw2, ws[oj], ws[oj + 1], ws[oj + 2], ws[xj], ws[xj + 1], ws[xj + 2]
        )
        tau += _cross3(g0, g1, g2, ws[oj], ws[oj + 1], ws[oj + 2], ws[dj], ws[dj + 1], ws[dj + 2])
        res[j] = rj - tau
        if want_jac:
            jac[j, j] += djj
    if not want_jac:
        return
    _load_jacobian(ip, fp, ws, jac)
    # payload over a pulley: its direction follows the tip (rtrkit.model._loads_kernel)
    if w_dist != 0.0:
        _ld.payload_jacobian(ip[2], n, weight, ux, uy, uz, w_dist, ws, o2, o3, jac)


@jit
def _payload_offset(ip: np.ndarray) -> int:
    """Where the pulley point (3,) and the payload weight m·g (N) start in ``fp``."""
    return HDR_F + 3 * ip[0] + 10 + ip[1] + 4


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
    o = _payload_offset(ip)
    return fp[o : o + 4]


@jit
def _scratch(n: int) -> Scratch:
    """Buffers :func:`evaluate` fills for n joints: res (n,), jac (n, n), dres_dt (n, 4),
    length (4,), dlen (n, 4)."""
    return np.empty(n), np.zeros((n, n)), np.empty((n, 4)), np.empty(4), np.empty((n, 4))
