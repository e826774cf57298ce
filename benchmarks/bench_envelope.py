"""Envelope benchmark: does the energy envelope of an unlock bound the MuJoCo replay's swing?

For every unlock, :func:`rtrkit.planning.envelope.snap_envelope` gives each free joint an
interval ``[lo, hi]`` around its rest angle (docs/model.md#dynamic-envelope). MuJoCo
(:class:`rtrkit.export.sim.ReplayModel`, every time step recorded) runs the same unlock,
and per free joint this reports

* **use** = the largest of ``(θ − rest) / (hi − rest)`` and ``(rest − θ) / (rest − lo)``
  over the unlock phase: the fraction of the envelope the replay reached on either side
  (≤ 1: the replay stays inside; the start angle itself gives about 1 on its side);
* **swing ratio** = ``max |θ − rest|`` in the replay over the envelope's ``swing_bound``;
* **overshoot ratio** = the replay's excursion past rest (away from the start) over the
  envelope's ``overshoot_bound``.

Sources: every step of the six built-ins' plans, planned with the envelope off (the
quasi-static plans, which include the snaps that hit obstacles) and on, replayed with
:func:`rtrkit.sim.replay.replay`; and random unlocks on planar-7 and spatial-7 (seeded):
a random locked posture, random held tensions, a random set of 1–4 joints unlocked one by
one in random order with random gaps (0–0.3 s), then 1 s of hold. And random *relaxed*
unlocks (docs/model.md, "Relaxing before an unlock"): the same, but first every tendon of a
random group that holds tension is paid out ``RELAX_SLACK_M`` past where it is and held
there (position controlled, a one-sided length limit) through the unlocks; the envelope is
that of the relaxed tensions (those tendons at 0 N). A swing that lengthens the relaxed
tendon's path by more than the slack meets the limit, which the envelope ignores: it can
only stop the motion.

A random run that leaves its envelope at the replay's default time step (2e-4 s) is run
again at 5e-5 s and 1e-5 s (:data:`REFINE_TIMESTEPS_S`): at the default step the explicit
integrator goes unstable for some light four-joint chains (peak speeds of 1e5 °/s, energy
created by the integrator), and those runs count at the finest step.

Also: planning time of every built-in with the envelope on and off, in the same process,
interleaved after a warm-up (least of two), and the plans' pack times.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

N_RANDOM_PER_ROBOT = 120
SEED = 20261222
#: random *relaxed* unlocks per robot (a separate seeded stream: the plain ones unchanged)
N_RELAXED_PER_ROBOT = 40
HOLD_S = 1.0


def usage(env: Any, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(use, swing ratio, overshoot ratio) per free joint of ``env`` for a recorded series
    ``theta`` (M, J) of those joints (see the module docstring)."""
    rest, lo, hi = env.rest_rad, env.lo_rad, env.hi_rad
    tiny = 1e-12
    up = (theta - rest) / np.maximum(hi - rest, tiny)
    dn = (rest - theta) / np.maximum(rest - lo, tiny)
    use = np.maximum(up, dn).max(axis=0)
    swing = np.abs(theta - rest).max(axis=0) / np.maximum(env.swing_bound_rad, tiny)
    side = np.where(env.start_rad <= rest, 1.0, -1.0)
    over = np.maximum(((theta - rest) * side).max(axis=0), 0.0)
    over_ratio = over / np.maximum(env.overshoot_bound_rad, tiny)
    return use, swing, over_ratio


def random_unlock(rng: np.random.Generator, robot: Any) -> dict[str, Any]:
    """One random unlock on ``robot`` (see the module docstring)."""
    n = robot.n_joints
    lim = robot.limit_rad
    theta0 = rng.uniform(-0.8, 0.8, n) * lim
    tension = np.zeros(4)
    for g, pair in ((0, (0, 1)), (1, (2, 3))):
        if robot.groups[g].size == 0:
            continue
        kind = rng.integers(3)  # one pulling tendon, both, or none
        if kind == 0:
            tension[pair[rng.integers(2)]] = rng.uniform(0.0, 1.2)
        elif kind == 1:
            tension[list(pair)] = rng.uniform(0.0, 0.8, 2)
    k = int(rng.integers(1, 5))
    order = [int(j) for j in rng.permutation(n)[:k]]
    gaps = rng.uniform(0.0, 0.3, k).tolist()
    return {"theta0": theta0, "tension": tension, "order": order, "gaps": gaps}


