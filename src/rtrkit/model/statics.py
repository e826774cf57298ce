"""Statics of RTRs and TDRs: tendon tensions with capstan friction, loads, locks, stops.

The model is MODEL.md's "Statics" section. For joint n (0-based here) the residual is

    r_n = K_n (θ_n − θ0_n) + Σ_k T_{k,n} ∂l_{k,n}/∂θ_n − τ_load,n            (N·m)

where ``l_{k,n}`` is tendon k's length across joint n (it depends on θ_n only), so
``−T ∂l/∂θ`` is the moment of the tendon segment that crosses joint n, applied at its hole
on link n and pointing to its hole on link n−1 (virtual work; the paper's contact forces
inside the sub-chain cancel). ``T_{k,n} = T_k exp(−s_k μ Σ_{j=2..n} |θ_j|)`` is MODEL.md's
friction law (1-based j), ``τ_load,n`` the moment of the tip force (fixed in the world or
in the tip frame) and of gravity on the links about joint n's axis.

Unknowns: the angles of joints that are not rigidly locked (a TDR's joints of one
segment and axis group share one unknown), and the tension of every taut
displacement-controlled tendon (its equation: path length = N·L − Δ). Compliant locks
are springs ``k_lock`` about the lock angle. Joint stops and slack tendons are handled by
an active set around a damped Newton method with an analytic Jacobian; the loop is
compiled by numba when the ``fast`` extra is installed (see :mod:`rtrkit._statics_kernel`).

Stability: the eigenvalues of the reduced stiffness ``∂r/∂θ`` over the free unknowns
(projected onto the motions that keep displacement-controlled tendons at their length);
the equilibrium is called stable when every eigenvalue has a positive real part.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model import _statics_kernel as _k
from rtrkit.model.errors import CommandError, ConvergenceError
from rtrkit.model.kinematics import link_frames, tip_pose_batch
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.tendons import FORM, joint_tendon_length_derivatives, straight_lengths

FloatArray = NDArray[np.float64]
ForceFrame = Literal["world", "tip"]

__all__ = [
    "BatchStaticsResult",
    "PreparedSolve",
    "StaticsResult",
    "equilibrium_residual",
    "has_compiled_kernel",
    "solve",
    "solve_batch",
    "tip_compliance",
]


def has_compiled_kernel() -> bool:
    """True when the Newton loop runs compiled (numba installed, RTRKIT_NO_NUMBA unset)."""
    return bool(_k.COMPILED)


def _ro(a: ArrayLike, dtype: Any = float) -> NDArray[Any]:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class StaticsResult:
    """One static equilibrium and what produced it.

    theta_rad (n,); tension_n (4,) motor-side tensions t1..t4 (solved for
    displacement-controlled tendons, 0 when slack); segment_tension_n (4, n) tension of each
    tendon in the segment crossing each joint; displacement_m (4,) motor displacement
    (the commanded one for displacement-controlled tendons, the taut-path one otherwise);
    tip_position_m (3,), tip_z_axis (3,) in the base frame; residual_nm the largest
    equation residual (N·m; length equations scaled by mean K / r); stiffness_eigenvalues
    (real parts, N·m/rad) of the reduced stiffness; at_stop 1-based joints resting on a
    stop, stop_moment_nm (n,) the moment each stop supplies; slack the tendon names that
    went slack. The remaining fields are the inputs.
    """

    theta_rad: FloatArray
    tension_n: FloatArray
    segment_tension_n: FloatArray
    displacement_m: FloatArray
    tip_position_m: FloatArray
    tip_z_axis: FloatArray
    residual_nm: float
    converged: bool
    stable: bool
    stiffness_eigenvalues: tuple[float, ...]
    at_stop: tuple[int, ...]
    slack: tuple[str, ...]
    iterations: int
    mu: float
    tol: float
    force_frame: str
    locked: NDArray[np.bool_] = field(repr=False)
    theta_lock_rad: FloatArray = field(repr=False)
    controlled: tuple[str, ...] = ()
    tip_force_n: FloatArray = field(default_factory=lambda: _ro(np.zeros(3)), repr=False)
    gravity_m_s2: FloatArray = field(default_factory=lambda: _ro(np.zeros(3)), repr=False)
    link_mass_kg: FloatArray = field(default_factory=lambda: _ro(np.zeros(0)), repr=False)
    motion_sign: NDArray[np.int8] = field(
        default_factory=lambda: _ro(np.ones(4), np.int8), repr=False
    )
    stop_moment_nm: FloatArray = field(default_factory=lambda: _ro(np.zeros(0)), repr=False)
    status: str = "converged"

    @property
    def theta_deg(self) -> FloatArray:
        return np.degrees(self.theta_rad)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (issue 3's keys; angles in degrees, joints 1-based)."""
        names = TENDON_NAMES
        return {
            "theta_deg": [float(v) for v in self.theta_deg],
            "locked": [bool(v) for v in self.locked],
            "tension_n": {k: float(v) for k, v in zip(names, self.tension_n, strict=True)},
            "segment_tension_n": {
                k: [float(x) for x in row]
                for k, row in zip(names, self.segment_tension_n, strict=True)
            },
            "displacement_m": {
                k: float(v) for k, v in zip(names, self.displacement_m, strict=True)
            },
            "tip_position_m": [float(v) for v in self.tip_position_m],
            "tip_z_axis": [float(v) for v in self.tip_z_axis],
            "residual_nm": float(self.residual_nm),
            "converged": bool(self.converged),
            "stable": bool(self.stable),
            "stiffness_eigenvalues_nm_per_rad": [float(v) for v in self.stiffness_eigenvalues],
            "at_stop": list(self.at_stop),
            "stop_moment_nm": [float(v) for v in self.stop_moment_nm],
            "slack": list(self.slack),
            "displacement_controlled": list(self.controlled),
            "iterations": int(self.iterations),
            "mu": float(self.mu),
            "tol": float(self.tol),
            "force_frame": self.force_frame,
            "tip_force_n": [float(v) for v in self.tip_force_n],
            "gravity_m_s2": [float(v) for v in self.gravity_m_s2],
            "motion_sign": {k: int(v) for k, v in zip(names, self.motion_sign, strict=True)},
            "status": self.status,
        }


