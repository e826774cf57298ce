"""Scenes that need their witness: a 3- or 4-step plan exists, and no shorter one (proven).

The shelf-and-post family (issue 14's scene, examples/shelf-and-post.yaml, generalised):
planar-7 or spatial-7 reaches under a shelf, past a post. A scene is built as follows
(:func:`generate_scene`, deterministic in its seed, the robot and the step count; every
budget a count, never the clock):

1. **Witness** (:func:`_witness`, ideal steps from the straight, locked, untensioned start):
   the chain arcs right (unlock joints 1-7 or 2-7, -33° to -21°), its distal part curls
   back left (3-7 or 4-7, +36° to +52°), the tip part unrolls (5-7 or 6-7, +4° to +20°);
   a quarter of the time a proximal joint locked at step 1's angle joins step 3 and *snaps*
   to step 2's angle (a large snap, whose energy envelope rarely certifies among the
   obstacles). A 4-step witness turns the tip part back by 3-9° only in step 3 and adds a
   tip step (-6° to +16°) that unlocks a joint left at step 2's angle: it snaps by those
   3-9°. On spatial-7 the sets' y-joints get their own commanded
   angle (±0.4° to ±0.8°: a sweep about a millimetre out of the plane). Every commanded angle is at least 0.4° off every multiple of 3°
   (off the planner's 9° and 6° lattices); a 4-step witness without a snap of 1° or more
   is drawn again. The witness must pass the planner's certificate (the snaps' energy
   envelopes included) among the obstacles after every placement. The goal is the witness's tip (tolerance 1.5 mm).
2. **Obstacles tight against the witness** (:class:`_Builder`): every obstacle is placed
   as close as ``KEEP_CLEAR_M`` to the witness's whole swept motion (every snap order, the
   drives; sampled every 0.1°): a *shelf* over the tip (a box on planar-7, a bar on
   spatial-7) lowered to the first height clear of the sweep and then until it is tight,
   a *post* below it, by chance a *pocket* wall past the tip and a *channel* post on the
   other side; on spatial-7 two *channel walls*, one on either side in x (vertical
   capsules of 0.5 m radius, nearly flat), against swinging out of the plane.
3. **Shorter plans blocked, then proven absent** (in the step model without relaxations,
   issue 22: a step that pays a tendon out before its unlocks is not searched, and the
   scenes set ``planner.relax: false``; with relaxations the prover finds a certified
   two-step plan in ``nec-planar-3step-0``, docs/planning.md). The prover
   (:func:`rtrkit.planning.prover.prove_steps`; stopping early at a candidate with 0.3 mm
   of sampled clearance) looks for a plan with fewer steps; while it finds one, a tight
   disc/ball goes on the point of that plan's swept backbone farthest from the witness's
   (or, where that point is too near the witness's sweep for a disc of 1.5 mm, a larger
   one centred 2-6 mm beyond it that the plan's link enters by 0.5 mm or more; on
   spatial-7 ``SPATIAL_BLOCK_RULE``: 1.2 mm clear of the witness, 0.25 mm in), for at
   most ``BLOCK_ROUNDS`` rounds. The scene is kept when the prover proves that no
   plan with fewer than ``min(steps, 3)`` steps exists (4-step witnesses: no 1- or 2-step
   plan; the 3-step search, ``(2^7 - 1)^3`` unlock sequences, is beyond the prover's
   budget) and the witness re-certifies with the planner's own certificate
   (:func:`rtrkit.planning.planner.replay`) with at least ``MIN_WITNESS_CLEARANCE_M``.

The suite's files (benchmarks/clutter_suite/) are written by :func:`write_scene`: the
scenario YAML (``rtr plan`` reads it), ``*.witness.json`` (the witness's steps, its
certified clearance and pack time) and ``*.proof.json`` (the proof record).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import RtrError
from rtrkit.model.robot import Robot, load_robot
from rtrkit.model.state import RobotState
from rtrkit.planning.clutter import swept_postures
from rtrkit.planning.collision import backbone_points

FloatArray = NDArray[np.float64]
__all__ = [
    "NecessaryScene",
    "example_scene",
    "generate_scene",
    "load_suite",
    "witness_actions",
    "write_scene",
]

GOAL_TOLERANCE_M = 0.0015
LINK_RADIUS_M = 0.002
KEEP_CLEAR_M = 0.0015
"""least distance (m) between an obstacle and the witness's sampled swept links (beyond the
link radius); the sampling (0.1°) may overstate it by up to ~0.25 mm on 7 joints."""
MIN_WITNESS_CLEARANCE_M = 0.001
BLOCK_ROUNDS = 16
BLOCK_ENTER_M = 0.0005
"""a block beside a shorter plan's sweep must take in that plan's link this deep (m)."""
SPATIAL_BLOCK_RULE = (0.0012, 0.00025)
"""spatial-7's blocks: (keep clear of the witness's sweep, enter the shorter plan's link)
(m). Its four in-plane joints give shorter plans that hug the witness's sweep within
~2 mm, which a block 1.5 mm clear of it and 0.5 mm into the plan's link cannot reach."""
ATTEMPTS = 6
LATTICE_OFFSET_DEG = 0.4
SPATIAL_Y_DEG = 0.8
"""spatial-7 witnesses: the y-groups' commanded angles lie in ±[0.4°, 0.8°] (off the
lattices, and a sweep about a millimetre out of the plane, so that the channel walls
confine it; at ±[0.4°, 2.6°] the channel let shorter plans through within its width)."""
WALL_RADIUS_M = 0.5
"""spatial-7 channel walls: vertical capsules this thick (nearly flat over the chain's
reach: 1 mm of curvature over ±30 mm)."""
PROVER_W_MIN_DEG = 1.0 / 32.0
ROBOTS = {"planar": "planar-7", "spatial": "spatial-7"}