def random_relaxed_unlock(rng: np.random.Generator, robot: Any) -> dict[str, Any]:
    """A random unlock (:func:`random_unlock`) after relaxing a random group that holds
    tension (see the module docstring); a group with none gets a random pull first."""
    from rtrkit.model.tendons import displacements
    from rtrkit.pack.program import RELAX_SLACK_M

    spec = random_unlock(rng, robot)
    groups = [g for g in (0, 1) if robot.groups[g].size]
    g = groups[int(rng.integers(len(groups)))]
    pair = (0, 1) if g == 0 else (2, 3)
    t = spec["tension"]
    if not np.any(t[list(pair)] > 0):
        t[pair[int(rng.integers(2))]] = rng.uniform(0.2, 1.2)
    relax = [k for k in pair if t[k] > 0]
    to_m = np.asarray(displacements(robot, spec["theta0"]), dtype=float)
    to_m[relax] -= RELAX_SLACK_M
    spec["relax"] = relax
    spec["relax_to_m"] = to_m
    return spec


#: Finer MuJoCo time steps (s) a run is repeated at when it leaves its envelope at the
#: default one: the replay's explicit integrator is unstable for some light, fast chains at
#: 2e-4 s (the stable-step estimate of ``ReplayModel`` counts the springs and the damping,
#: not the tendons' geometric stiffness); a run counts at the finest step, and the two fine
#: steps must agree.
REFINE_TIMESTEPS_S = (5e-5, 1e-5)


def _run_once(robot: Any, spec: dict[str, Any], timestep_s: float) -> dict[str, Any]:
    from rtrkit.export.sim import DEFAULT_TIMESTEP_S, Phase, ReplayModel
    from rtrkit.planning.envelope import snap_envelope

    t = spec["tension"]
    relax = spec.get("relax") or []
    hold: dict[str, Any] = {}
    if relax:  # the relaxed tendons held at their paid-out position, the envelope without them
        t_phase = t.copy()
        t_phase[relax] = np.nan
        hold = {"displacement_from_m": spec["relax_to_m"], "displacement_to_m": spec["relax_to_m"]}
        t_env = t.copy()
        t_env[relax] = 0.0
    else:
        t_phase = t_env = t
    phases = [Phase(0.02, t_phase, kind="wait", **hold)]
    for j, gap in zip(spec["order"], spec["gaps"], strict=True):
        phases.append(Phase(gap, t_phase, unlock=(j,), kind="unlocked", **hold))
    phases.append(Phase(HOLD_S, t_phase, kind="hold", **hold))
    with ReplayModel(
        robot,
        theta_rad=spec["theta0"],
        locked=np.ones(robot.n_joints),
        timestep_s=timestep_s or DEFAULT_TIMESTEP_S,
    ) as m:
        tr = m.run(phases)
    env = snap_envelope(robot, spec["theta0"], t_env, spec["order"])
    a = int(tr.phase_start[1])
    th = tr.theta_rad[a:][:, list(env.joints)]
    use, swing, over = usage(env, th)
    return {
        "use": use,
        "swing": swing,
        "over": over,
        "energy_j": env.released_energy_j,
        "at_stop": env.at_stop,
        "peak_speed_deg_s": math.degrees(float(np.abs(tr.omega_rad_s[a:]).max())),
        "timestep_s": timestep_s,
    }


def run_unlock(robot: Any, spec: dict[str, Any]) -> dict[str, Any]:
    """Run one unlock in MuJoCo and compare it with its envelope; a run that leaves the
    envelope at the default time step is repeated at :data:`REFINE_TIMESTEPS_S`."""
    out = _run_once(robot, spec, 0.0)
    if out["use"].max() <= 1.0:
        return out
    fine = [_run_once(robot, spec, dt) for dt in REFINE_TIMESTEPS_S]
    res = fine[-1]
    res["default_step"] = out
    res["refine_agree"] = bool(np.allclose(fine[0]["use"], fine[1]["use"], atol=0.01))
    return res


