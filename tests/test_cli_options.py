"""Every option of every command does something or is refused (issue 11).

The walk takes the command tree from typer (click knows every command and option), and
for each option runs the commands of :data:`TABLE` in-process on a planar and a spatial
robot: once as the *base* call and once with the option. An option passes when

* ``changes``: the run succeeds and its output differs from the base run's (the --json
  output, without the timing keys and the keys that only echo an input; for commands
  without --json, the text output and the files they write);
* ``file``: the run succeeds and writes the named file (figures, exported models);
* ``refused``: the run exits with status 2 and one line on stderr that names the option;
* ``runs``: options that change how, not what (e.g. ``--serial``): the run succeeds.

Every option of every command must appear in the table (a new command or option fails the
walk until its sample value and expectation are written here). Sample values are small:
the whole walk is meant to take well under a minute on two shared cores.
"""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import typer

from rtrkit.cli import app, run

PLANAR, SPATIAL = "planar-7", "spatial-7"


@dataclass(frozen=True)
class Case:
    """One check of one option: ``value`` are the words after the option (``()`` for a
    flag; ``{tmp}`` is the case's temporary folder); ``context`` is added to both the base
    call and the call with the option; ``drop`` removes options (and their values) from
    the base call first; ``expect`` as in the module docstring; ``file`` for ``file``;
    ``base_value``: the base call gives the option this value instead of leaving it out
    (for options that cannot be left out, or only in pairs)."""

    value: tuple[str, ...]
    expect: str = "changes"
    context: tuple[str, ...] = ()
    drop: tuple[str, ...] = ()
    file: str = ""
    base_value: tuple[str, ...] | None = None  # the option in the base call too, so valued


@dataclass(frozen=True)
class Command:
    """``base`` per robot kind (``None``: the command does not take that kind, or takes
    no robot: then the "planar" entry is the only call); ``ignore`` JSON keys that echo
    inputs; ``options`` per option name, per robot kind, the cases."""

    base: dict[str, list[str] | None]
    options: dict[str, dict[str, list[Case]]] = field(default_factory=dict)
    ignore: frozenset[str] = frozenset()
    skip: str = ""  # the reason a command is not walked (it must still list its options)


def both(*cases: Case) -> dict[str, list[Case]]:
    return {"planar": list(cases), "spatial": list(cases)}


def per(planar: list[Case], spatial: list[Case]) -> dict[str, list[Case]]:
    return {"planar": planar, "spatial": spatial}


PLOT = Case(("{tmp}/fig.png",), "file", file="fig.png")
SERIAL = ("--serial",)

#: Commands merged from other issues after this walk was written (calibration, pack driver,
#: journal, MuJoCo replay, viewer): listed so that the walk knows their options, not yet
#: walked — each needs a base call (a simulated pack, a measurement file, a plan folder).
PENDING = "merged after the walk was written: sample calls still to be added (issue 11 note)"

