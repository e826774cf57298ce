"""The statics Newton loop, written once in scalar-loop form.

Compiled with numba when the optional ``fast`` extra is installed (and the environment
variable ``RTRKIT_NO_NUMBA`` is not set), lazily: one solve runs the very same functions
as plain Python (a few ms, no numba import), batches and :class:`PreparedSolve` run them
compiled (see :mod:`rtrkit.model._jit` for the rule). :mod:`rtrkit.statics` is the
public interface; this module has no validation and trusts its packed inputs.

Packed inputs (built by :func:`rtrkit.statics._pack`):

* ``ip`` (int64): ``[n, nvar, tipframe, max_iter, axis(n), var_index(n), disp(4)]``
  where ``var_index[j]`` is the unknown angle joint j follows (-1 = rigidly fixed) and
  ``disp[k]`` is 1 for a displacement-controlled tendon.
* ``fp`` (float64): ``[d1, d3, r, L, tip, mu, tol, len_scale, K(n), theta0(n), sgn(4),
  force(3), gravity(3), mass(n), var_limit(nvar), avail(4)]``; ``avail[k]`` is the
  length tendon k may have (N·L − Δ_k).

Status codes: 0 converged, 1 Newton stalled / iteration limit, 2 singular Jacobian,
3 the stop / slack active set did not settle (4, internal: an iterate reached a stop).
"""

from __future__ import annotations

import math

import numpy as np

from rtrkit.model._jit import KernelGroup, numba_available

STATUS_TEXT = {
    0: "converged",
    1: "Newton iteration did not converge",
    2: "singular Jacobian (a displacement-controlled tendon that moves no free joint?)",
    3: "the set of joints at their stops / slack tendons did not settle",
}

HDR_I = 4
HDR_F = 8

# res, jac, dres_dt, length, dlen: the outputs of :func:`evaluate` (see :func:`_scratch`)
Scratch = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


#: numba compiles these kernels lazily (rtrkit.model._jit): one solve runs them as plain
#: Python, batches and PreparedSolve load the compiled versions
KERNELS = KernelGroup("statics")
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

    # ---- tendons with the exponential friction law ------------------------------------
    for k in range(4):
        length[k] = 0.0
    wrap = 0.0  # Σ_{j=2..n} |θ_j| up to the current joint (the whole wrap on the next joint)
    for j in range(n):
        if j > 0:
            wrap += abs(theta[j])
        rj = kk[j] * (theta[j] - th0[j])
        djj = kk[j]
        for k in range(4):
            ax = axis[j]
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
            f, f1, f2 = form_derivs(theta[j], form, d1, d3, r)
            length[k] += f
            dlen[j, k] = f1
            e = math.exp(-sgn[k] * mu * wrap)
            tseg = tension[k] * e
            rj += tseg * f1
            dres_dt[j, k] = e * f1
            if want_jac:
                djj += tseg * f2
                # friction: ∂T_{k,j}/∂θ_m = −s_k μ sign(θ_m) T_{k,j} for 2 <= m <= j (1-based)
                if mu != 0.0:
                    g = -sgn[k] * mu * tseg * f1
                    for m in range(1, j + 1):
                        sm = 1.0 if theta[m] > 0 else (-1.0 if theta[m] < 0 else 0.0)
                        jac[j, m] += g * sm
        # external and gravity moments about joint j
        tau = 0.0
        tau += _cross_dot(fw[0], fw[1], fw[2], om, j, lever, j)
        tau += _cross_dot(grav[0], grav[1], grav[2], om, j, dmass, j)
        res[j] = rj - tau
        if want_jac:
            jac[j, j] += djj
    if not want_jac:
        return
    # ---- Jacobian of the load moments ------------------------------------------------------
    # world-fixed force F at lever X_b: ∂τ_n/∂θ_m = (F·ω_b)(ω_a·X_b) − (F·X_b)(ω_a·ω_b),
    # a = min(n, m), b = max(n, m); the same with (g, D_b) for gravity.
    for b in range(n):
        fo[b] = fw[0] * om[b, 0] + fw[1] * om[b, 1] + fw[2] * om[b, 2]
        fx[b] = fw[0] * lever[b, 0] + fw[1] * lever[b, 1] + fw[2] * lever[b, 2]
        go[b] = grav[0] * om[b, 0] + grav[1] * om[b, 1] + grav[2] * om[b, 2]
        gd[b] = grav[0] * dmass[b, 0] + grav[1] * dmass[b, 1] + grav[2] * dmass[b, 2]
    for i in range(n):
        for m in range(n):
            a = i if i < m else m
            b = m if i < m else i
            oo = om[a, 0] * om[b, 0] + om[a, 1] * om[b, 1] + om[a, 2] * om[b, 2]
            ox = om[a, 0] * lever[b, 0] + om[a, 1] * lever[b, 1] + om[a, 2] * lever[b, 2]
            od = om[a, 0] * dmass[b, 0] + om[a, 1] * dmass[b, 1] + om[a, 2] * dmass[b, 2]
            d = fo[b] * ox - fx[b] * oo + go[b] * od - gd[b] * oo
            if tipframe == 1:
                # follower force F = R_N f: ∂F/∂θ_m = ω_m × F, moment lever ω_i × X_i
                wx = om[m, 1] * fw[2] - om[m, 2] * fw[1]
                wy = om[m, 2] * fw[0] - om[m, 0] * fw[2]
                wz = om[m, 0] * fw[1] - om[m, 1] * fw[0]
                d += _cross_dot(wx, wy, wz, om, i, lever, i)
            jac[i, m] -= d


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
def _scratch(n: int) -> Scratch:
    """Buffers :func:`evaluate` fills for n joints: res (n,), jac (n, n), dres_dt (n, 4),
    length (4,), dlen (n, 4)."""
    return np.empty(n), np.zeros((n, n)), np.empty((n, 4)), np.empty(4), np.empty((n, 4))