def builtin_rows(envelope_on: bool) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Plan every built-in (envelope on or off), replay it, compare every step's unlock.
    (The planning times here are of one pass; :func:`planning_times` is the comparison.)"""
    import rtrkit.planning.certify as certify
    from rtrkit.planning.envelope import snap_envelope
    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import SCENARIOS
    from rtrkit.sim.replay import replay

    rows: list[dict[str, Any]] = []
    timing: dict[str, Any] = {}
    old = certify.DYNAMIC_ENVELOPE
    certify.DYNAMIC_ENVELOPE = envelope_on
    try:
        for name in SCENARIOS:
            t0 = time.perf_counter()
            p = plan(name, statics=False)
            timing[name] = {
                "plan_s": time.perf_counter() - t0,
                "pack_s": p.total_time_s if p.feasible else math.nan,
                "steps": len(p.steps),
            }
            if not p.feasible:
                continue
            r = replay(p)
            tr = r.trajectory
            rb = p.scenario.robot
            for i, s in enumerate(p.steps):
                env = snap_envelope(rb, s.before.theta_rad, s.unlock_state.tension_n, s.unlock)
                ph = [k for k, q in enumerate(tr.phases) if q.step == i + 1]
                unl = [k for k in ph if tr.phases[k].unlock]
                bend = [k for k in ph if tr.phases[k].kind == "bend"]
                a = int(tr.phase_start[unl[0]])
                b = int(tr.phase_start[bend[0]] if bend else tr.phase_start[ph[-1] + 1])
                use, swing, over = usage(env, tr.theta_rad[a:b][:, list(env.joints)])
                rows.append(
                    {
                        "scenario": name,
                        "step": i + 1,
                        "unlock": [j + 1 for j in s.unlock],
                        "use": use,
                        "swing": swing,
                        "over": over,
                        "energy_j": env.released_energy_j,
                        "replay_clearance_m": r.steps[i]["min_clearance_m"],
                        "envelope_clear": s.check.dynamic_clear,
                    }
                )
    finally:
        certify.DYNAMIC_ENVELOPE = old
    return rows, timing


def planning_times(repeat: int = 2) -> dict[str, dict[str, float]]:
    """Planning time of every built-in with the envelope off and on, interleaved (off, on,
    off, on ...) after a warm-up plan, the least of ``repeat`` each."""
    import rtrkit.planning.certify as certify
    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import SCENARIOS

    plan("narrow-gap", statics=False)  # warm-up: imports, kernels
    out: dict[str, dict[str, float]] = {}
    old = certify.DYNAMIC_ENVELOPE
    try:
        for name in SCENARIOS:
            best = {"off": math.inf, "on": math.inf}
            for _ in range(repeat):
                for key, on in (("off", False), ("on", True)):
                    certify.DYNAMIC_ENVELOPE = on
                    t0 = time.perf_counter()
                    plan(name, statics=False)
                    best[key] = min(best[key], time.perf_counter() - t0)
            out[name] = best
    finally:
        certify.DYNAMIC_ENVELOPE = old
    return out


def _dist(values: np.ndarray) -> str:
    q = np.percentile(values, [50, 90, 99])
    return (
        f"worst {values.max():.4f}  p50 {q[0]:.3f}  p90 {q[1]:.3f}  p99 {q[2]:.3f}  "
        f"(n = {values.size})"
    )


def main() -> dict[str, Any]:
    from rtrkit.model.robot import load_robot

    rng = np.random.default_rng(SEED)
    rand: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for name in ("planar-7", "spatial-7"):
        robot = load_robot(name)
        for _ in range(N_RANDOM_PER_ROBOT):
            row = run_unlock(robot, random_unlock(rng, robot))
            row["robot"] = name
            rand.append(row)
    rng_r = np.random.default_rng(SEED + 1)
    relaxed: list[dict[str, Any]] = []
    for name in ("planar-7", "spatial-7"):
        robot = load_robot(name)
        for _ in range(N_RELAXED_PER_ROBOT):
            row = run_unlock(robot, random_relaxed_unlock(rng_r, robot))
            row["robot"] = name
            relaxed.append(row)
    t_rand = time.perf_counter() - t0
    refined = [r for r in rand + relaxed if "default_step" in r]
    rows_off, timing_off = builtin_rows(False)
    rows_on, timing_on = builtin_rows(True)
    blt = rows_off + rows_on

    def cat(rows: list[dict[str, Any]], key: str) -> np.ndarray:
        return np.concatenate([r[key] for r in rows]) if rows else np.zeros(0)

    print(
        f"random unlocks: {len(rand)} ({N_RANDOM_PER_ROBOT} each on planar-7, spatial-7), "
        f"{sum(r['use'].size for r in rand)} joints, {t_rand:.1f} s"
    )
    for key, what in (("use", "envelope use"), ("swing", "swing ratio"), ("over", "overshoot")):
        print(f"  {what:13s} {_dist(cat(rand, key))}")
    if refined:
        peaks = ", ".join(f"{r['default_step']['peak_speed_deg_s']:.3g}" for r in refined)
        print(
            f"  {len(refined)} runs left the envelope at the default time step (peak speeds "
            f"{peaks} °/s: "
            f"the integrator went unstable); repeated at {REFINE_TIMESTEPS_S} s, where their "
            f"worst use is {max(r['use'].max() for r in refined):.4f} (the two fine steps "
            f"agree: {all(r['refine_agree'] for r in refined)})"
        )
    print(
        f"random relaxed unlocks: {len(relaxed)} ({N_RELAXED_PER_ROBOT} each), "
        f"{sum(r['use'].size for r in relaxed)} joints"
    )
    for key, what in (("use", "envelope use"), ("swing", "swing ratio"), ("over", "overshoot")):
        print(f"  {what:13s} {_dist(cat(relaxed, key))}")
    at_stop = np.concatenate([r["at_stop"] for r in rand])
    print(
        f"  joints whose envelope reaches a stop: {int(at_stop.sum())}; worst use among them "
        f"{cat(rand, 'use')[at_stop].max() if at_stop.any() else math.nan:.4f}"
    )
    print(
        f"built-in steps: {len(blt)} (plans with the envelope off and on), "
        f"{sum(r['use'].size for r in blt)} joints"
    )
    for key, what in (("use", "envelope use"), ("swing", "swing ratio"), ("over", "overshoot")):
        print(f"  {what:13s} {_dist(cat(blt, key))}")
    print("steps below the margin in the replay (quasi-static plans) and the envelope's verdict:")
    for r in rows_off:
        if r["replay_clearance_m"] < 0.25e-3:
            print(
                f"  {r['scenario']} step {r['step']} unlock {r['unlock']}: replay "
                f"{r['replay_clearance_m'] * 1e3:+.2f} mm, worst use {r['use'].max():.3f}"
            )
    print(
        f"{'scenario':22s} {'plan s off':>10s} {'plan s on':>10s} {'ratio':>6s} "
        f"{'pack s off':>10s} {'pack s on':>10s} {'least replay clearance on (mm)':>31s}"
    )
    least_on = {}
    for r in rows_on:
        least_on[r["scenario"]] = min(
            least_on.get(r["scenario"], math.inf), r["replay_clearance_m"]
        )
    times = planning_times()
    for name, off in timing_off.items():
        on = timing_on[name]
        tt = times[name]
        print(
            f"{name:22s} {tt['off']:10.2f} {tt['on']:10.2f} "
            f"{tt['on'] / tt['off']:6.2f} {off['pack_s']:10.3f} {on['pack_s']:10.3f} "
            f"{least_on.get(name, math.nan) * 1e3:31.2f}"
        )
    worst = float(max(cat(rand, "use").max(), cat(relaxed, "use").max(), cat(blt, "use").max()))
    return {
        "worst_use": worst,
        "random": {k: cat(rand, k) for k in ("use", "swing", "over")},
        "relaxed": {k: cat(relaxed, k) for k in ("use", "swing", "over")},
        "builtin": {k: cat(blt, k) for k in ("use", "swing", "over")},
        "timing_off": timing_off,
        "timing_on": timing_on,
        "planning_times_s": times,
        "refined_runs": len(refined),
        "summary": [
            f"worst envelope use (replay / envelope) {worst:.4f} over {len(rand)} random "
            f"unlocks, {len(relaxed)} random relaxed unlocks and {len(blt)} built-in steps "
            "(must be <= 1)",
        ],
    }


if __name__ == "__main__":
    main()
