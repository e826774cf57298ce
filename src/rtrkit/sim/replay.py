"""Replay a plan in MuJoCo: the motor program in time, locks toggling, snaps as dynamics.

The planner certifies a plan quasi-statically (:mod:`rtrkit.planning.planner`): an
unlocked joint is taken to jump to its free equilibrium, the drive to pass through
equilibria. This module runs the same plan through the MuJoCo model of
:mod:`rtrkit.export.sim` and reports what the dynamics add.

**Schedule** (:func:`schedule`): the compiled motor program's commands one after
another, with their durations (rail moves and winding operations are waiting times for
the robot). A joint unlocks (locks) when its microswitch closes: ``engage_s`` plus the
winding time into the operation; a lock holds the angle the joint has at that instant.
The tendons follow the model of the statics re-simulation (:mod:`rtrkit.planning.resimulate`):
during the unlocks every tendon is force controlled at the tensions the step holds
(a tendon the step relaxed first, its ``relax`` command, is position controlled at its
paid-out position instead: slack, it pulls nothing);
from the bend on, the pulling tendon of every bent group is position controlled along the
bend command's synchronised trapezoid (from where it is to the program's displacement),
its antagonist is slack and the other group's tendons keep their held tensions.
``bend_slowdown`` stretches every bend (a slower profile, for quasi-static checks). A
step's ``settle`` commands (dwells after its unlocks) are phases in which every motor
holds and the free joints swing on.

**Figures per step** (:func:`replay`): the posture at the end of the step against the
μ = 0 statics re-simulation (MuJoCo's tendons have no friction); for each unlocked
joint the snap's peak speed, its overshoot past the rest angle (the μ = 0 statics' angle
after the unlocks: the ideal snap angle without gravity) and
its settling time (until it stays within ``settle_tol_deg`` of rest); the settling time
after the drive; the least clearance to the scenario's obstacles along the recorded
trajectory, sampled so that no point of the robot moves more than ``sample_spacing``
between evaluated samples (the planner's bound ``Σ |Δθ_j| R_j``). A step whose
certified quasi-static motion is clear but whose dynamic trajectory is not is flagged.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.export.sim import (
    DEFAULT_TIMESTEP_S,
    Phase,
    ReplayModel,
    Trajectory,
    trapezoid_ramp_s,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import TENDON_NAMES
from rtrkit.pack.program import move_time
from rtrkit.planning.collision import CollisionModel
from rtrkit.planning.resimulate import PULL, resimulate
from rtrkit.planning.results import Plan

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReplayOptions:
    """Settings of a replay: MuJoCo time step (s), bend slowdown factor (>= 1 slower),
    hold time after the last step (s), recording stride (steps), settling band (deg),
    gravity (3,) m/s² with the robot file's link masses (default none, as the statics)."""

    timestep_s: float = DEFAULT_TIMESTEP_S
    bend_slowdown: float = 1.0
    hold_s: float = 0.5
    record_every: int = 1
    settle_tol_deg: float = 0.05
    gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (0 < self.timestep_s <= 0.01):
            raise CommandError(f"timestep_s is {self.timestep_s}; valid range (0, 0.01] s")
        if not (1.0 <= self.bend_slowdown <= 1000.0):
            raise CommandError(f"bend_slowdown is {self.bend_slowdown}; valid range [1, 1000]")
        if not (self.hold_s >= 0 and math.isfinite(self.hold_s)):
            raise CommandError(f"hold_s is {self.hold_s}; it must be >= 0 s")
        if not (1 <= self.record_every <= 1000):
            raise CommandError(f"record_every is {self.record_every}; valid range 1..1000")
        if not (self.settle_tol_deg > 0):
            raise CommandError(f"settle_tol_deg is {self.settle_tol_deg}; it must be > 0")


def _switch_time_s(plan: Plan) -> float:
    """Time into a lock/unlock operation at which the microswitch closes."""
    rb = plan.scenario.robot
    w, s = rb.actuation.winding, rb.actuation.switching
    wind = float(move_time(w.trigger_travel / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2))
    return s.engage_s + wind


