"""Statics of routed tendons: the moment balance (docs/model.md#moment-balance) for any :class:`~rtrkit.model.routing.Routing`.

The statics of docs/model.md#statics knows four tendons that all end at link N. Here tendon m ends at link
``e_m`` and sits at its own hole (x_m, y_m) in every link frame (a TDR with a tendon set
per segment, docs/coupling.md); the RTR routing (t1..t4, e_m = N) is a special case, so
this solver is also a second formulation of :func:`rtrkit.model.statics.solve`.

**Equilibrium of joint n** (1-based): the moment about joint n's axis of every force on
links n..N from outside them equals ``K_n (θ_n − θ0_n)``. The residual is

    r_n(θ, T) = K_n (θ_n − θ0_n) − Σ_m c_mn T_mn g_mn(θ_n) − τ_ext,n(θ)      (N·m)

with c_mn = 1 iff tendon m crosses joint n (e_m ≥ n). **Tendon term.** In the frame of
link n−1 with its origin on joint n's pivot, tendon m's hole on link n−1 is
``q = (x_m, y_m, −d3)`` (also on the base, since T(0→1) = Trans(0,0,d3)); on link n it is
``p(θ) = Rot(a_n, θ)(x_m, y_m, d1)``. The tendon pulls link n at p towards q:
``F = T (q − p)/|q − p|``, with moment ``a·(p × F) = T a·(p × q)/l =: T g(θ)``,
``l = |q − p|``. With ``p' = a × p``: ``g' = a·(p' × q)/l − a·(p × q) l'/l²`` and
``l' = −(q − p)·p'/l``. g depends on θ_n only: a rigid rotation of the proximal chain
moves p and q together. (Virtual work gives the same moment as ``−T dl/dθ`` with
``l² = A + B cos θ + C sin θ``; for an x-joint ``A = d1² + d3² + 2y²``, ``B = 2 d1 d3 −
2y²``, ``C = 2y (d1 + d3)``, for a y-joint the same with y → −x: the closed form the
tests use.) **Friction** (docs/model.md#friction): ``T_m,1 = T_m`` (motor side),
``T_m,n+1 = T_m,n exp(−s_m μ |θ_n+1|)``, so ``∂T_mn/∂θ_j = −s_m μ sign(θ_j) T_mn`` for
2 ≤ j ≤ n: the tendon part of ∂r/∂θ is diagonal plus a lower triangle.
**External forces** (a tip force fixed in the world or in the tip frame, gravity on each
link's mass at z = L/2 of its frame): for a force F at point P on link k and joint n ≤ k,
``τ = a_n·((P − o_n) × F)`` in world coordinates (:func:`rtrkit.model.kinematics.
link_frames`). Its derivative in θ_j: for j ≤ n a rigid rotation of a_n, o_n and P, so
``−a_n·((P − o_n) × (a_j × F))`` for a world-fixed force and 0 for a tip-frame one; for
n < j ≤ k, P moves by ``a_j × (P − o_j)``, giving ``a_n·((a_j × (P − o_j)) × F)`` (plus
``a_n·((P − o_n) × (a_j × F))`` for a tip-frame force, which turns with link N).

**Solve.** Unknowns: the angles of every joint not rigidly locked (a compliant lock is a
spring ``k_lock`` about its lock angle; with ``tendon_sets`` the joints are independent,
there is no shared-angle constraint). Damped Newton with this analytic Jacobian and a
backtracking line search on max |r|; **stops** as an active set (a joint pushed past its
limit rests there, the stop supplying ``r_n``: an upper stop may only push back,
r_n ≤ 0, a lower stop r_n ≥ 0; a stop that would have to pull is released). Where that
Newton fails from a cold start (the active set cycles at a joint of negative stiffness,
or the system is singular near the buckling tension and it stalls), it is restarted from
the minimiser of the frictionless potential under the joint limits (whose KKT points are
the equilibria with stops; :mod:`rtrkit.model.routed_minimise`), then continued in μ;
``method`` in the result says which (docs/coupling.md, "Robust solve"). **Stability**
is reported, not assumed: the eigenvalues of the symmetric part of the stiffness
``∂r/∂θ`` over the free joints not at a stop (friction makes ∂r/∂θ non-symmetric; its
symmetric part positive definite is the sufficient condition used), restricted to the
motions that keep taut displacement-controlled tendons at their length.

**Displacement control** (docs/model.md#displacement-control): a tendon given a motor displacement Δ has an unknown
tension and one more equation, its path length over the joints it crosses
``Σ_n l_mn(θ_n) = e_m L − Δ`` (e_m L: the straight path), with ``∂l_mn/∂θ_n = −g_mn``;
the equations are solved together (the length residual scaled by K/r to N·m). A tendon
that would need a negative tension goes slack (tension 0, its length no longer bound,
listed in ``slack``); a slack tendon whose path would be longer than its available length
is taut again. Result: :class:`~rtrkit.model.routed_statics_result.RoutedStaticsResult`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model._checks import checked_vector
from rtrkit.model.errors import CommandError, ConvergenceError
from rtrkit.model.kinematics import elementary_rotation, link_frames
from rtrkit.model.robot import Robot
from rtrkit.model.routed_minimise import minimise_potential
from rtrkit.model.routed_statics_result import RoutedStaticsResult, _ro
from rtrkit.model.routing import Routing

FloatArray = NDArray[np.float64]
__all__ = ["RoutedProblem", "RoutedStaticsResult", "solve_routed"]

_UNIT_AXES = np.eye(3)[:2]  # x, y
#: Newton steps in a row a taut tension may sit clamped at 0 before the tendon goes slack.
_ZERO_STEPS = 3
#: Newton steps without a decrease of the best residual after which an attempt is abandoned.
_STALL_STEPS = 20
#: Steps of the continuation in μ after the frictionless minimisation.
_MU_STEPS = 4
#: The smallest step of that continuation, as a fraction of μ: μ / _MU_MIN_STEP.
_MU_MIN_STEP = 64
#: Newton iterations allowed to one intermediate step of the continuation.
_STEP_ITER = 30


_vec = checked_vector


@dataclass(frozen=True)
class RoutedProblem:
    """Validated inputs of one routed solve (N joints, M tendons); see the module docstring.

    locked (N,) bool; theta_lock_rad (N,); k_nm_per_rad (N,) and theta_rest_rad (N,) the
    spring of each joint (k_lock about the lock angle for compliant locks); rigid (N,) the
    rigidly locked joints; tension_n (M,) motor-side; motion_sign (M,) ±1; tip_force_n (3,)
    in ``force_frame``; gravity_m_s2 (3,) on link_mass_kg (N,); displacement_m (M,) the
    commanded motor displacement Δ of displacement-controlled tendons (NaN for
    tension-controlled ones; their ``tension_n`` entry is then only the start value).
    """

    robot: Robot
    routing: Routing
    locked: NDArray[np.bool_]
    theta_lock_rad: FloatArray
    rigid: NDArray[np.bool_]
    k_nm_per_rad: FloatArray
    theta_rest_rad: FloatArray
    tension_n: FloatArray
    motion_sign: FloatArray
    mu: float
    tip_force_n: FloatArray
    force_frame: str
    gravity_m_s2: FloatArray
    link_mass_kg: FloatArray
    tol: float
    max_iter: int
    displacement_m: FloatArray = field(repr=False)

    @classmethod
    def build(
        cls,
        robot: Robot,
        routing: Routing | None = None,
        *,
        locked: ArrayLike | None = None,
        theta_lock_rad: ArrayLike | None = None,
        tension_n: ArrayLike | None = None,
        displacement_m: Mapping[int | str, float] | None = None,
        motion_sign: ArrayLike | None = None,
        mu: float | None = None,
        tip_force_n: ArrayLike | None = None,
        force_frame: str = "world",
        gravity_m_s2: ArrayLike | None = None,
        link_mass_kg: float | ArrayLike = 0.0,
        tol: float = 1e-12,
        max_iter: int = 200,
    ) -> RoutedProblem:
        """Check every input (field, value, valid range) and fix the joints' springs."""
        if robot.is_tdr and not robot.has_tendon_sets:
            raise CommandError(
                f"{robot.name} is a shared-angle TDR (segments without tendon_sets); routed "
                "statics treats every joint as its own spring: add tendon_sets to the robot "
                "file, or use robot.as_rtr()"
            )
        rt = Routing.from_robot(robot) if routing is None else routing
        n, m = robot.n_joints, rt.n_tendons
        if rt.n_joints != n:
            raise CommandError(f"routing: made for {rt.n_joints} joints; {robot.name} has {n}")
        lk = np.zeros(n, dtype=bool) if locked is None else np.asarray(locked)
        if lk.shape != (n,):
            raise CommandError(f"locked: shape {lk.shape}; {robot.name} needs ({n},) booleans")
        lk = lk.astype(bool)
        th_lock = _vec(theta_lock_rad, (n,), "theta_lock_rad", 0.0)
        over = np.flatnonzero(lk & (np.abs(th_lock) > robot.limit_rad + 1e-9))
        if over.size:
            j = int(over[0])
            raise CommandError(
                f"theta_lock_rad: joint {j + 1} locked at {math.degrees(th_lock[j]):.4g}°, "
                f"beyond its limit ±{math.degrees(robot.limit_rad[j]):.4g}°"
            )
        tension = _vec(tension_n, (m,), "tension_n", 0.0)
        if np.any(tension < 0):
            raise CommandError(
                f"tension_n: {tension.tolist()} N; tensions must be >= 0 (a tendon cannot push)"
            )
        sgn = _vec(motion_sign, (m,), "motion_sign", 1.0)
        if not np.all((sgn == 1.0) | (sgn == -1.0)):
            raise CommandError(f"motion_sign: {sgn.tolist()}; each entry must be +1 or -1")
        mu_v = robot.mu if mu is None else float(mu)
        if not (0.0 <= mu_v <= 2.0) or not math.isfinite(mu_v):
            raise CommandError(f"mu: {mu_v}; valid range is [0, 2]")
        if force_frame not in ("world", "tip"):
            raise CommandError(f"force_frame: {force_frame!r}; valid: 'world', 'tip'")
        mass = _vec(link_mass_kg, (n,), "link_mass_kg", 0.0)
        if np.any(mass < 0):
            raise CommandError(f"link_mass_kg: {mass.tolist()}; masses must be >= 0 kg")
        if not (tol > 0) or not math.isfinite(tol):
            raise CommandError(f"tol: {tol}; it must be > 0 (N·m)")
        if not 1 <= int(max_iter) <= 10000:
            raise CommandError(f"max_iter: {max_iter}; valid range is 1..10000")
        k = robot.k_free_per_joint.copy()
        rest = np.zeros(n)
        if robot.k_lock_per_joint is None:
            rigid = lk.copy()
        else:
            rigid = np.zeros(n, dtype=bool)
            k[lk] = robot.k_lock_per_joint[lk]
            rest[lk] = th_lock[lk]
        disp = _displacements(robot, rt, displacement_m, rigid)
        return cls(
            displacement_m=disp,
            robot=robot,
            routing=rt,
            locked=lk,
            theta_lock_rad=th_lock,
            rigid=rigid,
            k_nm_per_rad=k,
            theta_rest_rad=rest,
            tension_n=tension,
            motion_sign=sgn,
            mu=mu_v,
            tip_force_n=_vec(tip_force_n, (3,), "tip_force_n", 0.0),
            force_frame=force_frame,
            gravity_m_s2=_vec(gravity_m_s2, (3,), "gravity_m_s2", 0.0),
            link_mass_kg=mass,
            tol=float(tol),
            max_iter=int(max_iter),
        )

    def with_tension(self, tension_n: ArrayLike) -> RoutedProblem:
        """The same problem with other motor-side tensions (M,) N (checked >= 0)."""
        t = _vec(tension_n, (self.routing.n_tendons,), "tension_n", 0.0)
        if np.any(t < 0):
            raise CommandError(f"tension_n: {t.tolist()} N; tensions must be >= 0")
        return dataclasses.replace(self, tension_n=t)

    # ---- residual and Jacobians -----------------------------------------------------------

    def segment_tensions(self, theta_rad: FloatArray, tension_n: FloatArray) -> FloatArray:
        """(M, N) tension of tendon m in its segment crossing joint n (0 where it ends)."""
        wrap = np.concatenate([[0.0], np.cumsum(np.abs(theta_rad[1:]))])
        e = np.exp(-self.motion_sign[:, None] * self.mu * wrap[None, :])
        return np.asarray(tension_n[:, None] * e * self.routing.crosses)

    def tendon_levers(self, theta_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
        """g (M, N): moment about joint n's axis per newton of tendon m crossing it (m), and
        its derivative dg/dθ_n (M, N); zero where tendon m does not cross joint n."""
        g, dg, _ = self._geometry(theta_rad)
        return g, dg

    def path_lengths(self, theta_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Each tendon's path length (M,) m over the joints it crosses, and ∂/∂θ (M, N)
        (= −g: the moment per newton is minus the length's derivative, virtual work)."""
        g, _, seg = self._geometry(theta_rad)
        return np.sum(seg, axis=1), -g

    def _geometry(self, theta_rad: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """g, dg/dθ and the hole-to-hole length l (each (M, N), 0 where m does not cross n)."""
        rb = self.robot
        xy = self.routing.hole_xy_m
        mm = xy.shape[0]
        q = np.column_stack([xy, np.full(mm, -rb.d3)])  # (M, 3) on link n-1
        v = np.column_stack([xy, np.full(mm, rb.d1)])  # (M, 3) on link n, unrotated
        rot = elementary_rotation(rb.axis_index, theta_rad)  # (N, 3, 3)
        p = np.einsum("nij,mj->mni", rot, v)  # (M, N, 3)
        a = _UNIT_AXES[rb.axis_index]  # (N, 3)
        dp = np.cross(a[None, :, :], p)
        u = q[:, None, :] - p
        length = np.linalg.norm(u, axis=2)
        trip = np.einsum("nk,mnk->mn", a, np.cross(p, q[:, None, :]))
        dtrip = np.einsum("nk,mnk->mn", a, np.cross(dp, q[:, None, :]))
        dlength = -np.einsum("mnk,mnk->mn", u, dp) / length
        g = trip / length
        dg = dtrip / length - trip * dlength / length**2
        c = self.routing.crosses
        return np.where(c, g, 0.0), np.where(c, dg, 0.0), np.where(c, length, 0.0)

    @property
    def controlled(self) -> NDArray[np.bool_]:
        """(M,) displacement-controlled tendons."""
        return np.asarray(~np.isnan(self.displacement_m))

    def available_lengths(self) -> FloatArray:
        """(M,) path length a displacement-controlled tendon leaves: e_m L − Δ_m (its path
        over e_m straight joints is e_m L); NaN for tension-controlled tendons."""
        straight = self.routing.end_link * self.robot.pitch_m
        return np.asarray(straight - self.displacement_m)

    def evaluate(
        self, theta_rad: ArrayLike, tension_n: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Residual r (N,) N·m, ∂r/∂θ (N, N) and ∂r/∂T (N, M) at ``theta_rad`` (N,)."""
        theta = np.asarray(theta_rad, dtype=float)
        tn = self.tension_n if tension_n is None else np.asarray(tension_n, dtype=float)
        n = self.robot.n_joints
        g, dg = self.tendon_levers(theta)
        tseg = self.segment_tensions(theta, tn)
        moment = np.sum(tseg * g, axis=0)
        jac = -np.diag(np.sum(tseg * dg, axis=0))
        # friction: dT_mn/dθ_j = -s_m μ sign(θ_j) T_mn for 1 <= j <= n (0-based)
        h = np.sum(self.motion_sign[:, None] * tseg * g, axis=0)  # (N,)
        tri = np.tril(np.ones((n, n)), 0)
        tri[:, 0] = 0.0
        jac += self.mu * h[:, None] * tri * np.sign(theta)[None, :]
        wrap = np.concatenate([[0.0], np.cumsum(np.abs(theta[1:]))])
        dres_dt = -(
            np.exp(-self.motion_sign[:, None] * self.mu * wrap[None, :]) * self.routing.crosses * g
        ).T
        ext, dext = self._external(theta)
        res = self.k_nm_per_rad * (theta - self.theta_rest_rad) - moment - ext
        jac += np.diag(self.k_nm_per_rad) - dext
        return res, jac, np.asarray(dres_dt)

    def _external(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Moments (N,) of the tip force and gravity about each joint axis, and ∂/∂θ (N, N)."""
        rb = self.robot
        n = rb.n_joints
        tau, dtau = np.zeros(n), np.zeros((n, n))
        has_tip = bool(np.any(self.tip_force_n != 0.0))
        has_gravity = bool(np.any(self.gravity_m_s2 != 0.0) and np.any(self.link_mass_kg > 0.0))
        if not (has_tip or has_gravity):
            return tau, dtau
        frames = link_frames(rb, theta)
        axes = frames[np.arange(1, n + 1), :3, rb.axis_index]  # (N, 3) world
        org = frames[1:, :3, 3]
        forces: list[tuple[int, FloatArray, FloatArray, bool]] = []
        if has_tip:
            tip = frames[-1, :3, 3] + rb.tip_offset_m * frames[-1, :3, 2]
            tipf = self.force_frame == "tip"
            f = frames[-1, :3, :3] @ self.tip_force_n if tipf else self.tip_force_n
            forces.append((n, tip, f, tipf))
        if has_gravity:
            com = org + 0.5 * rb.pitch_m * frames[1:, :3, 2]
            for k in range(n):
                if self.link_mass_kg[k] > 0.0:
                    forces.append((k + 1, com[k], self.link_mass_kg[k] * self.gravity_m_s2, False))
        for link, point, f, tip_frame in forces:
            t, dt = _point_force(axes, org, link, point, f, tip_frame)
            tau += t
            dtau += dt
        return tau, dtau


def _displacements(
    robot: Robot,
    rt: Routing,
    displacement_m: Mapping[int | str, float] | None,
    rigid: NDArray[np.bool_],
) -> FloatArray:
    """(M,) commanded Δ (m) per displacement-controlled tendon, NaN elsewhere; keys are
    tendon indices or names. Refuses a tendon that bends none of the joints that move."""
    out = np.full(rt.n_tendons, np.nan)
    for key, delta in (displacement_m or {}).items():
        if isinstance(key, str):
            m = rt.index(key)
        elif isinstance(key, (int, np.integer)) and 0 <= int(key) < rt.n_tendons:
            m = int(key)
        else:
            raise CommandError(
                f"displacement_m: tendon {key!r}; valid are 0..{rt.n_tendons - 1} or the names "
                + ", ".join(rt.names)
            )
        d = float(delta)
        bound = float(rt.end_link[m] * robot.pitch_m)
        if not math.isfinite(d) or abs(d) > bound:
            raise CommandError(
                f"displacement_m {rt.names[m]}: {d} m; valid range is ±{bound:.4g} m "
                "(its straight path length)"
            )
        x, y = rt.hole_xy_m[m]
        lever = np.where(robot.axis_index == 0, abs(y), abs(x))
        if not np.any(rt.crosses[m] & ~rigid & (lever > 1e-9)):
            raise CommandError(
                f"displacement_m {rt.names[m]}: the tendon bends none of the joints that can "
                f"move (on {robot.name} with this lock pattern); give it a tension instead"
            )
        out[m] = d
    return out


def _point_force(
    axes: FloatArray, org: FloatArray, link: int, point: FloatArray, f: FloatArray, tip: bool
) -> tuple[FloatArray, FloatArray]:
    """Moment (N,) about each joint axis of force f (world) at ``point`` on 1-based ``link``,
    and its derivative (N, N) (see the module docstring)."""
    n = axes.shape[0]
    d = point[None, :] - org  # (N, 3)
    inside = np.arange(n) < link  # joints proximal to (or at) the link
    tau = np.where(inside, np.einsum("nk,nk->n", axes, np.cross(d, f[None, :])), 0.0)
    w = np.cross(axes, f[None, :])  # a_j x F
    rigid = -np.cross(axes, d) @ w.T  # [n, j] = -a_n.(d_n x (a_j x F))
    moved = np.cross(f[None, :], axes) @ np.cross(axes, d).T  # a_n.((a_j x d_j) x F)
    jj, nn = np.meshgrid(np.arange(n), np.arange(n))
    distal = (jj > nn) & (jj < link) & (nn < link)
    prox = (jj <= nn) & (nn < link)
    if tip:
        dt = np.where(distal, moved - rigid, 0.0)
    else:
        dt = np.where(distal, moved, 0.0) + np.where(prox, rigid, 0.0)
    return tau, dt


# ---- solver ------------------------------------------------------------------------------------


@dataclass
class _State:
    """The active sets and unknowns of one solve."""

    theta: FloatArray  # (N,)
    tension: FloatArray  # (M,)
    stop: NDArray[np.int64]  # (N,) +1 upper, -1 lower stop, 0 free
    slack: NDArray[np.bool_]  # (M,) displacement-controlled tendons gone slack
    zero_steps: NDArray[np.int64]  # (M,) Newton steps in a row a taut tension sat at 0


_System = tuple[FloatArray, FloatArray, NDArray[np.intp], NDArray[np.intp], FloatArray, FloatArray]


def _system(prob: RoutedProblem, st: _State) -> _System:
    """The equations F (joint balances of the active joints, then the length equations of
    the taut controlled tendons, scaled by K/r to N·m), their Jacobian in (θ_active,
    T_taut), the active joint and taut tendon indices, the residual r (N,) and the length
    residual h (M,) m (path − available; NaN-free, 0 for tension-controlled tendons)."""
    res, jac, dres_dt = prob.evaluate(st.theta, st.tension)
    act = np.flatnonzero(~prob.rigid & (st.stop == 0))
    taut = np.flatnonzero(prob.controlled & ~st.slack)
    h = np.zeros(prob.routing.n_tendons)
    if not np.any(prob.controlled):
        return res[act], jac[np.ix_(act, act)], act, taut, res, h
    length, dlen = prob.path_lengths(st.theta)
    ctrl = prob.controlled
    h[ctrl] = length[ctrl] - prob.available_lengths()[ctrl]
    scale = float(np.mean(prob.k_nm_per_rad)) / float(np.max(np.abs(prob.routing.hole_xy_m)))
    f = np.concatenate([res[act], scale * h[taut]])
    big = np.zeros((f.size, act.size + taut.size))
    big[: act.size, : act.size] = jac[np.ix_(act, act)]
    big[: act.size, act.size :] = dres_dt[np.ix_(act, taut)]
    big[act.size :, : act.size] = scale * dlen[np.ix_(taut, act)]
    return f, big, act, taut, res, h


def solve_routed(
    robot: Robot | RoutedProblem,
    routing: Routing | None = None,
    *,
    theta_init_rad: ArrayLike | None = None,
    globalise: bool | None = None,
    **inputs: Any,
) -> RoutedStaticsResult:
    """Equilibrium of ``robot`` with routed tendons (its own ``tendon_sets``, or ``routing``).

    ``inputs`` are :meth:`RoutedProblem.build`'s (locked, theta_lock_rad, tension_n (M,),
    displacement_m {tendon index or name: Δ m}, motion_sign (M,), mu, tip_force_n,
    force_frame, gravity_m_s2, link_mass_kg, tol (N·m), max_iter: Newton iterations of all
    attempts together); or pass a built :class:`RoutedProblem`. Start: ``theta_init_rad``
    (N,) (free joints), else the lock angles. Newton first; when it fails (the active set
    cycles, or it stalls) and ``globalise`` (default: only for a cold start, without
    ``theta_init_rad``: a warm start asks for the branch through that posture, and a
    caller that follows one continues in smaller steps itself), the start of Newton is
    the minimiser of the frictionless potential under the joint limits
    (:mod:`rtrkit.model.routed_minimise`), then, for μ > 0, a continuation in μ; the
    result's ``method`` says which. Raises :class:`ConvergenceError` (``best`` = the first
    Newton attempt's last iterate) when no attempt reaches ``tol``.
    """
    prob = (
        robot if isinstance(robot, RoutedProblem) else RoutedProblem.build(robot, routing, **inputs)
    )
    n = prob.robot.n_joints
    theta = prob.theta_lock_rad.copy()
    if theta_init_rad is not None:
        start = _vec(theta_init_rad, (n,), "theta_init_rad", 0.0)
        theta[~prob.rigid] = start[~prob.rigid]
    st, system, it, status = _newton(prob, theta, (prob.max_iter + 1) // 2)
    use = theta_init_rad is None if globalise is None else bool(globalise)
    if not status or not use or it >= prob.max_iter:
        return _result(prob, st, system, it, status)
    # the frictionless minimiser, polished by Newton at μ = 0, then along μ in steps of
    # μ/4, halved (down to μ/64) where a step does not converge
    theta_k, total = minimise_potential(prob, theta), it
    mu_k, mu_done, dmu = 0.0, 0.0, prob.mu / _MU_STEPS
    while True:
        prob_k = prob if mu_k >= prob.mu else dataclasses.replace(prob, mu=mu_k)
        budget = prob.max_iter - total if prob.mu == 0 else min(prob.max_iter - total, _STEP_ITER)
        st_k, system_k, it_k, status_k = _newton(prob_k, theta_k, budget)
        total += it_k
        if not status_k and prob_k is prob:
            break
        if not status_k:
            theta_k, mu_done = st_k.theta, mu_k
        elif dmu > prob.mu / _MU_MIN_STEP and total < prob.max_iter and mu_k > 0.0:
            dmu /= 2
        else:
            return _result(prob, st, system, it, f"{status}; after minimisation, {status_k}")
        mu_k = min(mu_done + dmu, prob.mu)
    method = "newton after minimisation" + (", continuation in μ" if prob.mu > 0 else "")
    return _result(prob, st_k, system_k, total, "", method)


def _newton(
    prob: RoutedProblem, theta_start: FloatArray, max_iter: int
) -> tuple[_State, _System, int, str]:
    """Damped Newton with the active sets from ``theta_start`` (N,) (clipped to the limits;
    a joint on a limit starts on its stop): the final state, its equations, the iterations
    and a status ("" when converged). Stops early when the active set cycles, or when the
    error has not decreased in ``_STALL_STEPS`` steps in a row (status "stalled ...")."""
    n = prob.robot.n_joints
    lim = prob.robot.limit_rad
    theta = np.array(theta_start, dtype=float)
    theta[~prob.rigid] = np.clip(theta[~prob.rigid], -lim[~prob.rigid], lim[~prob.rigid])
    stop = np.zeros(n, dtype=np.int64)
    stop[~prob.rigid & (theta >= lim)] = 1
    stop[~prob.rigid & (theta <= -lim)] = -1
    m = prob.routing.n_tendons
    st = _State(theta, prob.tension_n.copy(), stop, np.zeros(m, bool), np.zeros(m, np.int64))
    it, changes, status = 0, 0, ""
    best, since_best = math.inf, 0
    system = _system(prob, st)
    while True:
        f, big, act, taut, res, h = system
        err = float(np.max(np.abs(f), initial=0.0))
        if err <= prob.tol:
            if changes > 4 * (n + m):
                status = "the active set of stops and slack tendons cycles"
                break
            if not _update_active_set(prob, st, res, h):
                break
            changes += 1
            best, since_best = math.inf, 0
            system = _system(prob, st)
            continue
        if err < best:
            best, since_best = err, 0
        elif since_best >= _STALL_STEPS:
            status = f"stalled: no decrease of the residual in {_STALL_STEPS} Newton steps"
            break
        since_best += 1
        if it >= max_iter:
            status = f"no convergence in {max_iter} Newton iterations"
            break
        it += 1
        system = _newton_step(prob, st, f, big, act, taut, err)
    return st, system, it, status


def _update_active_set(prob: RoutedProblem, st: _State, res: FloatArray, h: FloatArray) -> bool:
    """At a solution of the current active set: release one stop that would have to pull,
    or re-tighten one slack tendon whose path is longer than its available length (taut
    tendons that would push went slack during the Newton steps). True when one changed."""
    wrong_stop = (st.stop * res) > prob.tol
    if np.any(wrong_stop):
        st.stop[int(np.argmax(np.where(wrong_stop, np.abs(res), -1.0)))] = 0
        return True
    stretched = st.slack & (h > 1e-12)
    if np.any(stretched):
        k = int(np.argmax(np.where(stretched, h, -np.inf)))
        st.slack[k] = False
        st.zero_steps[k] = 0
        return True
    return False


def _newton_step(
    prob: RoutedProblem,
    st: _State,
    f: FloatArray,
    big: FloatArray,
    act: NDArray[np.intp],
    taut: NDArray[np.intp],
    err: float,
) -> _System:
    """One damped Newton step on (θ_active, T_taut), clamping joints at their stops;
    returns the equations at the new point (:func:`_system`)."""
    lim = prob.robot.limit_rad
    try:
        dx = -np.linalg.solve(big, f)
    except np.linalg.LinAlgError:
        dx = -np.linalg.lstsq(big, f, rcond=None)[0]
    if not np.all(np.isfinite(dx)):
        dx = -f / np.maximum(np.abs(np.diag(big)), 1e-12)
    # a taut tension is kept >= 0; one that stays clamped at 0 for _ZERO_STEPS steps in a
    # row would have to push: it goes slack
    dt = dx[act.size :]
    alpha = 1.0
    theta0, tension0 = st.theta.copy(), st.tension.copy()
    while True:
        st.theta = theta0.copy()
        st.theta[act] = np.clip(theta0[act] + alpha * dx[: act.size], -lim[act], lim[act])
        st.tension = tension0.copy()
        st.tension[taut] = np.maximum(tension0[taut] + alpha * dt, 0.0)
        hit = act[np.abs(st.theta[act]) >= lim[act]]
        stop = st.stop.copy()
        st.stop[hit] = np.sign(st.theta[hit]).astype(np.int64)
        trial = _system(prob, st)
        e2 = float(np.max(np.abs(trial[0]), initial=0.0))
        if e2 < err or alpha < 1.0 / 256:
            break
        st.stop = stop
        alpha *= 0.5
    at_zero = np.zeros(prob.routing.n_tendons, dtype=bool)
    at_zero[taut] = st.tension[taut] == 0.0
    st.zero_steps = np.where(at_zero, st.zero_steps + 1, 0)
    gone = st.zero_steps >= _ZERO_STEPS
    if not np.any(gone):
        return trial  # the accepted point's equations, for the next iteration
    st.slack[gone] = True
    st.zero_steps[gone] = 0
    return _system(prob, st)


def _stability(big: FloatArray, n_act: int) -> FloatArray:
    """Eigenvalues of the symmetric part of ∂r/∂θ over the active joints (the top-left
    block of the system's Jacobian ``big``), restricted to the motions that keep the taut
    controlled tendons at their length (null space of its bottom-left block, ∂length/∂θ)."""
    if n_act == 0:
        return np.zeros(0)
    a = big[:n_act, :n_act]
    z = np.eye(n_act)
    if big.shape[0] > n_act:
        _, sv, vt = np.linalg.svd(big[n_act:, :n_act])
        rank = int(np.sum(sv > 1e-12 * max(float(sv.max(initial=0.0)), 1e-300)))
        z = vt[rank:].T
    m = z.T @ a @ z
    return np.asarray(np.linalg.eigvalsh(0.5 * (m + m.T)))


def _result(
    prob: RoutedProblem,
    st: _State,
    system: _System,
    iterations: int,
    status: str,
    method: str = "newton",
) -> RoutedStaticsResult:
    rb = prob.robot
    f, big, act, _, res, _ = system
    eig = _stability(big, act.size)
    frames = link_frames(rb, st.theta)
    tip = frames[-1, :3, 3] + rb.tip_offset_m * frames[-1, :3, 2]
    err = float(np.max(np.abs(f), initial=0.0))
    length, _ = prob.path_lengths(st.theta)
    ctrl = prob.controlled
    disp = np.where(ctrl, prob.displacement_m, prob.routing.end_link * rb.pitch_m - length)
    names = prob.routing.names
    out = RoutedStaticsResult(
        theta_rad=_ro(st.theta),
        tension_n=_ro(st.tension),
        tendon_names=names,
        segment_tension_n=_ro(prob.segment_tensions(st.theta, st.tension)),
        tip_position_m=_ro(tip),
        residual_nm=err,
        converged=status == "",
        iterations=iterations,
        tol=prob.tol,
        mu=prob.mu,
        motion_sign=_ro(prob.motion_sign),
        at_stop=tuple(int(j) + 1 for j in np.flatnonzero(st.stop != 0)),
        stop_moment_nm=_ro(np.where(st.stop != 0, res, 0.0)),
        lock_moment_nm=_ro(np.where(prob.rigid, res, 0.0)),
        stiffness_eigenvalues=tuple(float(v) for v in eig),
        stable=bool(eig.size == 0 or eig[0] > 0.0),
        locked=_ro(prob.locked, bool),
        rigid=_ro(prob.rigid, bool),
        tip_force_n=_ro(prob.tip_force_n),
        force_frame=prob.force_frame,
        displacement_m=_ro(disp),
        controlled=tuple(names[m] for m in np.flatnonzero(ctrl)),
        slack=tuple(names[m] for m in np.flatnonzero(st.slack)),
        method=method,
    )
    if status:
        raise ConvergenceError(
            f"routed statics of {rb.name}: {status}",
            residual=err,
            best=out,
            iterations=iterations,
        )
    return out
