"""Planner settings for the tests: count budgets only, and a wall-clock limit that never binds.

The planner's work is bounded by counts (``max_expansions``, ``improve_expansions``, the
sampled goal set); ``planner.time_limit_s`` is only a safety net that stops it early (the
result then says ``stopped_by: "time_limit"``). The built-ins' default of 20 s is well above
their planning times (< 5 s) but not a guarantee on a loaded machine, so every planner test
plans with :data:`GENEROUS_TIME_LIMIT_S` (the schema's maximum): no test's pass or fail may
depend on how fast the machine is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from rtrkit.planning.scenario import SCENARIOS, Scenario

GENEROUS_TIME_LIMIT_S = 3600.0
"""s, ``planner.time_limit_s`` of every planner test (the schema's maximum)."""


def scenario_data(name_or_data: str | dict[str, Any], **planner: Any) -> dict[str, Any]:
    """A built-in's scenario (by name) or a scenario dict, with the generous time limit and
    the ``planner`` settings given (they win over the file's)."""
    data = (
        yaml.safe_load(SCENARIOS[name_or_data])
        if isinstance(name_or_data, str)
        else dict(name_or_data)
    )
    data["planner"] = {
        **(data.get("planner") or {}),
        "time_limit_s": GENEROUS_TIME_LIMIT_S,
        **planner,
    }
    return data


def scenario(name_or_data: str | dict[str, Any], **planner: Any) -> Scenario:
    """:func:`scenario_data` as a :class:`Scenario`."""
    return Scenario.from_dict(scenario_data(name_or_data, **planner))


def scenario_file(name_or_data: str | dict[str, Any] | Path, folder: Path, **planner: Any) -> Path:
    """:func:`scenario_data` written to ``folder`` as YAML (for ``rtr plan FILE``); a path is
    read as a scenario file first (its relative paths must not matter)."""
    if isinstance(name_or_data, Path):
        name_or_data = yaml.safe_load(name_or_data.read_text(encoding="utf-8"))
    data = scenario_data(name_or_data, **planner)
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{data['name']}.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return out
