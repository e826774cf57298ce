"""Statics of RTRs and TDRs: tendon tensions with capstan friction, loads, locks, stops.

The model is docs/model.md#statics. For joint n (0-based here) the residual is

    r_n = K_n (θ_n − θ0_n) + Σ_k T_{k,n} ∂l_{k,n}/∂θ_n − τ_load,n            (N·m)

where ``l_{k,n}`` is tendon k's length across joint n (it depends on θ_n only), so
``−T ∂l/∂θ`` is the moment of the tendon segment that crosses joint n, applied at its hole
on link n and pointing to its hole on link n−1 (virtual work; the paper's contact forces
inside the sub-chain cancel). ``T_{k,n} = T_k exp(−s_k μ Σ_{j=2..n} |θ_j|)`` is the
friction law (docs/model.md#friction; 1-based j), ``τ_load,n`` the moment of the tip force (fixed in the world or
in the tip frame), of a payload over a pulley (its direction follows the tip, solved
exactly: :mod:`rtrkit.model.loads`) and of gravity on the links about joint n's axis.

Unknowns: the angles of joints that are not rigidly locked (a TDR's joints of one
segment and axis group share one unknown), and the tension of every taut
displacement-controlled tendon (its equation: path length = N·L − Δ). Compliant locks
are springs ``k_lock`` about the lock angle. Joint stops and slack tendons are handled by
an active set around a damped Newton method with an analytic Jacobian; the loop is
compiled by numba when the ``fast`` extra is installed (see :mod:`rtrkit._statics_kernel`).

Stability: the eigenvalues of the reduced stiffness ``∂r/∂θ`` over the free unknowns
(projected onto the motions that keep displacement-controlled tendons at their length);
the equilibrium is called stable when every eigenvalue has a positive real part.

Modules: this one holds :func:`solve`, :class:`PreparedSolve`, the stability test and
the numpy reference residual :func:`equilibrium_residual`; the input checks and the
kernel's packed problem are :mod:`rtrkit.model.statics_problem`, the result type
:mod:`rtrkit.model.statics_result`, batches :mod:`rtrkit.model.statics_batch`, the tip
compliance :mod:`rtrkit.model.compliance`. Their names (public ones and the helpers
``_build``, ``_evaluate``, ``_reduced`` of the former single module) are re-exported here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model import _statics_kernel as _k
from rtrkit.model.compliance import Compliance, tip_compliance
from rtrkit.model.errors import CommandError, ConvergenceError
from rtrkit.model.kinematics import link_frames, tip_pose_batch
from rtrkit.model.loads import Payload, payload_force
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.statics_batch import BatchStaticsResult, solve_batch
from rtrkit.model.statics_batch import _batch_arg as _batch_arg
from rtrkit.model.statics_problem import _build, _evaluate, _Problem, _reduce, antagonist_conflict
from rtrkit.model.statics_problem import _reduced as _reduced
from rtrkit.model.statics_problem import _vec as _vec
from rtrkit.model.statics_result import StaticsResult, _ro
from rtrkit.model.tendons import joint_tendon_length_derivatives

FloatArray = NDArray[np.float64]
ForceFrame = Literal["world", "tip"]

__all__ = [
    "BatchStaticsResult",
    "Compliance",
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
    # np.allclose(m, m.T, rtol=1e-12, atol=1e-15), without its ~50 µs of generality
    if bool(np.all(np.abs(m - m.T) <= 1e-15 + 1e-12 * np.abs(m.T))):
        re = np.linalg.eigvalsh(0.5 * (m + m.T))  # conservative: the energy Hessian
    else:
        re = np.sort(np.linalg.eigvals(m).real)
    return tuple(float(v) for v in re), bool(re[0] > 0.0)


def _segment_tensions(prob: _Problem, theta: FloatArray, tension: FloatArray) -> FloatArray:
    wrap = np.concatenate([[0.0], np.cumsum(np.abs(theta[1:]))])
    return tension[:, None] * np.exp(-prob.sgn[:, None] * prob.mu * wrap[None, :])


class _Derivation:
    """The source of a :class:`StaticsResult`'s lazy fields (rtrkit.model.statics_result):
    the packed problem and the solver's final state as the kernel left it
    (:func:`rtrkit.model._statics_kernel.solve_packed`: ``fpx`` is this solve's ``fp``, its
    tip force patched in, then info; ``st`` holds the var and disp states). Each group of
    fields is computed on the first access of one of them, by the code that used to build
    the whole result at once."""

    __slots__ = ("_ev", "base", "force", "fpx", "st", "tension", "theta")

    def __init__(
        self,
        base: _Problem,
        fpx: FloatArray,
        st: NDArray[np.int64],
        force: FloatArray,
        theta: FloatArray,
        tension: FloatArray,
    ) -> None:
        self.base, self.fpx, self.st, self.force = base, fpx, st, force
        self.theta, self.tension = theta, tension
        self._ev: tuple[FloatArray, ...] | None = None

    @property
    def var_state(self) -> NDArray[np.int64]:
        return self.st[1 : 1 + self.base.nvar]

    @property
    def disp_state(self) -> NDArray[np.int64]:
        nvar = self.base.nvar
        return self.st[1 + nvar : 5 + nvar]

    def _evaluated(self) -> tuple[FloatArray, ...]:
        if self._ev is None:
            prob = self.base
            fp = self.fpx[: prob.fp.size]
            if not np.array_equal(fp, prob.fp):
                prob = dataclasses.replace(prob, fp=fp, force=self.force)
            self._ev = _evaluate(prob, self.theta, self.tension)
        return self._ev

    def derive(self, name: str) -> dict[str, Any]:
        prob, theta = self.base, self.theta
        robot = prob.robot
        if name in ("stable", "stiffness_eigenvalues", "stop_moment_nm", "displacement_m"):
            ev = self._evaluated()
            a, b, g, _ = _reduce(prob, ev, self.var_state, self.disp_state)
            eig, stable = _stability(a, b, g)
            res, length = ev[0], ev[3]
            stop_moment = np.zeros(robot.n_joints)
            for j in range(robot.n_joints):
                v = prob.var_index[j]
                if v >= 0 and self.var_state[v] != 0:
                    stop_moment[j] = res[j]
            controlled = ~np.isnan(prob.disp_target)
            disp = np.where(controlled, prob.disp_target, robot.n_joints * robot.pitch_m - length)
            return {
                "stable": stable,
                "stiffness_eigenvalues": eig,
                "stop_moment_nm": _ro(stop_moment),
                "displacement_m": _ro(disp),
            }
        if name in ("tip_position_m", "tip_z_axis"):
            # compiled kernels loaded: this process solves many times, the compiled FK pays
            pos, rot = tip_pose_batch(
                robot, theta, backend="numba" if _k.KERNELS.loaded else "auto"
            )
            return {"tip_position_m": _ro(pos), "tip_z_axis": _ro(rot[:, 2])}
        if name == "segment_tension_n":
            return {"segment_tension_n": _ro(_segment_tensions(prob, theta, self.tension))}
        if name in ("at_stop", "slack", "controlled"):
            at_stop = [
                j + 1
                for j in range(robot.n_joints)
                if prob.var_index[j] >= 0 and self.var_state[prob.var_index[j]] != 0
            ]
            controlled = ~np.isnan(prob.disp_target)
            return {
                "at_stop": tuple(at_stop),
                "slack": tuple(TENDON_NAMES[k] for k in range(4) if self.disp_state[k] == 2),
                "controlled": tuple(TENDON_NAMES[k] for k in range(4) if controlled[k]),
            }
        return {  # the inputs
            "locked": _ro(prob.locked, bool),
            "theta_lock_rad": _ro(prob.theta_lock),
            "tip_force_n": _ro(self.force),
            "gravity_m_s2": _ro(prob.gravity),
            "link_mass_kg": _ro(prob.mass),
            "motion_sign": _ro(prob.sgn, np.int8),
        }


def _make_result(
    base: _Problem,
    fpx: FloatArray,
    st: NDArray[np.int64],
    force: FloatArray,
    theta: FloatArray,
    tension: FloatArray,
    status: int,
) -> StaticsResult:
    """The result, its lazy fields to be derived from ``base`` (fpx, st: this solve's
    packed floats and info, and its states, as :func:`_k.solve_packed` left them; force:
    its tip force). ``theta`` and ``tension`` become the result's own (read-only) arrays:
    pass arrays nothing else holds."""
    theta.setflags(write=False)
    tension.setflags(write=False)
    m = base.fp.size
    # the dataclass's fields set directly (what its generated __init__ does, one
    # object.__setattr__ per field, at a fifth of the cost: this runs once per solve)
    result = object.__new__(StaticsResult)
    result.__dict__.update(
        theta_rad=theta,
        tension_n=tension,
        residual_nm=fpx.item(m),
        converged=status == 0,
        iterations=int(fpx.item(m + 1)),
        mu=base.mu,
        tol=base.tol,
        force_frame=base.force_frame,
        status=_k.STATUS_TEXT[status],
        payload=base.payload,
        _source=_Derivation(base, fpx, st, force, theta, tension),
    )
    return result


def _packed_state(
    prob: _Problem, var_state: ArrayLike, disp_state: ArrayLike, info: ArrayLike
) -> tuple[FloatArray, NDArray[np.int64]]:
    """``fpx`` and ``st`` of :func:`_k.solve_packed` for ``prob`` in this state."""
    fpx = np.concatenate([prob.fp, np.asarray(info, dtype=float)])
    st = np.concatenate(
        [[prob.fp.size], np.asarray(var_state), np.asarray(disp_state), prob.disp_state0]
    ).astype(np.int64)
    return fpx, st


def _result(
    prob: _Problem,
    theta: FloatArray,
    tension: FloatArray,
    var_state: NDArray[np.int64],
    disp_state: NDArray[np.int64],
    info: FloatArray,
    status: int,
) -> StaticsResult:
    """The result of a solve of ``prob`` that ended in this state (copies of the arrays)."""
    fpx, st = _packed_state(prob, var_state, disp_state, info)
    return _make_result(
        prob,
        fpx,
        st,
        prob.force,
        np.array(theta, dtype=float),
        np.array(tension, dtype=float),
        status,
    )


def _run(prob: _Problem, theta: FloatArray, tension: FloatArray) -> tuple[Any, ...]:
    th = np.array(theta, dtype=float)
    tn = np.array(tension, dtype=float)
    vs = np.zeros(max(prob.nvar, 1), dtype=np.int64)[: prob.nvar]
    ds = prob.disp_state0.copy()
    info = np.zeros(3)
    status = int(_k.solve_one(th, tn, prob.ip, prob.fp, vs, ds, info))
    return th, tn, vs, ds, info, status


class _Packed:
    """A checked, packed problem as :func:`solve` re-uses it: the problem, and the start
    of :func:`_k.solve_packed`'s two state arrays (``fpx``: fp then info (3,) zeroed;
    ``st``: [len(fp), var_state, disp_state, disp_state0]) with the tip force's offset."""

    __slots__ = ("fpx", "o_force", "payload", "prob", "robot", "st", "theta0")

    def __init__(self, prob: _Problem) -> None:
        self.prob = prob
        self.robot = prob.robot
        self.payload = prob.payload
        self.fpx, self.st = _packed_state(
            prob, np.zeros(prob.nvar, dtype=np.int64), prob.disp_state0, np.zeros(3)
        )
        self.theta0 = prob.theta0
        self.o_force = _k.HDR_F + 2 * prob.theta0.size + 4