#: The walk. Per command: the base call, and per option the sample values and what
#: must happen. Comments say why a value was chosen where it is not obvious.
TABLE: dict[str, Command] = {
    "info": Command(
        base={"planar": ["info", PLANAR, "--json"], "spatial": ["info", SPATIAL, "--json"]},
        # --yaml and --json are two formats: together one of them would be ignored
        options={"--yaml": both(Case((), "refused"))},
    ),
    "pose": Command(
        base={"planar": ["pose", PLANAR, "--json"], "spatial": ["pose", SPATIAL, "--json"]},
        options={
            "--lock": both(Case(("3=10deg",))),
            "--pull": both(Case(("t2=2mm",))),
            "--angle": both(Case(("x=10deg",))),
            "--plot": both(PLOT),
        },
    ),
    "statics": Command(
        base={
            "planar": ["statics", PLANAR, "--tension", "t1=0.3", "--json"],
            "spatial": ["statics", SPATIAL, "--tension", "t1=0.3", "--json"],
        },
        # inputs echoed in the JSON: a change there alone is no change of the result
        ignore=frozenset(
            {"tol", "force_frame", "tip_force_n", "gravity_m_s2", "link_mass_kg", "mu"}
            | {"motion_sign"}
        ),
        options={
            "--lock": both(Case(("3=10deg",))),
            "--tension": both(Case(("t2=0.1",))),
            "--pull": both(Case(("t2=1mm",))),
            # the presets have μ = 0: paying out changes nothing without friction
            "--paying-out": both(Case(("t1",), "refused"), Case(("t1",), context=("--mu", "0.1"))),
            "--mu": both(Case(("0.1",))),
            "--tip-force": both(Case(("0,-0.01,0",))),
            # the frame of a tip force: nothing without --tip-force
            "--force-frame": both(
                Case(("tip",), "refused"),
                Case(("tip",), context=("--tip-force", "0,-0.01,0.005")),
            ),
            # gravity acts on link masses: nothing without --link-mass (and vice versa)
            "--gravity": both(
                Case(("0,-9.81,0",), "refused"),
                Case(("0,-9.81,0",), context=("--link-mass", "0.002"), base_value=("0,9.81,0",)),
            ),
            "--link-mass": both(
                Case(("0.002",), "refused"),
                Case(("0.004",), context=("--gravity", "0,-9.81,0"), base_value=("0.002",)),
            ),
            # a payload hangs over a pulley: the two options go together
            "--payload": both(
                Case(("0.002",), "refused"),
                Case(("0.004",), context=("--pulley", "0,0.12,0.05"), base_value=("0.002",)),
            ),
            "--pulley": both(
                Case(("0,0.12,0.05",), "refused"),
                Case(("0,0.10,0.05",), context=("--payload", "0.002"), base_value=("0,0.12,0.05",)),
            ),
            "--tol": both(Case(("1e-4",))),
            "--plot": both(PLOT),
        },
    ),
    "stiffness": Command(
        base={
            "planar": ["stiffness", PLANAR, "--pattern", "none", "--tension", "t1=0.2", "--json"],
            "spatial": ["stiffness", SPATIAL, "--pattern", "none", "--tension", "t1=0.2", "--json"],
        },
        options={
            "--pattern": both(Case(("2,4,6",))),
            "--tension": both(Case(("t2=0.1",))),
            "--tip-force": both(Case(("0,-0.01,0",))),
            "--mu": both(Case(("0.1",))),
            "--plot": both(PLOT),
        },
    ),
    "dexterity": Command(
        base={
            # three divisions of the 7 joints: D_p in about a second
            "planar": [
                "dexterity",
                PLANAR,
                "--target",
                "0,-20mm,40mm",
                "--divisions",
                "2,2,3",
                "--resolution",
                "2",
                "--json",
            ],
            "spatial": [
                "dexterity",
                SPATIAL,
                "--target",
                "20mm,20mm,50mm",
                "--samples",
                "3000",
                "--json",
            ],
        },
        options={
            "--target": per(
                [Case(("0,-25mm,40mm",), base_value=("0,-20mm,40mm",))],
                [Case(("15mm,20mm,50mm",), base_value=("20mm,20mm,50mm",))],
            ),
            # (the base call keeps three divisions: seven one-joint divisions take minutes)
            "--divisions": per(
                [Case(("3,2,2",), base_value=("2,2,3",))], [Case(("2,2,3",), "refused")]
            ),
            "--ratios": per(
                [Case(("0.3,0.4,0.3",), drop=("--divisions",), base_value=("0.33,0.47,0.2",))],
                [Case(("0.3,0.4,0.3",), "refused")],
            ),
            # auto picks the method the divisions allow (contour for divisions of several
            # joints); analytic, the closed form, needs three one-joint divisions
            "--method": per([Case(("analytic",), "refused")], [Case(("contour",), "refused")]),
            "--resolution": per([Case(("4",), base_value=("2",))], [Case(("4",), "refused")]),
            # the outer grid exists for more than three divisions only
            "--outer-resolution": per(
                [
                    Case(("12",), "refused"),
                    Case(
                        ("12",),
                        context=("--divisions", "2,2,2,1", "--resolution", "6"),
                        drop=("--divisions", "--resolution"),
                    ),
                ],
                [Case(("12",), "refused")],
            ),
            "--plot": both(PLOT),
            "--samples": per([Case(("3000",), "refused")], [Case(("4000",))]),
            "--bin": per([Case(("5",), "refused")], [Case(("5",))]),
            # the local service arc of the joints after the locked ones (planar): it replaces
            # the divisions, which are refused with it; compared at two lock angles
            "--lock": per(
                [
                    Case(("1..4=20",), "refused"),
                    Case(("1..4=20",), drop=("--divisions",), base_value=("1..4=10",)),
                ],
                [Case(("1..4=20",), "refused")],
            ),
            # (the value carries a small --samples along: the channel's D_p is sampled)
            "--channel": per(
                [
                    Case(
                        ("confined-channel", "--samples", "3000"),
                        context=("--lock", "1..4=20"),
                        drop=("--divisions",),
                    )
                ],
                [Case(("confined-channel",), "refused")],
            ),
            "--radius": per(
                [
                    Case(("2mm",), "refused"),
                    Case(
                        ("2mm",),
                        context=(
                            "--lock",
                            "1..4=20",
                            "--channel",
                            "confined-channel",
                            "--samples",
                            "3000",
                        ),
                        drop=("--divisions",),
                    ),
                ],
                [Case(("2mm",), "refused")],
            ),
        },
    ),
    "dexterity-map": Command(
        base={
            "planar": [
                "dexterity-map",
                "planar-6",
                "--samples",
                "20",
                "--resolution",
                "4",
                "--json",
            ],
            "spatial": None,  # planar D_p: a spatial robot is refused (test below)
        },
        options={
            "--target": per([Case(("0,-45mm,0",))], []),
            "--divisions": per([Case(("4",))], []),
            "--samples": per([Case(("25",))], []),
            "--seed": per([Case(("1",))], []),
            "--resolution": per([Case(("5",))], []),
            # the simplex map is a figure of three divisions
            "--plot": per(
                [PLOT, Case(("{tmp}/fig.png",), "refused", context=("--divisions", "4"))],
                [],
            ),
        },
    ),
    "workspace": Command(
        base={
            "planar": ["workspace", PLANAR, "--step", "1mm", "--json"],
            "spatial": ["workspace", SPATIAL, "--step", "8mm", "--json"],
        },
        options={
            "--compare": both(Case(("tdr:3,4",))),
            "--step": per(
                [Case(("1.5mm",), base_value=("1mm",))], [Case(("10mm",), base_value=("8mm",))]
            ),
            "--converge": per([Case(("0.2",))], [Case(("0.5",))]),
            # (the value carries a small --samples along: --samples alone is refused)
            "--method": both(Case(("sampling", "--samples", "20000"))),
            # sampling options: nothing unless --method sampling
            "--samples": both(
                Case(("20000",), "refused"),
                Case(("30000",), context=("--method", "sampling", "--samples", "20000")),
            ),
            "--seed": both(
                Case(("1",), "refused"),
                Case(("1",), context=("--method", "sampling", "--samples", "20000")),
            ),
            "--plot": both(PLOT),
            "--lock": both(Case(("1..4=20",))),
            # the channel scenario is planar; with joints 1..4 held the box search takes ~10 s
            # at 1 mm (the whole 7-joint robot takes minutes)
            "--channel": per(
                [Case(("confined-channel",), context=("--lock", "1..4=20"))],
                [Case(("confined-channel",), "refused")],
            ),
        },
    ),
    "atlas": Command(
        base={
            "planar": [
                "atlas",
                "planar-6",
                "--serial",
                "--y",
                "0mm",
                "--z",
                "40mm",
                "--divisions",
                "3",
                "--json",
            ],
            "spatial": None,  # planar D_p: a spatial robot is refused (test below)
        },
        options={
            "--y": per([Case(("-5mm",))], []),
            "--z": per([Case(("45mm",))], []),
            "--divisions": per([Case(("4",))], []),
            "--mode": per([Case(("joints",))], []),
            # how, not what: a Dask cluster is not started in a unit test
            "--scheduler": per([Case(("tcp://127.0.0.1:1",), "refused")], []),
            "--serial": per([Case((), "runs")], []),
            "--workers": per([Case(("2",), "refused")], []),
        },
    ),
    "design-sweep": Command(
        base={
            "planar": [
                "design-sweep",
                "planar-6",
                "--serial",
                "--joints",
                "4",
                "--limit",
                "45",
                "--step",
                "2mm",
                "--json",
            ],
            # the robot only lends its stiffness and hole radius to planar designs
            "spatial": None,
        },
        options={
            "--joints": per([Case(("5",))], []),
            "--limit": per([Case(("60",))], []),
            "--pitch": per([Case(("8mm",))], []),
            "--step": per([Case(("3mm",))], []),
            "--scheduler": per([Case(("tcp://127.0.0.1:1",), "refused")], []),
            "--serial": per([Case((), "runs")], []),
            "--workers": per([Case(("2",), "refused")], []),
        },
    ),
    "export": Command(
        base={
            "planar": ["export", PLANAR, "--mjcf", "{tmp}/robot.xml"],
            "spatial": ["export", SPATIAL, "--mjcf", "{tmp}/robot.xml"],
        },
        options={
            "--mjcf": both(Case(("{tmp}/other.xml",), "file", file="other.xml")),
            "--urdf": both(Case(("{tmp}/robot.urdf",), "file", file="robot.urdf")),
            "--lock": both(Case(("3=10deg",))),
            "--link-mass": both(Case(("0.002",))),
        },
    ),
    "plan": Command(
        base={
            "planar": [
                "plan",
                "narrow-gap",
                "--json",
                "--no-animation",
                "--no-statics",
                "--out",
                "{tmp}/plan",
            ],
            "spatial": None,
        },
        ignore=frozenset({"planning_time_s", "files"}),
        options={
            "--out": per([Case(("{tmp}/other",), "file", file="other/plan.json")], []),
            "--animation": per(
                [Case((), "file", file="plan/animation.gif", drop=("--no-animation",))], []
            ),
            "--statics": per([Case((), drop=("--no-statics",))], []),
            # the single-lock failure analysis re-runs the statics of every step
            "--lock-failure": per([Case((), drop=("--no-statics",))], []),
        },
    ),
    "demo": Command(
        base={"planar": None, "spatial": None},
        skip="plans, renders and writes the whole demonstration (tens of seconds): `make demo`",
        options={"--out": {}, "--robot": {}, "--run": {}, "--pack-speed": {}},
    ),
    "reproduce table2": Command(base={"planar": None, "spatial": None}, options={}),
    "reproduce workspace": Command(
        base={
            "planar": [
                "reproduce",
                "workspace",
                "--step",
                "2mm",
                "--no-spatial",
                "--out",
                "{tmp}/rw",
                "--json",
            ],
            "spatial": None,
        },
        options={
            "--out": per([Case(("{tmp}/other",), "file", file="other/workspace-planar-6.png")], []),
            "--step": per([Case(("2.5mm",), base_value=("2mm",))], []),
            # the voxel step of the spatial part: nothing with --no-spatial
            "--spatial-step": per([Case(("8mm",), "refused")], []),
            # (the value carries a coarse --spatial-step along; --no-spatial stays in the
            # base call and the later --spatial wins)
            "--spatial": per([Case(("--spatial-step", "20mm"))], []),
        },
    ),
    "measure-synth": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={
            "--out": {},
            "--experiments": {},
            "--mu": {},
            "--k-free": {},
            "--noise-mm": {},
            "--frames": {},
            "--seed": {},
        },
    ),
    "calibrate": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={
            "--fit": {},
            "--train": {},
            "--bootstrap": {},
            "--bootstrap-over": {},
            "--seed": {},
            "--plot": {},
            "--no-plot": {},
            "--write-robot": {},
        },
    ),
    "run": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={
            "--port": {},
            "--sim": {},
            "--speed": {},
            "--fault": {},
            "--journal": {},
            "--resume": {},
            "--robot": {},
            "--ack-timeout": {},
        },
    ),
    "simulate": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={
            "--video": {},
            "--slow": {},
            "--timestep": {},
            "--gravity": {},
            "--fps": {},
            "--speed": {},
            "--strict": {},
        },
    ),
    "view": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={
            "--host": {},
            "--port": {},
            "--workspace": {},
            "--compare": {},
            "--step": {},
            "--status-file": {},
        },
    ),
    "coupling": Command(
        base={
            "planar": ["coupling", "tdr2-planar", "--steps", "3", "--json"],
            "spatial": ["coupling", "tdr3-spatial", "--steps", "3", "--json"],
        },
        options={
            "--tendon": per([Case(("s2.t2",)), Case(("s1.t1",), "refused")], [Case(("s2.t1",))]),
            "--max-tension": both(Case(("0.5",)), Case(("-1",), "refused")),
            "--steps": both(Case(("4",)), Case(("1",), "refused")),
            "--mu": both(Case(("0.1",))),
            "--base-tension": both(Case(("s1.t1=0.2",)), Case(("s1.t1=x",), "refused")),
            "--k-lock": both(Case(("5",)), Case(("0",), "refused")),
            "--figure": both(Case(("{tmp}/fig.png",), "file", file="fig.png")),
        },
    ),
    "pack serve": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={"--speed": {}, "--fault": {}, "--link": {}, "--start": {}, "--op-log": {}},
    ),
    "pack status": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={"--port": {}, "--sim": {}, "--robot": {}},
    ),
    "pack unlock": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={"--port": {}, "--sim": {}, "--robot": {}},
    ),
    "pack lock": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={"--port": {}, "--sim": {}, "--robot": {}},
    ),
    "pack bend": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={"--port": {}, "--sim": {}, "--robot": {}, "--absolute": {}},
    ),
    "journal show": Command(
        base={"planar": None, "spatial": None},
        skip=PENDING,
        options={},
    ),
    "reproduce dexterity": Command(
        base={"planar": None, "spatial": None},
        skip="the paper's dexterity analyses take minutes even at their smallest",
        options={"--out": {}, "--target": {}, "--max-divisions": {}},
    ),
}


