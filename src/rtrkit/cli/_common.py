"""Parsing of command-line values (angles, lengths, lock lists) and output helpers."""

from __future__ import annotations

import contextlib
import json
import math
import re
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from rtrkit.model.errors import CommandError
from rtrkit.model.plausible import Range, problem
from rtrkit.model.robot import TENDON_NAMES, Robot, load_robot
from rtrkit.model.tendons import tendon_index

RobotArg = Annotated[
    str,
    typer.Argument(
        help="preset name (paper-prototype, planar-6, planar-7, spatial-7, tdr2-planar, "
        "tdr3-spatial) or robot YAML path"
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="print JSON for machines")]

console = Console()
err_console = Console(stderr=True)

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def parse_length_m(text: str, *, what: str = "length") -> float:
    """``3mm``, ``0.003m``, ``-2.5 mm`` or a bare number (metres) -> metres."""
    m = re.fullmatch(rf"\s*({_NUM})\s*(mm|cm|m)?\s*", text)
    if not m:
        raise CommandError(f"{what}: {text!r} is not a length (examples: 3mm, 0.003m, 0.003)")
    value = float(m.group(1)) * {"mm": 1e-3, "cm": 1e-2, "m": 1.0, None: 1.0}[m.group(2)]
    if not math.isfinite(value):
        raise CommandError(f"{what}: {text!r} is not finite")
    return value


def parse_angle_rad(text: str, *, what: str = "angle") -> float:
    """``16deg``, ``16°``, ``0.28rad`` or a bare number (degrees) -> radians."""
    m = re.fullmatch(rf"\s*({_NUM})\s*(deg|°|rad)?\s*", text)
    if not m:
        raise CommandError(f"{what}: {text!r} is not an angle (examples: 16deg, -19.43, 0.3rad)")
    value = float(m.group(1))
    if not math.isfinite(value):
        raise CommandError(f"{what}: {text!r} is not finite")
    return value if m.group(2) == "rad" else math.radians(value)


def _items(specs: Iterable[str]) -> Iterator[str]:
    """The non-empty, stripped comma-separated items of repeatable option values, in order."""
    for spec in specs:
        for item in spec.split(","):
            item = item.strip()
            if item:
                yield item


_LOCK_ITEM = re.compile(r"\s*(\d+)\s*(?:\.\.\s*(\d+)\s*)?(?:=(.*))?")


def parse_locks(robot: Robot, specs: Iterable[str], *, option: str = "--lock") -> dict[int, float]:
    """The one ``--lock`` syntax of every command -> {joint number (1-based): angle (deg)}.

    Comma-separated items, the option repeatable: ``3`` (joint 3 at 0°), ``3=16deg``,
    ``1..4`` (joints 1 to 4 at 0°), ``1..4=20`` (all at 20°), ``1..4=20,10,0,-5`` (one angle
    per joint of the range: after a range's ``=`` the bare numbers that follow are its
    angles). Angles as :func:`parse_angle_rad` (bare numbers: degrees). Every angle within
    its joint's own limit; a joint given twice at different angles is refused."""
    locks: dict[int, float] = {}
    for spec in specs:  # a range's angles never run on into the next --lock
        _parse_lock_value(robot, list(_items([spec])), option, locks)
    return locks


