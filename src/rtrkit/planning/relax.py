"""Relaxing before an unlock: the step the search takes when the plain one is not safe.

A step that unlocks joints of a group whose pulling tendon holds tension makes them snap to
the equilibrium under that tension (docs/model.md#snap). The pack can first pay that
tendon out with every joint locked (:func:`rtrkit.model.ideal.relax`): on inextensible
tendons it goes slack, nothing moves, and the joints then unlock under the group's spring
alone — a joint locked at its rest (0°) does not snap at all, and the spring energy the
unlock releases (the dynamic envelope's ΔU, docs/model.md#dynamic-envelope) is that of the
springs only. The drive takes the slack up again; the step ends at the same posture with
the same holding tensions, so the relaxation changes the step's motion and its time, not
where it goes.

:func:`relaxed_variant` is the search's repair (:meth:`rtrkit.planning.search._Search._validate`):
for an edge whose plain motion is not certified, it tries relaxing each group whose joints
unlock under tension (each alone, then both), certifies each variant's whole motion (the
relaxed snap, its envelope, the drive) and returns the clear one of least pack time, with
the time it adds: the relaxation's motor move, plus the longer drive from the paid-out
motors (:func:`rtrkit.pack.program.relax_targets_m`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import RtrError
from rtrkit.model.robot import Robot
from rtrkit.model.tendons import TENDON_GROUP, displacements
from rtrkit.pack.program import bend_time, relax_targets_m, relax_time
from rtrkit.planning.certify import StepCheck, certify_step, memo_by_model
from rtrkit.planning.collision import CollisionModel

FloatArray = NDArray[np.float64]
__all__ = ["RelaxedStep", "relax_candidates", "relaxed_variant"]


@dataclass(frozen=True)
class RelaxedStep:
    """A relaxed variant of a step: the groups relaxed, the tendons paid out, the posture
    after the relaxed snap (n,), the tensions it unlocks under (4,), its certificate and the
    pack time it adds to the plain step (s, >= 0)."""

    groups: tuple[int, ...]
    tendons: tuple[int, ...]
    snapped_rad: FloatArray
    tension_n: FloatArray
    check: StepCheck
    extra_time_s: float


def relax_candidates(
    robot: Robot, tension_n: FloatArray, unlock: Sequence[int], angles: Mapping[int, float]
) -> list[tuple[int, ...]]:
    """The relaxations worth trying for a step: each commanded group with a joint in
    ``unlock`` whose tendons hold tension, alone, then all of them together."""
    idx = np.asarray(list(unlock), dtype=np.int64)
    groups = [
        g
        for g in (0, 1)
        if g in angles
        and idx.size
        and bool(np.any(robot.axis_index[idx] == g))
        and bool(np.any(tension_n[TENDON_GROUP == g] > 0))
    ]
    out: list[tuple[int, ...]] = [(g,) for g in groups]
    if len(groups) > 1:
        out.append(tuple(groups))
    return out


#: relaxed snaps of the last few (posture, tensions, unlock set, groups): every child of a
#: node with the same unlock set shares its relaxed snap
_SNAPS: dict[tuple[object, ...], tuple[CollisionModel, object]] = {}


def clear_memos() -> None:
    """Forget the remembered relaxed snaps (the planner does at the start of a plan)."""
    _SNAPS.clear()


def _relaxed_snap(
    model: CollisionModel,
    theta_before: FloatArray,
    tension_n: FloatArray,
    unlock: Sequence[int],
    groups: tuple[int, ...],
) -> tuple[FloatArray, FloatArray, tuple[int, ...]] | None:
    """(posture after the relaxed snap (n,), the relaxed tensions (4,), the tendons paid
    out), as :func:`rtrkit.model.ideal.relax` then :func:`rtrkit.model.ideal.snap` give
    them (the same formulas, without building states); None when the relaxed snap is not
    possible (an equilibrium beyond a stop). Remembered per model (:func:`memo_by_model`)."""
    robot = model.robot

    def compute() -> tuple[FloatArray, FloatArray, tuple[int, ...]] | None:
        t = np.array(tension_n, dtype=float)
        tendons: list[int] = []
        for g in groups:
            for k in np.flatnonzero(TENDON_GROUP == g):
                if t[k] > 0:
                    tendons.append(int(k))
                    t[k] = 0.0
        idx = np.asarray(sorted(set(int(j) for j in unlock)), dtype=np.int64)
        theta = np.array(theta_before, dtype=float)
        try:
            for g in (0, 1):
                joints = idx[robot.axis_index[idx] == g]
                if joints.size:
                    theta[joints] = ideal.free_angle_under_tension(robot, g, t, joints=joints)
        except RtrError:
            return None
        return theta, t, tuple(tendons)

    key = (theta_before.tobytes(), tension_n.tobytes(), tuple(unlock), groups)
    return memo_by_model(_SNAPS, model, key, compute)


def relaxed_variant(
    model: CollisionModel,
    theta_before: FloatArray,
    tension_n: FloatArray,
    unlock: Sequence[int],
    angles: Mapping[int, float],
    theta_after: FloatArray,
    snapped_plain: FloatArray,
    resolution_m: float,
) -> RelaxedStep | None:
    """The clear relaxed variant of least added pack time of the step from
    ``theta_before`` (n,, every joint locked, holding ``tension_n`` (4,)) unlocking
    ``unlock`` (0-based) to ``theta_after`` (n,) with commanded ``angles``; None when no
    relaxation makes it clear. ``snapped_plain``: the plain step's posture after its snap
    (for the time the relaxation adds)."""
    robot = model.robot
    tension_n = np.asarray(tension_n, dtype=float)
    cands = relax_candidates(robot, tension_n, unlock, angles)
    if not cands:
        return None
    best: RelaxedStep | None = None
    times: tuple[FloatArray, FloatArray, float] | None = None
    for groups in cands:
        snap = _relaxed_snap(model, theta_before, tension_n, unlock, groups)
        if snap is None:
            continue
        snapped, relaxed_t, tendons = snap
        chk = certify_step(
            model,
            theta_before,
            snapped,
            theta_after,
            resolution_m,
            want_contact=False,
            tension_n=relaxed_t,
            unlock=unlock,
        )
        if not chk.clear:
            continue
        if times is None:  # the pack times, only for a clear variant (most are not)
            d_after = displacements(robot, theta_after)
            t_plain = float(bend_time(robot, d_after - displacements(robot, snapped_plain)))
            times = (displacements(robot, theta_before), d_after, t_plain)
        d_before, d_after, t_plain = times
        d_snap = displacements(robot, snapped)
        to_m = relax_targets_m(d_before, d_snap, tendons)
        d_from = d_snap.copy()
        d_from[list(tendons)] = to_m[list(tendons)]
        extra = max(
            relax_time(robot, d_before, to_m) + float(bend_time(robot, d_after - d_from)) - t_plain,
            0.0,
        )
        if best is None or extra < best.extra_time_s:
            best = RelaxedStep(tuple(groups), tendons, snapped, relaxed_t, chk, extra)
    return best