# ---- problem assembly -------------------------------------------------------------------------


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


def _vec(
    value: ArrayLike | None, shape: tuple[int, ...], name: str, default: float = 0.0
) -> FloatArray:
    if value is None:
        return np.full(shape, default, dtype=float)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CommandError(f"{name}: {value!r} is not numeric; expected shape {shape}") from None
    if arr.shape == () and shape != ():
        arr = np.full(shape, float(arr))
    if arr.shape != shape:
        raise CommandError(f"{name}: shape {arr.shape}; expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise CommandError(f"{name}: {arr.tolist()} contains non-finite values")
    return arr.astype(float)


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
) -> _Problem:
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
    if force_frame not in ("world", "tip"):
        raise CommandError(f"force_frame: {force_frame!r}; valid: 'world', 'tip'")
    force = _vec(tip_force_n, (3,), "tip_force_n")
    grav = _vec(gravity_m_s2, (3,), "gravity_m_s2")
    mass = _vec(link_mass_kg, (n,), "link_mass_kg")
    if np.any(mass < 0):
        raise CommandError(f"link_mass_kg: {mass.tolist()}; masses must be >= 0 kg")
    if not (tol > 0) or not math.isfinite(tol):
        raise CommandError(f"tol: {tol}; it must be > 0 (N·m)")
    if not 1 <= int(max_iter) <= 10000:
        raise CommandError(f"max_iter: {max_iter}; valid range is 1..10000")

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
    kscale = float(np.mean(kk[var_index >= 0])) if nvar else float(np.mean(kk))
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
            kk,
            th0,
            sgn,
            force,
            grav,
            mass,
            var_limit,
            avail,
        ]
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
    )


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
    col = np.full(max(prob.nvar, 1), -1)
    col[free_vars] = np.arange(free_vars.size)
    joint_col = np.where(prob.var_index >= 0, col[np.maximum(prob.var_index, 0)], -1)
    rows = np.flatnonzero(joint_col >= 0)
    e = np.zeros((prob.robot.n_joints, free_vars.size))
    e[rows, joint_col[rows]] = 1.0
    taut = np.flatnonzero(disp_state == 1)
    a = e.T @ jac @ e
    b = e.T @ dres[:, taut]
    g = (e.T @ dlen[:, taut]).T
    return a, b, g, free_vars


