"""Compiled collision kernels (issue 23): the clearance of whole batches of postures against
every obstacle, and the branch-and-bound motion certificate, as scalar loops compiled by
numba (:mod:`rtrkit.model._jit`; imported lazily, ``RTRKIT_NO_NUMBA`` switches them off).

The same formulas as the numpy kernels of :mod:`rtrkit.planning.collision` (forward
kinematics by column updates, point–segment and segment–segment distances after Ericson,
the crossing-number polygon test, golden section on the box distance), evaluated one
posture at a time without temporaries: the numpy versions pay ~0.1 ms of call overhead per
obstacle and per batch, which made the few-posture batches of the certificate cost more
than their arithmetic. :func:`certify_cells` runs the certificate's whole branch and bound
(:func:`rtrkit.planning.collision.certify_boxes`) in one call, depth first: the cells it
evaluates are the same as the breadth-first numpy loop's (a cell's fate depends on the cell
only), so it certifies exactly what that loop certifies.

Obstacles are packed by :func:`rtrkit.planning.collision.CollisionModel._packed`: per
obstacle a kind (0 disc, 1 polygon, 2 ball, 3 box, 4 capsule), 7 parameters and, for
polygons, a range of rows of the vertex array.
"""

from __future__ import annotations

import math

import numpy as np

from rtrkit.model._jit import kernel_group

jit = kernel_group("collision").jit

INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
GOLDEN = 60  # rtrkit.planning.collision.GOLDEN_ITERATIONS


@jit
def _points(theta: np.ndarray, axis: np.ndarray, d3: float, pitch: float, tip: float,
            pts: np.ndarray) -> None:  # fmt: skip
    n = theta.shape[0]
    cx0, cx1, cx2 = 1.0, 0.0, 0.0
    cy0, cy1, cy2 = 0.0, 1.0, 0.0
    cz0, cz1, cz2 = 0.0, 0.0, 1.0
    p0, p1, p2 = 0.0, 0.0, 0.0
    pts[0, 0] = 0.0
    pts[0, 1] = 0.0
    pts[0, 2] = 0.0
    for j in range(n):
        ln = d3 if j == 0 else pitch
        p0 = p0 + ln * cz0
        p1 = p1 + ln * cz1
        p2 = p2 + ln * cz2
        pts[j + 1, 0] = p0
        pts[j + 1, 1] = p1
        pts[j + 1, 2] = p2
        c = math.cos(theta[j])
        s = math.sin(theta[j])
        if axis[j] == 0:
            y0, y1, y2 = c * cy0 + s * cz0, c * cy1 + s * cz1, c * cy2 + s * cz2
            cz0, cz1, cz2 = c * cz0 - s * cy0, c * cz1 - s * cy1, c * cz2 - s * cy2
            cy0, cy1, cy2 = y0, y1, y2
        else:
            x0, x1, x2 = c * cx0 - s * cz0, c * cx1 - s * cz1, c * cx2 - s * cz2
            cz0, cz1, cz2 = s * cx0 + c * cz0, s * cx1 + c * cz1, s * cx2 + c * cz2
            cx0, cx1, cx2 = x0, x1, x2
    pts[n + 1, 0] = p0 + tip * cz0
    pts[n + 1, 1] = p1 + tip * cz1
    pts[n + 1, 2] = p2 + tip * cz2


@jit
def _point_segment(px: float, py: float, pz: float, ax: float, ay: float, az: float,
                   bx: float, by: float, bz: float) -> float:  # fmt: skip
    ux, uy, uz = bx - ax, by - ay, bz - az
    den = ux * ux + uy * uy + uz * uz
    t = 0.0
    if den > 0.0:
        t = ((px - ax) * ux + (py - ay) * uy + (pz - az) * uz) / den
        t = min(max(t, 0.0), 1.0)
    dx, dy, dz = px - (ax + t * ux), py - (ay + t * uy), pz - (az + t * uz)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@jit
