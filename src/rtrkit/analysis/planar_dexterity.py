"""Planar dexterity ``D_p(Q)``: the service arc of tip headings at a target.

``D_p(Q)`` is the length of the set of headings with which the tip reaches ``Q``, over 2π
(docs/model.md#dexterity); the heading is the angle of the tip z axis from the base +z axis, positive
toward −y. :func:`dexterity` describes the robot as a chain of divisions
(:mod:`~rtrkit.analysis.divisions`: its joints, joint groups or continuous ratios) and picks
a method by the number ``m`` of divisions:

* ``m < 3``: finitely many headings (``D_p = 0``); they are found by a sweep of the first
  angle with a closed-form last division and bisection roots, and listed.
* ``m = 3`` and rigid one-joint divisions (a 3-joint RTR): ``analytic`` — a sweep over
  headings with the closed-form inverse kinematics (wrist point, two-link elbow up/down),
  interval ends refined by bisection to 1e-9 rad.
* ``m ≥ 3`` in general: ``contour`` (:mod:`~rtrkit.analysis.heading_contour`), an inner
  approximation that grows to the true set as the grids refine.

:func:`sample_dexterity` and :func:`sample_dexterity_robot` are the brute-force outer
cross-checks (random angles, headings of the tips near the target). See docs/workspace.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.analysis.divisions import (
    Division,
    Progress,
    _advance,
    divisions_from_ratios,
    divisions_of,
    forward,
)
from rtrkit.analysis.heading_contour import (
    _branches,
    _contour,
    _contour_nd,
    _grid,
    _last_residual,
)
from rtrkit.analysis.heading_intervals import TWO_PI, FloatArray, _wrap, arc_measure, merge_circle
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import tip_heading_rad, tip_pose_batch
from rtrkit.model.robot import Robot

# ---- results -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DexterityResult:
    """The service arc at a target."""

    robot: str
    target_m: tuple[float, float, float]
    description: str  # "RTR (6 joints)", "divisions [2, 2, 2]", "ratios [0.33, ...]"
    independent_angles: int
    method: str
    dexterity: float  # D_p in [0, 1]
    intervals_rad: FloatArray  # (k, 2) disjoint heading intervals, lo in [−π, π)
    directions_rad: FloatArray  # (k,) headings when fewer than 3 angles
    resolution_rad: float
    outer_resolution_rad: float | None
    residual_m: float  # largest position residual of the reported solutions
    seconds: float
    solutions: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))  # (k, m) angles
    solution_headings_rad: FloatArray = field(default_factory=lambda: np.zeros(0))
    divisions: tuple[Division, ...] = ()

    def summary(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "target_m": list(self.target_m),
            "configuration": self.description,
            "independent_angles": self.independent_angles,
            "method": self.method,
            "dexterity": self.dexterity,
            "dexterity_percent": 100 * self.dexterity,
            "intervals_deg": np.degrees(self.intervals_rad).tolist(),
            "directions_deg": np.degrees(self.directions_rad).tolist(),
            "resolution_deg": math.degrees(self.resolution_rad),
            "outer_resolution_deg": None
            if self.outer_resolution_rad is None
            else math.degrees(self.outer_resolution_rad),
            "residual_m": self.residual_m,
            "seconds": self.seconds,
            "heading_convention": HEADING_CONVENTION,
        }


HEADING_CONVENTION = (
    "heading = angle of the tip z axis from the base +z axis in the base y-z plane, positive toward "
    "-y (atan2(-z_y, z_z); for x-joints the sum of the joint angles); intervals are [lo, hi] in degrees "
    "with lo in [-180, 180) and hi possibly beyond 180 when an arc crosses the -z direction"
)


# ---- the methods -----------------------------------------------------------------------------------


def _default_res(m: int) -> tuple[float, float]:
    """(inner, outer) grid resolution in degrees by the number of divisions."""
    return (0.5, 6.0) if m <= 3 else (4.0, 8.0)


def _analytic_3r(
    divs: Sequence[Division],
    base: tuple[float, float],
    target: tuple[float, float],
    n_headings: int,
) -> tuple[FloatArray, float, FloatArray, FloatArray]:
    """Heading sweep with closed-form 3R inverse kinematics (three one-joint divisions)."""
    l1, l2, l3 = divs[0].links_m[0], divs[1].links_m[0], divs[2].links_m[0]
    lims = np.array([d.qmax_rad for d in divs])

    def ik(phi: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Joint angles (H, 2, 3) of both elbows and feasibility (H, 2)."""
        wy = target[0] + l3 * np.sin(phi) - base[0]  # wrist = Q − l3 dir(φ), relative to joint 1
        wz = target[1] - l3 * np.cos(phi) - base[1]
        r2 = wy * wy + wz * wz
        c2 = (r2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        ok = np.abs(c2) <= 1.0
        t2 = np.arccos(np.clip(c2, -1.0, 1.0))
        gamma = np.arctan2(-wy, wz)  # heading of the wrist vector
        out = np.empty((*phi.shape, 2, 3))
        feas = np.empty((*phi.shape, 2), dtype=bool)
        for e, sgn in enumerate((1.0, -1.0)):
            th2 = sgn * t2
            th1 = gamma - np.arctan2(l2 * np.sin(th2), l1 + l2 * np.cos(th2))
            th3 = phi - th1 - th2
            th = _wrap(np.stack([th1, th2, th3], axis=-1))
            out[..., e, :] = th
            feas[..., e] = ok & np.all(np.abs(th) <= lims, axis=-1)
        return out, feas

    phi = np.linspace(-math.pi, math.pi, n_headings, endpoint=False)
    th, feas = ik(phi)
    f = feas.any(axis=-1)
    if f.all():
        return np.array([[-math.pi, math.pi]]), 0.0, th[feas], phi[np.nonzero(feas)[0]]
    # runs of feasible samples on the circle; refine both ends by bisection
    step = TWO_PI / n_headings
    starts = np.flatnonzero(f & ~np.roll(f, 1))
    ends = np.flatnonzero(f & ~np.roll(f, -1))

    def bisect(inside: FloatArray, outside: FloatArray) -> FloatArray:
        a, b = inside.copy(), outside.copy()
        for _ in range(40):
            mid = 0.5 * (a + b)
            fm = ik(mid)[1].any(axis=-1)
            a = np.where(fm, mid, a)
            b = np.where(fm, b, mid)
        return a

    lo = bisect(phi[starts], phi[starts] - step)
    # pair each start with the next end (going forward around the circle)
    ends_sorted = np.sort(ends)
    pos = np.searchsorted(ends_sorted, starts)
    ei = ends_sorted[pos % ends_sorted.size]
    hi = bisect(phi[ei], phi[ei] + step)
    hi = np.where(hi < lo, hi + TWO_PI, hi)
    merged = merge_circle(np.stack([lo, hi], axis=1))
    sel = np.nonzero(feas)
    return merged, 0.0, th[sel], phi[sel[0]]


def _finite_directions(
    divs: Sequence[Division],
    base: tuple[float, float],
    target: tuple[float, float],
    res: float,
    tol_m: float,
) -> tuple[FloatArray, FloatArray, float]:
    """m = 1 or 2: the finitely many headings (and angles) that reach the target."""
    last = divs[-1]
    if len(divs) == 1:
        heads, qs, worst = [], [], 0.0
        for br in _branches(last):
            f, q, valid, _ = _last_residual(
                last,
                target[0],
                target[1],
                np.array([base[0]]),
                np.array([base[1]]),
                np.zeros(1),
                br,
            )
            if valid[0] and abs(q[0]) <= last.qmax_rad and abs(f[0]) <= tol_m:
                heads.append(float(last.turn(q)[0]))
                qs.append([float(q[0])])
                worst = max(worst, abs(float(f[0])))
        return np.array(heads), np.array(qs).reshape(-1, 1), worst
    ga = _grid(divs[0].qmax_rad, res / 8)
    heads, qs, worst = [], [], 0.0
    for br in _branches(last):
        ey, ez, psi = _advance(
            divs[0], np.full(ga.shape, base[0]), np.full(ga.shape, base[1]), np.zeros(ga.shape), ga
        )
        f, _, valid, delta = _last_residual(last, target[0], target[1], ey, ez, psi, br)
        ok = (
            valid[:-1]
            & valid[1:]
            & ((f[:-1] > 0) != (f[1:] > 0))
            & (np.abs(np.diff(delta)) < math.pi / 2)
        )
        for k in np.flatnonzero(ok):
            a, b, fa = ga[k], ga[k + 1], f[k]
            for _ in range(60):  # bisection to machine precision
                mid = 0.5 * (a + b)
                e2, z2, p2 = _advance(
                    divs[0], np.array([base[0]]), np.array([base[1]]), np.zeros(1), np.array([mid])
                )
                fm = _last_residual(last, target[0], target[1], e2, z2, p2, br)[0][0]
                if (fm > 0) == (fa > 0):
                    a, fa = mid, fm
                else:
                    b = mid
            e2, z2, p2 = _advance(
                divs[0], np.array([base[0]]), np.array([base[1]]), np.zeros(1), np.array([a])
            )
            fm, ql, _, _ = _last_residual(last, target[0], target[1], e2, z2, p2, br)
            if abs(fm[0]) <= tol_m and abs(ql[0]) <= last.qmax_rad:
                heads.append(float(p2[0] + last.turn(ql)[0]))
                qs.append([a, float(ql[0])])
                worst = max(worst, abs(float(fm[0])))
    return _wrap(np.array(heads)), np.array(qs).reshape(-1, 2), worst


def dexterity_of_divisions(
    divs: Sequence[Division],
    base_m: tuple[float, float],
    target_yz_m: tuple[float, float],
    *,
    method: str = "auto",
    resolution_deg: float = 0.5,
    outer_resolution_deg: float = 6.0,
    tol_m: float = 1e-9,
    progress: Progress = None,
) -> tuple[str, FloatArray, FloatArray, float, FloatArray, FloatArray]:
    """(method, intervals, directions, residual, solutions, solution headings) for a division chain."""
    m = len(divs)
    res = math.radians(resolution_deg)
    if not (res > 0) or not math.isfinite(res):
        raise CommandError(f"resolution {resolution_deg}°: give a positive angle")
    if m < 3:
        heads, qs, worst = _finite_directions(divs, base_m, target_yz_m, res, tol_m)
        return "finite", np.zeros((0, 2)), heads, worst, qs, heads
    rigid3 = m == 3 and all(d.kind == "joints" and d.n == 1 for d in divs)
    if method == "auto":
        method = "analytic" if rigid3 else "contour"
    if method == "analytic":
        if not rigid3:
            raise CommandError(
                "--method analytic needs exactly three one-joint divisions (a 3-joint RTR)"
            )
        # the heading sweep is cheap: 0.01° (or finer) so that arcs narrower than the inner
        # resolution are not missed; interval ends are then bisected to ~1e-12 rad
        n_h = max(36000, math.ceil(TWO_PI / res))
        iv, worst, sols, sh = _analytic_3r(divs, base_m, target_yz_m, n_h)
        return method, iv, np.zeros(0), worst, sols, sh
    if method != "contour":
        raise CommandError(f"method {method!r} is unknown; valid: auto, analytic, contour")
    solver = _contour if m == 3 else _contour_nd
    iv, worst, sols, sh = solver(
        divs, base_m, target_yz_m, res, math.radians(outer_resolution_deg), progress=progress
    )
    return method, iv, np.zeros(0), worst, sols, sh


def _target_yz(robot: Robot, target_m: Sequence[float]) -> tuple[float, float]:
    t = [float(v) for v in target_m]
    if len(t) != 3 or not all(math.isfinite(v) for v in t):
        raise CommandError(f"--target {target_m}: give three coordinates X,Y,Z in metres")
    if abs(t[0]) > 1e-12:
        raise CommandError(
            f"--target x = {t[0]} m: a planar robot works in the base y-z plane; give x = 0"
        )
    return t[1], t[2]


def dexterity(
    robot: Robot,
    target_m: Sequence[float],
    *,
    divisions: Sequence[int] | None = None,
    ratios: Sequence[float] | None = None,
    method: str = "auto",
    resolution_deg: float | None = None,
    outer_resolution_deg: float | None = None,
    progress: Progress = None,
) -> DexterityResult:
    """D_p at ``target_m`` (base frame, metres, x = 0) for the robot, its divisions or ratios.

    Resolutions default by the number m of divisions: 0.5° for m <= 3; 4° inner and 8° outer above.
    """
    if divisions is not None and ratios is not None:
        raise CommandError(
            "give either --divisions (joints per division) or --ratios (continuous), not both"
        )
    ty, tz = _target_yz(robot, target_m)
    if ratios is not None:
        divs = divisions_from_ratios(robot, ratios)
        desc = "continuous ratios [" + ", ".join(f"{v:.4g}" for v in ratios) + "]"
    else:
        divs = divisions_of(robot, divisions)
        if divisions is not None:
            desc = f"divisions {list(divisions)}"
        elif robot.segments is not None:
            desc = f"TDR {list(robot.segments)}"
        else:
            desc = f"RTR ({robot.n_joints} joints)"
    r_in, r_out = _default_res(len(divs))
    resolution_deg = r_in if resolution_deg is None else resolution_deg
    outer_resolution_deg = r_out if outer_resolution_deg is None else outer_resolution_deg
    t0 = time.perf_counter()
    meth, iv, dirs, worst, sols, sh = dexterity_of_divisions(
        divs,
        (0.0, robot.d3),
        (ty, tz),
        method=method,
        resolution_deg=resolution_deg,
        outer_resolution_deg=outer_resolution_deg,
        progress=progress,
    )
    return DexterityResult(
        robot=robot.name,
        target_m=(0.0, ty, tz),
        description=desc,
        independent_angles=len(divs),
        method=meth,
        dexterity=arc_measure(iv) / TWO_PI,
        intervals_rad=iv,
        directions_rad=dirs,
        resolution_rad=math.radians(resolution_deg),
        outer_resolution_rad=math.radians(outer_resolution_deg) if len(divs) > 3 else None,
        residual_m=worst,
        seconds=time.perf_counter() - t0,
        solutions=sols,
        solution_headings_rad=sh,
        divisions=tuple(divs),
    )


# ---- brute force ---------------------------------------------------------------------------------


def sample_dexterity(
    divs: Sequence[Division],
    base_m: tuple[float, float],
    target_yz_m: tuple[float, float],
    *,
    samples: int = 2_000_000,
    radius_m: float = 2e-4,
    bin_deg: float = 1.0,
    seed: int = 0,
) -> tuple[float, FloatArray]:
    """Brute force: random division angles; headings of tips within ``radius_m`` of the target.

    Returns (fraction of heading bins hit, (bins,) bool). An outer estimate: nearby points count.
    """
    rng = np.random.default_rng(seed)
    qmax = np.array([d.qmax_rad for d in divs])
    nb = math.ceil(360.0 / bin_deg)
    hit = np.zeros(nb, dtype=bool)
    done = 0
    while done < samples:
        n = min(1_000_000, samples - done)
        q = rng.uniform(-1, 1, size=(n, len(divs))) * qmax
        ey, ez, psi = forward(divs, base_m, q)
        near = np.hypot(ey - target_yz_m[0], ez - target_yz_m[1]) <= radius_m
        k = np.floor((_wrap(psi[near]) + math.pi) / TWO_PI * nb).astype(int) % nb
        hit[k] = True
        done += n
    return float(hit.mean()), hit


def sample_dexterity_robot(
    robot: Robot,
    target_m: Sequence[float],
    *,
    samples: int,
    radius_m: float,
    bin_deg: float = 1.0,
    seed: int = 0,
) -> float:
    """Brute force through the core kinematics (tip_pose_batch), for a planar RTR."""
    ty, tz = _target_yz(robot, target_m)
    rng = np.random.default_rng(seed)
    nb = math.ceil(360.0 / bin_deg)
    hit = np.zeros(nb, dtype=bool)
    done = 0
    while done < samples:
        n = min(500_000, samples - done)
        th = rng.uniform(-1, 1, size=(n, robot.n_joints)) * np.asarray(robot.limit_rad)
        pos, rot = tip_pose_batch(robot, th)
        near = np.hypot(pos[:, 1] - ty, pos[:, 2] - tz) <= radius_m
        h = tip_heading_rad(rot[near, :, 2])
        hit[np.floor((h + math.pi) / TWO_PI * nb).astype(int) % nb] = True
        done += n
    return float(hit.mean())