def _null(m: FloatArray, p: int) -> FloatArray:
    if m.size == 0:
        return np.eye(p)
    _, s, vt = np.linalg.svd(m)
    rank = int(np.sum(s > 1e-12 * max(s.max(), 1e-300)))
    return np.asarray(vt[rank:].T)


def _stability(a: FloatArray, b: FloatArray, g: FloatArray) -> tuple[tuple[float, ...], bool]:
    p = a.shape[0]
    if p == 0:
        return (), True
    z = _null(g, p)  # motions that keep the taut tendons' lengths
    w = _null(b.T, p)  # virtual displacements the tendon reactions do no work on
    if z.shape[1] == 0:
        return (), True
    if w.shape[1] != z.shape[1]:
        w = z
    m = w.T @ a @ z
    if np.allclose(m, m.T, rtol=1e-12, atol=1e-15):
        re = np.linalg.eigvalsh(0.5 * (m + m.T))  # conservative: the energy Hessian
    else:
        re = np.sort(np.linalg.eigvals(m).real)
    return tuple(float(v) for v in re), bool(re[0] > 0.0)


def _segment_tensions(prob: _Problem, theta: FloatArray, tension: FloatArray) -> FloatArray:
    wrap = np.concatenate([[0.0], np.cumsum(np.abs(theta[1:]))])
    return tension[:, None] * np.exp(-prob.sgn[:, None] * prob.mu * wrap[None, :])


def _result(
    prob: _Problem,
    theta: FloatArray,
    tension: FloatArray,
    var_state: NDArray[np.int64],
    disp_state: NDArray[np.int64],
    info: FloatArray,
    status: int,
) -> StaticsResult:
    robot = prob.robot
    ev = _evaluate(prob, theta, tension)
    a, b, g, _ = _reduce(prob, ev, var_state, disp_state)
    eig, stable = _stability(a, b, g)
    res, length = ev[0], ev[3]
    stop_moment = np.zeros(robot.n_joints)
    at_stop: list[int] = []
    for j in range(robot.n_joints):
        v = prob.var_index[j]
        if v >= 0 and var_state[v] != 0:
            at_stop.append(j + 1)
            stop_moment[j] = res[j]
    pos, rot = tip_pose_batch(robot, theta)
    controlled = ~np.isnan(prob.disp_target)
    disp = np.where(controlled, prob.disp_target, robot.n_joints * robot.pitch_m - length)
    return StaticsResult(
        theta_rad=_ro(theta),
        tension_n=_ro(tension),
        segment_tension_n=_ro(_segment_tensions(prob, theta, tension)),
        displacement_m=_ro(disp),
        tip_position_m=_ro(pos),
        tip_z_axis=_ro(rot[:, 2]),
        residual_nm=float(info[0]),
        converged=status == 0,
        stable=stable,
        stiffness_eigenvalues=eig,
        at_stop=tuple(at_stop),
        slack=tuple(TENDON_NAMES[k] for k in range(4) if disp_state[k] == 2),
        iterations=int(info[1]),
        mu=prob.mu,
        tol=prob.tol,
        force_frame=prob.force_frame,
        locked=_ro(prob.locked, bool),
        theta_lock_rad=_ro(prob.theta_lock),
        controlled=tuple(TENDON_NAMES[k] for k in range(4) if controlled[k]),
        tip_force_n=_ro(prob.force),
        gravity_m_s2=_ro(prob.gravity),
        link_mass_kg=_ro(prob.mass),
        motion_sign=_ro(prob.sgn, np.int8),
        stop_moment_nm=_ro(stop_moment),
        status=_k.STATUS_TEXT[status],
    )