def _segment_segment_2d(p0y: float, p0z: float, p1y: float, p1z: float, q0y: float,
                        q0z: float, q1y: float, q1z: float) -> float:  # fmt: skip
    d = min(
        min(
            _point_segment(0.0, p0y, p0z, 0.0, q0y, q0z, 0.0, q1y, q1z),
            _point_segment(0.0, p1y, p1z, 0.0, q0y, q0z, 0.0, q1y, q1z),
        ),
        min(
            _point_segment(0.0, q0y, q0z, 0.0, p0y, p0z, 0.0, p1y, p1z),
            _point_segment(0.0, q1y, q1z, 0.0, p0y, p0z, 0.0, p1y, p1z),
        ),
    )
    ry, rz = p1y - p0y, p1z - p0z
    o1 = ry * (q0z - p0z) - rz * (q0y - p0y)
    o2 = ry * (q1z - p0z) - rz * (q1y - p0y)
    sy, sz = q1y - q0y, q1z - q0z
    o3 = sy * (p0z - q0z) - sz * (p0y - q0y)
    o4 = sy * (p1z - q0z) - sz * (p1y - q0y)
    if o1 * o2 < 0.0 and o3 * o4 < 0.0:
        return 0.0
    return d


@jit
def _segment_polygon(ay: float, az: float, by: float, bz: float, verts: np.ndarray,
                     lo: int, hi: int) -> float:  # fmt: skip
    d = np.inf
    hits = 0
    m = hi - lo
    for i in range(m):
        v0y, v0z = verts[lo + i, 0], verts[lo + i, 1]
        k = lo + (i + 1) % m
        v1y, v1z = verts[k, 0], verts[k, 1]
        d = min(d, _segment_segment_2d(ay, az, by, bz, v0y, v0z, v1y, v1z))
        # crossing number of the point a (y as the polygon test's x, z as its y)
        if (v0z > az) != (v1z > az):
            x_cross = v0y + (az - v0z) * (v1y - v0y) / (v1z - v0z)
            if ay < x_cross:
                hits += 1
    if hits % 2 == 1:
        return 0.0
    return d


