"""Coupling benchmark (issue 15): a 50-point sweep of a distal tendon's tension.

The routed statics (:func:`rtrkit.model.routed_statics.solve_routed`: damped Newton with
the analytic Jacobian, each point warm-started from the previous one) against, in the same
process: (a) the same solver started cold (from the lock angles) at every point, and (b)
scipy's MINPACK ``hybr`` (``scipy.optimize.root``, finite-difference Jacobian) on the same
residual, warm-started. The three sweeps' angles are compared (they must agree to 1e-9
rad), then timed in ``repeat`` interleaved rounds (ratios: medians of the per-round
ratios). Also the whole ``coupling_report`` (TDR, two
RTRs, decoupling) of the default CLI call. Robots: tdr2-planar (s2.t1, 0..1 N) and
tdr3-spatial (s3.t1, 0..0.8 N). Run: ``python benchmarks/run.py coupling``. Not run by
the tests.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.optimize import root

from rtrkit.analysis.coupling import coupling_report, tension_sweep
from rtrkit.model.robot import Robot
from rtrkit.model.routed_statics import RoutedProblem
from rtrkit.model.routing import Routing


def _scipy_sweep(prob: RoutedProblem, tendon: int, values: np.ndarray) -> np.ndarray:
    out = np.zeros((values.size, prob.robot.n_joints))
    x = np.zeros(prob.robot.n_joints)
    for i, t in enumerate(values):
        tn = prob.tension_n.copy()
        tn[tendon] = t
        sol = root(lambda th, tn=tn: prob.evaluate(th, tn)[0], x, method="hybr", tol=1e-13)
        err = float(np.abs(prob.evaluate(sol.x, tn)[0]).max())
        if err > 1e-12:  # MINPACK may stop at its xtol with a tiny residual: that counts
            raise RuntimeError(f"scipy root failed at T = {t}: {sol.message} ({err:.3g} N·m)")
        x = sol.x
        out[i] = x
    return out


def _interleaved(fns: dict[str, Callable[[], Any]], rounds: int) -> dict[str, list[float]]:
    """Each function once per round, in turn, ``rounds`` times: times (s) per function."""
    out: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            out[k].append(time.perf_counter() - t0)
    return out


def main(points: int = 50, repeat: int = 9) -> dict[str, Any]:
    out: dict[str, Any] = {"points": points, "repeat": repeat, "summary": []}
    for name, tendon, t_max in (("tdr2-planar", "s2.t1", 1.0), ("tdr3-spatial", "s3.t1", 0.8)):
        rb = Robot.load(name)
        rt = Routing.from_robot(rb)
        m = rt.index(tendon)
        prob = RoutedProblem.build(rb, rt, mu=0.085, tol=1e-12)
        values = np.linspace(0.0, t_max, points)
        warm_sweep = tension_sweep(prob, m, values)
        cold_sweep = tension_sweep(prob, m, values, warm=False)
        warm, cold = warm_sweep.theta_rad, cold_sweep.theta_rad
        ref = _scipy_sweep(prob, m, values)
        agree = float(max(np.abs(warm - cold).max(), np.abs(warm - ref).max()))
        if agree > 1e-9:
            raise RuntimeError(f"{name}: the sweeps disagree by {agree:.3g} rad")
        times = _interleaved(
            {
                "warm": lambda p=prob, m=m, v=values: tension_sweep(p, m, v),
                "cold": lambda p=prob, m=m, v=values: tension_sweep(p, m, v, warm=False),
                "scipy": lambda p=prob, m=m, v=values: _scipy_sweep(p, m, v),
            },
            repeat,
        )
        w = np.array(times["warm"])
        t_warm = float(np.median(w))
        cold_ratio = float(np.median(np.array(times["cold"]) / w))
        scipy_ratio = float(np.median(np.array(times["scipy"]) / w))
        t0 = time.perf_counter()
        coupling_report(rb, tendon)
        t_report = time.perf_counter() - t0
        row = {
            "tendon": tendon,
            "sweep_warm_s": t_warm,
            "sweep_cold_s": float(np.median(times["cold"])),
            "sweep_scipy_hybr_fd_s": float(np.median(times["scipy"])),
            "cold_over_warm": cold_ratio,
            "scipy_over_warm": scipy_ratio,
            "per_point_warm_ms": 1e3 * t_warm / points,
            "sweeps_agree_rad": agree,
            "newton_iterations_warm": int(warm_sweep.iterations.sum()),
            "newton_iterations_cold": int(cold_sweep.iterations.sum()),
            "coupling_report_21_steps_s": t_report,
        }
        out[name] = row
        out["summary"].append(
            f"{name}: {points}-point sweep {t_warm * 1e3:.1f} ms warm (median); cold "
            f"x{cold_ratio:.2f}, scipy hybr (FD Jacobian) x{scipy_ratio:.2f} (medians of "
            f"{repeat} interleaved rounds); Newton iterations "
            f"{row['newton_iterations_warm']} warm / {row['newton_iterations_cold']} cold; "
            f"report {t_report:.2f} s"
        )
    print(json.dumps(out, indent=2), flush=True)
    return out


if __name__ == "__main__":
    main()