@dataclass(frozen=True)
class NecessaryScene:
    """A scene with its witness and the proof that no shorter plan exists."""

    name: str
    seed: int
    robot: str
    scenario: dict[str, Any]
    witness: tuple[dict[str, Any], ...]
    """per step: ``unlock`` (1-based joints), ``angles_deg`` (group -> commanded angle),
    ``snap_deg`` (largest snap of the step)."""
    witness_clearance_m: float
    witness_time_s: float
    proof: dict[str, Any]
    generation: dict[str, Any]


def witness_actions(
    witness: tuple[dict[str, Any], ...] | list[dict[str, Any]],
) -> list[tuple[tuple[int, ...], tuple[int, ...], dict[int, float]]]:
    """The witness as planner actions (unlock, lock, commanded angle per group, rad)."""
    out = []
    for st in witness:
        s = tuple(int(j) - 1 for j in st["unlock"])
        out.append((s, s, {"xy".index(g): math.radians(a) for g, a in st["angles_deg"].items()}))
    return out


def _off_lattice(rng: np.random.Generator, lo_deg: float, hi_deg: float) -> float:
    """A uniform angle in [lo, hi] at least LATTICE_OFFSET_DEG off every multiple of 3°."""
    while True:
        a = float(rng.uniform(lo_deg, hi_deg))
        r = a % 3.0
        if LATTICE_OFFSET_DEG <= r <= 3.0 - LATTICE_OFFSET_DEG:
            return a


def _witness(
    robot: Robot, rng: np.random.Generator, steps: int
) -> list[tuple[tuple[int, ...], dict[int, float], Any]] | None:
    """The shelf-and-post family's witness (module doc, step 1), None when a step fails."""
    n = robot.n_joints
    x = [j for j in range(n) if robot.axis_index[j] == 0]
    y = [j for j in range(n) if robot.axis_index[j] == 1]
    s1 = tuple(range(int(rng.integers(0, 2)), n))
    s2 = tuple(range(int(rng.integers(2, 4)), n))
    s3 = tuple(range(int(rng.integers(4, 6)), n))
    if steps == 3 and rng.random() < 0.25:  # a joint locked at step 1's angle joins: a snap
        s3 = tuple(sorted({int(rng.integers(s1[0], s2[0])), *s3}))
    a2 = _off_lattice(rng, 36.0, 52.0)
    plan = [
        (s1, _off_lattice(rng, -33.0, -21.0)),
        (s2, a2),
        (s3, _off_lattice(rng, 4.0, 20.0) if steps == 3 else _off_lattice(rng, a2 - 9, a2 - 3)),
    ]
    if steps == 4:  # the tip part again, with a joint left at step 2's angle: it snaps by
        # the 3-9° step 3 took the tip part from step 2's angle
        left = [j for j in s2 if j not in s3]
        s4 = tuple(sorted({*range(int(rng.integers(4, 7)), n), left[int(rng.integers(len(left)))]}))
        plan.append((s4, _off_lattice(rng, -6.0, 16.0)))
    state = RobotState.straight(robot)
    out = []
    for s, a_deg in plan:
        angles = {0: math.radians(a_deg)}
        if not robot.is_planar and any(j in y for j in s):
            angles[1] = math.radians(_off_lattice(rng, -SPATIAL_Y_DEG, SPATIAL_Y_DEG))
        if not any(j in x for j in s):
            return None
        try:
            res = ideal.step(robot, state, list(s), angle_rad=angles)
        except RtrError:
            return None
        out.append((s, angles, res))
        state = res.after
    return out