def _run(prob: _Problem, theta: FloatArray, tension: FloatArray) -> tuple[Any, ...]:
    th = np.array(theta, dtype=float)
    tn = np.array(tension, dtype=float)
    vs = np.zeros(max(prob.nvar, 1), dtype=np.int64)[: prob.nvar]
    ds = prob.disp_state0.copy()
    info = np.zeros(3)
    status = int(_k.solve_one(th, tn, prob.ip, prob.fp, vs, ds, info))
    return th, tn, vs, ds, info, status


def solve(
    robot: Robot,
    locked: ArrayLike,
    theta_lock_rad: ArrayLike,
    *,
    tension_n: ArrayLike | None = None,
    displacement_m: Mapping[int, float] | None = None,
    motion_sign: ArrayLike | None = None,
    mu: float | None = None,
    tip_force_n: ArrayLike | None = None,
    force_frame: str = "world",
    gravity_m_s2: ArrayLike | None = None,
    link_mass_kg: float | ArrayLike = 0.0,
    theta_init_rad: ArrayLike | None = None,
    tol: float = 1e-10,
    max_iter: int = 100,
) -> StaticsResult:
    """Static equilibrium of ``robot`` under tendon tensions/displacements and loads.

    locked (n,) bool; theta_lock_rad (n,) lock angles (free joints' entries are only the
    start guess unless ``theta_init_rad`` is given); tension_n (4,) motor-side tensions
    (default 0); displacement_m {tendon index 0..3: Δ from straight, m} for
    displacement-controlled tendons (tensions then solved); motion_sign (4,) ±1 (+1 pulling
    in, -1 paying out); mu (default robot.mu); tip_force_n (3,) in ``force_frame``
    ("world" = base frame, or "tip"); gravity_m_s2 (3,) acting on link masses
    ``link_mass_kg`` (scalar or (n,)) at z = L/2 of each link frame; tol on the residual
    (N·m). Raises :class:`ConvergenceError` (``best`` = the unconverged result) when the
    solve fails.
    """
    prob = _build(
        robot,
        locked,
        theta_lock_rad,
        tension_n=tension_n,
        displacement_m=displacement_m,
        motion_sign=motion_sign,
        mu=mu,
        tip_force_n=tip_force_n,
        force_frame=force_frame,
        gravity_m_s2=gravity_m_s2,
        link_mass_kg=link_mass_kg,
        theta_init_rad=theta_init_rad,
        tol=tol,
        max_iter=max_iter,
    )
    th, tn, vs, ds, info, status = _run(prob, prob.theta0, prob.tension0)
    result = _result(prob, th, tn, vs, ds, info, status)
    if status != 0:
        raise ConvergenceError(
            f"statics of {robot.name}: {_k.STATUS_TEXT[status]}",
            residual=float(info[0]),
            best=result,
            iterations=int(info[1]),
        )
    return result


# ---- prepared fast path ----------------------------------------------------------------------


