"""Compiled scalar loops of the step-count prover (:mod:`rtrkit.planning.prover`).

A branch and bound over the commanded angles of one unlock-set sequence: a *cell* is a box
of commanded angles (one variable per step and axis group present in that step's set).
Every plan in a cell differs from the cell's centre plan by at most the half-width ``w_v``
in each variable, so each joint angle along its motion (the same path parameter: the snap
edges, the drive) differs by at most ``δ_j`` (the widest variable joint ``j`` ever takes,
its snap targets included), and every point of the robot by at most
``B = Σ_j δ_j R_j`` (``R_j``: the chain length beyond joint ``j``). A cell is **pruned**

* by the goal when the centre plan's tip lies farther than ``tol + B_tip`` from the goal,
* by a collision when a sample of the centre plan's motion has a clearance
  ``<= margin - B`` (clearance is 1-Lipschitz in the points' positions: every plan of the
  cell then comes within ``margin`` of an obstacle at the corresponding posture).

With ``taylor`` the tests also use first-order bounds (:func:`goal_gap_bound`,
:func:`rise_bound`): the centre's Jacobian along the direction that matters (the goal's,
an obstacle's normal) and a bound on the remainder, sharper than B where the variables
barely move a point along that direction (a channel wall's normal).

Other cells are halved along their widest variable down to ``w_min``; a cell left at that
width is *unresolved* (a candidate plan). The kernels run compiled with numba when it is
available (``rtrkit.model._jit``, group "prover"), else as plain Python (slow; the same
code).
"""

from __future__ import annotations

import math

import numpy as np

from rtrkit.model._jit import kernel_group

jit = kernel_group("prover").jit


@jit
def backbone(
    theta: np.ndarray,
    axis: np.ndarray,
    d3: float,
    pitch: float,
    tip: float,
    out: np.ndarray,
    ax_out: np.ndarray,
) -> None:
    """Centre-line points (n + 2, 3) of a posture into ``out`` (base, joints, tip); the
    world direction of each joint's rotation axis (n, 3) into ``ax_out`` (joint j turns
    about it at ``out[j + 1]``, positive angles right-handed)."""
    n = theta.size
    cx0, cx1, cx2 = 1.0, 0.0, 0.0
    cy0, cy1, cy2 = 0.0, 1.0, 0.0
    cz0, cz1, cz2 = 0.0, 0.0, 1.0
    p0, p1, p2 = 0.0, 0.0, 0.0
    out[0, 0] = 0.0
    out[0, 1] = 0.0
    out[0, 2] = 0.0
    for j in range(n):
        step = d3 if j == 0 else pitch
        p0 += step * cz0
        p1 += step * cz1
        p2 += step * cz2
        out[j + 1, 0] = p0
        out[j + 1, 1] = p1
        out[j + 1, 2] = p2
        c = math.cos(theta[j])
        s = math.sin(theta[j])
        if axis[j] == 0:
            ax_out[j, 0], ax_out[j, 1], ax_out[j, 2] = cx0, cx1, cx2
            ny0, ny1, ny2 = c * cy0 + s * cz0, c * cy1 + s * cz1, c * cy2 + s * cz2
            nz0, nz1, nz2 = c * cz0 - s * cy0, c * cz1 - s * cy1, c * cz2 - s * cy2
            cy0, cy1, cy2 = ny0, ny1, ny2
            cz0, cz1, cz2 = nz0, nz1, nz2
        else:
            ax_out[j, 0], ax_out[j, 1], ax_out[j, 2] = cy0, cy1, cy2
            nx0, nx1, nx2 = c * cx0 - s * cz0, c * cx1 - s * cz1, c * cx2 - s * cz2
            nz0, nz1, nz2 = s * cx0 + c * cz0, s * cx1 + c * cz1, s * cx2 + c * cz2
            cx0, cx1, cx2 = nx0, nx1, nx2
            cz0, cz1, cz2 = nz0, nz1, nz2
    out[n + 1, 0] = p0 + tip * cz0
    out[n + 1, 1] = p1 + tip * cz1
    out[n + 1, 2] = p2 + tip * cz2


