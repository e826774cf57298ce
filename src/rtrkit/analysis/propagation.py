"""Cell propagation of a workspace from the distal joint to the base (the paper's lemma).

``W_{n-1} = ∪_θ T(θ) W_n``: the set of tip positions is propagated as a set of occupied grid
cells, one stage per segment (one joint for an RTR; all joints of a TDR segment at one common
angle), with ``p_{n−1} = R_n(θ) p_n + off_n e_z`` (``off_1 = d3``, ``off_n = L``).

For a set ``A`` and a connected parameter range ``[lo, hi]``,
``∪_θ M(θ) A = M(lo) A ∪ ∪_θ M(θ) ∂A``, so a stage sweeps only the *boundary* cells of ``A``
(their exact reachable points, one per sub-cell) and adds the rigidly moved copy ``M(lo) A``
by inverse lookup (no holes). The angular sampling ``Δθ = (h / 2) / Σ_j ρ_j`` moves every
point by at most half a cell per sample, so the trace of a swept point skips no cell.

This module holds the chain description, :func:`propagate` and its sweep kernels;
:mod:`rtrkit.analysis.workspace` (which re-exports these names) measures the result,
cross-checks it by sampling and compares robots. Coordinates: planar robots work in the
base y-z plane (rasters indexed (y, z)); spatial rasters are indexed (x, y, z).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rtrkit.analysis.cells import (
    BoolArray,
    CellSet,
    FloatArray,
    IntArray,
    _cellset_from_keys,
    _face_boundary,
    _ravel,
)
from rtrkit.model.errors import CommandError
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