#: problems already built by :func:`solve`, keyed by everything but the tensions and the tip
#: force (a loop over loads on one robot and lock pattern validates and packs once)
_BUILT: dict[tuple[Any, ...], _Packed] = {}
_BUILT_MAX = 64


_PLAIN_TYPES = frozenset((type(None), str, float, int))


def _part(x: Any) -> Any:
    """One input as a hashable key part: plain values themselves (not bool, not numpy
    scalars), arrays by dtype (byte order included), shape and bytes, anything else as a
    float array."""
    t = type(x)
    if t is np.ndarray:
        return (x.dtype, x.shape, x.tobytes())
    if t in _PLAIN_TYPES:
        return x
    a = np.asarray(x, dtype=float)
    return (a.shape, a.tobytes())


def _build_key(robot: Robot, locked: ArrayLike, args: tuple[Any, ...]) -> tuple[Any, ...] | None:
    """The cache key of a solve's set-up, or None where an input is not plain numbers (the
    full check in :func:`_build` then reports it). ``args``: theta_lock_rad and the
    keywords of :data:`_KEY_ARGS` in that order."""
    try:
        disp = (
            None
            if args[1] is None
            else tuple(sorted((int(k), float(v)) for k, v in args[1].items()))
        )
        return (
            id(robot),
            _part(np.asarray(locked)),
            disp,
            _part(args[0]),
            *[None if x is None else _part(x) for x in args[2:-1]],
            id(args[-1]),
        )
    except (TypeError, ValueError, AttributeError):
        return None


