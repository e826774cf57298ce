"""Statics solves per second: compiled Newton vs scipy.optimize.root, side by side.

Spatial robots (alternating x/y) with 7 and 20 joints, μ = 0.085, one joint locked,
tensions on t1 and t3 and a world-fixed tip force that changes from case to case (so
no case is a warm restart of the previous one). Every solve starts from the lock
angles (free joints straight).

* ``solve()``: the checked public call (validation, result object, stiffness
  eigenvalues);
* ``PreparedSolve``: the compiled kernel set up once, one call per case;
* ``solve_batch``: all cases in one compiled loop (cold starts, and warm starts);
* baseline: ``scipy.optimize.root(method="hybr")`` with its finite-difference Jacobian
  on :func:`rtrkit.statics.equilibrium_residual` (vectorised numpy) over the free joints.

Figures are per core: the kernel is serial (no numba threads, no BLAS in the loop).
Run: ``python benchmarks/bench_statics.py``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.optimize import root

from rtrkit import Robot, statics


def _robot(n: int) -> Robot:
    base = Robot.load("paper-prototype")
    return base.with_changes(
        name=f"spatial-{n}",
        joints={**base.joints.model_dump(), "axes": "alternate", "count": n},
    )


def _cases(n_cases: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    forces = np.zeros((n_cases, 3))
    forces[:, 0] = rng.uniform(-0.01, 0.01, n_cases)
    forces[:, 1] = rng.uniform(-0.03, 0.0, n_cases)
    forces[:, 2] = rng.uniform(-0.01, 0.01, n_cases)
    return forces


#: interleaved rounds of the solve() / PreparedSolve comparison
ROUNDS = 7


def _per_second(fn: Any, count: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    fn()
    dt = time.perf_counter() - t0
    return count / dt, dt / count * 1e6


def bench_one(n: int, *, n_fast: int, n_api: int, n_scipy: int) -> dict[str, Any]:
    robot = _robot(n)
    locked = np.zeros(n, dtype=bool)
    locked[2] = True
    theta_lock = np.zeros(n)
    theta_lock[2] = np.radians(10.0)
    tension = np.array([0.4, 0.0, 0.25, 0.0])
    sign = np.array([1.0, 1.0, -1.0, 1.0])
    forces = _cases(max(n_fast, n_api, n_scipy))
    common = dict(tension_n=tension, motion_sign=sign, force_frame="world")

    fast = statics.PreparedSolve(robot, locked, theta_lock, **common)
    fast(tip_force_n=forces[0])  # compile / load the cache outside the timing
    statics.solve(robot, locked, theta_lock, tip_force_n=forces[0], **common)  # the same
    statics.solve_batch(robot, locked, theta_lock, tip_force_n=forces[:2], **common)

    out_fast = np.empty((n_fast, n))

    def run_fast() -> None:
        for i in range(n_fast):
            theta, _, _, ok = fast(tip_force_n=forces[i])
            if not ok:
                raise RuntimeError(f"case {i} did not converge")
            out_fast[i] = theta

    fast_rate, fast_us = _per_second(run_fast, n_fast)

    def run_api() -> None:
        for i in range(n_api):
            statics.solve(robot, locked, theta_lock, tip_force_n=forces[i], **common)

    api_rate, api_us = _per_second(run_api, n_api)

    batch_box: dict[str, Any] = {}

    def run_batch(warm: bool) -> None:
        batch_box["r"] = statics.solve_batch(
            robot, locked, theta_lock, tip_force_n=forces[:n_fast], warm_start=warm, **common
        )

    batch_rate, batch_us = _per_second(lambda: run_batch(False), n_fast)
    assert batch_box["r"].converged.all()
    order = np.argsort(forces[:n_fast, 1])  # a smooth sweep for continuation
    sweep = forces[:n_fast][order]

    def run_sweep() -> None:
        batch_box["s"] = statics.solve_batch(
            robot, locked, theta_lock, tip_force_n=sweep, warm_start=True, **common
        )

    warm_rate, warm_us = _per_second(run_sweep, n_fast)

    # the checked API's overhead over PreparedSolve: interleaved rounds, median of the ratio
    # of their times per solve in the same round (the machine's load changes between rounds),
    # in wall time and in this process's CPU time (time.process_time: less sensitive to the
    # other jobs on a shared machine); PreparedSolve's CPU time per solve from the same rounds
    overhead, overhead_cpu, prepared_cpu_us = [], [], []
    for _ in range(ROUNDS):
        t0, c0 = time.perf_counter(), time.process_time()
        for i in range(n_api):
            fast(tip_force_n=forces[i])
        t_fast, c_fast = time.perf_counter() - t0, time.process_time() - c0
        t0, c0 = time.perf_counter(), time.process_time()
        for i in range(n_api):
            statics.solve(robot, locked, theta_lock, tip_force_n=forces[i], **common)
        overhead.append((time.perf_counter() - t0) / t_fast)
        overhead_cpu.append((time.process_time() - c0) / c_fast)
        prepared_cpu_us.append(c_fast / n_api * 1e6)

    free = ~locked
    out_scipy = np.empty((n_scipy, n))

    def run_scipy() -> None:
        for i in range(n_scipy):
            f = forces[i]

            def fun(x: np.ndarray, f: np.ndarray = f) -> np.ndarray:
                th = theta_lock.copy()
                th[free] = x
                return statics.equilibrium_residual(
                    robot, th, tension, motion_sign=sign, tip_force_n=f, force_frame="world"
                )[free]

            sol = root(fun, theta_lock[free], method="hybr", tol=1e-12)
            th = theta_lock.copy()
            th[free] = sol.x
            out_scipy[i] = th

    scipy_rate, scipy_us = _per_second(run_scipy, n_scipy)
    agree_deg = float(np.degrees(np.abs(out_fast[:n_scipy] - out_scipy).max()))
    return {
        "n_joints": n,
        "prepared_per_s": fast_rate,
        "prepared_us": fast_us,
        "solve_api_per_s": api_rate,
        "solve_api_us": api_us,
        "batch_cold_per_s": batch_rate,
        "batch_cold_us": batch_us,
        "batch_warm_sweep_per_s": warm_rate,
        "batch_warm_sweep_us": warm_us,
        "scipy_hybr_per_s": scipy_rate,
        "scipy_hybr_us": scipy_us,
        "ratio_prepared_vs_scipy": fast_rate / scipy_rate,
        "ratio_batch_vs_scipy": batch_rate / scipy_rate,
        "ratio_api_vs_scipy": api_rate / scipy_rate,
        "api_over_prepared_median": float(np.median(overhead)),
        "api_over_prepared_rounds": overhead,
        "api_over_prepared_cpu_median": float(np.median(overhead_cpu)),
        "prepared_cpu_us_median": float(np.median(prepared_cpu_us)),
        "prepared_cpu_per_s_median": 1e6 / float(np.median(prepared_cpu_us)),
        "max_disagreement_vs_scipy_deg": agree_deg,
        "compiled": statics.has_compiled_kernel(),
    }


def main() -> dict[str, Any]:
    rows = [
        bench_one(7, n_fast=20000, n_api=1000, n_scipy=200),
        bench_one(20, n_fast=5000, n_api=500, n_scipy=50),
    ]
    head = f"{'joints':>6} {'method':<28} {'solves/s':>12} {'µs/solve':>10} {'× scipy':>9}"
    print("statics: spatial, μ = 0.085, world-fixed tip force, one joint locked (one core)")
    print(head)
    print("-" * len(head))
    for r in rows:
        for label, key in (
            ("PreparedSolve (compiled)", "prepared"),
            ("solve_batch, cold starts", "batch_cold"),
            ("solve_batch, warm sweep", "batch_warm_sweep"),
            ("solve() (checked API)", "solve_api"),
            ("scipy root hybr + FD Jac", "scipy_hybr"),
        ):
            rate = r[f"{key}_per_s"]
            print(
                f"{r['n_joints']:>6} {label:<28} {rate:>12,.0f} {r[f'{key}_us']:>10.1f} "
                f"{rate / r['scipy_hybr_per_s']:>9.1f}"
            )
        print(f"{'':>6} max |θ_fast − θ_scipy| = {r['max_disagreement_vs_scipy_deg']:.2e}°")
        print(
            f"{'':>6} solve() / PreparedSolve time per solve: median "
            f"{r['api_over_prepared_median']:.2f}x wall, "
            f"{r['api_over_prepared_cpu_median']:.2f}x CPU time over {ROUNDS} interleaved "
            f"rounds (wall: {', '.join(f'{v:.2f}' for v in r['api_over_prepared_rounds'])}; "
            "target <= 3x)"
        )
        print(
            f"{'':>6} PreparedSolve CPU time per solve in those rounds: median "
            f"{r['prepared_cpu_us_median']:.2f} µs ({r['prepared_cpu_per_s_median']:,.0f} /s"
            + ("; target >= 100,000 /s)" if r["n_joints"] == 7 else ")")
        )
    summary = [
        f"{r['n_joints']} joints: {r['prepared_per_s']:,.0f} solves/s prepared "
        f"({r['ratio_prepared_vs_scipy']:.0f}× scipy), batch {r['batch_cold_per_s']:,.0f}/s "
        f"({r['ratio_batch_vs_scipy']:.0f}×), solve() {r['solve_api_per_s']:,.0f}/s "
        f"({r['api_over_prepared_median']:.2f}x PreparedSolve's time; CPU "
        f"{r['prepared_cpu_per_s_median']:,.0f} /s prepared)"
        for r in rows
    ]
    return {"rows": rows, "summary": summary}


if __name__ == "__main__":
    main()
