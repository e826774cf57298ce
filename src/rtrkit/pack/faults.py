"""Fault injection for the simulated pack: ``--fault KIND[:key=value]...`` specifications.

Kinds (what :class:`rtrkit.pack.sim.PackSimulator` does with them), and how often each
fires once armed:

* ``no-switch`` — a pulley's microswitch never closes: the first winding that matches
  (``joint=N``: a lock or unlock of joint N; otherwise any) runs to its travel limit and
  the pack reports ``FAULT NOSWITCH``; that pulley's switch stays dead, so **every** later
  winding on it fails the same way (for the life of the simulator);
* ``stall`` — a motor (``motor=rail|winding|bending``, default the operation's own) stalls
  half-way through the first matching operation: ``FAULT STALL``, **once**;
* ``corrupt`` / ``drop`` — bytes of the line, both ways, corrupted (one bit flipped) or
  lost at random, with probability ``rate=P`` or ``1/every`` per byte, seeded by
  ``seed=S`` (random rather than periodic, so that a fixed retransmission cycle cannot fall
  in step with the fault): **every** byte from arming on is at risk;
* ``silent`` — the link goes dead both ways half-way through the first matching operation,
  **once** and for good (the simulator never speaks again);
* ``reset`` — power loss half-way through the first matching operation; the pack reboots,
  is deaf for ``BOOT_S`` and reports ``RESET``, **once**;
* ``kill`` — a real power cut of the simulated pack's process: half-way through the first
  matching operation it sends itself SIGKILL (nothing more is written; its state file is
  what it last saved). For power-loss tests that must cut an operation on a loaded machine,
  where a kill sent from outside may land after the operation ended. The Python pack's only
  (the firmware harness's power cut is ``reset``).

``op=K`` restricts a fault to the job's operation K (its number in the program's expanded
operations, as the operation log and the journal count them; never a bench operation):
a resumed run's ``after=`` count includes the bench operations it starts with, ``op=``
does not.

``after=K`` arms a fault once the simulated pack has completed K operations since it
started — every operation it completed, the job's and the bench ones (``op=0``: the
re-homing or carriage move of a resume) — so on a new run ``after=K`` strikes operation
K + 1 of the job at the earliest. ``joint=N`` restricts a fault to the operations on joint
N: its windings and slackenings (WIND, SLACK: the winding motor); a rail move or a bend
belongs to no joint. The count and the one-shot memory belong to the simulator process:
a new ``rtr pack serve`` or ``rtr run --sim`` starts them again (faults are not part of
the simulated pack's saved state). ``corrupt`` and ``drop`` strike the line, not a
joint: they take no ``joint=``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from rtrkit.model.errors import PackError

FAULT_KINDS = ("no-switch", "stall", "corrupt", "drop", "silent", "reset", "kill")
#: the kinds that strike half-way through their operation, once
#: (:func:`rtrkit.pack.sim_ops.strike_midway`)
MIDWAY_KINDS = ("stall", "reset", "silent", "kill")
_FAULT_KEYS = {"joint", "after", "every", "rate", "seed", "motor", "op"}


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault: ``kind`` (one of FAULT_KINDS), ``joint`` (1-based, or None for
    any), ``after`` (operations completed before it arms), ``every``/``rate``/``seed`` (byte
    faults), ``motor`` (stall: rail, winding or bending; None = the operation's own),
    ``op`` (the job's operation it strikes, 1-based; None = any)."""

    kind: str
    joint: int | None = None
    after: int = 0
    every: int | None = None
    rate: float | None = None
    seed: int = 0
    motor: str | None = None
    op: int | None = None
    text: str = field(default="", compare=False)  # as given on the command line

    @classmethod
    def parse(cls, text: str) -> FaultSpec:
        """``no-switch:joint=3:after=2``, ``corrupt:rate=0.01:seed=4``, ``reset:after=5``."""
        kind, *parts = text.strip().split(":")
        if kind not in FAULT_KINDS:
            raise PackError(
                f"--fault {text!r}: unknown kind {kind!r}; valid: {', '.join(FAULT_KINDS)}"
            )
        kw: dict[str, Any] = {}
        for part in parts:
            key, eq, value = part.partition("=")
            if not eq or key not in _FAULT_KEYS:
                raise PackError(
                    f"--fault {text!r}: {part!r} is not key=value with key one of "
                    f"{', '.join(sorted(_FAULT_KEYS))}"
                )
            try:
                if key == "rate":
                    kw[key] = float(value)
                    if not 0.0 < kw[key] < 1.0:
                        raise ValueError
                elif key == "motor":
                    if value not in ("rail", "winding", "bending"):
                        raise ValueError
                    kw[key] = value
                else:
                    kw[key] = int(value)
                    if kw[key] < (1 if key in ("joint", "every", "op") else 0):
                        raise ValueError
            except ValueError:
                raise PackError(
                    f"--fault {text!r}: {key}={value!r} out of range (joint, every, op >= 1; "
                    "after, seed >= 0; 0 < rate < 1; motor rail|winding|bending)"
                ) from None
        if kind in ("corrupt", "drop") and "joint" in kw:
            raise PackError(
                f"--fault {text!r}: {kind} strikes the line's bytes, not a joint; drop joint="
            )
        if kind in ("corrupt", "drop") and "op" in kw:
            raise PackError(
                f"--fault {text!r}: {kind} strikes the line's bytes, not an operation; drop op="
            )
        if kind in ("corrupt", "drop") and "every" not in kw and "rate" not in kw:
            kw["every"] = 200
        return cls(kind, **kw, text=text.strip())


