"""What the collision-aware box search costs, known before it runs.

:func:`rtrkit.analysis.confined.constrained_workspace` halves boxes of the free joint angles
until each is decided or small enough to be sampled. Every box of one level has the same
half-widths (each level halves the same axis of all of them: the widest ``w_p R_p``), so the
level at which every box is small enough (tip bound ``Σ_p w_p R_p <= sample_below · h``) is
fixed by the ranges and the step: at most ``2**depth`` boxes are ever undecided at once. The
bounds ``R`` on how far a point moves per radian are here too (:func:`reach_beyond_m`,
:func:`link_reach_m`). See docs/confined.md ("Cost, progress and the box limit").
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtrkit.analysis.cells import FloatArray
from rtrkit.analysis.workspace import parameter_map
from rtrkit.model.robot import Robot

#: (K, n) joint angles (rad) -> (K, N + 1) clearance of each link (m; > 0 clear)
ClearanceFn = Callable[[FloatArray], FloatArray]

#: the most boxes :func:`rtrkit.analysis.confined.constrained_workspace` keeps undecided at
#: once (its memory bound)
MAX_BOXES = 2_000_000


def reach_beyond_m(robot: Robot) -> FloatArray:
    """(n,) chain length from joint j's axis to the tip: bound on any body point's distance."""
    n = robot.n_joints
    return np.array([(n - 1 - j) * robot.pitch_m + robot.tip_offset_m for j in range(n)])


def link_reach_m(robot: Robot) -> FloatArray:
    """(n, N + 1): distance bound from joint j's axis to any point of link i (0 when link i
    does not move with joint j): the chain length from joint j to link i's far end."""
    n = robot.n_joints
    out = np.zeros((n, n + 1))
    for j in range(n):  # joint j + 1 (1-based) moves links j + 1 .. N
        for i in range(j + 1, n + 1):
            far = (
                (i - j) * robot.pitch_m
                if i < n
                else (n - 1 - j) * robot.pitch_m + robot.tip_offset_m
            )
            out[j, i] = far
    return out


@dataclass(frozen=True)
class BoxSearchCost:
    """What the box search of :func:`constrained_workspace` may cost, known before it runs.

    Every box of one level of the search has the same half-widths (each level halves the
    same axis of all of them), so the depth at which every box is small enough to be sampled
    (tip bound <= ``sample_below · h``) is fixed by the ranges and the step: at most
    ``2**depth`` boxes are ever undecided at once, and at most ``2**depth`` are sampled, at
    ``1 + 2**free_parameters`` clearance evaluations each. Pruning (clear and colliding
    boxes) usually decides most boxes earlier; in a tight channel, with many free joints,
    it does not (the frontier doubles per level).
    """

    robot: str
    free_parameters: int
    step_m: float
    depth: int
    #: an upper bound on the clearance evaluations (every box split to the full depth)
    worst_evaluations: float
    #: the finest step at which the frontier cannot outgrow ``max_boxes`` (>= ``step_m``)
    safe_step_m: float
    max_boxes: int
    #: measured on a few configurations when the clearance function was given, else None
    seconds_per_evaluation: float | None = None

    @property
    def may_exceed_limit(self) -> bool:
        """True when the frontier can outgrow ``max_boxes`` (the search may stop with an error)."""
        return self.depth > math.log2(self.max_boxes)

    @property
    def worst_seconds(self) -> float | None:
        """``worst_evaluations`` times the measured cost of one evaluation (None unmeasured)."""
        if self.seconds_per_evaluation is None:
            return None
        return self.worst_evaluations * self.seconds_per_evaluation

    def is_large(self, budget_s: float = 120.0) -> bool:
        """May overflow the box limit, or may take longer than ``budget_s`` in the worst case."""
        ws = self.worst_seconds
        return self.may_exceed_limit or (ws is not None and ws > budget_s)

    def describe(self) -> str:
        """One sentence: the depth, the worst case, and what makes it cheaper."""
        per = self.seconds_per_evaluation
        each = "" if per is None else f", ~{per * 1e3:.2g} ms each"
        limit = (
            f", and it stops with an error when more than {self.max_boxes} boxes are undecided"
            if self.may_exceed_limit
            else ""
        )
        lock = "lock proximal joints (--lock 1..m=DEG) or " if self.free_parameters > 1 else ""
        return (
            f"{self.robot}: the collision-aware box search has {self.free_parameters} free joint "
            f"angles; at step {self.step_m * 1e3:g} mm it may split {self.depth} levels deep "
            f"(up to {self.worst_evaluations:.2g} clearance evaluations{each}){limit}. To make it "
            f"cheaper, {lock}give a coarser --step (from {_ceil_mm(self.safe_step_m)} on, "
            "the box limit cannot be reached)"
        )

    def summary(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _ceil_mm(length_m: float) -> str:
    """A length in mm rounded *up* to 2 significant digits (a step that is safe as printed)."""
    mm = length_m * 1e3
    e = math.floor(math.log10(mm)) - 1 if mm > 0 else 0
    return f"{math.ceil(mm / 10.0**e - 1e-9) * 10.0**e:.6g}mm"


def box_search_cost(
    robot: Robot,
    step_m: float,
    *,
    ranges_rad: FloatArray | None = None,
    sample_below: float = 4.0,
    max_boxes: int | None = None,
    clearance: ClearanceFn | None = None,
) -> BoxSearchCost:
    """The depth and worst-case size of :func:`constrained_workspace` (see :class:`BoxSearchCost`);
    with ``clearance``, also its measured cost per configuration (256 of the box, timed)."""
    max_boxes = MAX_BOXES if max_boxes is None else max_boxes
    pmap, plo, phi = parameter_map(robot, ranges_rad)
    reach = reach_beyond_m(robot)
    w = np.array([reach[pmap == p].sum() for p in range(plo.size)])
    half = (phi - plo) / 2
    free = int(np.count_nonzero(half > 0))
    target = sample_below * float(step_m)
    halvings = math.floor(math.log2(max_boxes))
    depth, safe = 0, math.inf
    while True:
        if depth == halvings:
            safe = float(half @ w) / sample_below
        if float(half @ w) <= target:
            break
        ax = int(np.argmax(half * w))
        half[ax] *= 0.5
        depth += 1
    if depth < halvings:
        safe = float(step_m)
    per = None
    if clearance is not None:
        q = plo + np.random.default_rng(0).uniform(0.0, 1.0, (256, plo.size)) * (phi - plo)
        t0 = time.perf_counter()
        clearance(q[:, pmap])
        per = (time.perf_counter() - t0) / 256
    return BoxSearchCost(
        robot=robot.name,
        free_parameters=free,
        step_m=float(step_m),
        depth=depth,
        worst_evaluations=float(2.0 ** (depth + 1) + 2.0**depth * (1 + 2.0**free)),
        safe_step_m=max(safe, float(step_m)),
        max_boxes=max_boxes,
        seconds_per_evaluation=per,
    )
