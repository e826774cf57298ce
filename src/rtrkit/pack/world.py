"""The simulated pack's world: the robot's true posture under the pack's operations.

The simulator (:mod:`rtrkit.pack.sim`) knows only what a pack knows (its motor positions,
which pulley it wound, the switch closures); this module turns those operations into the
robot's posture with the statics (:func:`rtrkit.model.statics.solve`, capstan friction,
the robot file's μ). It follows the motion model the planner and the statics
re-simulation state (docs/model.md#step, :mod:`rtrkit.planning.resimulate`), one operation at a time:

* **unlock** joint j (its microswitch closed): j comes free under the tensions the
  tendons hold, force control, friction signs of the tendons' last motion;
* **bend** to absolute displacements Δ (4,): for each axis group with free joints, the
  pulling tendon (t2/t1 for x-joints bent +/−, t3/t4 for y-joints; the side whose
  displacement target needs it) is displacement controlled to its target in
  ``DRIVE_SAMPLES`` increments, its antagonist is slack, the other tendons keep their
  held tensions;
* **lock** joint j: nothing moves; j keeps the angle the statics gave it;
* **bend with every joint locked**: nothing moves; a tendon paid out that held tension goes
  slack (a relaxation before an unlock), so the joints unlocked next snap without it.

What the tendons hold between bends is the one thing the pack cannot measure: it holds
the tensions of the ideal model for the commanded posture (the planner's assumption,
docs/model.md#snap's "tendons stay tight"). The world therefore carries an ideal twin
(:class:`rtrkit.model.state.RobotState`, advanced with :func:`rtrkit.model.ideal.step`
from the commanded displacements) whose tensions and motion signs feed the statics. With
μ = 0 the true posture equals the twin's; with friction it drifts as the re-simulation
predicts. The true angles are the simulator's ground truth (``sim_theta_udeg`` in
STATUS), never used by the driver.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import ConvergenceError, RtrError
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState
from rtrkit.model.tendons import displacements

DRIVE_SAMPLES = 6
PAIRS = {0: (0, 1), 1: (3, 2)}  # group -> (tendon pulled for θ < 0, tendon pulled for θ > 0)
FloatArray = NDArray[np.float64]


@dataclass
class BendOutcome:
    """What one bend did: the tendons driven (index -> target m), notes of solver trouble."""

    driven: dict[int, float]
    converged: bool
    notes: tuple[str, ...]


class World:
    """The robot in the simulated pack. ``theta_rad`` (n,) true angles, ``locked`` (n,),
    ``motor_m`` (4,) bending motor positions (Δ from straight, m)."""

    def __init__(self, robot: Robot, start: RobotState | None = None):
        self.robot = robot
        st = start if start is not None else RobotState.straight(robot)
        self.theta_rad: FloatArray = np.array(st.theta_rad, dtype=float)
        self.locked = np.array(st.locked, dtype=bool)
        self.twin = st
        self.motor_m: FloatArray = np.asarray(displacements(robot, st.theta_rad), dtype=float)
        self._step_before: RobotState | None = None
        #: a bend was stopped on its way (``bend(commit=False)``) and not yet completed: a BEND
        #: to where the motors already are is then that bend's completion, not a dwell
        self.stopped_bend = False
        #: tendons paid out slack with every joint locked (a relaxation) and not yet taken up
        #: by a drive: their motors stay where they were paid out to while joints unlock
        self.relaxed: set[int] = set()
        self.notes: list[str] = []

    def copy(self) -> World:
        """An independent copy (arrays copied; the robot and the frozen twin shared)."""
        w = World.__new__(World)
        w.robot = self.robot
        w.theta_rad = self.theta_rad.copy()
        w.locked = self.locked.copy()
        w.twin = self.twin
        w.motor_m = self.motor_m.copy()
        w._step_before = self._step_before
        w.stopped_bend = self.stopped_bend
        w.relaxed = set(self.relaxed)
        w.notes = list(self.notes)
        return w

    # ---- operations -------------------------------------------------------------------------

    def unlock(self, j: int) -> None:
        """Joint j (0-based) comes free under the held tensions."""
        if not self.locked[j]:
            return
        if self._step_before is None:
            self._step_before = self.twin
        before = self._step_before
        self.twin = ideal.snap(self.robot, self.twin, [j])
        locked = self.locked.copy()
        locked[j] = False
        from rtrkit.model import statics

        init = np.where(~locked, self.twin.theta_rad, self.theta_rad)
        try:
            res = statics.solve(
                self.robot,
                locked=locked,
                theta_lock_rad=self.theta_rad,
                tension_n=before.tension_n,
                motion_sign=before.motion_sign,
                mu=self.robot.mu,
                theta_init_rad=init,
            )
        except ConvergenceError as exc:
            res = exc.best
            self.notes.append(f"unlock joint {j + 1}: {exc}")
        self.theta_rad = np.asarray(res.theta_rad, dtype=float).copy()
        self.locked = locked
        motor = np.asarray(displacements(self.robot, self.theta_rad), dtype=float)
        for k in self.relaxed:  # a slack tendon's motor holds where it was paid out to
            motor[k] = self.motor_m[k]
        self.motor_m = motor

    def lock(self, j: int) -> None:
        self.locked[j] = True
        tw_locked = np.array(self.twin.locked)
        tw_locked[j] = True
        self.twin = self.twin.replace(locked=tw_locked)

    def bend(self, target_m: FloatArray, *, commit: bool = True) -> BendOutcome:
        """Synchronised move of the four motors to ``target_m`` (4,).

        ``commit`` False: a bend stopped on the way (stall, emergency stop, power loss):
        the posture is solved at ``target_m`` but the step is not finished, so the ideal
        twin stays where it was and the completed bend later starts from the same step."""
        rb = self.robot
        target = np.asarray(target_m, dtype=float)
        start_m = self.motor_m.copy()
        free = ~self.locked
        if not free.any():
            # every joint locked: nothing moves. A tendon paid out that held tension goes
            # slack (inextensible tendons; a relaxation before an unlock, docs/model.md), so
            # the joints unlocked next snap without it; the drive takes the slack up again
            paid_out = (target < start_m - 1e-12) & (self.twin.tension_n > 0)
            if paid_out.any():
                t = np.array(self.twin.tension_n, dtype=float)
                t[paid_out] = 0.0
                self.twin = self.twin.replace(tension_n=t)
                self.relaxed |= {int(k) for k in np.flatnonzero(paid_out)}
                self.notes.append(
                    "relaxed "
                    + ", ".join(f"t{int(k) + 1}" for k in np.flatnonzero(paid_out))
                    + " (slack) with every joint locked"
                )
            self.motor_m = target.copy()
            self.stopped_bend = False  # nothing moves: nothing left to complete
            return BendOutcome({}, True, ())
        before = self._step_before if self._step_before is not None else self.twin
        snapped = self.twin
        # the ideal twin: the commanded common angle of every group with free joints
        angles: dict[int, float] = {}
        for g in (0, 1):
            idx = rb.groups[g][free[rb.groups[g]]]
            if idx.size == 0:
                continue
            try:
                angles[g] = self._commanded_angle(g, free, target)
            except RtrError as exc:  # the tendons of this group go slack; say so
                self.notes.append(str(exc))
        moving = [int(j) for j in np.flatnonzero(free)]
        try:
            res_ideal = ideal.step(rb, before, moving, angle_rad=angles)
            after = res_ideal.driven
        except RtrError as exc:
            self.notes.append(f"ideal twin: {exc}")
            after = snapped
        driven: dict[int, tuple[float, float]] = {}
        for g, a in angles.items():
            js = [j for j in moving if int(rb.axis_index[j]) == g]
            ref = a if abs(a) > 1e-12 else float(snapped.theta_rad[js[0]])
            if abs(ref) < 1e-12:
                continue
            k = PAIRS[g][1] if ref > 0 else PAIRS[g][0]
            driven[k] = (float(start_m[k]), float(target[k]))
        tension = np.array(before.tension_n, dtype=float)
        for g in angles:
            tension[list(PAIRS[g])] = 0.0
        from rtrkit.model import statics

        cur = self.theta_rad.copy()
        lock_angles = self.theta_rad.copy()
        notes: list[str] = []
        ok_all = True
        for s in np.linspace(0.0, 1.0, DRIVE_SAMPLES + 1)[1:]:
            disp = {k: d0 + s * (d1 - d0) for k, (d0, d1) in driven.items()}
            kw: dict[str, Any] = dict(
                locked=self.locked,
                theta_lock_rad=lock_angles,
                tension_n=tension,
                displacement_m=disp or None,
                motion_sign=after.motion_sign,
                mu=rb.mu,
            )
            try:
                res = statics.solve(rb, theta_init_rad=np.where(free, cur, lock_angles), **kw)
            except ConvergenceError as exc:
                # Newton from the last sample can overshoot onto a stop the answer is just
                # short of; start again from the ideal twin's posture of this sample (as
                # the statics re-simulation does)
                guess = snapped.theta_rad + s * (after.theta_rad - snapped.theta_rad)
                try:
                    res = statics.solve(rb, theta_init_rad=np.where(free, guess, lock_angles), **kw)
                except ConvergenceError:
                    res = exc.best
                    ok_all = False
                    notes.append(f"bend at {s:.2f}: {exc}")
            cur = np.asarray(res.theta_rad, dtype=float)
        self.theta_rad = cur.copy()
        self.motor_m = target.copy()
        self.stopped_bend = not commit
        if commit:
            self.twin = after
            self._step_before = None
            self.relaxed = set()  # the drive took the slack up
        self.notes.extend(notes)
        return BendOutcome({k: b for k, (_, b) in driven.items()}, ok_all, tuple(notes))

    def _commanded_angle(self, g: int, free: NDArray[np.bool_], target: FloatArray) -> float:
        """The ideal common angle of group g's free joints that the target displacements
        command: solve with the tendon pulling for θ > 0; if that needs θ < 0, with the other."""
        rb = self.robot
        idx = rb.groups[g][free[rb.groups[g]]]
        neg, pos = PAIRS[g]
        theta = np.array(self.twin.theta_rad, dtype=float)
        for k in (pos, neg):
            try:
                th = ideal.solve_group_angles(rb, theta, free, {g: (k, float(target[k]))})
            except RtrError:
                continue
            a = float(th[idx[0]])
            if (k == pos and a >= -1e-12) or (k == neg and a <= 1e-12):
                return a
        raise RtrError(
            f"bend: displacements {np.round(target * 1e3, 4).tolist()} mm command no posture "
            f"of the free {'xy'[g]}-joints {[int(j) + 1 for j in idx]}"
        )

    def warm_up(self) -> None:
        """One throw-away statics solve (compiles the kernel once per process)."""
        from rtrkit.model import statics

        try:
            statics.solve(
                self.robot,
                locked=np.ones(self.robot.n_joints, dtype=bool),
                theta_lock_rad=np.zeros(self.robot.n_joints),
                mu=self.robot.mu,
            )
        except RtrError:
            pass

    # ---- views ------------------------------------------------------------------------------

    @property
    def theta_deg(self) -> FloatArray:
        return np.degrees(self.theta_rad)
