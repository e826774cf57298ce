"""The package root shows the layers and the public API, nothing else (no module shims)."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import rtrkit

ROOT = Path(rtrkit.__file__).parent
LAYERS = {"model", "analysis", "pack", "export", "planning", "sim", "viz", "cli"}


def test_the_root_folder_holds_only_the_layers() -> None:
    modules = {p.stem for p in ROOT.glob("*.py")} - {"__init__"}
    folders = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert modules == set(), f"module files at the package root: {sorted(modules)}"
    assert folders == LAYERS


@pytest.mark.parametrize("name", ["rtrkit.robot", "rtrkit.dexterity", "rtrkit.actuation"])
def test_the_old_flat_paths_are_gone(name: str) -> None:
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(name)


def test_star_import_gives_every_name_of_all() -> None:
    """``__all__`` names only things that exist (checked in a fresh interpreter)."""
    code = (
        "import rtrkit\n"
        "ns = {}\n"
        "exec('from rtrkit import *', ns)\n"
        "missing = [n for n in rtrkit.__all__ if n not in ns]\n"
        "assert not missing, missing\n"
        "from rtrkit import ideal, statics\n"
        "import rtrkit.model.ideal, rtrkit.model.statics\n"
        "assert ideal is rtrkit.model.ideal and statics is rtrkit.model.statics\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


def test_an_unknown_root_attribute_raises_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = rtrkit.nope  # type: ignore[attr-defined]
