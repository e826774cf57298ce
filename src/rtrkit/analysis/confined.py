"""Confined spaces: workspace and dexterity with joints locked, and inside a channel.

**Locked joints** (``--lock 1..4=20``): a locked joint keeps one angle, so its stage of the
workspace lemma (:func:`rtrkit.analysis.workspace.propagate`) is a single rigid motion
(``ranges_rad`` with ``lo == hi``). With joints 1..m locked the result is the *local
workspace* of the free distal joints: the workspace of the (N − m)-joint robot whose base
is the hole plane of link m, mapped by the locked chain's rigid motion, on the base-frame
lattice. Local dexterity: the free divisions start at joint m + 1 with the locked chain's
heading ψ; the target is written in that frame, D_p is invariant, headings shift by ψ.

**Collision-aware workspace** (``--channel SCENARIO``): only configurations whose whole
body is clear count. This module does not know obstacles (the analysis layer imports only
the model): it takes a *clearance function* ``c(θ)`` (K, n) -> (K,) m, positive when clear,
that is 1-Lipschitz in the positions of the body's points, *per link* (a distance to obstacles minus a
radius is; :meth:`rtrkit.planning.collision.CollisionModel.link_clearances` is such a function, and the CLI
passes it in). A box of the free parameters with centre ``c`` and half-widths ``w_p`` moves
no point of link i more than ``b_i = Σ_p w_p R_{p,i}`` from where it is at ``c``
(``R_{p,i}``: the chain length from the joints of parameter p to link i's far end; 0 for a
link that does not move with them, e.g. every link of a locked proximal chain), so

* ``c_i(centre) > b_i`` for every link: every configuration of the box is clear: its tips
  are the workspace of the box, by the lemma with the box's ranges (grid-exact);
* ``c_i(centre) + b_i <= 0`` for some link: every configuration collides: dropped;
* otherwise the box is halved along its widest ``w_p R_p`` (``R_p``: reach to the tip).

A clear box whose tip bound ``b`` exceeds ``sample_below · h`` is propagated; a box of
``b <= sample_below · h`` (clear or undecided) is sampled at its centre and corners, and
its clear samples kept.

So the result is exact (up to the lemma's grid) in the large clear boxes, and sampled
elsewhere (an inner estimate there: a box's tips can reach cells that none of its samples
falls in); the brute-force comparison in the tests and the benchmark says how close. :func:`sample_constrained` is the
brute-force cross-check (random configurations, clear ones binned). See
docs/confined.md.
"""

from __future__ import annotations

