"""The contour method: heading intervals of the configurations that reach a target.

For a chain of ``m >= 3`` divisions (:mod:`~rtrkit.analysis.divisions`) the configurations
reaching Q form an (m−2)-manifold. The first m−3 angles are gridded ("outer"); on a grid of
the next two angles (a, b) the last division is solved in closed form (arc) or from a
monotone table of its chord direction (joints), leaving one scalar residual
``F(a, b) = |Q − E| − chord``. The zero contour of F is traced by marching squares
(:func:`_contour`, m = 3 and outer samples) or marching hypercubes over all but the last
angle (:func:`_contour_nd`, m >= 4); its crossings on grid edges are refined by regula falsi
(Illinois for m >= 4), and each grid cell the contour passes through contributes the interval
between the headings of its crossings — attained, by continuity, along the contour inside the
cell. Where the last division's angle leaves its range inside a cell, the interval end is
interpolated to ``|q| = qmax``.

The result is an inner approximation (every reported heading is reached to the stated
residual) that grows to the true set as the grids refine; the brute-force sampler
(:func:`rtrkit.analysis.planar_dexterity.sample_dexterity`) is its outer cross-check.
See docs/workspace.md.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from rtrkit.analysis.divisions import Division, Progress, _advance
from rtrkit.analysis.heading_intervals import TWO_PI, FloatArray, _wrap, merge_circle
from rtrkit.model.errors import CommandError

#: Largest grid (points over the first m−1 angles) the m >= 4 method accepts.
MAX_GRID_POINTS = 200_000_000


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
                arr, w, found = _edges_along(divs, base, target, mesh, f, valid, delta, br, k, keep)
                if w is not None:
                    worst = max(worst, w)
                if found is not None:
                    sols.append(found[0])
                    sol_h.append(found[1])
                acc = arr if acc is None else _reduce_pair(acc, arr)
            assert acc is not None
            iv = _cell_intervals(acc, last.qmax_rad)
            if iv is not None:
                intervals.append(iv)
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


def _edges_along(divs, base, target, mesh, f, valid, delta, br, k, keep):  # type: ignore[no-untyped-def]
    """The grid edges along axis ``k`` where F changes sign, refined and reduced to the cells.

    Returns the six per-cell summaries of :func:`_reduce_pair`, the largest residual of the
    crossings within the limits (None when there are none) and up to ``keep`` of those
    crossings as (angles (K, m), headings (K,)) (None when there are none).
    """
    d = mesh.shape[-1]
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
    worst: float | None = None
    found: tuple[FloatArray, FloatArray] | None = None
    idx = np.nonzero(e)
    if idx[0].size:
        p0 = mesh[t0][idx]
        p1 = mesh[t1][idx]
        q, hd, rr, ok = _refine_nd(divs, base, target, p0, p1, f[t0][idx], f[t1][idx], br)
        aq = np.abs(q[:, -1])
        arr[0][idx] = np.where(ok, hd, np.inf)
        arr[1][idx] = aq
        arr[2][idx] = np.where(ok, hd, -np.inf)
        arr[3][idx] = aq
        arr[4][idx] = np.where(ok, np.inf, aq)
        arr[5][idx] = hd
        if np.any(ok):
            worst = float(rr[ok].max())
            qk, hk = q[ok], hd[ok]
            if qk.shape[0] > keep:
                pick = np.linspace(0, qk.shape[0] - 1, keep).astype(int)
                qk, hk = qk[pick], hk[pick]
            found = (qk, hk)
    # reduce the edges along k to the cells: pairwise over every other axis
    for j in range(d):
        if j == k:
            continue
        a0 = [slice(None)] * d
        a1 = [slice(None)] * d
        a0[j] = slice(0, -1)
        a1[j] = slice(1, None)
        arr = _reduce_pair([x[tuple(a0)] for x in arr], [x[tuple(a1)] for x in arr])
    return arr, worst, found


def _cell_intervals(acc: list[FloatArray], lim: float) -> FloatArray | None:
    """Heading interval (K, 2) of every cell the manifold passes through (None when none)."""
    cmin, qmin_c, cmax, qmax_c, qo, ho = acc
    # a piece of the manifold leaves the last division's range inside the cell: interpolate
    # the heading to |q_last| = qmax between the extreme inside crossing and that outside one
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
        return np.stack([cmin[good], cmax[good]], axis=1)
    return None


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
