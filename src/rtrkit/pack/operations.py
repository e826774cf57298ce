"""A plan's program as pack operations: loading, checking, expanding.

``program.json`` (:mod:`rtrkit.pack.program`) lists motor commands; the pack executes
**operations** (docs/protocol.md). :func:`expand_program` turns the program into the job's
operation list, numbered 1..M (the ids the pack sees): ``HOME`` first, then per command a
``RAIL`` move, a lock/unlock as ``WIND`` (until the microswitch closes; travel limit
``LIMIT_FACTOR`` × the trigger travel; timeout 2 × its motion time + 1 s) followed by
``SLACK``, and ``BEND`` to the command's absolute displacements over its duration. The
ids are a pure function of the program, so a restarted driver knows what the pack's
``op_done`` means without having journaled it. :func:`load_run_input` reads a plan folder,
``plan.json`` or ``program.json`` and refuses a program made for another robot.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rtrkit.model.errors import PackError
from rtrkit.model.robot import Robot, load_robot
from rtrkit.model.state import RobotState
from rtrkit.pack.program import MAX_SETTLE_S, move_time, validate_program

TENDONS = ("t1", "t2", "t3", "t4")
LIMIT_FACTOR = 2.0
POSITION_TOL_M = 5e-6  # bending motors must be within this of the plan's start


@dataclass(frozen=True)
class PackOp:
    """One operation of the job: ``op`` id (1-based), ``verb``, protocol ``fields``, the
    program ``command`` index and ``step`` it comes from, a ``label`` for people
    ("unlock joint 3"), its expected pack time, the ``joint`` it operates (1-based) and the
    rail position it needs (1-based; None if it does not care)."""

    op: int
    verb: str
    fields: dict[str, Any]
    command: int | None
    step: int
    label: str
    expected_s: float
    joint: int | None = None
    action: str | None = None
    needs_rail: int | None = None


@dataclass(frozen=True)
class RunInput:
    """What ``rtr run`` executes: the robot, the program, the plan's start state, paths."""

    robot: Robot
    program: dict[str, Any]
    start: RobotState
    plan_dir: Path
    program_path: Path
    plan: dict[str, Any] | None
    program_hash: str


def load_run_input(path: str | Path, robot: str | None = None) -> RunInput:
    """A plan folder, its ``plan.json`` or a ``program.json``. The robot comes from the plan
    (``robot`` overrides; a program alone needs it). Raises :class:`PackError` on a program
    that does not fit the robot."""
    p = Path(path)
    if p.is_dir():
        folder = p
        program_path = p / "program.json"
        plan_path: Path | None = p / "plan.json"
    elif p.name == "program.json" or (p.is_file() and p.suffix == ".json" and "program" in p.stem):
        folder, program_path, plan_path = p.parent, p, p.parent / "plan.json"
    else:
        folder, plan_path = p.parent, p
        program_path = p.parent / "program.json"
    if plan_path is not None and not plan_path.is_file():
        plan_path = None
    if not program_path.is_file():
        raise PackError(
            f"{path}: no program.json there; give a plan folder, its plan.json or a "
            "program.json (rtr plan writes them)"
        )
    try:
        text = program_path.read_text(encoding="utf-8")
        program = json.loads(text)
        plan = json.loads(plan_path.read_text(encoding="utf-8")) if plan_path else None
    except (OSError, json.JSONDecodeError) as exc:
        raise PackError(f"{program_path}: not a readable program ({exc})") from None
    if not isinstance(program, dict) or not isinstance(program.get("commands"), list):
        raise PackError(f"{program_path}: no 'commands' list; is it a program.json?")
    validate_program(program, str(program_path))  # every known key of its documented type
    if plan is not None and not plan.get("feasible", True):
        raise PackError(
            f"{plan_path}: the plan is infeasible ({plan.get('reason')}); nothing to run"
        )
    if robot is not None:
        rb = load_robot(robot)
    elif plan is not None:
        src = plan.get("scenario", {}).get("robot_source") or plan.get("scenario", {}).get("robot")
        if not src:
            raise PackError(f"{plan_path}: scenario.robot missing; give --robot")
        ref = Path(src)
        if ref.suffix and not ref.is_absolute() and (folder / ref).exists():
            src = str(folder / ref)
        rb = load_robot(src)
    else:
        raise PackError(f"{program_path}: a program alone does not name its robot; give --robot")
    if plan is not None:
        _check_plan_robot(rb, plan, str(plan_path))
        check_program_of_plan(program, plan, str(program_path), str(plan_path))
        start = RobotState.from_dict(rb, plan["scenario"]["start"])
    else:
        start = RobotState.straight(rb)
    check_program(rb, program, str(program_path))
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]
    return RunInput(rb, program, start, folder, program_path, plan, digest)


