"""Reachable workspace of RTRs and TDRs: area (planar) and volume (spatial) on a grid.

Algorithm (the paper's lemma, ``W_{n-1} = ∪_θ T(θ) W_n``): the set of tip positions
is propagated from the distal joint to the base as a set of occupied grid cells.

* Stage ``b → a−1`` applies the one-parameter family of rigid motions of a segment
  (one joint for an RTR; all joints of a TDR segment at one common angle):
  ``p_{n−1} = R_n(θ) p_n + off_n e_z`` with ``off_1 = d3`` and ``off_n = L``.
* For a set ``A`` and a connected parameter range ``[lo, hi]``,
  ``∪_θ M(θ) A = M(lo) A ∪ ∪_θ M(θ) ∂A``: follow ``θ' ↦ M(θ')⁻¹ x`` from the θ that
  reaches ``x`` back to ``lo``; either it ends inside ``A`` or it crosses ``∂A``. So a
  stage only has to sweep the *boundary* cells of ``A`` (``~perimeter / h`` of them,
  not ``~area / h²``) and to add the rigidly moved copy ``M(lo) A`` (mapped by inverse
  lookup, which leaves no holes).
* The angular sampling of a stage follows from the grid step: a point at distance
  ``ρ`` from a joint axis moves ``ρ Δθ`` per sample, so ``Δθ = (h / 2) / Σ_j ρ_j``
  (sum over the joints of the segment) moves every point by at most half a cell per
  sample; consecutive samples fall in the same or a neighbouring cell, and the trace
  of each swept point skips no cell.
* Boundary cells carry exact reachable points (one per half-cell), not cell centres,
  so the rounding of one stage does not accumulate into the next.

The measure is the number of occupied cells times ``h²`` (or ``h³``): the area of
the cells that meet the workspace, which overestimates the area by about
``perimeter · h · 2/π`` and converges linearly in ``h``. ``converge=`` halves the
step until the measure changes by less than the given fraction and reports the
Richardson extrapolation ``2 A(h/2) − A(h)`` beside the finest measure.

:func:`sample_workspace` is the independent brute-force cross-check: tip positions of
random (seeded) configurations through :func:`rtrkit.model.kinematics.tip_pose_batch`,
binned on the same global lattice (cell ``floor(p / h)`` in the base frame).

Coordinates: planar robots (all x-joints) work in the base y-z plane; their rasters are
indexed (y, z). Spatial rasters are indexed (x, y, z).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtrkit.analysis.cells import (
    BoolArray,
    CellSet,
    FloatArray,
    IntArray,
    _cellset_from_keys,
    _face_boundary,
    _ravel,
    overlap_cells,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import joint_angles_from_segments, tip_pose_batch
from rtrkit.model.robot import Robot

Progress = Callable[[int, int], None] | None

#: Points handled per vectorised chunk (memory: ~ 8 · d · CHUNK bytes per array).
CHUNK_POINTS = 1_500_000


# ---- chain description in the plane / space ---------------------------------------------------


@dataclass(frozen=True)
class _Chain:
    dim: int  # 2: planar (y, z) [or (x, z) for all-y robots]; 3: spatial (x, y, z)
    axis: IntArray  # (n,) 0 x, 1 y
    offset: FloatArray  # (n,) off_n: d3 for joint 1, L after
    tip: FloatArray  # (dim,) tip point in frame N
    limit: FloatArray  # (n,)
    plane: str


def _chain(robot: Robot) -> _Chain:
    n = robot.n_joints
    off = np.full(n, robot.pitch_m)
    off[0] = robot.d3
    if robot.is_planar:
        dim = 2
        plane = "y-z" if robot.axis_index[0] == 0 else "x-z"
        tip = np.array([0.0, robot.tip_offset_m])
    else:
        dim = 3
        plane = "x-y-z"
        tip = np.array([0.0, 0.0, robot.tip_offset_m])
    return _Chain(dim, np.asarray(robot.axis_index), off, tip, np.asarray(robot.limit_rad), plane)


def _rotations(chain: _Chain, joint: int, theta: FloatArray) -> FloatArray:
    """R_joint(θ) for a batch of angles: (K, dim, dim)."""
    c, s = np.cos(theta), np.sin(theta)
    k = theta.shape[0]
    if chain.dim == 2:
        r = np.empty((k, 2, 2))
        sign = 1.0 if chain.axis[joint] == 0 else -1.0  # Rot_y in (x, z): x' = c x + s z
        r[:, 0, 0] = c
        r[:, 0, 1] = -sign * s
        r[:, 1, 0] = sign * s
        r[:, 1, 1] = c
        return r
    r = np.zeros((k, 3, 3))
    if chain.axis[joint] == 0:
        r[:, 0, 0] = 1.0
        r[:, 1, 1] = c
        r[:, 1, 2] = -s
        r[:, 2, 1] = s
        r[:, 2, 2] = c
    else:
        r[:, 1, 1] = 1.0
        r[:, 0, 0] = c
        r[:, 0, 2] = s
        r[:, 2, 0] = -s
        r[:, 2, 2] = c
    return r


def _segment_motion(
    chain: _Chain, joints: Sequence[int], theta: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Rigid motions of a segment (joints a..b): frame b -> frame a−1.

    theta: (K,) one angle for every joint of the segment, or (K, len(joints)) one per joint.
    Returns R (K, dim, dim) and t (K, dim) with ``p_{a−1} = R p_b + t``.
    """
    k = theta.shape[0]
    d = chain.dim
    per_joint = (
        theta.reshape(k, -1) if theta.ndim == 2 else np.repeat(theta[:, None], len(joints), 1)
    )
    rot = np.broadcast_to(np.eye(d), (k, d, d)).copy()
    trans = np.zeros((k, d))
    ez = np.zeros(d)
    ez[-1] = 1.0
    for i, j in enumerate(joints):  # proximal to distal: p_{j-1} = R_j p_j + off_j e_z
        trans = trans + chain.offset[j] * rot @ ez
        rot = rot @ _rotations(chain, j, per_joint[:, i])
    return rot, trans


