"""The statics problem: validated inputs packed for the compiled kernel, and its linearisation.

:func:`_build` checks every input of :func:`rtrkit.model.statics.solve` (field, value,
valid range), chooses the unknowns (one angle per joint that is not rigidly locked, or per
segment and axis group of a TDR; a tension per displacement-controlled tendon) and packs
everything into the integer and float vectors the kernel reads
(:mod:`rtrkit.model._statics_kernel`: ``ip``, ``fp``). :func:`_evaluate` runs the
kernel's residual and analytic Jacobian once; :func:`_reduce` restricts them to the free
unknowns and the taut displacement-controlled tendons (the stiffness ``A = ∂r/∂θ``,
``B = ∂r/∂T`` and the length constraint ``G``) for the stability test and the tip
compliance (:mod:`rtrkit.model.compliance`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model import _statics_kernel as _k
from rtrkit.model._checks import checked_vector
from rtrkit.model.errors import CommandError
from rtrkit.model.loads import Payload
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.tendons import FORM, straight_lengths

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class _Problem:
    robot: Robot
    ip: NDArray[np.int64]
    fp: FloatArray
    theta0: FloatArray  # start angles (n,)
    tension0: FloatArray  # start tensions (4,)
    disp_state0: NDArray[np.int64]  # (4,)
    var_index: NDArray[np.int64]
    nvar: int
    var_limit: FloatArray
    disp_target: FloatArray  # (4,) NaN where force-controlled
    locked: NDArray[np.bool_]
    theta_lock: FloatArray
    mu: float
    sgn: FloatArray
    force: FloatArray
    force_frame: str
    gravity: FloatArray
    mass: FloatArray
    tol: float
    payload: Payload | None = None


_vec = checked_vector


def _build(
    robot: Robot,
    locked: ArrayLike,
    theta_lock_rad: ArrayLike,
    *,
    tension_n: ArrayLike | None,
    displacement_m: Mapping[int, float] | None,
    motion_sign: ArrayLike | None,
    mu: float | None,
    tip_force_n: ArrayLike | None,
    force_frame: str,
    gravity_m_s2: ArrayLike | None,
    link_mass_kg: float | ArrayLike,
    theta_init_rad: ArrayLike | None,
    tol: float,
    max_iter: int,
    payload: Payload | None = None,
) -> _Problem:
    """Check the inputs of a solve and pack them for the kernel (see the module docstring)."""
    if robot.has_tendon_sets:
        raise CommandError(
            f"{robot.name} has tendon_sets (a tendon set per segment); this solver knows "
            "one tendon set t1..t4: use rtrkit.model.routed_statics.solve_routed (or `rtr coupling`)"
        )
    lk, th_lock = _locks(robot, locked, theta_lock_rad)
    tension, sgn, mu_v = _tendons(robot, tension_n, motion_sign, mu)
    force, grav, mass = _loads(robot, tip_force_n, force_frame, gravity_m_s2, link_mass_kg)
    if not (tol > 0) or not math.isfinite(tol):
        raise CommandError(f"tol: {tol}; it must be > 0 (N·m)")
    if not 1 <= int(max_iter) <= 10000:
        raise CommandError(f"max_iter: {max_iter}; valid range is 1..10000")
    if payload is not None and not isinstance(payload, Payload):
        raise CommandError(f"payload: {payload!r}; expected rtrkit.model.loads.Payload or None")
    kk, th0, var_index, nvar, var_limit, start = _unknowns(robot, lk, th_lock, theta_init_rad)
    disp_state, disp_target, avail = _displacement_targets(robot, var_index, displacement_m)
    kscale = float(np.mean(kk[var_index >= 0])) if nvar else float(np.mean(kk))
    ip, fp = _pack(
        robot,
        var_index,
        nvar,
        disp_state,
        [
            kk,
            th0,
            sgn,
            force,
            grav,
            mass,
            var_limit,
            avail,
            np.zeros(4) if payload is None else payload.packed(),
        ],
        mu_v=mu_v,
        tol=tol,
        max_iter=max_iter,
        force_frame=force_frame,
        kscale=kscale,
    )
    return _Problem(
        robot=robot,
        ip=ip,
        fp=fp,
        theta0=start,
        tension0=tension,
        disp_state0=disp_state,
        var_index=var_index,
        nvar=nvar,
        var_limit=var_limit,
        disp_target=disp_target,
        locked=lk,
        theta_lock=th_lock,
        mu=mu_v,
        sgn=sgn,
        force=force,
        force_frame=force_frame,
        gravity=grav,
        mass=mass,
        tol=float(tol),
        payload=payload,
    )


def _locks(
    robot: Robot, locked: ArrayLike, theta_lock_rad: ArrayLike
) -> tuple[NDArray[np.bool_], FloatArray]:
    """The lock pattern (n,) bool and lock angles (n,) rad, locked joints within limits."""
    n = robot.n_joints
    lk = np.asarray(locked)
    if lk.shape != (n,):
        raise CommandError(f"locked: shape {lk.shape}; {robot.name} needs ({n},) booleans")
    lk = lk.astype(bool)
    th_lock = _vec(theta_lock_rad, (n,), "theta_lock_rad")
    over = np.flatnonzero(lk & (np.abs(th_lock) > robot.limit_rad + 1e-9))
    if over.size:
        j = int(over[0])
        raise CommandError(
            f"theta_lock_rad: joint {j + 1} locked at {math.degrees(th_lock[j]):.4g}°, beyond its "
            f"limit ±{math.degrees(robot.limit_rad[j]):.4g}°"
        )
    return lk, th_lock


def _tendons(
    robot: Robot, tension_n: ArrayLike | None, motion_sign: ArrayLike | None, mu: float | None
) -> tuple[FloatArray, FloatArray, float]:
    """Motor-side tensions (4,) N, motion signs (4,) ±1 and the friction coefficient."""
    tension = _vec(tension_n, (4,), "tension_n")
    if np.any(tension < 0):
        raise CommandError(
            f"tension_n: {tension.tolist()} N; tensions must be >= 0 (a tendon cannot push)"
        )
    sgn = _vec(motion_sign, (4,), "motion_sign", default=1.0)
    if not np.all((sgn == 1.0) | (sgn == -1.0)):
        raise CommandError(
            f"motion_sign: {sgn.tolist()}; each entry must be +1 (pulling in) or -1 (paying out)"
        )
    mu_v = robot.mu if mu is None else float(mu)
    if not (0.0 <= mu_v <= 2.0) or not math.isfinite(mu_v):
        raise CommandError(f"mu: {mu_v}; valid range is [0, 2]")
    return tension, sgn, mu_v


def _loads(
    robot: Robot,
    tip_force_n: ArrayLike | None,
    force_frame: str,
    gravity_m_s2: ArrayLike | None,
    link_mass_kg: float | ArrayLike,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Tip force (3,) N in ``force_frame``, gravity (3,) m/s², link masses (n,) kg."""
    n = robot.n_joints
    if force_frame not in ("world", "tip"):
        raise CommandError(f"force_frame: {force_frame!r}; valid: 'world', 'tip'")
    force = _vec(tip_force_n, (3,), "tip_force_n")
    grav = _vec(gravity_m_s2, (3,), "gravity_m_s2")
    mass = _vec(link_mass_kg, (n,), "link_mass_kg")
    if np.any(mass < 0):
        raise CommandError(f"link_mass_kg: {mass.tolist()}; masses must be >= 0 kg")
    return force, grav, mass