@jit
def _columns(
    var_state: np.ndarray, disp_state: np.ndarray, nvar: int
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Columns of the reduced system: col_of_var (nvar,) for the free unknowns, then
    col_of_t (4,) for the taut displacement-controlled tendons (-1: not an unknown);
    also the number of angle columns and of all columns."""
    col_of_var = np.full(nvar, -1, dtype=np.int64)
    col_of_t = np.full(4, -1, dtype=np.int64)
    q = 0
    for v in range(nvar):
        if var_state[v] == 0:
            col_of_var[v] = q
            q += 1
    nang = q
    for k in range(4):
        if disp_state[k] == 1:
            col_of_t[k] = q
            q += 1
    return col_of_var, col_of_t, nang, q


@jit
def _mark_stops(
    theta: np.ndarray,
    var_index: np.ndarray,
    var_state: np.ndarray,
    var_lim: np.ndarray,
    margin: float,
) -> bool:
    """Rest every free unknown whose joint is past its stop by more than ``margin`` on
    that stop (var_state ±1); True where any was."""
    hit = False
    for i in range(var_index.size):
        vi = var_index[i]
        if vi >= 0 and var_state[vi] == 0 and abs(theta[i]) > var_lim[vi] + margin:
            var_state[vi] = 1 if theta[i] > 0 else -1
            hit = True
    return hit


@jit
def _joint_col(var_index: np.ndarray, col_of_var: np.ndarray, i: int) -> int:
    """Column of the unknown joint i follows; -1 where it is rigidly fixed or that unknown
    is not active."""
    vi = var_index[i]
    return col_of_var[vi] if vi >= 0 else -1


@jit
def _take_step(
    theta_out: np.ndarray,
    tension_out: np.ndarray,
    theta: np.ndarray,
    tension: np.ndarray,
    dx: np.ndarray,
    scale: float,
    var_index: np.ndarray,
    col_of_var: np.ndarray,
    col_of_t: np.ndarray,
) -> None:
    """theta_out, tension_out = theta, tension + scale · dx on the active unknowns (the
    outputs may be the inputs)."""
    for i in range(var_index.size):
        th = theta[i]
        col = _joint_col(var_index, col_of_var, i)
        if col >= 0:
            th = theta[i] + scale * dx[col]
        theta_out[i] = th
    for k in range(4):
        tk = tension[k]
        if col_of_t[k] >= 0:
            tk = tension[k] + scale * dx[col_of_t[k]]
        tension_out[k] = tk


@jit
def _assemble(
    theta: np.ndarray,
    tension: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    want_jac: bool,
    col_of_var: np.ndarray,
    col_of_t: np.ndarray,
    big_r: np.ndarray,
    big_a: np.ndarray,
    scratch: Scratch,
    ws: np.ndarray,
) -> float:
    """Reduced residual (q,) and (if ``want_jac``) Jacobian (q, q) over the active
    unknowns; returns the squared 2-norm of the residual. ``scratch``: from
    :func:`_scratch`."""
    n = ip[0]
    var_index = ip[HDR_I + n : HDR_I + 2 * n]
    len_scale = fp[7]
    avail = _avail(ip, fp)
    res, jac, dres_dt, length, dlen = scratch
    q = big_r.size
    if want_jac:
        jac[:, :] = 0.0
    evaluate(theta, tension, ip, fp, want_jac, res, jac, dres_dt, length, dlen, ws)
    big_r[:] = 0.0
    if want_jac:
        big_a[:, :] = 0.0
    for i in range(n):
        row = _joint_col(var_index, col_of_var, i)
        if row < 0:
            continue
        big_r[row] += res[i]
        if want_jac:
            for m in range(n):
                col = _joint_col(var_index, col_of_var, m)
                if col >= 0:
                    big_a[row, col] += jac[i, m]
            for k in range(4):
                if col_of_t[k] >= 0:
                    big_a[row, col_of_t[k]] += dres_dt[i, k]
    for k in range(4):
        row = col_of_t[k]
        if row < 0:
            continue
        big_r[row] = len_scale * (length[k] - avail[k])
        if want_jac:
            for m in range(n):
                col = _joint_col(var_index, col_of_var, m)
                if col >= 0:
                    big_a[row, col] += len_scale * dlen[m, k]
    merit = 0.0
    for i in range(q):
        merit += big_r[i] * big_r[i]
    return merit


@jit
def _max_abs(x: np.ndarray) -> float:
    out = 0.0
    for i in range(x.size):
        out = max(out, abs(x[i]))
    return out


@jit
def _lu_solve(mat: np.ndarray, rhs: np.ndarray) -> bool:
    """Solve mat x = rhs in place (rhs becomes x) by Gaussian elimination with partial
    pivoting; False when singular."""
    q = rhs.size
    for c in range(q):
        p = c
        best = abs(mat[c, c])
        for rr in range(c + 1, q):
            if abs(mat[rr, c]) > best:
                best = abs(mat[rr, c])
                p = rr
        if best < 1e-300:
            return False
        if p != c:
            for cc in range(q):
                tmp = mat[c, cc]
                mat[c, cc] = mat[p, cc]
                mat[p, cc] = tmp
            tmp = rhs[c]
            rhs[c] = rhs[p]
            rhs[p] = tmp
        for rr in range(c + 1, q):
            fct = mat[rr, c] / mat[c, c]
            if fct != 0.0:
                for cc in range(c, q):
                    mat[rr, cc] -= fct * mat[c, cc]
                rhs[rr] -= fct * rhs[c]
    for c in range(q - 1, -1, -1):
        acc = rhs[c]
        for cc in range(c + 1, q):
            acc -= mat[c, cc] * rhs[cc]
        rhs[c] = acc / mat[c, c]
    for c in range(q):
        if not math.isfinite(rhs[c]):
            return False
    return True


@jit
def newton(
    theta: np.ndarray,
    tension: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    var_state: np.ndarray,
    disp_state: np.ndarray,
    info: np.ndarray,
    ws: np.ndarray,
) -> int:
    """Damped Newton on the active unknowns (free vars and taut displaced tendons).

    ``info``: [residual, iterations so far (accumulated)]. Returns a status code. The
    Jacobian is only formed where another step is needed.
    """
    n = ip[0]
    nvar = ip[1]
    max_iter = ip[3]
    var_index = ip[HDR_I + n : HDR_I + 2 * n]
    tol = fp[6]
    var_lim = _var_lim(ip, fp)
    col_of_var, col_of_t, nang, q = _columns(var_state, disp_state, nvar)
    constrained = q > nang
    scratch = _scratch(n)
    big_r = np.zeros(q)
    big_a = np.zeros((q, q))
    th_trial = np.empty(n)
    t_trial = np.empty(4)
    r_trial = np.zeros(q)
    dx = np.empty(q)
    if q == 0:
        info[0] = 0.0
        return 0
    merit = _assemble(theta, tension, ip, fp, True, col_of_var, col_of_t, big_r, big_a, scratch, ws)
    norm = _max_abs(big_r)
    poor = 0
    for it in range(max_iter + 1):
        info[0] = norm
        if norm <= tol:
            return 0
        if it == max_iter:
            break
        info[1] += 1.0
        for i in range(q):
            dx[i] = -big_r[i]
        if not _lu_solve(big_a, dx):
            return 2
        # A Newton step against the joint moments (dx · r > 0 over the angles: the stiffness
        # is not positive there, e.g. a tendon pulled far past the buckling tension) walks
        # uphill toward the wrong stop, where the active set releases it again, without
        # end. Hand such a start to pseudo-transient continuation, which follows the moments.
        # (only without taut displacement-controlled tendons: with their length equations
        # the angle step may rightly go against the moments to meet a length)
        uphill = 0.0
        if not constrained:
            for v in range(nvar):
                if col_of_var[v] >= 0:
                    uphill += dx[col_of_var[v]] * big_r[col_of_var[v]]
        if uphill > 0.0:
            return 1
        # cap the angle step at 0.3 rad (keeps the first steps inside the model's domain)
        amax = 0.0
        for v in range(nvar):
            if col_of_var[v] >= 0:
                amax = max(amax, abs(dx[col_of_var[v]]))
        alpha = 1.0 if amax <= 0.3 else 0.3 / amax
        m2 = merit
        for _ls in range(40):
            _take_step(
                th_trial, t_trial, theta, tension, dx, alpha, var_index, col_of_var, col_of_t
            )
            m2 = _assemble(
                th_trial, t_trial, ip, fp, False, col_of_var, col_of_t, r_trial, big_a, scratch, ws
            )
            if m2 <= (1.0 - 1e-4 * alpha) * merit or m2 == 0.0:
                break
            alpha *= 0.5
        # (without descent the smallest step is taken; the iteration limit reports a stall)
        if alpha < 0.1:
            poor += 1
            if poor >= 8:
                return 1  # stalled: solve_one falls back to pseudo-transient continuation
        for i in range(n):
            theta[i] = th_trial[i]
        for k in range(4):
            tension[k] = t_trial[k]
        # an iterate beyond a stop: rest that unknown on the stop and let the active set
        # decide (it releases the stop again if the stop would have to pull)
        if _mark_stops(theta, var_index, var_state, var_lim, 0.0):
            return 4
        norm = _max_abs(r_trial)
        if norm <= tol:
            info[0] = norm
            return 0
        merit = _assemble(
            theta, tension, ip, fp, True, col_of_var, col_of_t, big_r, big_a, scratch, ws
        )
        norm = _max_abs(big_r)
    return 1


@jit
def ptc(
    theta: np.ndarray,
    tension: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    var_state: np.ndarray,
    disp_state: np.ndarray,
    info: np.ndarray,
    ws: np.ndarray,
    max_steps: int,
) -> int:
    """Pseudo-transient continuation, the fallback when plain Newton stalls: steps
    ``(A + λ I_θ) dx = −r`` with λ, a fictitious spring to the current iterate, starting
    at the mean joint stiffness and shrinking with the residual (switched evolution
    relaxation), so the iteration follows the damped motion toward a stable equilibrium
    and becomes Newton's method near it. Same status codes as :func:`newton`."""
    n = ip[0]
    nvar = ip[1]
    var_index = ip[HDR_I + n : HDR_I + 2 * n]
    tol = fp[6]
    kscale = fp[7] * fp[2]  # len_scale · r = mean joint stiffness
    var_lim = _var_lim(ip, fp)
    col_of_var, col_of_t, nang, q = _columns(var_state, disp_state, nvar)
    scratch = _scratch(n)
    big_r = np.zeros(q)
    big_a = np.zeros((q, q))
    dx = np.empty(q)
    if q == 0:
        info[0] = 0.0
        return 0
    lam = kscale
    _assemble(theta, tension, ip, fp, True, col_of_var, col_of_t, big_r, big_a, scratch, ws)
    norm = _max_abs(big_r)
    for _step in range(max_steps):
        info[0] = norm
        if norm <= tol:
            return 0
        info[1] += 1.0
        for i in range(q):
            dx[i] = -big_r[i]
        for i in range(nang):
            big_a[i, i] += lam
        solved = _lu_solve(big_a, dx)
        uphill = 0.0
        if solved and q == nang:  # no length equations (see newton)
            for i in range(nang):
                uphill += dx[i] * big_r[i]
        # singular, or still uphill (the stiffness is more negative than −λ: a tendon far
        # past its buckling tension): a stiffer fictitious spring, until the step follows
        # the joint moments
        if not solved or (uphill > 0.0 and lam < 1e12 * kscale):
            lam *= 10.0
            _assemble(theta, tension, ip, fp, True, col_of_var, col_of_t, big_r, big_a, scratch, ws)
            continue
        amax = 0.0
        for i in range(nang):
            amax = max(amax, abs(dx[i]))
        scale = 1.0 if amax <= 0.1 else 0.1 / amax
        _take_step(theta, tension, theta, tension, dx, scale, var_index, col_of_var, col_of_t)
        if _mark_stops(theta, var_index, var_state, var_lim, 0.0):
            return 4
        _assemble(theta, tension, ip, fp, True, col_of_var, col_of_t, big_r, big_a, scratch, ws)
        new = _max_abs(big_r)
        ratio = new / norm if norm > 0 else 1.0
        lam = min(max(lam * ratio, 1e-14 * kscale), 1e6 * kscale)
        norm = new
    info[0] = norm
    return 1


@jit
def _active_set(
    theta: np.ndarray,
    tension: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    var_state: np.ndarray,
    disp_state: np.ndarray,
    info: np.ndarray,
) -> int:
    """Newton inside an active-set loop for joint stops and slack tendons.

    theta (n,), tension (4,): start in, solution out. var_state (nvar,): 0 free, ±1 at
    the ± stop (in/out). disp_state (4,): 0 force-controlled, 1 taut, 2 slack (in/out).
    info (3,): residual, iterations, stop moment violations fixed (diagnostic).
    """
    n = ip[0]
    nvar = ip[1]
    var_index = ip[HDR_I + n : HDR_I + 2 * n]
    tol = fp[6]
    var_lim = _var_lim(ip, fp)
    avail = _avail(ip, fp)
    res, jac, dres_dt, length, dlen = _scratch(n)
    qsum = np.zeros(max(nvar, 1))
    ws = np.empty(workspace_size(n))
    th_start = np.empty(n)
    t_start = np.empty(4)
    for _outer in range(4 * (nvar + 4) + 8):
        for i in range(n):
            vi = var_index[i]
            if vi >= 0 and var_state[vi] != 0:
                theta[i] = var_state[vi] * var_lim[vi]
        for k in range(4):
            if disp_state[k] == 2:
                tension[k] = 0.0
        for i in range(n):
            th_start[i] = theta[i]
        for k in range(4):
            t_start[k] = tension[k]
        status = newton(theta, tension, ip, fp, var_state, disp_state, info, ws)
        if status == 1 or status == 2:
            # Newton stalled: restart from the same point with pseudo-transient continuation
            for i in range(n):
                theta[i] = th_start[i]
            for k in range(4):
                tension[k] = t_start[k]
            status = ptc(theta, tension, ip, fp, var_state, disp_state, info, ws, 20 * ip[3])
        if status == 4:
            continue
        if status != 0:
            return status
        changed = _mark_stops(theta, var_index, var_state, var_lim, 1e-12)
        for k in range(4):
            if disp_state[k] == 1 and tension[k] < 0.0:
                disp_state[k] = 2
                tension[k] = 0.0
                changed = True
        if changed:
            continue
        constrained = False
        for v in range(nvar):
            if var_state[v] != 0:
                constrained = True
        for k in range(4):
            if disp_state[k] == 2:
                constrained = True
        if not constrained:
            return 0
        evaluate(theta, tension, ip, fp, False, res, jac, dres_dt, length, dlen, ws)
        qsum[:] = 0.0
        for i in range(n):
            vi = var_index[i]
            if vi >= 0:
                qsum[vi] += res[i]
        for v in range(nvar):
            # the stop supplies the moment qsum: at +limit it may only push back (<= 0)
            if var_state[v] != 0 and var_state[v] * qsum[v] > tol:
                var_state[v] = 0
                changed = True
        for k in range(4):
            if disp_state[k] == 2 and length[k] > avail[k] + 1e-15:
                disp_state[k] = 1
                changed = True
        if not changed:
            return 0
    return 3


@jit(batch=True)
def solve_many(
    thetas: np.ndarray,
    tensions: np.ndarray,
    forces: np.ndarray,
    avails: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    var_states: np.ndarray,
    disp_states: np.ndarray,
    infos: np.ndarray,
    status: np.ndarray,
    warm: bool,
) -> None:
    """Solve B cases: per case its start angles (B, n), tensions (B, 4), tip force (B, 3)
    and available lengths (B, 4); results in place. ``warm``: start case i from the
    solution of case i-1 (continuation along a sweep) where that converged."""
    n = ip[0]
    o_force = HDR_F + 2 * n + 4
    f = fp.copy()
    f_avail = _avail(ip, f)
    vs0 = var_states[0].copy()
    ds0 = disp_states[0].copy()
    for b in range(thetas.shape[0]):
        for a in range(3):
            f[o_force + a] = forces[b, a]
        for k in range(4):
            f_avail[k] = avails[b, k]
        if warm and b > 0 and status[b - 1] == 0:
            for i in range(n):
                thetas[b, i] = thetas[b - 1, i]
            for k in range(4):
                if disp_states[b, k] != 0:
                    tensions[b, k] = tensions[b - 1, k] if tensions[b - 1, k] > 0 else 0.0
            var_states[b, :] = var_states[b - 1, :]
            disp_states[b, :] = disp_states[b - 1, :]
        else:
            var_states[b, :] = vs0
            disp_states[b, :] = ds0
        status[b] = solve_one(
            thetas[b], tensions[b], ip, f, var_states[b], disp_states[b], infos[b]
        )


@jit
def solve_one(
    theta: np.ndarray,
    tension: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    var_state: np.ndarray,
    disp_state: np.ndarray,
    info: np.ndarray,
) -> int:
    """Solve one equilibrium (see :func:`_active_set`); where that fails from the given
    start, ramp the loads (tip force, gravity, force-controlled tensions, displacements)
    up in 8 stages from the same start, each stage starting from the last.

    theta (n,), tension (4,): start in, solution out. var_state (nvar,): 0 free, ±1 at
    the ± stop (in/out). disp_state (4,): 0 force-controlled, 1 taut, 2 slack (in/out).
    info (3,): residual, iterations.
    """
    n = ip[0]
    info[1] = 0.0
    # a displacement-controlled tendon whose path at the start is shorter than what the
    # motor let out starts slack (the active set tightens it again where needed)
    res, jac, dres_dt, length, dlen = _scratch(n)
    ws = np.empty(workspace_size(n))
    evaluate(theta, tension, ip, fp, False, res, jac, dres_dt, length, dlen, ws)
    avail = _avail(ip, fp)
    for k in range(4):
        if disp_state[k] == 1 and length[k] < avail[k]:
            disp_state[k] = 2
            tension[k] = 0.0
    th0 = theta.copy()
    t0 = tension.copy()
    vs0 = var_state.copy()
    ds0 = disp_state.copy()
    status = _active_set(theta, tension, ip, fp, var_state, disp_state, info)
    if status == 0:
        return 0
    o_load = HDR_F + 2 * n + 4
    straight = n * fp[3]
    fr = fp.copy()
    fr_avail = _avail(ip, fr)
    theta[:] = th0
    var_state[:] = vs0
    disp_state[:] = ds0
    for stage in range(1, 9):
        s = stage / 8.0
        for a in range(6):
            fr[o_load + a] = s * fp[o_load + a]
        for k in range(4):
            fr_avail[k] = straight + s * (avail[k] - straight)
            if disp_state[k] == 0:
                tension[k] = s * t0[k]
            elif stage == 1:
                tension[k] = 0.0
        status = _active_set(theta, tension, ip, fr, var_state, disp_state, info)
        if status != 0:
            return status
    return status