class _Builder:
    """Obstacles placed tight against the witness's swept motion (``KEEP_CLEAR_M`` away)."""

    def __init__(self, robot: Robot, swept: FloatArray) -> None:
        self.robot = robot
        self.planar = robot.is_planar
        pts = backbone_points(robot, swept)
        self.seg_a = pts[:, :-1, :].reshape(-1, 3)
        self.seg_b = pts[:, 1:, :].reshape(-1, 3)
        self.obstacles: list[dict[str, Any]] = []

    def distance(self, c: FloatArray) -> float:
        """Least distance from a point to the swept link centre-lines (m)."""
        ab = self.seg_b - self.seg_a
        den = np.maximum((ab * ab).sum(1), 1e-18)
        t = np.clip(((c - self.seg_a) * ab).sum(1) / den, 0.0, 1.0)
        return float(np.min(np.linalg.norm(self.seg_a + t[:, None] * ab - c, axis=1)))

    def nearest(self, c: FloatArray) -> FloatArray:
        """The point of the swept link centre-lines nearest to ``c``."""
        ab = self.seg_b - self.seg_a
        den = np.maximum((ab * ab).sum(1), 1e-18)
        t = np.clip(((c - self.seg_a) * ab).sum(1) / den, 0.0, 1.0)
        q = self.seg_a + t[:, None] * ab
        return q[int(np.argmin(np.linalg.norm(q - c, axis=1)))]

    def bar_distance(self, a: FloatArray, b: FloatArray) -> float:
        """Least distance from the segment a-b to the swept centre-lines (sampled 0.2 mm)."""
        k = max(2, math.ceil(float(np.linalg.norm(b - a)) / 0.0002) + 1)
        # only the swept segments that can hold the least distance (the same value as over
        # all of them): a segment's distance to the bar is at least its midpoint's minus
        # half its length, and the sampled distance at most its midpoint's plus half its
        # length plus the 0.1 mm sampling
        mid = 0.5 * (self.seg_a + self.seg_b)
        half = 0.5 * np.linalg.norm(self.seg_b - self.seg_a, axis=1)
        ba = b - a
        tm = np.clip(((mid - a) @ ba) / max(float(ba @ ba), 1e-18), 0.0, 1.0)
        dm = np.linalg.norm(a + tm[:, None] * ba - mid, axis=1)
        keep = dm - half <= float(np.min(dm + half)) + 0.0002
        seg_a, seg_b = self.seg_a[keep], self.seg_b[keep]
        ab = seg_b - seg_a
        den = np.maximum((ab * ab).sum(1), 1e-18)
        best = math.inf
        for c in np.linspace(a, b, k):  # distance()'s formulas on those segments
            t = np.clip(((c - seg_a) * ab).sum(1) / den, 0.0, 1.0)
            best = min(best, float(np.min(np.linalg.norm(seg_a + t[:, None] * ab - c, axis=1))))
        return best

    def tight_round(
        self, c: FloatArray, name: str, r_lo: float, r_hi: float, keep: float = KEEP_CLEAR_M
    ) -> bool:
        """A disc/ball at ``c`` as large as the clearance rule allows (at most ``r_hi``;
        ``keep`` from the witness's sweep)."""
        r = min(r_hi, self.distance(c) - LINK_RADIUS_M - keep)
        if r < r_lo or c[2] - r < 0.002:
            return False
        self.round_at(c, r, name)
        return True

    def round_at(self, c: FloatArray, r: float, name: str) -> None:
        """A disc (planar; y, z of ``c``) or ball of radius ``r`` at ``c``."""
        spec: dict[str, Any] = (
            {"type": "circle", "name": name, "centre": [float(c[1]), float(c[2])]}
            if self.planar
            else {"type": "sphere", "name": name, "centre": [float(v) for v in c]}
        )
        spec["radius"] = round(r, 6)
        self.obstacles.append(spec)

    def wall(self, side: float, y_c: float, name: str) -> bool:
        """A channel wall on the ``side`` (±1) of the plane x = 0: a vertical capsule of
        ``WALL_RADIUS_M`` with its axis at y = ``y_c`` over z in [-0.05, 0.2] (the whole
        chain's height), pushed in from x = ±(0.04 + R) until it is tight. Its clearance to
        a link is exactly the horizontal distance from the axis to the link minus R."""
        r = WALL_RADIUS_M
        a2 = self.seg_a[:, :2]
        ab = self.seg_b[:, :2] - a2
        den = np.maximum((ab * ab).sum(1), 1e-18)

        def gap(x: float) -> float:
            c = np.array([x, y_c])
            t = np.clip(((c - a2) * ab).sum(1) / den, 0.0, 1.0)
            return (
                float(np.min(np.linalg.norm(a2 + t[:, None] * ab - c, axis=1))) - r - LINK_RADIUS_M
            )

        z = np.concatenate([self.seg_a[:, 2], self.seg_b[:, 2]])
        if z.min() < -0.05 or z.max() > 0.2:
            return False  # the chain leaves the wall's height (cannot happen on spatial-7)
        x = side * (0.04 + r)
        for _ in range(40):  # the gap falls at most as fast as the wall moves in
            d = gap(x) - KEEP_CLEAR_M
            if d < -1e-6:
                return False
            if d < 1e-7:
                break
            x -= side * d
        if gap(x) < KEEP_CLEAR_M - 1e-6:
            return False
        self.obstacles.append(
            {"type": "capsule", "name": name, "a": [round(x, 6), round(y_c, 6), -0.05],
             "b": [round(x, 6), round(y_c, 6), 0.2], "radius": r}
        )  # fmt: skip
        return True

    def shelf(
        self, y0: float, y1: float, z_top: float, z_bottom: float, thick: float, name: str
    ) -> bool:
        """A horizontal shelf from y0 to y1 (top face at z), lowered from ``z_top`` in
        1 mm steps to the first height where it is clear of the witness's sweep (not below
        ``z_bottom``), then until it is tight."""
        z = z_top
        for _ in range(round((z_top - z_bottom) / 0.001)):  # the first free height
            a = np.array([0.0, y0, z - 0.5 * thick])
            b = np.array([0.0, y1, z - 0.5 * thick])
            if self.bar_distance(a, b) - LINK_RADIUS_M - 0.5 * thick - KEEP_CLEAR_M >= 0.0:
                break
            z -= 0.001
        for _ in range(4):  # the clearance falls at most as fast as the shelf moves
            a = np.array([0.0, y0, z - 0.5 * thick])
            b = np.array([0.0, y1, z - 0.5 * thick])
            d = self.bar_distance(a, b) - LINK_RADIUS_M - 0.5 * thick - KEEP_CLEAR_M
            if d < -1e-6:
                return False
            z -= d
        a = np.array([0.0, y0, z - 0.5 * thick])
        b = np.array([0.0, y1, z - 0.5 * thick])
        if self.bar_distance(a, b) - LINK_RADIUS_M - 0.5 * thick < KEEP_CLEAR_M - 1e-6:
            return False
        if self.planar:
            self.obstacles.append(
                {"type": "box", "name": name, "centre": [round(0.5 * (y0 + y1), 6),
                 round(z - 0.5 * thick, 6)], "size": [round(abs(y1 - y0), 6), thick]}
            )  # fmt: skip
        else:
            self.obstacles.append(
                {"type": "capsule", "name": name, "a": [0.0, round(y0, 6), round(z - 0.5 * thick, 6)],
                 "b": [0.0, round(y1, 6), round(z - 0.5 * thick, 6)], "radius": 0.5 * thick}
            )  # fmt: skip
        return True


