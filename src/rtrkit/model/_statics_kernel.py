"""The statics Newton loop, written once in scalar-loop form.

Compiled with numba when the optional ``fast`` extra is installed (and the environment
variable ``RTRKIT_NO_NUMBA`` is not set); otherwise the very same functions run as
plain Python (correct, about a hundred times slower). :mod:`rtrkit.model.statics` is the
public interface; this module has no validation and trusts its packed inputs.

Packed inputs (built by :func:`rtrkit.model.statics_problem._pack`):

* ``ip`` (int64): ``[n, nvar, tipframe, max_iter, axis(n), var_index(n), disp(4)]``
  where ``var_index[j]`` is the unknown angle joint j follows (-1 = rigidly fixed) and
  ``disp[k]`` is 1 for a displacement-controlled tendon.
* ``fp`` (float64): ``[d1, d3, r, L, tip, mu, tol, len_scale, K(n), theta0(n), sgn(4),
  force(3), gravity(3), mass(n), var_limit(nvar), avail(4), pulley(3), weight]``;
  ``avail[k]`` is the length tendon k may have (N·L − Δ_k); ``pulley`` (base frame, m)
  and ``weight`` (m·g, N; 0 = none) describe a payload hung over a fixed pulley (its
  world force and Jacobian terms: :mod:`rtrkit.model._loads_kernel`).

Status codes: 0 converged, 1 Newton stalled / iteration limit, 2 singular Jacobian,
3 the stop / slack active set did not settle (4, internal: an iterate reached a stop).

This module holds the solver loop (Newton, pseudo-transient continuation, the stop /
slack active set, the batch driver); the residual and Jacobian it calls, and the choice
of compiler, are :mod:`rtrkit.model._statics_kernel_eval` (re-exported here).

Numba's on-disk cache keys a function by its own module's source text: a compiled caller
here keeps the callees it was compiled with until this file changes (and a stale caller
can crash: "'descr' is NULL"). :data:`CALLEE_SOURCES_SHA256` makes this file change with
its callees' modules; tests/test_lazy_kernels.py checks it.
"""

from __future__ import annotations

import math

import numpy as np

from rtrkit.model._statics_kernel_eval import (
    COMPILED,
    HDR_F,
    HDR_I,
    KERNELS,
    Scratch,
    _avail,
    _payload,
    _scratch,
    _var_lim,
    evaluate,
    form_derivs,
    jit,
    workspace_size,
)

__all__ = [
    "COMPILED",
    "HDR_F",
    "HDR_I",
    "KERNELS",
    "STATUS_TEXT",
    "Scratch",
    "evaluate",
    "form_derivs",
    "jit",
    "solve_many",
    "solve_one",
    "solve_packed",
    "workspace_size",
]

#: sha256 of the source of :mod:`rtrkit.model._statics_kernel_eval` followed by that of
#: :mod:`rtrkit.model._loads_kernel`, the kernels this module calls (the module docstring)
CALLEE_SOURCES_SHA256 = "9a920738e6a27f5b41c45bd37ca8cf5fc0b57b58fc9df33b61b985a9f4f219f9"

STATUS_TEXT = {
    0: "converged",
    1: "Newton iteration did not converge",
    2: "singular Jacobian (a displacement-controlled tendon that moves no free joint?)",
    3: "the set of joints at their stops / slack tendons did not settle",
}