def _commands() -> dict[str, Any]:
    """Every leaf command of ``rtr`` by its path ("reproduce workspace")."""
    out: dict[str, Any] = {}

    def walk(cmd: Any, prefix: str) -> None:
        if hasattr(cmd, "commands"):  # a group (typer vendors click: no isinstance)
            for name, sub in cmd.commands.items():
                walk(sub, f"{prefix} {name}".strip())
        else:
            out[prefix] = cmd

    walk(typer.main.get_command(app), "")
    return out


def _options(cmd: Any) -> list[str]:
    names = []
    for p in cmd.params:
        if p.param_type_name == "option":
            name = max(p.opts, key=len)
            if name not in ("--help", "--json"):
                names.append(name)
    return names


def test_every_option_is_in_the_table() -> None:
    missing = []
    for path, cmd in _commands().items():
        if path not in TABLE:
            missing.append(f"command `rtr {path}`")
            continue
        for opt in _options(cmd):
            if opt not in TABLE[path].options:
                missing.append(f"`rtr {path} {opt}`")
    assert not missing, "add to TABLE in tests/test_cli_options.py: " + ", ".join(missing)
    for path, spec in TABLE.items():
        assert path in _commands(), f"TABLE names `rtr {path}`, which does not exist"
        extra = set(spec.options) - set(_options(_commands()[path]))
        assert not extra, f"TABLE lists options `rtr {path}` does not have: {sorted(extra)}"


