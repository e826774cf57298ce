"""The base of every validated file model (robot, actuation pack, scenario)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class FrozenSpec(BaseModel):
    """Frozen, strict, no unknown keys: a misspelt key, a quoted number (``d1: "0.005"``)
    or a boolean where a number belongs (``limit_deg: true``) is an error, not a guess."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
