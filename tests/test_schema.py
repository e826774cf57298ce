"""``rtr schema`` and docs/formats/: the file formats generated from the models.

Checked: every format's ``--json`` is a JSON Schema (object at the top, every ``$ref``
resolving into ``$defs``, every property described), the text table fits 80 columns and
lists the fields a hand-written list expects, ``limit_deg`` shows its two forms and the
plausible range the loader checks, an unknown name exits 2 with one line, the committed
pages equal freshly generated ones, and every page's example loads with the project's
own loader (and, where ``jsonschema`` is installed, validates against the schema).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from rtrkit.cli import run

ROOT = Path(__file__).resolve().parents[1]
FORMATS_DIR = ROOT / "docs" / "formats"
NAMES = ("robot", "scenario", "experiments", "plan", "program")

#: top-level keys each file has (written out by hand from the loaders and writers)
TOP_LEVEL = {
    "robot": {"name", "joints", "geometry", "friction", "segments", "actuation", "dynamics"},
    "scenario": {"name", "robot", "start", "link_radius", "obstacles", "goal", "planner"},
    "experiments": {"robot", "tracker_to_base", "markers", "experiments"},
    "plan": {"feasible", "reason", "scenario", "steps", "total_time_s", "planner"},
    "program": {"total_time_s", "step_time_s", "parameters", "commands"},
}


def _call(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(argv)
    return code, out.getvalue(), err.getvalue()


def _refs(node: Any) -> list[str]:
    if isinstance(node, dict):
        found = [node["$ref"]] if isinstance(node.get("$ref"), str) else []
        return found + [r for v in node.values() for r in _refs(v)]
    if isinstance(node, list):
        return [r for v in node for r in _refs(v)]
    return []


def _objects(schema: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(name, object schema) of the top level and of every definition."""
    return [("<top>", schema), *schema.get("$defs", {}).items()]


@pytest.mark.parametrize("name", NAMES)
def test_json_schema_prints_and_is_well_formed(name: str) -> None:
    code, out, err = _call(["schema", name, "--json"])
    assert code == 0, err
    schema = json.loads(out)
    assert schema["$schema"].endswith("/2020-12/schema")
    assert schema["type"] == "object"
    assert TOP_LEVEL[name] <= set(schema["properties"])
    defs = schema.get("$defs", {})
    for ref in _refs(schema):
        assert ref.startswith("#/$defs/") and ref.removeprefix("#/$defs/") in defs, ref
    for def_name, obj in _objects(schema):
        if "properties" not in obj:
            continue
        assert obj.get("additionalProperties") is False, f"{def_name} allows unknown keys"
        for prop, sub in obj["properties"].items():
            assert sub.get("description"), f"{name}: {def_name}.{prop} has no description"


@pytest.mark.parametrize("name", NAMES)
def test_json_schema_is_a_valid_draft_2020_12_schema(name: str) -> None:
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema is not installed")
    _, out, _ = _call(["schema", name, "--json"])
    jsonschema.Draft202012Validator.check_schema(json.loads(out))


@pytest.mark.parametrize("name", NAMES)
def test_table_fits_80_columns_and_lists_the_fields(name: str) -> None:
    code, out, err = _call(["schema", name])
    assert code == 0, err
    lines = out.splitlines()
    too_wide = [ln for ln in lines if len(ln) > 80]
    assert not too_wide, too_wide[:3]
    header = next(i for i, ln in enumerate(lines) if ln.startswith("field "))
    assert lines[header].split()[:3] == ["field", "type", "unit"]
    # a field row starts in column 0 (descriptions and wrapped cells are indented)
    first_words = {ln.split()[0] for ln in lines[header + 2 :] if ln and not ln[0].isspace()}
    assert TOP_LEVEL[name] <= first_words


def test_limit_deg_shows_a_number_or_a_list_and_the_checked_range(tmp_path: Path) -> None:
    from rtrkit.model.plausible import RANGES
    from rtrkit.model.robot import Robot

    _, out, _ = _call(["schema", "robot", "--json"])
    prop = json.loads(out)["$defs"]["JointsSpec"]["properties"]["limit_deg"]
    forms = {json.dumps(m, sort_keys=True) for m in prop["anyOf"]}
    assert forms == {
        json.dumps({"type": "number"}),
        json.dumps({"items": {"type": "number"}, "type": "array"}, sort_keys=True),
    }
    _, text, _ = _call(["schema", "robot"])
    row = next(ln for ln in text.splitlines() if ln.startswith("joints.limit_deg "))
    lo, hi = RANGES["limit_deg"].lo, RANGES["limit_deg"].hi
    assert "number |" in row and " deg " in row and f"[{lo:g}, {hi:g}]" in row
    # what the schema says is what the loader does: both forms load, the range is enforced
    base = Robot.load("planar-7").to_dict()
    for limit in (40.0, [40.0, 45.0, 50.0, 54.0, 54.0, 54.0, 30.0]):
        base["joints"]["limit_deg"] = limit
        assert Robot.from_dict(base).limit_rad.shape == (7,)
    from rtrkit.model.errors import RobotFileError

    for bad in (hi + 1.0, [40.0] * 6):
        base["joints"]["limit_deg"] = bad
        with pytest.raises(RobotFileError):
            Robot.from_dict(base)