def _shapes(b: _Builder, tip: FloatArray, rng: np.random.Generator) -> None:
    """The family's obstacles, each tight against the witness's sweep: a shelf over the
    tip, a post under it, and (by chance) a pocket disc past the tip and a channel post."""
    y_t, z_t = float(tip[1]), float(tip[2])
    b.shelf(y_t - float(rng.uniform(0.03, 0.045)), y_t + float(rng.uniform(0.002, 0.008)),
            z_t + 0.02, z_t + 0.006, 0.006, "shelf")  # fmt: skip
    for _ in range(20):
        c = np.array([0.0, y_t - float(rng.uniform(0.004, 0.016)), float(rng.uniform(0.018, 0.04))])
        if not b.planar:
            c[0] = float(rng.uniform(-0.004, 0.004))
        if b.tight_round(c, "post", 0.004, 0.0075):
            break
    if rng.random() < 0.6:  # a pocket wall past the tip
        for _ in range(20):
            c = np.array(
                [
                    0.0,
                    y_t - float(rng.uniform(0.008, 0.02)),
                    z_t + float(rng.uniform(-0.006, 0.004)),
                ]
            )
            if b.tight_round(c, "pocket", 0.002, 0.005):
                break
    if rng.random() < 0.5:  # a channel post on the other side
        for _ in range(20):
            c = np.array([0.0, float(rng.uniform(0.005, 0.03)), float(rng.uniform(0.02, 0.06))])
            if b.tight_round(c, "channel", 0.003, 0.006):
                break
    if not b.planar:  # channel walls in x: the chain cannot swing out of the plane
        y_c = 0.5 * (float(b.seg_a[:, 1].min()) + float(b.seg_a[:, 1].max()))
        for side in (-1.0, 1.0):
            b.wall(side, y_c, f"wall{'-+'[side > 0]}")