def drive_tensions(plan: Plan, i: int) -> tuple[FloatArray, FloatArray]:
    """(tension (4,) with NaN for the position-controlled tendons, driven mask (4,)) of
    step ``i`` (0-based) from its bend on, as the statics re-simulation drives it."""
    step = plan.steps[i]
    rb = plan.scenario.robot
    tension = np.array(step.before.tension_n, dtype=float)
    for g in step.angle_rad:
        tension[list(PULL[g])] = 0.0
    driven = np.zeros(4, dtype=bool)
    for g, a in step.angle_rad.items():
        js = [j for j in step.lock if int(rb.axis_index[j]) == g]
        ref = a if abs(a) > 1e-12 else float(step.snapped.theta_rad[js[0]])
        if abs(ref) < 1e-12:
            continue
        driven[PULL[g][1] if ref > 0 else PULL[g][0]] = True
    tension[driven] = np.nan
    return tension, driven


def schedule(plan: Plan, options: ReplayOptions | None = None) -> list[Phase]:
    """The phases of ``plan``'s motor program (see the module docstring)."""
    opt = options or ReplayOptions()
    if not plan.feasible or plan.program is None:
        raise CommandError(f"the plan for {plan.scenario.name} is not feasible: {plan.reason}")
    rb = plan.scenario.robot
    t_switch = _switch_time_s(plan)
    b = rb.actuation.bending
    phases: list[Phase] = []
    nan4 = np.full(4, np.nan)
    for i, step in enumerate(plan.steps):
        held = np.array(step.before.tension_n, dtype=float)
        drive, _ = drive_tensions(plan, i)
        tension = held
        d_end = np.asarray(step.displacement_m, dtype=float)
        # where position-controlled tendons are held until the bend: a relaxed tendon at its
        # paid-out position (the unlocks then pull nothing through it), afterwards the end
        d_hold = d_end
        cmds = [c for c in plan.program.commands if c.step == i + 1]
        for c in cmds:
            if c.motor == "bending" and c.action == "relax":
                # every joint locked: the relaxed tendons become position controlled and are
                # paid out along the command's trapezoid; they stay there through the unlocks
                d_hold = np.array(
                    [float(c.detail["to_displacement_m"][t]) for t in TENDON_NAMES], dtype=float
                )
                tension = held.copy()
                tension[list(step.relax)] = np.nan
                d_from = [float(c.detail["from_displacement_m"][t]) for t in TENDON_NAMES]
                delta = np.abs(d_hold - np.asarray(d_from)) / b.drum_radius
                dur, ramp = trapezoid_ramp_s(float(delta.max()), b.max_speed_rad_s, b.accel_rad_s2)
                phases.append(
                    Phase(
                        max(c.duration_s, dur),
                        tension,
                        displacement_from_m=nan4,
                        displacement_to_m=d_hold,
                        profile_s=dur,
                        ramp_s=ramp,
                        step=i + 1,
                        kind="relax",
                    )
                )
                continue
            if c.motor == "bending" and c.action == "settle":
                # a dwell after an unlock: every motor holds, the free joints swing on
                phases.append(
                    Phase(
                        c.duration_s, tension, step=i + 1, kind="settle", **_hold(tension, d_hold)
                    )
                )
                continue
            if c.motor == "rail":
                phases.append(
                    Phase(c.duration_s, tension, step=i + 1, kind="rail", **_hold(tension, d_hold))
                )
            elif c.motor == "winding":
                j = int(c.detail["joint"]) - 1
                t1 = min(t_switch, c.duration_s)
                phases.append(
                    Phase(t1, tension, step=i + 1, kind=c.action, **_hold(tension, d_hold))
                )
                toggle = {"unlock": (j,)} if c.action == "unlock" else {"lock": (j,)}
                phases.append(
                    Phase(
                        c.duration_s - t1,
                        tension,
                        step=i + 1,
                        kind=f"{c.action}ed",
                        **toggle,  # type: ignore[arg-type]
                        **_hold(tension, d_hold),
                    )
                )
            elif c.motor == "bending":
                delta = np.abs(d_end - np.asarray(step.displacement_from_m)) / b.drum_radius
                k = int(np.argmax(delta))
                dur, ramp = trapezoid_ramp_s(float(delta[k]), b.max_speed_rad_s, b.accel_rad_s2)
                # the step's own slowdown (a gentler drive the plan chose: the program's
                # duration already has it) times the replay option's (a what-if)
                own = float(c.detail.get("bend_slowdown", 1.0))
                slow = opt.bend_slowdown
                tension = drive
                d_hold = d_end
                phases.append(
                    Phase(
                        max(c.duration_s, dur * own) * slow,
                        tension,
                        displacement_from_m=nan4,
                        displacement_to_m=d_end,
                        profile_s=dur * own * slow,
                        ramp_s=ramp * own * slow,
                        step=i + 1,
                        kind="bend",
                    )
                )
    if opt.hold_s > 0 and phases:
        last = phases[-1]
        phases.append(
            Phase(
                opt.hold_s,
                last.tension_n,
                displacement_from_m=last.displacement_to_m,
                displacement_to_m=last.displacement_to_m,
                step=len(plan.steps),
                kind="hold",
            )
        )
    return phases