def _unknowns(
    robot: Robot,
    lk: NDArray[np.bool_],
    th_lock: FloatArray,
    theta_init_rad: ArrayLike | None,
) -> tuple[FloatArray, FloatArray, NDArray[np.int64], int, FloatArray, FloatArray]:
    """Joint stiffness (n,) and rest angles (n,) (compliant locks: ``k_lock`` about the
    lock angle), the unknown each joint follows (n,) (-1: rigidly locked), their count,
    their limits (nvar,) and the start angles (n,) clipped into them."""
    n = robot.n_joints
    rigid = lk if robot.k_lock_per_joint is None else np.zeros(n, dtype=bool)
    kk = robot.k_free_per_joint.copy()
    th0 = np.zeros(n)
    if robot.k_lock_per_joint is not None:
        kk[lk] = robot.k_lock_per_joint[lk]
        th0[lk] = th_lock[lk]
    # unknown angles: one per non-rigid joint (RTR) or per (segment, axis group) (TDR)
    var_index = np.full(n, -1, dtype=np.int64)
    keys: dict[tuple[int, int], int] = {}
    for j in range(n):
        if rigid[j]:
            continue
        key = (int(robot.segment_index[j]), int(robot.axis_index[j])) if robot.is_tdr else (j, 0)
        var_index[j] = keys.setdefault(key, len(keys))
    nvar = len(keys)
    has = var_index >= 0
    start = (
        th_lock.copy() if theta_init_rad is None else _vec(theta_init_rad, (n,), "theta_init_rad")
    )
    if robot.is_tdr:
        var_limit = np.array([robot.limit_rad[var_index == v].min() for v in range(nvar)])
        for v in range(nvar):
            sel = var_index == v
            start[sel] = np.clip(np.mean(start[sel]), -var_limit[v], var_limit[v])
    else:  # one joint per unknown, in joint order
        var_limit = robot.limit_rad[has].copy()
        start[has] = np.clip(start[has], -var_limit, var_limit)
    start[rigid] = th_lock[rigid]
    return kk, th0, var_index, nvar, var_limit, start