_F8 = np.dtype(np.float64)


def _checked(value: ArrayLike | None, shape: tuple[int, ...], name: str) -> FloatArray:
    """:func:`_vec`'s check and copy, without its generality for the common case (a float
    array of the right shape, every entry finite: then the sum of its entries, as Python
    floats, is finite; numpy's own sum costs ~1.5 µs on 4 numbers)."""
    if (
        type(value) is np.ndarray
        and value.shape == shape
        and value.dtype is _F8
        and math.isfinite(sum(value.tolist()))
    ):
        return value.copy()
    return _vec(value, shape, name)


#: the keyword inputs of solve() that the cache key covers, after theta_lock_rad
_KEY_ARGS = (
    "displacement_m",
    "motion_sign",
    "mu",
    "force_frame",
    "gravity_m_s2",
    "link_mass_kg",
    "theta_init_rad",
    "tol",
    "max_iter",
    "payload",
)


def _cached(key: tuple[Any, ...] | None, robot: Robot, payload: Any) -> _Packed | None:
    entry = None if key is None else _BUILT.get(key)
    if entry is None or entry.robot is not robot or entry.payload is not payload:
        return None
    return entry


def _store(key: tuple[Any, ...] | None, entry: _Packed) -> None:
    if key is not None:
        if len(_BUILT) >= _BUILT_MAX:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = entry