def test_unknown_name_exits_2_with_one_line_naming_the_valid_ones() -> None:
    code, out, err = _call(["schema", "robots"])
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert "robots" in err and all(n in err for n in NAMES)


# ---- the pages ---------------------------------------------------------------------------------


def _gen_formats() -> Any:
    spec = importlib.util.spec_from_file_location("gen_formats", ROOT / "docs" / "gen_formats.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_pages_are_up_to_date(tmp_path: Path) -> None:
    # in a process of its own, as a developer runs it: the example plan's last digits depend
    # on which statics/collision kernels (python or compiled, switched by call counts) the
    # process has loaded, and this test process has run other tests before
    res = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "gen_formats.py"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    fresh = sorted(p.name for p in tmp_path.glob("*.md"))
    assert set(fresh) == {f"{n}.md" for n in NAMES} | {"index.md"}
    stale = [
        n
        for n in fresh
        if not (FORMATS_DIR / n).is_file()
        or (FORMATS_DIR / n).read_text(encoding="utf-8") != (tmp_path / n).read_text("utf-8")
    ]
    assert not stale, f"docs/formats/ is out of date ({stale}): run python docs/gen_formats.py"
    index = (FORMATS_DIR / "index.md").read_text(encoding="utf-8")
    for n in NAMES:
        assert f"]({n}.md)" in index


_BLOCK = re.compile(r"^### `(?P<file>[^`]+)`\n\n```[a-z]*\n(?P<body>.*?)\n```$", re.S | re.M)


def _examples(name: str) -> dict[str, str]:
    text = (FORMATS_DIR / f"{name}.md").read_text(encoding="utf-8")
    found = {m["file"]: m["body"] + "\n" for m in _BLOCK.finditer(text)}
    assert found, f"docs/formats/{name}.md has no example"
    return found


def _load_example(name: str, files: dict[str, str], folder: Path) -> Any:
    """Write the page's example files into ``folder`` and load them with rtrkit's loader;
    returns the data as parsed from the file (for the JSON Schema check)."""
    for fname, body in files.items():
        (folder / fname).write_text(body, encoding="utf-8")
    main = next(iter(files))
    if name == "robot":
        from rtrkit.model.robot import Robot

        Robot.load(folder / main)
    elif name == "scenario":
        from rtrkit.planning.scenario import load_scenario

        load_scenario(str(folder / main))
    elif name == "experiments":
        from rtrkit.analysis.calibration.measurements import load_measurements

        m = load_measurements(folder)
        assert len(m.experiments) == len([f for f in files if f.endswith(".csv")])
    elif name == "plan":
        from rtrkit.planning.plan_file import load_plan
        from rtrkit.planning.scenario_builtin import SCENARIOS

        data = json.loads(files["plan.json"])
        (folder / "scenario.yaml").write_text(SCENARIOS[data["scenario"]["name"]], "utf-8")
        plan = load_plan(folder)  # re-executes every step and compares the postures
        assert len(plan.steps) == len(data["steps"])
    else:
        from rtrkit.pack.operations import load_run_input

        inp = load_run_input(folder / "program.json", robot="paper-prototype")
        assert inp.program["commands"]
    text = files[main]
    return json.loads(text) if main.endswith(".json") else yaml.safe_load(text)


@pytest.mark.parametrize("name", NAMES)
def test_page_example_loads_with_the_real_loader(name: str, tmp_path: Path) -> None:
    _load_example(name, _examples(name), tmp_path)


@pytest.mark.parametrize("name", NAMES)
def test_page_example_validates_against_the_json_schema(name: str, tmp_path: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema is not installed")
    data = _load_example(name, _examples(name), tmp_path)
    _, out, _ = _call(["schema", name, "--json"])
    # JSON Schema sees JSON: mapping keys as strings (experiments.yaml's link numbers)
    jsonschema.validate(json.loads(json.dumps(data)), json.loads(out))


def test_readers_refuse_a_mistyped_known_key_and_accept_an_unknown_one(tmp_path: Path) -> None:
    from rtrkit.model.errors import PackError, ScenarioError
    from rtrkit.pack.program import validate_program
    from rtrkit.planning.plan_file import validate_plan

    plan = json.loads(_examples("plan")["plan.json"])
    program = json.loads(_examples("program")["program.json"])
    validate_plan({**plan, "from_a_later_version": 1}, "plan.json")
    validate_program({**program, "from_a_later_version": 1}, "program.json")
    plan["steps"][0]["duration_s"] = "1.7"
    with pytest.raises(ScenarioError, match=r"steps\.0\.duration_s"):
        validate_plan(plan, "plan.json")
    program["commands"][0]["to_pulley"] = "4"
    with pytest.raises(PackError, match=r"commands\.0\.to_pulley"):
        validate_program(program, "program.json")
