"""Executing a plan on a pack: the journal, safe stop and resume.

:func:`execute` runs the job's operations (:mod:`rtrkit.pack.operations`) from the first
unconfirmed one, one at a time: send, await ``DONE``, journal the confirmation with the
pack's state in one transaction. Any fault, lost link or interrupt ends in a **safe
stop**: ``ESTOP`` (rail and winding motors stop, bending motors hold position), no further
command, and a :class:`RunResult` saying which joints are locked, free and uncertain,
which one was being operated, and what to do.

Resume (``resume=True``) never trusts the journal alone: it asks the pack (HELLO, STATUS),
waits for an operation still running, takes the pack's ``op_done`` as the truth (journal
rows it lacks are added as ``confirmed_by = status``; a journal ahead of the pack is
refused), clears a fault, re-homes the rail only if the pack lost it, brings the carriage
back to where the next operation needs it, checks the lock states against the plan and the
bending motors against the journal's last recorded positions (unless the next operation is
a bend, which sets them absolutely) before continuing with operation ``op_done + 1``. A
joint whose state is uncertain (``?``) is accepted only when the next operation is the
winding that settles it.
"""

from __future__ import annotations

import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtrkit.model.errors import LinkLostError, PackError, PackFault, RtrError
from rtrkit.pack.driver import Pack, PackInfo, PackStatus
from rtrkit.pack.faults import VERB_MOTOR
from rtrkit.pack.journal import Journal
from rtrkit.pack.operations import (  # noqa: F401  (re-exported: the run's vocabulary)
    LIMIT_FACTOR,
    POSITION_TOL_M,
    TENDONS,
    PackOp,
    RunInput,
    check_program,
    dwell_fields,
    expand_program,
    expected_locks,
    load_run_input,
    rail_before,
)


@dataclass
class RunResult:
    """What a run did. ``completed`` True when every operation is confirmed; otherwise
    ``fault`` says why it stopped (code, message, operation, label, joint, advice)."""

    completed: bool
    steps_done: int
    steps_total: int
    ops_done: int
    ops_total: int
    locked: list[int]
    free: list[int]
    uncertain: list[int]
    motor_positions: dict[str, float]
    fault: dict[str, Any] | None
    journal: str
    pack_time_s: float
    wall_time_s: float
    retransmissions: int
    bad_frames: int
    notes: list[str] = field(default_factory=list)
    overhead_s: list[float] = field(default_factory=list, repr=False)
    #: the complete command that resumes this run (set by ``rtr run``; "" = not known)
    resume_command: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "completed": self.completed,
            "steps_done": self.steps_done,
            "steps_total": self.steps_total,
            "ops_done": self.ops_done,
            "ops_total": self.ops_total,
            "locked": self.locked,
            "free": self.free,
            "uncertain": self.uncertain,
            "motor_positions": self.motor_positions,
            "fault": self.fault,
            "journal": self.journal,
            "pack_time_s": self.pack_time_s,
            "wall_time_s": self.wall_time_s,
            "retransmissions": self.retransmissions,
            "bad_frames": self.bad_frames,
            "notes": self.notes,
            **({"resume_command": self.resume_command} if self.resume_command else {}),
        }


Progress = Callable[[PackOp, float], None]  # (operation starting, pack seconds left)

ADVICE = {
    "NOSWITCH": "check joint {joint}'s trigger tendon and the microswitch of its pulley {p}",
    "TIMEOUT": "check the winding motor and joint {joint}'s trigger tendon",
    "STALL": "check the {motor} motor for a jam or a torn belt/tendon; the pack re-homes "
    "what it lost",
    "ESTOP": "the run was stopped on request",
    "POWER": "the pack restarted (power loss or reset); check its supply",
    "NOSESSION": "the pack restarted (power loss or reset); check its supply",
    "LINK": "check the cable and the pack's power; the pack finishes the operation it was "
    "doing and holds",
    "INTERRUPT": "nothing to repair (the run was interrupted by Ctrl-C); resume when ready",
}