def _segments_of(robot: Robot) -> list[list[int]]:
    if robot.segments is None:
        return [[j] for j in range(robot.n_joints)]
    out: list[list[int]] = []
    start = 0
    for s in robot.segments:
        out.append(list(range(start, start + s)))
        start += s
    return out


# ---- propagation -------------------------------------------------------------------------------


@dataclass(frozen=True)
class StageInfo:
    joints: tuple[int, ...]  # 1-based joints of the stage
    angle_samples: int
    boundary_points: int
    cells: int


def propagate(
    robot: Robot,
    step_m: float,
    *,
    progress: Progress = None,
    sub: int = 2,
    sample_fraction: float = 0.5,
    ranges_rad: FloatArray | None = None,
) -> tuple[CellSet, list[StageInfo]]:
    """Occupied cells of the workspace by the distal-to-base lemma (see module doc).

    ``sub``: boundary points are kept one per ``step / sub`` sub-cell; ``sample_fraction``:
    the largest displacement of any point between angle samples, in cells. ``ranges_rad``:
    (n, 2) per-joint angle ranges ``[lo, hi]`` replacing ``±limit`` (a locked joint has
    ``lo == hi``: its stage is one rigid motion); a TDR segment takes, per axis group, the
    intersection of its joints' ranges.

    A spatial TDR segment has two angles (x group, y group): its stage is the
    two-parameter family ``M(a, b)``; applying the lemma once per parameter,
    ``∪_{a,b} M(a, b) A = M(lo_a, lo_b) A ∪ ∪_{a,b} M(a, b) ∂A``, so the stage sweeps the
    boundary points over the grid of both angles (each sampled so that no point moves
    more than ``sample_fraction`` cells per sample) and adds one moved copy.
    """
    _check_step(robot, step_m)
    chain = _chain(robot)
    rng_ = _joint_ranges(robot, ranges_rad)
    h = float(step_m)
    d = chain.dim
    pts = chain.tip[None, :].copy()  # exact reachable points of the current set (frame b)
    cur = _cellset_from_keys(np.floor(pts / h).astype(np.int64), h, d)
    segs = _segments_of(robot)
    # reach_j: upper bound on the distance from joint j's axis to the tip
    reach = np.array(
        [chain.offset[j + 1 :].sum() + robot.tip_offset_m for j in range(robot.n_joints)]
    )
    # the stages' angle grids (distal first); a stage with one sample (locked) is a fixed rigid
    # motion F and is merged into a neighbouring free stage (M ↦ F ∘ M for its distal free
    # neighbour, M ↦ M ∘ F when it is the most distal): the union over θ of a continuous family
    # is swept the same way, and a lone rigid copy of a raster would lose cells to rounding
    stages = []
    for joints in reversed(segs):
        groups = [[j for j in joints if chain.axis[j] == g] for g in (0, 1)]
        groups = [g for g in groups if g]
        grids = []
        for g in groups:
            lo = float(rng_[g, 0].max())
            hi = float(rng_[g, 1].min())
            if hi < lo:
                raise CommandError(
                    f"{robot.name}: joints {[j + 1 for j in g]} share one angle but their ranges "
                    "do not overlap"
                )
            grids.append((g, lo, hi))
        stages.append((joints, grids))
    fixed = [all(lo == hi for _, lo, hi in gr) for _, gr in stages]
    info: list[StageInfo] = []
    done = 0
    i = 0
    while i < len(stages):
        # the free stage i (or the first stage if all are fixed), with the fixed ones before it
        # (more distal: applied first) and after it (more proximal: applied last)
        start = i
        while i < len(stages) - 1 and fixed[i]:
            i += 1
        end = i + 1
        while end < len(stages) and fixed[end]:
            end += 1
        d_rot = np.eye(d)[None]
        d_trans = np.zeros((1, d))
        for k_ in range(start, i):  # fixed distal stages: p' = R p + t composed
            r_, t_ = _fixed_motion(chain, stages[k_])
            d_rot, d_trans = r_ @ d_rot, (r_ @ d_trans[..., None])[..., 0] + t_
        joints, grids = stages[i]
        moved = pts @ d_rot[0].T + d_trans[0]
        axes_ = []
        for g, lo, hi in grids:
            if len(joints) == 1:
                rho = float(np.sqrt((moved**2).sum(axis=1)).max())
            else:
                rho = float(reach[g].sum())
            dtheta = sample_fraction * h / max(rho, 1e-300)
            k = 1 if hi == lo else max(2, math.ceil((hi - lo) / dtheta) + 1)
            axes_.append(np.linspace(lo, hi, k))
        mesh = np.stack(np.meshgrid(*axes_, indexing="ij"), axis=-1).reshape(-1, len(axes_))
        theta = np.empty((mesh.shape[0], len(joints)))
        for gi, (g, _, _) in enumerate(grids):
            for j in g:
                theta[:, joints.index(j)] = mesh[:, gi]
        rot, trans = _segment_motion(chain, joints, theta)
        rot, trans = rot @ d_rot, (rot @ d_trans[0][:, None])[..., 0] + trans
        for k_ in range(i + 1, end):  # fixed proximal stages
            r_, t_ = _fixed_motion(chain, stages[k_])
            rot, trans = r_ @ rot, (r_ @ trans[..., None])[..., 0] + t_
        cur, pts = _sweep(cur, pts, rot, trans, h, sub)
        for k_ in range(start, end):
            info.append(
                StageInfo(
                    tuple(j + 1 for j in stages[k_][0]),
                    mesh.shape[0] if k_ == i else 1,
                    int(pts.shape[0]),
                    cur.cells,
                )
            )
            done += 1
            if progress is not None:
                progress(done, len(segs))
        i = end
    return cur, info