def _block(b: _Builder, results: list[Any], rng: np.random.Generator) -> bool:
    """A tight disc/ball on a shorter plan's swept backbone, at the sampled point farthest
    from the witness's sweep; False when none fits."""
    robot = b.robot
    keep, enter = (KEEP_CLEAR_M, BLOCK_ENTER_M) if b.planar else SPATIAL_BLOCK_RULE
    alt = backbone_points(robot, swept_postures(robot, results, 0.5))[:, 2:, :].reshape(-1, 3)
    cand = alt[rng.permutation(alt.shape[0])[:300]]
    dist = np.array([b.distance(c) for c in cand])
    order = np.argsort(-dist)[:6]
    for i in order:
        if b.tight_round(cand[i], f"block{len(b.obstacles)}", 0.0015, 0.006, keep):
            return True
    # the farthest points lie too near the witness's sweep, or below the base plane, for
    # such a disc: the first point (farthest first) where a disc centred on it or 2-6 mm
    # beyond it (away from the nearest witness point) fits, kept tight against the
    # witness's sweep and above z = 2 mm, and the shorter plan's link enters it by >= 0.5 mm
    for i in np.argsort(-dist):
        p = cand[i]
        u = p - b.nearest(p)
        norm = float(np.linalg.norm(u))
        for t in (0.0, 0.002, 0.004, 0.006):
            if t > 0.0 and norm < 1e-9:
                break
            c = p + (t / max(norm, 1e-9)) * u
            r = min(0.006, b.distance(c) - LINK_RADIUS_M - keep, float(c[2]) - 0.002)
            if r >= 0.0015 and r + LINK_RADIUS_M - t >= enter:
                b.round_at(c, r, f"block{len(b.obstacles)}")
                return True
    return False


def _certifies(data: dict[str, Any], obstacles: list[dict[str, Any]], wsteps: list[Any]) -> bool:
    """Whether the witness passes the planner's certificate among ``obstacles`` (the snaps'
    energy envelopes included) with at least ``MIN_WITNESS_CLEARANCE_M``."""
    from rtrkit.planning.planner import replay
    from rtrkit.planning.scenario import Scenario

    try:
        steps, _ = replay(
            Scenario.from_dict({**data, "obstacles": obstacles}),
            [(u, u, a) for u, a, _ in wsteps],
        )
    except RtrError:
        return False
    return min(s.check.min_clearance_m for s in steps) >= MIN_WITNESS_CLEARANCE_M


