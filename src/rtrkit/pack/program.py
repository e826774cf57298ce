"""The six-motor actuation pack: parameters, motion times, and plan -> motor program.

The pack (paper, actuation-module figure):

* four **bending motors**, one per driving tendon (antagonistic pairs t1/t2 and t3/t4),
  each winding its tendon on a drum of ``drum_radius``; they move together
  (synchronised, every motor finishing at the same time) during the drive of a step;
* a **rail motor** moving a carriage along a row of 2N **winding pulleys**, a lock
  and an unlock pulley for every joint, ``pulley_pitch`` apart. Layout ``paired``:
  ``J1-lock, J1-unlock, J2-lock, J2-unlock, ...``; ``grouped``: all lock pulleys, then
  all unlock pulleys;
* a **winding motor** on the carriage that meshes with the pulley it stands at
  (``engage_s``), winds the trigger tendon until the pulley's **microswitch** closes
  (the joint has reached its locked or unlocked end; ``trigger_travel`` of tendon),
  then reverses to slacken the tendon again (``slack_travel``) so that it does not
  couple with later motions, and settles (``settle_s``).

Every motor moves with a trapezoidal (or, for short moves, triangular) speed profile:
``t(d) = 2 sqrt(d / a)`` when ``d <= v² / a``, else ``d / v + v / a``
(:func:`move_time`). The parameters live in the robot file's ``actuation:`` section
(:class:`ActuationSpec`); every field has a default, so robot files without the
section stay valid.

A step of a plan compiles to: for each joint to unlock, a rail move to its unlock pulley
and an unlock operation (wind until the microswitch closes, reverse); one synchronised
bend of the four motors; for each joint, a rail move to its lock pulley and a lock
operation. The order in which the pulleys of each phase are visited is chosen to
minimise the total rail time over the whole plan (:func:`optimal_rail_order`: dynamic
programming over phases, Held–Karp within a phase, exact).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from rtrkit.model.actuation import (  # noqa: F401  (the specs, re-exported)
    ActuationSpec,
    BendingSpec,
    RailSpec,
    SwitchingSpec,
    WindingSpec,
)
from rtrkit.model.errors import CommandError

if TYPE_CHECKING:
    from rtrkit.model.robot import Robot

TENDONS = ("t1", "t2", "t3", "t4")
MAX_EXACT_PHASE = 12  # Held–Karp is exact up to this many pulleys in one phase
MAX_BEND_SLOWDOWN = 100.0  # the slowest drive a step may ask for (times its time at full speed)

MAX_SETTLE_S = 60.0  # the longest dwell a step may ask for after each unlock (s)

#: How far past slack a relaxed tendon is paid out (m, motor travel; docs/model.md,
#: "Relaxing before an unlock"): on inextensible tendons any pay-out slackens the tendon;
#: the margin keeps it slack against the tendon's stretch and the motors' position error.
RELAX_SLACK_M = 0.5e-3


# ---- motion times --------------------------------------------------------------------------


def move_time(distance: ArrayLike, max_speed: float, accel: float) -> NDArray[np.float64]:
    """Duration of a rest-to-rest trapezoidal move of ``distance`` (any unit, >= 0 after abs)."""
    d = np.abs(np.asarray(distance, dtype=float))
    tri = d <= max_speed * max_speed / accel
    return np.where(tri, 2.0 * np.sqrt(d / accel), d / max_speed + max_speed / accel)


def n_pulleys(robot: Robot) -> int:
    return 2 * robot.n_joints


def pulley_index(robot: Robot, joint: int, action: str) -> int:
    """0-based rail position of joint ``joint`` (0-based)'s ``lock`` or ``unlock`` pulley."""
    if action not in ("lock", "unlock"):
        raise CommandError(f"pulley action {action!r}; valid: lock, unlock")
    n = robot.n_joints
    if not 0 <= joint < n:
        raise CommandError(f"joint {joint + 1} does not exist; valid joints are 1..{n}")
    if robot.actuation.rail.layout == "paired":
        return 2 * joint + (0 if action == "lock" else 1)
    return joint + (0 if action == "lock" else n)