def _parse_lock_value(
    robot: Robot, tokens: list[str], option: str, locks: dict[int, float]
) -> None:
    i = 0
    while i < len(tokens):
        item = tokens[i]
        i += 1
        m = _LOCK_ITEM.fullmatch(item)
        if m is None:
            raise CommandError(
                f"{option}: {item!r} is not a joint number or range (give e.g. 3=16deg,2,4 "
                "or 1..4=20)"
            )
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        n = robot.n_joints
        for j in (a, b):
            if not 1 <= j <= n:
                raise CommandError(
                    f"{option}: joint {j} does not exist; {robot.name} has joints 1..{n}"
                )
        if b < a:
            raise CommandError(f"{option}: range {item!r} runs backwards; give {b}..{a}")
        joints = list(range(a, b + 1))
        texts = [] if m.group(3) is None else [m.group(3)]
        if m.group(2) is not None and texts:
            while len(texts) < len(joints) and i < len(tokens) and "=" not in tokens[i]:
                if ".." in tokens[i]:
                    break
                texts.append(tokens[i])
                i += 1
            if len(texts) not in (1, len(joints)):
                raise CommandError(
                    f"{option}: {len(texts)} angles for the {len(joints)} joints {a}..{b}; give "
                    f"one or {len(joints)} (lock other joints before the range or in another "
                    f"{option})"
                )
        if not texts:
            texts = ["0"]
        if len(texts) == 1:
            texts = texts * len(joints)
        for j, text in zip(joints, texts, strict=True):
            angle_deg = math.degrees(parse_angle_rad(text, what=f"{option} {j}"))
            lim = math.degrees(float(robot.limit_rad[j - 1]))
            if abs(angle_deg) > lim + 1e-9:
                raise CommandError(
                    f"{option}: joint {j} at {angle_deg:g}° is beyond its limit; valid range "
                    f"is ±{lim:g}°"
                )
            if j in locks and not math.isclose(locks[j], angle_deg):
                raise CommandError(
                    f"{option}: joint {j} given twice, at {locks[j]:g}° and {angle_deg:g}°"
                )
            locks[j] = angle_deg


def confined_locks(robot: Robot, specs: Iterable[str]) -> Any:
    """:func:`parse_locks` as the :class:`rtrkit.analysis.confined.Locks` of the local
    (collision-aware) workspace and dexterity."""
    from rtrkit.analysis.confined import Locks

    locks = parse_locks(robot, specs)
    js = tuple(sorted(locks))
    return Locks(js, tuple(math.radians(locks[j]) for j in js))


def check_displacements(robot: Robot, displacement_m: dict[int, float], option: str) -> None:
    """A tendon displacement within ±N·L (the robot's straight tendon length), the bound
    of the statics (same message as ``rtr statics``)."""
    bound = robot.n_joints * robot.pitch_m
    for k, d in displacement_m.items():
        if abs(d) > bound:
            raise CommandError(
                f"{option}: displacement_m {TENDON_NAMES[k]}: {d:g} m; valid range is "
                f"±{bound:.4g} m (N·L)"
            )


def check_tdr_locks(robot: Robot, locks: dict[int, float], *, option: str = "--lock") -> None:
    """On a TDR the joints of a segment share one angle per axis group (docs/model.md#ideal-kinematics), so a lock
    must hold all of a segment's joints of one group at one angle, or none of them."""
    if robot.segments is None or not locks:
        return
    for s in range(len(robot.segments)):
        for g, axis in enumerate("xy"):
            joints = [
                int(j) + 1
                for j in np.flatnonzero(
                    (np.asarray(robot.segment_index) == s) & (np.asarray(robot.axis_index) == g)
                )
            ]
            held = [locks[j] for j in joints if j in locks]
            if held and (len(held) != len(joints) or not np.allclose(held, held[0])):
                raise CommandError(
                    f"{option}: {robot.name} is a TDR (segments {robot.segments}); the "
                    f"{axis}-joints {joints} of segment {s + 1} share one angle, so lock all "
                    "of them at one angle or none"
                )


def parse_tendon_values(
    specs: Iterable[str],
    *,
    option: str,
    kind: str,
    index: Callable[[str], int] = tendon_index,
    ranges: Mapping[str, Range] | None = None,
) -> dict[int, float]:
    """``t2=3mm`` (repeatable) -> {tendon index: value (m or N)}; ``index`` maps a tendon
    name to its index (default t1..t4, docs/model.md#numbering; a routed robot's ``Routing.index``)."""
    out: dict[int, float] = {}
    for item in _items(specs):
        name, eq, value_text = item.partition("=")
        if not eq:
            raise CommandError(f"{option}: {item!r} needs the form t2=3mm")
        try:
            k = index(name)
        except Exception as exc:
            raise CommandError(f"{option}: {exc}") from None
        if k in out:
            raise CommandError(f"{option}: tendon {name} given twice")
        if kind == "length":
            out[k] = parse_length_m(value_text, what=f"{option} {name}")
            msg = problem(f"{option} {name}", out[k], "displacement_m", ranges)
            if msg is not None:
                raise CommandError(msg)
        else:
            try:
                out[k] = float(value_text.strip().removesuffix("N"))
            except ValueError:
                raise CommandError(f"{option}: {value_text!r} is not a tension in N") from None
            if not math.isfinite(out[k]):
                raise CommandError(f"{option} {name}: {value_text!r} is not a finite tension")
            if out[k] < 0:
                raise CommandError(f"{option} {name}: tension {out[k]} N < 0; a tendon cannot push")
            msg = problem(f"{option} {name}", out[k], "tension_n", ranges)
            if msg is not None:
                raise CommandError(msg)
    return out