def _hold(tension: FloatArray, d_end: FloatArray) -> dict[str, Any]:
    """Position-controlled tendons (NaN tension) stay at the step's end displacement."""
    if np.all(np.isfinite(tension)):
        return {}
    return {"displacement_from_m": d_end, "displacement_to_m": d_end}


def _dense_indices(model: CollisionModel, theta: FloatArray, spacing_m: float) -> NDArray[np.int64]:
    """Sample indices such that no point of the robot moves more than ``spacing_m`` between
    consecutive chosen samples (plus one recording interval), first and last included."""
    if theta.shape[0] <= 2:
        return np.arange(theta.shape[0])
    inc = np.abs(np.diff(theta, axis=0)) @ model.reach_from_joint_m()
    cum = np.concatenate([[0.0], np.cumsum(inc)])
    bins = np.floor(cum / spacing_m).astype(np.int64)
    keep = np.flatnonzero(np.diff(bins, prepend=-1) != 0)
    return np.unique(np.concatenate([keep, [theta.shape[0] - 1]]))


@dataclass(frozen=True)
class ReplayResult:
    """A replay: the trajectory, per-step figures (``steps``, dicts as in the JSON), the
    μ = 0 statics it was compared with, the options and timings."""

    plan: Plan
    trajectory: Trajectory
    steps: tuple[dict[str, Any], ...]
    statics: dict[str, Any]
    options: ReplayOptions

    @property
    def simulated_time_s(self) -> float:
        return float(self.trajectory.time_s[-1] - self.trajectory.time_s[0])

    @property
    def realtime_ratio(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.simulated_time_s / max(self.trajectory.wall_time_s, 1e-12)

    @property
    def flagged_steps(self) -> list[int]:
        return [s["step"] for s in self.steps if s["dynamic_collision"]]

    def to_dict(self) -> dict[str, Any]:
        tr = self.trajectory
        return {
            "scenario": self.plan.scenario.name,
            "robot": self.plan.scenario.robot.name,
            "model": "MuJoCo: every joint a hinge (k_free, damping, limits), locks as joint "
            "equalities toggled when the microswitches close, tendons force controlled at the "
            "held tensions during unlocks, the pulling tendon position controlled (a one-sided "
            "length limit) along the synchronised bend profile; frictionless (compared with the "
            "mu = 0 statics); obstacles not simulated, clearance measured on the trajectory",
            "timestep_s": tr.timestep_s,
            "lock_solref": list(tr.solref),
            "lock_solimp": list(tr.solimp),
            "bend_slowdown": self.options.bend_slowdown,
            "gravity_m_s2": list(self.options.gravity_m_s2),
            "dynamics": self.plan.scenario.robot.dynamics.model_dump(mode="json"),
            "simulated_time_s": self.simulated_time_s,
            "wall_time_s": tr.wall_time_s,
            "realtime_ratio": self.realtime_ratio,
            "max_tension_n": float(np.max(tr.tension_n)),
            "max_lock_drift_deg": max((s["lock_drift_deg"] for s in self.steps), default=0.0),
            "max_deviation_deg": max((s["max_deviation_deg"] for s in self.steps), default=0.0),
            "min_clearance_m": min((s["min_clearance_m"] for s in self.steps), default=math.inf),
            "dynamic_collision_steps": self.flagged_steps,
            "steps": list(self.steps),
        }


def lock_drift_rad(tr: Trajectory) -> FloatArray:
    """(M, n) |θ − θ_lock| of every joint while it is locked (0 while free); the lock
    target is the angle at the first sample of each locked run (the engine locks a joint
    at the angle it has at that instant)."""
    lk, th = tr.locked, tr.theta_rad
    first = lk & ~np.vstack([np.zeros((1, lk.shape[1]), dtype=bool), lk[:-1]])
    run = np.cumsum(first, axis=0)
    ref = np.zeros_like(th)
    for j in range(th.shape[1]):
        ang = th[first[:, j], j]
        if ang.size:
            ref[:, j] = np.where(run[:, j] > 0, ang[np.maximum(run[:, j] - 1, 0)], 0.0)
    return np.where(lk, np.abs(th - ref), 0.0)


def replay(
    plan: Plan,
    options: ReplayOptions | None = None,
    *,
    extra_worldbody: str = "",
    keep_model: bool = False,
    on_progress: Callable[[float, float], None] | None = None,
) -> ReplayResult:
    """Run ``plan`` in MuJoCo and measure every step (see the module docstring);
    ``on_progress(done_s, total_s)`` in simulated seconds as the replay goes."""
    opt = options or ReplayOptions()
    phases = schedule(plan, opt)
    sc = plan.scenario
    rb = sc.robot
    if rb.is_tdr:
        raise CommandError(f"{rb.name} is a TDR; the replay needs an RTR")
    grav = np.asarray(opt.gravity_m_s2, dtype=float)
    ref = resimulate(
        plan,
        mu=0.0,
        gravity_m_s2=grav if np.any(grav) else None,
        link_mass_kg=rb.link_mass_kg if np.any(grav) else 0.0,
    ).statics
    with ReplayModel(
        rb,
        theta_rad=sc.start.theta_rad,
        locked=sc.start.locked,
        timestep_s=opt.timestep_s,
        gravity_m_s2=grav,
        extra_worldbody=extra_worldbody,
    ) as model:
        tr = model.run(phases, record_every=opt.record_every, on_progress=on_progress)
    drift = lock_drift_rad(tr)
    steps = tuple(_step_figures(plan, tr, ref, opt, i, drift) for i in range(len(plan.steps)))
    return ReplayResult(plan, tr, steps, ref, opt)


def _step_figures(
    plan: Plan,
    tr: Trajectory,
    ref: dict[str, Any],
    opt: ReplayOptions,
    i: int,
    drift: FloatArray,
) -> dict[str, Any]:
    step = plan.steps[i]
    sc = plan.scenario
    phases = tr.phases
    pidx = [k for k, p in enumerate(phases) if p.step == i + 1 and p.kind != "hold"]
    s0, s1 = int(tr.phase_start[pidx[0]]), int(tr.phase_start[pidx[-1] + 1])
    sl = slice(s0, s1)
    t = tr.time_s
    th = tr.theta_rad
    end = th[s1 - 1]
    rec = ref["steps"][i] if "steps" in ref else None
    statics_deg = np.asarray(rec["theta_deg"]) if rec else step.after.theta_deg
    dev = np.degrees(end) - statics_deg
    tol = math.radians(opt.settle_tol_deg)
    bend = [k for k in pidx if phases[k].kind == "bend"]
    t_bend0 = t[int(tr.phase_start[bend[0]])] if bend else t[s1 - 1]
    snaps: list[dict[str, Any]] = []
    for k in pidx:
        for j in phases[k].unlock:
            a = int(tr.phase_start[k])
            b = int(tr.phase_start[bend[0]]) if bend else s1
            b = max(b, a + 1)
            # rest: the statics' posture after the unlocks (with gravity when given); the
            # ideal snap angle when the statics are not available
            rest = (
                math.radians(rec["theta_after_unlock_deg"][j])
                if rec
                else float(step.snapped.theta_rad[j])
            )
            th0 = float(th[a, j])
            amp = rest - th0
            seg = th[a:b, j]
            sign = 1.0 if amp >= 0 else -1.0
            over = max(0.0, float(np.max((seg - rest) * sign)))
            away = np.flatnonzero(np.abs(seg - rest) > tol)
            if away.size == 0:
                settle: float | None = 0.0
            elif away[-1] == seg.size - 1:
                settle = None  # still moving when the drive starts
            else:
                settle = float(t[a + away[-1] + 1] - t[a])
            snaps.append(
                {
                    "joint": j + 1,
                    "from_deg": math.degrees(th0),
                    "rest_deg": math.degrees(rest),
                    "snap_deg": math.degrees(amp),
                    "peak_speed_deg_s": math.degrees(float(np.abs(tr.omega_rad_s[a:b, j]).max())),
                    "overshoot_deg": math.degrees(over),
                    "overshoot_ratio": over / abs(amp) if abs(amp) > 1e-9 else 0.0,
                    "settling_time_s": settle,
                }
            )
    # settling after the drive profile: all joints within tol of the step's end posture
    if bend:
        p = phases[bend[0]]
        a = int(tr.phase_start[bend[0]])
        t_prof_end = t[a] + p.profile_s
        after = np.flatnonzero(t[sl] >= t_prof_end - 1e-12) + s0
        if after.size:
            far = np.flatnonzero(np.abs(th[after] - end).max(axis=1) > tol)
            drive_settle = 0.0 if far.size == 0 else float(t[after[far[-1]]] - t_prof_end)
        else:
            drive_settle = 0.0
    else:
        drive_settle = 0.0
    idx = _dense_indices(sc.model, th[sl], sc.planner.sample_spacing) + s0
    clear = sc.model.min_clearance(th[idx])
    w = int(np.argmin(clear)) if clear.size else 0
    dyn_min = float(clear[w]) if clear.size else math.inf
    qs_min = float(step.check.min_clearance_m)
    out: dict[str, Any] = {
        "step": i + 1,
        "unlock": [j + 1 for j in step.unlock],
        "duration_s": float(t[s1 - 1] - t[s0]),
        "theta_deg": [float(v) for v in np.degrees(end)],
        "statics_theta_deg": [float(v) for v in statics_deg],
        "max_deviation_deg": float(np.abs(dev).max()),
        "snaps": snaps,
        "peak_speed_deg_s": max((s["peak_speed_deg_s"] for s in snaps), default=0.0),
        "overshoot_deg": max((s["overshoot_deg"] for s in snaps), default=0.0),
        "snap_settling_time_s": _max_or_none([s["settling_time_s"] for s in snaps]),
        "drive_settling_time_s": drive_settle,
        "bend_start_s": float(t_bend0 - t[s0]),
        "max_tension_n": {
            k: float(v) for k, v in zip(TENDON_NAMES, tr.tension_n[sl].max(axis=0), strict=True)
        },
        "lock_drift_deg": math.degrees(float(drift[sl].max())) if s1 > s0 else 0.0,
        "min_clearance_m": dyn_min,
        "quasi_static_min_clearance_m": qs_min,
        "clearance_samples": int(idx.size),
        "clearance_spacing_m": sc.planner.sample_spacing,
        "dynamic_collision": bool(dyn_min <= 0.0 and step.check.clear),
    }
    if out["dynamic_collision"]:
        c = sc.model.contact(th[idx[w]])
        out["collision"] = {
            "time_s": float(t[idx[w]] - t[s0]),
            "theta_deg": [float(v) for v in np.degrees(th[idx[w]])],
            "link": c.link if c else None,
            "obstacle": c.obstacle_name if c else None,
        }
    return out


def _max_or_none(values: list[float | None]) -> float | None:
    if any(v is None for v in values):
        return None
    return max((v for v in values if v is not None), default=0.0)


def simulate_theta_at(tr: Trajectory, times_s: ArrayLike) -> FloatArray:
    """Joint angles (T, n) at the given times, linearly interpolated (for video frames)."""
    ts = np.asarray(times_s, dtype=float)
    return np.stack(
        [np.interp(ts, tr.time_s, tr.theta_rad[:, j]) for j in range(tr.theta_rad.shape[1])],
        axis=1,
    )
