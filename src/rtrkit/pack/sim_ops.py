"""The simulated pack's operations: how each verb is validated and scheduled in pack time.

An operation (:class:`_Op`) is a list of *phases*: ``(t, fn)`` pairs, ``t`` the pack time
(s, from the operation's start) at which ``fn`` changes the firmware or world state; the
simulator's loop (:meth:`rtrkit.pack.sim.PackSimulator._run_phases`) runs them in order
and sends DONE after the last one. The planners here (one per verb of
:data:`rtrkit.pack.protocol.OPERATIONS`) compute the phases and the operation's pack time
from the robot file's ``actuation:`` section with the laws of :mod:`rtrkit.pack.program`
(trapezoidal profiles):

- HOME / RAIL: one phase at ``rail_time``, which sets the rail position;
- WIND: the switch closes after ``engage_s`` + the winding's travel to ``trigger_travel``,
  then the joint's lock state changes (statics solved ahead on a copy of the world,
  :meth:`~rtrkit.pack.sim.PackSimulator._ahead`), and the operation ends
  ``microswitch_s`` later; a travel limit below the trigger travel (or a dead switch)
  ends in NOSWITCH, a timeout shorter than either in TIMEOUT;
- SLACK: the switch opens at once; the operation ends after the travel plus ``settle_s``;
- BEND: the four bending motors move to the goal in ``max(dur, bend_time)``; a BEND whose
  goal is where the motors are (all four deltas 0 to the nanometre of the wire) with
  ``dur > 0`` is a **dwell** (a settle): the pack holds for ``dur``, nothing moves, and the
  step in progress is not finished (the joints unlocked so far stay free, the held
  tensions stay), see :func:`is_dwell`.

The stall / reset / silent faults (:mod:`rtrkit.pack.faults`) strike half-way through the
operation they target (:func:`strike_midway`).

Each planner returns the operation's pack time (s) or, for a request the pack refuses, the
NAK frame to send. The frame reaching a planner has passed the field grammar
(:func:`rtrkit.pack.protocol.check_command`: every field once, canonical, in range, ``p``
within the pack's pulleys), so the planners check only the state (NOTHOMED, POSITION).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rtrkit.model.robot import Robot
from rtrkit.pack import protocol as P
from rtrkit.pack.faults import MIDWAY_KINDS, FaultSpec
from rtrkit.pack.program import bend_time, move_time, rail_time
from rtrkit.pack.world import World


@dataclass
class _Op:
    op: int
    verb: str
    fields: dict[str, str]
    start_wall: float
    end_wall: float
    phases: list[tuple[float, Callable[[], None]]]
    joint: int | None = None
    motor: str = ""
    from_m: Any = None
    to_m: Any = None
    done_fields: dict[str, Any] = field(default_factory=dict)
    pack_time_s: float = 0.0
    cut_frac: float | None = None
    """where a scheduled fault stops the operation, as a fraction of its pack time (the
    fault's phase time); None: where the wall clock is when it stops (an ESTOP, a lost
    link), as a real pack would be"""


class SimulatorLike(Protocol):
    """What the planners use of :class:`rtrkit.pack.sim.PackSimulator` (a structural type,
    so this module does not import the simulator's)."""

    robot: Robot
    n_pulleys: int
    rail: int | None
    world: World
    locks: list[str]
    _true_rail: int
    _switch_closed: int | None
    _dead_switch: set[int]

    def _pulley_joint(self, p: int) -> tuple[int, str]: ...
    def _fault_for(
        self, kind: str, joint: int | None, op: int | None = None
    ) -> FaultSpec | None: ...
    def _kill_self(self) -> None: ...
    def _fire(self, f: FaultSpec) -> None: ...
    def _op_fault(self, code: str, **fields: object) -> None: ...
    def _ahead(self, change: Callable[[World], object]) -> Future[World]: ...
    def _event(self, verb: str, **fields: object) -> None: ...
    def _power_loss(self) -> None: ...
    def _go_silent(self) -> None: ...


def plan_operation(sim: SimulatorLike, f: P.Frame, o: _Op) -> float | P.Frame:
    """Fill ``o``'s phases for the frame ``f``; the operation's pack time (s) or a NAK."""
    v = f.verb
    if v == "HOME":
        return plan_home(sim, o)
    if v == "RAIL":
        return plan_rail(sim, f, o)
    if v in ("WIND", "SLACK"):
        return plan_winding(sim, f, o)
    if v == "BEND":
        return plan_bend(sim, f, o)
    return 0.0


def plan_home(sim: SimulatorLike, o: _Op) -> float:
    rb, act = sim.robot, sim.robot.actuation
    target = act.rail.home_pulley - 1
    cur = sim._true_rail
    pack_dt = float(rail_time(rb, cur, target))
    o.motor = "rail"

    def finish_home() -> None:
        sim.rail = target
        sim._true_rail = target

    o.phases.append((pack_dt, finish_home))
    return pack_dt


def plan_rail(sim: SimulatorLike, f: P.Frame, o: _Op) -> float | P.Frame:
    rb = sim.robot
    p = f.int("p") - 1  # 1..pulleys: the field grammar checked it (protocol.check_command)
    if sim.rail is None:
        return P.nak(f.seq, "NOTHOMED")
    pack_dt = float(rail_time(rb, sim.rail, p))
    o.motor = "rail"

    def finish_rail() -> None:
        sim.rail = p
        sim._true_rail = p

    o.phases.append((pack_dt, finish_rail))
    return pack_dt


def plan_winding(sim: SimulatorLike, f: P.Frame, o: _Op) -> float | P.Frame:
    """WIND or SLACK at pulley ``p``: checks the pulley and the rail, then plans the verb."""
    p = f.int("p") - 1  # 1..pulleys: the field grammar checked it (protocol.check_command)
    if sim.rail is None:
        return P.nak(f.seq, "NOTHOMED")
    if sim.rail != p:
        return P.nak(f.seq, "POSITION", rail=sim.rail + 1)
    j, action = sim._pulley_joint(p)
    o.joint, o.motor = j, "winding"
    if f.verb == "WIND":
        return plan_wind(sim, f, o, p, j, action)
    return plan_slack(sim, f, o)


def plan_wind(
    sim: SimulatorLike, f: P.Frame, o: _Op, p: int, j: int, action: str
) -> float | P.Frame:
    act = sim.robot.actuation
    w, s = act.winding, act.switching
    limit_m = P.nm_to_m(f.int("limit_nm"))
    timeout_s = f.int("timeout_ms") * 1e-3
    need = w.trigger_travel
    dead = p in sim._dead_switch
    nf = sim._fault_for("no-switch", j)
    if nf is not None and not dead:
        sim._dead_switch.add(p)
        dead = True
    t_switch = s.engage_s + float(
        move_time(need / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2)
    )
    if dead or need > limit_m:
        t_lim = s.engage_s + float(
            move_time(limit_m / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2)
        )
        if t_lim > timeout_s:
            o.phases.append((timeout_s, lambda: sim._op_fault("TIMEOUT")))
            pack_dt = timeout_s
        else:
            o.phases.append(
                (
                    t_lim,
                    lambda: sim._op_fault("NOSWITCH", p=p + 1, travel_nm=P.m_to_nm(limit_m)),
                )
            )
            pack_dt = t_lim
    elif t_switch > timeout_s:
        o.phases.append((timeout_s, lambda: sim._op_fault("TIMEOUT")))
        pack_dt = timeout_s
    else:
        ahead = sim._ahead(lambda w: w.unlock(j) if action == "unlock" else w.lock(j))

        def switch() -> None:
            sim.world = ahead.result()
            sim.locks[j] = "F" if action == "unlock" else "L"
            sim._switch_closed = p
            sim._event("SWITCH", p=p + 1, joint=j + 1, travel_nm=P.m_to_nm(need))

        pack_dt = t_switch + s.microswitch_s
        o.phases.append((t_switch, switch))
        o.done_fields = {"travel_nm": P.m_to_nm(need)}
        o.phases.append((pack_dt, lambda: None))
    return pack_dt


def plan_slack(sim: SimulatorLike, f: P.Frame, o: _Op) -> float | P.Frame:
    act = sim.robot.actuation
    w, s = act.winding, act.switching
    dist = P.nm_to_m(f.int("dist_nm"))
    pack_dt = (
        float(move_time(dist / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2)) + s.settle_s
    )

    def unswitch() -> None:
        sim._switch_closed = None

    o.phases.append((min(pack_dt, 0.01), unswitch))
    o.phases.append((pack_dt, lambda: None))
    return pack_dt


def is_dwell(motor_m: Any, goal_nm: Any, dur_us: int) -> bool:
    """Whether a BEND to ``goal_nm`` (4,) (wire nanometres) over ``dur_us`` is a dwell: the
    goal is the motors' position ``motor_m`` (4,) m rounded to the wire's nanometre, and
    the duration is positive."""
    here = np.rint(np.asarray(motor_m, dtype=float) * 1e9).astype(np.int64)
    return dur_us > 0 and bool(np.array_equal(here, np.asarray(goal_nm, dtype=np.int64)))


def plan_bend(sim: SimulatorLike, f: P.Frame, o: _Op) -> float | P.Frame:
    rb = sim.robot
    goal_nm = [f.int(f"t{k}_nm") for k in (1, 2, 3, 4)]
    goal_m = np.array([P.nm_to_m(v) for v in goal_nm])
    dur = P.us_to_s(f.int("dur_us"))
    # (after a bend stopped at its very end, the motors are at the goal already: the BEND
    # sent again completes that step, its twin committed, and is no dwell)
    if not sim.world.stopped_bend and is_dwell(sim.world.motor_m, goal_nm, f.int("dur_us")):
        # a hold: no drive, no statics, the step's ideal twin is not committed
        o.motor, o.from_m, o.to_m = "bending", sim.world.motor_m.copy(), sim.world.motor_m.copy()
        o.phases.append((dur, lambda: None))
        return dur
    pack_dt = max(dur, float(bend_time(rb, goal_m - sim.world.motor_m)))
    o.motor, o.from_m, o.to_m = "bending", sim.world.motor_m.copy(), goal_m

    ahead = sim._ahead(lambda w: w.bend(goal_m))

    def finish_bend() -> None:
        sim.world = ahead.result()

    o.phases.append((pack_dt, finish_bend))
    return pack_dt


def strike_midway(sim: SimulatorLike, o: _Op, pack_dt: float) -> None:
    """stall / reset / silent / kill faults strike half-way through the operation: the first
    one that targets ``o`` replaces its phases from half-way on."""
    joint = o.joint
    for kind in MIDWAY_KINDS:
        ff = sim._fault_for(kind, joint, o.op)
        if ff is None:
            continue
        if kind == "stall" and ff.motor is not None and ff.motor != o.motor:
            continue
        sim._fire(ff)
        half = 0.5 * pack_dt
        if kind == "silent":  # only the link dies: the operation runs to its end
            o.phases.insert(0, (half, sim._go_silent))
            o.phases.sort(key=lambda ph: ph[0])
            break
        o.cut_frac = 0.5  # not the wall clock when the phase runs: a loaded machine runs it late
        o.phases = [ph for ph in o.phases if ph[0] < half]
        if kind == "stall":
            o.phases.append((half, lambda: sim._op_fault("STALL", motor=o.motor)))
        elif kind == "kill":
            o.phases.append((half, sim._kill_self))
        else:
            o.phases.append((half, sim._power_loss))
        break
