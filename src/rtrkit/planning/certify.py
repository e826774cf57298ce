"""Certification of one time-phased step: the straight joint-space moves it makes and the
proof that none of them collides.

A step (:mod:`rtrkit.planning.planner`, motion model) *unlocks* a set of joints, each of
which snaps to the free equilibrium of its group (:func:`snap_angles`); the pack may unlock
them in any order, so the snap sweeps the whole box spanned by the snapping joints in joint
space (:func:`step_waypoints` lists its edges). It then *drives* the free joints along a
straight line to the commanded angles and *locks* them (no motion).

:func:`certify_step` certifies that motion with the sampled-clearance bound of
:mod:`rtrkit.planning.collision`: samples no more than ``resolution_m`` apart in point
motion, each with clearance above half of it, prove every intermediate posture clear. The
whole snap box is tried first (cheap far from obstacles), then every edge of it; then the
drive segment. The search (:mod:`rtrkit.planning.search`) calls it lazily on every edge it
takes, and :func:`rtrkit.planning.planner.replay` re-certifies every step of a plan.

**In motion** (docs/model.md#dynamic-envelope): given the tensions the step holds when it
unlocks (``tension_n``), the snap is also certified dynamically. The joints that unlock
swing within the energy envelope of :mod:`rtrkit.planning.envelope` (every posture they
can reach with the spring energy the unlock releases, whatever the damping and the
inertia); that whole joint-space box must keep the certification margin
(``margin_m``, by default ``resolution_m / 2``) to every obstacle: it is certified with
the links inflated by the margin. The result (:class:`StepCheck`) carries the envelope
and the least clearance found in it (``dynamic_clearance_m``); a step whose envelope is
not clear is not clear.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model import ideal
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState
from rtrkit.planning.collision import CollisionModel, MotionCheck, certify_boxes, certify_segment
from rtrkit.planning.envelope import SnapEnvelope, snap_envelope

FloatArray = NDArray[np.float64]
T = TypeVar("T")
__all__ = ["StepCheck", "certify_envelope", "certify_step", "snap_angles", "step_waypoints"]

#: Work bound of the envelope's branch and bound (cells); beyond it the envelope is not
#: certified (the step is rejected, never passed unchecked).
ENVELOPE_MAX_EVALUATIONS = 20_000

#: Whether :func:`certify_step` checks the envelope when it is given the held tensions
#: (the benchmark ``benchmarks/run.py envelope`` plans with it off for the comparison).
DYNAMIC_ENVELOPE = True


@dataclass(frozen=True)
class StepCheck(MotionCheck):
    """A step's certificate: the quasi-static :class:`MotionCheck` fields, and, when the
    held tensions were given, the dynamic envelope of its unlock (``envelope``), whether
    the whole envelope keeps ``margin_m`` to every obstacle (``dynamic_clear``), the least
    clearance evaluated in it (``dynamic_clearance_m``, m: the real links, not the
    inflated ones) and the cells the envelope's certification evaluated."""

    envelope: SnapEnvelope | None = None
    dynamic_clear: bool | None = None
    dynamic_clearance_m: float | None = None
    margin_m: float | None = None
    envelope_samples: int = 0

    def dynamic_dict(self) -> dict[str, object] | None:
        """The dynamic part as plain values (None when not checked)."""
        if self.envelope is None:
            return None
        return {
            "dynamic_clear": self.dynamic_clear,
            "dynamic_clearance_m": self.dynamic_clearance_m,
            "margin_m": self.margin_m,
            "envelope_samples": self.envelope_samples,
            "envelope": self.envelope.to_dict(),
        }


_INFLATED: dict[int, tuple[CollisionModel, dict[float, CollisionModel]]] = {}


def _inflated(model: CollisionModel, margin_m: float) -> CollisionModel:
    """``model`` with every link ``margin_m`` thicker (clearance − margin), cached for the
    last few models (by identity; the entry keeps the model alive, so the id stays its)."""
    entry = _INFLATED.get(id(model))
    if entry is None or entry[0] is not model:
        if len(_INFLATED) >= 8:
            _INFLATED.pop(next(iter(_INFLATED)))
        entry = (model, {})
        _INFLATED[id(model)] = entry
    per = entry[1]
    if margin_m not in per:
        per[margin_m] = dataclasses.replace(model, link_radius_m=model.link_radius_m + margin_m)
    return per[margin_m]


