"""Fault injection for the simulated pack: ``--fault KIND[:key=value]...`` specifications.

Kinds (what :class:`rtrkit.pack.sim.PackSimulator` does with them):

* ``no-switch`` — a pulley's microswitch never closes: the winding runs to its travel limit
  and the pack reports ``FAULT NOSWITCH`` (permanent for that pulley);
* ``stall`` — a motor (``motor=rail|winding|bending``, default the operation's own) stalls
  half-way through an operation: ``FAULT STALL`` (once);
* ``corrupt`` / ``drop`` — bytes of the line, both ways, corrupted (one bit flipped) or
  lost at random, with probability ``rate=P`` or ``1/every`` per byte, seeded by
  ``seed=S`` (random rather than periodic, so that a fixed retransmission cycle cannot fall
  in step with the fault);
* ``silent`` — the link goes dead both ways half-way through an operation (permanent);
* ``reset`` — power loss half-way through an operation; the pack reboots, is deaf for
  ``BOOT_S`` and reports ``RESET`` (once).

``after=K`` arms a fault once K operations have completed; ``joint=N`` restricts it to
operations on joint N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rtrkit.model.errors import PackError

FAULT_KINDS = ("no-switch", "stall", "corrupt", "drop", "silent", "reset")
_FAULT_KEYS = {"joint", "after", "every", "rate", "seed", "motor"}


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault: ``kind`` (one of FAULT_KINDS), ``joint`` (1-based, or None for
    any), ``after`` (operations completed before it arms), ``every``/``rate``/``seed`` (byte
    faults), ``motor`` (stall: rail, winding or bending; None = the operation's own)."""

    kind: str
    joint: int | None = None
    after: int = 0
    every: int | None = None
    rate: float | None = None
    seed: int = 0
    motor: str | None = None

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
                    if kw[key] < (1 if key in ("joint", "every") else 0):
                        raise ValueError
            except ValueError:
                raise PackError(
                    f"--fault {text!r}: {key}={value!r} out of range (joint, every >= 1; "
                    "after, seed >= 0; 0 < rate < 1; motor rail|winding|bending)"
                ) from None
        if kind in ("corrupt", "drop") and "every" not in kw and "rate" not in kw:
            kw["every"] = 200
        return cls(kind, **kw)
