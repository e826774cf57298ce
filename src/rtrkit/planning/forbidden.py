"""Forbidden edges: steps the search must not take again (replay in the loop, issue 22).

The quasi-static certificate of a step (:mod:`rtrkit.planning.certify`) takes a snap as a
jump; in motion a snapping joint swings and may overshoot into an obstacle. The MuJoCo
replay (:mod:`rtrkit.sim.replay`, the sim layer, which this layer may not import) measures
that; :func:`rtrkit.sim.certified.plan_certified` then *forbids* each step it rejects and
plans again. An edge of the search is identified as the search identifies an action of a
node: the node's posture (states differing only in held tensions are merged), the step's
lock set (the joints unlocked-or-free during the step and locked at its end:
:attr:`PlanStep.lock`, the search's ``moving``) and its commanded common angle per group.

The search (:class:`~rtrkit.planning.search._Search`) drops a forbidden action when it
generates a node's successors (before keeping the cheapest action per end posture, so
another action reaching the same posture survives); the suffix plans
(:mod:`rtrkit.planning.suffix_plans`) skip a constructed plan with a forbidden step.
Postures and angles match within :data:`MATCH_TOL_RAD` (replayed states equal the search's
to rounding).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.planning.results import GROUP_NAMES, PlanStep

FloatArray = NDArray[np.float64]
MATCH_TOL_RAD = 1e-6
"""rad: a posture or commanded angle within this (max-norm) of a forbidden edge's matches."""
__all__ = ["MATCH_TOL_RAD", "ForbiddenEdge", "forbidden_actions", "is_forbidden"]


@dataclass(frozen=True)
class ForbiddenEdge:
    """One forbidden step: from ``theta_before_rad``, lock set ``lock`` (0-based joints),
    commanded angles ``angle_rad`` ((group, rad) pairs, sorted)."""

    theta_before_rad: tuple[float, ...]
    lock: tuple[int, ...]
    angle_rad: tuple[tuple[int, float], ...]

    @classmethod
    def from_step(cls, step: PlanStep) -> ForbiddenEdge:
        return cls.of(step.before.theta_rad, step.lock, step.angle_rad)

    @classmethod
    def of(
        cls, theta_before_rad: Iterable[float], lock: Iterable[int], angle_rad: Mapping[int, float]
    ) -> ForbiddenEdge:
        return cls(
            tuple(float(v) for v in theta_before_rad),
            tuple(sorted(int(j) for j in lock)),
            tuple(sorted((int(g), float(a)) for g, a in angle_rad.items())),
        )

    def at(self, theta_rad: FloatArray) -> bool:
        """Whether the edge starts at posture ``theta_rad`` (n,)."""
        before = np.asarray(self.theta_before_rad)
        return before.shape == np.shape(theta_rad) and bool(
            np.max(np.abs(before - theta_rad), initial=0.0) <= MATCH_TOL_RAD
        )

    def same_action(self, lock: Iterable[int], angle_rad: Mapping[int, float]) -> bool:
        """Whether (lock set, commanded angles) is this edge's action."""
        if tuple(sorted(lock)) != self.lock or len(angle_rad) != len(self.angle_rad):
            return False
        return all(
            g in angle_rad and abs(angle_rad[g] - a) <= MATCH_TOL_RAD for g, a in self.angle_rad
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "theta_before_deg": [math.degrees(v) for v in self.theta_before_rad],
            "lock": [j + 1 for j in self.lock],
            "commanded_angle_deg": {GROUP_NAMES[g]: math.degrees(a) for g, a in self.angle_rad},
        }


def is_forbidden(
    forbidden: Sequence[ForbiddenEdge],
    theta_before_rad: FloatArray,
    lock: Iterable[int],
    angle_rad: Mapping[int, float],
) -> bool:
    """Whether the step (start posture, lock set, commanded angles) is forbidden."""
    lk = tuple(lock)
    return any(e.at(theta_before_rad) and e.same_action(lk, angle_rad) for e in forbidden)


def forbidden_actions(
    forbidden: Sequence[ForbiddenEdge],
    theta_rad: FloatArray,
    sets: Sequence[tuple[int, ...]],
    set_idx: NDArray[np.int64],
    angles: Sequence[Mapping[int, float]],
) -> NDArray[np.bool_]:
    """(C,) which actions of the node at ``theta_rad`` are forbidden (``sets``, ``set_idx``,
    ``angles``: the :class:`~rtrkit.planning.moves.Actions` fields)."""
    bad = np.zeros(len(set_idx), dtype=bool)
    for e in forbidden:
        if not e.at(theta_rad):
            continue
        same_set = [si for si, s in enumerate(sets) if tuple(sorted(s)) == e.lock]
        for c in np.flatnonzero(np.isin(set_idx, same_set)).tolist():
            if not bad[c] and e.same_action(e.lock, angles[c]):
                bad[c] = True
    return bad