#: the motor each operation verb runs (a stall's ``motor=``)
VERB_MOTOR = {
    "HOME": "rail",
    "RAIL": "rail",
    "WIND": "winding",
    "SLACK": "winding",
    "BEND": "bending",
}


def never_fires(spec: FaultSpec, ops: Sequence[Any], *, count_after: bool = True) -> str:
    """Why ``spec`` can never fire on a job of operations ``ops`` (objects with ``op``,
    ``verb`` and ``joint``, 1-based; :class:`rtrkit.pack.operations.PackOp`), or "" when it can.
    ``count_after``: a new run, where operation i (0-based) starts after i completed ones
    (a resume's count starts again and includes its bench operations: not checked)."""

    def matches(o: Any) -> bool:
        if spec.op is not None and o.op != spec.op:
            return False
        if spec.joint is not None and not (o.verb in ("WIND", "SLACK") and o.joint == spec.joint):
            return False
        if spec.kind == "no-switch":
            return bool(o.verb == "WIND")
        if spec.kind == "stall" and spec.motor is not None:
            return VERB_MOTOR.get(o.verb) == spec.motor
        return True

    if spec.op is not None and spec.op > len(ops):
        return f"op={spec.op}: the plan has {len(ops)} operations"
    candidates = [i for i, o in enumerate(ops) if matches(o)]
    if not candidates:
        if spec.joint is not None:
            operated = sorted({o.joint for o in ops if o.verb == "WIND" and o.joint})
            joints = ", ".join(map(str, operated)) or "none"
            if any(o.verb == "WIND" and o.joint == spec.joint for o in ops):
                return (
                    f"joint {spec.joint}'s operations run the winding motor, not the "
                    f"{spec.motor} motor"
                )
            return f"the plan never operates joint {spec.joint} (it locks/unlocks joints {joints})"
        what = {"no-switch": "winds no joint", "stall": f"never runs the {spec.motor} motor"}
        return f"the plan {what.get(spec.kind, 'has no operation')}"
    if count_after and spec.after >= max(candidates) + 1 and spec.kind not in ("corrupt", "drop"):
        return (
            f"after={spec.after} arms it once {spec.after} operations have completed, but the "
            f"last operation it could strike is operation {max(candidates) + 1} of {len(ops)}"
        )
    if count_after and spec.after >= len(ops):
        return f"after={spec.after}: the plan has {len(ops)} operations"
    return ""