import itertools
import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtrkit.analysis import box_search_cost as _cost
from rtrkit.analysis.box_search_cost import (
    BoxSearchCost,
    _ceil_mm,
    box_search_cost,
    link_reach_m,
    reach_beyond_m,
)
from rtrkit.analysis.cells import BoolArray, CellSet, FloatArray, IntArray, _cellset_from_keys
from rtrkit.analysis.divisions import divisions_of
from rtrkit.analysis.heading_intervals import TWO_PI, _wrap, arc_measure
from rtrkit.analysis.planar_dexterity import (
    DexterityResult,
    _default_res,
    _target_yz,
    dexterity_of_divisions,
)
from rtrkit.analysis.workspace import (
    Comparison,
    Progress,
    WorkspaceResult,
    _chain,
    _kind,
    compare,
    parameter_map,
    propagate,
    workspace,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import tip_heading_rad, tip_pose_batch
from rtrkit.model.robot import Robot

#: (K, n) joint angles (rad) -> (K, N + 1) clearance of each link (m; > 0 clear), each
#: 1-Lipschitz in that link's points: link 0 from the base to joint 1, link i from joint i to
#: joint i + 1, link N from joint N to the tip (the links of
#: :func:`rtrkit.planning.collision.link_segments`).
ClearanceFn = Callable[[FloatArray], FloatArray]

_LOCK_RE = re.compile(r"^\s*(\d+)\s*(?:\.\.\s*(\d+))?\s*=\s*(.+)$")


# ---- locks -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Locks:
    """Locked joints (1-based) and their angles (rad)."""

    joints: tuple[int, ...]
    angles_rad: tuple[float, ...]

    @property
    def proximal_count(self) -> int:
        """m when exactly joints 1..m are locked, else 0."""
        m = len(self.joints)
        return m if tuple(sorted(self.joints)) == tuple(range(1, m + 1)) else 0

    def describe(self) -> str:
        if not self.joints:
            return "no joints locked"
        if self.proximal_count and len(set(self.angles_rad)) == 1:
            return (
                f"joints 1..{self.proximal_count} locked at {math.degrees(self.angles_rad[0]):.6g}°"
            )
        parts = [
            f"{j}={math.degrees(a):.6g}°" for j, a in zip(self.joints, self.angles_rad, strict=True)
        ]
        return "locked " + ", ".join(parts)

    def summary(self) -> dict[str, Any]:
        return {
            "locked_joints": list(self.joints),
            "locked_theta_deg": [math.degrees(a) for a in self.angles_rad],
        }


def parse_locks(robot: Robot, specs: Sequence[str]) -> Locks:
    """``["1..4=20"]``, ``["1..4=20,10,0,-5"]``, ``["1=5", "2=-5"]`` (degrees) -> :class:`Locks`."""
    out: dict[int, float] = {}
    n = robot.n_joints
    for spec in specs:
        m = _LOCK_RE.match(spec)
        if m is None:
            raise CommandError(
                f"--lock {spec!r}: give JOINTS=DEGREES, e.g. 1..4=20 or 1..4=20,10,0,-5 or 3=15"
            )
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if not (1 <= a <= b <= n):
            raise CommandError(f"--lock {spec!r}: joints must satisfy 1 <= first <= last <= {n}")
        try:
            vals = [float(v) for v in m.group(3).split(",")]
        except ValueError:
            raise CommandError(f"--lock {spec!r}: angles must be numbers (degrees)") from None
        joints = list(range(a, b + 1))
        if len(vals) == 1:
            vals = vals * len(joints)
        if len(vals) != len(joints):
            raise CommandError(
                f"--lock {spec!r}: {len(vals)} angles for {len(joints)} joints; give one or "
                f"{len(joints)}"
            )
        for j, v in zip(joints, vals, strict=True):
            lim = math.degrees(float(robot.limit_rad[j - 1]))
            if not math.isfinite(v) or abs(v) > lim + 1e-9:
                raise CommandError(
                    f"--lock {spec!r}: joint {j} at {v:g}° is outside its limit [-{lim:g}, {lim:g}]°"
                )
            if j in out:
                raise CommandError(f"--lock: joint {j} is given twice")
            out[j] = math.radians(v)
    js = tuple(sorted(out))
    return Locks(js, tuple(out[j] for j in js))


def lock_ranges(robot: Robot, locks: Locks) -> FloatArray:
    """(n, 2) joint ranges: ``[θ, θ]`` for a locked joint, ``±limit`` for a free one."""
    lim = np.asarray(robot.limit_rad, dtype=float)
    r = np.stack([-lim, lim], axis=1)
    for j, a in zip(locks.joints, locks.angles_rad, strict=True):
        r[j - 1] = a
    if robot.segments is not None:  # a TDR segment shares one angle per axis group
        for s in range(len(robot.segments)):
            js = np.flatnonzero(robot.segment_index == s)
            for g in (0, 1):
                gj = [j for j in js if robot.axis_index[j] == g]
                lk = [j for j in gj if (j + 1) in locks.joints]
                if lk and len(lk) != len(gj):
                    raise CommandError(
                        f"--lock: TDR segment {s + 1} shares one angle; lock all of its joints "
                        f"{[j + 1 for j in gj]} or none"
                    )
                if lk and np.ptp(r[lk, 0]) > 0:
                    raise CommandError(
                        f"--lock: TDR segment {s + 1} shares one angle; give its joints one angle"
                    )
    return r


# ---- collision-aware workspace ----------------------------------------------------------------


@dataclass(frozen=True)
class ConstrainedStats:
    """What the box search did."""

    clear_boxes_propagated: int
    clear_boxes_sampled: int
    colliding_boxes: int
    boundary_boxes_sampled: int
    clearance_evaluations: int
    samples_kept: int

    def summary(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _plane_cols(robot: Robot) -> list[int]:
    if robot.is_planar:
        return [1, 2] if robot.axis_index[0] == 0 else [0, 2]
    return [0, 1, 2]


def _union(step_m: float, dim: int, sets: list[CellSet], keys: list[IntArray]) -> CellSet:
    allk = [s.indices() for s in sets if s.cells] + [k for k in keys if k.shape[0]]
    if not allk:
        return _cellset_from_keys(np.zeros((0, dim), dtype=np.int64), step_m, dim)
    return _cellset_from_keys(np.unique(np.concatenate(allk), axis=0), step_m, dim)


def _in_chunks(clearance: ClearanceFn, theta: FloatArray, rows: int = 32_768) -> FloatArray:
    """``clearance`` on blocks of ``rows`` configurations (bounds its temporary memory)."""
    if theta.shape[0] <= rows:
        return clearance(theta)
    return np.concatenate([clearance(theta[i : i + rows]) for i in range(0, theta.shape[0], rows)])


class _BoxSearch:
    """The state of one :func:`constrained_workspace` search: results and counters."""

    def __init__(
        self,
        robot: Robot,
        step_m: float,
        clearance: ClearanceFn,
        pmap: IntArray,
        sample_below: float,
    ) -> None:
        self.robot, self.h, self.clearance, self.pmap = robot, step_m, clearance, pmap
        self.target = sample_below * step_m
        m = int(pmap.max()) + 1
        reach = reach_beyond_m(robot)
        self.w = np.array([reach[pmap == p].sum() for p in range(m)])  # (m,) tip: m per rad
        lr = link_reach_m(robot)
        self.wl = np.stack([lr[pmap == p].sum(axis=0) for p in range(m)])  # (m, N + 1)
        self.cols = _plane_cols(robot)
        self.sets: list[CellSet] = []
        self.keys: list[IntArray] = []
        self.n_prop = self.n_clear_s = self.n_coll = self.n_bnd = self.evals = self.kept = 0

    def sample(self, c: FloatArray, hw: FloatArray, check: bool) -> None:
        """Keep the tips of the centre and corners of boxes (c, hw) (B, m) (the clear ones
        when ``check``); corners only along the free axes (a locked angle has width 0)."""
        mm = c.shape[1]
        free = np.flatnonzero(hw.max(axis=0) > 0)
        u = np.zeros((1 + 2**free.size, mm))
        u[1:, free] = np.array(list(itertools.product((-1.0, 1.0), repeat=free.size)))
        th = (c[:, None, :] + u[None, :, :] * hw[:, None, :]).reshape(-1, mm)[:, self.pmap]
        if check:
            ok = np.all(_in_chunks(self.clearance, th) > 0, axis=1)
            self.evals += th.shape[0]
            th = th[ok]
        if th.shape[0]:
            pos, _ = tip_pose_batch(self.robot, th)
            self.keys.append(
                np.unique(np.floor(pos[:, self.cols] / self.h).astype(np.int64), axis=0)
            )
            self.kept += th.shape[0]

    def decide(self, centre: FloatArray, half: FloatArray) -> BoolArray:
        """Decide the boxes (B, m) that can be; returns the (B,) mask of those to split."""
        c = _in_chunks(self.clearance, centre[:, self.pmap])  # (B, N + 1)
        self.evals += centre.shape[0]
        bound = half @ self.w
        lb = half @ self.wl  # (B, N + 1): how far each link's points can move in the box
        clear = np.all(c > lb, axis=1)
        coll = np.any(c + lb <= 0, axis=1)
        self.n_coll += int(coll.sum())
        big = clear & (bound > self.target)
        for i in np.flatnonzero(big):
            rng = np.stack([centre[i] - half[i], centre[i] + half[i]], axis=1)[self.pmap]
            cs, _ = propagate(self.robot, self.h, ranges_rad=rng)
            self.sets.append(cs)
            self.n_prop += 1
        small = clear & ~big
        if small.any():
            self.sample(centre[small], half[small], check=False)
            self.n_clear_s += int(small.sum())
        tiny = ~coll & ~clear & (bound <= self.target)
        if tiny.any():
            self.sample(centre[tiny], half[tiny], check=True)
            self.n_bnd += int(tiny.sum())
        return ~coll & ~clear & ~tiny

    def stats(self) -> ConstrainedStats:
        return ConstrainedStats(
            self.n_prop, self.n_clear_s, self.n_coll, self.n_bnd, self.evals, self.kept
        )


def constrained_workspace(
    robot: Robot,
    step_m: float,
    clearance: ClearanceFn,
    *,
    ranges_rad: FloatArray | None = None,
    label: str = "channel",
    sample_below: float = 4.0,
    max_boxes: int | None = None,
    progress: Progress = None,
) -> WorkspaceResult:
    """Tip cells of the configurations within ``ranges_rad`` whose ``clearance`` is > 0
    (branch and bound on boxes of the free parameters; see the module doc).

    ``progress(done, 1000)``: the per mille of the parameter box decided so far (a box of
    level d is 2**-d of it), reported every few thousand clearance evaluations. Raises
    :class:`CommandError` naming the level, the frontier and a step that fits when more than
    ``max_boxes`` (default :data:`rtrkit.analysis.box_search_cost.MAX_BOXES`) boxes are
    undecided at once.
    """
    max_boxes = _cost.MAX_BOXES if max_boxes is None else max_boxes
    t0 = time.perf_counter()
    h = float(step_m)
    pmap, plo, phi = parameter_map(robot, ranges_rad)
    search = _BoxSearch(robot, h, clearance, pmap, sample_below)
    centre = ((plo + phi) / 2)[None, :]
    half = ((phi - plo) / 2)[None, :]
    # boxes per batch: about 2**15 clearance evaluations when each box is sampled
    batch = max(64, 2**15 // (1 + 2 ** int(np.count_nonzero(half > 0))))
    level, decided = 0, 0.0  # the frontier's level; the fraction of the box decided
    while centre.shape[0]:
        if centre.shape[0] > max_boxes:
            cost = box_search_cost(
                robot, h, ranges_rad=ranges_rad, sample_below=sample_below, max_boxes=max_boxes
            )
            raise CommandError(
                f"{robot.name}: the collision-aware box search stopped at level {level} of "
                f"{cost.depth} with {centre.shape[0]} undecided boxes (limit {max_boxes}), "
                f"{decided:.1%} of the {cost.free_parameters} free joint angles' box decided, "
                f"after {search.evals} clearance evaluations ({time.perf_counter() - t0:.0f} s). "
                f"Lock proximal joints (--lock 1..m=DEG) or give --step "
                f"{_ceil_mm(cost.safe_step_m)} or coarser (from there on it cannot overflow)"
            )
        keep = np.zeros(centre.shape[0], dtype=bool)
        for i0 in range(0, centre.shape[0], batch):
            sl = slice(i0, i0 + batch)
            keep[sl] = split = search.decide(centre[sl], half[sl])
            decided += float(split.size - int(split.sum())) * 2.0**-level
            if progress is not None:
                progress(min(int(decided * 1000), 1000), 1000)
        centre, half = centre[keep], half[keep]
        if not centre.shape[0]:
            break
        ax = np.argmax(half * search.w, axis=1)
        rows = np.arange(centre.shape[0])
        half = half.copy()
        half[rows, ax] *= 0.5
        lo_c, hi_c = centre.copy(), centre.copy()
        lo_c[rows, ax] -= half[rows, ax]
        hi_c[rows, ax] += half[rows, ax]
        centre = np.concatenate([lo_c, hi_c])
        half = np.concatenate([half, half])
        level += 1
    return WorkspaceResult(
        robot=robot.name,
        kind=_kind(robot) + f", {label}",
        dim=len(search.cols),
        plane=_chain(robot).plane,
        method="box-search",
        step_m=h,
        cells=_union(h, len(search.cols), search.sets, search.keys),
        seconds=time.perf_counter() - t0,
        extra={"search": search.stats().summary()},
    )


def sample_constrained(
    robot: Robot,
    step_m: float,
    clearance: ClearanceFn,
    samples: int,
    *,
    ranges_rad: FloatArray | None = None,
    seed: int = 0,
) -> CellSet:
    """Brute force: random configurations within the ranges, the clear ones' tips binned."""
    if samples < 1:
        raise CommandError(f"samples {samples}: give at least 1")
    pmap, plo, phi = parameter_map(robot, ranges_rad)
    rng = np.random.default_rng(seed)
    cols = _plane_cols(robot)
    keys: list[IntArray] = []
    done = 0
    while done < samples:
        nb = min(250_000, samples - done)
        q = plo + rng.uniform(0.0, 1.0, size=(nb, plo.size)) * (phi - plo)
        th = q[:, pmap]
        th = th[np.all(_in_chunks(clearance, th) > 0, axis=1)]
        if th.shape[0]:
            pos, _ = tip_pose_batch(robot, th)
            keys.append(np.unique(np.floor(pos[:, cols] / step_m).astype(np.int64), axis=0))
        done += nb
    return _union(step_m, len(cols), [], keys)


# ---- local dexterity --------------------------------------------------------------------------


@dataclass(frozen=True)
class LocalFrame:
    """Where the free divisions start: joint m + 1's position (y, z) and the heading ψ (rad)."""

    base_yz_m: tuple[float, float]
    heading_rad: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_local(self, yz_m: Sequence[float]) -> tuple[float, float]:
        """A base-frame (y, z) point in the frame at the free chain's start (heading 0 = +z)."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        vy, vz = yz_m[0] - self.base_yz_m[0], yz_m[1] - self.base_yz_m[1]
        # local z = (−sin ψ, cos ψ), local y = (cos ψ, sin ψ) (heading positive toward −y)
        return vy * c + vz * s, -vy * s + vz * c


def locked_chain_frame(robot: Robot, locks: Locks) -> LocalFrame:
    """The frame at joint m + 1 of a planar x-axis robot with joints 1..m locked."""
    m = locks.proximal_count
    if m == 0 or m >= robot.n_joints:
        raise CommandError(
            "local dexterity needs joints 1..m locked (a proximal block) and at least one free "
            f"joint; got {list(locks.joints)} of {robot.n_joints}"
        )
    if not robot.is_planar or robot.axis_index[0] != 0:
        raise CommandError(f"{robot.name}: local dexterity needs a planar robot with x-axis joints")
    psi = 0.0
    y, z = 0.0, robot.d3
    for a in locks.angles_rad:
        psi += a
        y, z = y - robot.pitch_m * math.sin(psi), z + robot.pitch_m * math.cos(psi)
    return LocalFrame((y, z), psi)


def local_dexterity(
    robot: Robot,
    target_m: Sequence[float],
    locks: Locks,
    *,
    resolution_deg: float | None = None,
    outer_resolution_deg: float | None = None,
) -> DexterityResult:
    """D_p at ``target_m`` (base frame) of the free joints m+1..N with joints 1..m locked.

    The free divisions (one per joint for an RTR, the free segments of a TDR) start at
    joint m + 1 with the locked chain's heading ψ (:func:`locked_chain_frame`); the target
    is written in that frame, and the resulting headings are shifted back by ψ (D_p, a
    measure of directions, does not change). Solutions are the free joints' angles.
    """
    frame = locked_chain_frame(robot, locks)
    m = locks.proximal_count
    ty, tz = _target_yz(robot, target_m)
    divs = [d for d in divisions_of(robot) if min(d.joints) > m]
    if sum(d.n for d in divs) != robot.n_joints - m:
        raise CommandError(
            f"--lock: joints 1..{m} end inside a TDR segment; lock whole segments "
            f"(segments {list(robot.segments or [])})"
        )
    r_in, r_out = _default_res(len(divs))
    res_in = r_in if resolution_deg is None else resolution_deg
    res_out = r_out if outer_resolution_deg is None else outer_resolution_deg
    t0 = time.perf_counter()
    meth, iv, dirs, worst, sols, sh = dexterity_of_divisions(
        divs,
        (0.0, 0.0),
        frame.to_local((ty, tz)),
        resolution_deg=res_in,
        outer_resolution_deg=res_out,
    )
    psi = frame.heading_rad
    iv = iv + psi if iv.size else iv
    if iv.size:  # keep lo in [−π, π)
        shift = np.floor((iv[:, 0] + math.pi) / TWO_PI) * TWO_PI
        iv = iv - shift[:, None]
    return DexterityResult(
        robot=robot.name,
        target_m=(0.0, ty, tz),
        description=f"{_kind(robot)}, joints 1..{m} locked ({locks.describe()})",
        independent_angles=len(divs),
        method=meth,
        dexterity=arc_measure(iv) / TWO_PI if iv.size else 0.0,
        intervals_rad=iv,
        directions_rad=_wrap(dirs + psi) if dirs.size else dirs,
        resolution_rad=math.radians(res_in),
        outer_resolution_rad=math.radians(res_out) if len(divs) > 3 else None,
        residual_m=worst,
        seconds=time.perf_counter() - t0,
        solutions=sols,
        solution_headings_rad=_wrap(sh + psi) if sh.size else sh,
        divisions=tuple(divs),
    )


def sample_dexterity_constrained(
    robot: Robot,
    target_m: Sequence[float],
    clearance: ClearanceFn,
    *,
    ranges_rad: FloatArray | None = None,
    samples: int = 2_000_000,
    radius_m: float = 5e-4,
    bin_deg: float = 2.0,
    seed: int = 0,
) -> tuple[float, int]:
    """Collision-aware D_p by sampling (planar): random configurations within the ranges whose
    clearance is > 0 and whose tip lies within ``radius_m`` of the target; the fraction of
    ``bin_deg`` heading bins they hit (an outer estimate: nearby tips count). Returns
    (D_p estimate, configurations that hit)."""
    ty, tz = _target_yz(robot, target_m)
    pmap, plo, phi = parameter_map(robot, ranges_rad)
    rng = np.random.default_rng(seed)
    nb = math.ceil(360.0 / bin_deg)
    hit = np.zeros(nb, dtype=bool)
    count = 0
    done = 0
    while done < samples:
        n = min(250_000, samples - done)
        th = (plo + rng.uniform(0.0, 1.0, size=(n, plo.size)) * (phi - plo))[:, pmap]
        pos, rot = tip_pose_batch(robot, th)
        near = np.hypot(pos[:, 1] - ty, pos[:, 2] - tz) <= radius_m
        if near.any():
            ok = np.all(clearance(th[near]) > 0, axis=1)
            hd = tip_heading_rad(rot[near][ok][:, :, 2])
            hit[np.floor((hd + math.pi) / TWO_PI * nb).astype(int) % nb] = True
            count += int(ok.sum())
        done += n
    return float(hit.mean()), count


def confined_workspaces(
    robot: Robot,
    step_m: float,
    compared: Sequence[tuple[str, Robot]],
    *,
    locks: Locks,
    clearance_for: Callable[[Robot], ClearanceFn] | None = None,
    channel: str = "channel",
    progress: Progress = None,
) -> tuple[WorkspaceResult, list[Comparison]]:
    """The workspace of ``robot`` with ``locks`` (and inside a channel when ``clearance_for``
    gives each robot's clearance function), and of each compared robot under the same
    locks and channel: e.g. the RTR's region against the TDR's curve."""

    def one(r: Robot) -> WorkspaceResult:
        rng = lock_ranges(r, locks)
        tag = locks.describe()
        if clearance_for is None:
            return workspace(r, step_m, ranges_rad=rng, label=tag, progress=progress)
        return constrained_workspace(
            r,
            step_m,
            clearance_for(r),
            ranges_rad=rng,
            label=f"{tag}, {channel}",
            progress=progress,
        )

    main = one(robot)
    return main, [compare(main, one(r), lbl) for lbl, r in compared]


def confined_search_costs(
    robot: Robot,
    step_m: float,
    compared: Sequence[tuple[str, Robot]],
    *,
    locks: Locks,
    clearance_for: Callable[[Robot], ClearanceFn],
) -> list[BoxSearchCost]:
    """:func:`box_search_cost` of each box search that :func:`confined_workspaces` would run
    (``robot`` first, then the compared robots), with the clearance cost measured."""
    return [
        box_search_cost(r, step_m, ranges_rad=lock_ranges(r, locks), clearance=clearance_for(r))
        for r in [robot, *(r for _, r in compared)]
    ]