def pulley_name(joint: int, action: str) -> str:
    return f"J{joint + 1}-{action}"


def home_position(robot: Robot) -> int:
    home = robot.actuation.rail.home_pulley
    if home > n_pulleys(robot):
        raise CommandError(
            f"actuation.rail.home_pulley is {home}; {robot.name} has pulleys 1..{n_pulleys(robot)}"
        )
    return home - 1


def rail_time(robot: Robot, from_pos: ArrayLike, to_pos: ArrayLike) -> NDArray[np.float64]:
    """Carriage move time between pulley positions (0-based, broadcasting)."""
    rail = robot.actuation.rail
    d = (
        np.abs(np.asarray(to_pos, dtype=float) - np.asarray(from_pos, dtype=float))
        * rail.pulley_pitch
    )
    return move_time(d, rail.max_speed_m_s, rail.accel_m_s2)


def operation_time(robot: Robot) -> float:
    """One lock or unlock operation at the pulley (rail move excluded): engage, wind until
    the microswitch closes, latency, reverse to slacken, settle."""
    w, s = robot.actuation.winding, robot.actuation.switching
    wind = float(move_time(w.trigger_travel / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2))
    unwind = float(move_time(w.slack_travel / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2))
    return s.engage_s + wind + s.microswitch_s + unwind + s.settle_s


def bend_time(robot: Robot, delta_m: ArrayLike) -> NDArray[np.float64]:
    """Synchronised move of the four bending motors: the slowest tendon sets the time.

    delta_m: (..., 4) change of each tendon's displacement. Returns (...). The trapezoid
    time is non-decreasing in the distance, so it is taken of the largest one only."""
    b = robot.actuation.bending
    angle = np.abs(np.asarray(delta_m, dtype=float)).max(axis=-1) / b.drum_radius
    return np.asarray(move_time(angle, b.max_speed_rad_s, b.accel_rad_s2))


# ---- rail ordering -------------------------------------------------------------------------


def _held_karp(robot: Robot, starts: Sequence[int], targets: Sequence[int]) -> NDArray[np.float64]:
    """Held–Karp table: ``dp[s, mask, last]`` = least rail time from ``starts[s]`` visiting the
    targets in ``mask`` once each and ending at ``targets[last]``. Shape (s, 2^k, k)."""
    k = len(targets)
    tg = np.asarray(targets)
    d = rail_time(robot, tg[:, None], tg[None, :])  # (k, k)
    first = rail_time(robot, np.asarray(starts)[:, None], tg[None, :])  # (s, k)
    dp = np.full((len(starts), 1 << k, k), np.inf)
    for j in range(k):
        dp[:, 1 << j, j] = first[:, j]
    for mask in range(1, 1 << k):
        cur = dp[:, mask, :]  # (s, k)
        for j in range(k):
            if mask & (1 << j):
                continue
            nm = mask | (1 << j)
            cand = (cur + d[:, j][None, :]).min(axis=1)
            dp[:, nm, j] = np.minimum(dp[:, nm, j], cand)
    return dp


def _held_karp_order(
    robot: Robot, dp_s: NDArray[np.float64], targets: Sequence[int], end_i: int
) -> list[int]:
    """Backtrack one least-time order (target positions) ending at ``targets[end_i]``."""
    k = len(targets)
    tg = np.asarray(targets)
    d = rail_time(robot, tg[:, None], tg[None, :])
    mask = (1 << k) - 1
    last = end_i
    order = [last]
    while mask != (1 << last):
        prev_mask = mask ^ (1 << last)
        cands = [(dp_s[prev_mask, j] + d[j, last], j) for j in range(k) if prev_mask & (1 << j)]
        _, j = min(cands)
        mask, last = prev_mask, j
        order.append(last)
    return [int(tg[i]) for i in reversed(order)]