def parse_group_angles(specs: Iterable[str]) -> dict[int, float]:
    """``x=-19.43deg`` (repeatable) -> {group (0 x, 1 y): angle rad}."""
    out: dict[int, float] = {}
    for item in _items(specs):
        name, eq, value = item.partition("=")
        g = {"x": 0, "y": 1}.get(name.strip().lower())
        if g is None or not eq:
            raise CommandError(f"--angle: {item!r} needs the form x=-19.43deg or y=10deg")
        out[g] = parse_angle_rad(value, what=f"--angle {name}")
    return out


def check_plausible(option: str, value: float, key: str, robot: Robot | None = None) -> None:
    """A command-line value within its plausible range (:mod:`rtrkit.model.plausible`,
    the robot file's overrides applied); a :class:`CommandError` with the unit hint else."""
    msg = problem(option, value, key, None if robot is None else robot.ranges)
    if msg is not None:
        raise CommandError(msg)


def get_robot(name_or_path: str) -> Robot:
    return load_robot(name_or_path)


def planar_only(robot: Robot, command: str) -> None:
    """Refuse a spatial robot in a command that computes planar quantities (D_p)."""
    if not robot.is_planar:
        raise CommandError(
            f"rtr {command} computes the planar dexterity D_p; {robot.name} is spatial "
            "(`rtr dexterity` gives its D_s)"
        )


def to_jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def print_json(obj: Any) -> None:
    print(json.dumps(to_jsonable(obj), indent=2))


def table(title: str, columns: list[str], rows: Iterable[Iterable[Any]]) -> Any:
    """A rich table of ``rows``; when it is wider than the console (rich reads COLUMNS), its
    columns go into several tables, each repeating the first column (the row's key) and
    each fitting the width: no header or value is cut ("…") or wrapped (issue 24)."""
    body = [[_fmt(v) for v in row] for row in rows]
    whole = _table(title, columns, body)
    width = console.width
    if len(columns) <= 2 or _natural_width(whole) <= width:
        return _titled(whole)
    from rich.console import Group

    parts: list[list[int]] = []
    current: list[int] = []
    for k in range(1, len(columns)):
        trial = [0, *current, k]
        if current and _natural_width(_table(title, columns, body, trial)) > width:
            parts.append(current)
            current = [k]
        else:
            current.append(k)
    parts.append(current)
    return Group(
        *[
            _titled(_table(title if i == 0 else f"{title} (continued)", columns, body, [0, *cols]))
            for i, cols in enumerate(parts)
        ]
    )


def _table(
    title: str, columns: list[str], body: list[list[str]], keep: list[int] | None = None
) -> Table:
    keep = list(range(len(columns))) if keep is None else keep
    t = Table(title=title, title_justify="left")
    for k in keep:
        c = columns[k]
        t.add_column(
            c,
            justify="right" if c not in ("state", "axis", "field", "tendon") else "left",
            no_wrap=True,
        )
    for row in body:
        t.add_row(*[row[k] for k in keep])
    return t


def _titled(t: Table) -> Any:
    """``t``, or where its title is wider than the table (rich would wrap the title to the
    table's width, e.g. a narrow "(continued)" part), the title as a line of its own above
    the untitled table: it then wraps at the terminal's width only."""
    from rich.cells import cell_len

    title = t.title
    if not isinstance(title, str) or cell_len(title) <= _natural_width(t):
        return t
    from rich.console import Group
    from rich.text import Text

    t.title = None
    return Group(Text(title, style="table.title", justify="left"), t)


def _natural_width(t: Table) -> int:
    """The width ``t`` takes when nothing limits it (borders and padding included)."""
    from rich.measure import Measurement

    return Measurement.get(console, console.options.update(max_width=10_000), t).maximum


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return str(v)


