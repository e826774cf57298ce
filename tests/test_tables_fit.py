"""Tables fit the terminal (issue 24): at 80 and at 200 columns no line of a command's output
is wider than the terminal, no header or value is cut ("…"), and the tables at 80 columns
hold the same headers and values as at 200 (a table too wide for 80 columns goes on in a
second table that repeats its first column, instead of cutting or wrapping cells).

The commands run in-process (``rtrkit.cli.run``; the width is set on the CLI's rich
consoles, as rich sets it from COLUMNS when the console is made) and a few as processes
with COLUMNS in their environment. Cells are read back from rich's box characters; timing
columns and rows (seconds) are left out of the comparison, as they differ between runs.

Also here: ``rtr dexterity`` says "unreachable" in its table and JSON at a target out of
reach (RTR and TDR alike), and ``--compare tdr:3,3`` puts both in one table.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cli_cases import DEXTERITY_CASES
from rtrkit.cli import _common, run

ELLIPSIS = "…"

#: small cases of every table-printing command ({tmp}: the test's folder)
COMMANDS: dict[str, list[str]] = {
    "info": ["info", "paper-prototype"],
    "pose": ["pose", "spatial-7", "--lock", "3=16deg,2,4,6", "--pull", "t2=3mm"],
    "statics": ["statics", "paper-prototype", "--lock", "2,4,6", "--tension", "t1=0.98"],
    "statics routed": ["statics", "tdr2-planar", "--tension", "s2.t1=0.5"],
    "stiffness": ["stiffness", "paper-prototype"],
    "workspace": [
        "workspace",
        "planar-6",
        "--compare",
        "tdr:3,3",
        "--compare",
        "tdr:2,2,2",
        "--step",
        "1mm",
    ],
    **DEXTERITY_CASES,
    "dexterity-map": ["dexterity-map", "planar-6", "--samples", "40", "--resolution", "4"],
    "atlas": [
        "atlas",
        "planar-6",
        "--serial",
        "--y",
        "0mm",
        "--z",
        "40mm",
        "--divisions",
        "3",
    ],
    "design-sweep": [
        "design-sweep",
        "planar-6",
        "--serial",
        "--joints",
        "4",
        "--limit",
        "45",
        "--step",
        "2mm",
    ],
    "coupling": ["coupling", "tdr2-planar", "--steps", "3"],
    "reproduce table2": ["reproduce", "table2"],
    "schema": ["schema", "robot"],
    "measure-synth": ["measure-synth", "paper-prototype", "--out", "{tmp}/m", "--frames", "3"],
    "plan": ["plan", "narrow-gap", "--no-animation", "--no-statics", "--out", "{tmp}/plan"],
    # on the folder measure-synth writes first (see the test)
    "calibrate": ["calibrate", "{tmp}/m", "--bootstrap", "0", "--no-plot"],
}

#: commands whose output has no boxed rich table (only the width and "…" are checked)
PLAIN = ("measure-synth", "schema", "calibrate")  # calibrate: borderless tables
TIMING = ("second", "time", "s/")


def _timing(text: str) -> bool:
    t = text.strip().lower()
    return t in ("s", "seconds") or any(w in t for w in TIMING)


def table_cells(text: str) -> list[tuple[str, str, int, str, str]]:
    """(first header, row key, occurrence of the key, header, value) of every body cell of
    every rich table in ``text``, timing columns and rows left out."""
    out: list[tuple[str, str, int, str, str]] = []
    headers: list[str] = []
    seen: dict[tuple[str, str], int] = {}
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("┏"):
            headers, seen = [], {}
        elif s.startswith("┃"):
            headers = [c.strip() for c in s.strip("┃").split("┃")]
        elif s.startswith("│") and headers:
            cells = [c.strip() for c in s.strip("│").split("│")]
            key = cells[0]
            n = seen.get((headers[0], key), 0)
            seen[(headers[0], key)] = n + 1
            if _timing(key):
                continue
            for h, v in zip(headers, cells, strict=False):
                if not _timing(h):
                    out.append((headers[0], key, n, h, v))
    return out


def run_at(argv: list[str], width: int, capsys: pytest.CaptureFixture[str]) -> str:
    consoles = (_common.console, _common.err_console)
    before = [c._width for c in consoles]
    try:
        for c in consoles:
            c.width = width
        capsys.readouterr()
        assert run(argv) == 0, argv
        return capsys.readouterr().out
    finally:
        for c, w in zip(consoles, before, strict=True):
            c._width = w


def check_fits(text: str, width: int, what: str) -> None:
    wide = [line for line in text.splitlines() if len(line) > width]
    assert not wide, f"{what} at {width} columns: {len(wide)} lines wider, e.g. {wide[0]!r}"
    assert ELLIPSIS not in text, f"{what} at {width} columns cuts a cell: {text}"


@pytest.mark.parametrize("name", list(COMMANDS))
def test_tables_fit_80_and_200_columns(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [w.replace("{tmp}", str(tmp_path)) for w in COMMANDS[name]]
    if name == "calibrate":
        synth = ["measure-synth", "paper-prototype", "--out", str(tmp_path / "m"), "--frames", "3"]
        assert run(synth) == 0
    wide = run_at(argv, 200, capsys)
    narrow = run_at(argv, 80, capsys)
    check_fits(wide, 200, name)
    check_fits(narrow, 80, name)
    cells_wide = table_cells(wide)
    assert cells_wide or name in PLAIN, f"{name}: no table read back:\n{wide}"
    if name in PLAIN:
        return
    # a continued table repeats the key column: compare the sets of cells
    assert sorted(set(table_cells(narrow))) == sorted(set(cells_wide))


@pytest.mark.parametrize("columns", [80, 200])
def test_tables_fit_in_a_process_with_columns(columns: int) -> None:
    """The width comes from COLUMNS in a real process (rich reads it)."""
    env = {**os.environ, "COLUMNS": str(columns)}
    env.pop("RTRKIT_NO_COLOR", None)
    proc = subprocess.run(
        [sys.executable, "-c", "from rtrkit.cli import main; main()", *COMMANDS["workspace"]],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    check_fits(proc.stdout, columns, "workspace")
    assert "propagation" in proc.stdout  # the method, not "propagat…"


# ---- rtr dexterity at a target out of reach ---------------------------------------------

#: 100 mm from the base: beyond the 65 mm of planar-6 (6 joints of 10 mm pitch and the tip)
FAR = "0,100mm,30mm"


def test_far_target_is_beyond_the_robot() -> None:
    from rtrkit.model.robot import Robot

    rb = Robot.load("planar-6")
    assert math.hypot(0.100, 0.030) > rb.total_length_m + 1e-3


@pytest.mark.parametrize(
    "divisions",
    ["2,2,2", "3,3"],  # an RTR of three divisions; two divisions: a TDR's finite headings
)
def test_dexterity_says_unreachable(divisions: str, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["dexterity", "planar-6", "--target", FAR, "--divisions", divisions]
    assert run([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reachable"] is False and out["status"] == "unreachable"
    assert out["dexterity"] == 0
    text = run_at(argv, 80, capsys)
    assert "unreachable" in text


def test_dexterity_reachable_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["dexterity", *COMMANDS["dexterity planar"][1:], "--json"]
    assert run(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reachable"] is True and out["status"] == "reachable" and out["dexterity"] > 0


def test_dexterity_compare_side_by_side(capsys: pytest.CaptureFixture[str]) -> None:
    """RTR and TDR [3, 3] in one JSON and one table; the TDR of two segments has two angles,
    so D_p is 0 for it (finitely many headings) while the RTR has an arc."""
    argv = COMMANDS["dexterity compare"]
    assert run([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["compare"] for c in out["compared"]] == ["tdr:3,3"]
    tdr = out["compared"][0]
    assert tdr["independent_angles"] == 2 and tdr["dexterity"] == 0
    assert out["dexterity"] > 0 and out["reachable"] is True
    text = run_at(argv, 80, capsys)
    cells = table_cells(text)
    robots = [key for first, key, _, h, _ in cells if h == first]
    assert robots == ["planar-6 (RTR)", "tdr:3,3 (TDR [3, 3])"]
    # out of reach, both say so
    far = ["dexterity", "planar-6", "--target", FAR, "--divisions", "2,2,2", "--compare", "tdr:3,3"]
    assert run([*far, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "unreachable" and out["compared"][0]["status"] == "unreachable"
    assert run_at(far, 80, capsys).count("unreachable") >= 2


def test_a_continued_title_stays_on_one_line() -> None:
    """A title wider than its (narrow, continued) table is a line of its own above it, not
    wrapped to the table's width ("demo plan: the steps as run on / the simulated pack
    (continued)"); it only wraps at the terminal's width."""
    from rich.console import Console

    title = "demo plan: the steps as run on the simulated pack"
    cols = ["step", *(f"joint {j} (deg)" for j in range(1, 6)), "tension t1 (N)", "time (s)"]
    rows = [[i, 1.2345, -12.5, 3.0, 4.0, 5.0, 0.98, 1.25] for i in range(3)]
    consoles = (_common.console,)
    before = [c._width for c in consoles]
    try:
        _common.console.width = 80
        rendered = _common.table(title, cols, rows)
        out = Console(width=80, record=True, file=io.StringIO())
        out.print(rendered)
        text = out.export_text()
    finally:
        for c, w in zip(consoles, before, strict=True):
            c._width = w
    lines = [ln.rstrip() for ln in text.splitlines()]
    check_fits(text, 80, "continued table")
    assert lines.count(title) == 1, text  # the first part's title, whole
    assert lines.count(f"{title} (continued)") >= 1, text  # each continued title, whole
    assert not any(ln.startswith(("the simulated", "(continued)")) for ln in lines), text