def certify_envelope(
    model: CollisionModel,
    envelope: SnapEnvelope,
    resolution_m: float,
    margin_m: float,
    *,
    want_contact: bool = False,
) -> MotionCheck:
    """Certify that every posture of ``envelope``'s box keeps ``margin_m`` to every
    obstacle (branch and bound on the links inflated by the margin). The returned
    clearance is of the real links."""
    base, dirs = envelope.box()
    fat = _inflated(model, margin_m)
    if dirs.shape[0] == 0:
        c = float(fat.min_clearance(base[None])[0])
        ok = c > 0.5 * resolution_m
        return MotionCheck(
            ok,
            c + margin_m,
            0,
            resolution_m,
            1,
            None if ok or not want_contact else model.contact(base),
        )
    chk = certify_boxes(
        fat,
        base[None],
        dirs[None],
        resolution_m,
        max_evaluations=ENVELOPE_MAX_EVALUATIONS,
        want_contact=want_contact,
    )
    return dataclasses.replace(chk, min_clearance_m=chk.min_clearance_m + margin_m)


def snap_angles(robot: Robot, state: RobotState) -> dict[int, float]:
    """Free equilibrium angle of each group under the state's held tensions."""
    out: dict[int, float] = {}
    for g in (0, 1):
        if robot.groups[g].size:
            out[g] = ideal.free_angle_under_tension(robot, g, state.tension_n)
    return out


def step_waypoints(
    theta_before: FloatArray,
    theta_snapped: FloatArray,
    theta_after: FloatArray,
) -> tuple[list[tuple[FloatArray, FloatArray]], list[FloatArray]]:
    """The straight joint-space moves of one step.

    Returns (snap edges, drive waypoints): the snap edges are every edge of the box spanned
    by the joints whose angle changes at unlock (every unlocking order); the drive goes from
    the snapped posture to the final one.
    """
    snapping = np.flatnonzero(np.abs(theta_snapped - theta_before) > 1e-12)
    edges: list[tuple[FloatArray, FloatArray]] = []
    k = snapping.size
    for bits in itertools.product((0, 1), repeat=k):
        base = theta_before.copy()
        for b, j in zip(bits, snapping, strict=True):
            if b:
                base[j] = theta_snapped[j]
        for b, j in zip(bits, snapping, strict=True):
            if not b:
                end = base.copy()
                end[j] = theta_snapped[j]
                edges.append((base, end))
    return edges, [theta_snapped, theta_after]


def certify_step(
    model: CollisionModel,
    theta_before: FloatArray,
    theta_snapped: FloatArray,
    theta_after: FloatArray,
    resolution_m: float,
    *,
    want_contact: bool = True,
    tension_n: ArrayLike | None = None,
    unlock: Sequence[int] | None = None,
    margin_m: float | None = None,
) -> StepCheck:
    """Certify the whole motion of a step: the snap in every unlocking order (the whole box
    spanned by the snapping joints, or else every edge of it), the drive, the lock.

    With ``tension_n`` (4,), the tensions held when the step unlocks, the snap is also
    certified in motion: the energy envelope of unlocking ``unlock`` (0-based; default the
    joints whose angle changes in the step) must keep ``margin_m`` (default
    ``resolution_m / 2``) to every obstacle (see the module docstring).
    """
    chk = _certify_quasi_static(
        model, theta_before, theta_snapped, theta_after, resolution_m, want_contact=want_contact
    )
    fields = {f.name: getattr(chk, f.name) for f in dataclasses.fields(MotionCheck)}
    if tension_n is None or not DYNAMIC_ENVELOPE:
        return StepCheck(**fields)
    margin = 0.5 * resolution_m if margin_m is None else float(margin_m)
    if unlock is None:
        moved = (np.abs(theta_snapped - theta_before) > 1e-12) | (
            np.abs(theta_after - theta_snapped) > 1e-12
        )
        free: Sequence[int] | NDArray[np.int64] = np.flatnonzero(moved)
    else:
        free = unlock
    if not chk.clear:  # rejected already: the envelope is neither built nor certified
        return StepCheck(**fields, dynamic_clear=False, margin_m=margin)
    t_held = np.asarray(tension_n, dtype=float)
    free_t = tuple(int(j) for j in free)

    def build() -> tuple[SnapEnvelope, MotionCheck]:
        env = snap_envelope(model.robot, theta_before, t_held, free_t)
        return env, certify_envelope(model, env, resolution_m, margin, want_contact=want_contact)

    env, dyn = memo_by_model(
        _ENVELOPES,
        model,
        (theta_before.tobytes(), t_held.tobytes(), free_t, resolution_m, margin, want_contact),
        build,
    )
    if not dyn.clear:
        fields.update(clear=False, contact=dyn.contact)
    return StepCheck(
        **fields,
        envelope=env,
        dynamic_clear=dyn.clear,
        dynamic_clearance_m=dyn.min_clearance_m,
        margin_m=margin,
        envelope_samples=dyn.samples,
    )


