"""An independent re-check of a plan from its JSON alone (no rtrkit imports).

Re-derives the motion from docs/model.md's conventions: forward kinematics from 4×4 transforms,
the snap of every unlocked joint (every unlocking order), the drive (group angles linear),
and the clearance of links sampled as points (every 0.2 mm) against each obstacle's solid
with point-distance formulas (a different formulation from rtrkit.planning.collision's segment
distances). Used by the planning tests on every plan they produce.

The configurations of a step's motion are checked in batches (one segment at a time:
:func:`chain_points_batch`, :func:`clearance_batch`): the same transforms, the same point
samples and the same distance formulas as :func:`chain_points` and :func:`clearance` on one
configuration (equal to rounding, 1e-15 m), some 20 times faster.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

POINT_SPACING_M = 0.0002
MAX_JOINT_STEP_RAD = math.radians(0.05)


def _rot(axis: str, t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def chain_points(params: dict, theta: np.ndarray) -> np.ndarray:
    """Base, joints 1..N, tip: (N + 2, 3) from T(0→1) = Trans(0,0,d3) Rot(a1, θ1), T(n→n+1) =
    Trans(0,0,L) Rot(a, θ); tip at (0, 0, tip_offset) of frame N."""
    axes = params["axes"]
    d3, pitch, tip = params["d3_m"], params["pitch_m"], params["tip_offset_m"]
    T = np.eye(4)
    pts = [np.zeros(3)]
    for j, a in enumerate(axes):
        step = np.eye(4)
        step[2, 3] = d3 if j == 0 else pitch
        step[:3, :3] = _rot(a, float(theta[j]))
        T = T @ step
        pts.append(T[:3, 3].copy())
    pts.append(T[:3, 3] + tip * T[:3, 2])
    return np.array(pts)


def _rot_batch(axis: str, t: np.ndarray) -> np.ndarray:
    """:func:`_rot` of each angle of ``t`` (K,): (K, 3, 3)."""
    c, s = np.cos(t), np.sin(t)
    r = np.zeros((len(t), 3, 3))
    if axis == "x":
        r[:, 0, 0] = 1.0
        r[:, 1, 1], r[:, 1, 2], r[:, 2, 1], r[:, 2, 2] = c, -s, s, c
    else:
        r[:, 1, 1] = 1.0
        r[:, 0, 0], r[:, 0, 2], r[:, 2, 0], r[:, 2, 2] = c, s, -s, c
    return r


def chain_points_batch(params: dict, thetas: np.ndarray) -> np.ndarray:
    """:func:`chain_points` of each row of ``thetas`` (K, N): (K, N + 2, 3). The 4×4 product
    T(n) = T(n-1) Trans(0,0,L) Rot(a, θ) written out: the origin moves by L along the
    previous frame's z axis, then the frame turns."""
    axes = params["axes"]
    d3, pitch, tip = params["d3_m"], params["pitch_m"], params["tip_offset_m"]
    k = len(thetas)
    rot = np.broadcast_to(np.eye(3), (k, 3, 3)).copy()
    origin = np.zeros((k, 3))
    pts = [origin]
    for j, a in enumerate(axes):
        origin = origin + (d3 if j == 0 else pitch) * rot[:, :, 2]
        rot = rot @ _rot_batch(a, thetas[:, j])
        pts.append(origin)
    pts.append(origin + tip * rot[:, :, 2])
    return np.stack(pts, axis=1)