def execute(
    pack: Pack,
    inp: RunInput,
    journal: Journal,
    *,
    resume: bool = False,
    on_progress: Progress | None = None,
    port_label: str = "",
) -> RunResult:
    """Run (or resume) ``inp``'s program on ``pack``, journaling into ``journal``."""
    rb = inp.robot
    ops = expand_program(rb, inp.program)
    steps_total = max((o.step for o in ops), default=0)
    t_wall0 = time.monotonic()
    pack_time = 0.0
    overhead: list[float] = []
    notes: list[str] = []
    pack.set_frame_hook(journal.frame)
    current: PackOp | None = None

    def counters() -> dict[str, int]:
        return {
            "retransmissions": pack.retransmissions,
            "bad_frames": pack.bad_frames,
            "frames": pack.frames_tx + pack.frames_rx,
        }

    # ---- handshake and reconciliation (bad input raises before anything moves) -------------
    info = pack.hello(rb)
    meta = journal.meta()
    if resume:
        job = _resume_job(pack, inp, journal, info, meta, port_label)
    else:
        job = _new_job(pack, inp, journal, ops, steps_total, port_label)

    try:
        done, _ = pack.open_job(job)
        if resume:
            next_op = _reconcile(pack, inp, ops, journal, notes)
        else:
            next_op = done + 1
        for o in ops[next_op - 1 :]:
            current = o
            if on_progress is not None:
                on_progress(o, sum(x.expected_s for x in ops[o.op - 1 :]))
            t0 = time.monotonic()
            # a settle holds the motors where the pack has them (a dwell)
            fields = dwell_fields(o, pack.status().motor_m) if o.action == "settle" else o.fields
            res = pack.run(o.verb, o.op, **fields)
            wall = time.monotonic() - t0
            pack_time += res.pack_time_s
            state = _state_after(pack, o.op, res.fields)
            journal.confirm(
                o.op,
                o.verb,
                command=o.command,
                step=o.step,
                label=o.label,
                by=res.learnt_by,
                pack_time_s=res.pack_time_s,
                wall_time_s=wall,
                state=state,
                counters=counters(),
            )
            if res.learnt_by == "event":
                # the driver's own time: frames, acknowledgement, status, journal commit
                overhead.append(time.monotonic() - t0 - res.pack_time_s / pack.speed)
        current = None
        st = pack.status()
        journal.end_session("completed", None, counters())
        return _result(
            True, st, ops, len(ops), None, journal, pack_time, t_wall0, pack, notes, overhead
        )
    except (PackFault, LinkLostError, KeyboardInterrupt, PackError) as exc:
        if (
            isinstance(exc, PackError)
            and not isinstance(exc, (PackFault, LinkLostError))
            and current is None
        ):
            journal.end_session("refused", {"message": str(exc)}, counters())
            raise
        return _safe_stop(
            exc, pack, inp, ops, journal, current, pack_time, t_wall0, notes, overhead, counters
        )


def _resume_job(
    pack: Pack,
    inp: RunInput,
    journal: Journal,
    info: PackInfo,
    meta: dict[str, str],
    port_label: str,
) -> str:
    """Check that ``journal`` (its ``meta``) and the pack (its HELLO ``info``) both belong
    to ``inp``'s job, open a resume session; returns the job id."""
    if not meta:
        raise PackError(f"--resume: journal {journal.path} is empty; run without --resume")
    mine = journal.latest_job(inp.program_hash)
    if mine is None:
        raise PackError(
            f"--resume: journal {journal.path} holds no job of this program (hash "
            f"{inp.program_hash}); its latest job is {meta.get('job')} of "
            f"{meta.get('program')} (hash {meta.get('program_hash')})"
        )
    journal.use_job(mine)
    job = mine
    if info.job != job:
        raise PackError(
            f"--resume: the pack's last job is {info.job or 'none'}, not this journal's "
            f"{job}: it has run something else since (or lost its memory); its record of "
            "this job is gone. Check the robot by hand and start a new run"
        )
    journal.start_session("resume", port_label or pack.port)
    return job


