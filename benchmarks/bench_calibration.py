"""Calibration: a μ + k_free fit on the paper's six experiments, exact vs finite-difference
Jacobian, side by side; and the coverage study of the reported intervals.

Data: ``rtr measure-synth paper-prototype`` (the six conditions of the paper's Table III,
0.25 mm RMS tracker noise, 50 frames per experiment) at μ = 0.1, k_free = 0.011 N·m/rad;
the nominal robot (μ = 0.085, k_free = 0.01) is the start. Timed, best of 3, each a fresh
fit (no warm statics cache between them):

* the fit trained on all six experiments, Jacobian by implicit differentiation of the
  statics (:mod:`rtrkit.model.sensitivity`; the default);
* the same fit with ``least_squares``' 2-point finite differences of the statics;
* the same two with the default training set (the two unloaded experiments);
* the reduction of the folder to postures (load, register, per-frame angle fits).

Coverage: 50 seeds at the same settings; how often the 95 % Jacobian interval (the
reported ``ci95``) and the frame-bootstrap interval (``--bootstrap 50``) contain the truth.
Target (issue 10): the fit < 5 s. Run: ``python benchmarks/bench_calibration.py``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rtrkit import Robot
from rtrkit.analysis.calibration import calibrate, estimate, load_measurements, synthesize

MU, K = 0.1, 0.011


def _best(fn: Any, repeat: int = 3) -> tuple[float, Any]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_fit(folder: Path) -> dict[str, Any]:
    t_est, est = _best(lambda: estimate(load_measurements(folder)))
    all_ids = [e.id for e in est.measurements.experiments]
    rows = {}
    for label, train in (("six experiments", all_ids), ("default (unloaded)", None)):
        for jac in ("analytic", "2-point"):
            t, res = _best(
                lambda train=train, jac=jac: calibrate(
                    est, ("mu", "k_free"), train=train, bootstrap=0, jacobian=jac
                )
            )
            rows[(label, jac)] = {
                "seconds": t,
                "nfev": res.nfev,
                "njev": res.njev,
                "mu": res.parameter("mu").value,
                "k_free": res.parameter("k_free").value,
                "mu_stderr": res.parameter("mu").stderr,
            }
    return {"estimate_s": t_est, "rows": rows}


def bench_uncertainty(folder: Path, resamples: int = 200) -> dict[str, Any]:
    """The default ``rtr calibrate`` (μ, default training set, 200 frame resamples): the fit
    alone, with the Gauss-Newton bootstrap (the default) and with a refit per resample,
    best of 3 each, side by side; and how far the two bootstrap intervals are apart."""
    est = estimate(load_measurements(folder))
    t_none, _ = _best(lambda: calibrate(est, ("mu",), bootstrap=0))
    t_lin, lin = _best(lambda: calibrate(est, ("mu",), bootstrap=resamples))
    t_ref, ref = _best(
        lambda: calibrate(est, ("mu",), bootstrap=resamples, bootstrap_method="refit"), repeat=1
    )
    a, b = lin.parameter("mu").ci95_bootstrap, ref.parameter("mu").ci95_bootstrap
    return {
        "resamples": resamples,
        "fit_only_s": t_none,
        "linear_s": t_lin,
        "refit_s": t_ref,
        "bootstrap_cost_ratio": (t_ref - t_none) / max(t_lin - t_none, 1e-9),
        "interval_gap_over_width": max(abs(a[0] - b[0]), abs(a[1] - b[1])) / (b[1] - b[0]),
    }


def coverage(seeds: int = 50, frames: int = 50, bootstrap: int = 50) -> dict[str, Any]:
    robot = Robot.load("paper-prototype")
    hits = {"mu": [0, 0], "k_free": [0, 0]}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(seeds):
            folder = Path(tmp) / f"s{seed}"
            synthesize(robot, folder, mu=MU, k_free=K, noise_mm=0.25, frames=frames, seed=seed)
            res = calibrate(
                estimate(load_measurements(folder)),
                ("mu", "k_free"),
                bootstrap=bootstrap,
                seed=seed,
            )
            for name, truth in (("mu", MU), ("k_free", K)):
                p = res.parameter(name)
                hits[name][0] += p.ci95_jacobian[0] <= truth <= p.ci95_jacobian[1]
                if p.ci95_bootstrap is not None:
                    hits[name][1] += p.ci95_bootstrap[0] <= truth <= p.ci95_bootstrap[1]
    return {
        "seeds": seeds,
        "frames": frames,
        "bootstrap": bootstrap,
        "jacobian_coverage": {k: v[0] / seeds for k, v in hits.items()},
        "bootstrap_coverage": {k: v[1] / seeds for k, v in hits.items()},
        "seconds": time.perf_counter() - t0,
    }


def main() -> dict[str, Any]:
    robot = Robot.load("paper-prototype")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "m"
        synthesize(robot, folder, mu=MU, k_free=K, noise_mm=0.25, frames=50, seed=1)
        fit = bench_fit(folder)
        unc = bench_uncertainty(folder)
    print("calibration: paper-prototype, six paper conditions, 0.25 mm noise, 50 frames (one core)")
    print(f"folder to postures (load, register, per-frame angles): {fit['estimate_s']:.3f} s")
    head = f"{'training set':<20} {'Jacobian':<10} {'seconds':>8} {'nfev':>5} {'njev':>5} {'mu':>9} {'k_free':>10}"
    print(head)
    print("-" * len(head))
    for (label, jac), r in fit["rows"].items():
        print(
            f"{label:<20} {jac:<10} {r['seconds']:>8.3f} {r['nfev']:>5} {r['njev']:>5} "
            f"{r['mu']:>9.5f} {r['k_free']:>10.6f}"
        )
    six_a = fit["rows"][("six experiments", "analytic")]["seconds"]
    six_f = fit["rows"][("six experiments", "2-point")]["seconds"]
    print(
        f"uncertainty (mu, default training set, {unc['resamples']} frame resamples): fit alone "
        f"{unc['fit_only_s']:.3f} s; + Gauss-Newton bootstrap (default) {unc['linear_s']:.3f} s; "
        f"+ refit bootstrap {unc['refit_s']:.3f} s (bootstrap itself "
        f"{unc['bootstrap_cost_ratio']:.0f}x cheaper); intervals apart by "
        f"{unc['interval_gap_over_width']:.1e} of their width"
    )
    cov = coverage()
    print(
        f"coverage over {cov['seeds']} seeds ({cov['frames']} frames, bootstrap {cov['bootstrap']}): "
        f"Jacobian 95 % interval mu {cov['jacobian_coverage']['mu']:.0%}, k_free "
        f"{cov['jacobian_coverage']['k_free']:.0%}; frame bootstrap mu "
        f"{cov['bootstrap_coverage']['mu']:.0%}, k_free {cov['bootstrap_coverage']['k_free']:.0%} "
        f"({cov['seconds']:.0f} s)"
    )
    summary = [
        f"mu + k_free fit on the six paper experiments: {six_a:.3f} s exact Jacobian, "
        f"{six_f:.3f} s finite differences ({six_f / six_a:.1f}× slower); target < 5 s",
        f"coverage (50 seeds): Jacobian ci95 mu {cov['jacobian_coverage']['mu']:.0%} k_free "
        f"{cov['jacobian_coverage']['k_free']:.0%}; bootstrap mu "
        f"{cov['bootstrap_coverage']['mu']:.0%} k_free {cov['bootstrap_coverage']['k_free']:.0%}",
    ]
    summary.append(
        f"rtr calibrate default uncertainty ({unc['resamples']} resamples): "
        f"{unc['linear_s'] - unc['fit_only_s']:.3f} s Gauss-Newton bootstrap against "
        f"{unc['refit_s'] - unc['fit_only_s']:.2f} s of refits "
        f"({unc['bootstrap_cost_ratio']:.0f}x); fit alone {unc['fit_only_s']:.3f} s"
    )
    return {
        "uncertainty": unc,
        "fit": {f"{a} / {b}": r for (a, b), r in fit["rows"].items()},
        "estimate_s": fit["estimate_s"],
        "coverage": cov,
        "summary": summary,
    }


if __name__ == "__main__":
    main()