@jit
def point_segment_t(
    px: float,
    py: float,
    pz: float,
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
) -> tuple[float, float]:
    """Distance from a point to a segment (3-D; pass 0 for an unused coordinate) and the
    parameter (0 at a, 1 at b) of the segment's nearest point."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    den = ux * ux + uy * uy + uz * uz
    t = 0.0
    if den > 0.0:
        t = ((px - ax) * ux + (py - ay) * uy + (pz - az) * uz) / den
        t = min(1.0, max(0.0, t))
    dx, dy, dz = ax + t * ux - px, ay + t * uy - py, az + t * uz - pz
    return math.sqrt(dx * dx + dy * dy + dz * dz), t


@jit
def segment_segment_st(
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    cx: float,
    cy: float,
    cz: float,
    dx: float,
    dy: float,
    dz: float,
) -> tuple[float, float, float]:
    """Distance between segments a-b and c-d in 3-D (Ericson, §5.1.9) and the parameters
    of the nearest points (0 at a / c, 1 at b / d)."""
    d1x, d1y, d1z = bx - ax, by - ay, bz - az
    d2x, d2y, d2z = dx - cx, dy - cy, dz - cz
    rx, ry, rz = ax - cx, ay - cy, az - cz
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-30
    if a <= eps and e <= eps:
        return math.sqrt(rx * rx + ry * ry + rz * rz), 0.0, 0.0
    if a <= eps:
        s = 0.0
        t = min(1.0, max(0.0, f / e))
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t = 0.0
            s = min(1.0, max(0.0, -c / a))
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            den = a * e - b * b
            s = min(1.0, max(0.0, (b * f - c * e) / den)) if den > eps else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(1.0, max(0.0, -c / a))
            elif t > 1.0:
                t = 1.0
                s = min(1.0, max(0.0, (b - c) / a))
    qx = ax + d1x * s - (cx + d2x * t)
    qy = ay + d1y * s - (cy + d2y * t)
    qz = az + d1z * s - (cz + d2z * t)
    return math.sqrt(qx * qx + qy * qy + qz * qz), s, t


@jit
def _cross(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@jit
def segment_polygon(
    ay: float, az: float, by: float, bz: float, verts: np.ndarray, lo: int, hi: int
) -> float:
    """Distance (plane) from segment a-b to the solid simple polygon ``verts[lo:hi]``:
    0 when the segment crosses an edge or lies inside."""
    inside = False
    best = 1e300
    m = hi - lo
    for i in range(m):
        py, pz = verts[lo + i, 0], verts[lo + i, 1]
        qy, qz = verts[lo + (i + 1) % m, 0], verts[lo + (i + 1) % m, 1]
        # crossing test of point a (ray toward +y)
        if (pz > az) != (qz > az):
            yc = py + (az - pz) * (qy - py) / (qz - pz)
            if ay < yc:
                inside = not inside
        # proper or touching intersection of a-b with p-q
        d1 = _cross(py, pz, qy, qz, ay, az)
        d2 = _cross(py, pz, qy, qz, by, bz)
        d3 = _cross(ay, az, by, bz, py, pz)
        d4 = _cross(ay, az, by, bz, qy, qz)
        if ((d1 > 0.0) != (d2 > 0.0)) and ((d3 > 0.0) != (d4 > 0.0)):
            return 0.0
        dist = min(
            min(
                point_segment_t(0.0, ay, az, 0.0, py, pz, 0.0, qy, qz)[0],
                point_segment_t(0.0, by, bz, 0.0, py, pz, 0.0, qy, qz)[0],
            ),
            min(
                point_segment_t(0.0, py, pz, 0.0, ay, az, 0.0, by, bz)[0],
                point_segment_t(0.0, qy, qz, 0.0, ay, az, 0.0, by, bz)[0],
            ),
        )
        best = min(best, dist)
    if inside:
        return 0.0
    return best


@jit
def clearance(
    pts: np.ndarray,
    planar: bool,
    rounds: np.ndarray,
    poly_v: np.ndarray,
    poly_off: np.ndarray,
    capsules: np.ndarray,
    link_r: float,
    stop_below: float,
    wit: np.ndarray,
) -> float:
    """Least clearance of the links (segments between consecutive ``pts``) to the
    obstacles: discs/balls ``rounds`` (m, 4: x, y, z, r; planar uses y, z), planar polygons
    (``poly_v`` rows ``poly_off[i]:poly_off[i + 1]``), capsules (m, 7: a, b, r). Returns as
    soon as a clearance below ``stop_below`` is found (that value). ``wit`` (5,): the pair
    that gave it: the link, the parameter of the link's point (0 at ``pts[link]``), and the
    obstacle point it was measured from (a disc's centre, the nearest point of a capsule's
    axis); the link is -1 when it was a polygon (no such point)."""
    best = 1e300
    nl = pts.shape[0] - 1
    for li in range(nl):
        ax, ay, az = pts[li, 0], pts[li, 1], pts[li, 2]
        bx, by, bz = pts[li + 1, 0], pts[li + 1, 1], pts[li + 1, 2]
        if planar:
            ax = 0.0
            bx = 0.0
        for o in range(rounds.shape[0]):
            cx = 0.0 if planar else rounds[o, 0]
            d, t = point_segment_t(cx, rounds[o, 1], rounds[o, 2], ax, ay, az, bx, by, bz)
            c = d - rounds[o, 3] - link_r
            if c < best:
                best = c
                wit[0], wit[1] = li, t
                wit[2], wit[3], wit[4] = cx, rounds[o, 1], rounds[o, 2]
                if best < stop_below:
                    return best
        for o in range(poly_off.size - 1):
            d = segment_polygon(ay, az, by, bz, poly_v, poly_off[o], poly_off[o + 1])
            c = d - link_r
            if c < best:
                best = c
                wit[0] = -1.0
                if best < stop_below:
                    return best
        for o in range(capsules.shape[0]):
            d, s, t = segment_segment_st(
                ax,
                ay,
                az,
                bx,
                by,
                bz,
                capsules[o, 0],
                capsules[o, 1],
                capsules[o, 2],
                capsules[o, 3],
                capsules[o, 4],
                capsules[o, 5],
            )
            c = d - capsules[o, 6] - link_r
            if c < best:
                best = c
                wit[0], wit[1] = li, s
                for i in range(3):
                    wit[2 + i] = capsules[o, i] + t * (capsules[o, 3 + i] - capsules[o, i])
                if best < stop_below:
                    return best
    return best


@jit
def rise_bound(
    pts: np.ndarray,
    axes: np.ndarray,
    wit: np.ndarray,
    va: np.ndarray,
    vb: np.ndarray,
    sp: float,
    w: np.ndarray,
    coef: np.ndarray,
    dev_sum: float,
    bound: float,
) -> float:
    """How far the clearance of the pair ``wit`` (:func:`clearance`) can rise over a cell:
    at most ``bound`` (B: no point moves farther), and at most the first-order Taylor bound

        Σ_v w_v |n · ∂x/∂u_v| + (Σ_j δ_j) B + B² / (2 d)

    for the link point x, its distance d to the obstacle point y and n = (x - y) / d. The
    posture is ``(1 - sp) qa + sp qb`` where joint j's angle in ``qa`` is the variable
    ``va[j]`` (-1: a constant), so ∂x/∂u_v = Σ_j ∂q_j/∂u_v a_j × (x - p_j) (a_j, p_j:
    joint j's axis and position, ``axes``, ``pts[j + 1]``). The second term bounds the
    remainder: along u = c + τ Δu the joint rates are at most δ_j (``dev_sum`` = Σ_j δ_j)
    and |ẍ| <= Σ_j δ_j (|ȧ_j| |x - p_j| + |ẋ - ṗ_j|) <= 2 (Σ_j δ_j) B. The third: the
    distance to the fixed point y is at most d + n · Δx + |Δx|² / (2 d), |Δx| <= B, and
    bounds the clearance from above (y is one point of the obstacle, its radius the same).
    docs/planning.md ("The necessary-witness suite") gives the derivation."""
    li = int(wit[0])
    if li < 0:
        return bound
    t = wit[1]
    x0 = pts[li, 0] + t * (pts[li + 1, 0] - pts[li, 0])
    x1 = pts[li, 1] + t * (pts[li + 1, 1] - pts[li, 1])
    x2 = pts[li, 2] + t * (pts[li + 1, 2] - pts[li, 2])
    n0, n1, n2 = x0 - wit[2], x1 - wit[3], x2 - wit[4]
    d = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if d <= 1e-9:
        return bound
    n0, n1, n2 = n0 / d, n1 / d, n2 / d
    for v in range(coef.size):
        coef[v] = 0.0
    for j in range(li):
        r0 = x0 - pts[j + 1, 0]
        r1 = x1 - pts[j + 1, 1]
        r2 = x2 - pts[j + 1, 2]
        a0, a1, a2 = axes[j, 0], axes[j, 1], axes[j, 2]
        # n · (a × r)
        g = n0 * (a1 * r2 - a2 * r1) + n1 * (a2 * r0 - a0 * r2) + n2 * (a0 * r1 - a1 * r0)
        if va[j] >= 0:
            coef[va[j]] += (1.0 - sp) * g
        if vb[j] >= 0:
            coef[vb[j]] += sp * g
    rise = dev_sum * bound + bound * bound / (2.0 * d)
    for v in range(coef.size):
        rise += abs(coef[v]) * w[v]
    return min(rise, bound)


@jit
def _segment_min(
    qa: np.ndarray,
    qb: np.ndarray,
    va: np.ndarray,
    vb: np.ndarray,
    reach: np.ndarray,
    spacing: float,
    work: np.ndarray,
    axis: np.ndarray,
    geo: np.ndarray,
    pts: np.ndarray,
    axes: np.ndarray,
    wit: np.ndarray,
    planar: bool,
    rounds: np.ndarray,
    poly_v: np.ndarray,
    poly_off: np.ndarray,
    capsules: np.ndarray,
    link_r: float,
    stop_below: float,
    taylor: bool,
    margin: float,
    w: np.ndarray,
    coef: np.ndarray,
    dev_sum: float,
    bound: float,
) -> tuple[float, bool]:
    """Least clearance at samples of the straight move qa -> qb (both ends included), no
    point of the robot moving more than ``spacing`` between samples, and whether a sample
    prunes the cell: its clearance is below ``stop_below`` (margin - B), or (``taylor``)
    its clearance plus :func:`rise_bound` is at most ``margin``. Stops at a pruning
    sample."""
    n = qa.size
    travel = 0.0
    for j in range(n):
        travel += abs(qb[j] - qa[j]) * reach[j]
    count = int(math.ceil(travel / spacing)) + 1  # noqa: RUF046 (numba: ceil is a float)
    if count < 2:
        count = 2
    best = 1e300
    # a coarse pass (every 8th sample, the end first) finds deep collisions early
    for sweep in range(2):
        for ii in range(count):
            i = count - 1 - ii
            if (i % 8 == 0) != (sweep == 0):
                continue
            s = i / (count - 1)
            for j in range(n):
                work[j] = qa[j] + s * (qb[j] - qa[j])
            backbone(work, axis, geo[0], geo[1], geo[2], pts, axes)
            c = clearance(pts, planar, rounds, poly_v, poly_off, capsules, link_r, stop_below, wit)
            if c < best:
                best = c
            if c < stop_below:
                return best, True
            if taylor and c <= margin:
                rise = rise_bound(pts, axes, wit, va, vb, s, w, coef, dev_sum, bound)
                if c + rise <= margin:
                    return best, True
    return best, False


@jit
def plan_motion(
    vals: np.ndarray,
    masks: np.ndarray,
    axis: np.ndarray,
    reach: np.ndarray,
    spacing: float,
    geo: np.ndarray,
    planar: bool,
    rounds: np.ndarray,
    poly_v: np.ndarray,
    poly_off: np.ndarray,
    capsules: np.ndarray,
    link_r: float,
    stop_below: float,
    final: np.ndarray,
    trace: np.ndarray,
    relax_bits: int,
    taylor: bool,
    margin: float,
    w: np.ndarray,
    dev_sum: float,
    bound: float,
) -> tuple[float, bool]:
    """The motion of one plan: step i unlocks ``masks[i]``; each unlocked joint of group g
    snaps to the latest earlier command of its group (0 before any: no tension; 0 too when
    bit ``2 i + g`` of ``relax_bits`` is set: the step relaxed that group's tendon first,
    docs/model.md, "Relaxing before an unlock"); then the
    unlocked joints are driven to ``vals[2 i + g]`` (``trace[i]``: the snapped posture and the
    posture after step i, as far as the motion was followed). Samples the snap edges in the
    proximal-first and in the distal-first unlocking order and the drive; returns the least
    sampled clearance (stops below ``stop_below``) and whether a sample pruned the cell
    (:func:`_segment_min`: ``taylor``, ``margin``, the cell's half-widths ``w``, Σ_j δ_j
    and B); the final posture into ``final``."""
    k, n = masks.shape
    q = np.zeros(n)
    s = np.zeros(n)
    a = np.zeros(n)
    e0 = np.zeros(n)
    e1 = np.zeros(n)
    # the variable each joint angle is (-1: the constant 0), for the Taylor bound
    qv = np.full(n, -1)
    sv = np.full(n, -1)
    av = np.full(n, -1)
    e0v = np.full(n, -1)
    e1v = np.full(n, -1)
    work = np.zeros(n)
    pts = np.zeros((n + 2, 3))
    axes = np.zeros((n, 3))
    wit = np.zeros(5)
    coef = np.zeros(w.size)
    best = 1e300
    last = np.full(2, -1)
    for i in range(k):
        for j in range(n):
            s[j] = q[j]
            sv[j] = qv[j]
            if masks[i, j]:
                v = last[axis[j]]
                relaxed = (relax_bits >> (2 * i + axis[j])) & 1
                if v >= 0 and relaxed == 0:
                    s[j] = vals[v]
                    sv[j] = v
                else:
                    s[j] = 0.0
                    sv[j] = -1
        for j in range(n):
            a[j] = s[j]
            av[j] = sv[j]
            if masks[i, j]:
                a[j] = vals[2 * i + axis[j]]
                av[j] = 2 * i + axis[j]
            trace[i, 0, j] = s[j]
            trace[i, 1, j] = a[j]
        # the posture after the step first (the most likely to collide), then the drive
        c, hit = _segment_min(
            s, a, sv, av, reach, spacing, work, axis, geo, pts, axes, wit, planar, rounds,
            poly_v, poly_off, capsules, link_r, stop_below, taylor, margin, w, coef, dev_sum,
            bound,
        )  # fmt: skip
        best = min(best, c)
        if hit:
            return best, True
        # snap edges, two unlocking orders
        for order in range(2):
            for j in range(n):
                e0[j] = q[j]
                e0v[j] = qv[j]
            for jj in range(n):
                j = jj if order == 0 else n - 1 - jj
                if abs(s[j] - q[j]) > 1e-12:
                    for t in range(n):
                        e1[t] = e0[t]
                        e1v[t] = e0v[t]
                    e1[j] = s[j]
                    e1v[j] = sv[j]
                    c, hit = _segment_min(
                        e0, e1, e0v, e1v, reach, spacing, work, axis, geo, pts, axes, wit,
                        planar, rounds, poly_v, poly_off, capsules, link_r, stop_below, taylor,
                        margin, w, coef, dev_sum, bound,
                    )  # fmt: skip
                    best = min(best, c)
                    if hit:
                        return best, True
                    e0[j] = s[j]
                    e0v[j] = sv[j]
        for j in range(n):
            q[j] = a[j]
            qv[j] = av[j]
        for g in range(2):
            for j in range(n):
                if masks[i, j] and axis[j] == g:
                    last[g] = 2 * i + g
    for j in range(n):
        final[j] = q[j]
    return best, False


@jit
def _deviation(
    masks: np.ndarray,
    axis: np.ndarray,
    w: np.ndarray,
    dev: np.ndarray,
    dev_final: np.ndarray,
    var_final: np.ndarray,
) -> None:
    """Per-joint bound on the angle difference to the centre plan: along the whole motion
    (``dev``) and at the end (``dev_final``); the variable each joint's final angle is
    (``var_final``, -1: it stays 0)."""
    k, n = masks.shape
    for j in range(n):
        dev[j] = 0.0
        dev_final[j] = 0.0
        var_final[j] = -1
    last = np.full(2, -1)
    for i in range(k):
        for j in range(n):
            if masks[i, j]:
                sv = last[axis[j]]
                ws = w[sv] if sv >= 0 else 0.0
                wc = w[2 * i + axis[j]]
                dev[j] = max(dev[j], max(ws, wc))
                dev_final[j] = wc
                var_final[j] = 2 * i + axis[j]
        for g in range(2):
            for j in range(n):
                if masks[i, j] and axis[j] == g:
                    last[g] = 2 * i + g


@jit
def goal_gap_bound(
    pts: np.ndarray,
    axes: np.ndarray,
    goal: np.ndarray,
    var_final: np.ndarray,
    w: np.ndarray,
    coef: np.ndarray,
    dev_f_sum: float,
    bound_tip: float,
) -> float:
    """A lower bound on the tip's distance to ``goal`` over a cell, from the centre plan's
    final posture (``pts``, ``axes``): the larger of |e| - B_tip (Lipschitz) and the
    first-order bound |e| - Σ_v w_v |n · ∂tip/∂u_v| - (Σ_j δ_j) B_tip along n = e / |e|
    (e: the centre's tip minus the goal; the remainder as in :func:`rise_bound`)."""
    n = var_final.size
    e0 = pts[n + 1, 0] - goal[0]
    e1 = pts[n + 1, 1] - goal[1]
    e2 = pts[n + 1, 2] - goal[2]
    d = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if d <= 1e-12:
        return d - bound_tip
    n0, n1, n2 = e0 / d, e1 / d, e2 / d
    for v in range(coef.size):
        coef[v] = 0.0
    for j in range(n):
        if var_final[j] < 0:
            continue
        r0 = pts[n + 1, 0] - pts[j + 1, 0]
        r1 = pts[n + 1, 1] - pts[j + 1, 1]
        r2 = pts[n + 1, 2] - pts[j + 1, 2]
        a0, a1, a2 = axes[j, 0], axes[j, 1], axes[j, 2]
        coef[var_final[j]] += (
            n0 * (a1 * r2 - a2 * r1) + n1 * (a2 * r0 - a0 * r2) + n2 * (a0 * r1 - a1 * r0)
        )
    drop = dev_f_sum * bound_tip
    for v in range(coef.size):
        drop += abs(coef[v]) * w[v]
    return d - min(drop, bound_tip)


@jit(batch=True)
def bnb(
    masks: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    active: np.ndarray,
    axis: np.ndarray,
    reach: np.ndarray,
    geo: np.ndarray,
    goal: np.ndarray,
    tol: float,
    planar: bool,
    rounds: np.ndarray,
    poly_v: np.ndarray,
    poly_off: np.ndarray,
    capsules: np.ndarray,
    link_r: float,
    w_min: float,
    s_min: float,
    max_cells: int,
    collide_below: float,
    stop_clear_m: float,
    margin: float,
    best_vals: np.ndarray,
    stats: np.ndarray,
    relax: bool = False,
    taylor: bool = False,
    max_unresolved: int = 0,
) -> int:
    """Branch and bound over the commanded angles of one unlock-set sequence.

    ``relax``: a step may also relax (pay out) the tendon of a group it unlocks that an
    earlier step commanded, so that group's joints snap to 0 instead of its last command
    (docs/model.md, "Relaxing before an unlock"): a cell is pruned by collision only when
    every such variant of its centre plan collides. ``taylor``: the goal and collision tests
    also use the first-order bounds (:func:`goal_gap_bound`, :func:`rise_bound`), which
    prune where the Lipschitz bound B alone does not; the verdicts mean the same.

    ``lo``/``hi`` (2k,): bounds of each variable (``active`` marks the variables that exist:
    group g has a joint in step i's set). Returns 0: every cell pruned (no plan of this
    sequence); 1: unresolved cells left (the one whose centre plan has the largest sampled
    clearance among those whose tip lies inside the goal window is written to
    ``best_vals``); 2: the cell budget ran out; 3: a candidate with a sampled clearance
    above ``stop_clear_m`` was found (stopped there). ``max_unresolved`` > 0: the search
    ends (status 1) at that many unresolved cells; the sequence is not excluded either way,
    and a grazing family of near-plans (clearance just above ``margin``) can leave tens of
    thousands. The collision test runs on cells whose
    bound is at most ``collide_below`` (m; coarser cells rarely prune by collision). ``stats`` (5,) accumulates: cells, goal
    prunes, collision prunes, unresolved cells, the best candidate's clearance (max)."""
    k, n = masks.shape
    nv = 2 * k
    cap = 64 * nv + 64
    c_stack = np.zeros((cap, nv))
    w_stack = np.zeros((cap, nv))
    lb_stack = np.full(cap, -1e300)
    top = 0
    for v in range(nv):
        c_stack[0, v] = 0.5 * (lo[v] + hi[v]) if active[v] else 0.0
        w_stack[0, v] = 0.5 * (hi[v] - lo[v]) if active[v] else 0.0
    top = 1
    dev = np.zeros(n)
    dev_f = np.zeros(n)
    var_f = np.full(n, -1)
    coef = np.zeros(nv)
    trace = np.zeros((k, 2, n))
    final = np.zeros(n)
    pts = np.zeros((n + 2, 3))
    axes = np.zeros((n, 3))
    wit = np.zeros(5)
    cells = 0
    status = 0
    unresolved = 0
    # the relaxation variants: every subset of the (step, group) pairs that can relax
    bits = np.zeros(2 * k, dtype=np.int64)
    nb = 0
    if relax:
        for i in range(1, k):
            for g in range(2):
                here = False
                before = False
                for j in range(n):
                    if axis[j] == g:
                        if masks[i, j]:
                            here = True
                        for ii in range(i):
                            if masks[ii, j]:
                                before = True
                if here and before:
                    bits[nb] = 2 * i + g
                    nb += 1
    n_var = 1 << nb
    variants = np.zeros(n_var, dtype=np.int64)
    for vv in range(n_var):
        code = 0
        for b in range(nb):
            if (vv >> b) & 1:
                code |= 1 << bits[b]
        variants[vv] = code
    while top > 0:
        top -= 1
        c = c_stack[top].copy()
        w = w_stack[top].copy()
        lb = lb_stack[top]
        cells += 1
        if cells > max_cells:
            status = 2
            break
        _deviation(masks, axis, w, dev, dev_f, var_f)
        bound = 0.0
        bound_tip = 0.0
        dev_sum = 0.0
        dev_f_sum = 0.0
        for j in range(n):
            bound += dev[j] * reach[j]
            bound_tip += dev_f[j] * reach[j]
            dev_sum += dev[j]
            dev_f_sum += dev_f[j]
        # the final posture: the goal test
        for j in range(n):
            final[j] = 0.0
        for i in range(k):
            for j in range(n):
                if masks[i, j]:
                    final[j] = c[2 * i + axis[j]]
        backbone(final, axis, geo[0], geo[1], geo[2], pts, axes)
        dx = pts[n + 1, 0] - goal[0]
        dy = pts[n + 1, 1] - goal[1]
        dz = pts[n + 1, 2] - goal[2]
        dtip = math.sqrt(dx * dx + dy * dy + dz * dz)
        gap = dtip - bound_tip
        if taylor and gap <= tol:
            gap = goal_gap_bound(pts, axes, goal, var_f, w, coef, dev_f_sum, bound_tip)
        if gap > tol:
            stats[1] += 1
            continue
        wmax = 0.0
        vmax = 0
        for v in range(nv):
            if w[v] > wmax:
                wmax = w[v]
                vmax = v
        # ``lb``: a lower bound on the clearance along the motion of every plan of the cell
        # (from an ancestor's test): when it is above the threshold a sample must reach to
        # prune (margin - B; margin with the Taylor bound), the test is skipped
        clear = lb
        reach_below = margin if taylor else margin - bound
        if lb <= reach_below and (bound <= collide_below or wmax <= w_min):
            # the final posture alone first (one sample; where pockets bite)
            clear = clearance(
                pts, planar, rounds, poly_v, poly_off, capsules, link_r, margin - bound, wit
            )
            if clear <= margin - bound:
                stats[2] += 1
                continue
            spacing = max(bound, s_min)
            # the cell is pruned only if every relaxation variant of the centre plan collides
            pruned = True
            clear = -1e300
            for vv in range(n_var):
                cv, hit = plan_motion(
                    c, masks, axis, reach, spacing, geo, planar, rounds, poly_v, poly_off,
                    capsules, link_r, margin - bound, final, trace, variants[vv], taylor,
                    margin, w, dev_sum, bound,
                )  # fmt: skip
                if not hit:
                    # fully sampled and clear: this variant's least sample bounds the cell
                    pruned = False
                    clear = cv
                    break
            if pruned:
                stats[2] += 1
                continue
            # every plan of the cell: within B of the centre plan, whose motion is within
            # spacing / 2 of a sample
            lb = max(lb, clear - 0.5 * spacing - bound)
        # a centre plan that collides is refined further (down to w_min / 16) before its
        # cell is left unresolved: the collision is shallower than the cell's bound
        if wmax <= w_min and (clear > margin or wmax <= w_min / 16.0):
            stats[3] += 1
            status = 1
            unresolved += 1
            if dtip <= tol and clear > stats[4]:
                stats[4] = clear
                for v in range(nv):
                    best_vals[v] = c[v]
                if stop_clear_m < clear:
                    stats[0] += cells
                    return 3
            if max_unresolved > 0 and unresolved >= max_unresolved:
                break
            continue
        if top + 2 > cap:
            status = 2
            break
        w[vmax] *= 0.5
        for side in range(2):
            for v in range(nv):
                c_stack[top, v] = c[v]
                w_stack[top, v] = w[v]
            lb_stack[top] = lb
            c_stack[top, vmax] = c[vmax] + (w[vmax] if side == 1 else -w[vmax])
            top += 1
    stats[0] += cells
    return status


@jit(batch=True)
def prove_length(
    sets: np.ndarray,
    m: int,
    lim: np.ndarray,
    axis: np.ndarray,
    reach: np.ndarray,
    geo: np.ndarray,
    goal: np.ndarray,
    tol: float,
    planar: bool,
    rounds: np.ndarray,
    poly_v: np.ndarray,
    poly_off: np.ndarray,
    capsules: np.ndarray,
    link_r: float,
    w_min: float,
    s_min: float,
    max_cells: int,
    collide_below: float,
    stop_clear_m: float,
    margin: float,
    out_seq: np.ndarray,
    out_vals: np.ndarray,
    stats: np.ndarray,
    status_count: np.ndarray,
    relax: bool = False,
    taylor: bool = False,
    max_unresolved: int = 0,
) -> None:
    """Every sequence of ``m`` unlock sets (rows of ``sets`` (S, n) bool, each step any
    row): :func:`bnb` on each. ``lim`` (S, 2): the largest commanded angle of each set per
    group (0: the group has no joint in it). The sequence whose unresolved candidate has the
    largest clearance goes to ``out_seq`` / ``out_vals``; ``status_count`` (3,) counts the
    sequences by :func:`bnb`'s status; status 3 (a clear candidate) stops the search."""
    s_n, n = sets.shape
    total = 1
    for _ in range(m):
        total *= s_n
    masks = np.zeros((m, n), dtype=np.bool_)
    lo = np.zeros(2 * m)
    hi = np.zeros(2 * m)
    active = np.zeros(2 * m, dtype=np.bool_)
    vals = np.zeros(2 * m)
    idx = np.zeros(m, dtype=np.int64)
    for code in range(total):
        r = code
        for i in range(m):
            idx[i] = r % s_n
            r //= s_n
        for i in range(m):
            for j in range(n):
                masks[i, j] = sets[idx[i], j]
            for g in range(2):
                lo[2 * i + g] = -lim[idx[i], g]
                hi[2 * i + g] = lim[idx[i], g]
                active[2 * i + g] = lim[idx[i], g] > 0.0
        before = stats[4]
        st = bnb(
            masks,
            lo,
            hi,
            active,
            axis,
            reach,
            geo,
            goal,
            tol,
            planar,
            rounds,
            poly_v,
            poly_off,
            capsules,
            link_r,
            w_min,
            s_min,
            max_cells,
            collide_below,
            stop_clear_m,
            margin,
            vals,
            stats,
            relax,
            taylor,
            max_unresolved,
        )
        status_count[st] += 1
        if stats[4] > before:
            for i in range(m):
                out_seq[i] = idx[i]
            for v in range(2 * m):
                out_vals[v] = vals[v]
        if st == 3:
            return
