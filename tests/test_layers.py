"""The layers of ``src/rtrkit`` import only what docs/model.md#layers allows.

Every ``import`` statement of every module is read with :mod:`ast` (module level, inside
functions and under ``TYPE_CHECKING`` alike), and two rules are checked:

* an rtrkit import goes to the importer's own layer or to a layer it may build on;
* a third-party import is one the layer is allowed (the model layer: numpy, scipy,
  pydantic, PyYAML, numba only).

A third test refuses import cycles between modules (lazy imports included).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rtrkit"

#: layer -> the rtrkit layers it may import (its own included).
ALLOWED_LAYERS: dict[str, set[str]] = {
    "model": {"model"},
    "analysis": {"analysis", "model"},
    "pack": {"pack", "model"},
    "planning": {"planning", "model", "pack"},
    "export": {"export", "model"},
    "sim": {"sim", "model", "pack", "planning", "export"},
    "viz": {"viz", "model", "analysis", "pack", "planning", "export", "sim"},
    "cli": {"cli", "model", "analysis", "pack", "planning", "export", "sim", "viz"},
}
_BASE = {"numpy", "scipy", "pydantic", "yaml", "numba"}
#: layer -> the third-party top-level packages it may import.
ALLOWED_THIRD_PARTY: dict[str, set[str]] = {
    "model": _BASE,
    "analysis": _BASE | {"dask", "distributed"},
    "pack": _BASE | {"serial", "pyigtl", "sksurgerynditracker", "mcap", "mcap_ros2"},
    "planning": _BASE,
    "export": _BASE | {"mujoco"},
    "sim": _BASE | {"mujoco", "imageio", "imageio_ffmpeg", "PIL"},
    "viz": _BASE | {"matplotlib", "imageio", "PIL", "viser", "mujoco"},
    "cli": None,  # type: ignore[dict-item]  (anything)
}
#: Leaf helpers every layer may use.
SHARED: set[str] = set()


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ALLOWED_LAYERS else None


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) for every import in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            # ``from rtrkit.model import ideal`` imports the module rtrkit.model.ideal
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if (SRC.parent / (sub.replace(".", "/") + ".py")).exists():
                    out.append((node.lineno, sub))
    return out


def _layered_modules() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if _layer(_module_name(p)) is not None)


def violations() -> list[str]:
    bad = []
    for path in _layered_modules():
        me = _module_name(path)
        layer = _layer(me)
        assert layer is not None
        for line, mod in _imports(path):
            top = mod.split(".")[0]
            where = f"{path.relative_to(SRC.parent)}:{line}"
            if top == "rtrkit":
                if mod in SHARED or mod == "rtrkit":
                    if mod == "rtrkit":
                        bad.append(f"{where}: {me} imports the package root 'rtrkit'")
                    continue
                target = _layer(mod)
                if target is None:
                    bad.append(f"{where}: {me} imports {mod}, an old flat path outside the layers")
                elif target not in ALLOWED_LAYERS[layer]:
                    bad.append(
                        f"{where}: {me} ({layer}) imports {mod} ({target}); "
                        f"{layer} may import {sorted(ALLOWED_LAYERS[layer])}"
                    )
            elif top and top not in sys.stdlib_module_names and top != "__future__":
                allowed = ALLOWED_THIRD_PARTY[layer]
                if allowed is not None and top not in allowed:
                    bad.append(
                        f"{where}: {me} ({layer}) imports third-party {top!r}; "
                        f"{layer} may import {sorted(allowed)}"
                    )
    return bad


def test_layers_import_only_what_they_may() -> None:
    bad = violations()
    assert not bad, "forbidden imports:\n" + "\n".join(bad)


def test_layer_check_catches_a_forbidden_import(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The check is not vacuous: a model module that imports the planner is reported."""
    fake = tmp_path / "rtrkit"
    for p in SRC.rglob("*.py"):
        dst = fake / p.relative_to(SRC)
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(p.read_text())
    kin = fake / "model" / "kinematics.py"
    kin.write_text(
        kin.read_text()
        + "\n\ndef _bad():\n    import matplotlib\n    from rtrkit.planning import planner\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "SRC", fake)
    bad = violations()
    assert any("rtrkit.model.kinematics (model) imports rtrkit.planning.planner" in b for b in bad)
    assert any("third-party 'matplotlib'" in b for b in bad)


def test_no_import_cycles() -> None:
    graph: dict[str, set[str]] = {}
    for path in sorted(SRC.rglob("*.py")):
        me = _module_name(path)
        deps = set()
        for _, mod in _imports(path):
            if mod.startswith("rtrkit.") and mod != me:
                if (SRC.parent / (mod.replace(".", "/") + ".py")).exists() or (
                    SRC.parent / mod.replace(".", "/") / "__init__.py"
                ).exists():
                    deps.add(mod)
        graph[me] = deps
    # a package's __init__ re-exporting its own modules is not a cycle of concepts
    for me, deps in graph.items():
        graph[me] = {d for d in deps if not me.startswith(d + ".") and not d.startswith(me + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for d in sorted(graph.get(n, ())):
            if state.get(d) == 1:
                cycles.append(" -> ".join([*stack[stack.index(d) :], d]))
            elif d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state and _layer(n) is not None:
            visit(n)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


@pytest.mark.parametrize("layer", sorted(ALLOWED_LAYERS))
def test_every_layer_says_what_it_may_import(layer: str) -> None:
    doc = ast.get_docstring(ast.parse((SRC / layer / "__init__.py").read_text())) or ""
    assert "May import" in doc, f"rtrkit.{layer}.__init__ docstring lacks 'May import'"