def _sweep_orders(start: int, targets: Sequence[int]) -> list[list[int]]:
    tg = sorted(targets)
    return [tg, tg[::-1]]


@dataclass(frozen=True)
class RailPlan:
    """Pulley visiting order for each phase, its rail time, and whether it is proven optimal."""

    orders: tuple[tuple[int, ...], ...]
    rail_time_s: float
    rail_travel_m: float
    optimal: bool


def optimal_rail_order(
    robot: Robot, phases: Sequence[Sequence[int]], start: int | None = None
) -> RailPlan:
    """Least total rail time visiting the pulleys of each phase (0-based positions), phases
    in the given order and pulleys within a phase in any order, from ``start`` (default the
    home pulley). Dynamic programming over phases (state: the carriage's pulley), Held–Karp
    within a phase (exact up to ``MAX_EXACT_PHASE`` pulleys; larger phases use the two
    sweeps and the result says ``optimal: False``)."""
    pos0 = home_position(robot) if start is None else int(start)
    states: dict[int, tuple[float, list[tuple[int, ...]]]] = {pos0: (0.0, [])}
    optimal = True
    for phase in phases:
        tg = sorted(set(int(p) for p in phase))
        if len(tg) != len(list(phase)):
            raise CommandError(f"rail phase {list(phase)} visits a pulley twice")
        if not tg:
            states = {p: (t, [*orders, ()]) for p, (t, orders) in states.items()}
            continue
        starts = sorted(states)
        new: dict[int, tuple[float, list[tuple[int, ...]]]] = {}
        if len(tg) <= MAX_EXACT_PHASE:
            dp = _held_karp(robot, starts, tg)
            full = (1 << len(tg)) - 1
            for ei, e in enumerate(tg):
                totals = np.array([states[s][0] for s in starts]) + dp[:, full, ei]
                si = int(np.argmin(totals))
                order = _held_karp_order(robot, dp[si], tg, ei)
                new[e] = (float(totals[si]), [*states[starts[si]][1], tuple(order)])
        else:
            optimal = False
            for s in starts:
                for seq in _sweep_orders(s, tg):
                    path = [s, *seq]
                    t = states[s][0] + float(rail_time(robot, path[:-1], path[1:]).sum())
                    if seq[-1] not in new or t < new[seq[-1]][0]:
                        new[seq[-1]] = (t, [*states[s][1], tuple(seq)])
        states = new
    end = min(states, key=lambda p: states[p][0])
    total, orders = states[end]
    travel = 0.0
    pos = pos0
    for seq_t in orders:
        if seq_t:
            seq = list(seq_t)
            travel += float(np.abs(np.diff([pos, *seq])).sum()) * robot.actuation.rail.pulley_pitch
            pos = seq[-1]
    return RailPlan(tuple(orders), total, travel, optimal)


def brute_force_rail_time(
    robot: Robot, phases: Sequence[Sequence[int]], start: int | None = None
) -> float:
    """Reference for tests: try every order within every phase (tiny cases only)."""
    pos0 = home_position(robot) if start is None else int(start)
    best = math.inf
    for combo in itertools.product(*[list(itertools.permutations(p)) for p in phases]):
        seq = [pos0, *[q for perm in combo for q in perm]]
        best = min(best, float(rail_time(robot, seq[:-1], seq[1:]).sum()))
    return best


# ---- motor programs ------------------------------------------------------------------------


