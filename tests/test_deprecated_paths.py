"""The flat module paths of 0.1.0 keep working for one release, with a DeprecationWarning.

Each check runs in a fresh interpreter, so that no earlier import has cached the module.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

MOVED = {
    "rtrkit.errors": "rtrkit.model.errors",
    "rtrkit.spec": "rtrkit.model.spec",
    "rtrkit.robot": "rtrkit.model.robot",
    "rtrkit.tendons": "rtrkit.model.tendons",
    "rtrkit.kinematics": "rtrkit.model.kinematics",
    "rtrkit.state": "rtrkit.model.state",
    "rtrkit.stiffness": "rtrkit.model.stiffness",
    "rtrkit.workspace": "rtrkit.analysis.workspace",
    "rtrkit.dexterity": "rtrkit.analysis.dexterity",
    "rtrkit.sweep": "rtrkit.analysis.sweep",
    "rtrkit.reproduce": "rtrkit.analysis.reproduce",
    "rtrkit.scenario": "rtrkit.planning.scenario",
    "rtrkit.collision": "rtrkit.planning.collision",
    "rtrkit.resimulate": "rtrkit.planning.resimulate",
    "rtrkit.actuation": "rtrkit.pack.program",
    "rtrkit.plotting": "rtrkit.viz.plotting",
    "rtrkit.animation": "rtrkit.viz.animation",
}

_CHECK = r"""
import importlib, sys, warnings
old, new = sys.argv[1], sys.argv[2]
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    mod = importlib.import_module(old)
msgs = [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning)]
print(mod is importlib.import_module(new), "|".join(msgs))
"""


def _run(*args: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", _CHECK, *args], capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_path_is_the_new_module_and_warns(old: str) -> None:
    same, _, msgs = _run(old, MOVED[old]).partition(" ")
    assert same == "True"
    assert f"{old} is deprecated; import from {MOVED[old]} instead" in msgs


@pytest.mark.parametrize(
    ("old", "new"),
    [("rtrkit.statics", "rtrkit.model.statics"), ("rtrkit.ideal", "rtrkit.model.ideal")],
)
def test_public_aliases_do_not_warn(old: str, new: str) -> None:
    assert _run(old, new) == "True"


def test_public_api_imports_without_warnings() -> None:
    code = (
        "import warnings; warnings.simplefilter('error')\n"
        "from rtrkit import Robot, RobotState, ideal, statics\n"
        "from rtrkit import *\n"
        "import rtrkit\n"
        "assert all(hasattr(rtrkit, n) for n in rtrkit.__all__)\n"
        "assert callable(statics.solve) and callable(ideal.step)\n"
        "from rtrkit.planning import plan, Plan\n"
        "from rtrkit.export import to_mjcf, to_urdf\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_names_of_the_old_planning_module_warn() -> None:
    code = (
        "import warnings\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    from rtrkit.planning import unlock_sets\n"
        "assert any('rtrkit.planning.unlock_sets is deprecated' in str(x.message) for x in w)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