def _call(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(argv)
    return code, out.getvalue(), err.getvalue()


_VOLATILE = {"seconds", "planning_time_s", "plot", "files", "wall_s"}


def _clean(obj: Any, ignore: frozenset[str]) -> Any:
    if isinstance(obj, dict):
        return {
            k: _clean(v, ignore)
            for k, v in obj.items()
            if k not in _VOLATILE and k not in ignore and not k.endswith("_seconds")
        }
    if isinstance(obj, list):
        return [_clean(v, ignore) for v in obj]
    return obj


def _output(stdout: str, folder: Path, ignore: frozenset[str]) -> Any:
    text = stdout.replace(str(folder), "{tmp}")
    try:
        data: Any = _clean(json.loads(text), ignore)
    except json.JSONDecodeError:
        data = text
    files = {
        str(p.relative_to(folder)): p.read_text(encoding="utf-8").replace(str(folder), "{tmp}")
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.suffix in (".xml", ".urdf", ".json", ".yaml")
    }
    return data, files


def _without(argv: list[str], names: tuple[str, ...], cmd: Any) -> list[str]:
    """``argv`` without the options ``names`` and their values."""
    takes_value = {
        o: not p.is_flag for p in cmd.params if p.param_type_name == "option" for o in p.opts
    }
    for p in cmd.params:
        if p.param_type_name == "option":
            for o in p.secondary_opts:
                takes_value[o] = False
    out, i = [], 0
    while i < len(argv):
        if argv[i] in names:
            i += 2 if takes_value.get(argv[i], False) else 1
            continue
        out.append(argv[i])
        i += 1
    return out


def _cases() -> list[Any]:
    params = []
    for path, spec in TABLE.items():
        for opt, kinds in spec.options.items():
            for kind, cases in kinds.items():
                for i, case in enumerate(cases):
                    params.append(
                        pytest.param(path, opt, kind, case, id=f"{path}|{opt}|{kind}|{i}")
                    )
    return params


@pytest.mark.parametrize(("path", "opt", "kind", "case"), _cases())
def test_option_does_what_it_says(
    path: str, opt: str, kind: str, case: Case, tmp_path: Path
) -> None:
    spec = TABLE[path]
    base_words = spec.base[kind]
    assert base_words is not None, f"{path}: no base call for {kind} robots"
    cmd = _commands()[path]
    fill = {"tmp": str(tmp_path / "x")}

    def words(ws: list[str] | tuple[str, ...]) -> list[str]:
        return [w.format(**fill) for w in ws]

    base = _without(words(base_words), (opt, *case.drop), cmd) + words(case.context)
    with_opt = [*base, opt, *words(case.value)]
    if case.expect == "refused":
        code, _, err = _call(with_opt)
        lines = err.strip().splitlines()
        assert code == 2, f"rtr {' '.join(with_opt)}: exit {code}, expected 2 (refused)"
        assert len(lines) == 1 and lines[0].startswith("error:"), err
        assert opt in lines[0], f"the refusal does not name {opt}: {lines[0]}"
        return
    fill["tmp"] = str(tmp_path / "with")
    with_opt = [*_without(words(base_words), (opt, *case.drop), cmd), *words(case.context)]
    with_opt += [opt, *words(case.value)]
    code, out, err = _call(with_opt)
    assert code == 0, f"rtr {' '.join(with_opt)}: exit {code}: {err}"
    if case.expect == "file":
        made = tmp_path / "with" / case.file
        assert made.is_file() and made.stat().st_size > 0, f"{opt} did not write {made}"
        return
    if case.expect == "runs":
        return
    fill["tmp"] = str(tmp_path / "base")
    base = [*_without(words(base_words), (opt, *case.drop), cmd), *words(case.context)]
    if case.base_value is not None:
        base += [opt, *words(case.base_value)]
    code_b, out_b, err_b = _call(base)
    assert code_b == 0, f"rtr {' '.join(base)}: exit {code_b}: {err_b}"
    got = _output(out, tmp_path / "with", spec.ignore)
    ref = _output(out_b, tmp_path / "base", spec.ignore)
    assert got != ref, f"rtr {path} {opt} {' '.join(case.value)}: accepted and changed nothing"


@pytest.mark.parametrize("command", ["atlas", "dexterity-map"])
def test_planar_commands_refuse_a_spatial_robot(command: str) -> None:
    code, _, err = _call([command, SPATIAL, "--json"])
    assert code == 2
    assert err.strip() == (
        f"error: rtr {command} computes the planar dexterity D_p; {SPATIAL} is spatial "
        "(`rtr dexterity` gives its D_s)"
    )