@dataclass(frozen=True)
class StepMotion:
    """What the pack must do for one plan step: unlock ``unlock`` (0-based joints that are
    locked now), drive the tendons from ``displacement_from_m`` (4,) (after the snap) to
    ``displacement_to_m`` (4,), lock ``lock`` (0-based). ``bend_slowdown`` (>= 1) stretches
    the drive: the four motors follow the same trapezoid at ``1/s`` of the top speed and
    ``1/s²`` of the acceleration, which takes exactly ``s`` times as long (a gentler step:
    the chain is driven more slowly, so it lags its quasi-static path less; docs/model.md#step).
    """

    unlock: tuple[int, ...]
    lock: tuple[int, ...]
    displacement_from_m: NDArray[np.float64]
    displacement_to_m: NDArray[np.float64]
    bend_slowdown: float = 1.0
    relax_from_m: NDArray[np.float64] | None = None
    """with ``relax_to_m``: before its unlocks the step moves the motors (every joint locked)
    from ``relax_from_m`` (4,) to ``relax_to_m`` (4,), paying the relaxed tendons out
    (:func:`relax_targets_m`); ``displacement_from_m`` then has the relaxed tendons there."""
    relax_to_m: NDArray[np.float64] | None = None
    relax_tendons: tuple[int, ...] = ()
    settle_s: float = 0.0
    """a dwell after each of the step's unlocks (s, >= 0): the pack holds, every motor where
    it is, so the unlocked joints' swing decays before the next unlock and the drive."""

    def __post_init__(self) -> None:
        s = self.bend_slowdown
        if not (math.isfinite(s) and 1.0 <= s <= MAX_BEND_SLOWDOWN):
            raise CommandError(f"bend_slowdown is {s!r}; valid range [1, {MAX_BEND_SLOWDOWN:g}]")
        if not (math.isfinite(self.settle_s) and 0.0 <= self.settle_s <= MAX_SETTLE_S):
            raise CommandError(
                f"settle_s is {self.settle_s!r}; valid range [0, {MAX_SETTLE_S:g}] s"
            )
        if (self.relax_from_m is None) != (self.relax_to_m is None):
            raise CommandError("a relaxing step needs both relax_from_m and relax_to_m")


def relax_targets_m(
    before_m: ArrayLike, snapped_m: ArrayLike, tendons: Sequence[int]
) -> NDArray[np.float64]:
    """The motor positions (4,) of a relaxation: each relaxed tendon paid out to
    ``RELAX_SLACK_M`` below the least displacement its path needs over the unlock (the
    posture before, ``before_m``, and after the relaxed snap, ``snapped_m``: a snap that
    lengthens its path must not take the slack up), the others where they are."""
    out = np.array(before_m, dtype=float)
    snapped = np.asarray(snapped_m, dtype=float)
    for k in tendons:
        out[k] = min(out[k], float(snapped[k])) - RELAX_SLACK_M
    return out


def relax_time(robot: Robot, from_m: ArrayLike, to_m: ArrayLike) -> float:
    """Pack time (s) of a relaxation: one synchronised move of the bending motors."""
    return float(bend_time(robot, np.asarray(to_m, dtype=float) - np.asarray(from_m, dtype=float)))


@dataclass(frozen=True)
class Command:
    """One motor command: ``motor`` (``rail``, ``winding``, ``bending``), ``action``,
    its expected ``duration_s`` and the event it waits for (None = move complete)."""

    index: int
    step: int
    motor: str
    action: str
    duration_s: float
    waits_for: str | None = None
    detail: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "step": self.step,
            "motor": self.motor,
            "action": self.action,
            "duration_s": self.duration_s,
            "waits_for": self.waits_for,
            **self.detail,
        }


@dataclass(frozen=True)
class MotorProgram:
    """The compiled program: commands in order, their total time, per-step times."""

    commands: tuple[Command, ...]
    total_time_s: float
    step_time_s: tuple[float, ...]
    rail: RailPlan
    parameters: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {
            "total_time_s": self.total_time_s,
            "step_time_s": list(self.step_time_s),
            "rail_time_s": self.rail.rail_time_s,
            "rail_travel_m": self.rail.rail_travel_m,
            "rail_order_optimal": self.rail.optimal,
            "parameters": self.parameters,
            "timing_model": "trapezoidal profiles t(d) = 2 sqrt(d/a) if d <= v^2/a else d/v + v/a; "
            "commands run one after another; the four bending motors move together",
            "commands": [c.to_dict() for c in self.commands],
        }


