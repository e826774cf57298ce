"""Robust routed statics benchmark (issue 15, high tensions): convergence rate and time.

A seeded sweep of ``cases`` tension vectors, uniform in 0–4 N on every tendon, from
straight, on tdr2-planar and tdr3-spatial at μ = 0 and 0.085, solved in the same process
by :func:`rtrkit.model.routed_statics.solve_routed` with ``globalise=False`` (Newton
alone, the solver before the globalisation) and by the default (Newton, then the bounded
minimiser of the frictionless potential and a continuation in μ where Newton fails).
Reports both convergence rates, the methods used, and the times of both sweeps (the
default spends more time exactly on the cases Newton alone fails). Run:
``python benchmarks/run.py routed_robust``. Not run by the tests.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from typing import Any

import numpy as np

from rtrkit.model.errors import ConvergenceError
from rtrkit.model.robot import Robot
from rtrkit.model.routed_statics import solve_routed
from rtrkit.model.routing import Routing


def _sweep(
    rb: Robot, tensions: np.ndarray, mu: float, globalise: bool
) -> tuple[int, float, Counter[str]]:
    ok, methods = 0, Counter[str]()
    t0 = time.perf_counter()
    for t in tensions:
        try:
            res = solve_routed(rb, tension_n=t, mu=mu, globalise=globalise)
        except ConvergenceError:
            methods["not converged"] += 1
            continue
        ok += 1
        methods[res.method] += 1
    return ok, time.perf_counter() - t0, methods


def main(cases: int = 100) -> dict[str, Any]:
    out: dict[str, Any] = {"cases": cases, "summary": []}
    for name in ("tdr2-planar", "tdr3-spatial"):
        rb = Robot.load(name)
        m = Routing.from_robot(rb).n_tendons
        for mu in (0.0, 0.085):
            tensions = np.random.default_rng(15).uniform(0.0, 4.0, (cases, m))
            ok0, t_newton, _ = _sweep(rb, tensions, mu, globalise=False)
            ok1, t_robust, methods = _sweep(rb, tensions, mu, globalise=True)
            key = f"{name} mu={mu}"
            out[key] = {
                "newton_only_converged": ok0,
                "robust_converged": ok1,
                "newton_only_s": t_newton,
                "robust_s": t_robust,
                "methods": dict(methods),
            }
            out["summary"].append(
                f"{key}: converged {ok0}/{cases} Newton alone -> {ok1}/{cases} robust; "
                f"sweep {t_newton:.2f} s -> {t_robust:.2f} s"
            )
    print(json.dumps(out, indent=2), flush=True)
    return out


if __name__ == "__main__":
    main()
