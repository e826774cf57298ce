"""The base of every validated file model (robot, actuation pack, scenario)."""

from __future__ import annotations

from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict

from rtrkit.model.errors import RobotFileError


class FrozenSpec(BaseModel):
    """Frozen, strict, no unknown keys: a misspelt key, a quoted number (``d1: "0.005"``)
    or a boolean where a number belongs (``limit_deg: true``) is an error, not a guess."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def safe_load_yaml(text: str, *, source: str, error: type[RobotFileError] = RobotFileError) -> Any:
    """``yaml.safe_load`` with a one-line error naming the source, line and column."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise error(f"malformed YAML{where}: {problem}", source=source) from None