@contextlib.contextmanager
def progress_bar(description: str, *, enabled: bool = True) -> Iterator[Callable[[int, int], None]]:
    """A rich progress bar on stderr (time taken and the estimate of the time left);
    yields ``update(done, total)``."""
    if not enabled:
        yield lambda done, total: None
        return
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),  # the estimate of what is left
        console=err_console,
        transient=True,
    ) as prog:
        task = prog.add_task(description, total=None)

        def update(done: int, total: int) -> None:
            prog.update(task, completed=done, total=total)

        yield update


@contextlib.contextmanager
def replay_progress(title: str | None = None) -> Iterator[Callable[[str, float, float], None]]:
    """Progress on stderr: a bar ``title`` for the planning search (its expansions and tree
    samples against the scenario's count budget, :mod:`rtrkit.planning.progress`: the time
    left it shows, "≤ 0:00:31", is the most the search can take at its pace) and a bar with the time left
    for each MuJoCo replay; yields ``on_progress(label, done_s, total_s)``, one bar per
    label (damping factor) while its replay runs."""
    from rich.progress import (
        BarColumn,
        Progress,
        SpinnerColumn,
        TaskProgressColumn,
        TextColumn,
        TimeRemainingColumn,
    )

    from rtrkit.planning import progress as search_progress

    class _TimeLeft(TimeRemainingColumn):  # "≤ 0:00:31" for the search: a bound
        def render(self, task: Any) -> Any:
            text = super().render(task)
            if task.fields.get("bound") and not task.finished:
                text.plain = "≤" + text.plain
            return text

    columns = (
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(bar_width=24),
        TaskProgressColumn(),
        _TimeLeft(),
    )
    with Progress(*columns, console=err_console, transient=True) as bar:
        search = None if title is None else bar.add_task(title, total=None)
        tasks: dict[str, Any] = {}  # label -> the task of its replay now running

        def on_search(done: int, budget: int) -> None:
            if search is None:
                return
            if done == 0:  # a search starts (again, in a later round of the replay loop)
                bar.reset(search, total=budget, description=f"{title}: search", bound=True)
            bar.update(search, completed=done, total=budget)

        def on_progress(label: str, done: float, total: float) -> None:
            if label not in tasks:  # a replay starts (again, in a later round)
                tasks[label] = bar.add_task(label, total=total)
                if search is not None:  # the search before it has ended
                    total = bar.tasks[search].total or 1
                    bar.update(search, description=f"{title}: searched", completed=total)
            bar.update(tasks[label], completed=done, total=total)
            if done >= total:
                bar.remove_task(tasks.pop(label))

        with search_progress.listen(on_search):
            yield on_progress


def parse_target_m(text: str) -> tuple[float, float, float]:
    """``X,Y,Z`` lengths (bare numbers: metres) in the base frame -> metres."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != 3:
        raise CommandError(
            f"--target {text!r}: give X,Y,Z in the base frame, e.g. 0,-20mm,20mm (bare numbers: metres)"
        )
    x, y, z = (parse_length_m(p, what="--target") for p in parts)
    for c, v in zip("xyz", (x, y, z), strict=True):
        check_plausible(f"--target {c}", v, "position_m")
    return x, y, z


def parse_ints(text: str, what: str) -> list[int]:
    """A comma list of joint counts, e.g. ``2,2,2``."""
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CommandError(f"{what} {text!r}: give joint counts per division, e.g. 2,2,2") from None


def parse_floats(text: str, what: str) -> list[float]:
    """A comma list of numbers, e.g. length fractions ``0.33,0.47,0.2``."""
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CommandError(
            f"{what} {text!r}: give fractions of the length, e.g. 0.33,0.47,0.2"
        ) from None


def fmt_pct(v: float) -> str:
    """A fraction as a percentage with two decimals; "-" when not finite."""
    return f"{100 * v:.2f}%" if math.isfinite(v) else "-"


def stability_text(eigenvalues: Sequence[float], stable: bool, nothing_free: str) -> str:
    """``stable (smallest stiffness eigenvalue … N·m/rad)`` / ``UNSTABLE (…)``, or
    ``nothing_free`` (e.g. every joint locked or on a stop) where there are no eigenvalues."""
    if not eigenvalues:
        return nothing_free
    return (
        f"{'stable' if stable else 'UNSTABLE'} "
        f"(smallest stiffness eigenvalue {min(eigenvalues):.4g} N·m/rad)"
    )