@jit
def _segment_segment_3d(p0x: float, p0y: float, p0z: float, p1x: float, p1y: float,
                        p1z: float, q0x: float, q0y: float, q0z: float, q1x: float,
                        q1y: float, q1z: float) -> float:  # fmt: skip
    d1x, d1y, d1z = p1x - p0x, p1y - p0y, p1z - p0z
    d2x, d2y, d2z = q1x - q0x, q1y - q0y, q1z - q0z
    rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    eps = 1e-300
    denom = a * e - b * b
    safe_a = a if a > eps else 1.0
    safe_e = e if e > eps else 1.0
    par = denom <= 1e-12 * max(a * e, eps)
    s = 0.0 if par else min(max((b * f - c * e) / denom, 0.0), 1.0)
    t = (b * s + f) / safe_e
    if t < 0.0:
        s = min(max(-c / safe_a, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / safe_a, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    if a <= eps:
        s = 0.0
    if e <= eps:
        t = 0.0
    elif a <= eps:
        t = min(max(f / safe_e, 0.0), 1.0)
    if e <= eps and a > eps:
        s = min(max(-c / safe_a, 0.0), 1.0)
    dx = (p0x + s * d1x) - (q0x + t * d2x)
    dy = (p0y + s * d1y) - (q0y + t * d2y)
    dz = (p0z + s * d1z) - (q0z + t * d2z)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@jit
def _point_box(px: float, py: float, pz: float, cx: float, cy: float, cz: float,
               hx: float, hy: float, hz: float) -> float:  # fmt: skip
    qx = max(abs(px - cx) - hx, 0.0)
    qy = max(abs(py - cy) - hy, 0.0)
    qz = max(abs(pz - cz) - hz, 0.0)
    return math.sqrt(qx * qx + qy * qy + qz * qz)


@jit
def _segment_box(ax: float, ay: float, az: float, bx: float, by: float, bz: float,
                 par: np.ndarray) -> float:  # fmt: skip
    ux, uy, uz = bx - ax, by - ay, bz - az
    cx, cy, cz, hx, hy, hz = par[0], par[1], par[2], par[3], par[4], par[5]
    lo, hi = 0.0, 1.0
    x1 = hi - INV_PHI * (hi - lo)
    x2 = lo + INV_PHI * (hi - lo)
    f1 = _point_box(ax + x1 * ux, ay + x1 * uy, az + x1 * uz, cx, cy, cz, hx, hy, hz)
    f2 = _point_box(ax + x2 * ux, ay + x2 * uy, az + x2 * uz, cx, cy, cz, hx, hy, hz)
    for _ in range(GOLDEN):
        if f1 <= f2:
            hi = x2
        else:
            lo = x1
        x1 = hi - INV_PHI * (hi - lo)
        x2 = lo + INV_PHI * (hi - lo)
        f1 = _point_box(ax + x1 * ux, ay + x1 * uy, az + x1 * uz, cx, cy, cz, hx, hy, hz)
        f2 = _point_box(ax + x2 * ux, ay + x2 * uy, az + x2 * uz, cx, cy, cz, hx, hy, hz)
    f0 = _point_box(ax, ay, az, cx, cy, cz, hx, hy, hz)
    fe = _point_box(bx, by, bz, cx, cy, cz, hx, hy, hz)
    return min(min(f1, f2), min(f0, fe))


@jit
def _clearance(pts: np.ndarray, kind: np.ndarray, par: np.ndarray, verts: np.ndarray,
               vrange: np.ndarray, radius: float, out: np.ndarray) -> float:  # fmt: skip
    """Least clearance of the links (``pts``: base, joints, tip) over the obstacles; with
    ``out`` (links, obstacles) of size > 0 every pair's clearance is written there."""
    links = pts.shape[0] - 1
    best = np.inf
    full = out.shape[0] > 0
    for k in range(kind.shape[0]):
        kd = kind[k]
        for li in range(links):
            ax, ay, az = pts[li, 0], pts[li, 1], pts[li, 2]
            bx, by, bz = pts[li + 1, 0], pts[li + 1, 1], pts[li + 1, 2]
            if kd == 0:  # disc (y, z)
                d = _point_segment(0.0, par[k, 0], par[k, 1], 0.0, ay, az, 0.0, by, bz)
                d -= par[k, 2]
            elif kd == 1:  # polygon (y, z)
                d = _segment_polygon(ay, az, by, bz, verts, vrange[k, 0], vrange[k, 1])
            elif kd == 2:  # ball
                d = _point_segment(par[k, 0], par[k, 1], par[k, 2], ax, ay, az, bx, by, bz)
                d -= par[k, 3]
            elif kd == 3:  # axis-aligned box
                d = _segment_box(ax, ay, az, bx, by, bz, par[k])
            else:  # capsule
                d = _segment_segment_3d(ax, ay, az, bx, by, bz, par[k, 0], par[k, 1],
                                        par[k, 2], par[k, 3], par[k, 4], par[k, 5])  # fmt: skip
                d -= par[k, 6]
            d -= radius
            if full:
                out[li, k] = d
            if d < best:
                best = d
    return best


@jit(batch=True)
def min_clearances(theta: np.ndarray, axis: np.ndarray, geo: np.ndarray, kind: np.ndarray,
                   par: np.ndarray, verts: np.ndarray, vrange: np.ndarray,
                   out: np.ndarray) -> None:  # fmt: skip
    """``out[i]``: the least clearance of posture ``theta[i]`` (``geo``: d3, pitch, tip
    offset, link radius)."""
    n = theta.shape[1]
    pts = np.empty((n + 2, 3))
    none = np.empty((0, 0))
    for i in range(theta.shape[0]):
        _points(theta[i], axis, geo[0], geo[1], geo[2], pts)
        out[i] = _clearance(pts, kind, par, verts, vrange, geo[3], none)


@jit(batch=True)
def all_clearances(theta: np.ndarray, axis: np.ndarray, geo: np.ndarray, kind: np.ndarray,
                   par: np.ndarray, verts: np.ndarray, vrange: np.ndarray,
                   out: np.ndarray) -> None:  # fmt: skip
    """``out[i]`` (links, obstacles): every clearance of posture ``theta[i]``."""
    n = theta.shape[1]
    pts = np.empty((n + 2, 3))
    for i in range(theta.shape[0]):
        _points(theta[i], axis, geo[0], geo[1], geo[2], pts)
        _clearance(pts, kind, par, verts, vrange, geo[3], out[i])


@jit(batch=True)
def certify_cells(base: np.ndarray, v: np.ndarray, w: np.ndarray, per_dim: np.ndarray,
                  resolution: float, max_eval: int, axis: np.ndarray, geo: np.ndarray,
                  kind: np.ndarray, par: np.ndarray, verts: np.ndarray, vrange: np.ndarray,
                  fail_theta: np.ndarray, result: np.ndarray) -> None:  # fmt: skip
    """The branch and bound of :func:`rtrkit.planning.collision.certify_boxes`, depth first.
    ``result``: (clear 1/0, least clearance seen or the failing cell's, evaluations, the
    failing cell's problem); ``fail_theta`` the failing cell's centre posture."""
    p_n, d, n = v.shape
    pts = np.empty((n + 2, 3))
    none = np.empty((0, 0))
    cap = 1024
    s_prob = np.empty(cap, dtype=np.int64)
    s_c = np.empty((cap, d))
    s_h = np.empty((cap, d))
    top = 0
    cells = 1
    for i in range(d):
        cells *= per_dim[i]
    theta = np.empty(n)
    evaluations = 0
    worst = np.inf
    for p in range(p_n - 1, -1, -1):  # pushed in reverse: popped in the numpy loop's order
        for c in range(cells - 1, -1, -1):
            if top >= cap:
                cap *= 2
                s_prob2 = np.empty(cap, dtype=np.int64)
                s_c2 = np.empty((cap, d))
                s_h2 = np.empty((cap, d))
                s_prob2[:top] = s_prob[:top]
                s_c2[:top] = s_c[:top]
                s_h2[:top] = s_h[:top]
                s_prob, s_c, s_h = s_prob2, s_c2, s_h2
            rem = c
            for i in range(d - 1, -1, -1):  # meshgrid 'ij' order: the last dimension fastest
                k = rem % per_dim[i]
                rem //= per_dim[i]
                s_c[top, i] = (k + 0.5) / per_dim[i]
                s_h[top, i] = 0.5 / per_dim[i]
            s_prob[top] = p
            top += 1
    while top > 0:
        top -= 1
        p = s_prob[top]
        for j in range(n):
            t = base[p, j]
            for i in range(d):
                t += s_c[top, i] * v[p, i, j]
            theta[j] = t
        _points(theta, axis, geo[0], geo[1], geo[2], pts)
        clear = _clearance(pts, kind, par, verts, vrange, geo[3], none)
        evaluations += 1
        bound = 0.0
        for i in range(d):
            bound += s_h[top, i] * w[p, i]
        if clear < worst:
            worst = clear
        if clear <= bound:
            if bound <= 0.5 * resolution or clear <= 0.0:
                fail_theta[:] = theta
                result[0], result[1], result[2], result[3] = 0.0, clear, evaluations, p
                return
            split = 0
            best = -1.0
            for i in range(d):
                if s_h[top, i] * w[p, i] > best:
                    best = s_h[top, i] * w[p, i]
                    split = i
            if top + 2 > cap:
                cap *= 2
                s_prob2 = np.empty(cap, dtype=np.int64)
                s_c2 = np.empty((cap, d))
                s_h2 = np.empty((cap, d))
                s_prob2[:top + 1] = s_prob[:top + 1]  # fmt: skip
                s_c2[:top + 1] = s_c[:top + 1]  # fmt: skip
                s_h2[:top + 1] = s_h[:top + 1]  # fmt: skip
                s_prob, s_c, s_h = s_prob2, s_c2, s_h2
            half = 0.5 * s_h[top, split]
            s_h[top, split] = half
            s_prob[top + 1] = p
            s_c[top + 1] = s_c[top]
            s_h[top + 1] = s_h[top]
            s_c[top, split] -= half  # the low half, popped after the high one
            s_c[top + 1, split] += half
            top += 2
        if evaluations > max_eval:
            fail_theta[:] = theta
            result[0], result[1], result[2], result[3] = 0.0, worst, evaluations, p
            return
    result[0], result[1], result[2], result[3] = 1.0, worst, evaluations, 0.0


# ---- the search's heuristic (rtrkit.planning.search._Search.heuristic) ---------------------


@jit(batch=True)
def heuristic_lookup(theta: np.ndarray, goals: np.ndarray, tol: float, rows: np.ndarray,
                     table: np.ndarray, out: np.ndarray) -> None:  # fmt: skip
    """``out[c]``: the least ``table[rows[c], mask]`` over the goals, ``mask`` the joints of
    ``theta[c]`` more than ``tol`` from the goal's (bit j: joint j); ``goals`` (1, G, n)
    shared or (C, G, n) per row."""
    c_n, n = theta.shape
    per_row = goals.shape[0] > 1
    g_n = goals.shape[1]
    for c in range(c_n):
        best = np.inf
        gi = c if per_row else 0
        for g in range(g_n):
            code = 0
            for j in range(n):
                gv = goals[gi, g, j]
                if abs(theta[c, j] - gv) > tol:
                    code |= 1 << j
            v = table[rows[c], code]
            if v < best:
                best = v
        out[c] = best


# ---- a node's actions (rtrkit.planning.moves.MoveGenerator._actions) -----------------------


@jit(batch=True)
def action_costs(masks: np.ndarray, assigns: np.ndarray, theta: np.ndarray,
                 moved_len: np.ndarray, lt: np.ndarray, d_theta: np.ndarray,
                 d_snap: np.ndarray, set_idx: np.ndarray, base: np.ndarray, drum: float,
                 vmax: float, accel: float, q: np.ndarray, changed: np.ndarray,
                 g_new: np.ndarray) -> None:  # fmt: skip
    """Per action c (masks, assigns (C, n); moved_len (C, 4); set_idx (C,)): the posture
    ``q[c]`` (the commanded angles on the moved joints, ``theta`` elsewhere), whether it
    changes (``changed[c]``: a joint moved by more than 1e-12 rad) and the time at its end
    ``g_new[c] = base[set] + bend``: ``bend`` the trapezoid of the largest tendon travel from
    the snapped posture (``d_snap[set]``) to the displacements after the action,
    ``d_theta - moved_len[c] + Σ_{moved j} lt[j]`` (lengths per joint, as in
    :func:`rtrkit.pack.program.bend_time`: the same operations in the same order)."""
    c_n, n = masks.shape
    tri_d = vmax * vmax / accel
    for c in range(c_n):
        ch = False
        m0 = 0.0
        m1 = 0.0
        m2 = 0.0
        m3 = 0.0
        for j in range(n):
            if masks[c, j]:
                a = assigns[c, j]
                q[c, j] = a
                if abs(a - theta[j]) > 1e-12:
                    ch = True
                m0 += lt[j, 0]
                m1 += lt[j, 1]
                m2 += lt[j, 2]
                m3 += lt[j, 3]
            else:
                q[c, j] = theta[j]
        changed[c] = ch
        s = set_idx[c]
        d = abs((d_theta[0] - moved_len[c, 0]) + m0 - d_snap[s, 0])
        v = abs((d_theta[1] - moved_len[c, 1]) + m1 - d_snap[s, 1])
        if v > d:
            d = v
        v = abs((d_theta[2] - moved_len[c, 2]) + m2 - d_snap[s, 2])
        if v > d:
            d = v
        v = abs((d_theta[3] - moved_len[c, 3]) + m3 - d_snap[s, 3])
        if v > d:
            d = v
        angle = d / drum
        if angle <= tri_d:
            bend = 2.0 * math.sqrt(angle / accel)
        else:
            bend = angle / vmax + vmax / accel
        g_new[c] = base[s] + bend


@jit(batch=True)
def first_of_each_key(hashes: np.ndarray, key: np.ndarray, order: np.ndarray,
                      out: np.ndarray) -> int:  # fmt: skip
    """``order``: the indices sorted by ``hashes`` (any sort: equal hashes contiguous, in
    ascending hash order). Writes into ``out`` one index per distinct hash, in ascending
    hash order: the one of least ``key``, ties to the lowest index (what
    ``np.lexsort((key, hashes))`` puts first in each run of equal hashes); returns how many."""
    n_out = 0
    i = 0
    size = order.shape[0]
    while i < size:
        h = hashes[order[i]]
        best = order[i]
        k = i + 1
        while k < size and hashes[order[k]] == h:
            o = order[k]
            if key[o] < key[best] or (key[o] == key[best] and o < best):
                best = o
            k += 1
        out[n_out] = best
        n_out += 1
        i = k
    return n_out
