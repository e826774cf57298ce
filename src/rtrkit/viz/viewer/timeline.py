"""A plan as a function of the pack's time: posture, lock states and phase at any instant.

The motion model is the planner's (``Plan.to_dict()["motion_model"]``) timed by the motor
program (:mod:`rtrkit.pack.program`): the program's commands run one after another, so
command c occupies ``[Σ_{i<c} d_i, Σ_{i≤c} d_i)`` of the pack's clock. Per step:

* **unlock** (rail moves and a winding operation per joint, in the program's order): joint
  j comes free when its microswitch closes, i.e. at the end of its winding command, and
  snaps at once from its angle to ``theta_after_unlock`` (docs/model.md#snap: a joint unlocked under
  tension moves to the free equilibrium at once);
* **drive** (the one bending command, the four motors synchronised): the joint angles move
  from the snapped posture to the step's final posture along the straight line the planner
  certified (group angles linear and synchronous), with the bending motors' time law: the
  progress along that line is the slowest motor's trapezoidal profile
  (:func:`trapezoid_progress`; accelerate, cruise, decelerate, as
  :func:`rtrkit.pack.program.move_time` times it), sampled at ``DRIVE_SAMPLES`` keyframes;
* **lock**: joint j is locked at the end of its winding command; nothing moves.

So the posture is piecewise smooth in time with jumps at the snaps: :class:`Timeline`
keeps the keyframes ``(t_i, θ_i, locked_i)`` and answers :meth:`Timeline.at` by linear
interpolation between the two keyframes around t (keyframes at every snap, at both ends
of every drive and along it) and the left keyframe's lock states.
The phase shown for ``t`` in ``(t_i, t_{i+1}]`` is the action that completes at
``t_{i+1}`` ("step 2/3: unlock J4").

Built from a :class:`rtrkit.planning.plan.Plan` or from the JSON a plan folder holds
(``plan.json`` and ``program.json``), through the same function, so a plan on disk and
the plan in memory give the same timeline (tested).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import CommandError

if TYPE_CHECKING:
    from rtrkit.planning.results import Plan

FloatArray = NDArray[np.float64]

#: Keyframes per drive (equal steps of the bending command's duration): the posture
#: between them is interpolated linearly, which follows the trapezoid's progress to within
#: 0.7 % of the move for any distance, speed and acceleration (scanned numerically).
DRIVE_SAMPLES = 24


@dataclass(frozen=True)
class StepMotionData:
    """One step in plain data: ``unlock`` / ``lock`` 0-based joints, postures (n,) rad,
    lock states before the step (n,), holding tensions (4,) N before and after the step
    (the ideal model's, which hold the free joints at their angles)."""

    unlock: tuple[int, ...]
    lock: tuple[int, ...]
    before_rad: FloatArray
    snapped_rad: FloatArray
    after_rad: FloatArray
    locked_before: NDArray[np.bool_]
    tension_before_n: FloatArray = field(default_factory=lambda: np.zeros(4))
    tension_after_n: FloatArray = field(default_factory=lambda: np.zeros(4))


@dataclass(frozen=True)
class Timeline:
    """Keyframes of a plan's motion on the pack's clock.

    time_s (m,) non-decreasing; theta_rad (m, n); locked (m, n); phase (m,) the action that
    completes at each keyframe; step (m,) 1-based step of each keyframe (0 = the start);
    total_time_s the program's total time; tension_n (m, 4) the holding tensions (N) at each
    keyframe (:meth:`tension_at`: the left keyframe's; they change with the drive only).
    """

    time_s: FloatArray
    theta_rad: FloatArray
    locked: NDArray[np.bool_]
    phase: tuple[str, ...]
    step: NDArray[np.int64]
    total_time_s: float
    tension_n: FloatArray | None = None

    def tension_at(self, t_s: float) -> FloatArray:
        """Holding tensions (4,) N at ``t_s``: those of the last keyframe at or before it
        (the ideal model gives them at rest, not along the drive)."""
        if self.tension_n is None:
            return np.zeros(4)
        return np.array(self.tension_n[self._index(t_s)], dtype=float)

    def _index(self, t_s: float) -> int:
        """The last keyframe with time <= t (clamped to the first)."""
        return max(int(np.searchsorted(self.time_s, t_s, side="right")) - 1, 0)

    def at(self, t_s: float) -> tuple[FloatArray, NDArray[np.bool_], str, int]:
        """(theta_rad (n,), locked (n,), phase, step) at pack time ``t_s`` (0..total)."""
        if not math.isfinite(t_s) or t_s < -1e-9 or t_s > self.total_time_s + 1e-9:
            raise CommandError(
                f"time {t_s} s is outside the plan; valid range is 0..{self.total_time_s:.6g} s"
            )
        i = self._index(t_s)
        if i + 1 < len(self.time_s) and self.time_s[i + 1] > self.time_s[i]:
            t0, t1 = self.time_s[i], self.time_s[i + 1]
            s = (t_s - t0) / (t1 - t0)
            theta = self.theta_rad[i] + s * (self.theta_rad[i + 1] - self.theta_rad[i])
            j = i + 1 if t_s > t0 else i
            return theta, self.locked[i].copy(), self.phase[j], int(self.step[j])
        return self.theta_rad[i].copy(), self.locked[i].copy(), self.phase[i], int(self.step[i])

    def sample(self, count: int = 400) -> FloatArray:
        """Postures (count + keyframes, n) along the whole motion (every keyframe included),
        e.g. for the swept tip path."""
        ts = np.union1d(np.linspace(0.0, self.total_time_s, count), self.time_s)
        return np.stack([self.at(float(t))[0] for t in ts])

    # ---- constructors -----------------------------------------------------------------------

    @classmethod
    def from_plan(cls, plan: Plan) -> Timeline:
        if not plan.feasible or plan.program is None:
            raise CommandError(f"plan of {plan.scenario.name} is not feasible: nothing to play")
        steps = [
            StepMotionData(
                tuple(s.unlock),
                tuple(s.lock),
                s.before.theta_rad,
                s.snapped.theta_rad,
                s.after.theta_rad,
                s.before.locked,
                s.before.tension_n,
                s.after.tension_n,
            )
            for s in plan.steps
        ]
        commands = [c.to_dict() for c in plan.program.commands]
        st = plan.scenario.start
        bending = plan.program.parameters.get("bending")
        return cls.from_data(st.theta_rad, st.locked, steps, commands, st.tension_n, bending)

    @classmethod
    def from_json(cls, plan: Mapping[str, Any], program: Mapping[str, Any]) -> Timeline:
        """From ``plan.json`` and ``program.json`` (their parsed dicts)."""
        try:
            start = plan["scenario"]["start"]
            theta = np.radians(np.asarray(start["theta_deg"], dtype=float))
            locked = np.asarray(start["locked"], dtype=bool)
            tension = _tensions(start.get("tension_n"))
            steps = []
            prev_theta, prev_locked, prev_tension = theta, locked, tension
            for s in plan["steps"]:
                after = np.radians(np.asarray(s["theta_deg"], dtype=float))
                after_tension = _tensions(s["state"].get("tension_n"))
                steps.append(
                    StepMotionData(
                        tuple(int(j) - 1 for j in s["unlock"]),
                        tuple(int(j) - 1 for j in s["lock"]),
                        prev_theta,
                        np.radians(np.asarray(s["theta_after_unlock_deg"], dtype=float)),
                        after,
                        prev_locked,
                        prev_tension,
                        after_tension,
                    )
                )
                prev_theta, prev_tension = after, after_tension
                prev_locked = np.asarray(s["state"]["locked"], dtype=bool)
            commands = list(program["commands"])
            bending = (program.get("parameters") or {}).get("bending")
        except (KeyError, TypeError, ValueError) as exc:
            raise CommandError(f"plan.json / program.json: malformed ({exc!r})") from None
        return cls.from_data(theta, locked, steps, commands, tension, bending)

    @classmethod
    def from_data(
        cls,
        start_theta_rad: ArrayLike,
        start_locked: ArrayLike,
        steps: Sequence[StepMotionData],
        commands: Sequence[Mapping[str, Any]],
        start_tension_n: ArrayLike | None = None,
        bending: Mapping[str, Any] | None = None,
    ) -> Timeline:
        """Keyframes from plain data; ``commands`` are motor commands in their JSON form;
        ``bending`` the bending motors' parameters (``drum_radius``, ``max_speed_rad_s``,
        ``accel_rad_s2``) for the drive's time law (None: linear in time)."""
        theta = np.array(start_theta_rad, dtype=float)
        locked = np.array(start_locked, dtype=bool)
        tension = np.zeros(4) if start_tension_n is None else np.array(start_tension_n, float)
        times: list[float] = [0.0]
        thetas = [theta.copy()]
        locks = [locked.copy()]
        phases = ["start"]
        step_of = [0]
        tensions = [tension.copy()]
        by_step: dict[int, list[tuple[Mapping[str, Any], float, float]]] = {}
        t = 0.0
        for c in commands:
            t0, t = t, t + float(c["duration_s"])
            by_step.setdefault(int(c["step"]), []).append((c, t0, t))
        n_steps = len(steps)
        for i, st in enumerate(steps, start=1):
            head = f"step {i}/{n_steps}"
            theta = np.array(st.before_rad, dtype=float)
            locked = np.array(st.locked_before, dtype=bool)
            bend_seen = False
            held = np.array(st.tension_before_n, dtype=float)  # what the unlocks feel
            for c, t0, t1 in by_step.get(i, []):
                if c["motor"] == "bending" and c.get("action") in ("relax", "settle"):
                    # nothing moves: a relaxation (every joint locked) slackens its tendons,
                    # a settle (a dwell) holds the motors
                    names = list(c.get("relax_tendons") or [])
                    for name in names:
                        held[int(str(name)[1:]) - 1] = 0.0
                    times.append(t1)
                    thetas.append(theta.copy())
                    locks.append(locked.copy())
                    phases.append(
                        f"{head}: relax {', '.join(names)} (slack)"
                        if c.get("action") == "relax"
                        else f"{head}: settle {float(c['duration_s']):g} s"
                    )
                    step_of.append(i)
                    tensions.append(held.copy())
                    continue
                if c["motor"] == "winding" and c["action"] == "unlock":
                    j = int(c["joint"]) - 1
                    locked[j] = False
                    theta[j] = st.snapped_rad[j]
                    snap = abs(st.snapped_rad[j] - st.before_rad[j]) > 1e-12
                    times.append(t1)
                    thetas.append(theta.copy())
                    locks.append(locked.copy())
                    phases.append(f"{head}: unlock J{j + 1}" + (" (snap)" if snap else ""))
                    step_of.append(i)
                    tensions.append(held.copy())
                elif c["motor"] == "bending":
                    bend_seen = True
                    locked[list(st.lock)] = False  # free at the start (no unlock operation)
                    theta0 = np.array(st.snapped_rad, dtype=float)
                    dtheta = np.asarray(st.after_rad, dtype=float) - theta0
                    times.append(t0)
                    thetas.append(theta0.copy())
                    locks.append(locked.copy())
                    phases.append(f"{head}: drive starts")
                    step_of.append(i)
                    tensions.append(held.copy())
                    progress = _bend_progress(c, bending, DRIVE_SAMPLES)
                    for k in range(1, DRIVE_SAMPLES + 1):
                        times.append(t0 + (t1 - t0) * k / DRIVE_SAMPLES)
                        thetas.append(theta0 + progress[k] * dtheta)
                        locks.append(locked.copy())
                        phases.append(f"{head}: drive")
                        step_of.append(i)
                        tensions.append(
                            np.array(
                                st.tension_after_n if k == DRIVE_SAMPLES else held,
                                dtype=float,
                            )
                        )
                    theta = np.array(st.after_rad, dtype=float)
                elif c["motor"] == "winding" and c["action"] == "lock":
                    j = int(c["joint"]) - 1
                    locked[j] = True
                    times.append(t1)
                    thetas.append(theta.copy())
                    locks.append(locked.copy())
                    phases.append(f"{head}: lock J{j + 1}")
                    step_of.append(i)
                    tensions.append(np.array(st.tension_after_n, dtype=float))
            if not bend_seen:
                raise CommandError(f"motor program: step {i} has no bending command")
        total = t
        times.append(total)
        thetas.append(thetas[-1].copy())
        locks.append(locks[-1].copy())
        phases.append(f"done: {total:.1f} s on the pack")
        step_of.append(n_steps)
        tensions.append(tensions[-1].copy())
        return cls(
            np.asarray(times),
            np.stack(thetas),
            np.stack(locks),
            tuple(phases),
            np.asarray(step_of, dtype=np.int64),
            float(total),
            np.stack(tensions),
        )


def trapezoid_progress(
    t_s: ArrayLike, distance: float, max_speed: float, accel: float
) -> FloatArray:
    """Fraction (0..1) of a rest-to-rest move of ``distance`` done after ``t_s``, for the
    pack's trapezoidal (or, for short moves, triangular) profile
    (:func:`rtrkit.pack.program.move_time`): accelerate at ``accel`` up to ``max_speed``,
    cruise, decelerate. Times beyond the move give 1."""
    t = np.asarray(t_s, dtype=float)
    if distance <= 0:
        return np.ones_like(t)
    if distance <= max_speed * max_speed / accel:  # triangular: peak speed sqrt(a d)
        total = 2.0 * math.sqrt(distance / accel)
        half = 0.5 * total
        done = np.where(
            t <= half, 0.5 * accel * t**2, distance - 0.5 * accel * np.maximum(total - t, 0) ** 2
        )
    else:
        t_acc = max_speed / accel
        total = distance / max_speed + t_acc
        d_acc = 0.5 * accel * t_acc**2
        done = np.where(
            t <= t_acc,
            0.5 * accel * t**2,
            np.where(
                t <= total - t_acc,
                d_acc + max_speed * (t - t_acc),
                distance - 0.5 * accel * np.maximum(total - t, 0) ** 2,
            ),
        )
    return np.asarray(np.clip(done / distance, 0.0, 1.0), dtype=np.float64)


def _bend_progress(
    command: Mapping[str, Any], bending: Mapping[str, Any] | None, samples: int
) -> FloatArray:
    """Progress (samples + 1,) of a synchronised bend at ``samples`` equal steps of its
    duration: the slowest motor's trapezoid (it sets the duration; the others move in
    proportion), or linear when the parameters or the displacements are not known."""
    s_lin = np.linspace(0.0, 1.0, samples + 1)
    try:
        d0, d1 = command["from_displacement_m"], command["to_displacement_m"]
        delta = max(abs(float(d1[k]) - float(d0[k])) for k in ("t1", "t2", "t3", "t4"))
        drum = float(bending["drum_radius"])  # type: ignore[index]
        v, a = float(bending["max_speed_rad_s"]), float(bending["accel_rad_s2"])  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        return s_lin
    angle = delta / drum
    duration = float(command["duration_s"])
    if angle <= 0 or duration <= 0:
        return s_lin
    return trapezoid_progress(s_lin * duration, angle, v, a)


def _tensions(value: Any) -> FloatArray:
    """``{"t1": .., "t4": ..}`` or a list of 4 (N) -> (4,); None -> zeros."""
    if value is None:
        return np.zeros(4)
    if isinstance(value, Mapping):
        return np.array([float(value[k]) for k in ("t1", "t2", "t3", "t4")])
    out = np.asarray(value, dtype=float)
    if out.shape != (4,):
        raise ValueError(f"tension_n {value!r}: give t1..t4")
    return out
