"""Inter-segmental coupling of TDRs with their own tendons, against the RTR (issue 15).

A distal tendon of a TDR (robot-file ``tendon_sets``) passes through the holes of every
proximal link, so its tension also bends the proximal segments: the coupling. Quantified
here at the equilibria of :mod:`rtrkit.model.routed_statics` (docs/coupling.md):

* **Coupling matrix** ``C = ∂θ/∂T`` (N × M, rad/N) at an equilibrium, by implicit
  differentiation of ``r(θ, T) = 0``: ``C_F = −(∂r/∂θ)_FF⁻¹ (∂r/∂T)_F`` on the free joints
  F (not rigidly locked, not at a stop), zero rows elsewhere (a rigid lock or a stop does
  not move under a small change of tension).
* **Finite motions**: a warm-started sweep of one distal tendon's tension from 0 to
  ``max_tension_n``, every other tension at its base value; the proximal segments' bend
  (the sum of their joint angles per axis group) against the distal tension.
* **Decoupling tensions** (inverse statics): the proximal tendon tensions a decoupling
  controller must add so that the proximal joints stay at the angles they had before the
  distal actuation. Unknowns: the angles of the joints of the actuated segment and beyond,
  and one signed amount u per proximal antagonistic pair (u > 0 adds u to the pair's first
  tendon, t1 or t3; u < 0 adds |u| to its second, t2 or t4: the tendon that opposes the
  coupling moment, so no tension goes below its base value and none co-contracts).
  Equations: every joint's balance. Solved by least squares (scipy, analytic Jacobian); the
  residual is reported: it is zero when the proximal segments have as many independent
  tensions as joints to hold, or by symmetry (μ = 0, equal proximal angles), and a least-
  squares compromise otherwise (μ > 0). A forward re-solve with the tensions found checks
  the hold (``hold_error_deg``).
* **The RTR with the same joints** (``robot.as_rtr()``) and one tendon set, all ending at
  link N, at the holes of the actuated TDR segment's set (same radius and offset: the
  same tendon pulls the same distal joints; for an unrotated set that is docs/model.md#holes'
  t1..t4 at that radius): the proximal joints locked at their held angles, the distal
  joints free, driven by its tendon of the same name (``s2.t1`` → ``t1``) with the same
  tension; the other tendons of the set at the base tensions of the actuated segment. Rigid locks give exactly zero coupling (the locked joints are not
  unknowns); compliant locks (``k_lock``) a small, nonzero one, reported too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.model.routed_statics import RoutedProblem, RoutedStaticsResult, solve_routed
from rtrkit.model.routing import Routing

FloatArray = NDArray[np.float64]
__all__ = [
    "CouplingReport",
    "Decoupling",
    "Sweep",
    "bend_group",
    "coupling_matrix",
    "coupling_report",
    "decoupling_tensions",
    "distal_tendon",
    "rtr_counterpart",
    "tension_sweep",
]

#: Lock stiffness of the compliant-lock RTR when the robot file gives none (N·m/rad).
DEFAULT_K_LOCK = 1.0


def coupling_matrix(prob: RoutedProblem, eq: RoutedStaticsResult) -> FloatArray:
    """∂θ/∂T (N, M) rad/N at equilibrium ``eq`` of ``prob``; zero rows at rigid locks and
    stops (see the module docstring). Tension control only."""
    if np.any(prob.controlled):
        raise CommandError(
            "coupling_matrix: the problem has displacement-controlled tendons; ∂θ/∂T is "
            "defined here for tension control (give every tendon a tension)"
        )
    _, jac, dres_dt = prob.evaluate(eq.theta_rad, eq.tension_n)
    free = np.flatnonzero(eq.free_mask)
    out = np.zeros((prob.robot.n_joints, prob.routing.n_tendons))
    if free.size:
        out[free] = -np.linalg.solve(jac[np.ix_(free, free)], dres_dt[free])
    return out


@dataclass(frozen=True)
class Sweep:
    """Equilibria over a sweep of one tendon's tension.

    tension_n (K,) the swept tendon's motor-side tension; theta_rad (K, N); residual_nm
    (K,); stable (K,) bool; at_stop per step (1-based joints); iterations (K,) Newton
    iterations per step; tendon its name.
    """

    tendon: str
    tension_n: FloatArray
    theta_rad: FloatArray
    residual_nm: FloatArray
    stable: NDArray[np.bool_]
    at_stop: tuple[tuple[int, ...], ...]
    iterations: NDArray[np.int64]


def tension_sweep(
    prob: RoutedProblem, tendon: int, tension_n: ArrayLike, *, warm: bool = True
) -> Sweep:
    """Solve ``prob`` with tendon ``tendon`` (index) at each of ``tension_n`` (K,) N, the
    other tensions as in ``prob``; each solve starts from the previous one (``warm``) or
    from the lock angles."""
    values = np.asarray(tension_n, dtype=float)
    theta = np.zeros((values.size, prob.robot.n_joints))
    res = np.zeros(values.size)
    stable = np.zeros(values.size, dtype=bool)
    stops: list[tuple[int, ...]] = []
    iters = np.zeros(values.size, dtype=np.int64)
    start: FloatArray | None = None
    for i, t in enumerate(values):
        tn = prob.tension_n.copy()
        tn[tendon] = t
        eq = solve_routed(prob.with_tension(tn), theta_init_rad=start)
        theta[i], res[i], stable[i] = eq.theta_rad, eq.residual_nm, eq.stable
        stops.append(eq.at_stop)
        iters[i] = eq.iterations
        start = eq.theta_rad if warm else None
    return Sweep(prob.routing.names[tendon], values, theta, res, stable, tuple(stops), iters)


@dataclass(frozen=True)
class Decoupling:
    """Proximal tensions that hold the proximal joints at ``held_theta_rad``.

    added_tension_n {tendon: N} added to the base tensions; tension_n (M,) the totals;
    theta_rad (N,) the equilibrium they give (held joints at their held angles, up to the
    residual); residual_nm the least-squares residual (max |r|, N·m) of all joint balances;
    hold_error_deg the largest |θ − θ_held| of the held joints in a forward re-solve with
    ``tension_n``; held (N,) bool the held joints.
    """

    added_tension_n: dict[str, float]
    tension_n: FloatArray
    theta_rad: FloatArray
    held: NDArray[np.bool_]
    held_theta_rad: FloatArray
    residual_nm: float
    hold_error_deg: float
    exact: bool


def decoupling_tensions(
    prob: RoutedProblem, tendon: int, tension: float, held_theta_rad: ArrayLike
) -> Decoupling:
    """Inverse statics: tendon ``tendon`` at ``tension`` N, the joints of the segments
    proximal to its own held at ``held_theta_rad`` (N,) by adding tension to one tendon of
    each proximal antagonistic pair (module docstring). Raises CommandError for a tendon
    of the first segment (nothing proximal to hold)."""
    rt = prob.routing
    seg = int(rt.segment[tendon])
    if seg == 0:
        raise CommandError(
            f"tendon {rt.names[tendon]} drives segment 1; nothing is proximal to it: pick a "
            f"tendon of segment 2..{int(rt.segment.max()) + 1}"
        )
    assert prob.robot.segments is not None
    n_held = int(np.sum(prob.robot.segments[:seg]))
    held = np.arange(prob.robot.n_joints) < n_held
    hold = np.asarray(held_theta_rad, dtype=float)
    prox = np.flatnonzero(rt.segment < seg)
    firsts = [int(m) for m in prox if m < rt.antagonist[m]]  # t1 / t3 of each pair
    base = prob.tension_n.copy()
    base[tendon] = tension
    free = np.flatnonzero(~held & ~prob.rigid)

    def unpack(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        theta = hold.copy()
        theta[free] = x[: free.size]
        tn = base.copy()
        for u, m in zip(x[free.size :], firsts, strict=True):
            tn[m if u >= 0 else rt.antagonist[m]] += abs(u)
        return theta, tn

    def fun(x: FloatArray) -> FloatArray:
        theta, tn = unpack(x)
        return prob.evaluate(theta, tn)[0][~prob.rigid]

    def jac(x: FloatArray) -> FloatArray:
        theta, tn = unpack(x)
        _, j_th, j_t = prob.evaluate(theta, tn)
        cols = [j_th[:, free]]
        for u, m in zip(x[free.size :], firsts, strict=True):
            cols.append(j_t[:, [m]] if u >= 0 else -j_t[:, [int(rt.antagonist[m])]])
        return np.hstack(cols)[~prob.rigid]

    x0 = np.concatenate([hold[free], np.zeros(len(firsts))])
    sol = least_squares(fun, x0, jac=jac, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    theta, tn = unpack(sol.x)
    residual = float(np.max(np.abs(fun(sol.x)), initial=0.0))
    check = solve_routed(prob.with_tension(tn), theta_init_rad=theta)
    err = float(np.degrees(np.max(np.abs(check.theta_rad[held] - hold[held]), initial=0.0)))
    added = {rt.names[m]: float(tn[m] - base[m]) for m in prox}
    return Decoupling(added, tn, theta, held, hold, residual, err, bool(residual <= 10 * prob.tol))


def rtr_counterpart(robot: Robot, *, k_lock: float | None = None) -> Robot:
    """The RTR with ``robot``'s joints and the one tendon set of docs/model.md#holes (t1..t4 at radius r,
    all ending at link N): rigid locks, or springs of ``k_lock`` N·m/rad when given."""
    joints = robot.joints.model_dump(mode="json")
    joints["k_lock"] = None if k_lock is None else float(k_lock)
    return robot.as_rtr().with_changes(joints=joints, name=f"{robot.name}-rtr")


def bend_group(robot: Robot, routing: Routing, tendon: int) -> int:
    """The axis group (0 = x, 1 = y) that ``tendon`` bends most at the straight posture:
    x when its hole's |y| >= |x| (lever arm about x), else y; a planar robot's own group."""
    if robot.is_planar:
        return int(robot.axis_index[0])
    x, y = routing.hole_xy_m[tendon]
    return 0 if abs(y) >= abs(x) else 1


@dataclass(frozen=True)
class CouplingReport:
    """TDR against RTR for one distal tendon (docs/coupling.md); angles in degrees.

    ``per_newton_deg`` {robot kind: proximal bend per N of distal tension at the base
    equilibrium (the coupling matrix summed over the proximal joints of the tendon's axis
    group)}; ``sweep`` {kind: Sweep}; ``proximal_bend_deg`` {kind: (K,) proximal bend over
    the sweep}; ``distal_bend_deg`` the same for the actuated segment; ``decoupling`` at the
    sweep's largest tension.
    """

    robot: str
    tendon: str
    rtr_tendon: str
    mu: float
    held_joints: tuple[int, ...]
    k_lock_nm_per_rad: float
    per_newton_deg: dict[str, float]
    coupling_matrix_rad_per_n: dict[str, FloatArray]
    sweep: dict[str, Sweep]
    proximal_bend_deg: dict[str, FloatArray]
    distal_bend_deg: dict[str, FloatArray]
    decoupling: Decoupling
    tol: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = self.decoupling
        return {
            "robot": self.robot,
            "tendon": self.tendon,
            "rtr_tendon": self.rtr_tendon,
            "mu": self.mu,
            "tol_nm": self.tol,
            "held_joints": list(self.held_joints),
            "k_lock_nm_per_rad": self.k_lock_nm_per_rad,
            "proximal_bend_per_newton_deg": dict(self.per_newton_deg),
            "coupling_matrix_rad_per_n": {
                k: v.tolist() for k, v in self.coupling_matrix_rad_per_n.items()
            },
            "sweep_tension_n": self.sweep["tdr"].tension_n.tolist(),
            "proximal_bend_deg": {k: v.tolist() for k, v in self.proximal_bend_deg.items()},
            "distal_bend_deg": {k: v.tolist() for k, v in self.distal_bend_deg.items()},
            "stable": {k: s.stable.tolist() for k, s in self.sweep.items()},
            "at_stop": {k: [list(a) for a in s.at_stop] for k, s in self.sweep.items()},
            "decoupling": {
                "distal_tension_n": float(d.tension_n[self.extra["tendon_index"]]),
                "added_tension_n": d.added_tension_n,
                "residual_nm": d.residual_nm,
                "hold_error_deg": d.hold_error_deg,
                "exact": d.exact,
                "theta_deg": np.degrees(d.theta_rad).tolist(),
            },
        }


def distal_tendon(robot: Robot, tendon: str | None) -> int:
    """Index of ``tendon`` in ``robot``'s routing (default: the last segment's t1), checked
    to be a tendon of segment 2 or later (a segment-1 tendon has nothing proximal)."""
    if not robot.has_tendon_sets:
        raise CommandError(
            f"{robot.name} has no tendon_sets (an RTR, or a TDR whose segments share one "
            "tendon set): coupling needs a TDR with a tendon set per segment, e.g. the "
            "presets tdr2-planar, tdr3-spatial (docs/coupling.md)"
        )
    rt = Routing.from_robot(robot)
    m = rt.index(tendon) if tendon is not None else int(rt.of_segment(int(rt.segment.max()))[0])
    if rt.segment[m] == 0:
        last = int(rt.segment.max()) + 1
        raise CommandError(
            f"tendon {rt.names[m]}: a tendon of segment 1 has nothing proximal to couple "
            f"into; pick one of segment {'2' if last == 2 else f'2..{last}'}, e.g. s{last}.t1"
        )
    return m


def coupling_report(
    robot: Robot,
    tendon: str | None = None,
    *,
    max_tension_n: float = 1.0,
    steps: int = 21,
    mu: float | None = None,
    k_lock: float | None = None,
    tol: float = 1e-12,
    base_tension_n: dict[str, float] | None = None,
) -> CouplingReport:
    """Coupling of ``robot`` (a TDR with ``tendon_sets``) for distal ``tendon`` (default:
    the last segment's s<S>.t1), swept 0..``max_tension_n`` in ``steps``, against the RTR
    with the same joints, its proximal joints locked rigid (and with ``k_lock`` springs,
    default the robot file's or :data:`DEFAULT_K_LOCK`). ``base_tension_n`` {tendon: N}
    sets the posture before the distal actuation (default straight, all tensions 0)."""
    distal_tendon(robot, tendon)  # a robot without tendon_sets is refused first
    if not (0.0 < max_tension_n <= 100.0):
        raise CommandError(f"max tension: {max_tension_n} N; valid range is (0, 100] N")
    if not 2 <= steps <= 1000:
        raise CommandError(f"steps: {steps}; valid range is 2..1000")
    rt = Routing.from_robot(robot)
    m = distal_tendon(robot, tendon)
    assert robot.segments is not None
    n_held = int(np.sum(robot.segments[: int(rt.segment[m])]))
    held = np.arange(robot.n_joints) < n_held
    base_t = np.zeros(rt.n_tendons)
    for name, value in (base_tension_n or {}).items():
        base_t[rt.index(name)] = float(value)
    tdr = RoutedProblem.build(robot, rt, tension_n=base_t, mu=mu, tol=tol)
    base = solve_routed(tdr)  # the posture before the distal actuation
    values = np.linspace(0.0, max_tension_n, steps)
    if k_lock is not None:
        kl = float(k_lock)
    elif robot.k_lock_per_joint is not None:
        kl = float(robot.k_lock_per_joint.max())
    else:
        kl = DEFAULT_K_LOCK
    rtr_name = rt.names[m].split(".")[1]
    probs = {"tdr": (tdr, m)}
    for kind, klv in (("rtr", None), ("rtr_k_lock", kl)):
        rb = rtr_counterpart(robot, k_lock=klv)
        own = rt.of_segment(int(rt.segment[m]))
        rrt = Routing.one_set(rb.n_joints, rt.hole_xy_m[own])
        probs[kind] = (
            RoutedProblem.build(
                rb,
                rrt,
                locked=held,
                theta_lock_rad=base.theta_rad,
                tension_n=base_t[own],
                mu=mu,
                tol=tol,
            ),
            rrt.index(rtr_name),
        )
    group = robot.axis_index == bend_group(robot, rt, m)
    sweeps: dict[str, Sweep] = {}
    prox: dict[str, FloatArray] = {}
    dist: dict[str, FloatArray] = {}
    per_n: dict[str, float] = {}
    cmat: dict[str, FloatArray] = {}
    distal = robot.segment_index == rt.segment[m]
    for kind, (p, idx) in probs.items():
        eq0 = solve_routed(p)
        c = coupling_matrix(p, eq0)
        cmat[kind] = c
        per_n[kind] = float(np.degrees(c[held & group, idx].sum()))
        sw = tension_sweep(p, idx, values)
        sweeps[kind] = sw
        prox[kind] = np.degrees(sw.theta_rad[:, held & group].sum(axis=1))
        dist[kind] = np.degrees(sw.theta_rad[:, distal & group].sum(axis=1))
    dec = decoupling_tensions(tdr, m, float(values[-1]), base.theta_rad)
    return CouplingReport(
        robot=robot.name,
        tendon=rt.names[m],
        rtr_tendon=rtr_name,
        mu=tdr.mu,
        held_joints=tuple(int(j) + 1 for j in np.flatnonzero(held)),
        k_lock_nm_per_rad=kl,
        per_newton_deg=per_n,
        coupling_matrix_rad_per_n=cmat,
        sweep=sweeps,
        proximal_bend_deg=prox,
        distal_bend_deg=dist,
        decoupling=dec,
        tol=tol,
        extra={"tendon_index": m},
    )