def _fixed_motion(chain: _Chain, stage) -> tuple[FloatArray, FloatArray]:  # type: ignore[no-untyped-def]
    """(1, d, d), (1, d): the rigid motion of a stage whose angles are all fixed."""
    joints, grids = stage
    theta = np.empty((1, len(joints)))
    for g, lo, _ in grids:
        for j in g:
            theta[0, joints.index(j)] = lo
    return _segment_motion(chain, joints, theta)


def _joint_ranges(robot: Robot, ranges_rad: FloatArray | None) -> FloatArray:
    """(n, 2) angle ranges: ``±limit`` by default; given ranges must lie within the limits."""
    lim = np.asarray(robot.limit_rad, dtype=float)
    if ranges_rad is None:
        return np.stack([-lim, lim], axis=1)
    r = np.asarray(ranges_rad, dtype=float)
    if r.shape != (robot.n_joints, 2) or not np.all(np.isfinite(r)):
        raise CommandError(f"joint ranges have shape {r.shape}; expected ({robot.n_joints}, 2)")
    tol = 1e-12
    for j in range(robot.n_joints):
        lo, hi = r[j]
        if lo > hi or lo < -lim[j] - tol or hi > lim[j] + tol:
            raise CommandError(
                f"joint {j + 1}: range [{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg must lie "
                f"in its limits [{-math.degrees(lim[j]):.6g}, {math.degrees(lim[j]):.6g}] deg"
            )
    return np.clip(r, -lim[:, None], lim[:, None])


