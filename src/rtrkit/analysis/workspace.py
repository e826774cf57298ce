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

The propagation itself (chain description, :func:`propagate`, the sweep kernels) lives in
:mod:`rtrkit.analysis.propagation`; its names stay importable from here.

Coordinates: planar robots (all x-joints) work in the base y-z plane; their rasters are
indexed (y, z). Spatial rasters are indexed (x, y, z).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtrkit.analysis.cells import (  # noqa: F401  (BoolArray, _face_boundary, _ravel: old path)
    BoolArray,
    CellSet,
    FloatArray,
    IntArray,
    _cellset_from_keys,
    _face_boundary,
    _ravel,
    overlap_cells,
)
from rtrkit.analysis.propagation import (  # noqa: F401  (re-exported: the old public path)
    CHUNK_POINTS,
    ERODE_BULK,
    SUPERCOVER,
    Progress,
    StageInfo,
    _add_bulk_copy,
    _Chain,
    _chain,
    _check_step,
    _fixed_motion,
    _joint_ranges,
    _mark_supercover,
    _rotations,
    _segment_motion,
    _segments_of,
    _sweep,
    _sweep_box,
    propagate,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import joint_angles_from_segments, tip_pose_batch
from rtrkit.model.robot import Robot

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
