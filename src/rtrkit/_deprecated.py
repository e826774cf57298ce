"""Old module paths (before the layout by layer, 0.1.0) kept for one release.

Each old flat module (``rtrkit.robot``, ``rtrkit.dexterity``, ...) is a three-line file that
calls :func:`moved`: it warns once with a :class:`DeprecationWarning` naming the new path and
then *is* the new module (``sys.modules`` points at it), so that attributes, private names
and monkeypatching behave exactly as on the new path. Remove these files in 0.2.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from typing import Any


def moved(old: str, new: str, *, warn: bool = True) -> None:
    """Make module ``old`` an alias of module ``new`` (warning unless ``warn`` is False)."""
    if warn:
        warnings.warn(
            f"{old} is deprecated; import from {new} instead (rtrkit 0.1 layout by layer)",
            DeprecationWarning,
            stacklevel=3,
        )
    module = importlib.import_module(new)
    sys.modules[old] = module
    parent, _, leaf = old.rpartition(".")
    setattr(sys.modules[parent], leaf, module)


def moved_attribute(package: str, name: str, new_module: str) -> Any:
    """``package.name`` looked up in ``new_module``, with a DeprecationWarning (module __getattr__)."""
    if name.startswith("__"):
        raise AttributeError(name)
    module = importlib.import_module(new_module)
    try:
        value = getattr(module, name)
    except AttributeError:
        raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
    warnings.warn(
        f"{package}.{name} is deprecated; import it from {new_module} instead",
        DeprecationWarning,
        stacklevel=2,
    )
    return value
