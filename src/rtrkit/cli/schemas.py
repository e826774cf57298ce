"""The file formats rtrkit reads and writes, as JSON Schemas generated from the code.

One registry, :data:`FORMATS`: each user-facing file (robot file, scenario file, a
measurement folder's ``experiments.yaml``, ``plan.json``, ``program.json``) with the
pydantic model that validates it (or, for the two files rtrkit writes, that describes
exactly what the writer produces). ``rtr schema NAME [--json]`` prints it and
``docs/gen_formats.py`` writes ``docs/formats/NAME.md`` from it, so that the
documentation cannot drift from the loaders.

The registry sits in the cli layer because the models live in four layers (model,
analysis, planning, pack) and only the cli layer may import all of them
(``tests/test_layers.py``); the models themselves stay where their loaders are.

Field descriptions follow one convention, ``"<what it is>. Unit: <unit>. Range: <range>."``
(unit and range optional, in that order, the range last): :func:`field_rows` splits them
into the table's columns. A field without ``Unit:`` takes the unit its name carries
(``_deg``, ``_m``, ``_s``, ...); one without ``Range:`` the range of its JSON Schema
constraints (``minimum``, ``exclusiveMaximum``, ``enum``, ...).
"""

from __future__ import annotations

import json
import re
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

__all__ = [
    "FORMATS",
    "FieldRow",
    "FileFormat",
    "field_rows",
    "json_schema",
    "markdown_table",
    "text_table",
]


@dataclass(frozen=True)
class FileFormat:
    """One file format: its name (``rtr schema NAME``), the file, a one-line intro and
    the pydantic model that validates (or describes) it, imported on demand."""

    name: str
    file: str
    intro: str
    model: Callable[[], type[BaseModel]]


def _robot() -> type[BaseModel]:
    from rtrkit.model.robot import Robot

    return Robot


def _scenario() -> type[BaseModel]:
    from rtrkit.planning.scenario_spec import ScenarioSpec

    return ScenarioSpec


def _experiments() -> type[BaseModel]:
    from rtrkit.analysis.calibration.measurements import MeasurementSpec

    return MeasurementSpec


def _plan() -> type[BaseModel]:
    from rtrkit.planning.plan_file import PlanFile

    return PlanFile


def _program() -> type[BaseModel]:
    from rtrkit.pack.program import ProgramFile

    return ProgramFile


#: name -> file format, in the order of ``rtr schema``'s help and docs/formats/index.md.
FORMATS: dict[str, FileFormat] = {
    f.name: f
    for f in (
        FileFormat(
            "robot",
            "robot file (YAML)",
            "A robot file describes one robot: its joints, link geometry, friction, "
            "segments (a TDR), actuation pack and dynamics; every command takes one.",
            _robot,
        ),
        FileFormat(
            "scenario",
            "scenario file (YAML)",
            "A scenario file is a planning problem for `rtr plan`: a robot, its start "
            "state, obstacles, a goal and the planner's settings.",
            _scenario,
        ),
        FileFormat(
            "experiments",
            "experiments.yaml of a measurement folder",
            "A measurement folder (`rtr calibrate`) holds experiments.yaml, which names the "
            "robot, the markers and the experiments, and one CSV file per experiment.",
            _experiments,
        ),
        FileFormat(
            "plan",
            "plan.json (written by rtr plan / rtr demo)",
            "plan.json is what `rtr plan --out DIR` and `rtr demo` write: the resolved "
            "scenario and every unlock-bend-lock step; `rtr simulate`, `rtr run` and "
            "`rtr view` read it back.",
            _plan,
        ),
        FileFormat(
            "program",
            "program.json (written by rtr plan / rtr demo)",
            "program.json is the plan compiled into motor commands for the six-motor "
            "actuation pack; `rtr run` executes it.",
            _program,
        ),
    )
}