def _check_plan_robot(robot: Robot, plan: dict[str, Any], source: str) -> None:
    """The plan records the robot it was made for (``scenario.robot_parameters``)."""
    recorded = plan.get("scenario", {}).get("robot_parameters")
    if not isinstance(recorded, dict):
        return
    mine = robot.summary()
    diff = []
    for key in ("n_joints", "axes", "d1_m", "d3_m", "r_m", "tip_offset_m", "mu", "limit_deg"):
        a, b = recorded.get(key), mine.get(key)
        if a is None or b is None:
            continue
        same = np.allclose(a, b, rtol=1e-9, atol=1e-12) if not isinstance(a, str) else a == b
        if not same:
            diff.append(f"{key} {a} (plan) vs {b} ({robot.name})")
    if diff:
        raise PackError(
            f"{source}: planned for {recorded.get('name')}, not {robot.name}: "
            + "; ".join(diff[:3])
            + ": a program for another robot"
        )


PLAN_MATCH_TOL_M = 1e-9
"""how far a program's bend target may be from its plan step's displacement (m): both are
written from the same floats, so only a program for another plan differs."""


def check_program_of_plan(
    program: dict[str, Any], plan: dict[str, Any], program_source: str, plan_source: str
) -> None:
    """Refuse a ``program.json`` that is not the program of the ``plan.json`` beside it:
    the plan's dynamic verification (which ``rtr run`` checks) speaks for that plan's
    motion only. Step by step, the program must unlock and lock the plan step's joints, end
    its drive at the step's displacements (to :data:`PLAN_MATCH_TOL_M`) at the step's
    ``bend_slowdown``, relax (pay out) exactly where the plan step does, and have as many
    steps."""
    steps = plan.get("steps")
    if not isinstance(steps, list):
        return
    by_step: dict[int, list[dict[str, Any]]] = {}
    for c in program["commands"]:
        by_step.setdefault(int(c.get("step", 0)), []).append(c)
    head = f"{program_source} is not the program of {plan_source}"
    moving = [k for k in by_step if k > 0]
    if sorted(moving) != list(range(1, len(steps) + 1)):
        raise PackError(
            f"{head}: the program has steps {sorted(moving)}, the plan {len(steps)}; re-run "
            "rtr plan, or move the program out of the plan folder to run it alone (--robot)"
        )
    for i, st in enumerate(steps, start=1):
        cmds = by_step[i]
        for action, key in (("unlock", "unlock"), ("lock", "lock")):
            mine = sorted(int(c["joint"]) for c in cmds if c.get("action") == action)
            theirs = sorted(int(j) for j in st.get(key) or [])
            if mine != theirs:
                raise PackError(
                    f"{head}: step {i} {action}s joints {mine} in the program, {theirs} in "
                    "the plan; re-run rtr plan"
                )
        relaxes = [c for c in cmds if c.get("action") == "relax"]
        rel = st.get("relax")
        if bool(relaxes) != bool(rel):
            raise PackError(
                f"{head}: step {i} relaxes tendons {'in the program' if relaxes else 'in the plan'}"
                f" only; re-run rtr plan"
            )
        if relaxes and isinstance(rel, dict) and isinstance(rel.get("displacement_m"), dict):
            got_r = relaxes[-1].get("to_displacement_m") or {}
            off_r = max(
                abs(float(got_r.get(t, 0.0)) - float(rel["displacement_m"].get(t, 0.0)))
                for t in TENDONS
            )
            if off_r > PLAN_MATCH_TOL_M:
                raise PackError(
                    f"{head}: step {i}'s relaxation ends {off_r * 1e3:.4g} mm from the plan's; "
                    "re-run rtr plan"
                )
        settles = [float(c.get("duration_s", 0.0)) for c in cmds if c.get("action") == "settle"]
        want_settle = float(st.get("settle_s") or 0.0)
        if not (math.isfinite(want_settle) and 0.0 <= want_settle <= MAX_SETTLE_S):
            raise PackError(
                f"{plan_source}: steps.{i - 1}.settle_s is {want_settle!r}; valid range "
                f"[0, {MAX_SETTLE_S:g}] s"
            )
        n_unlock = len(st.get("unlock") or [])
        if settles != ([want_settle] * n_unlock if want_settle > 0 else []):
            raise PackError(
                f"{head}: step {i} settles {settles} s in the program, {want_settle:g} s after "
                f"each of its {n_unlock} unlocks in the plan; re-run rtr plan"
            )
        bends = [c for c in cmds if c.get("action") == "bend"]
        want = st.get("displacement_m")
        if not bends or not isinstance(want, dict):
            continue
        got = bends[-1].get("to_displacement_m") or {}
        off = max(abs(float(got.get(t, 0.0)) - float(want.get(t, 0.0))) for t in TENDONS)
        slow = (float(bends[-1].get("bend_slowdown", 1.0)), float(st.get("bend_slowdown", 1.0)))
        if off > PLAN_MATCH_TOL_M or not np.isclose(*slow, rtol=1e-12):
            raise PackError(
                f"{head}: step {i}'s drive ends {off * 1e3:.4g} mm from the plan's "
                f"displacements (slowdown {slow[0]:g} against {slow[1]:g}); re-run rtr plan"
            )


