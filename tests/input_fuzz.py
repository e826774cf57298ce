"""A generated fuzz of bad inputs (issue 21, part 5), shared by tests/test_input_fuzz.py and
benchmarks/bench_input_fuzz.py.

Every case is a robot file, a scenario file, a measurement folder or a command line that is
wrong by construction (a value in another unit, of the wrong type, non-finite, negative,
out of range; a misspelt or missing key; malformed YAML or CSV; a garbage option value), built
from a seeded :class:`random.Random`. A case runs in-process: the CLI entry point
``rtrkit.cli.run([...])`` (robot files, command lines) or the loader (scenarios, measurement
folders, as the CLI would report their error). :func:`verdict` says what is wrong with an
outcome: anything but exit status 2 with one line on stderr (or the documented list: one
summary line ``...: N problems:`` and N indented lines), a traceback, or exit 0 with a value
outside the plausible range.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import random
import re
import shutil
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

GOOD_ROBOT: dict[str, Any] = {
    "name": "fuzz",
    "joints": {"axes": "alternate", "count": 5, "limit_deg": 54.0, "k_free": 0.01, "k_lock": None},
    "geometry": {"d1": 0.005, "d3": 0.005, "r": 0.004, "tip_offset": 0.01},
    "friction": {"mu": 0.05},
    "dynamics": {"link_mass": 0.001, "joint_damping": 1e-4},
}

GOOD_SCENARIO: dict[str, Any] = {
    "name": "fuzz",
    "robot": "planar-7",
    "link_radius": 0.002,
    "start": {"tension_n": [0.1, 0.0, 0.0, 0.0]},
    "obstacles": [
        {"type": "box", "name": "shelf", "centre": [-0.035, 0.059], "size": [0.05, 0.006]},
        {"type": "circle", "name": "post", "centre": [-0.02853, 0.02761], "radius": 0.00649},
    ],
    "goal": {"tip_position": [-0.01834, 0.05076], "position_tolerance": 0.0015},
    "planner": {"time_limit_s": 5.0, "max_steps": 4},
}


@dataclass
class Case:
    kind: str  # robot | scenario | experiments | argv
    label: str
    argv: list[str] | None = None
    loader: Callable[[], Any] | None = None


@dataclass
class Outcome:
    rc: int
    out: str
    err: str


# ---- mutations ----------------------------------------------------------------------------

_JUNK: list[Any] = ["abc", "0.005", True, None, [], {}, [1, 2], float("nan"), float("inf"), -1e300]


def _leaves(d: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(d, dict):
        return [p for k, v in d.items() for p in _leaves(v, (*path, k))] or [path]
    if isinstance(d, list):
        return [p for i, v in enumerate(d) for p in _leaves(v, (*path, i))] or [path]
    return [path]


def _get(d: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        d = d[p]
    return d


def _set(d: Any, path: tuple[Any, ...], value: Any) -> None:
    for p in path[:-1]:
        d = d[p]
    d[path[-1]] = value


def _del(d: Any, path: tuple[Any, ...]) -> None:
    for p in path[:-1]:
        d = d[p]
    del d[path[-1]]


_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _dump(data: Any) -> str:
    return yaml.dump(data, Dumper=_DUMPER, sort_keys=False)


# Robot-file mutations that are wrong by construction: (label, change(data, rng)).
def _robot_mutations() -> list[tuple[str, Callable[[dict[str, Any], random.Random], None]]]:
    lengths = [
        ("geometry", "d1"),
        ("geometry", "d3"),
        ("geometry", "r"),
        ("geometry", "tip_offset"),
    ]
    m: list[tuple[str, Callable[[dict[str, Any], random.Random], None]]] = []
    for p in lengths:
        m.append((f"mm {p[-1]}", lambda d, r, p=p: _set(d, p, _get(d, p) * 1000)))
        m.append((f"cm {p[-1]}", lambda d, r, p=p: _set(d, p, _get(d, p) * 100 + 0.3)))
        m.append((f"neg {p[-1]}", lambda d, r, p=p: _set(d, p, -_get(d, p))))
    m += [
        (
            "rad limit",
            lambda d, r: _set(d, ("joints", "limit_deg"), math.radians(r.uniform(10, 89))),
        ),
        ("limit 0", lambda d, r: _set(d, ("joints", "limit_deg"), 0)),
        ("limit 120", lambda d, r: _set(d, ("joints", "limit_deg"), r.uniform(91, 400))),
        ("limit list len", lambda d, r: _set(d, ("joints", "limit_deg"), [54.0] * r.randint(1, 4))),
        (
            "limit list rad",
            lambda d, r: _set(d, ("joints", "limit_deg"), [40, 40, 0.6, 35, 30]),
        ),
        ("k_free 0", lambda d, r: _set(d, ("joints", "k_free"), 0.0)),
        ("k_free huge", lambda d, r: _set(d, ("joints", "k_free"), 10 ** r.uniform(3, 12))),
        ("k_lock 0", lambda d, r: _set(d, ("joints", "k_lock"), 0.0)),
        ("k_lock huge", lambda d, r: _set(d, ("joints", "k_lock"), 10 ** r.uniform(7, 30))),
        ("mass grams", lambda d, r: _set(d, ("dynamics", "link_mass"), float(r.randint(1, 50)))),
        ("mass neg", lambda d, r: _set(d, ("dynamics", "link_mass"), -0.001)),
        ("mu neg", lambda d, r: _set(d, ("friction", "mu"), -r.uniform(0.01, 1))),
        ("mu huge", lambda d, r: _set(d, ("friction", "mu"), r.uniform(2.1, 100))),
        (
            "axes typo",
            lambda d, r: _set(d, ("joints", "axes"), r.choice(["alternating", "X", "xy", "z"])),
        ),
        ("axes bad", lambda d, r: _set(d, ("joints", "axes"), ["x", "z", "y", "x", "x"])),
        (
            "axes empty",
            lambda d, r: (_set(d, ("joints", "axes"), []), _del(d, ("joints", "count"))),
        ),
        ("count 0", lambda d, r: _set(d, ("joints", "count"), r.choice([0, -3, 10_000]))),
        ("segments sum", lambda d, r: _set(d, ("segments",), [2, 2])),
        ("plausible key", lambda d, r: _set(d, ("plausible",), {"lenght_m": [0, 1]})),
        ("plausible pair", lambda d, r: _set(d, ("plausible",), {"link_length_m": [1, 0]})),
        ("unknown top", lambda d, r: _set(d, (r.choice(["nmae", "geometryy", "joint"]),), 1)),
        ("unknown nested", lambda d, r: _set(d, ("geometry", "d11"), 0.005)),
        (
            "missing",
            lambda d, r: _del(
                d, r.choice([("name",), ("joints",), ("geometry",), ("geometry", "r")])
            ),
        ),
    ]
    for p in [
        ("geometry", "d1"),
        ("joints", "limit_deg"),
        ("joints", "k_free"),
        ("friction", "mu"),
        ("name",),
    ]:
        m.append((f"junk {p[-1]}", lambda d, r, p=p: _set(d, p, _junk_for(p, r))))
    return m


def _junk_for(path: tuple[Any, ...], rng: random.Random) -> Any:
    value = rng.choice(_JUNK)
    if path == ("name",):
        return rng.choice([None, 5, [], {}, ""])
    if isinstance(value, list) and path[-1] == "limit_deg" and len(value) == 0:
        return "abc"
    return value


def _apply(
    data: dict[str, Any],
    picks: list[tuple[str, Callable[[dict[str, Any], random.Random], None]]],
    rng: random.Random,
) -> str:
    """Apply the mutations (one that no longer applies after an earlier one is skipped;
    when none applied, a misspelt key makes the case bad). The label of what applied."""
    done = []
    for label, change in picks:
        try:
            change(data, rng)
        except (KeyError, TypeError, IndexError, AttributeError, ValueError):
            continue
        done.append(label)
    if not done:
        if isinstance(data, Path):  # a measurement folder
            _edit_yaml(data, lambda d: d.__setitem__("fuzz_unknown_key", 1))
        else:
            data["fuzz_unknown_key"] = 1
        done.append("unknown key")
    return " + ".join(done)


_BAD_TEXT = [
    "geometry: {d1: 0.005\n",
    "- 1\n- 2\n",
    "",
    "name: [\n",
    ":\n  - :",
    "\t\tname: x\n",
    "42\n",
]


def robot_cases(n: int, rng: random.Random, workdir: Path) -> list[Case]:
    muts = _robot_mutations()
    cases = []
    for i in range(n):
        path = workdir / f"robot-{i}.yaml"
        if rng.random() < 0.06:
            path.write_text(rng.choice(_BAD_TEXT))
            label = "bad text"
        else:
            data = copy.deepcopy(GOOD_ROBOT)
            label = _apply(data, rng.sample(muts, rng.choice([1, 1, 1, 2, 3])), rng)
            path.write_text(_dump(data))
        cmd = rng.choice(
            [["info", str(path)], ["info", str(path), "--json"], ["pose", str(path), "--json"]]
        )
        cases.append(Case("robot", label, argv=cmd))
    return cases


# ---- scenarios ------------------------------------------------------------------------------


# values of the wrong type for each key (a string is a valid name, [] valid obstacles)
_SCENARIO_JUNK: dict[str, list[tuple[tuple[str], Any]]] = {
    key: [((key,), v) for v in values]
    for key, values in {
        "link_radius": ["abc", "0.005", True, None, [], {}, [1, 2]],
        "name": [None, 5, [], {}, True],
        "goal": ["abc", None, [], [1, 2], True],
        "obstacles": ["abc", {}, [1, 2], True, None],
    }.items()
}


def _scenario_mutations() -> list[tuple[str, Callable[[dict[str, Any], random.Random], None]]]:
    def mm(path: tuple[Any, ...]) -> Callable[[dict[str, Any], random.Random], None]:
        return lambda d, r: _set(d, path, _get(d, path) * 1000)

    return [
        ("mm link_radius", mm(("link_radius",))),
        ("mm circle radius", mm(("obstacles", 1, "radius"))),
        ("mm centre", mm(("obstacles", 0, "centre", 1))),
        ("mm size", mm(("obstacles", 0, "size", 0))),
        ("mm tip", mm(("goal", "tip_position", 0))),
        ("mm tolerance", mm(("goal", "position_tolerance"))),
        ("cm tip", lambda d, r: _set(d, ("goal", "tip_position", 1), 5.076)),
        ("tension", lambda d, r: _set(d, ("start", "tension_n", 0), 10 ** r.uniform(2, 9))),
        ("tension neg", lambda d, r: _set(d, ("start", "tension_n", 1), -0.5)),
        ("tension len", lambda d, r: _set(d, ("start", "tension_n"), [0.1, 0.1])),
        ("time neg", lambda d, r: _set(d, ("planner", "time_limit_s"), -1.0)),
        ("steps 0", lambda d, r: _set(d, ("planner", "max_steps"), 0)),
        ("step deg", lambda d, r: _set(d, ("planner", "angle_step_deg"), r.choice([0, 0.1, 100]))),
        ("weight", lambda d, r: _set(d, ("planner", "weight"), 0.5)),
        ("type typo", lambda d, r: _set(d, ("obstacles", 1, "type"), "circl")),
        (
            "spatial on planar",
            lambda d, r: d["obstacles"].append(
                {"type": "sphere", "centre": [0, 0.02, 0.06], "radius": 0.006}
            ),
        ),
        ("robot missing", lambda d, r: _set(d, ("robot",), "planar-77")),
        (
            "goal both",
            lambda d, r: _set(d, ("goal",), {"theta_deg": [0.0] * 7, "tip_position": [0, 0.05]}),
        ),
        ("goal none", lambda d, r: _set(d, ("goal",), {})),
        ("goal theta len", lambda d, r: _set(d, ("goal",), {"theta_deg": [10.0] * 3})),
        (
            "goal theta beyond",
            lambda d, r: _set(d, ("goal",), {"theta_deg": [r.uniform(55, 300)] + [0.0] * 6}),
        ),
        ("start theta len", lambda d, r: _set(d, ("start", "theta_deg"), [0.0] * 4)),
        ("heading+direction", lambda d, r: _set(d, ("goal", "direction"), [0, 0, 1])),
        ("unknown", lambda d, r: _set(d, (r.choice(["link_radiu", "obstacle", "planer"]),), 1)),
        ("unknown planner", lambda d, r: _set(d, ("planner", "timelimit"), 1)),
        (
            "junk",
            lambda d, r: _set(d, *r.choice(list(_SCENARIO_JUNK.items())[r.randrange(4)][1])),
        ),
        ("nan", lambda d, r: _set(d, ("obstacles", 1, "centre", 0), float("nan"))),
        (
            "polygon 2",
            lambda d, r: d["obstacles"].append(
                {"type": "polygon", "vertices": [[0, 0.1], [0.01, 0.1]]}
            ),
        ),
        ("missing name", lambda d, r: _del(d, ("name",))),
    ]


def scenario_cases(n: int, rng: random.Random, workdir: Path) -> list[Case]:
    from rtrkit.planning.scenario import Scenario

    muts = _scenario_mutations()
    cases = []
    for i in range(n):
        path = workdir / f"scenario-{i}.yaml"
        if rng.random() < 0.05:
            path.write_text(rng.choice(_BAD_TEXT))
            label = "bad text"
        else:
            data = copy.deepcopy(GOOD_SCENARIO)
            label = _apply(data, rng.sample(muts, rng.choice([1, 1, 2, 3])), rng)
            path.write_text(_dump(data))
        cases.append(Case("scenario", label, loader=lambda p=path: Scenario.load(p)))
    return cases


# ---- measurement folders ---------------------------------------------------------------------


def _edit_yaml(folder: Path, change: Callable[[dict[str, Any]], None]) -> None:
    p = folder / "experiments.yaml"
    data = yaml.load(p.read_text(), Loader=_LOADER)
    change(data)
    p.write_text(_dump(data))


def _edit_csv(
    folder: Path, change: Callable[[list[list[str]], random.Random], None], rng: random.Random
) -> None:
    p = next(iter(sorted(folder.glob("*.csv"))))
    rows = [line.split(",") for line in p.read_text().splitlines()]
    change(rows, rng)
    p.write_text("\n".join(",".join(r) for r in rows) + "\n")


def _csv_scale(rows: list[list[str]], rng: random.Random) -> None:
    for r in rows[1:]:
        r[3:6] = [repr(float(v) * 1000) for v in r[3:6]]


def _csv_cell(rows: list[list[str]], rng: random.Random) -> None:
    i = rng.randrange(1, len(rows))
    rows[i][rng.randrange(0, 6)] = rng.choice(["abc", "", "nan", "inf", "1e999", "0x1"])


def _csv_header(rows: list[list[str]], rng: random.Random) -> None:
    rows[0][rng.randrange(0, 6)] = rng.choice(["x_mm", "frm", "Link"])


def _csv_short(rows: list[list[str]], rng: random.Random) -> None:
    rows[rng.randrange(1, len(rows))].pop()


def _csv_link(rows: list[list[str]], rng: random.Random) -> None:
    rows[rng.randrange(1, len(rows))][1] = str(rng.choice([8, 99, -1]))


def _experiment_mutations() -> list[tuple[str, Callable[[Path, random.Random], None]]]:
    def y(
        fn: Callable[[dict[str, Any], random.Random], None],
    ) -> Callable[[Path, random.Random], None]:
        return lambda f, r: _edit_yaml(f, lambda d: fn(d, r))

    def c(
        fn: Callable[[list[list[str]], random.Random], None],
    ) -> Callable[[Path, random.Random], None]:
        return lambda f, r: _edit_csv(f, fn, r)

    return [
        ("csv mm", c(_csv_scale)),
        ("csv cell", c(_csv_cell)),
        ("csv header", c(_csv_header)),
        ("csv short row", c(_csv_short)),
        ("csv link", c(_csv_link)),
        ("tension mN", y(lambda d, r: d["experiments"][0]["tension_n"].update(t2=980.0))),
        ("tension neg", y(lambda d, r: d["experiments"][0]["tension_n"].update(t2=-1.0))),
        ("tension name", y(lambda d, r: d["experiments"][0]["tension_n"].update(t7=1.0))),
        ("offset mm", y(lambda d, r: d["markers"][1].__setitem__(0, [6.0, 0.0, 5.0]))),
        ("offset short", y(lambda d, r: d["markers"][1].__setitem__(0, [0.006, 0.0]))),
        (
            "lock beyond",
            y(lambda d, r: d["experiments"][0].__setitem__("locked", {2: r.uniform(55, 500)})),
        ),
        ("lock joint", y(lambda d, r: d["experiments"][0].__setitem__("locked", {99: 0.0}))),
        (
            "payload grams",
            y(
                lambda d, r: d["experiments"][0].__setitem__(
                    "payload", {"mass_kg": 20.0, "pulley_m": [0, 0.12, 0.05]}
                )
            ),
        ),
        (
            "pulley mm",
            y(
                lambda d, r: d["experiments"][0].__setitem__(
                    "payload", {"mass_kg": 0.002, "pulley_m": [0, 120.0, 50.0]}
                )
            ),
        ),
        ("unknown", y(lambda d, r: d["experiments"][0].__setitem__("tensions", {}))),
        ("robot", y(lambda d, r: d.__setitem__("robot", "no-such-robot"))),
        ("csv missing", y(lambda d, r: d["experiments"][0].__setitem__("markers_csv", "nope.csv"))),
        (
            "dup id",
            y(lambda d, r: d["experiments"][1].__setitem__("id", d["experiments"][0]["id"])),
        ),
        ("tracker", y(lambda d, r: d.__setitem__("tracker_to_base", [[1, 0, 0], [0, 1, 0]]))),
        ("no experiments", y(lambda d, r: d.__setitem__("experiments", []))),
    ]


def experiment_cases(n: int, rng: random.Random, workdir: Path, template: Path) -> list[Case]:
    from rtrkit.analysis.calibration.measurements import load_measurements

    muts = _experiment_mutations()
    cases = []
    for i in range(n):
        folder = workdir / f"meas-{i}"
        shutil.copytree(template, folder)
        label = _apply(folder, rng.sample(muts, rng.choice([1, 1, 2, 3])), rng)  # type: ignore[arg-type]
        cases.append(Case("experiments", label, loader=lambda f=folder: load_measurements(f)))
    return cases


# ---- command lines ----------------------------------------------------------------------------

_BAD_OPTIONS: dict[str, list[str]] = {
    "--lock": [
        "0",
        "8",
        "1..9",
        "3=99",
        "3=1.2rad",
        "3=abc",
        "1..4=1,2",
        "x",
        "3==4",
        "-1",
        "4..2",
        "3=1e400",
        "3=nan",
        "1..3=10,20",
        "2=60,2=10",
        "3=16deg,3=17deg",
        "..",
    ],
    "--pull": [
        "t2=5",
        "t2=abc",
        "t5=1mm",
        "t2",
        "t2=1e400",
        "t2=150mm",
        "t2=nan",
        "t1=3mm,t1=2mm",
        "t2=3 inches",
        "t2=1km",
        "t2=-2",
    ],
    "--angle": ["x=200deg", "z=10", "x=abc", "x=10rad", "x", "x=1e400"],
    "--tension": [
        "t1=1e6",
        "t1=-1",
        "t1=abc",
        "t1=100",
        "t9=1",
        "t1=nan",
        "t1=5e1N,t1=2",
        "t1=1kN",
        "t1=51",
    ],
    "--tip-force": ["0,2000,0", "1,2", "a,b,c", "0,0,inf", "0,0,1e9", "", "0,0,0,0"],
}

_STATICS_EXTRA: list[list[str]] = [
    ["--gravity", "0,0,-9.81", "--link-mass", "5"],
    ["--gravity", "0,0,-9.81", "--link-mass", "1"],
    ["--payload", "500", "--pulley", "0,0.12,0.05"],
    ["--payload", "0.002", "--pulley", "0,120,50"],
    ["--payload", "-1", "--pulley", "0,0.12,0.05"],
]


def argv_cases(n: int, rng: random.Random) -> list[Case]:
    cases = []
    robots = ["planar-7", "spatial-7", "paper-prototype"]
    for _ in range(n):
        rb = rng.choice(robots)
        if rng.random() < 0.5:
            opt = rng.choice(["--lock", "--pull", "--angle"])
            argv = ["pose", rb, opt, rng.choice(_BAD_OPTIONS[opt]), "--json"]
            if rng.random() < 0.3:
                argv += ["--lock", rng.choice(["2,4", "1..2=5", "3=16deg"])]
        else:
            argv = ["statics", rb, "--json"]
            good_tension = ["--tension", rng.choice(["t1=0.5", "t2=0.2"])]
            if rng.random() < 0.2:
                argv += good_tension + rng.choice(_STATICS_EXTRA)
            else:
                opt = rng.choice(["--lock", "--pull", "--tension", "--tip-force"])
                argv += [opt, rng.choice(_BAD_OPTIONS[opt])]
                if opt != "--tension":
                    argv += good_tension
        cases.append(Case("argv", " ".join(argv[2:]), argv=argv))
    return cases


def make_template(folder: Path) -> Path:
    """A good measurement folder of the paper's prototype (7 joints): base and link markers,
    two experiments of two frames each, tracker coordinates within half a metre (written
    directly: the loader validates, it fits nothing)."""
    folder.mkdir(parents=True, exist_ok=True)
    markers: dict[int, list[list[float]]] = {
        0: [[0.02, 0.0, 0.0], [0.0, 0.02, 0.0], [-0.02, -0.02, 0.0]],
        **{k: [[0.006, 0.0, 0.005]] for k in range(1, 8)},
    }
    experiments = [
        {
            "id": "free-t2",
            "locked": {},
            "tension_n": {"t2": 0.98},
            "payload": None,
            "markers_csv": "free-t2.csv",
        },
        {
            "id": "lock-t1",
            "locked": {2: 10.0},
            "tension_n": {"t1": 0.5},
            "payload": {"mass_kg": 0.002, "pulley_m": [0.0, 0.12, 0.05]},
            "markers_csv": "lock-t1.csv",
        },
    ]
    data = {
        "robot": "paper-prototype",
        "tracker_to_base": "estimate",
        "markers": markers,
        "experiments": experiments,
    }
    (folder / "experiments.yaml").write_text(_dump(data))
    for e in experiments:
        rows = ["frame,link,marker,x_m,y_m,z_m"]
        for frame in range(2):
            for link, offs in markers.items():
                for i, off in enumerate(offs):
                    xyz = [0.3 + off[0], 0.2 + off[1], 0.1 + 0.01 * link + 0.001 * frame + off[2]]
                    rows.append(f"{frame},{link},{i}," + ",".join(f"{v:.6f}" for v in xyz))
        (folder / str(e["markers_csv"])).write_text("\n".join(rows) + "\n")
    return folder


def generate(n: int, seed: int, workdir: Path, template: Path) -> list[Case]:
    """``n`` cases (robot 30 %, scenario 25 %, experiments 15 %, command lines 30 %), from
    ``seed``; files under ``workdir``; ``template`` a good measurement folder."""
    rng = random.Random(seed)
    n_robot, n_scen, n_exp = int(0.30 * n), int(0.25 * n), int(0.15 * n)
    n_argv = n - n_robot - n_scen - n_exp
    for sub in ("r", "s", "m"):
        (workdir / sub).mkdir(parents=True, exist_ok=True)
    return (
        robot_cases(n_robot, rng, workdir / "r")
        + scenario_cases(n_scen, rng, workdir / "s")
        + experiment_cases(n_exp, rng, workdir / "m", template)
        + argv_cases(n_argv, rng)
    )


# ---- running and judging ----------------------------------------------------------------------


def run_case(case: Case) -> Outcome:
    """The case in-process: ``rtrkit.cli.run`` for a command line; the loader otherwise,
    its error reported as the CLI reports it (``error: <message>``, exit status 2)."""
    from rtrkit.cli import run
    from rtrkit.model.errors import RtrError

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            if case.argv is not None:
                rc = run(case.argv)
            else:
                assert case.loader is not None
                case.loader()
                rc = 0
        except RtrError as exc:
            print(f"error: {exc}", file=err)
            rc = 2
        except Exception:  # anything else is a finding: keep the traceback
            traceback.print_exc(file=err)
            rc = 1
    return Outcome(rc, out.getvalue(), err.getvalue())


_SUMMARY = re.compile(r"^error: .*: (\d+) problems:$")


def verdict(case: Case, outcome: Outcome) -> str | None:
    """``None`` when the outcome is as documented; else what is wrong."""
    if "Traceback" in outcome.err:
        return "traceback"
    if outcome.rc == 0:
        return _absurd(outcome.out) or "exit 0 on a bad input"
    if outcome.rc != 2:
        return f"exit {outcome.rc}"
    lines = outcome.err.splitlines()
    if len(lines) == 1 and lines[0].startswith("error: "):
        return None
    m = _SUMMARY.match(lines[0]) if lines else None
    if m and int(m.group(1)) == len(lines) - 1 and all(line.startswith("  ") for line in lines[1:]):
        return None
    return f"stderr is not one line or the problems list: {outcome.err!r}"


def _absurd(stdout: str) -> str | None:
    """A value of the JSON answer outside the plausible range (positions beyond 2 m, angles
    beyond 90°, tensions beyond 50 N)."""
    try:
        data = json.loads(stdout)
    except ValueError:
        return None
    found: list[str] = []

    def walk(v: Any, key: str) -> None:
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, str(k))
        elif isinstance(v, list):
            for x in v:
                walk(x, key)
        elif isinstance(v, float | int) and not isinstance(v, bool):
            if key.endswith("_m") and abs(v) > 2.0:
                found.append(f"{key} = {v}")
            if key == "theta_deg" and abs(v) > 90.0:
                found.append(f"{key} = {v}")
            if key.startswith("tension") and abs(v) > 50.0:
                found.append(f"{key} = {v}")

    walk(data, "")
    return f"absurd answer: {', '.join(found[:3])}" if found else None
