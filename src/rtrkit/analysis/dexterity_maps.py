"""Dexterity over division ratios: maps on the simplex, the maximum, the paper's analyses.

A robot of ``k`` continuous constant-curvature divisions (:func:`~rtrkit.analysis.divisions.
divisions_from_ratios`) is described by its length ratios, a point of the (k−1)-simplex.
:func:`dexterity_map` evaluates ``D_p`` (:mod:`~rtrkit.analysis.planar_dexterity`) at
seeded uniform samples of the simplex; :func:`max_dexterity` searches the largest ``D_p``:
random samples, then Nelder–Mead on softmax coordinates from the best, at a coarse search
resolution, and the best ratios re-evaluated at the final resolution. Both are lower bounds
(the search) of lower bounds (each ``D_p`` is an inner approximation). :func:`split_seeds`
seeds k + 1 divisions with a k-division optimum (each division split in half: the k + 1
divisions can do all that the k could). :func:`planar3` and the ``PAPER_*`` constants fix
the paper's comparisons. See docs/workspace.md ("Target").
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtrkit.analysis.divisions import Progress, divisions_from_ratios
from rtrkit.analysis.heading_intervals import TWO_PI, FloatArray, arc_measure
from rtrkit.analysis.planar_dexterity import _target_yz, dexterity_of_divisions
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot

#: The target used for the paper's dexterity-over-divisions analyses. The paper does not give its
#: "target 3"; this one is reconstructed (docs/workspace.md, "Target"): of a scan of targets
#: (x = 0, y and z on a 5 mm then 1 mm grid in planar-6's workspace) it best matches the paper's two
#: stated facts for three continuous divisions — max D_p 21.85 % at ratios about 0.33:0.47:0.20 —
#: with 22.8 % at 0.347:0.480:0.173 (D_p 20.58 % at 0.33:0.47:0.20 itself).
PAPER_TARGET_M = (0.0, -0.05, 0.0)


@dataclass(frozen=True)
class DexterityMap:
    robot: str
    target_m: tuple[float, float, float]
    ratios: FloatArray  # (S, k)
    dexterity: FloatArray  # (S,)
    resolution_deg: float
    seed: int
    seconds: float

    @property
    def best(self) -> tuple[FloatArray, float]:
        i = int(np.argmax(self.dexterity))
        return self.ratios[i], float(self.dexterity[i])

    def summary(self) -> dict[str, Any]:
        r, d = self.best
        return {
            "robot": self.robot,
            "target_m": list(self.target_m),
            "divisions": int(self.ratios.shape[1]),
            "samples": int(self.ratios.shape[0]),
            "seed": self.seed,
            "resolution_deg": self.resolution_deg,
            "best_ratios": r.tolist(),
            "best_dexterity": d,
            "mean_dexterity": float(self.dexterity.mean()),
            "reachable_fraction": float(np.mean(self.dexterity > 0)),
            "seconds": self.seconds,
        }


def dexterity_map(
    robot: Robot,
    target_m: Sequence[float],
    *,
    divisions: int = 3,
    samples: int = 2000,
    seed: int = 0,
    resolution_deg: float = 2.0,
    outer_resolution_deg: float = 12.0,
    progress: Progress = None,
) -> DexterityMap:
    """D_p over ``samples`` division-length ratios drawn uniformly on the simplex (seeded)."""
    if divisions < 1:
        raise CommandError(f"--divisions {divisions}: give at least 1")
    if samples < 1:
        raise CommandError(f"--samples {samples}: give at least 1")
    ty, tz = _target_yz(robot, target_m)
    rng = np.random.default_rng(seed)
    ratios = rng.dirichlet(np.ones(divisions), size=samples)
    out = np.zeros(samples)
    t0 = time.perf_counter()
    for i, r in enumerate(ratios):
        divs = divisions_from_ratios(robot, list(r))
        _, iv, _, _, _, _ = dexterity_of_divisions(
            divs,
            (0.0, robot.d3),
            (ty, tz),
            resolution_deg=resolution_deg,
            outer_resolution_deg=outer_resolution_deg,
        )
        out[i] = arc_measure(iv) / TWO_PI
        if progress is not None and (i % 20 == 19 or i == samples - 1):
            progress(i + 1, samples)
    return DexterityMap(
        robot.name, (0.0, ty, tz), ratios, out, resolution_deg, seed, time.perf_counter() - t0
    )


@dataclass(frozen=True)
class MaxDexterity:
    divisions: int
    ratios: FloatArray
    dexterity: float  # at the final resolution
    dexterity_search: float  # at the search resolution
    evaluations: int
    resolution_deg: tuple[float, float]
    search_resolution_deg: tuple[float, float]
    seconds: float

    def summary(self) -> dict[str, Any]:
        return {
            "divisions": self.divisions,
            "best_ratios": self.ratios.tolist(),
            "max_dexterity": self.dexterity,
            "max_dexterity_percent": 100 * self.dexterity,
            "search_dexterity": self.dexterity_search,
            "evaluations": self.evaluations,
            "resolution_deg": list(self.resolution_deg),
            "search_resolution_deg": list(self.search_resolution_deg),
            "seconds": self.seconds,
        }


def max_dexterity(
    robot: Robot,
    target_m: Sequence[float],
    divisions: int,
    *,
    samples: int | None = None,
    seed: int = 0,
    search_resolution_deg: tuple[float, float] | None = None,
    resolution_deg: tuple[float, float] | None = None,
    max_evaluations: int | None = None,
    seeds: Sequence[Sequence[float]] = (),
    progress: Progress = None,
) -> MaxDexterity:
    """The largest D_p over continuous division ratios: random simplex samples, then Nelder–Mead
    (on softmax coordinates) from the best, at a search resolution; the best ratios found are
    re-evaluated at the final resolution. A lower bound on the true maximum (search) of a lower
    bound (each D_p is an inner approximation). ``seeds``: ratios tried first (e.g. the best of
    k − 1 divisions with one division split in half, which can do all that the k − 1 could)."""
    from scipy.optimize import minimize

    k = int(divisions)
    if k < 1:
        raise CommandError(f"divisions {k}: give at least 1")
    ty, tz = _target_yz(robot, target_m)
    # 6+ divisions: a coarser search grid (an evaluation costs ~5x less); the final one is unchanged
    sr = search_resolution_deg or (
        (2.0, 12.0) if k <= 3 else (6.0, 12.0) if k <= 5 else (8.0, 16.0)
    )
    fr = resolution_deg or ((0.5, 6.0) if k <= 3 else (4.0, 8.0))
    n0 = samples if samples is not None else (2000 if k <= 3 else 24 * k)
    budget = max_evaluations if max_evaluations is not None else (n0 + 60 * (k - 1))
    t0 = time.perf_counter()
    evals = 0
    cache: dict[tuple[float, ...], float] = {}

    def dp(r: FloatArray, res: tuple[float, float]) -> float:
        nonlocal evals
        key = (*np.round(r, 6), *res)
        if key in cache:
            return cache[key]
        evals += 1
        divs = divisions_from_ratios(robot, list(r))
        _, iv, _, _, _, _ = dexterity_of_divisions(
            divs, (0.0, robot.d3), (ty, tz), resolution_deg=res[0], outer_resolution_deg=res[1]
        )
        v = arc_measure(iv) / TWO_PI
        cache[key] = v
        if progress is not None:
            progress(min(evals, budget), budget)
        return v

    rng = np.random.default_rng(seed)
    cand = rng.dirichlet(np.ones(k), size=n0) if k > 1 else np.ones((1, 1))
    if len(seeds):
        sd = np.asarray(seeds, dtype=float).reshape(-1, k)
        cand = np.vstack([sd / sd.sum(axis=1, keepdims=True), cand])
    vals = np.array([dp(r, sr) for r in cand])
    best_r, best_v = cand[int(np.argmax(vals))], float(vals.max())
    if k > 1 and budget > evals:

        def neg(z: FloatArray) -> float:
            w = np.exp(np.concatenate([[0.0], z]))
            r = w / w.sum()
            if np.any(r < 0.02):  # a division shorter than 2 % of the robot is not a design
                return 1.0
            return -dp(r, sr)

        z0 = np.log(best_r[1:] / best_r[0])
        opt = minimize(
            neg,
            z0,
            method="Nelder-Mead",
            options={
                "maxfev": budget - evals,
                "xatol": 1e-3,
                "fatol": 1e-4,
                "initial_simplex": z0 + np.vstack([np.zeros(k - 1), 0.3 * np.eye(k - 1)]),
            },
        )
        if -opt.fun > best_v:
            w = np.exp(np.concatenate([[0.0], opt.x]))
            best_r, best_v = w / w.sum(), float(-opt.fun)
    final = dp(best_r, fr)
    # the seeds (e.g. a split k − 1 optimum) are also judged at the final resolution
    if len(seeds):
        sd_all = np.asarray(seeds, dtype=float).reshape(-1, k)
        sd_all = sd_all / sd_all.sum(axis=1, keepdims=True)
        top = np.argsort([-dp(r, sr) for r in sd_all])[:2]
    else:
        sd_all, top = np.zeros((0, k)), np.zeros(0, dtype=int)
    for r in sd_all[top]:
        v = dp(r, fr)
        if v > final:
            best_r, final = r, v
    return MaxDexterity(k, best_r, final, best_v, evals, fr, sr, time.perf_counter() - t0)


# ---- the paper's analyses -------------------------------------------------------------------------

#: The paper's Table (maximum D_p for 3..6 divisions, at its unstated "target 3"), percent.
PAPER_MAX_DP = {3: 21.85, 4: 55.72, 5: 61.50, 6: 66.75}


def split_seeds(ratios: FloatArray) -> list[list[float]]:
    """Each division of ``ratios`` split in half in turn: k + 1 divisions that contain the k."""
    r = list(np.asarray(ratios, dtype=float))
    return [[*r[:i], r[i] / 2, r[i] / 2, *r[i + 1 :]] for i in range(len(r))]


def planar3(robot: Robot | None = None) -> Robot:
    """The paper's 3-link robot for the TDR/RTR comparison: planar-6's links and limits, 3 joints."""
    base = robot or Robot.load("planar-6")
    return base.with_changes(
        name="planar-3",
        description="3 planar joints of planar-6",
        joints={**base.joints.model_dump(mode="json"), "count": 3},
    )
