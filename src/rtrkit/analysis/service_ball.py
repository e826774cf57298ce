"""Spatial dexterity ``D_s(Q)``: the service ball of tip directions at a target.

``D_s(Q)`` is the area of the set of unit tip z axes with which a spatial RTR reaches ``Q``,
over 4π (docs/model.md#dexterity). It is estimated by sampled inverse kinematics: random configurations
within the limits, joints 1..3 (the longest levers) solved by Newton's method for the tip at
``Q``; walkers then move on the solution manifold (every joint perturbed, projected back by
Newton, accepted within the tolerance and the limits). The tip z axes of the accepted
solutions are binned on equal-area cells of the sphere (:func:`sphere_bins`); ``D_s`` is the
hit area over 4π. Every hit bin holds an attained direction; the estimate grows with the
samples and counts the bins along the set's edge whole. See docs/workspace.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.analysis.heading_intervals import TWO_PI, FloatArray
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import Robot

Progress = Callable[[int, int], None] | None


@dataclass(frozen=True)
class SpatialDexterityResult:
    """D_s at a target: the sampled set of tip z axes on the unit sphere, binned to an area."""

    robot: str
    target_m: tuple[float, float, float]
    dexterity: float  # area of the hit bins / 4π
    area_sr: float
    directions: FloatArray  # (K, 3) unit tip z axes of exact solutions
    solutions: FloatArray  # (K, n) joint angles
    bin_deg: float
    bins_hit: int
    bins_total: int
    samples: int
    converged: int
    residual_m: float
    seed: int
    seconds: float

    def summary(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "target_m": list(self.target_m),
            "method": "sampled inverse kinematics (random joints 4..N, Newton on joints 1..3)",
            "dexterity": self.dexterity,
            "dexterity_percent": 100 * self.dexterity,
            "area_sr": self.area_sr,
            "bin_deg": self.bin_deg,
            "bins_hit": self.bins_hit,
            "bins_total": self.bins_total,
            "samples": self.samples,
            "solutions": self.converged,
            "residual_m": self.residual_m,
            "seed": self.seed,
            "seconds": self.seconds,
            "directions_sample": self.directions[
                :: max(1, self.directions.shape[0] // 50)
            ].tolist(),
        }


def sphere_bins(directions: FloatArray, bin_deg: float) -> tuple[NDArray[np.int64], int]:
    """Equal-area bins on the unit sphere: bands of equal height in z, cells of equal longitude.

    Band height ``2 sin(bin/2)``-ish so cells are about ``bin_deg`` across. Returns (bin index per
    direction, number of bins); every bin has area 4π / bins."""
    n_band = max(2, round(180.0 / bin_deg))
    n_lon = max(4, round(360.0 / bin_deg))
    z = np.clip(directions[..., 2], -1.0, 1.0)
    band = np.minimum(((z + 1.0) / 2.0 * n_band).astype(np.int64), n_band - 1)
    lon = np.arctan2(directions[..., 1], directions[..., 0])
    cell = np.minimum(((lon + math.pi) / TWO_PI * n_lon).astype(np.int64), n_lon - 1)
    return band * n_lon + cell, n_band * n_lon


def spatial_dexterity(
    robot: Robot,
    target_m: Sequence[float],
    *,
    samples: int = 200_000,
    seed: int = 0,
    bin_deg: float = 3.0,
    iterations: int = 25,
    tol_m: float = 1e-10,
    progress: Progress = None,
) -> SpatialDexterityResult:
    """D_s(Q) of a spatial RTR, by sampled inverse kinematics.

    Seeds: random configurations within the limits, joints 1..3 (the longest levers) solved by
    Newton's method (finite-difference Jacobian through the core kinematics) for the tip at Q.
    Walkers then move on the solution manifold: every joint perturbed (σ = 0.15 × its limit),
    projected back by Newton on joints 1..3, accepted when within ``tol_m`` and the limits.
    The tip z axes of all accepted solutions are binned on equal-area cells of about
    ``bin_deg``; D_s is the hit area over 4π. Every hit bin holds an attained direction; the
    estimate grows with ``samples`` (and counts the bins along the set's edge whole).
    ``samples`` >= 1 and ``bin_deg`` in (0, 45] (a :class:`CommandError` otherwise).
    """
    if samples < 1 or not (0 < bin_deg <= 45):
        raise CommandError(
            f"--samples {samples} / --bin {bin_deg}: give samples >= 1 and a bin in (0, 45] degrees"
        )
    t = np.array([float(v) for v in target_m])
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise CommandError(f"--target {list(target_m)}: give three coordinates X,Y,Z in metres")
    n = robot.n_joints
    if n < 3:
        raise CommandError(f"{robot.name}: D_s needs at least 3 joints (has {n})")
    if robot.segments is not None:
        raise CommandError("spatial D_s is implemented for RTRs (every joint independent)")
    lim = np.asarray(robot.limit_rad)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    free = [0, 1, 2]  # the proximal joints have the longest levers: they place the tip

    def newton(
        th: FloatArray, iters: int
    ) -> tuple[FloatArray, NDArray[np.bool_], FloatArray, FloatArray]:
        th = th.copy()
        alive = np.ones(th.shape[0], dtype=bool)
        for _ in range(iters):
            pos, _ = tip_pose_batch(robot, th)
            r = pos - t
            jac = np.empty((th.shape[0], 3, 3))
            eps = 1e-7
            for c, j in enumerate(free):
                tp = th.copy()
                tp[:, j] += eps
                jac[:, :, c] = (tip_pose_batch(robot, tp)[0] - pos) / eps
            alive &= np.abs(np.linalg.det(jac)) > 1e-18
            step = np.zeros((th.shape[0], 3))
            step[alive] = np.linalg.solve(jac[alive], -r[alive][..., None])[..., 0]
            scale = np.maximum(1.0, np.abs(step).max(axis=1) / 0.3)  # at most 0.3 rad per step
            th[:, free] += step / scale[:, None]
        pos, rot = tip_pose_batch(robot, th)
        res = np.linalg.norm(pos - t, axis=1)
        ok = alive & (res < tol_m) & np.all(np.abs(th) <= lim + 1e-12, axis=1)
        return th, ok, res, rot[:, :, 2]

    sols, dirs = [], []
    worst = 0.0
    # 1) seeds: random configurations, Newton on joints 1..3
    n_seed = max(1000, samples // 4)
    th, ok, res, z = newton(rng.uniform(-1, 1, size=(n_seed, n)) * lim, iterations)
    if np.any(ok):
        sols.append(th[ok])
        dirs.append(z[ok])
        worst = float(res[ok].max())
    done = n_seed
    if progress is not None:
        progress(done, samples)
    # 2) walkers on the solution manifold: perturb every joint, project back with Newton
    if sols:
        seeds = np.concatenate(sols)
        walkers = seeds[rng.integers(0, seeds.shape[0], size=min(2000, max(1, samples // 50)))]
        sigma = 0.15 * lim
        while done < samples:
            trial = walkers + rng.normal(size=walkers.shape) * sigma
            trial = np.clip(trial, -lim, lim)  # a proposal only; acceptance checks the true limits
            th, ok, res, z = newton(trial, 8)
            walkers = np.where(ok[:, None], th, walkers)
            if np.any(ok):
                sols.append(th[ok])
                dirs.append(z[ok])
                worst = max(worst, float(res[ok].max()))
            done += walkers.shape[0]
            if progress is not None:
                progress(min(done, samples), samples)
    q = np.concatenate(sols) if sols else np.zeros((0, n))
    d = np.concatenate(dirs) if dirs else np.zeros((0, 3))
    idx, total = sphere_bins(d, bin_deg)
    hit = int(np.unique(idx).size)
    return SpatialDexterityResult(
        robot=robot.name,
        target_m=(float(t[0]), float(t[1]), float(t[2])),
        dexterity=hit / total,
        area_sr=4 * math.pi * hit / total,
        directions=d,
        solutions=q,
        bin_deg=bin_deg,
        bins_hit=hit,
        bins_total=total,
        samples=samples,
        converged=int(q.shape[0]),
        residual_m=worst,
        seed=seed,
        seconds=time.perf_counter() - t0,
    )