def _loads_checked(
    tension_n: ArrayLike | None, tip_force_n: ArrayLike | None
) -> tuple[FloatArray, FloatArray]:
    """This solve's tensions and tip force (new arrays), checked as _build checks them."""
    tension = _checked(tension_n, (4,), "tension_n")
    if min(tension.tolist()) < 0:  # the same checks as _build's
        raise CommandError(
            f"tension_n: {tension.tolist()} N; tensions must be >= 0 (a tendon cannot push)"
        )
    force = _checked(tip_force_n, (3,), "tip_force_n") if tip_force_n is not None else _ZERO3
    return tension, force


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)
#: solve_packed's numba dispatcher, once the kernels are loaded and it has compiled
_DIRECT: list[Any] = [None]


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
    payload: Payload | None = None,
) -> StaticsResult:
    """Static equilibrium of ``robot`` under tendon tensions/displacements and loads.

    locked (n,) bool; theta_lock_rad (n,) lock angles (free joints' entries are only the
    start guess unless ``theta_init_rad`` is given); tension_n (4,) motor-side tensions
    (default 0); displacement_m {tendon index 0..3: Δ from straight, m} for
    displacement-controlled tendons (tensions then solved); motion_sign (4,) ±1 (+1 pulling
    in, -1 paying out); mu (default robot.mu); tip_force_n (3,) in ``force_frame``
    ("world" = base frame, or "tip"); gravity_m_s2 (3,) acting on link masses
    ``link_mass_kg`` (scalar or (n,)) at z = L/2 of each link frame; payload
    (:class:`~rtrkit.model.loads.Payload`): a mass hung from the tip over a fixed pulley,
    its direction solved with the angles (added to ``tip_force_n``); tol on the residual
    (N·m). Raises :class:`ConvergenceError` (``best`` = the unconverged result) when the
    solve fails.
    """
    key = _build_key(
        robot,
        locked,
        (
            theta_lock_rad,
            displacement_m,
            motion_sign,
            mu,
            force_frame,
            gravity_m_s2,
            link_mass_kg,
            theta_init_rad,
            tol,
            max_iter,
            payload,
        ),
    )
    entry = None if key is None else _BUILT.get(key)
    if entry is not None and entry.robot is robot and entry.payload is payload:
        # validated and packed before: only tensions and tip force are new
        tension, force = _loads_checked(tension_n, tip_force_n)
        fpx = entry.fpx.copy()
        o = entry.o_force
        fpx[o], fpx[o + 1], fpx[o + 2] = force.tolist()
    else:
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
            payload=payload,
        )
        entry = _Packed(prob)
        _store(key, entry)
        tension, force = prob.tension0.copy(), prob.force
        fpx = entry.fpx.copy()
    prob = entry.prob
    th = entry.theta0.copy()
    st = entry.st.copy()
    kernel = _DIRECT[0]
    if kernel is not None:  # the numba dispatcher itself: no wrapper
        status = kernel(th, tension, prob.ip, fpx, st)
    else:
        status = int(_k.solve_packed(th, tension, prob.ip, fpx, st))
        # (NUMBA_DISABLE_JIT=1: the "compiled" kernel is the plain function, no signatures)
        if _k.KERNELS.loaded and getattr(_k.solve_packed.compiled, "signatures", None):
            _DIRECT[0] = _k.solve_packed.compiled
    result = _make_result(prob, fpx, st, force, th, tension, status)
    if status != 0:
        cause = antagonist_conflict(prob.disp_target) or _k.STATUS_TEXT[status]
        m = prob.fp.size
        raise ConvergenceError(
            f"statics of {robot.name}: {cause}",
            residual=fpx.item(m),
            best=result,
            iterations=int(fpx.item(m + 1)),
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
        kwargs.setdefault("payload", None)
        self.problem = _build(robot, locked, theta_lock_rad, **kwargs)
        _k.KERNELS.load()  # a prepared solve runs many times: the compiled kernel
        n = robot.n_joints
        prob = self.problem
        m = prob.fp.size
        self._o_force = _k.HDR_F + 2 * n + 4
        # the kernel's state in two arrays (rtrkit.model._statics_kernel.solve_packed):
        # fp then info (3,); [len(fp), var_state, disp_state, disp_state0]
        self._fpx = np.concatenate([prob.fp, np.zeros(3)])
        self._st = np.concatenate(
            [[m], np.zeros(prob.nvar, dtype=np.int64), prob.disp_state0, prob.disp_state0]
        ).astype(np.int64)
        self._m = m
        self._theta0 = np.array(prob.theta0, dtype=float)
        self._tension0 = np.array(prob.tension0, dtype=float)
        self._ip = prob.ip
        # the numba dispatcher itself once loaded (skips two Python calls per solve)
        self._solve = _k.solve_packed.compiled if _k.KERNELS.loaded else _k.solve_packed
        if self._solve is _k.solve_packed.compiled:
            theta, tension = self._theta0.copy(), self._tension0.copy()
            _k.solve_packed(theta, tension, self._ip, self._fpx, self._st)

    def __call__(
        self,
        tension_n: ArrayLike | None = None,
        tip_force_n: ArrayLike | None = None,
        theta_init_rad: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray, float, bool]:
        theta = (
            self._theta0.copy() if theta_init_rad is None else np.array(theta_init_rad, dtype=float)
        )
        tension = self._tension0.copy() if tension_n is None else np.array(tension_n, dtype=float)
        if tip_force_n is not None:
            self._fpx[self._o_force : self._o_force + 3] = tip_force_n
        status = self._solve(theta, tension, self._ip, self._fpx, self._st)
        return theta, tension, float(self._fpx[self._m]), status == 0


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
    payload: Payload | None = None,
) -> FloatArray:
    """The joint residuals (n,) of docs/model.md#moment-balance in N·m, from the frames and the closed-form length
    derivatives (vectorised numpy; independent of the compiled kernel). ``payload`` adds
    the pulley cable's pull at the tip (:func:`rtrkit.model.loads.payload_force`). Locked
    joints use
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
    if payload is not None:
        f = f + payload_force(tip, payload.pulley_m, payload.weight_n)
    res -= np.einsum("ij,ij->i", axes, np.cross(tip[None, :] - org, f[None, :]))
    if gravity_m_s2 is not None:
        g = np.asarray(gravity_m_s2, dtype=float)
        m = np.broadcast_to(np.asarray(link_mass_kg, dtype=float), (n,))
        com = org + 0.5 * robot.pitch_m * frames[1:, :3, 2]  # (n, 3) link centres
        for j in range(n):
            lever = com[j:] - org[j]
            res[j] -= axes[j] @ np.cross(lever, m[j:, None] * g[None, :]).sum(axis=0)
    return res