class PreparedSolve:
    """A solve set up once (robot, locks, friction, frames), re-run cheaply for new
    tensions / tip forces: the compiled kernel with no validation and no result object.
    For loops that need ~10 µs per equilibrium (planners, calibration). Use
    :func:`solve` for a checked, fully reported answer.

    ``__call__(tension_n=None, tip_force_n=None, theta_init_rad=None)`` returns
    ``(theta_rad (n,), tension_n (4,), residual_nm, converged)``; a failed solve returns
    converged False (no exception).
    """

    def __init__(self, robot: Robot, locked: ArrayLike, theta_lock_rad: ArrayLike, **kwargs: Any):
        kwargs.setdefault("tension_n", None)
        kwargs.setdefault("displacement_m", None)
        kwargs.setdefault("motion_sign", None)
        kwargs.setdefault("mu", None)
        kwargs.setdefault("tip_force_n", None)
        kwargs.setdefault("force_frame", "world")
        kwargs.setdefault("gravity_m_s2", None)
        kwargs.setdefault("link_mass_kg", 0.0)
        kwargs.setdefault("theta_init_rad", None)
        kwargs.setdefault("tol", 1e-10)
        kwargs.setdefault("max_iter", 100)
        self.problem = _build(robot, locked, theta_lock_rad, **kwargs)
        _k.KERNELS.load()  # a prepared solve runs many times: the compiled kernel
        n = robot.n_joints
        self._o_force = _k.HDR_F + 2 * n + 4
        self._fp = self.problem.fp.copy()
        self._vs = np.zeros(self.problem.nvar, dtype=np.int64)
        self._ds = self.problem.disp_state0.copy()
        self._info = np.zeros(3)

    def __call__(
        self,
        tension_n: ArrayLike | None = None,
        tip_force_n: ArrayLike | None = None,
        theta_init_rad: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray, float, bool]:
        prob = self.problem
        theta = np.array(prob.theta0 if theta_init_rad is None else theta_init_rad, dtype=float)
        tension = np.array(prob.tension0 if tension_n is None else tension_n, dtype=float)
        if tip_force_n is not None:
            self._fp[self._o_force : self._o_force + 3] = tip_force_n
        self._vs[:] = 0
        self._ds[:] = prob.disp_state0
        self._info[:] = 0.0
        status = _k.solve_one(theta, tension, prob.ip, self._fp, self._vs, self._ds, self._info)
        return theta, tension, float(self._info[0]), status == 0


# ---- batches ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class BatchStaticsResult:
    """B equilibria of one robot and lock pattern.

    theta_rad (B, n); tension_n (B, 4) motor side; tip_position_m (B, 3); residual_nm (B,);
    converged (B,) bool; status (B,) kernel status codes (0 = converged, see
    :data:`rtrkit._statics_kernel.STATUS_TEXT`); at_stop (B, n) bool; slack (B, 4) bool;
    iterations (B,); ``warm_start`` says whether case i started from case i-1.
    """

    theta_rad: FloatArray
    tension_n: FloatArray
    tip_position_m: FloatArray
    residual_nm: FloatArray
    converged: NDArray[np.bool_]
    status: NDArray[np.int64]
    at_stop: NDArray[np.bool_]
    slack: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    mu: float
    tol: float
    force_frame: str
    warm_start: bool

    def __len__(self) -> int:
        return int(self.theta_rad.shape[0])