SUPERCOVER = False
ERODE_BULK = True


def _sweep(
    a: CellSet, pts: FloatArray, rot: FloatArray, trans: FloatArray, h: float, sub: int
) -> tuple[CellSet, FloatArray]:
    """One stage: cells of ``∪_k M_k A`` and exact points on its boundary cells."""
    d = a.dim
    k = rot.shape[0]
    m = pts.shape[0]
    per = max(1, CHUNK_POINTS // max(m, 1))

    def chunks(overlap: int = 0, flat: bool = True):  # type: ignore[no-untyped-def]
        # x_i = Σ_j R_ij p_j + t_i, as (k, m) outer products (faster than einsum here);
        # ``overlap`` repeats the next angle sample so consecutive pairs span the chunks
        for lo in range(0, k, per):
            r = rot[lo : lo + per + overlap]
            t = trans[lo : lo + per + overlap]
            comps = []
            for i in range(d):
                xi = np.multiply.outer(r[:, i, 0], pts[:, 0])
                for j in range(1, d):
                    xi += np.multiply.outer(r[:, i, j], pts[:, j])
                xi += t[:, i, None]
                comps.append(xi.ravel() if flat else xi)
            yield comps

    moved, origin, shape = _sweep_box(a, pts, rot, trans, h)
    occ = np.zeros(tuple(int(v) for v in shape), dtype=bool)
    flat = occ.reshape(-1)
    strides = np.array([int(np.prod(shape[i + 1 :])) for i in range(d)], dtype=np.int64)

    def lin(comps):  # type: ignore[no-untyped-def]
        idx = np.zeros(comps[0].shape[0], dtype=np.int64)
        for i in range(d):
            idx += (np.floor(comps[i] * (1.0 / h)).astype(np.int64) - origin[i]) * strides[i]
        return idx

    _add_bulk_copy(a, rot[0], trans[0], moved, h, occ, origin)
    # trace the boundary points: every sample's cell, and between consecutive samples (at most
    # half a cell apart) the cells that the chord crosses (a "supercover": no cell is skipped)
    inv_h = 1.0 / h
    for comps in chunks(overlap=1, flat=False):
        cells = [np.floor(c * inv_h).astype(np.int64) for c in comps]  # (kc, m) each
        idx = np.zeros(cells[0].shape, dtype=np.int64)
        for i in range(d):
            idx += (cells[i] - origin[i]) * strides[i]
        flat[idx.ravel()] = True
        if cells[0].shape[0] >= 2 and SUPERCOVER:
            _mark_supercover(comps, cells, h, origin, strides, flat)
    bnd = _face_boundary(occ).reshape(-1)
    # exact points on boundary cells, one per sub-cell
    keep: list[FloatArray] = []
    for comps in chunks():
        sel = bnd[lin(comps)]
        xs = np.stack([c[sel] for c in comps], axis=1)
        if xs.shape[0]:
            _, first = np.unique(
                _ravel(np.floor(xs * (sub / h)).astype(np.int64)), return_index=True
            )
            keep.append(xs[first])
    if keep:
        allx = np.concatenate(keep)
        _, first = np.unique(_ravel(np.floor(allx * (sub / h)).astype(np.int64)), return_index=True)
        allx = allx[first]
    else:
        allx = np.zeros((0, d))
    # boundary cells reached only by the bulk copy: their centres stand in
    hit_cells = np.zeros_like(bnd)
    if allx.shape[0]:
        hit_cells[lin([allx[:, i] for i in range(d)])] = True
    missing = np.flatnonzero(bnd & ~hit_cells)
    if missing.shape[0]:
        mi = np.stack(np.unravel_index(missing, occ.shape), axis=1)
        allx = np.concatenate([allx, (mi + origin + 0.5) * h])
    return CellSet(h, tuple(int(v) for v in origin), occ), allx


def _sweep_box(
    a: CellSet, pts: FloatArray, rot: FloatArray, trans: FloatArray, h: float
) -> tuple[FloatArray, IntArray, IntArray]:
    """Corners of A's bounding box moved by the first motion, and the lattice origin and
    shape of a raster that holds every moved copy of A."""
    d = a.dim
    m = pts.shape[0]
    # bounding box: |R p + t − t| = |p| for a pure rotation; in general |x| <= |t| + |p|
    alo, ahi = a.bbox_m()
    corners = (
        np.array(np.meshgrid(*[[alo[i], ahi[i]] for i in range(d)], indexing="ij")).reshape(d, -1).T
    )
    moved = corners @ rot[0].T + trans[0]
    rho = float(np.sqrt((pts**2).sum(axis=1)).max()) if m else 0.0
    tlo = trans.min(axis=0) - rho - h
    thi = trans.max(axis=0) + rho + h
    rigid = np.allclose(trans, trans[0])
    if not rigid:  # moving translation (TDR segment): bound the sweep by the maximum reach
        tn = float(np.sqrt((trans**2).sum(axis=1)).max())
        tlo = np.minimum(tlo, -(tn + rho) - h)
        thi = np.maximum(thi, tn + rho + h)
    lo_m = np.minimum(tlo, moved.min(axis=0))
    hi_m = np.maximum(thi, moved.max(axis=0))
    origin = np.floor(lo_m / h).astype(np.int64) - 1
    shape = np.floor(hi_m / h).astype(np.int64) + 2 - origin
    return moved, origin, shape


def _add_bulk_copy(
    a: CellSet,
    rot0: FloatArray,
    trans0: FloatArray,
    moved: FloatArray,
    h: float,
    occ: BoolArray,
    origin: IntArray,
) -> None:
    """Mark in ``occ`` the cells of ``M(lo) A`` (inverse lookup: no holes)."""
    d = a.dim
    # bulk: M(lo) A by inverse lookup over the moved bounding box
    mlo = np.floor(moved.min(axis=0) / h).astype(np.int64) - 1
    mhi = np.floor(moved.max(axis=0) / h).astype(np.int64) + 1
    axes = [np.arange(mlo[i], mhi[i] + 1) for i in range(d)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    src = a.occupied & ~_face_boundary(a.occupied) if ERODE_BULK else a.occupied
    for lo in range(0, grid.shape[0], CHUNK_POINTS):
        g = grid[lo : lo + CHUNK_POINTS]
        c = (g + 0.5) * h
        back = (c - trans0) @ rot0  # R^T (c - t)
        kk = np.floor(back / h).astype(np.int64) - np.array(a.origin)
        ok = np.all((kk >= 0) & (kk < np.array(a.occupied.shape)), axis=1)
        hit = np.zeros(ok.shape, dtype=bool)
        hit[ok] = src[tuple(kk[ok].T)]
        gi = g[hit] - origin
        occ[tuple(gi.T)] = True


def _mark_supercover(
    comps: list[FloatArray],
    cells: list[IntArray],
    h: float,
    origin: IntArray,
    strides: IntArray,
    flat: BoolArray,
) -> None:
    """Mark the cells that the chords between consecutive samples cross (``comps``/``cells``:
    (k, m) coordinates and cell indices per axis)."""
    d = len(comps)
    changed = [cells[i][1:] != cells[i][:-1] for i in range(d)]
    multi = np.sum(changed, axis=0) >= 2
    if not np.any(multi):
        return
    sel = np.nonzero(multi)
    p0 = [comps[i][:-1][sel] for i in range(d)]
    p1 = [comps[i][1:][sel] for i in range(d)]
    c0 = [cells[i][:-1][sel] for i in range(d)]
    c1 = [cells[i][1:][sel] for i in range(d)]
    # parameter at which the chord crosses the grid plane of each changed axis
    tcross = []
    for i in range(d):
        step_i = c1[i] - c0[i]
        plane = (np.maximum(c0[i], c1[i])) * h
        dd = p1[i] - p0[i]
        tc = np.where(step_i != 0, (plane - p0[i]) / np.where(dd == 0, 1.0, dd), np.inf)
        tcross.append(tc)
    tc_arr = np.stack(tcross, axis=1)
    order = np.argsort(tc_arr, axis=1)
    cur = np.stack(c0, axis=1)
    stepv = np.stack([c1[i] - c0[i] for i in range(d)], axis=1)
    rows = np.arange(cur.shape[0])
    for s_ in range(d - 1):  # apply the axis changes one by one in crossing order
        ax = order[:, s_]
        valid = np.isfinite(tc_arr[rows, ax])
        cur = cur.copy()
        cur[rows, ax] += np.where(valid, stepv[rows, ax], 0)
        flat[((cur - origin) * strides).sum(axis=1)] = True


def _check_step(robot: Robot, step_m: float) -> None:
    if not (step_m > 0) or not math.isfinite(step_m):
        raise CommandError(f"step {step_m} m: the grid step must be a positive length")
    reach = robot.total_length_m
    dim = 2 if robot.is_planar else 3
    cells = (2 * reach / step_m) ** dim
    if cells > 4e8:
        raise CommandError(
            f"step {step_m * 1e3:g} mm is too fine for {robot.name} (reach {reach * 1e3:.4g} mm): "
            f"~{cells:.2g} cells; use a step >= {2 * reach / 4e8 ** (1 / dim) * 1e3:.3g} mm"
        )


# ---- brute-force sampling ----------------------------------------------------------------------


def independent_angle_count(robot: Robot) -> int:
    """Independent joint-angle parameters: N for an RTR; per segment and axis group for a TDR."""
    if robot.segments is None:
        return robot.n_joints
    groups = 1 if robot.is_planar else 2
    return len(robot.segments) * groups


def _param_to_joint_angles(robot: Robot, q: FloatArray) -> FloatArray:
    """Independent parameters in [-1, 1] (..., m) -> joint angles (..., n) within the limits."""
    if robot.segments is None:
        return q * np.asarray(robot.limit_rad)
    nseg = len(robot.segments)
    seg_lim = np.array([robot.limit_rad[robot.segment_index == s].min() for s in range(nseg)])
    if robot.is_planar:
        return joint_angles_from_segments(robot, q * seg_lim)
    qs = q.reshape((*q.shape[:-1], nseg, 2)) * seg_lim[:, None]
    return joint_angles_from_segments(robot, qs)


def parameter_map(
    robot: Robot, ranges_rad: FloatArray | None = None
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Independent angles: (n,) parameter of each joint, and each parameter's (lo, hi) (m,).

    An RTR has one parameter per joint; a TDR one per segment and axis group (its joints'
    ranges intersected). ``theta = q[pmap]`` maps parameters (..., m) to joint angles.
    """
    r = _joint_ranges(robot, ranges_rad)
    if robot.segments is None:
        return np.arange(robot.n_joints), r[:, 0].copy(), r[:, 1].copy()
    key = robot.segment_index * 2 + np.asarray(robot.axis_index)
    _, pmap = np.unique(key, return_inverse=True)
    m = int(pmap.max()) + 1
    lo = np.array([r[pmap == p, 0].max() for p in range(m)])
    hi = np.array([r[pmap == p, 1].min() for p in range(m)])
    if np.any(hi < lo):
        raise CommandError(f"{robot.name}: joints that share one angle have disjoint ranges")
    return pmap.astype(np.int64), lo, hi


def sample_workspace(
    robot: Robot,
    step_m: float,
    samples: int,
    *,
    seed: int = 0,
    progress: Progress = None,
    ranges_rad: FloatArray | None = None,
) -> CellSet:
    """Brute force: ``samples`` uniform random configurations, tips binned on the lattice.

    ``ranges_rad``: (n, 2) per-joint ranges (as for :func:`propagate`); configurations are
    then drawn uniformly within them."""
    _check_step(robot, step_m)
    if samples < 1:
        raise CommandError(f"samples {samples}: give at least 1")
    rng = np.random.default_rng(seed)
    m = independent_angle_count(robot)
    pmap, plo, phi = parameter_map(robot, ranges_rad)
    cols = (
        [1, 2]
        if robot.is_planar and robot.axis_index[0] == 0
        else ([0, 2] if robot.is_planar else [0, 1, 2])
    )
    keys: list[IntArray] = []
    done = 0
    batch = 500_000
    while done < samples:
        nb = min(batch, samples - done)
        if ranges_rad is None:  # the original parametrisation (same seeds, same samples)
            q = rng.uniform(-1.0, 1.0, size=(nb, m))
            th = _param_to_joint_angles(robot, q)
        else:
            th = (plo + rng.uniform(0.0, 1.0, size=(nb, plo.size)) * (phi - plo))[:, pmap]
        pos, _ = tip_pose_batch(robot, th)
        kk = np.floor(pos[:, cols] / step_m).astype(np.int64)
        keys.append(np.unique(kk, axis=0))
        done += nb
        if progress is not None:
            progress(done, samples)
    allk = np.unique(np.concatenate(keys), axis=0)
    return _cellset_from_keys(allk, step_m, len(cols))


# ---- results -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorkspaceResult:
    """A workspace on a grid: what was measured, how, and at what step."""

    robot: str
    kind: str  # "RTR" or "TDR [3, 3]"
    dim: int  # 2 planar, 3 spatial
    plane: str  # "y-z" | "x-z" | "x-y-z"
    method: str  # "propagation" | "sampling"
    step_m: float
    cells: CellSet
    seconds: float
    samples: int | None = None
    seed: int | None = None
    stages: tuple[StageInfo, ...] = ()
    history: tuple[tuple[float, float], ...] = ()  # (step_m, measure) of each refinement
    tolerance: float | None = None
    rel_change: float | None = None
    extrapolated: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def measure(self) -> float:
        return self.cells.measure

    @property
    def measure_name(self) -> str:
        return "area_m2" if self.dim == 2 else "volume_m3"

    def summary(self) -> dict[str, Any]:
        lo, hi = self.cells.bbox_m()
        out: dict[str, Any] = {
            "robot": self.robot,
            "kind": self.kind,
            self.measure_name: self.measure,
            "step_m": self.step_m,
            "cells": self.cells.cells,
            "method": self.method,
            "coordinates": self.plane,
            "bbox_min_m": lo.tolist(),
            "bbox_max_m": hi.tolist(),
            "seconds": self.seconds,
        }
        if self.samples is not None:
            out["samples"] = self.samples
            out["seed"] = self.seed
        if self.stages:
            out["angle_samples_per_stage"] = [s.angle_samples for s in self.stages]
        if self.history:
            out["refinements"] = [{"step_m": s, self.measure_name: v} for s, v in self.history]
            out["tolerance"] = self.tolerance
            out["rel_change"] = self.rel_change
            out[self.measure_name.replace("_m", "_extrapolated_m")] = self.extrapolated
        return out


def _kind(robot: Robot) -> str:
    return "RTR" if robot.segments is None else f"TDR {list(robot.segments)}"


def workspace(
    robot: Robot,
    step_m: float,
    *,
    method: str = "auto",
    samples: int = 2_000_000,
    seed: int = 0,
    converge: float | None = None,
    max_refinements: int = 4,
    progress: Progress = None,
    ranges_rad: FloatArray | None = None,
    label: str | None = None,
) -> WorkspaceResult:
    """The workspace of ``robot`` on a grid of step ``step_m``.

    method: "propagation" (the lemma; a spatial TDR segment's two angles by the two-parameter
    stage), "sampling" (brute force, ``samples`` configurations with ``seed``), or "auto"
    (= propagation). ``converge``: halve the step (up to ``max_refinements`` times) until the
    measure changes by less than this fraction; the result is the finest grid, with the
    history and the Richardson estimate ``2 M(h/2) − M(h)``. ``ranges_rad``: (n, 2)
    per-joint ranges (locked joints: ``lo == hi``; see :mod:`rtrkit.analysis.confined`);
    ``label`` is appended to the result's kind.
    """
    if method == "auto":
        method = "propagation"
    if method not in ("propagation", "sampling"):
        raise CommandError(f"method {method!r} is unknown; valid: auto, propagation, sampling")
    if converge is not None and not (0 < converge < 1):
        raise CommandError(f"converge {converge}: give a fraction in (0, 1), e.g. 0.005")

    def once(h: float) -> tuple[CellSet, list[StageInfo], float]:
        t0 = time.perf_counter()
        if method == "propagation":
            cs, st = propagate(robot, h, progress=progress, ranges_rad=ranges_rad)
        else:
            cs = sample_workspace(
                robot, h, samples, seed=seed, progress=progress, ranges_rad=ranges_rad
            )
            st = []
        return cs, st, time.perf_counter() - t0

    h = float(step_m)
    cs, st, sec = once(h)
    history = [(h, cs.measure)]
    rel = None
    extrap = None
    total = sec
    if converge is not None:
        for _ in range(max_refinements):
            h /= 2
            cs2, st2, sec2 = once(h)
            total += sec2
            prev = history[-1][1]
            history.append((h, cs2.measure))
            rel = abs(cs2.measure - prev) / max(cs2.measure, 1e-300)
            extrap = 2 * cs2.measure - prev
            cs, st = cs2, st2
            if rel < converge:
                break
    return WorkspaceResult(
        robot=robot.name,
        kind=_kind(robot) + (f", {label}" if label else ""),
        dim=cs.dim,
        plane=_chain(robot).plane,
        method=method,
        step_m=h,
        cells=cs,
        seconds=total,
        samples=samples if method == "sampling" else None,
        seed=seed if method == "sampling" else None,
        stages=tuple(st),
        history=tuple(history) if converge is not None else (),
        tolerance=converge,
        rel_change=rel,
        extrapolated=extrap,
    )


@dataclass(frozen=True)
class Comparison:
    """Containment of a compared robot's workspace in the reference (RTR) workspace."""

    label: str
    result: WorkspaceResult
    fraction_of_rtr: float  # |W_other| / |W_rtr|
    inside_fraction: float  # |W_other ∩ W_rtr| / |W_other| (1 = contained)
    cells_outside: int

    def summary(self) -> dict[str, Any]:
        """The compared workspace's summary (without its bounding box) and its containment."""
        return {
            "label": self.label,
            **{
                k: v
                for k, v in self.result.summary().items()
                if k not in ("bbox_min_m", "bbox_max_m")
            },
            "fraction_of_rtr": self.fraction_of_rtr,
            "inside_fraction": self.inside_fraction,
            "cells_outside_rtr": self.cells_outside,
        }


def compare(reference: WorkspaceResult, other: WorkspaceResult, label: str) -> Comparison:
    inter = overlap_cells(reference.cells, other.cells)
    oc = other.cells.cells
    return Comparison(
        label=label,
        result=other,
        fraction_of_rtr=other.measure / max(reference.measure, 1e-300),
        inside_fraction=inter / max(oc, 1),
        cells_outside=oc - inter,
    )


def workspace_with_comparisons(
    robot: Robot,
    step_m: float,
    compared: Sequence[tuple[str, Robot]],
    *,
    method: str = "auto",
    samples: int = 2_000_000,
    seed: int = 0,
    converge: float | None = None,
    progress: Progress = None,
) -> tuple[WorkspaceResult, list[Comparison]]:
    """The workspace of ``robot`` and of each ``(label, robot)`` compared with it.

    The compared robots are computed at the reference's final step (after ``converge``) with
    the same method.
    """
    main = workspace(
        robot,
        step_m,
        method=method,
        samples=samples,
        seed=seed,
        converge=converge,
        progress=progress,
    )
    comps = []
    for label, other in compared:
        res = workspace(
            other, main.step_m, method=method, samples=samples, seed=seed, progress=progress
        )
        comps.append(compare(main, res, label))
    return main, comps


def default_step_m(robot: Robot) -> float:
    """The default grid step: 0.1 mm for a planar robot, 1 mm for a spatial one."""
    return 1e-4 if robot.is_planar else 1e-3


def parse_compare(robot: Robot, spec: str) -> Robot:
    """``tdr:3,3`` -> the TDR of ``robot`` with segments [3, 3]; ``rtr`` -> the RTR."""
    s = spec.strip().lower()
    if s == "rtr":
        return robot.as_rtr()
    if not s.startswith("tdr:"):
        raise CommandError(f"--compare {spec!r}: give tdr:3,3 (joints per segment) or rtr")
    try:
        segs = [int(v) for v in s[4:].split(",") if v.strip()]
    except ValueError:
        raise CommandError(
            f"--compare {spec!r}: segment sizes must be integers, e.g. tdr:3,3"
        ) from None
    if not segs or any(v < 1 for v in segs) or sum(segs) != robot.n_joints:
        raise CommandError(
            f"--compare {spec!r}: segment sizes must be >= 1 and add up to {robot.n_joints} joints"
        )
    return robot.as_tdr(segs)


# ---- figures -----------------------------------------------------------------------------------

#: The paper's colours: mint green (RTR), red (2-segment TDR), blue (3-segment TDR).
PAPER_COLOURS = {"RTR": "#3eb489", 2: "#d62728", 3: "#1f4fd1", 1: "#7b2cbf", 4: "#ff9f1c"}


# ---- the paper's figure ------------------------------------------------------------------------