def _certify_quasi_static(
    model: CollisionModel,
    theta_before: FloatArray,
    theta_snapped: FloatArray,
    theta_after: FloatArray,
    resolution_m: float,
    *,
    want_contact: bool = True,
) -> MotionCheck:
    """The quasi-static certificate (snaps as jumps, see :func:`certify_step`)."""
    # Quick rejection: the posture after the snap or at the end collides.
    ends = model.min_clearance(np.stack([theta_snapped, theta_after]))
    if ends.min() <= 0.0:
        i = int(np.argmin(ends))
        th = theta_snapped if i == 0 else theta_after
        return MotionCheck(
            False, float(ends[i]), i, resolution_m, 2, model.contact(th) if want_contact else None
        )
    evaluations = 2
    worst = float(ends.min())
    box_chk, box_evals = memo_by_model(
        _SNAP_BOXES,
        model,
        (theta_before.tobytes(), theta_snapped.tobytes(), resolution_m, want_contact),
        lambda: _certify_snap_box(
            model, theta_before, theta_snapped, theta_after, resolution_m, want_contact
        ),
    )
    evaluations += box_evals
    if box_chk is not None:
        if not box_chk.clear:
            return dataclasses.replace(box_chk, samples=evaluations)
        worst = min(worst, box_chk.min_clearance_m)
    chk = certify_segment(
        model, theta_snapped, theta_after, resolution_m, want_contact=want_contact
    )
    evaluations += chk.samples
    worst = min(worst, chk.min_clearance_m)
    return MotionCheck(chk.clear, worst, chk.worst_index, resolution_m, evaluations, chk.contact)


_SNAP_BOXES: dict[tuple[object, ...], tuple[CollisionModel, object]] = {}
_ENVELOPES: dict[tuple[object, ...], tuple[CollisionModel, object]] = {}
_MEMO_SIZE = 512


def clear_memos() -> None:
    """Forget every remembered certificate (the planner does at the start of a plan)."""
    _SNAP_BOXES.clear()
    _ENVELOPES.clear()


def memo_by_model(
    store: dict[tuple[object, ...], tuple[CollisionModel, Any]],
    model: CollisionModel,
    key: tuple[object, ...],
    fn: Callable[[], T],
) -> T:
    """``fn()`` remembered in ``store`` under ``key`` for ``model`` (the last ``_MEMO_SIZE``
    keys; by identity of the model, whose entry keeps it alive). For pure functions of
    their inputs only, so a remembered value is the one ``fn`` would compute: a node's
    children share the snap of their unlock set and its envelope (here) and its relaxed
    snap (:mod:`rtrkit.planning.relax`), and only their drives differ."""
    k = (id(model), *key)
    hit = store.get(k)
    if hit is not None and hit[0] is model:
        return cast(T, hit[1])
    val = fn()
    if len(store) >= _MEMO_SIZE:
        store.pop(next(iter(store)))
    store[k] = (model, val)
    return val


def _certify_snap_box(
    model: CollisionModel,
    theta_before: FloatArray,
    theta_snapped: FloatArray,
    theta_after: FloatArray,
    resolution_m: float,
    want_contact: bool,
) -> tuple[MotionCheck | None, int]:
    """The snap's part of the quasi-static certificate: (its check, None when nothing
    snaps; the cells it evaluated). Independent of ``theta_after`` (used only to list the
    snap box's edges)."""
    snapping = np.flatnonzero(np.abs(theta_snapped - theta_before) > 1e-12)
    evaluations = 0
    worst = math.inf
    if snapping.size:
        n = theta_before.size
        dirs = np.zeros((1, snapping.size, n))
        for i, j in enumerate(snapping):
            dirs[0, i, j] = theta_snapped[j] - theta_before[j]
        # The whole box is cheap to certify far from obstacles; near them fall back to edges.
        chk = certify_boxes(
            model, theta_before[None], dirs, resolution_m, max_evaluations=256, want_contact=False
        )
        evaluations += chk.samples
        worst = min(worst, chk.min_clearance_m)
        if not chk.clear and snapping.size > 1:
            edges, _ = step_waypoints(theta_before, theta_snapped, theta_after)
            base = np.stack([a for a, _ in edges])
            dv = np.stack([bb - a for a, bb in edges])[:, None, :]
            chk = certify_boxes(model, base, dv, resolution_m, want_contact=want_contact)
            evaluations += chk.samples
            worst = min(worst, chk.min_clearance_m)
        elif not chk.clear:
            chk = certify_boxes(
                model, theta_before[None], dirs, resolution_m, want_contact=want_contact
            )
            evaluations += chk.samples
        if not chk.clear:
            return (
                MotionCheck(
                    False,
                    chk.min_clearance_m,
                    chk.worst_index,
                    resolution_m,
                    evaluations,
                    chk.contact,
                ),
                evaluations,
            )
        return MotionCheck(True, worst, 0, resolution_m, evaluations, None), evaluations
    return None, 0
