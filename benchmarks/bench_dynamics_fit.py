"""Dynamics fit: joint damping and link mass recovered from tracked snaps, and how often
the reported 95 % intervals cover the truth (issue 22, part 3).

Data: the snap protocol of ``rtr measure-synth paper-prototype --snaps`` (joint 1 under
0.6 N on t1 and under 0.4 N on t2, joint 2 under 0.6 N on t3, from the straight robot,
every other joint locked; 250 Hz from 50 ms before the unlock to 1 s after it; one marker
per link, three on the base) at the true dynamics link_mass = 1.5 g, joint_damping =
1.5e-4 N·m·s/rad; the robot file's 1 g and 1e-4 are the fit's start. The three snaps are
simulated once in MuJoCo (:func:`rtrkit.sim.snaps.simulate_snap`) at a 1e-5 s step, five
times finer than ``measure-synth``'s, so that MuJoCo's first-order step error (0.002°
here) stays far below the smallest noise's angle error (~0.03° per frame at 0.1 mm);
then, for each tracker noise (0.1, 0.25, 0.5 mm RMS in 3-D) and each of 50 seeds (seeds
1..50, 1001..1050, 2001..2050: the same seed would scale one noise draw), a fresh tracker
pose and noise draw (:func:`~rtrkit.analysis.calibration.synth.synthesize_snaps`
with the simulated trajectories reused), and the fit
(:func:`~rtrkit.analysis.calibration.dynamics_fit.fit_dynamics`, both parameters).

Reported per noise level: the largest and the mean relative error of each parameter
(target: every fit within 5 %), and the coverage of the profile-likelihood interval (the
reported ``ci95``) and of the Jacobian t-interval, with the Clopper-Pearson 95 % interval
of each coverage (target: >= 90 % of the 50 seeds). ``--quick`` (``BENCH_QUICK``): 5 seeds. Run: ``python benchmarks/run.py dynamics-fit``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from rtrkit import Robot
from rtrkit.analysis.calibration.dynamics_fit import fit_dynamics
from rtrkit.analysis.calibration.measurements import load_measurements
from rtrkit.analysis.calibration.synth import synthesize_snaps

MASS_KG, DAMPING = 1.5e-3, 1.5e-4
NOISES_MM = (0.1, 0.25, 0.5)
TRUTH_TIMESTEP_S = 1e-5
TARGET_REL = 0.05
TARGET_COVERAGE = 0.90


def clopper_pearson(hits: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) binomial interval of a proportion hits / n."""
    a = (1 - level) / 2
    lo = 0.0 if hits == 0 else float(stats.beta.ppf(a, hits, n - hits + 1))
    hi = 1.0 if hits == n else float(stats.beta.ppf(1 - a, hits + 1, n - hits))
    return lo, hi


def main() -> dict[str, Any]:
    from rtrkit.sim.snaps import simulate_snap

    seeds = 5 if os.environ.get("BENCH_QUICK") else 50
    robot = Robot.load("paper-prototype")
    truth = {"damping": DAMPING, "link_mass": MASS_KG}
    cache: dict[str, Any] = {}

    def simulate(*args: Any, **kw: Any) -> Any:
        return simulate_snap(*args, **kw, timestep_s=TRUTH_TIMESTEP_S)

    out: dict[str, Any] = {"seeds": seeds, "noise_mm": {}}
    t_all = time.perf_counter()
    print(
        f"dynamics fit: paper-prototype, 3 snaps at 250 Hz, truth link_mass {MASS_KG:g} kg, "
        f"joint_damping {DAMPING:g} N·m·s/rad, start 1e-3 / 1e-4; {seeds} seeds per noise"
    )
    head = (
        f"{'noise mm':>8} {'param':<10} {'max |err|':>9} {'mean err':>9} "
        f"{'profile cover':>22} {'jacobian cover':>22} {'s/fit':>6}"
    )
    print(head)
    print("-" * len(head))
    summary = []
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for level, noise in enumerate(NOISES_MM):
            errs: dict[str, list[float]] = {k: [] for k in truth}
            hits = {k: [0, 0] for k in truth}
            fit_s = 0.0
            for seed in range(1, seeds + 1):
                folder = Path(tmp) / f"n{noise}-s{seed}"
                synthesize_snaps(
                    robot,
                    folder,
                    simulate,
                    link_mass_kg=MASS_KG,
                    joint_damping=DAMPING,
                    noise_mm=noise,
                    seed=1000 * level + seed,  # independent draws per noise level
                    trajectories=cache,
                )
                t0 = time.perf_counter()
                res = fit_dynamics(load_measurements(folder))
                fit_s += time.perf_counter() - t0
                for name, value in truth.items():
                    p = res.parameter(name)
                    errs[name].append(p.value / value - 1)
                    hits[name][0] += p.ci95_profile[0] <= value <= p.ci95_profile[1]
                    hits[name][1] += p.ci95_jacobian[0] <= value <= p.ci95_jacobian[1]
            row: dict[str, Any] = {}
            for name in truth:
                e = np.abs(errs[name])
                prof, jac = hits[name]
                row[name] = {
                    "max_rel_error": float(e.max()),
                    "mean_rel_error": float(np.mean(errs[name])),
                    "profile_coverage": prof / seeds,
                    "profile_coverage_ci95": clopper_pearson(prof, seeds),
                    "jacobian_coverage": jac / seeds,
                    "jacobian_coverage_ci95": clopper_pearson(jac, seeds),
                }
                pc, jc = row[name]["profile_coverage_ci95"], row[name]["jacobian_coverage_ci95"]
                print(
                    f"{noise:>8g} {name:<10} {e.max():>9.2%} {np.mean(errs[name]):>+9.2%} "
                    f"{prof:>3}/{seeds} [{pc[0]:.2f}, {pc[1]:.2f}]{'':>3} "
                    f"{jac:>3}/{seeds} [{jc[0]:.2f}, {jc[1]:.2f}]{'':>3} {fit_s / seeds:>6.2f}"
                )
                ok &= bool(e.max() < TARGET_REL and prof / seeds >= TARGET_COVERAGE)
                summary.append(
                    f"noise {noise:g} mm, {name}: max error {e.max():.2%} (target 5 %), "
                    f"profile ci95 covers {prof}/{seeds} = {prof / seeds:.0%} "
                    f"(Clopper-Pearson 95 % [{pc[0]:.2f}, {pc[1]:.2f}]; target >= 90 %), "
                    f"Jacobian {jac}/{seeds}"
                )
            row["seconds_per_fit"] = fit_s / seeds
            out["noise_mm"][str(noise)] = row
    out["seconds"] = time.perf_counter() - t_all
    out["targets_met"] = ok
    summary.append(f"targets met: {ok} ({out['seconds']:.0f} s)")
    print(summary[-1])
    out["summary"] = summary
    return out


if __name__ == "__main__":
    main()