def json_schema(name: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12, pydantic's ``model_json_schema``) of format ``name``."""
    schema = FORMATS[name].model().model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


# ---- the field table -------------------------------------------------------------------------


@dataclass(frozen=True)
class FieldRow:
    """One field of a file: its path (``joints.limit_deg``, ``obstacles[type=box].size``),
    type, unit, valid range or choices, default and description."""

    path: str
    type: str
    unit: str
    range: str
    default: str
    description: str


#: unit suffixes of field names (longest first)
_NAME_UNITS = (
    ("_rad_s2", "rad/s²"),
    ("_rad_s", "rad/s"),
    ("_m_s2", "m/s²"),
    ("_m_s", "m/s"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_kg", "kg"),
    ("_m", "m"),
    ("_s", "s"),
    ("_n", "N"),
)
_RANGE = re.compile(r"(?:^|\s)Range: (.*?)\.?$", re.S)
_UNIT = re.compile(r"(?:^|\s)Unit: (.*?)\.?$", re.S)


def _split_description(text: str) -> tuple[str, str, str]:
    """``"what. Unit: u. Range: r."`` -> (what, u, r)."""
    rng = unit = ""
    m = _RANGE.search(text)
    if m:
        rng, text = m.group(1).strip(), text[: m.start()]
    m = _UNIT.search(text)
    if m:
        unit, text = m.group(1).strip(), text[: m.start()]
    return text.strip(), unit, rng


def _resolve(node: dict[str, Any], defs: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in node:
        node = defs[node["$ref"].rsplit("/", 1)[-1]]
    return node


def _members(node: dict[str, Any]) -> list[dict[str, Any]]:
    for key in ("anyOf", "oneOf"):
        if key in node:
            return list(node[key])
    return [node]


def _type(node: dict[str, Any], defs: dict[str, Any]) -> str:
    if "$ref" in node:
        return "object"
    members = _members(node)
    if len(members) > 1:
        names = [_type(m, defs) for m in members]
        uniq = list(dict.fromkeys(n for n in names if n != "null"))
        return " | ".join(uniq + (["null"] if "null" in names else []))
    if "const" in node:
        return "boolean" if isinstance(node["const"], bool) else node.get("type", "const")
    t = node.get("type")
    if t == "array":
        items = node.get("items")
        return f"list[{_type(items, defs)}]" if items else "list"
    if t == "object":
        extra = node.get("additionalProperties")
        if isinstance(extra, dict) and extra:
            return f"map[{_type(extra, defs)}]"
        return "object"
    return str(t) if t else "any"


def _num(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _constraint_range(node: dict[str, Any]) -> str:
    """The range a node's JSON Schema constraints express (its anyOf members' together)."""
    parts: list[str] = []
    for m in _members(node):
        choices = m.get("enum") or ([m["const"]] if "const" in m else None)
        if choices is not None:
            parts.append(
                " | ".join(json.dumps(c) if isinstance(c, bool) else str(c) for c in choices)
            )
            continue
        lo = (m["minimum"], "[") if "minimum" in m else None
        lo = (m["exclusiveMinimum"], "(") if "exclusiveMinimum" in m else lo
        hi = (m["maximum"], "]") if "maximum" in m else None
        hi = (m["exclusiveMaximum"], ")") if "exclusiveMaximum" in m else hi
        if lo and hi:
            parts.append(f"{lo[1]}{_num(lo[0])}, {_num(hi[0])}{hi[1]}")
        elif lo:
            parts.append(f"{'>=' if lo[1] == '[' else '>'} {_num(lo[0])}")
        elif hi:
            parts.append(f"{'<=' if hi[1] == ']' else '<'} {_num(hi[0])}")
        if m.get("minLength") == 1 and "pattern" not in m:
            parts.append("non-empty")
        if "minItems" in m:
            parts.append(f">= {m['minItems']} entries")
        if m.get("type") == "array" and isinstance(m.get("items"), dict):
            inner = _constraint_range(m["items"])
            if inner:
                parts.append(f"each {inner}")
    return "; ".join(p for p in parts if p)


def _default(prop: dict[str, Any], required: bool) -> str:
    if required:
        return "required"
    if "default" not in prop:
        return "optional"
    value = prop["default"]
    if isinstance(value, dict):
        return "(defaults)" if value else "{}"
    return json.dumps(value, ensure_ascii=False)


def _children(
    node: dict[str, Any], defs: dict[str, Any], path: str
) -> list[tuple[str, dict[str, Any]]]:
    """The object schemas under a field (nested model, list of models, map of models,
    discriminated union members), each with the path prefix of its fields."""
    out: list[tuple[str, dict[str, Any]]] = []
    for m in _members(node):
        if m.get("type") == "null":
            continue
        r = _resolve(m, defs)
        if "properties" in r:
            out.append((f"{path}.", r))
        elif r.get("type") == "array" and isinstance(r.get("items"), dict):
            items = r["items"]
            disc = items.get("discriminator", {}).get("propertyName")
            for im in _members(items):
                ir = _resolve(im, defs)
                if "properties" not in ir:
                    continue
                if disc and len(_members(items)) > 1:
                    tag = ir["properties"][disc].get("const")
                    out.append((f"{path}[{disc}={tag}].", ir))
                else:
                    out.append((f"{path}[].", ir))
        elif r.get("type") == "object" and isinstance(r.get("additionalProperties"), dict):
            v = _resolve(r["additionalProperties"], defs)
            if "properties" in v:
                out.append((f"{path}.<key>.", v))
    return out


def field_rows(schema: dict[str, Any]) -> list[FieldRow]:
    """Every field of a JSON Schema, depth first, in the models' field order."""
    defs = schema.get("$defs", {})
    rows: list[FieldRow] = []

    def walk(obj: dict[str, Any], prefix: str, parent_unit: str) -> None:
        required = set(obj.get("required", ()))
        for name, prop in obj.get("properties", {}).items():
            path = prefix + name
            desc, unit, rng = _split_description(prop.get("description", ""))
            if not unit:  # the unit the name carries, else the section's (t1..t4 of tension_n)
                unit = next((u for s, u in _NAME_UNITS if name.endswith(s)), parent_unit)
            rows.append(
                FieldRow(
                    path,
                    _type(prop, defs),
                    unit,
                    rng or _constraint_range(prop),
                    _default(prop, name in required),
                    desc,
                )
            )
            for sub_prefix, sub in _children(prop, defs, path):
                walk(sub, sub_prefix, unit)

    walk(schema, "", "")
    return rows


_COLUMNS = (("field", 24), ("type", 15), ("unit", 8), ("range / choices", 18), ("default", 11))


def _wrap(text: str, width: int, *, split_on: str | None = None) -> list[str]:
    if not text:
        return [""]
    if split_on is None:
        return textwrap.wrap(text, width, break_on_hyphens=False) or [""]
    # a path or a type: break after the separator characters, long pieces hard
    seps = re.escape(split_on)
    lines: list[str] = []
    cur = ""
    for piece in re.findall(rf"[^{seps}]+[{seps}]?|[{seps}]", text):
        while len(piece) > width:
            if cur:
                lines.append(cur)
                cur = ""
            lines.append(piece[:width])
            piece = piece[width:]
        if len(cur) + len(piece) > width:
            lines.append(cur)
            cur = piece
        else:
            cur += piece
    return [*lines, cur] if cur else lines


def text_table(name: str, width: int = 80) -> str:
    """The fields of format ``name`` as a plain-text table ``width`` columns wide: one row
    per field (cells wrapped), its description wrapped and indented beneath."""
    fmt = FORMATS[name]
    head = " ".join(f"{c:<{w}}" for c, w in _COLUMNS).rstrip()
    out = [f"{fmt.file}: {fmt.intro}", "", head, "-" * min(width, len(head))]
    out = [*textwrap.wrap(out[0], width), *out[1:]]
    for row in field_rows(json_schema(name)):
        cells = [
            _wrap(row.path, _COLUMNS[0][1], split_on="."),
            _wrap(row.type, _COLUMNS[1][1], split_on=" ["),
            _wrap(row.unit, _COLUMNS[2][1]),
            _wrap(row.range, _COLUMNS[3][1]),
            _wrap(row.default, _COLUMNS[4][1], split_on=","),
        ]
        for i in range(max(len(c) for c in cells)):
            line = " ".join(
                f"{c[i] if i < len(c) else '':<{w}}"
                for c, (_, w) in zip(cells, _COLUMNS, strict=True)
            )
            out.append(line.rstrip())
        if row.description:
            out += textwrap.wrap(
                row.description, width, initial_indent="    ", subsequent_indent="    "
            )
    return "\n".join(out) + "\n"


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_table(name: str) -> str:
    """The fields of format ``name`` as a Markdown table."""
    lines = [
        "| field | type | unit | range | default | description |",
        "|---|---|---|---|---|---|",
    ]
    for r in field_rows(json_schema(name)):
        cells = [f"`{r.path}`", r.type, r.unit, r.range, r.default, r.description]
        lines.append("| " + " | ".join(_md(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"