def _displacement_targets(
    robot: Robot, var_index: NDArray[np.int64], displacement_m: Mapping[int, float] | None
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """Per tendon (4,): 1 where displacement-controlled, the commanded Δ (NaN elsewhere)
    and the path length it leaves (N·L − Δ)."""
    disp_state = np.zeros(4, dtype=np.int64)
    disp_target = np.full(4, np.nan)
    avail = straight_lengths(robot).astype(float)
    for key_k, delta in (displacement_m or {}).items():
        k = int(key_k)
        if not 0 <= k <= 3:
            raise CommandError(
                f"displacement_m: tendon index {key_k}; valid indices are 0..3 (t1..t4)"
            )
        d = float(delta)
        if not math.isfinite(d) or abs(d) > robot.n_joints * robot.pitch_m:
            raise CommandError(
                f"displacement_m {TENDON_NAMES[k]}: {d} m; valid range is "
                f"±{robot.n_joints * robot.pitch_m:.4g} m"
            )
        bends = FORM[robot.axis_index[var_index >= 0], k] != 0
        if not np.any(bends):
            raise CommandError(
                f"displacement_m {TENDON_NAMES[k]}: the tendon bends none of the joints that can "
                f"move (on {robot.name} with this lock pattern); give it a tension instead"
            )
        disp_state[k] = 1
        disp_target[k] = d
        avail[k] -= d
    return disp_state, disp_target, avail


def _pack(
    robot: Robot,
    var_index: NDArray[np.int64],
    nvar: int,
    disp_state: NDArray[np.int64],
    fp_tail: list[FloatArray],
    *,
    mu_v: float,
    tol: float,
    max_iter: int,
    force_frame: str,
    kscale: float,
) -> tuple[NDArray[np.int64], FloatArray]:
    """The kernel's ``ip`` and ``fp`` (layout in :mod:`rtrkit.model._statics_kernel`);
    ``fp_tail`` is fp after its header: K, theta0, sgn, force, gravity, mass, var_limit,
    avail, payload (pulley, weight)."""
    n = robot.n_joints
    ip = np.concatenate(
        [
            np.array([n, nvar, 1 if force_frame == "tip" else 0, int(max_iter)], dtype=np.int64),
            robot.axis_index.astype(np.int64),
            var_index,
            disp_state,
        ]
    )
    fp = np.concatenate(
        [
            np.array(
                [
                    robot.d1,
                    robot.d3,
                    robot.r,
                    robot.pitch_m,
                    robot.tip_offset_m,
                    mu_v,
                    float(tol),
                    kscale / robot.r,
                ]
            ),
            *fp_tail,
        ]
    )
    return ip, fp


def _evaluate(prob: _Problem, theta: FloatArray, tension: FloatArray) -> tuple[FloatArray, ...]:
    n = prob.robot.n_joints
    res, jac, dres, length, dlen = _k._scratch(n)
    _k.evaluate(
        np.ascontiguousarray(theta, dtype=float),
        np.ascontiguousarray(tension, dtype=float),
        prob.ip,
        prob.fp,
        True,
        res,
        jac,
        dres,
        length,
        dlen,
        np.empty(_k.workspace_size(n)),
    )
    return res, jac, dres, length, dlen


def _reduced(
    prob: _Problem,
    theta: FloatArray,
    tension: FloatArray,
    var_state: NDArray[np.int64],
    disp_state: NDArray[np.int64],
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """Stiffness A (p, p) over the free unknowns, ∂r/∂T B (p, c) and constraint G (c, p)
    for the c taut displacement-controlled tendons; also the free var ids."""
    return _reduce(prob, _evaluate(prob, theta, tension), var_state, disp_state)


def _reduce(
    prob: _Problem,
    ev: tuple[FloatArray, ...],
    var_state: NDArray[np.int64],
    disp_state: NDArray[np.int64],
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    _, jac, dres, _, dlen = ev
    free_vars = np.flatnonzero(var_state == 0)
    taut = np.flatnonzero(disp_state == 1)
    if not prob.robot.is_tdr:
        # one joint per unknown, numbered in joint order: E is a column selection, so
        # Eᵀ M E is M's rows and columns of the free joints (no (n, p) products)
        rows = np.flatnonzero(prob.var_index >= 0)[free_vars]
        jr = jac[rows]
        return jr[:, rows], dres[rows][:, taut], dlen[rows][:, taut].T, free_vars
    col = np.full(max(prob.nvar, 1), -1)
    col[free_vars] = np.arange(free_vars.size)
    joint_col = np.where(prob.var_index >= 0, col[np.maximum(prob.var_index, 0)], -1)
    rows = np.flatnonzero(joint_col >= 0)
    e = np.zeros((prob.robot.n_joints, free_vars.size))
    e[rows, joint_col[rows]] = 1.0
    a = e.T @ jac @ e
    b = e.T @ dres[:, taut]
    g = (e.T @ dlen[:, taut]).T
    return a, b, g, free_vars


#: the antagonistic pairs: (t1, t2) bend the x-axis joints, (t3, t4) the y-axis joints
ANTAGONISTS = ((0, 1), (2, 3))


def antagonist_conflict(disp_target: FloatArray) -> str | None:
    """Why a solve with both tendons of a pair displacement-controlled can fail, or None.

    ``disp_target`` (4,): the commanded Δ (m; NaN where force-controlled).

    Every posture has ``Δ_a(θ) + Δ_b(θ) >= 0`` for a pair (each joint's two hole-to-hole
    lengths sum to at most their straight sum; equality only straight), and a tendon is slack
    where ``Δ_k(θ) >= Δ_k``. With ``Δ_a + Δ_b <= 0`` the posture that meets the pulled
    tendon leaves the other slack (``Δ_b(θ) >= −Δ_a >= Δ_b``): a well-posed solve. With
    ``Δ_a + Δ_b > 0`` both can be taut: the pair then holds the sum of its lengths below the
    straight sum. A bend of one sign shortens one and lengthens the other to first order, so
    that takes a buckled (alternating) posture, at the tension where the pretension's
    negative stiffness ``T ∂²(l_a + l_b)/∂θ²`` cancels the joints' (in the quadratic model
    of equal joints every such posture of the right amplitude is one: no unique
    equilibrium). Started straight, where the two length equations are dependent, the
    solver stops with a singular Jacobian. That is what this names, when a solve fails.
    """
    target = np.asarray(disp_target, dtype=float)
    for a, b in ANTAGONISTS:
        da, db = float(target[a]), float(target[b])
        if math.isnan(da) or math.isnan(db) or da + db <= 1e-12:
            continue
        na, nb = TENDON_NAMES[a], TENDON_NAMES[b]
        pulled, other = (na, nb) if da >= db else (nb, na)
        return (
            f"tendons {na} and {nb} pull the same joints in opposite directions and are both "
            f"displacement-controlled (Δ {da * 1e3:+.4g} mm, {db * 1e3:+.4g} mm): together "
            f"{(da + db) * 1e3:.4g} mm shorter than straight, both taut only in a buckled "
            "posture (the pair compresses the joints to its buckling tension), which this "
            f"solver does not follow; give {other} a tension instead, or pay it out by at "
            f"least {pulled}'s pull (Δ_{na} + Δ_{nb} <= 0 leaves one slack)"
        )
    return None
