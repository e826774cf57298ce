"""Dexterity: the set of approach directions at a target (service arc / service ball).

Planar robots work in the base y-z plane; targets have x = 0. The tip *heading* is
:func:`rtrkit.kinematics.tip_heading_rad`: the angle of the tip z axis from the base +z
axis, positive toward −y (for x-joints the sum of the joint angles). ``D_p(Q)`` is the
length of the set of headings with which the tip reaches ``Q``, over 2π (MODEL.md).

A robot is described here as a chain of *divisions*, each with one independent angle:

* ``joints``: consecutive joints sharing one angle ``q`` (an RTR has one joint per
  division; a TDR segment or a k-division RTR has several). With links ``ℓ_1..ℓ_n``
  after its joints the division's chord is ``Σ_k ℓ_k dir(ψ + k q)`` and it turns the
  heading by ``n q``.
* ``arc``: a continuous division of length ``s`` bending at constant curvature
  ``κ = β / s`` with ``|κ| ≤ θmax / L`` (MODEL.md's continuum limit): chord
  ``(s / β)(cos(ψ+β) − cos ψ, sin(ψ+β) − sin ψ)``, heading change ``β``.

The chain starts at joint 1, ``(0, d3)``, heading 0; the continuous robot has the length
of the jointed one from joint 1 to the tip, ``S = (N − 1) L + tip_offset``.

Methods (``m`` = number of divisions):

* ``m < 3``: finitely many headings (``D_p = 0``); they are found by a sweep of the first
  angle with a closed-form last division and regula-falsi roots, and listed.
* ``m = 3`` and rigid one-joint divisions (a 3-joint RTR): ``analytic`` — a sweep over
  headings with the closed-form inverse kinematics (wrist point, two-link elbow up/down),
  interval ends refined by bisection to 1e-9 rad.
* ``m ≥ 3`` in general: ``contour`` — the configurations reaching Q form an (m−2)-manifold.
  The first m−3 angles are gridded ("outer"); on a grid of the next two angles (a, b) the
  last division is solved in closed form (arc) or from a monotone table of its chord
  direction (joints), leaving one scalar residual ``F(a, b) = |Q − E| − chord``. The zero
  contour of F is traced by marching squares; its crossings are refined by regula falsi,
  and each grid cell the contour passes through contributes the interval between the
  headings of its crossings — attained, by continuity, along the contour inside the cell.
  The result is an inner approximation (every reported heading is reached to the stated
  residual) that grows to the true set as the grids refine; the brute-force sampler
  (:func:`sample_dexterity`) is its outer cross-check.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import tip_heading_rad, tip_pose_batch
from rtrkit.model.robot import Robot

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi
#: The last division is solved on 1.25 × its range; crossings beyond the limit are clipped.
EXTEND = 1.25
#: Largest grid (points over the first m−1 angles) the m >= 4 method accepts.
MAX_GRID_POINTS = 200_000_000
Progress = Callable[[int, int], None] | None


# ---- divisions -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Division:
    """One independent angle of a planar chain (see module doc)."""

    kind: Literal["joints", "arc"]
    qmax_rad: float  # the angle (joints) or the total bend (arc) lies in [-qmax, qmax]
    links_m: tuple[float, ...] = ()  # joints: link length after each joint
    length_m: float = 0.0  # arc: arc length
    joints: tuple[int, ...] = ()  # joints: 1-based joint numbers

    @property
    def n(self) -> int:
        return len(self.links_m)

    def chord(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Chord (y, z) in the frame of the division's start heading (heading 0 = +z)."""
        q = np.asarray(q, dtype=float)
        if self.kind == "arc":
            s = self.length_m
            sinc = np.sinc(q / math.pi)  # sin q / q
            half = np.sinc(q / TWO_PI)  # sin(q/2)/(q/2)
            return -s * 0.5 * q * half * half, s * sinc
        cy = np.zeros_like(q)
        cz = np.zeros_like(q)
        for k, ell in enumerate(self.links_m, start=1):
            cy = cy - ell * np.sin(k * q)
            cz = cz + ell * np.cos(k * q)
        return cy, cz

    def turn(self, q: FloatArray) -> FloatArray:
        return np.asarray(q, dtype=float) * (1.0 if self.kind == "arc" else self.n)

    def joint_angles(self, q: FloatArray) -> FloatArray:
        """(..., n) joint angles of a ``joints`` division."""
        return np.repeat(np.asarray(q, dtype=float)[..., None], self.n, axis=-1)

    # the last division, solved for a target direction -------------------------------------------

    def _table(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        cache = self.__dict__.get("_tab")
        if cache is None:
            # extended a quarter beyond the limit, so that a contour leaving the range is seen
            q = np.linspace(-EXTEND * self.qmax_rad, EXTEND * self.qmax_rad, 10241)
            cy, cz = self.chord(q)
            d = np.unwrap(np.arctan2(-cy, cz))
            d -= d[q.size // 2]
            c = np.hypot(cy, cz)
            if not np.all(np.diff(d) > 0):
                raise CommandError(
                    f"division of joints {list(self.joints)}: its chord direction is not monotone in "
                    "its angle; this chain is outside what the contour method handles"
                )
            cache = (q, d, c)
            object.__setattr__(self, "_tab", cache)
        return cache

    def direction_range(self) -> tuple[float, float]:
        """Chord directions covered by the (extended) angle range."""
        if self.kind == "arc":
            return -EXTEND * self.qmax_rad / 2, EXTEND * self.qmax_rad / 2
        _, d, _ = self._table()
        return float(d[0]), float(d[-1])

    def solve_last(self, delta: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """For chord directions ``delta`` (relative to the start heading): angle, chord length,
        and whether ``delta`` lies in the extended range (the caller checks ``|q| <= qmax``)."""
        lo, hi = self.direction_range()
        valid = (delta >= lo) & (delta <= hi)
        if self.kind == "arc":
            q = 2.0 * delta
            return q, self.length_m * np.sinc(delta / math.pi), valid
        tq, td, tc = self._table()
        return np.interp(delta, td, tq), np.interp(delta, td, tc), valid


def divisions_of(robot: Robot, counts: Sequence[int] | None = None) -> list[Division]:
    """Jointed divisions: ``counts`` joints per division, else the TDR's segments, else one per joint."""
    if not robot.is_planar or robot.axis_index[0] != 0:
        raise CommandError(
            f"{robot.name}: planar dexterity needs a planar robot with x-axis joints"
        )
    if counts is None:
        counts = robot.segments if robot.segments is not None else [1] * robot.n_joints
    counts = list(counts)
    if not counts or any(c < 1 for c in counts) or sum(counts) != robot.n_joints:
        raise CommandError(
            f"--divisions {counts}: joint counts must be >= 1 and add up to {robot.n_joints} joints"
        )
    links = [robot.pitch_m] * (robot.n_joints - 1) + [robot.tip_offset_m]
    out = []
    start = 0
    for c in counts:
        js = list(range(start, start + c))
        lim = float(np.min(robot.limit_rad[js]))
        out.append(
            Division("joints", lim, tuple(links[j] for j in js), joints=tuple(j + 1 for j in js))
        )
        start += c
    return out


def continuous_length_m(robot: Robot) -> float:
    """Bendable length from joint 1 to the tip: ``(N − 1) L + tip_offset``."""
    return (robot.n_joints - 1) * robot.pitch_m + robot.tip_offset_m


def divisions_from_ratios(robot: Robot, ratios: Sequence[float]) -> list[Division]:
    """Continuous constant-curvature divisions with lengths ``ratio_i · S`` and |κ| ≤ θmax / L."""
    r = np.asarray(ratios, dtype=float)
    if r.ndim != 1 or r.size < 1 or np.any(r <= 0) or not np.all(np.isfinite(r)):
        raise CommandError(
            f"--ratios {list(ratios)}: give positive fractions of the length, e.g. 0.33,0.47,0.2"
        )
    if abs(r.sum() - 1.0) > 1e-3:
        raise CommandError(
            f"--ratios {list(ratios)} add up to {r.sum():.6g}; they must add up to 1"
        )
    r = r / r.sum()
    s_total = continuous_length_m(robot)
    kmax = float(np.min(robot.limit_rad)) / robot.pitch_m
    return [Division("arc", kmax * float(v) * s_total, length_m=float(v) * s_total) for v in r]


# ---- forward map of a division chain ----------------------------------------------------------


def _advance(div: Division, ey: FloatArray, ez: FloatArray, psi: FloatArray, q: FloatArray):  # type: ignore[no-untyped-def]
    cy, cz = div.chord(q)
    c, s = np.cos(psi), np.sin(psi)
    return ey + c * cy - s * cz, ez + s * cy + c * cz, psi + div.turn(q)


def forward(
    divs: Sequence[Division], base_m: tuple[float, float], q: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Tip (y, z) and heading for division angles ``q`` (..., m)."""
    q = np.asarray(q, dtype=float)
    ey = np.full(q.shape[:-1], base_m[0])
    ez = np.full(q.shape[:-1], base_m[1])
    psi = np.zeros(q.shape[:-1])
    for i, d in enumerate(divs):
        ey, ez, psi = _advance(d, ey, ez, psi, q[..., i])
    return ey, ez, psi


def _wrap(a: FloatArray) -> FloatArray:
    return (np.asarray(a) + math.pi) % TWO_PI - math.pi


# ---- interval sets on the circle ---------------------------------------------------------------


def merge_circle(intervals: FloatArray) -> FloatArray:
    """Union of heading intervals (k, 2) rad, modulo 2π: disjoint (lo, hi), lo in [−π, π)."""
    iv = np.asarray(intervals, dtype=float).reshape(-1, 2)
    if iv.shape[0] == 0:
        return np.zeros((0, 2))
    lo = np.minimum(iv[:, 0], iv[:, 1])
    hi = np.maximum(iv[:, 0], iv[:, 1])
    if np.any(hi - lo >= TWO_PI):
        return np.array([[-math.pi, math.pi]])
    shift = np.floor((lo + math.pi) / TWO_PI) * TWO_PI
    lo, hi = lo - shift, hi - shift  # lo in [-π, π)
    over = hi > math.pi
    lo = np.concatenate([lo, np.full(int(over.sum()), -math.pi)])
    hi = np.concatenate([np.minimum(hi, math.pi), hi[over] - TWO_PI])
    order = np.argsort(lo)
    lo, hi = lo[order], hi[order]
    out = []
    cl, ch = lo[0], hi[0]
    for a, b in zip(lo[1:], hi[1:], strict=True):
        if a <= ch:
            ch = max(ch, b)
        else:
            out.append((cl, ch))
            cl, ch = a, b
    out.append((cl, ch))
    res = np.array(out)
    # join an arc that crosses ±π
    if res.shape[0] > 1 and res[0, 0] <= -math.pi + 1e-15 and res[-1, 1] >= math.pi - 1e-15:
        res[0, 0] = res[-1, 0] - TWO_PI
        res = res[:-1]
        res[0] = (res[0, 0] + TWO_PI, res[0, 1] + TWO_PI) if res[0, 0] < -math.pi else res[0]
        res = res[np.argsort(res[:, 0])]
    return res


def arc_measure(intervals: FloatArray) -> float:
    iv = np.asarray(intervals).reshape(-1, 2)
    return float(np.sum(iv[:, 1] - iv[:, 0]))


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


def _grid(qmax: float, res: float, min_points: int = 3) -> FloatArray:
    n = max(min_points, math.ceil(2 * qmax / res) + 1)
    return np.linspace(-qmax, qmax, n)


def _last_residual(last: Division, qy: float, qz: float, ey, ez, psi, branch: int):  # type: ignore[no-untyped-def]
    wy, wz = qy - ey, qz - ez
    dist = np.hypot(wy, wz)
    delta = _wrap(np.arctan2(-wy, wz) - psi) + TWO_PI * branch
    q, chord, valid = last.solve_last(delta)
    return dist - chord, q, valid & (dist > 0), delta


def _branches(last: Division) -> list[int]:
    lo, hi = last.direction_range()
    return [k for k in (-1, 0, 1) if (hi > -math.pi + TWO_PI * k) and (lo < math.pi + TWO_PI * k)]


def _contour(
    divs: Sequence[Division],
    base: tuple[float, float],
    target: tuple[float, float],
    res: float,
    outer_res: float,
    keep: int = 64,
    progress: Progress = None,
) -> tuple[FloatArray, float, FloatArray, FloatArray]:
    """Heading intervals of the solution manifold (see module doc). m >= 3."""
    m = len(divs)
    outer = divs[: m - 3]
    da, db, last = divs[m - 3], divs[m - 2], divs[m - 1]
    ga = _grid(da.qmax_rad, res)
    gb = _grid(db.qmax_rad, res)
    og = [_grid(d.qmax_rad, outer_res) for d in outer]
    combos = np.array(list(itertools.product(*og))) if outer else np.zeros((1, 0))
    qy, qz = target
    branches = _branches(last)
    intervals: list[FloatArray] = []
    sols: list[FloatArray] = []
    sol_h: list[FloatArray] = []
    worst = 0.0
    per = max(1, 400_000 // (ga.size * gb.size))
    for lo in range(0, combos.shape[0], per):
        oc = combos[lo : lo + per]  # (O, m-3)
        no = oc.shape[0]
        ey = np.full(no, base[0])
        ez = np.full(no, base[1])
        psi = np.zeros(no)
        for i, d in enumerate(outer):
            ey, ez, psi = _advance(d, ey, ez, psi, oc[:, i])
        # (O, A)
        ey, ez, psi = _advance(da, ey[:, None], ez[:, None], psi[:, None], ga[None, :])
        # (O, A, B)
        ey, ez, psi = _advance(db, ey[..., None], ez[..., None], psi[..., None], gb[None, None, :])
        for br in branches:
            f, _, valid, delta = _last_residual(last, qy, qz, ey, ez, psi, br)
            iv, s, sh, w = _contour_cells(divs, base, target, oc, ga, gb, f, valid, delta, br, keep)
            if iv.shape[0]:
                intervals.append(iv)
                sols.append(s)
                sol_h.append(sh)
                worst = max(worst, w)
        if progress is not None:
            progress(min(lo + per, combos.shape[0]), combos.shape[0])
    if not intervals:
        return np.zeros((0, 2)), 0.0, np.zeros((0, m)), np.zeros(0)
    merged = merge_circle(np.concatenate(intervals))
    s_all = np.concatenate(sols)
    h_all = np.concatenate(sol_h)
    return merged, worst, s_all, h_all


def _contour_cells(divs, base, target, oc, ga, gb, f, valid, delta, br, keep):  # type: ignore[no-untyped-def]
    """Marching squares on F(a, b) for each outer sample; intervals of the crossing headings."""
    m = len(divs)
    # corners of each cell: (O, A-1, B-1)
    f00, f10, f01, f11 = f[:, :-1, :-1], f[:, 1:, :-1], f[:, :-1, 1:], f[:, 1:, 1:]
    v = valid[:, :-1, :-1] & valid[:, 1:, :-1] & valid[:, :-1, 1:] & valid[:, 1:, 1:]
    dl = delta
    spread = np.maximum.reduce(
        [dl[:, :-1, :-1], dl[:, 1:, :-1], dl[:, :-1, 1:], dl[:, 1:, 1:]]
    ) - np.minimum.reduce([dl[:, :-1, :-1], dl[:, 1:, :-1], dl[:, :-1, 1:], dl[:, 1:, 1:]])
    v &= spread < math.pi / 2
    s00, s10, s01, s11 = f00 > 0, f10 > 0, f01 > 0, f11 > 0
    cross = v & ~((s00 == s10) & (s00 == s01) & (s00 == s11))
    idx = np.argwhere(cross)  # (K, 3): o, i, j
    if idx.shape[0] == 0:
        return np.zeros((0, 2)), np.zeros((0, m)), np.zeros(0), 0.0
    o, i, j = idx[:, 0], idx[:, 1], idx[:, 2]
    # the four edges: bottom (i,j)-(i+1,j), right (i+1,j)-(i+1,j+1), top (i,j+1)-(i+1,j+1), left (i,j)-(i,j+1)
    ends = [
        ((i, j), (i + 1, j)),
        ((i + 1, j), (i + 1, j + 1)),
        ((i, j + 1), (i + 1, j + 1)),
        ((i, j), (i, j + 1)),
    ]
    heads = []
    has = []
    pts = []
    resid = []
    lastq = []
    qmax = divs[-1].qmax_rad
    for (ia, ja), (ib, jb) in ends:
        fa, fb = f[o, ia, ja], f[o, ib, jb]
        e = (fa > 0) != (fb > 0)
        a0, a1 = ga[ia], ga[ib]
        b0, b1 = gb[ja], gb[jb]
        _, hd, qq, rr = _refine_edge(divs, base, target, oc[o], a0, a1, b0, b1, fa, fb, br)
        heads.append(hd)
        has.append(e)
        pts.append(qq)
        lastq.append(np.abs(qq[:, -1]))
        resid.append(np.where(e & (np.abs(qq[:, -1]) <= qmax), rr, 0.0))
    hs = np.stack(heads, axis=1)  # (K, 4)
    hm = np.stack(has, axis=1)
    aq = np.stack(lastq, axis=1)
    cnt = hm.sum(axis=1)
    two = cnt == 2
    # cells with two crossings: the heading interval between them; where the last division's
    # angle passes its limit inside the cell, the end is interpolated to |q| = qmax (O(cell²))
    k2 = np.flatnonzero(two)
    order = np.argsort(~hm[k2], axis=1, kind="stable")[:, :2]
    h1 = np.take_along_axis(hs[k2], order, axis=1)
    q1 = np.take_along_axis(aq[k2], order, axis=1)
    ins = q1 <= qmax
    both = ins.all(axis=1)
    one = ins.any(axis=1) & ~both
    ivl = [np.sort(h1[both], axis=1)]
    if np.any(one):
        hi_in = np.where(ins[one, 0], h1[one, 0], h1[one, 1])
        hi_out = np.where(ins[one, 0], h1[one, 1], h1[one, 0])
        q_in = np.where(ins[one, 0], q1[one, 0], q1[one, 1])
        q_out = np.where(ins[one, 0], q1[one, 1], q1[one, 0])
        frac = np.clip((qmax - q_in) / np.maximum(q_out - q_in, 1e-300), 0.0, 1.0)
        h_end = hi_in + frac * (hi_out - hi_in)
        ivl.append(np.sort(np.stack([hi_in, h_end], axis=1), axis=1))
    iv = [np.concatenate(ivl)]
    hm = hm & (aq <= qmax)
    four = (cnt == 4) & np.all(aq <= qmax, axis=1)
    if np.any(four):  # saddle: pair bottom-right and top-left (either pairing is within the cell)
        iv.append(
            np.stack(
                [np.minimum(hs[four, 0], hs[four, 1]), np.maximum(hs[four, 0], hs[four, 1])], axis=1
            )
        )
        iv.append(
            np.stack(
                [np.minimum(hs[four, 2], hs[four, 3]), np.maximum(hs[four, 2], hs[four, 3])], axis=1
            )
        )
    # reject cells whose crossings disagree wildly (a branch cut of the last division, not a contour)
    ivs = np.concatenate(iv)
    ivs = ivs[np.isfinite(ivs).all(axis=1) & (ivs[:, 1] - ivs[:, 0] < math.pi / 2)]
    allq = np.concatenate([pts[k][hm[:, k]] for k in range(4)])
    allh = np.concatenate([hs[hm[:, k], k] for k in range(4)])
    worst = float(max((r.max() for r in resid), default=0.0))
    if allq.shape[0] > keep:
        pick = np.linspace(0, allq.shape[0] - 1, keep).astype(int)
        allq, allh = allq[pick], allh[pick]
    return ivs, allq, allh, worst


def _refine_edge(divs, base, target, oc, a0, a1, b0, b1, fa, fb, br, iters: int = 3):  # type: ignore[no-untyped-def]
    """Regula falsi along grid edges; returns t, heading, full angles (K, m) and |position residual|."""
    m = len(divs)
    last = divs[-1]
    ta = np.zeros_like(fa)
    tb = np.ones_like(fa)
    fa_, fb_ = fa.copy(), fb.copy()
    den = np.where(fa_ - fb_ == 0, 1.0, fa_ - fb_)
    t = np.clip(fa_ / den, 0.0, 1.0)

    def state(t):  # type: ignore[no-untyped-def]
        a = a0 + t * (a1 - a0)
        b = b0 + t * (b1 - b0)
        ey = np.full(t.shape, base[0])
        ez = np.full(t.shape, base[1])
        psi = np.zeros(t.shape)
        for i, d in enumerate(divs[: m - 3]):
            ey, ez, psi = _advance(d, ey, ez, psi, oc[:, i])
        ey, ez, psi = _advance(divs[m - 3], ey, ez, psi, a)
        ey, ez, psi = _advance(divs[m - 2], ey, ez, psi, b)
        return a, b, ey, ez, psi

    for _ in range(iters):
        _, _, ey, ez, psi = state(t)
        ft, _, _, _ = _last_residual(last, target[0], target[1], ey, ez, psi, br)
        left = (ft > 0) == (fa_ > 0)
        ta = np.where(left, t, ta)
        fa_ = np.where(left, ft, fa_)
        tb = np.where(left, tb, t)
        fb_ = np.where(left, fb_, ft)
        den = np.where(fa_ - fb_ == 0, 1.0, fa_ - fb_)
        t = np.clip(ta + (tb - ta) * fa_ / den, ta, tb)
    a, b, ey, ez, psi = state(t)
    ft, qlast, _, _ = _last_residual(last, target[0], target[1], ey, ez, psi, br)
    heading = psi + last.turn(qlast)
    q = np.concatenate([oc, a[:, None], b[:, None], qlast[:, None]], axis=1)
    # the position residual of the refined point: |F| (the last division is solved exactly in direction)
    return t, heading, q, np.abs(ft)


def _analytic_3r(
    divs: Sequence[Division],
    base: tuple[float, float],
    target: tuple[float, float],
    n_headings: int,
) -> tuple[FloatArray, float, FloatArray, FloatArray]:
    """Heading sweep with closed-form 3R inverse kinematics (three one-joint divisions)."""
    l1, l2, l3 = divs[0].links_m[0], divs[1].links_m[0], divs[2].links_m[0]
    lims = np.array([d.qmax_rad for d in divs])

    def ik(phi: FloatArray) -> tuple[FloatArray, FloatArray]:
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
                "method 'analytic' needs exactly three one-joint divisions (a 3-joint RTR)"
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


# ---- m >= 4: marching hypercubes over all but the last division ---------------------------------


def _state_residual(divs: Sequence[Division], base, target, q: FloatArray, br: int):  # type: ignore[no-untyped-def]
    """For angles q (..., m−1) of all but the last division: F, last angle, valid, delta, heading before."""
    ey = np.full(q.shape[:-1], base[0])
    ez = np.full(q.shape[:-1], base[1])
    psi = np.zeros(q.shape[:-1])
    for i, d in enumerate(divs[:-1]):
        ey, ez, psi = _advance(d, ey, ez, psi, q[..., i])
    f, ql, valid, delta = _last_residual(divs[-1], target[0], target[1], ey, ez, psi, br)
    return f, ql, valid, delta, psi


def _contour_nd(
    divs: Sequence[Division],
    base: tuple[float, float],
    target: tuple[float, float],
    res: float,
    outer_res: float,
    keep: int = 64,
    progress: Progress = None,
) -> tuple[FloatArray, float, FloatArray, FloatArray]:
    """Heading intervals for m >= 4 divisions.

    The residual F is sampled on a grid over the first m−1 angles (``outer_res`` for the
    first m−3, ``res`` for the next two). Every grid cell (a hypercube) that F changes sign
    in holds a piece of the solution manifold; the headings at the refined crossings on the
    cell's edges bound that piece's heading range from inside, so the cell contributes
    ``[min, max]`` of them. Neighbouring cells share edges, so their intervals chain.
    """
    m = len(divs)
    d = m - 1
    last = divs[-1]
    grids = [_grid(dv.qmax_rad, outer_res) for dv in divs[: m - 3]] + [
        _grid(dv.qmax_rad, res) for dv in divs[m - 3 : m - 1]
    ]
    shape = tuple(g.size for g in grids)
    total = int(np.prod(shape))
    if total > MAX_GRID_POINTS:
        raise CommandError(
            f"the dexterity grid has {total:.3g} points (resolution {math.degrees(res):g}°, outer "
            f"{math.degrees(outer_res):g}°); the limit is {MAX_GRID_POINTS:.3g}: give a coarser resolution"
        )
    # chunks over the first two axes, overlapping by one grid line so every cell is seen once
    budget = 1_000_000
    rest2 = int(np.prod(shape[2:]))
    c1 = shape[1] if shape[1] * rest2 * 2 <= budget else max(2, budget // (2 * max(rest2, 1)))
    c0 = max(2, budget // (c1 * max(rest2, 1)))
    s0s = list(range(0, shape[0] - 1, c0 - 1))
    s1s = list(range(0, shape[1] - 1, c1 - 1))
    chunks = [(a, b) for a in s0s for b in s1s]
    intervals: list[FloatArray] = []
    sols: list[FloatArray] = []
    sol_h: list[FloatArray] = []
    worst = 0.0
    for ci, (s0, s1) in enumerate(chunks):
        sub = [grids[0][s0 : s0 + c0], grids[1][s1 : s1 + c1], *grids[2:]]
        mesh = np.stack(np.meshgrid(*sub, indexing="ij"), axis=-1)  # (n0c, ..., d)
        for br in _branches(last):
            f, _, valid, delta, _ = _state_residual(divs, base, target, mesh, br)
            acc: list[FloatArray] | None = None
            for k in range(d):
                sl0 = [slice(None)] * d
                sl1 = [slice(None)] * d
                sl0[k] = slice(0, -1)
                sl1[k] = slice(1, None)
                t0, t1 = tuple(sl0), tuple(sl1)
                e = (
                    valid[t0]
                    & valid[t1]
                    & ((f[t0] > 0) != (f[t1] > 0))
                    & (np.abs(delta[t0] - delta[t1]) < math.pi / 2)
                )
                # per edge: inside crossings (heading, |q_last|) for min and max; the outside
                # crossing nearest the limit (|q_last|, heading)
                arr = [
                    np.full(e.shape, np.inf),
                    np.zeros(e.shape),
                    np.full(e.shape, -np.inf),
                    np.zeros(e.shape),
                    np.full(e.shape, np.inf),
                    np.zeros(e.shape),
                ]
                idx = np.nonzero(e)
                if idx[0].size:
                    p0 = mesh[t0][idx]
                    p1 = mesh[t1][idx]
                    q, hd, rr, ok = _refine_nd(
                        divs, base, target, p0, p1, f[t0][idx], f[t1][idx], br
                    )
                    aq = np.abs(q[:, -1])
                    arr[0][idx] = np.where(ok, hd, np.inf)
                    arr[1][idx] = aq
                    arr[2][idx] = np.where(ok, hd, -np.inf)
                    arr[3][idx] = aq
                    arr[4][idx] = np.where(ok, np.inf, aq)
                    arr[5][idx] = hd
                    if np.any(ok):
                        worst = max(worst, float(rr[ok].max()))
                        qk, hk = q[ok], hd[ok]
                        if qk.shape[0] > keep:
                            pick = np.linspace(0, qk.shape[0] - 1, keep).astype(int)
                            qk, hk = qk[pick], hk[pick]
                        sols.append(qk)
                        sol_h.append(hk)
                # reduce the edges along k to the cells: pairwise over every other axis
                for j in range(d):
                    if j == k:
                        continue
                    a0 = [slice(None)] * d
                    a1 = [slice(None)] * d
                    a0[j] = slice(0, -1)
                    a1[j] = slice(1, None)
                    arr = _reduce_pair([x[tuple(a0)] for x in arr], [x[tuple(a1)] for x in arr])
                acc = arr if acc is None else _reduce_pair(acc, arr)
            assert acc is not None
            cmin, qmin_c, cmax, qmax_c, qo, ho = acc
            # a piece of the manifold leaves the last division's range inside the cell: interpolate
            # the heading to |q_last| = qmax between the extreme inside crossing and that outside one
            lim = last.qmax_rad
            has = np.isfinite(cmin) & np.isfinite(qo)
            up = has & (ho > cmax)
            dn = has & (ho < cmin)
            fu = np.clip((lim - qmax_c) / np.maximum(qo - qmax_c, 1e-300), 0.0, 1.0)
            fd = np.clip((lim - qmin_c) / np.maximum(qo - qmin_c, 1e-300), 0.0, 1.0)
            with np.errstate(invalid="ignore"):
                cmax = np.where(up, cmax + fu * (ho - cmax), cmax)
                cmin = np.where(dn, cmin + fd * (ho - cmin), cmin)
            good = np.isfinite(cmin) & np.isfinite(cmax) & (cmax - cmin < math.pi / 2)
            if np.any(good):
                intervals.append(np.stack([cmin[good], cmax[good]], axis=1))
        if progress is not None:
            progress(ci + 1, len(chunks))
    if not intervals:
        return np.zeros((0, 2)), 0.0, np.zeros((0, m)), np.zeros(0)
    return (
        merge_circle(np.concatenate(intervals)),
        worst,
        np.concatenate(sols),
        np.concatenate(sol_h),
    )


def _reduce_pair(x: list[FloatArray], y: list[FloatArray]) -> list[FloatArray]:
    """Combine two edge summaries: min heading (+|q|), max heading (+|q|), nearest outside (|q|, heading)."""
    a = x[0] <= y[0]
    b = x[2] >= y[2]
    c = x[4] <= y[4]
    return [
        np.where(a, x[0], y[0]),
        np.where(a, x[1], y[1]),
        np.where(b, x[2], y[2]),
        np.where(b, x[3], y[3]),
        np.where(c, x[4], y[4]),
        np.where(c, x[5], y[5]),
    ]


def _refine_nd(divs, base, target, p0, p1, fa, fb, br, iters: int = 12):  # type: ignore[no-untyped-def]
    """Illinois regula falsi on the segments p0–p1 (K, m−1): angles (K, m), heading, |F|, within limits."""
    ta = np.zeros(fa.shape)
    tb = np.ones(fa.shape)
    fa_, fb_ = fa.copy(), fb.copy()
    side = np.zeros(fa.shape, dtype=np.int8)
    t = np.clip(fa_ / np.where(fa_ == fb_, 1.0, fa_ - fb_), 0.0, 1.0)
    for _ in range(iters):
        ft = _state_residual(divs, base, target, p0 + t[:, None] * (p1 - p0), br)[0]
        left = (ft > 0) == (fa_ > 0)
        # Illinois: halve the stale end's value when the same end is kept twice
        fb_ = np.where(left & (side == 1), 0.5 * fb_, fb_)
        fa_ = np.where(~left & (side == -1), 0.5 * fa_, fa_)
        side = np.where(left, 1, -1).astype(np.int8)
        ta, fa_ = np.where(left, t, ta), np.where(left, ft, fa_)
        tb, fb_ = np.where(left, tb, t), np.where(left, fb_, ft)
        t = np.clip(ta + (tb - ta) * fa_ / np.where(fa_ == fb_, 1.0, fa_ - fb_), ta, tb)
    p = p0 + t[:, None] * (p1 - p0)
    f, ql, _, _, psi = _state_residual(divs, base, target, p, br)
    heading = psi + divs[-1].turn(ql)
    ok = np.abs(ql) <= divs[-1].qmax_rad
    return np.concatenate([p, ql[:, None]], axis=1), heading, np.abs(f), ok


# ---- dexterity over division ratios -------------------------------------------------------------

#: The target used for the paper's dexterity-over-divisions analyses. The paper does not give its
#: "target 3"; this one is reconstructed (docs/workspace.md, "Target"): of a scan of targets
#: (x = 0, y and z on a 5 mm then 1 mm grid in planar-6's workspace) it best matches the paper's two
#: stated facts for three continuous divisions — max D_p 21.85 % at ratios about 0.33:0.47:0.20 —
#: with 22.8 % at 0.347:0.480:0.173 (D_p 20.58 % at 0.33:0.47:0.20 itself).
PAPER_TARGET_M = (0.0, -0.05, 0.0)


def _default_res(m: int) -> tuple[float, float]:
    """(inner, outer) grid resolution in degrees by the number of divisions."""
    return (0.5, 6.0) if m <= 3 else (4.0, 8.0)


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


# ---- figures --------------------------------------------------------------------------------------


def backbone_yz(
    divs: Sequence[Division], d3: float, q: FloatArray, samples_per_arc: int = 24
) -> FloatArray:
    """Centre line (P, 2) in (y, z) from the base through every joint (or along every arc) to the tip."""
    pts = [(0.0, 0.0), (0.0, d3)]
    ey, ez, psi = 0.0, d3, 0.0
    for d, qi in zip(divs, q, strict=True):
        if d.kind == "arc":
            for u in np.linspace(0, 1, samples_per_arc)[1:]:
                part = Division("arc", d.qmax_rad, length_m=d.length_m * u)
                cy, cz = part.chord(np.array(qi * u))
                c, s = math.cos(psi), math.sin(psi)
                pts.append((ey + c * float(cy) - s * float(cz), ez + s * float(cy) + c * float(cz)))
            cy, cz = d.chord(np.array(qi))
            c, s = math.cos(psi), math.sin(psi)
            ey, ez = ey + c * float(cy) - s * float(cz), ez + s * float(cy) + c * float(cz)
            psi += float(qi)
        else:
            for ell in d.links_m:
                psi += float(qi)
                ey, ez = ey - ell * math.sin(psi), ez + ell * math.cos(psi)
                pts.append((ey, ez))
    return np.array(pts)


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


# ---- spatial: the service ball ----------------------------------------------------------------------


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
    """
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