def _link_samples_batch(pts: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`_link_samples` of each chain of ``pts`` (K, N + 2, 3), as arrays (K', P, 3)
    of the chains whose links get the same sample counts (all of them, but for rounding)."""
    lengths = np.linalg.norm(np.diff(pts, axis=1), axis=2)  # (K, N + 1)
    counts = np.maximum(2, np.ceil(lengths / POINT_SPACING_M).astype(int) + 1)
    out = []
    for row in np.unique(counts, axis=0):
        sel = np.all(counts == row, axis=1)
        p = pts[sel]
        parts = []
        for i, k in enumerate(row):
            s = np.linspace(0, 1, int(k))[None, :, None]
            a, b = p[:, i, None, :], p[:, i + 1, None, :]
            parts.append(a + s * (b - a))
        out.append((sel, np.concatenate(parts, axis=1)))
    return out


def _link_samples(pts: np.ndarray) -> np.ndarray:
    out = []
    for a, b in itertools.pairwise(pts):
        k = max(2, math.ceil(np.linalg.norm(b - a) / POINT_SPACING_M) + 1)
        s = np.linspace(0, 1, k)[:, None]
        out.append(a + s * (b - a))
    return np.concatenate(out)


def _inside_polygon(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    inside = np.zeros(len(p), dtype=bool)
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        cond = (a[1] > p[:, 1]) != (b[1] > p[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[0] + (p[:, 1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside ^= cond & (p[:, 0] < xc)
    return inside


def _point_seg(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def point_distance(ob: dict, p3: np.ndarray, planar: bool) -> np.ndarray:
    """Distance of points (m, 3) to an obstacle's solid (0 inside)."""
    kind = ob["type"]
    if planar:
        p = p3[:, 1:]
        if kind == "circle":
            return np.maximum(
                np.linalg.norm(p - np.array(ob["centre_m"]), axis=1) - ob["radius_m"], 0.0
            )
        v = np.array(ob["vertices_m"])
        d = np.min([_point_seg(p, v[i], v[(i + 1) % len(v)]) for i in range(len(v))], axis=0)
        return np.where(_inside_polygon(p, v), 0.0, d)
    if kind == "sphere":
        return np.maximum(
            np.linalg.norm(p3 - np.array(ob["centre_m"]), axis=1) - ob["radius_m"], 0.0
        )
    if kind == "box":
        q = np.abs(p3 - np.array(ob["centre_m"])) - 0.5 * np.array(ob["size_m"])
        return np.linalg.norm(np.maximum(q, 0.0), axis=1)
    if kind == "capsule":
        return np.maximum(
            _point_seg(p3, np.array(ob["a_m"]), np.array(ob["b_m"])) - ob["radius_m"], 0.0
        )
    raise ValueError(kind)


def clearance(scenario: dict, theta: np.ndarray) -> float:
    params = scenario["robot_parameters"]
    pts = _link_samples(chain_points(params, theta))
    planar = bool(params["planar"])
    r = scenario["link_radius_m"]
    if not scenario["obstacles"]:
        return math.inf
    return float(min(point_distance(ob, pts, planar).min() for ob in scenario["obstacles"]) - r)


def clearance_batch(scenario: dict, thetas: np.ndarray) -> np.ndarray:
    """:func:`clearance` of each row of ``thetas`` (K, N): (K,)."""
    params = scenario["robot_parameters"]
    out = np.full(len(thetas), math.inf)
    if not scenario["obstacles"]:
        return out
    planar = bool(params["planar"])
    r = scenario["link_radius_m"]
    for sel, pts in _link_samples_batch(chain_points_batch(params, thetas)):
        k, n = pts.shape[:2]
        flat = pts.reshape(k * n, 3)
        d = np.min(
            [
                point_distance(ob, flat, planar).reshape(k, n).min(axis=1)
                for ob in scenario["obstacles"]
            ],
            axis=0,
        )
        out[sel] = d - r
    return out


def _segment(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    k = max(2, math.ceil(np.max(np.abs(b - a)) / MAX_JOINT_STEP_RAD) + 1)
    s = np.linspace(0, 1, k)[:, None]
    return a + s * (b - a)


def step_motion(before: np.ndarray, snapped: np.ndarray, after: np.ndarray) -> list[np.ndarray]:
    """Configurations of one step: each snapping joint's swing in every unlocking order
    (every edge of the box), then the drive."""
    snapping = [j for j in range(len(before)) if abs(snapped[j] - before[j]) > 1e-12]
    moves = []
    for done in itertools.product((False, True), repeat=len(snapping)):
        base = before.copy()
        for flag, j in zip(done, snapping, strict=True):
            if flag:
                base[j] = snapped[j]
        for flag, j in zip(done, snapping, strict=True):
            if not flag:
                end = base.copy()
                end[j] = snapped[j]
                moves.append(_segment(base, end))
    moves.append(_segment(snapped, after))
    return moves


def check_plan(data: dict) -> dict:
    """Re-check a feasible plan's JSON; raise AssertionError naming the first problem.
    Returns the least clearance found (m) and the number of configurations checked."""
    assert data["feasible"], data.get("reason")
    sc = data["scenario"]
    params = sc["robot_parameters"]
    axes = params["axes"]
    limits = np.radians(params["limit_deg"])
    theta = np.radians(sc["start"]["theta_deg"])
    locked = np.array(sc["start"]["locked"])
    worst = math.inf
    count = 0
    for st in data["steps"]:
        unlock = [j - 1 for j in st["unlock"]]
        lock = [j - 1 for j in st["lock"]]
        assert all(locked[j] for j in unlock), (
            f"step {st['step']} unlocks a joint that is not locked"
        )
        moving = set(lock)
        assert set(unlock) <= moving and all((j in moving) or locked[j] for j in range(len(axes)))
        snapped = np.radians(st["theta_after_unlock_deg"])
        after = np.radians(st["theta_deg"])
        for j in range(len(axes)):
            if j not in moving:
                assert abs(snapped[j] - theta[j]) < 1e-12 and abs(after[j] - theta[j]) < 1e-12, (
                    f"step {st['step']}: joint {j + 1} is locked but moves"
                )
        for g in "xy":
            js = [j for j in moving if axes[j] == g]
            if js:
                assert np.ptp(after[js]) < 1e-9, (
                    f"step {st['step']}: free {g}-joints end at different angles"
                )
                snap_js = [j for j in js if j in unlock]
                if snap_js:
                    assert np.ptp(snapped[snap_js]) < 1e-9, (
                        f"step {st['step']}: {g}-joints snap apart"
                    )
        assert np.all(np.abs(after) <= limits + 1e-9) and np.all(np.abs(snapped) <= limits + 1e-9)
        for seg in step_motion(theta, snapped, after):
            cs = clearance_batch(sc, seg)
            count += len(seg)
            worst = min(worst, float(cs.min()))
            bad = np.flatnonzero(~(cs > 0.0))
            if len(bad):
                c, q = float(cs[bad[0]]), seg[bad[0]]
                raise AssertionError(
                    f"step {st['step']}: collision (clearance {c:.3g} m) at {np.degrees(q).round(2)}"
                )
        theta = after
        locked = np.ones(len(axes), dtype=bool)
    goal = sc["goal"]
    if goal["type"] == "configuration":
        assert np.max(np.abs(np.degrees(theta) - goal["theta_deg"])) <= goal["tolerance_deg"] + 1e-9
    else:
        pts = chain_points(params, theta)
        assert (
            np.linalg.norm(pts[-1] - np.array(goal["tip_position_m"]))
            <= goal["position_tolerance_m"] + 1e-12
        )
        if "direction" in goal:
            z = (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])
            ang = math.degrees(math.acos(np.clip(z @ np.array(goal["direction"]), -1, 1)))
            assert ang <= goal["heading_tolerance_deg"] + 1e-9
    return {"min_clearance_m": worst, "configurations": count}