def _bend_detail(
    robot: Robot, from_m: ArrayLike, to_m: ArrayLike, slowdown: float, **extra: Any
) -> dict[str, Any]:
    """A bending command's fields: the displacements (4,) m from and to, each motor's
    rotation, the slowdown, and ``extra``."""
    a = np.asarray(from_m, dtype=float)
    b = np.asarray(to_m, dtype=float)
    return {
        "from_displacement_m": dict(zip(TENDONS, map(float, a), strict=True)),
        "to_displacement_m": dict(zip(TENDONS, map(float, b), strict=True)),
        "motor_angle_rad": dict(
            zip(TENDONS, map(float, (b - a) / robot.actuation.bending.drum_radius), strict=True)
        ),
        "synchronised": True,
        "bend_slowdown": float(slowdown),
        **extra,
    }


def compile_program(robot: Robot, steps: Sequence[StepMotion]) -> MotorProgram:
    """Compile plan steps into a motor program with rail-optimal pulley order."""
    phases: list[list[int]] = []
    for st in steps:
        phases.append([pulley_index(robot, j, "unlock") for j in st.unlock])
        phases.append([pulley_index(robot, j, "lock") for j in st.lock])
    rail = optimal_rail_order(robot, phases)
    op_t = operation_time(robot)
    w = robot.actuation.winding
    cmds: list[Command] = []
    step_times: list[float] = []
    pos = home_position(robot)
    layout = robot.actuation.rail.layout
    n = robot.n_joints

    def joint_of(p: int) -> tuple[int, str]:
        if layout == "paired":
            return p // 2, ("lock" if p % 2 == 0 else "unlock")
        return (p, "lock") if p < n else (p - n, "unlock")

    for si, st in enumerate(steps):
        t_step = 0.0
        if st.relax_to_m is not None and st.relax_from_m is not None:
            dt = relax_time(robot, st.relax_from_m, st.relax_to_m)
            cmds.append(
                Command(
                    len(cmds),
                    si + 1,
                    "bending",
                    "relax",
                    dt,
                    None,
                    _bend_detail(
                        robot,
                        st.relax_from_m,
                        st.relax_to_m,
                        1.0,
                        relax_tendons=[TENDONS[k] for k in st.relax_tendons],
                    ),
                )
            )
            t_step += dt
        for phase_i, order in (
            (2 * si, rail.orders[2 * si]),
            (2 * si + 1, rail.orders[2 * si + 1]),
        ):
            if phase_i == 2 * si + 1:
                dt = st.bend_slowdown * float(
                    bend_time(robot, st.displacement_to_m - st.displacement_from_m)
                )
                cmds.append(
                    Command(
                        len(cmds),
                        si + 1,
                        "bending",
                        "bend",
                        dt,
                        None,
                        _bend_detail(
                            robot, st.displacement_from_m, st.displacement_to_m, st.bend_slowdown
                        ),
                    )
                )
                t_step += dt
            for p in order:
                j, action = joint_of(p)
                if p != pos:
                    dt = float(rail_time(robot, pos, p))
                    cmds.append(
                        Command(
                            len(cmds),
                            si + 1,
                            "rail",
                            "move",
                            dt,
                            None,
                            {
                                "from_pulley": pos + 1,
                                "to_pulley": p + 1,
                                "pulley": pulley_name(j, action),
                                "distance_m": abs(p - pos) * robot.actuation.rail.pulley_pitch,
                            },
                        )
                    )
                    t_step += dt
                    pos = p
                cmds.append(
                    Command(
                        len(cmds),
                        si + 1,
                        "winding",
                        action,
                        op_t,
                        f"microswitch {pulley_name(j, action)} closes (joint {j + 1} {action}ed); "
                        "then reverse to slacken",
                        {
                            "joint": j + 1,
                            "pulley": pulley_name(j, action),
                            "pulley_position": p + 1,
                            "wind_m": w.trigger_travel,
                            "slacken_m": w.slack_travel,
                        },
                    )
                )
                t_step += op_t
                if action == "unlock" and st.settle_s > 0:
                    # a dwell: the bending motors hold where they are (the driver sends the
                    # pack's own positions); the motors' positions here are the ideal ones
                    # after the step's unlocks, for people
                    cmds.append(
                        Command(
                            len(cmds),
                            si + 1,
                            "bending",
                            "settle",
                            float(st.settle_s),
                            None,
                            _bend_detail(
                                robot,
                                st.displacement_from_m,
                                st.displacement_from_m,
                                1.0,
                                dwell=True,
                            ),
                        )
                    )
                    t_step += float(st.settle_s)
        step_times.append(t_step)
    total = float(sum(c.duration_s for c in cmds))
    return MotorProgram(
        tuple(cmds), total, tuple(step_times), rail, robot.actuation.model_dump(mode="json")
    )