@jit
def _columns(
    var_state: np.ndarray, disp_state: np.ndarray, nvar: int
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Columns of the reduced system: col_of_var (nvar,) for the free unknowns, then
    col_of_t (4,) for the taut displacement-controlled tendons (-1: not an unknown);
    also the number of angle columns and of all columns."""
    cols = np.full(nvar + 4, -1, dtype=np.int64)  # one allocation, two views
    col_of_var = cols[:nvar]
    col_of_t = cols[nvar:]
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
    ov = (
        HDR_I + n
    )  # var_index (n) in ip, read by offset (no views: see _statics_kernel_eval.ws_offsets)
    len_scale = fp[7]
    oa = HDR_F + 3 * n + 10 + ip[1]  # avail (4) in fp (_avail)
    res, jac, dres_dt, length, dlen = scratch
    q = big_r.size
    if want_jac:
        jac[:, :] = 0.0
    evaluate(theta, tension, ip, fp, want_jac, res, jac, dres_dt, length, dlen, ws)
    big_r[:] = 0.0
    if want_jac:
        big_a[:, :] = 0.0
    for i in range(n):
        vi = ip[ov + i]
        row = col_of_var[vi] if vi >= 0 else -1  # _joint_col
        if row < 0:
            continue
        big_r[row] += res[i]
        if want_jac:
            for m in range(n):
                vm = ip[ov + m]
                col = col_of_var[vm] if vm >= 0 else -1
                if col >= 0:
                    big_a[row, col] += jac[i, m]
            for k in range(4):
                if col_of_t[k] >= 0:
                    big_a[row, col_of_t[k]] += dres_dt[i, k]
    for k in range(4):
        row = col_of_t[k]
        if row < 0:
            continue
        big_r[row] = len_scale * (length[k] - fp[oa + k])
        if want_jac:
            for m in range(n):
                vm = ip[ov + m]
                col = col_of_var[vm] if vm >= 0 else -1
                if col >= 0:
                    big_a[row, col] += len_scale * dlen[m, k]
    # the sum of squares, or inf once a residual is beyond MERIT_MAX_ABS (or not finite):
    # its square would overflow (a load of 1e150 N or N·m is no robot's; the callers
    # report the solve as not converged instead of computing with inf)
    merit = 0.0
    for i in range(q):
        if not abs(big_r[i]) <= MERIT_MAX_ABS:
            return math.inf
        merit += big_r[i] * big_r[i]
    return merit


#: the largest residual component whose square (summed over the unknowns) stays finite
MERIT_MAX_ABS = 1e150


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
    scratch: Scratch,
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
    # scratch: the caller's buffers for evaluate (res, jac, dres_dt, length, dlen)
    # one allocation for the step's buffers (_assemble zeroes the residuals, and the
    # Jacobian where it forms one; the first call forms one)
    buf = np.empty(3 * q + n + 4 + q * q)
    big_r = buf[:q]
    r_trial = buf[q : 2 * q]
    dx = buf[2 * q : 3 * q]
    th_trial = buf[3 * q : 3 * q + n]
    t_trial = buf[3 * q + n : 3 * q + n + 4]
    big_a = buf[3 * q + n + 4 :].reshape((q, q))
    if q == 0:
        info[0] = 0.0
        return 0
    merit = _assemble(theta, tension, ip, fp, True, col_of_var, col_of_t, big_r, big_a, scratch, ws)
    norm = _max_abs(big_r)
    if not math.isfinite(merit):  # loads beyond any robot's (MERIT_MAX_ABS): no Newton step
        info[0] = norm
        return 1
    poor = 0
    prev_norm = -1.0  # the residual one iteration back (none yet)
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
        # the first (full or capped) trial also forms its Jacobian into big_a (the LU
        # solve has used it up): where that trial is taken, the next iteration has it
        # without evaluating the same point again. Not where quadratic convergence
        # (r_next ≈ C r², C from the last two residuals) predicts the trial to end the
        # solve: that Jacobian would not be used. Either way the same point gets the same
        # Jacobian (formed now or after the step), so the iterates do not depend on it.
        first_jac = not (
            prev_norm > 0.0 and norm * norm * norm < 1e-2 * tol * prev_norm * prev_norm
        )
        trial_jac = False
        for _ls in range(40):
            _take_step(
                th_trial, t_trial, theta, tension, dx, alpha, var_index, col_of_var, col_of_t
            )
            trial_jac = first_jac and _ls == 0
            m2 = _assemble(
                th_trial,
                t_trial,
                ip,
                fp,
                trial_jac,
                col_of_var,
                col_of_t,
                r_trial,
                big_a,
                scratch,
                ws,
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
        prev_norm = norm
        norm = _max_abs(r_trial)
        if norm <= tol:
            info[0] = norm
            return 0
        if trial_jac:  # the accepted point is the first trial: its residual and Jacobian
            for i in range(q):
                big_r[i] = r_trial[i]
            merit = m2
        else:
            merit = _assemble(
                theta, tension, ip, fp, True, col_of_var, col_of_t, big_r, big_a, scratch, ws
            )
        norm = _max_abs(big_r)
        if not math.isfinite(merit):
            info[0] = norm
            return 1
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
    scratch: Scratch,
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
    # scratch: the caller's buffers for evaluate
    buf = np.empty(2 * q + q * q)  # as in newton
    big_r = buf[:q]
    dx = buf[q : 2 * q]
    big_a = buf[2 * q :].reshape((q, q))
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
        # the joint moments. The spring acts on the angles only: a system still singular
        # with it at 1e12 times the joint stiffness is singular in the tension columns
        # (dependent length equations, e.g. both tendons of a pair displacement-controlled
        # at the straight posture): report it instead of growing λ without bound
        if not solved and lam >= 1e12 * kscale:
            info[0] = norm
            return 2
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
    # evaluate's outputs (as _scratch makes them), its workspace and the start copy: one
    # allocation
    nn = n * n
    o_ws = 9 * n + nn + 4
    n_ws = workspace_size(n)
    buf = np.empty(o_ws + n_ws + n + 4)
    res = buf[:n]
    jac = buf[n : n + nn].reshape((n, n))
    jac[:, :] = 0.0
    dres_dt = buf[n + nn : 5 * n + nn].reshape((n, 4))
    length = buf[5 * n + nn : 5 * n + nn + 4]
    dlen = buf[5 * n + nn + 4 : o_ws].reshape((n, 4))
    scratch = (res, jac, dres_dt, length, dlen)
    ws = buf[o_ws : o_ws + n_ws]
    th_start = buf[o_ws + n_ws : o_ws + n_ws + n]
    t_start = buf[o_ws + n_ws + n : o_ws + n_ws + n + 4]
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
        status = newton(theta, tension, ip, fp, var_state, disp_state, info, ws, scratch)
        if status == 1 or status == 2:
            # Newton stalled: restart from the same point with pseudo-transient continuation
            for i in range(n):
                theta[i] = th_start[i]
            for k in range(4):
                tension[k] = t_start[k]
            status = ptc(
                theta, tension, ip, fp, var_state, disp_state, info, ws, scratch, 20 * ip[3]
            )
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
        qsum = np.zeros(max(nvar, 1))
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
    any_taut = False
    for k in range(4):
        if disp_state[k] == 1:
            any_taut = True
    if any_taut:
        res, jac, dres_dt, length, dlen = _scratch(n)
        ws = np.empty(workspace_size(n))
        evaluate(theta, tension, ip, fp, False, res, jac, dres_dt, length, dlen, ws)
        avail = _avail(ip, fp)
        for k in range(4):
            if disp_state[k] == 1 and length[k] < avail[k]:
                disp_state[k] = 2
                tension[k] = 0.0
    # the start, for the ramp (two allocations, not four)
    nvar = ip[1]
    save = np.empty(n + 4)
    th0 = save[:n]
    t0 = save[n:]
    th0[:] = theta
    t0[:] = tension
    isave = np.empty(nvar + 4, dtype=np.int64)
    vs0 = isave[:nvar]
    ds0 = isave[nvar:]
    vs0[:] = var_state
    ds0[:] = disp_state
    status = _active_set(theta, tension, ip, fp, var_state, disp_state, info)
    if status == 0:
        return 0
    status = _ramped(theta, tension, ip, fp, var_state, disp_state, info, th0, t0, vs0, ds0)
    if status != 0:
        start_norm = _start_norm(th0, t0, ip, fp, ds0)
        if not _sane(theta, tension, info, start_norm, fp[6]):
            # a failed solve that ran away (non-finite, or far worse than its start)
            # reports its start as the best iterate, not the runaway one
            theta[:] = th0
            tension[:] = t0
            var_state[:] = vs0
            disp_state[:] = ds0
            info[0] = start_norm
    return status


@jit
def _start_norm(
    theta: np.ndarray, tension: np.ndarray, ip: np.ndarray, fp: np.ndarray, disp_state: np.ndarray
) -> float:
    """The start's residual as the solver measures it: free joints' moments, taut
    displacement-controlled tendons' length errors scaled by len_scale (only a failed
    solve needs it)."""
    n = ip[0]
    res, jac, dres_dt, length, dlen = _scratch(n)
    ws = np.empty(workspace_size(n))
    evaluate(theta, tension, ip, fp, False, res, jac, dres_dt, length, dlen, ws)
    avail = _avail(ip, fp)
    var_index = ip[HDR_I + n : HDR_I + 2 * n]
    start_norm = 0.0
    for i in range(n):
        if var_index[i] >= 0:
            start_norm = max(start_norm, abs(res[i]))
    for k in range(4):
        if disp_state[k] == 1:
            start_norm = max(start_norm, fp[7] * abs(length[k] - avail[k]))
    return start_norm


@jit
def solve_packed(
    theta: np.ndarray, tension: np.ndarray, ip: np.ndarray, fpx: np.ndarray, st: np.ndarray
) -> int:
    """:func:`solve_one` for :class:`rtrkit.model.statics.PreparedSolve`, its state packed
    into two arrays (each array argument costs the dispatcher ~0.2 µs): ``fpx`` is ``fp``
    (``st[0]`` floats) followed by ``info`` (3,); ``st`` (int64) is ``[len(fp),
    var_state (nvar), disp_state (4), disp_state0 (4)]``. Resets the active set (every
    unknown free, disp_state = disp_state0) and info first."""
    m = st[0]
    nvar = ip[1]
    fp = fpx[:m]
    info = fpx[m : m + 3]
    var_state = st[1 : 1 + nvar]
    disp_state = st[1 + nvar : 5 + nvar]
    disp_state0 = st[5 + nvar : 9 + nvar]
    var_state[:] = 0
    disp_state[:] = disp_state0
    info[:] = 0.0
    return solve_one(theta, tension, ip, fp, var_state, disp_state, info)


@jit
def _sane(
    theta: np.ndarray, tension: np.ndarray, info: np.ndarray, start_norm: float, tol: float
) -> bool:
    """A failed iterate is worth reporting: finite, residual within 1e3 of the start's."""
    for v in theta:
        if not math.isfinite(v):
            return False
    for v in tension:
        if not math.isfinite(v):
            return False
    return math.isfinite(info[0]) and info[0] <= 1e3 * max(start_norm, tol)


@jit
def _ramped(
    theta: np.ndarray,
    tension: np.ndarray,
    ip: np.ndarray,
    fp: np.ndarray,
    var_state: np.ndarray,
    disp_state: np.ndarray,
    info: np.ndarray,
    th0: np.ndarray,
    t0: np.ndarray,
    vs0: np.ndarray,
    ds0: np.ndarray,
) -> int:
    """The loads ramped up in 8 stages from the start (th0, t0, vs0, ds0)."""
    n = ip[0]
    avail = _avail(ip, fp)
    status = 0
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
        _payload(ip, fr)[3] = s * _payload(ip, fp)[3]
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