def _batch_arg(value: ArrayLike | None, b: int | None, width: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise CommandError(f"{name}: contains non-finite values")
    if arr.ndim == 1:
        if arr.shape != (width,):
            raise CommandError(f"{name}: shape {arr.shape}; expected ({width},) or (B, {width})")
        return arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width or (b is not None and arr.shape[0] not in (1, b)):
        raise CommandError(f"{name}: shape {arr.shape}; expected (B, {width})")
    return arr


def solve_batch(
    robot: Robot,
    locked: ArrayLike,
    theta_lock_rad: ArrayLike,
    *,
    tension_n: ArrayLike | None = None,
    displacement_m: Mapping[int, ArrayLike] | None = None,
    tip_force_n: ArrayLike | None = None,
    theta_init_rad: ArrayLike | None = None,
    warm_start: bool = True,
    raise_on_failure: bool = False,
    **kwargs: Any,
) -> BatchStaticsResult:
    """Many load cases of one robot and lock pattern in one compiled loop.

    tension_n (B, 4) or (4,); displacement_m {tendon: (B,) or scalar}; tip_force_n (B, 3) or
    (3,); theta_init_rad (B, n) or (n,). Other keywords as :func:`solve` (motion_sign, mu,
    force_frame, gravity_m_s2, link_mass_kg, tol, max_iter). ``warm_start``: continuation,
    each case starts from the previous solution (order sweeps smoothly). Failed cases are
    reported per case (``converged``); ``raise_on_failure`` raises instead.
    """
    t_arr = _batch_arg(tension_n, None, 4, "tension_n")
    f_arr = _batch_arg(tip_force_n, None, 3, "tip_force_n")
    i_arr = _batch_arg(theta_init_rad, None, robot.n_joints, "theta_init_rad")
    d_arr = {
        int(k): np.atleast_1d(np.asarray(v, dtype=float)) for k, v in (displacement_m or {}).items()
    }
    sizes = [a.shape[0] for a in (t_arr, f_arr, i_arr) if a is not None] + [
        v.size for v in d_arr.values()
    ]
    b = max(sizes) if sizes else 1
    for s in sizes:
        if s not in (1, b):
            raise CommandError(
                f"batch inputs have {sorted(set(sizes))} cases; give one size B (or 1)"
            )
    t0 = None if t_arr is None else t_arr[0]
    f0 = None if f_arr is None else f_arr[0]
    prob = _build(
        robot,
        locked,
        theta_lock_rad,
        tension_n=t0,
        displacement_m={k: float(v[0]) for k, v in d_arr.items()},
        tip_force_n=f0,
        theta_init_rad=None if i_arr is None else i_arr[0],
        motion_sign=kwargs.pop("motion_sign", None),
        mu=kwargs.pop("mu", None),
        force_frame=kwargs.pop("force_frame", "world"),
        gravity_m_s2=kwargs.pop("gravity_m_s2", None),
        link_mass_kg=kwargs.pop("link_mass_kg", 0.0),
        tol=kwargs.pop("tol", 1e-10),
        max_iter=kwargs.pop("max_iter", 100),
    )
    if kwargs:
        raise CommandError(f"solve_batch: unknown keyword(s) {sorted(kwargs)}")
    n = robot.n_joints
    tensions = np.ascontiguousarray(
        np.broadcast_to(prob.tension0 if t_arr is None else t_arr, (b, 4)), dtype=float
    ).copy()
    if np.any(tensions < 0):
        raise CommandError("tension_n: tensions must be >= 0 (a tendon cannot push)")
    forces = np.ascontiguousarray(
        np.broadcast_to(prob.force if f_arr is None else f_arr, (b, 3)), dtype=float
    ).copy()
    avails = np.broadcast_to(straight_lengths(robot), (b, 4)).copy()
    for k, v in d_arr.items():
        avails[:, k] -= np.broadcast_to(v, (b,))
    if i_arr is None:
        thetas = np.broadcast_to(prob.theta0, (b, n)).copy()
    else:
        thetas = np.broadcast_to(i_arr, (b, n)).copy()
        rigid = prob.var_index < 0
        thetas[:, rigid] = prob.theta_lock[rigid]
    var_states = np.zeros((b, prob.nvar), dtype=np.int64)
    disp_states = np.broadcast_to(prob.disp_state0, (b, 4)).copy()
    infos = np.zeros((b, 3))
    status = np.zeros(b, dtype=np.int64)
    _k.solve_many(
        thetas,
        tensions,
        forces,
        avails,
        prob.ip,
        prob.fp,
        var_states,
        disp_states,
        infos,
        status,
        bool(warm_start),
    )
    if raise_on_failure and np.any(status != 0):
        i = int(np.flatnonzero(status != 0)[0])
        raise ConvergenceError(
            f"batch statics of {robot.name}, case {i}: {_k.STATUS_TEXT[int(status[i])]}",
            residual=float(infos[i, 0]),
            best=thetas[i].copy(),
            iterations=int(infos[i, 1]),
        )
    pos, _ = tip_pose_batch(robot, thetas)
    at_stop = np.zeros((b, n), dtype=bool)
    has_var = prob.var_index >= 0
    if prob.nvar:
        at_stop[:, has_var] = var_states[:, prob.var_index[has_var]] != 0
    return BatchStaticsResult(
        theta_rad=thetas,
        tension_n=tensions,
        tip_position_m=pos,
        residual_nm=infos[:, 0].copy(),
        converged=status == 0,
        status=status,
        at_stop=at_stop,
        slack=disp_states == 2,
        iterations=infos[:, 1].astype(np.int64),
        mu=prob.mu,
        tol=prob.tol,
        force_frame=prob.force_frame,
        warm_start=bool(warm_start),
    )


# ---- tip compliance ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Compliance:
    """Tip compliance at an equilibrium.

    matrix: (6, 6) spatial — rows/cols (x, y, z, rot x, rot y, rot z) in the base frame,
    units m/N, m/(N·m), rad/N, rad/(N·m) — or (3, 3) planar (y, z, rot x). Maps a small
    extra tip wrench (force at the tip point, moment) to the tip's displacement and
    rotation, with the tensions of force-controlled tendons and the lengths of
    displacement-controlled ones held. ``free_joints``: 1-based joints that move.
    """

    matrix: FloatArray
    labels: tuple[str, ...]
    free_joints: tuple[int, ...]

    @property
    def translational_stiffness_n_per_m(self) -> FloatArray:
        """Eigenvalues of the inverse of the translational block (inf where rigid)."""
        idx = [i for i, lab in enumerate(self.labels) if not lab.startswith("rot")]
        block = self.matrix[np.ix_(idx, idx)]
        ev = np.linalg.eigvalsh(0.5 * (block + block.T))
        with np.errstate(divide="ignore"):
            out = np.where(
                ev > 1e-15 * max(float(np.abs(ev).max()), 1e-300),
                1.0 / np.maximum(ev, 1e-300),
                np.inf,
            )
        return np.sort(out)


def tip_compliance(robot: Robot, result: StaticsResult) -> Compliance:
    """Tip compliance (6×6 spatial, 3×3 planar) at the equilibrium ``result``."""
    disp = {
        TENDON_NAMES.index(t): float(result.displacement_m[TENDON_NAMES.index(t)])
        for t in result.controlled
    }
    prob = _build(
        robot,
        result.locked,
        result.theta_lock_rad,
        tension_n=np.where([t in result.controlled for t in TENDON_NAMES], 0.0, result.tension_n),
        displacement_m=disp,
        motion_sign=result.motion_sign,
        mu=result.mu,
        tip_force_n=result.tip_force_n,
        force_frame=result.force_frame,
        gravity_m_s2=result.gravity_m_s2,
        link_mass_kg=result.link_mass_kg if result.link_mass_kg.size else 0.0,
        theta_init_rad=result.theta_rad,
        tol=result.tol,
        max_iter=100,
    )
    n = robot.n_joints
    var_state = np.zeros(prob.nvar, dtype=np.int64)
    stop = set(result.at_stop)
    for j in range(n):
        if prob.var_index[j] >= 0 and (j + 1) in stop:
            var_state[prob.var_index[j]] = 1
    disp_state = prob.disp_state0.copy()
    for t in result.slack:
        disp_state[TENDON_NAMES.index(t)] = 2
    a, b, g, free_vars = _reduced(prob, result.theta_rad, result.tension_n, var_state, disp_state)
    p, c = a.shape[0], b.shape[1]
    frames = link_frames(robot, result.theta_rad)
    tip = frames[-1, :3, 3] + robot.tip_offset_m * frames[-1, :3, 2]
    jt = np.zeros((6, p))
    for col, v in enumerate(free_vars):
        for jj in np.flatnonzero(prob.var_index == v):
            w = frames[jj + 1, :3, robot.axis_index[jj]]
            jt[:3, col] += np.cross(w, tip - frames[jj + 1, :3, 3])
            jt[3:, col] += w
    kkt = np.zeros((p + c, p + c))
    kkt[:p, :p] = a
    kkt[:p, p:] = b
    kkt[p:, :p] = g
    if p == 0:
        s = np.zeros((0, 0))
    else:
        try:
            s = np.linalg.solve(kkt, np.vstack([np.eye(p), np.zeros((c, p))]))[:p]
        except np.linalg.LinAlgError:
            raise CommandError(
                "tip_compliance: the stiffness is singular at this equilibrium (buckling point)"
            ) from None
    full = jt @ s @ jt.T
    if robot.is_planar and robot.groups[0].size == 0:  # all y-joints: the x-z plane
        idx = [0, 2, 4]
        labels: tuple[str, ...] = ("x", "z", "rot y")
    elif robot.is_planar:
        idx = [1, 2, 3]
        labels = ("y", "z", "rot x")
    else:
        idx = list(range(6))
        labels = ("x", "y", "z", "rot x", "rot y", "rot z")
    return Compliance(
        matrix=_ro(full[np.ix_(idx, idx)]),
        labels=labels,
        free_joints=tuple(
            int(j + 1) for j in range(n) if prob.var_index[j] >= 0 and (j + 1) not in stop
        ),
    )


# ---- reference residual (vectorised numpy) ----------------------------------------------------


def equilibrium_residual(
    robot: Robot,
    theta_rad: ArrayLike,
    tension_n: ArrayLike,
    *,
    locked: ArrayLike | None = None,
    theta_lock_rad: ArrayLike | None = None,
    motion_sign: ArrayLike | None = None,
    mu: float | None = None,
    tip_force_n: ArrayLike | None = None,
    force_frame: str = "world",
    gravity_m_s2: ArrayLike | None = None,
    link_mass_kg: float | ArrayLike = 0.0,
) -> FloatArray:
    """MODEL.md's joint residuals (n,) in N·m, from the frames and the closed-form length
    derivatives (vectorised numpy; independent of the compiled kernel). Locked joints use
    ``k_lock`` about their lock angle when the robot has compliant locks, else ``k_free``
    about 0 (their residual is then the moment the lock carries)."""
    n = robot.n_joints
    theta = np.asarray(theta_rad, dtype=float)
    t = np.asarray(tension_n, dtype=float)
    sgn = np.ones(4) if motion_sign is None else np.asarray(motion_sign, dtype=float)
    mu_v = robot.mu if mu is None else float(mu)
    kk = robot.k_free_per_joint.copy()
    th0 = np.zeros(n)
    if locked is not None and robot.k_lock_per_joint is not None:
        lk = np.asarray(locked, dtype=bool)
        kk[lk] = robot.k_lock_per_joint[lk]
        th0[lk] = np.asarray(theta_lock_rad, dtype=float)[lk]
    wrap = np.concatenate([[0.0], np.cumsum(np.abs(theta[1:]))])
    tseg = t[None, :] * np.exp(-sgn[None, :] * mu_v * wrap[:, None])  # (n, 4)
    dl = joint_tendon_length_derivatives(theta, robot.axis_index, robot.d1, robot.d3, robot.r)
    res = kk * (theta - th0) + np.sum(tseg * dl, axis=1)
    frames = link_frames(robot, theta)
    org = frames[1:, :3, 3]
    axes = frames[np.arange(1, n + 1), :3, robot.axis_index]  # (n, 3)
    tip = frames[-1, :3, 3] + robot.tip_offset_m * frames[-1, :3, 2]
    f = np.zeros(3) if tip_force_n is None else np.asarray(tip_force_n, dtype=float)
    if force_frame == "tip":
        f = frames[-1, :3, :3] @ f
    res -= np.einsum("ij,ij->i", axes, np.cross(tip[None, :] - org, f[None, :]))
    if gravity_m_s2 is not None:
        g = np.asarray(gravity_m_s2, dtype=float)
        m = np.broadcast_to(np.asarray(link_mass_kg, dtype=float), (n,))
        com = org + 0.5 * robot.pitch_m * frames[1:, :3, 2]  # (n, 3) link centres
        for j in range(n):
            lever = com[j:] - org[j]
            res[j] -= axes[j] @ np.cross(lever, m[j:, None] * g[None, :]).sum(axis=0)
    return res