def generate_scene(
    seed: int,
    *,
    robot: str = "planar",
    steps: int = 3,
    block_rounds: int = BLOCK_ROUNDS,
    log: Callable[[str], None] | None = None,
) -> NecessaryScene | None:
    """One scene (module doc), or None when no attempt gave a proven scene. ``log``: a
    line per prover round."""
    from rtrkit.planning.planner import replay
    from rtrkit.planning.prover import candidate_actions, prove_steps
    from rtrkit.planning.scenario import Scenario

    say = log or (lambda _line: None)
    robot_name = ROBOTS[robot]
    rb = load_robot(robot_name)
    planar = rb.is_planar
    rng = np.random.default_rng([seed, int(planar), steps])
    name = f"nec-{robot}-{steps}step-{seed}"
    min_steps = min(steps, 3)
    rounds_used = 0
    for attempt in range(ATTEMPTS):
        wsteps = _witness(rb, rng, steps)
        if wsteps is None:
            continue
        results = [r for _, _, r in wsteps]
        snaps = [float(np.degrees(np.max(np.abs(r.snap_rad)))) for r in results]
        if steps == 4 and max(snaps) < 1.0:
            continue
        final = results[-1].after.theta_rad
        tip = backbone_points(rb, final)[-1]
        data: dict[str, Any] = {
            "name": name,
            "description": f"generated (rtrkit.planning.necessary_suite, seed {seed}): a "
            f"{steps}-step witness with snaps; no plan with fewer than {min_steps} steps "
            "(proven)",
            "robot": robot_name,
            "link_radius": LINK_RADIUS_M,
            "obstacles": [],
            "goal": {
                "tip_position": [round(float(tip[1]), 7), round(float(tip[2]), 7)]
                if planar
                else [round(float(v), 7) for v in tip],
                "position_tolerance": GOAL_TOLERANCE_M,
            },
            # the proofs cover the step model without relaxations (issue 22): its scenes plan
            # in that model, where the witness is necessary
            "planner": {"time_limit_s": 10.0, "relax": False},
        }
        b = _Builder(rb, swept_postures(rb, results, 0.1))
        _shapes(b, tip, rng)
        if not b.obstacles or not _certifies(data, b.obstacles, wsteps):
            say(f"{name} attempt {attempt}: the witness does not certify among the shapes")
            continue
        blocked = 0
        proof = None
        for _round in range(block_rounds + 1):
            rounds_used += 1
            sc = Scenario.from_dict({**data, "obstacles": b.obstacles})
            pr = prove_steps(
                sc, min_steps, w_min_deg=PROVER_W_MIN_DEG, stop_clear_m=0.0003, relax=False
            )
            cand = pr.candidate
            say(
                f"{name} attempt {attempt} round {_round}: {len(b.obstacles)} obstacles, "
                f"proven {pr.proven}, candidate {cand}, "
                f"{sum(lp.seconds for lp in pr.lengths):.1f} s"
            )
            if pr.proven:
                proof = pr
                break
            if cand is None or _round == block_rounds:
                break
            try:
                state = RobotState.straight(rb)
                alt = []
                for u, _m, ang in candidate_actions(cand):
                    res = ideal.step(rb, state, list(u), angle_rad=ang)
                    alt.append(res)
                    state = res.after
            except RtrError as exc:
                say(f"  candidate does not replay: {exc}")
                break
            if not _block(b, alt, rng):
                say("  nothing placed across the candidate")
                break
            if not _certifies(data, b.obstacles, wsteps):
                say("  the witness does not certify with the new obstacle")
                break
            blocked += 1
        if proof is None:
            continue
        data["obstacles"] = b.obstacles
        sc = Scenario.from_dict(data)
        try:
            wsteps_cert, program = replay(sc, [(u, u, a) for u, a, _ in wsteps])
        except RtrError as exc:
            say(f"  witness does not certify: {exc}")
            continue
        clearance = min(s.check.min_clearance_m for s in wsteps_cert)
        say(f"  witness clearance {clearance * 1e3:.3f} mm")
        if clearance < MIN_WITNESS_CLEARANCE_M:
            continue
        witness = tuple(
            {
                "unlock": [j + 1 for j in u],
                "angles_deg": {"xy"[g]: round(math.degrees(a), 6) for g, a in ang.items()},
                "snap_deg": round(snaps[i], 4),
            }
            for i, (u, ang, _) in enumerate(wsteps)
        )
        return NecessaryScene(
            name,
            seed,
            robot_name,
            data,
            witness,
            float(clearance),
            float(program.total_time_s),
            proof.to_dict(),
            {
                "attempt": attempt,
                "prover_rounds": rounds_used,
                "blocked_shorter_plans": blocked,
                "keep_clear_m": KEEP_CLEAR_M,
            },
        )
    return None