def _new_job(
    pack: Pack,
    inp: RunInput,
    journal: Journal,
    ops: list[PackOp],
    steps_total: int,
    port_label: str,
) -> str:
    """Check that the pack is at the plan's start (bending motors, locks, no fault), add a
    new job to ``journal`` (its earlier jobs stay) and open its first session; returns the
    job id."""
    rb = inp.robot
    job = f"{inp.program_hash[:8]}{secrets.token_hex(2)}"
    while journal.meta(job):  # a job id is unique within its journal
        job = f"{inp.program_hash[:8]}{secrets.token_hex(2)}"
    st0 = pack.status()
    want = _start_displacements(inp)
    got = np.asarray(st0.motor_m)
    if np.max(np.abs(got - want)) > POSITION_TOL_M:
        raise PackError(
            "the pack's bending motors are at "
            + ", ".join(f"{k}={v * 1e3:+.4f}mm" for k, v in zip(TENDONS, got, strict=True))
            + " but the plan starts from "
            + ", ".join(f"{k}={v * 1e3:+.4f}mm" for k, v in zip(TENDONS, want, strict=True))
            + ": the robot is not in the plan's start posture"
        )
    start_locks = "".join("L" if v else "F" for v in inp.start.locked)
    if st0.locks != start_locks:
        raise PackError(
            f"the pack reports lock states {st0.locks}; the plan starts from {start_locks}"
        )
    if st0.state in ("fault", "estop"):
        raise PackError(
            f"the pack is in {st0.state} ({st0.fault}); clear it (rtr pack status) first"
        )
    journal.new_job(  # beside the journal's earlier jobs: a journal never forgets
        {
            "job": job,
            "program": str(inp.program_path),
            "program_hash": inp.program_hash,
            "robot": rb.name,
            "ops_total": len(ops),
            "steps_total": steps_total,
            "created": time.time(),
        }
    )
    journal.start_session("new", port_label or pack.port)
    return job


def _state_after(pack: Pack, op: int, done: dict[str, str]) -> dict[str, Any]:
    """The pack state after operation ``op``, for the journal: from its DONE event (which
    carries rail, locks and motor positions), or from STATUS when the event was missed."""
    if "locks" in done and "rail" in done:
        rail = int(done["rail"])
        return {
            "source": "DONE",
            "op_done": op,
            "rail": rail if rail > 0 else None,
            "locks": done["locks"],
            "motor_positions_m": {k: int(done[f"{k}_nm"]) * 1e-9 for k in TENDONS},
        }
    return {"source": "STATUS", **pack.status().to_dict()}


def _confirm_by_status(journal: Journal, o: PackOp, state: dict[str, Any] | None) -> None:
    """Journal operation ``o`` as done on the pack's STATUS record (its DONE event was not
    seen: no pack or wall time), with the pack ``state`` when given."""
    journal.confirm(
        o.op,
        o.verb,
        command=o.command,
        step=o.step,
        label=o.label,
        by="status",
        pack_time_s=None,
        wall_time_s=None,
        state=state,
    )


def _start_displacements(inp: RunInput) -> Any:
    from rtrkit.model.tendons import displacements

    return np.asarray(displacements(inp.robot, inp.start.theta_rad), dtype=float)