def step_time_estimate(
    robot: Robot, carriage: int, unlock: Sequence[int], delta_m: ArrayLike
) -> tuple[float, int]:
    """Fast estimate used inside the planner (an upper bound on what the compiler achieves
    for the same step): sweep the unlock pulleys from the nearer end, bend, sweep the lock
    pulleys from the nearer end. Returns (seconds, carriage position after)."""
    up = sorted(pulley_index(robot, j, "unlock") for j in unlock)
    lp = sorted(pulley_index(robot, j, "lock") for j in unlock)
    t = 2 * len(unlock) * operation_time(robot) + float(bend_time(robot, delta_m))
    pos = carriage
    for pts in (up, lp):
        if not pts:
            continue
        best = None
        for seq in (pts, pts[::-1]):
            path = [pos, *seq]
            tt = float(rail_time(robot, path[:-1], path[1:]).sum())
            if best is None or tt < best[0]:
                best = (tt, seq[-1])
        assert best is not None
        t += best[0]
        pos = best[1]
    return t, pos


# ---- program.json: the file's schema -------------------------------------------------------


class _FileModel(BaseModel):
    """A JSON file rtrkit writes: exactly these keys, strict types (an integer passes
    where a number belongs, nothing else is converted)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class TendonValues(_FileModel):
    """One value per driving tendon."""

    t1: float = Field(description="tendon t1")
    t2: float = Field(description="tendon t2")
    t3: float = Field(description="tendon t3")
    t4: float = Field(description="tendon t4")


class _CommandBase(_FileModel):
    index: int = Field(ge=0, description="0-based position of the command in the program")
    step: int = Field(ge=1, description="the plan step (1-based) the command belongs to")
    duration_s: float = Field(ge=0, description="expected duration on the pack. Unit: s.")


class RailMoveCommand(_CommandBase):
    """The rail carriage moves to a pulley."""

    motor: Literal["rail"] = Field(description="the rail motor")
    action: Literal["move"] = Field(description="move the carriage")
    waits_for: None = Field(description="null: the move completes")
    from_pulley: int = Field(ge=1, description="1-based pulley it leaves. Range: 1..2N.")
    to_pulley: int = Field(ge=1, description="1-based pulley it goes to. Range: 1..2N.")
    pulley: str = Field(description="name of the target pulley, J<joint>-lock or J<joint>-unlock")
    distance_m: float = Field(ge=0, description="carriage travel. Unit: m.")


class WindingCommand(_CommandBase):
    """A lock or unlock operation: wind until the microswitch closes, then slacken."""

    motor: Literal["winding"] = Field(description="the winding motor on the carriage")
    action: Literal["lock", "unlock"] = Field(description="lock or unlock the joint")
    waits_for: str = Field(description="the microswitch event the operation waits for")
    joint: int = Field(ge=1, description="1-based joint operated. Range: 1..N.")
    pulley: str = Field(description="name of the pulley, J<joint>-lock or J<joint>-unlock")
    pulley_position: int = Field(ge=1, description="1-based rail position. Range: 1..2N.")
    wind_m: float = Field(gt=0, description="trigger tendon wound (trigger_travel). Unit: m.")
    slacken_m: float = Field(ge=0, description="tendon paid out after (slack_travel). Unit: m.")


class BendCommand(_CommandBase):
    """The four bending motors move together to new tendon displacements."""

    motor: Literal["bending"] = Field(description="the four bending motors")
    action: Literal["bend", "relax", "settle"] = Field(
        description="bend: a step's synchronised drive; relax: before a step's unlocks, with "
        "every joint locked, pay the relaxed tendons out (they go slack); settle: after an "
        "unlock, hold every motor where it is for duration_s (a dwell)"
    )
    waits_for: None = Field(description="null: the move completes")
    from_displacement_m: TendonValues = Field(
        description="tendon displacements before the bend (after the snap). Unit: m."
    )
    to_displacement_m: TendonValues = Field(
        description="tendon displacements after the bend. Unit: m."
    )
    motor_angle_rad: TendonValues = Field(
        description="each motor's rotation, (to - from) / drum_radius. Unit: rad."
    )
    synchronised: Literal[True] = Field(description="the four motors finish together")
    bend_slowdown: float = Field(
        default=1.0,
        ge=1.0,
        le=MAX_BEND_SLOWDOWN,
        description="the drive at 1/s of the motors' top speed and 1/s² of their acceleration "
        "(s times as long; a gentler step); 1 = full speed. Range: [1, 100].",
    )
    relax_tendons: list[Literal["t1", "t2", "t3", "t4"]] | None = Field(
        default=None, description="relax only: the tendons paid out (they go slack)"
    )
    dwell: bool | None = Field(
        default=None,
        description="settle only: true; the driver sends the pack's own motor positions (the "
        "displacements here are the ideal ones, for people)",
    )


ProgramCommand = Annotated[
    RailMoveCommand | WindingCommand | BendCommand, Field(discriminator="motor")
]


class ProgramFile(_FileModel):
    """``program.json`` as :meth:`MotorProgram.to_dict` writes it (``rtr plan``, ``rtr demo``)."""

    total_time_s: float = Field(ge=0, description="sum of the commands' durations. Unit: s.")
    step_time_s: list[float] = Field(description="time of each plan step. Unit: s.")
    rail_time_s: float = Field(ge=0, description="time of the rail moves. Unit: s.")
    rail_travel_m: float = Field(ge=0, description="carriage travel. Unit: m.")
    rail_order_optimal: bool = Field(
        description="true: the pulley order is proven rail-time optimal (Held-Karp)"
    )
    parameters: ActuationSpec = Field(
        description="the robot file's actuation section the program was compiled for"
    )
    timing_model: str = Field(description="the motion-time law, for people")
    commands: list[ProgramCommand] = Field(description="the motor commands, in order")


def validate_program(data: Any, source: str) -> ProgramFile:
    """``data`` (a parsed program.json) checked against :class:`ProgramFile`; a
    :class:`PackError` naming the field otherwise. Unknown keys are accepted (a file of a
    later rtrkit), every known key must have its documented type."""
    from rtrkit.model.errors import PackError

    if not isinstance(data, dict):
        raise PackError(f"{source}: expected a JSON object with 'commands'; is it a program.json?")
    try:
        return ProgramFile.model_validate(data)
    except ValidationError as exc:
        errors = [e for e in exc.errors() if e["type"] != "extra_forbidden"]
        if not errors:
            return ProgramFile.model_construct(**data)
        e = errors[0]
        loc = list(e["loc"])
        # pydantic names the union member after the command's index: drop it
        where = ".".join(
            str(p) for i, p in enumerate(loc) if not (i > 0 and isinstance(loc[i - 1], int))
        )
        raise PackError(
            f"{source}: {where}: {e['msg']} (got {e.get('input')!r}); see `rtr schema program`"
        ) from None
