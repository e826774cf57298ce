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
    theta: np.ndarray, axis: np.ndarray, d3: float, pitch: float, tip: float, out: np.ndarray
) -> None:
    """Centre-line points (n + 2, 3) of a posture into ``out`` (base, joints, tip)."""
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
            ny0, ny1, ny2 = c * cy0 + s * cz0, c * cy1 + s * cz1, c * cy2 + s * cz2
            nz0, nz1, nz2 = c * cz0 - s * cy0, c * cz1 - s * cy1, c * cz2 - s * cy2
            cy0, cy1, cy2 = ny0, ny1, ny2
            cz0, cz1, cz2 = nz0, nz1, nz2
        else:
            nx0, nx1, nx2 = c * cx0 - s * cz0, c * cx1 - s * cz1, c * cx2 - s * cz2
            nz0, nz1, nz2 = s * cx0 + c * cz0, s * cx1 + c * cz1, s * cx2 + c * cz2
            cx0, cx1, cx2 = nx0, nx1, nx2
            cz0, cz1, cz2 = nz0, nz1, nz2
    out[n + 1, 0] = p0 + tip * cz0
    out[n + 1, 1] = p1 + tip * cz1
    out[n + 1, 2] = p2 + tip * cz2


@jit
def point_segment(
    px: float,
    py: float,
    pz: float,
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
) -> float:
    """Distance from a point to a segment (3-D; pass 0 for an unused coordinate)."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    den = ux * ux + uy * uy + uz * uz
    t = 0.0
    if den > 0.0:
        t = ((px - ax) * ux + (py - ay) * uy + (pz - az) * uz) / den
        t = min(1.0, max(0.0, t))
    dx, dy, dz = ax + t * ux - px, ay + t * uy - py, az + t * uz - pz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@jit
def segment_segment(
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
) -> float:
    """Distance between segments a-b and c-d in 3-D (Ericson, §5.1.9)."""
    d1x, d1y, d1z = bx - ax, by - ay, bz - az
    d2x, d2y, d2z = dx - cx, dy - cy, dz - cz
    rx, ry, rz = ax - cx, ay - cy, az - cz
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-30
    if a <= eps and e <= eps:
        return math.sqrt(rx * rx + ry * ry + rz * rz)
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
    return math.sqrt(qx * qx + qy * qy + qz * qz)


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
                point_segment(0.0, ay, az, 0.0, py, pz, 0.0, qy, qz),
                point_segment(0.0, by, bz, 0.0, py, pz, 0.0, qy, qz),
            ),
            min(
                point_segment(0.0, py, pz, 0.0, ay, az, 0.0, by, bz),
                point_segment(0.0, qy, qz, 0.0, ay, az, 0.0, by, bz),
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
) -> float:
    """Least clearance of the links (segments between consecutive ``pts``) to the
    obstacles: discs/balls ``rounds`` (m, 4: x, y, z, r; planar uses y, z), planar polygons
    (``poly_v`` rows ``poly_off[i]:poly_off[i + 1]``), capsules (m, 7: a, b, r). Returns as
    soon as a clearance below ``stop_below`` is found (that value)."""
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
            d = point_segment(cx, rounds[o, 1], rounds[o, 2], ax, ay, az, bx, by, bz)
            c = d - rounds[o, 3] - link_r
            if c < best:
                best = c
                if best < stop_below:
                    return best
        for o in range(poly_off.size - 1):
            d = segment_polygon(ay, az, by, bz, poly_v, poly_off[o], poly_off[o + 1])
            c = d - link_r
            if c < best:
                best = c
                if best < stop_below:
                    return best
        for o in range(capsules.shape[0]):
            d = segment_segment(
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
                if best < stop_below:
                    return best
    return best


@jit
def _posture_clear(
    theta: np.ndarray,
    axis: np.ndarray,
    geo: np.ndarray,
    pts: np.ndarray,
    planar: bool,
    rounds: np.ndarray,
    poly_v: np.ndarray,
    poly_off: np.ndarray,
    capsules: np.ndarray,
    link_r: float,
    stop_below: float,
) -> float:
    backbone(theta, axis, geo[0], geo[1], geo[2], pts)
    return clearance(pts, planar, rounds, poly_v, poly_off, capsules, link_r, stop_below)


@jit
def _segment_min(
    qa: np.ndarray,
    qb: np.ndarray,
    reach: np.ndarray,
    spacing: float,
    work: np.ndarray,
    axis: np.ndarray,
    geo: np.ndarray,
    pts: np.ndarray,
    planar: bool,
    rounds: np.ndarray,
    poly_v: np.ndarray,
    poly_off: np.ndarray,
    capsules: np.ndarray,
    link_r: float,
    stop_below: float,
) -> float:
    """Least clearance at samples of the straight move qa -> qb (both ends included), no
    point of the robot moving more than ``spacing`` between samples; stops below
    ``stop_below``."""
    n = qa.size
    bound = 0.0
    for j in range(n):
        bound += abs(qb[j] - qa[j]) * reach[j]
    count = int(math.ceil(bound / spacing)) + 1  # noqa: RUF046 (numba: ceil is a float)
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
            c = _posture_clear(
                work, axis, geo, pts, planar, rounds, poly_v, poly_off, capsules, link_r, stop_below
            )
            if c < best:
                best = c
                if best < stop_below:
                    return best
    return best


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
    relax_bits: int = 0,
) -> float:
    """The motion of one plan: step i unlocks ``masks[i]``; each unlocked joint of group g
    snaps to the latest earlier command of its group (0 before any: no tension; 0 too when
    bit ``2 i + g`` of ``relax_bits`` is set: the step relaxed that group's tendon first,
    docs/model.md, "Relaxing before an unlock"); then the
    unlocked joints are driven to ``vals[2 i + g]`` (``trace[i]``: the snapped posture and the
    posture after step i, as far as the motion was followed). Samples the snap edges in the
    proximal-first and in the distal-first unlocking order and the drive; returns the least
    sampled clearance (stops below ``stop_below``); the final posture into ``final``."""
    k, n = masks.shape
    q = np.zeros(n)
    s = np.zeros(n)
    a = np.zeros(n)
    e0 = np.zeros(n)
    e1 = np.zeros(n)
    work = np.zeros(n)
    pts = np.zeros((n + 2, 3))
    best = 1e300
    last = np.full(2, -1)
    for i in range(k):
        for j in range(n):
            s[j] = q[j]
            if masks[i, j]:
                v = last[axis[j]]
                relaxed = (relax_bits >> (2 * i + axis[j])) & 1
                s[j] = vals[v] if (v >= 0 and relaxed == 0) else 0.0
        for j in range(n):
            a[j] = s[j]
            if masks[i, j]:
                a[j] = vals[2 * i + axis[j]]
            trace[i, 0, j] = s[j]
            trace[i, 1, j] = a[j]
        # the posture after the step first (the most likely to collide), then the drive
        c = _segment_min(
            s,
            a,
            reach,
            spacing,
            work,
            axis,
            geo,
            pts,
            planar,
            rounds,
            poly_v,
            poly_off,
            capsules,
            link_r,
            stop_below,
        )
        best = min(best, c)
        if best < stop_below:
            return best
        # snap edges, two unlocking orders
        for order in range(2):
            for j in range(n):
                e0[j] = q[j]
            for jj in range(n):
                j = jj if order == 0 else n - 1 - jj
                if abs(s[j] - q[j]) > 1e-12:
                    for t in range(n):
                        e1[t] = e0[t]
                    e1[j] = s[j]
                    c = _segment_min(
                        e0,
                        e1,
                        reach,
                        spacing,
                        work,
                        axis,
                        geo,
                        pts,
                        planar,
                        rounds,
                        poly_v,
                        poly_off,
                        capsules,
                        link_r,
                        stop_below,
                    )
                    best = min(best, c)
                    if best < stop_below:
                        return best
                    e0[j] = s[j]
        for j in range(n):
            q[j] = a[j]
        for g in range(2):
            for j in range(n):
                if masks[i, j] and axis[j] == g:
                    last[g] = 2 * i + g
    for j in range(n):
        final[j] = q[j]
    return best


@jit
def _deviation(
    masks: np.ndarray, axis: np.ndarray, w: np.ndarray, dev: np.ndarray, dev_final: np.ndarray
) -> None:
    """Per-joint bound on the angle difference to the centre plan: along the whole motion
    (``dev``) and at the end (``dev_final``)."""
    k, n = masks.shape
    for j in range(n):
        dev[j] = 0.0
        dev_final[j] = 0.0
    last = np.full(2, -1)
    for i in range(k):
        for j in range(n):
            if masks[i, j]:
                sv = last[axis[j]]
                ws = w[sv] if sv >= 0 else 0.0
                wc = w[2 * i + axis[j]]
                dev[j] = max(dev[j], max(ws, wc))
                dev_final[j] = wc
        for g in range(2):
            for j in range(n):
                if masks[i, j] and axis[j] == g:
                    last[g] = 2 * i + g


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
) -> int:
    """Branch and bound over the commanded angles of one unlock-set sequence.

    ``relax``: a step may also relax (pay out) the tendon of a group it unlocks that an
    earlier step commanded, so that group's joints snap to 0 instead of its last command
    (docs/model.md, "Relaxing before an unlock"): a cell is pruned by collision only when
    every such variant of its centre plan collides.

    ``lo``/``hi`` (2k,): bounds of each variable (``active`` marks the variables that exist:
    group g has a joint in step i's set). Returns 0: every cell pruned (no plan of this
    sequence); 1: unresolved cells left (the one whose centre plan has the largest sampled
    clearance among those whose tip lies inside the goal window is written to
    ``best_vals``); 2: the cell budget ran out; 3: a candidate with a sampled clearance
    above ``stop_clear_m`` was found (stopped there). The collision test runs on cells whose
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
    trace = np.zeros((k, 2, n))
    final = np.zeros(n)
    pts = np.zeros((n + 2, 3))
    cells = 0
    status = 0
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
        _deviation(masks, axis, w, dev, dev_f)
        bound = 0.0
        bound_tip = 0.0
        for j in range(n):
            bound += dev[j] * reach[j]
            bound_tip += dev_f[j] * reach[j]
        # the final posture: the goal test
        for j in range(n):
            final[j] = 0.0
        for i in range(k):
            for j in range(n):
                if masks[i, j]:
                    final[j] = c[2 * i + axis[j]]
        backbone(final, axis, geo[0], geo[1], geo[2], pts)
        dx = pts[n + 1, 0] - goal[0]
        dy = pts[n + 1, 1] - goal[1]
        dz = pts[n + 1, 2] - goal[2]
        dtip = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dtip - bound_tip > tol:
            stats[1] += 1
            continue
        wmax = 0.0
        vmax = 0
        for v in range(nv):
            if w[v] > wmax:
                wmax = w[v]
                vmax = v
        # ``lb``: a lower bound on the clearance along the motion of every plan of the cell
        # (from an ancestor's test): when it is above margin - B, no sample of the centre
        # plan can prune the cell, and the test is skipped
        clear = lb
        if lb <= margin - bound and (bound <= collide_below or wmax <= w_min):
            # the final posture alone first (one sample; where pockets bite)
            clear = clearance(
                pts, planar, rounds, poly_v, poly_off, capsules, link_r, margin - bound
            )
            if clear <= margin - bound:
                stats[2] += 1
                continue
            spacing = max(bound, s_min)
            # the cell is pruned only if every relaxation variant of the centre plan collides
            clear = -1e300
            for vv in range(n_var):
                cv = plan_motion(
                    c,
                    masks,
                    axis,
                    reach,
                    spacing,
                    geo,
                    planar,
                    rounds,
                    poly_v,
                    poly_off,
                    capsules,
                    link_r,
                    margin - bound,
                    final,
                    trace,
                    variants[vv],
                )
                if cv > clear:
                    clear = cv
                if clear > margin - bound:
                    break
            if clear <= margin - bound:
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
            if dtip <= tol and clear > stats[4]:
                stats[4] = clear
                for v in range(nv):
                    best_vals[v] = c[v]
                if stop_clear_m < clear:
                    stats[0] += cells
                    return 3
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
        )
        status_count[st] += 1
        if stats[4] > before:
            for i in range(m):
                out_seq[i] = idx[i]
            for v in range(2 * m):
                out_vals[v] = vals[v]
        if st == 3:
            return