def _reconcile(
    pack: Pack, inp: RunInput, ops: list[PackOp], journal: Journal, notes: list[str]
) -> int:
    """Bring journal and pack into agreement; returns the next operation id to send."""
    st = pack.status()
    deadline = time.monotonic() + 30.0
    while st.state == "busy":  # an operation the killed driver started is still running
        if time.monotonic() > deadline:
            raise PackError(f"the pack has been busy with operation {st.op_run} for 30 s")
        time.sleep(0.02)
        st = pack.status()
    confirmed = journal.confirmed()
    jmax = max(confirmed, default=0)
    if jmax > st.op_done:
        raise PackError(
            f"--resume: the journal confirms operations up to {jmax} but the pack's record "
            f"ends at {st.op_done}: the pack lost its memory; check the robot by hand"
        )
    for k in range(1, st.op_done + 1):
        if k not in confirmed:
            o = ops[k - 1]
            _confirm_by_status(journal, o, st.to_dict() if k == st.op_done else None)
            notes.append(
                f"operation {k} ({o.label}) completed before the restart; the pack says so"
            )
    nxt_op = ops[st.op_done] if st.op_done < len(ops) else None
    last = confirmed.get(st.op_done) or {}
    was = (last.get("state") or {}).get("motor_positions_m")
    if was and nxt_op is not None and nxt_op.verb != "BEND":
        now = dict(zip(TENDONS, st.motor_m, strict=True))
        moved = {k: (was[k], now[k]) for k in TENDONS if abs(was[k] - now[k]) > POSITION_TOL_M}
        if moved:
            raise PackError(
                f"--resume: the bending motors moved since operation {st.op_done} ("
                + ", ".join(
                    f"{k} {a * 1e3:+.4f} -> {b * 1e3:+.4f} mm" for k, (a, b) in moved.items()
                )
                + "), outside this job: bring them back (rtr pack bend ... --absolute) or "
                "check the robot by hand"
            )
    if st.state in ("fault", "estop"):
        notes.append(f"cleared the pack's {st.state} ({st.fault} in operation {st.fault_op})")
        pack.clear()
        st = pack.status()
    nxt = st.op_done + 1
    if nxt > len(ops):
        return nxt
    o = ops[nxt - 1]
    want = expected_locks(inp.start, ops, nxt - 1)
    for j, c in enumerate(st.locks, start=1):
        if c == "?":
            if not (o.verb == "WIND" and o.joint == j):
                raise PackError(
                    f"--resume: joint {j}'s lock state is uncertain and the next operation "
                    f"({o.label}) does not settle it; check joint {j} by hand"
                )
            notes.append(f"joint {j} uncertain: operation {nxt} ({o.label}) winds it to its switch")
            continue
        if o.verb == "WIND" and o.joint == j and (c == "L") == (o.action == "lock"):
            # the power went after its switch closed and before its DONE: the joint is in
            # the state the operation makes, which sending it again keeps (a winding stops
            # at its switch); the firmware's record keeps a switch closure
            notes.append(
                f"joint {j} already {'locked' if c == 'L' else 'free'}: operation {nxt} "
                f"({o.label}) was cut after its switch closed; it runs again"
            )
            continue
        if (c == "L") != want[j - 1]:
            raise PackError(
                f"--resume: the pack says joint {j} is {'locked' if c == 'L' else 'free'} but the "
                f"plan has it {'locked' if want[j - 1] else 'free'} before operation {nxt}"
            )
    if st.rail is None and nxt > 1:
        notes.append("the pack lost the rail position: re-homing the rail")
        pack.home(op=0)
        st = pack.status()
    need = rail_before(inp.robot, ops, nxt) if nxt > 1 else None
    if need is not None and o.needs_rail is not None and st.rail != need:
        notes.append(f"carriage back to pulley {need} for operation {nxt}")
        pack.rail(need, op=0)
    return nxt


def _result(
    completed: bool,
    st: PackStatus | None,
    ops: list[PackOp],
    ops_done: int,
    fault: dict[str, Any] | None,
    journal: Journal,
    pack_time: float,
    t_wall0: float,
    pack: Pack,
    notes: list[str],
    overhead: list[float],
) -> RunResult:
    steps_total = max((o.step for o in ops), default=0)
    if completed:
        steps_done = steps_total
    else:
        nxt = ops[ops_done] if ops_done < len(ops) else None
        steps_done = (nxt.step - 1) if nxt is not None else steps_total
    return RunResult(
        completed=completed,
        steps_done=max(0, steps_done),
        steps_total=steps_total,
        ops_done=ops_done,
        ops_total=len(ops),
        locked=st.locked_joints if st else [],
        free=st.free_joints if st else [],
        uncertain=st.uncertain_joints if st else [],
        motor_positions=dict(zip(TENDONS, st.motor_m, strict=True)) if st else {},
        fault=fault,
        journal=str(journal.path),
        pack_time_s=pack_time,
        wall_time_s=time.monotonic() - t_wall0,
        retransmissions=pack.retransmissions,
        bad_frames=pack.bad_frames,
        notes=notes,
        overhead_s=overhead,
    )


