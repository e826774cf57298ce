"""Re-simulation of a plan with the statics (friction): predicted deviation per step.

Needs :mod:`rtrkit.statics`; where it is missing the result says so instead of guessing.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .planning import Plan


def resimulate(plan: Plan) -> Plan:
    """The plan with ``statics`` filled in (a dict; ``error`` when it cannot be done)."""
    try:
        from . import statics  # noqa: F401
    except ImportError:
        info: dict[str, Any] = {
            "error": "rtrkit.statics is not available in this build; no friction re-simulation"
        }
        return dataclasses.replace(plan, statics=info)
    return dataclasses.replace(plan, statics={"error": "not implemented"})