def check_program(robot: Robot, program: dict[str, Any], source: str) -> None:
    """Refuse a program written for another robot (actuation, joints, pulleys)."""
    params = program.get("parameters")
    mine = robot.actuation.model_dump(mode="json")
    if params is not None and params != mine:
        diff = sorted(k for k in set(params) | set(mine) if params.get(k) != mine.get(k))
        raise PackError(
            f"{source}: written for another actuation pack (its parameters differ from "
            f"{robot.name}'s in {', '.join(diff)}): a program for another robot"
        )
    n, pulleys = robot.n_joints, 2 * robot.n_joints
    for c in program["commands"]:
        j = c.get("joint")
        if j is not None and not 1 <= int(j) <= n:
            raise PackError(
                f"{source}: command {c.get('index')} operates joint {j}; {robot.name} has "
                f"joints 1..{n}: a program for another robot"
            )
        for key in ("to_pulley", "pulley_position"):
            if key in c and not 1 <= int(c[key]) <= pulleys:
                raise PackError(
                    f"{source}: command {c.get('index')} {key} {c[key]}; {robot.name} has "
                    f"pulleys 1..{pulleys}: a program for another robot"
                )


def expand_program(robot: Robot, program: dict[str, Any]) -> list[PackOp]:
    """The job's operations (ids 1..M) for a program (see the module docstring)."""
    w, s = robot.actuation.winding, robot.actuation.switching
    ops: list[PackOp] = [PackOp(1, "HOME", {}, None, 0, "home the rail", 0.0)]

    def add(**kw: Any) -> None:
        ops.append(PackOp(len(ops) + 1, **kw))

    for c in program["commands"]:
        idx, step = int(c["index"]), int(c["step"])
        if c["motor"] == "rail":
            p = int(c["to_pulley"])
            add(
                verb="RAIL",
                fields={"p": p},
                command=idx,
                step=step,
                label=f"rail to {c.get('pulley', p)}",
                expected_s=float(c["duration_s"]),
            )
        elif c["motor"] == "winding":
            j, action, p = int(c["joint"]), str(c["action"]), int(c["pulley_position"])
            wind_m, slack_m = float(c["wind_m"]), float(c["slacken_m"])
            t_wind = s.engage_s + float(
                move_time(wind_m / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2)
            )
            t_wind += s.microswitch_s
            t_slack = (
                float(move_time(slack_m / w.pulley_radius, w.max_speed_rad_s, w.accel_rad_s2))
                + s.settle_s
            )
            add(
                verb="WIND",
                fields={
                    "p": p,
                    "limit_nm": round(LIMIT_FACTOR * wind_m * 1e9),
                    "timeout_ms": round((2.0 * t_wind + 1.0) * 1e3),
                },
                command=idx,
                step=step,
                label=f"{action} joint {j}",
                expected_s=t_wind,
                joint=j,
                action=action,
                needs_rail=p,
            )
            add(
                verb="SLACK",
                fields={"p": p, "dist_nm": round(slack_m * 1e9)},
                command=idx,
                step=step,
                label=f"{action} joint {j} (slacken)",
                expected_s=t_slack,
                joint=j,
                action=action,
                needs_rail=p,
            )
        elif c["motor"] == "bending" and c.get("action") == "settle":
            # a dwell: the targets are the pack's own motor positions, filled in by the
            # driver when it sends the operation (:func:`dwell_fields`)
            add(
                verb="BEND",
                fields={"dur_us": round(float(c["duration_s"]) * 1e6)},
                command=idx,
                step=step,
                label="settle",
                expected_s=float(c["duration_s"]),
                action="settle",
            )
        elif c["motor"] == "bending":
            tgt = c["to_displacement_m"]
            add(
                verb="BEND",
                fields={
                    **{f"{k}_nm": round(float(tgt[k]) * 1e9) for k in TENDONS},
                    "dur_us": round(float(c["duration_s"]) * 1e6),
                },
                command=idx,
                step=step,
                label="relax" if c.get("action") == "relax" else "bend",
                expected_s=float(c["duration_s"]),
            )
        else:
            raise PackError(f"program command {idx}: unknown motor {c['motor']!r}")
    return ops


def dwell_fields(o: PackOp, motor_m: Any) -> dict[str, Any]:
    """The fields of operation ``o``: a settle's BEND gets the four targets where the
    motors are (``motor_m`` (4,) m, as the pack reports them), which the pack executes as a
    dwell (it holds for ``dur_us``, nothing moves); any other operation its own."""
    if o.action != "settle":
        return o.fields
    return {
        **{f"{k}_nm": round(float(v) * 1e9) for k, v in zip(TENDONS, motor_m, strict=True)},
        **o.fields,
    }


def expected_locks(start: RobotState, ops: list[PackOp], upto: int) -> list[bool]:
    """Lock state (True = locked) after operations 1..upto (the WINDs' switch closures)."""
    locked = [bool(v) for v in start.locked]
    for o in ops[:upto]:
        if o.verb == "WIND" and o.joint is not None:
            locked[o.joint - 1] = o.action == "lock"
    return locked


def rail_before(robot: Robot, ops: list[PackOp], op: int) -> int:
    """Where the carriage is (1-based) once operations 1..op-1 are done."""
    pos = robot.actuation.rail.home_pulley
    for o in ops[: op - 1]:
        if o.verb == "RAIL":
            pos = int(o.fields["p"])
    return pos