def _safe_stop(
    exc: BaseException,
    pack: Pack,
    inp: RunInput,
    ops: list[PackOp],
    journal: Journal,
    current: PackOp | None,
    pack_time: float,
    t_wall0: float,
    notes: list[str],
    overhead: list[float],
    counters: Callable[[], dict[str, int]],
) -> RunResult:
    if isinstance(exc, KeyboardInterrupt):
        code, message = "INTERRUPT", "interrupted (Ctrl-C)"
    elif isinstance(exc, LinkLostError):
        code, message = "LINK", str(exc)
    elif isinstance(exc, PackFault):
        code, message = exc.code, str(exc)
    else:
        code, message = "REFUSED", str(exc)
    st: PackStatus | None = None
    stopped = False
    if code != "LINK":
        try:
            if code not in ("POWER", "NOSESSION"):
                pack.estop()
                stopped = True
            else:
                pack.hello(inp.robot)
            st = pack.status()
        except RtrError as exc2:
            notes.append(f"after the fault the pack did not answer: {exc2}")
    done = st.op_done if st is not None else max(journal.confirmed(), default=0)
    fields = exc.fields if isinstance(exc, PackFault) else {}
    joint = current.joint if current is not None else None
    # the motor: the pack's FAULT names it; learnt by POLL (the event lost or overtaken),
    # it is the operation's own (a stall strikes the motor the operation runs)
    motor = fields.get("motor") or (VERB_MOTOR.get(current.verb) if current else None)
    advice = ADVICE.get(code, "see the message").format(
        joint=joint or "?",
        p=fields.get("p", current.fields.get("p", "?") if current else "?"),
        motor=motor or "rail, winding and bending",
    )
    if code == "STALL" and motor and f"{motor} motor" not in message:
        message = f"{message} (the {motor} motor)"
    fault = {
        "code": code,
        "message": message,
        "op": current.op if current else None,
        "operation": current.label if current else None,
        "step": current.step if current else None,
        "joint": joint,
        "estop_sent": stopped,
        "advice": advice,
    }
    if st is not None and done >= (current.op if current else 0) and current is not None:
        _confirm_by_status(journal, current, st.to_dict())
    journal.end_session("safe-stop", {**fault, "pack": st.to_dict() if st else None}, counters())
    return _result(False, st, ops, done, fault, journal, pack_time, t_wall0, pack, notes, overhead)


def safe_stop_message(res: RunResult, plan_arg: str) -> str:
    """What a person reads after a safe stop. Its ``next:`` line ends with the complete
    command that resumes the run (``res.resume_command``, as ``rtr run`` sets it; without
    it, ``rtr run PLAN --resume``)."""
    f = res.fault or {}
    lines = [f"SAFE STOP: {f.get('message')}"]
    if f.get("operation"):
        lines.append(
            f"  was doing: operation {f.get('op')} of {res.ops_total}, step {f.get('step')} "
            f"of {res.steps_total}: {f.get('operation')}"
            + (f" (joint {f['joint']} was being operated)" if f.get("joint") else "")
        )
    if f.get("code") == "LINK":
        lines.append("  the pack cannot be reached: its state is unknown to the driver")
    else:
        lines.append(
            "  bending motors hold their positions"
            + ("; rail and winding stopped (ESTOP)" if f.get("estop_sent") else "")
            + "; no joint was unlocked by the stop"
        )
        lines.append(f"  locked joints: {_joints(res.locked)}")
        lines.append(f"  free joints (held by the tendons): {_joints(res.free)}")
        if res.uncertain:
            lines.append(f"  uncertain (winding interrupted): {_joints(res.uncertain)}")
    again = res.resume_command or f"rtr run {plan_arg} --resume"
    lines.append(f"  next: {f.get('advice')}; then `{again}`")
    lines.append(f"  journal: {res.journal}")
    return "\n".join(lines)


def _joints(js: list[int]) -> str:
    return ", ".join(map(str, js)) if js else "none"