SHELF_AND_POST_WITNESS = (
    {"unlock": [1, 2, 3, 4, 5, 6, 7], "angles_deg": {"x": -27.6}},
    {"unlock": [3, 4, 5, 6, 7], "angles_deg": {"x": 47.1}},
    {"unlock": [5, 6, 7], "angles_deg": {"x": 11.9}},
)
"""the hand-built witness of examples/shelf-and-post.yaml (issue 14; no snaps)."""


def example_scene(
    path: Path, witness: tuple[dict[str, Any], ...] = SHELF_AND_POST_WITNESS
) -> NecessaryScene:
    """A hand-built scene file with its witness, proven like a generated one."""
    import yaml

    from rtrkit.planning.planner import replay
    from rtrkit.planning.prover import prove_steps
    from rtrkit.planning.scenario import Scenario

    data = yaml.safe_load(path.read_text())
    data["planner"] = {"time_limit_s": 10.0, "relax": False}
    sc = Scenario.from_dict(data)
    steps, program = replay(sc, witness_actions(witness))
    proof = prove_steps(sc, min(len(witness), 3), w_min_deg=PROVER_W_MIN_DEG, relax=False)
    snaps = [float(np.degrees(np.max(np.abs(s.snapped.theta_rad - s.before.theta_rad))))
             for s in steps]  # fmt: skip
    return NecessaryScene(
        f"nec-planar-{len(witness)}step-{data['name']}",
        -1,
        data["robot"],
        data,
        tuple({**w, "snap_deg": round(snaps[i], 4)} for i, w in enumerate(witness)),
        float(min(s.check.min_clearance_m for s in steps)),
        float(program.total_time_s),
        proof.to_dict(),
        {"source": str(path.name), "hand_built": True},
    )


def write_scene(scene: NecessaryScene, folder: Path) -> list[Path]:
    """The scene's three files in ``folder``: NAME.yaml, NAME.witness.json, NAME.proof.json."""
    import yaml

    folder.mkdir(parents=True, exist_ok=True)
    base = folder / scene.name
    head = (
        f"# {scene.name}: generated by rtrkit.planning.necessary_suite (seed {scene.seed}).\n"
        f"# Witness ({len(scene.witness)} steps, certified clearance "
        f"{scene.witness_clearance_m * 1e3:.2f} mm, {scene.witness_time_s:.3f} s on the pack):\n"
        + "".join(
            f"#   step {i + 1}: unlock {st['unlock']}, command "
            + ", ".join(f"{g} {a:+.3f} deg" for g, a in st["angles_deg"].items())
            + (f" (snaps {st['snap_deg']:.2f} deg)" if st["snap_deg"] > 1e-6 else "")
            + "\n"
            for i, st in enumerate(scene.witness)
        )
        + f"# Proof: {scene.proof['claim']} (proven: {scene.proof['proven']}).\n"
    )
    paths = [base.with_suffix(".yaml"), Path(f"{base}.witness.json"), Path(f"{base}.proof.json")]
    paths[0].write_text(head + yaml.safe_dump(scene.scenario, sort_keys=False))
    paths[1].write_text(
        json.dumps(
            {
                "scene": scene.name,
                "robot": scene.robot,
                "seed": scene.seed,
                "steps": list(scene.witness),
                "clearance_m": scene.witness_clearance_m,
                "pack_time_s": scene.witness_time_s,
                "generation": scene.generation,
            },
            indent=1,
        )
        + "\n"
    )
    paths[2].write_text(json.dumps(scene.proof, indent=1) + "\n")
    return paths


def load_suite(folder: Path) -> list[dict[str, Any]]:
    """Every scene of a suite folder: ``{"name", "path", "scenario" (dict), "witness",
    "proof"}``, sorted by name."""
    import yaml

    out = []
    for p in sorted(folder.glob("*.yaml")):
        w = Path(f"{p.with_suffix('')}.witness.json")
        pr = Path(f"{p.with_suffix('')}.proof.json")
        if not w.exists():
            continue
        out.append(
            {
                "name": p.stem,
                "path": p,
                "scenario": yaml.safe_load(p.read_text()),
                "witness": json.loads(w.read_text()),
                "proof": json.loads(pr.read_text()) if pr.exists() else None,
            }
        )
    return out
