"""Whether a plan may run on the pack: its dynamic check (the MuJoCo replay) passed.

``rtr plan`` / ``rtr demo`` certify a plan quasi-statically and, with the ``sim`` extra,
check it in motion (:func:`rtrkit.sim.certified.plan_certified`): the record is
``plan.json`` → ``dynamic_certification``. :func:`dynamic_verification` reads that record
and says whether the plan is *verified* — the record exists and says
``dynamically_certified: true`` — and, when it is not, why, in one line that names the step
and its dynamic clearance (with the damping it was replayed at) or says that the check was
not run. ``rtr run`` refuses an unverified plan unless ``--accept-unverified``; the journal
records which it was (:meth:`rtrkit.pack.journal.Journal.start_session`,
``sessions.verification``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["DynamicVerification", "dynamic_verification"]


@dataclass(frozen=True)
class DynamicVerification:
    """The verdict on one plan: ``verified`` (the dynamic check ran and passed), ``status``
    (``"certified"``, ``"failed"``, ``"not run"`` or ``"no plan.json"``), ``reason`` (one
    line, for people; empty when verified), ``unsafe_steps`` (1-based, with their least
    dynamic clearance in m), the ``margin_m`` of the check and its ``least_clearance_m``."""

    verified: bool
    status: str
    reason: str
    unsafe_steps: tuple[tuple[int, float], ...] = ()
    margin_m: float | None = None
    least_clearance_m: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "verified": self.verified,
            "status": self.status,
            "reason": self.reason,
            "unsafe_steps": [{"step": s, "min_clearance_m": c} for s, c in self.unsafe_steps],
            "margin_m": self.margin_m,
            "least_clearance_m": self.least_clearance_m,
        }


def _where(step: dict[str, Any]) -> str:
    """' at damping ×0.1' when the record names the replay that gave the least clearance."""
    f = step.get("worst_damping_factor")
    return f" at joint damping ×{f:g}" if isinstance(f, int | float) else ""


def dynamic_verification(plan: dict[str, Any] | None) -> DynamicVerification:
    """The verdict on ``plan`` (a parsed ``plan.json``; None: a program.json without its
    plan). See the module docstring."""
    if plan is None:
        return DynamicVerification(
            False,
            "no plan.json",
            "a program.json without its plan.json: whether the plan was checked in motion is "
            "unknown",
        )
    rec = plan.get("dynamic_certification")
    if not isinstance(rec, dict):
        return DynamicVerification(
            False,
            "not run",
            "its dynamic check was not run (planned with --no-replay, or without the sim "
            "extra): it is certified quasi-statically only",
        )
    margin = rec.get("margin_m")
    steps = [s for s in rec.get("steps") or [] if isinstance(s, dict)]
    least = rec.get("least_clearance_m")
    if rec.get("dynamically_certified") is True:
        return DynamicVerification(True, "certified", "", (), margin, least)
    unsafe = [s for s in steps if s.get("unsafe")]
    if not unsafe:
        return DynamicVerification(
            False,
            "failed",
            f"its dynamic check did not pass: {rec.get('reason') or 'no replay of its steps'}",
            (),
            margin,
            least,
        )
    margin_txt = f" (margin {margin * 1e3:.2f} mm)" if isinstance(margin, int | float) else ""
    parts = [
        f"step {s['step']}: dynamic clearance {s['min_clearance_m'] * 1e3:.2f} mm{_where(s)}"
        for s in unsafe
    ]
    return DynamicVerification(
        False,
        "failed",
        "its dynamic check failed: " + "; ".join(parts) + margin_txt,
        tuple((int(s["step"]), float(s["min_clearance_m"])) for s in unsafe),
        margin,
        least,
    )
