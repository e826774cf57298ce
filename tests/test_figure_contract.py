"""The figure contract (issue 24): every figure a command writes explains itself.

Each figure-writing command runs in-process (``rtrkit.cli.run``) on a small case, planar
and spatial where both apply; :func:`rtrkit.viz.plotting.capture_figures` hands the test
the very Figure objects the command writes (after their layout, before the file is written),
and for each figure the test checks:

* every text artist (suptitle, figure texts, axes titles, axis labels, the tick labels
  shown, legends, annotations) lies inside the canvas: its window extent, on the Agg
  canvas after ``fig.canvas.draw()``, inside ``fig.bbox`` (0.5 px slack);
* every axes with data has x and y labels with a unit in parentheses, e.g. ``y (mm)``
  (exempt: axes drawn without axis lines, ``axis("off")``, e.g. the simplex map, and
  colour bars, which carry their own label);
* a legend exists when the figure's lines use more than one colour;
* where postures are drawn in a scenario with obstacles and a goal, every projection
  panel draws each obstacle (a patch in the obstacle style) and the goal (a red star,
  or the goal posture in red).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from cli_cases import DEXTERITY_CASES
from demo_run import DemoRun
from rtrkit.cli import run
from rtrkit.viz.plotting import GOAL_COLOUR, capture_figures, pyplot

UNIT = re.compile(r"\(.+\)")
SLACK_PX = 0.5


def _inside(bb: Any, canvas: Any) -> bool:
    return (
        bb.x0 >= canvas.x0 - SLACK_PX
        and bb.y0 >= canvas.y0 - SLACK_PX
        and bb.x1 <= canvas.x1 + SLACK_PX
        and bb.y1 <= canvas.y1 + SLACK_PX
    )


def _shown_ticklabels(ax: Any) -> Iterator[Any]:
    """Tick labels matplotlib draws: visible, non-empty, at a tick inside the view."""
    for axis in (ax.xaxis, ax.yaxis):
        lo, hi = sorted(axis.get_view_interval())
        span = hi - lo
        for tick in axis.get_major_ticks():
            loc = tick.get_loc()
            if loc is None or not (lo - 1e-9 * span <= loc <= hi + 1e-9 * span):
                continue
            for lab in (tick.label1, tick.label2):
                if lab.get_visible() and lab.get_text():
                    yield lab


def _text_artists(fig: Any) -> Iterator[tuple[str, Any]]:
    if fig._suptitle is not None and fig._suptitle.get_text():
        yield "suptitle", fig._suptitle
    for t in fig.texts:
        if t.get_visible() and t.get_text():
            yield "figure text", t
    for lg in fig.legends:
        yield "figure legend", lg
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for loc in ("left", "center", "right"):
            t = ax.get_title(loc)
            if t:
                art = {"left": ax._left_title, "center": ax.title, "right": ax._right_title}[loc]
                yield f"title {t!r}", art
        if ax.axison:
            for lab in (ax.xaxis.label, ax.yaxis.label):
                if lab.get_text():
                    yield f"axis label {lab.get_text()!r}", lab
            if ax.name != "3d":
                for lab in _shown_ticklabels(ax):
                    yield f"tick label {lab.get_text()!r}", lab
        lg = ax.get_legend()
        if lg is not None:
            yield "legend", lg
        for t in ax.texts:
            if t.get_visible() and t.get_text():
                yield f"annotation {t.get_text()!r}", t


def _has_data(ax: Any) -> bool:
    return bool(ax.lines or ax.images or ax.collections or ax.patches)


def _colours(fig: Any) -> set[tuple[float, ...]]:
    from matplotlib.colors import to_rgba

    out: set[tuple[float, ...]] = set()
    for ax in fig.axes:
        for ln in ax.lines:
            if ln.get_visible() and (ln.get_alpha() is None or ln.get_alpha() > 0):
                out.add(tuple(round(c, 3) for c in to_rgba(ln.get_color())[:3]))
    return out


def figure_problems(fig: Any) -> list[str]:
    """What breaks the contract in ``fig`` (empty: none)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    problems = []
    for what, art in _text_artists(fig):
        bb = art.get_window_extent(renderer)
        if not _inside(bb, canvas):
            problems.append(
                f"{what} outside the canvas: [{bb.x0:.0f}, {bb.x1:.0f}] x [{bb.y0:.0f}, "
                f"{bb.y1:.0f}] px, canvas {canvas.width:.0f} x {canvas.height:.0f}"
            )
    for i, ax in enumerate(fig.axes):
        if not ax.axison or hasattr(ax, "_colorbar") or not _has_data(ax):
            continue
        labels = [ax.get_xlabel(), ax.get_ylabel()]
        if ax.name == "3d":
            labels.append(ax.get_zlabel())
        for lab in labels:
            if not UNIT.search(lab):
                problems.append(f"axes {i} ({ax.get_title()!r}): label {lab!r} has no (unit)")
    if len(_colours(fig)) > 1:
        legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes]
        if not any(lg is not None for lg in legends):
            problems.append(f"{len(_colours(fig))} colours and no legend")
    return problems


def scene_problems(fig: Any, scenario: Any) -> list[str]:
    """Obstacles and goal of ``scenario`` missing from a posture panel of ``fig``."""
    from matplotlib.colors import to_rgba

    from rtrkit.viz.obstacles import OBSTACLE_STYLE

    grey = to_rgba(OBSTACLE_STYLE["facecolor"])
    red = to_rgba(GOAL_COLOUR)[:3]
    problems = []
    panels = [ax for ax in fig.axes if "projection" in ax.get_title() or "plane" in ax.get_title()]
    if not panels:
        return ["no projection panel"]
    for ax in panels:
        n = sum(1 for p in ax.patches if np.allclose(p.get_facecolor()[:3], grey[:3]))
        if n < len(scenario.obstacles):
            problems.append(
                f"{ax.get_title()!r}: {n} obstacle patches for {len(scenario.obstacles)} obstacles"
            )
        goal = any(
            ln.get_marker() == "*" or np.allclose(to_rgba(ln.get_color())[:3], red)
            for ln in ax.lines
        )
        if scenario.goal is not None and not goal:
            problems.append(f"{ax.get_title()!r}: the goal is not drawn")
    return problems


class Captured:
    """The figures a command writes: (file name, contract problems, the figure's axes titles)."""

    def __init__(self, scenario: Any = None) -> None:
        self.scenario = scenario
        self.figures: dict[str, list[str]] = {}

    def __call__(self, fig: Any, path: Path) -> None:
        probs = figure_problems(fig)
        if self.scenario is not None:
            probs += scene_problems(fig, self.scenario)
        self.figures[path.name] = probs


def run_capturing(argv: list[str], scenario: Any = None) -> Captured:
    cap = Captured(scenario)
    with capture_figures(cap):
        assert run(argv) == 0, argv
    pyplot().close("all")
    assert cap.figures, f"{argv}: no figure written"
    return cap


def assert_contract(cap: Captured) -> None:
    bad = {name: probs for name, probs in cap.figures.items() if probs}
    assert not bad, bad


# ---- the commands ---------------------------------------------------------------------------

CASES = {
    "pose planar": ["pose", "planar-7", "--lock", "3=16deg,2,4,6", "--pull", "t2=3mm"],
    "pose spatial": ["pose", "spatial-7", "--lock", "3=16deg,2,4,6", "--pull", "t2=3mm"],
    "statics planar": ["statics", "planar-7", "--tension", "t1=0.5", "--tip-force", "0,0.01,0"],
    "statics spatial": ["statics", "spatial-7", "--tension", "t2=0.5", "--lock", "2,4,6"],
    "statics routed": ["statics", "tdr2-planar", "--tension", "s2.t1=0.5"],
    "stiffness planar": ["stiffness", "planar-7"],
    "stiffness spatial": ["stiffness", "spatial-7"],
    "workspace planar": ["workspace", "planar-6", "--compare", "tdr:3,3", "--step", "1mm"],
    "workspace spatial": ["workspace", "spatial-7", "--compare", "tdr:4,3", "--step", "4mm"],
    **DEXTERITY_CASES,
    "dexterity-map": [
        "dexterity-map",
        "planar-6",
        "--samples",
        "40",
        "--resolution",
        "4",
    ],
    "coupling": ["coupling", "tdr2-planar", "--steps", "5"],
}


@pytest.mark.parametrize("case", list(CASES))
def test_command_figures_keep_the_contract(case: str, tmp_path: Path) -> None:
    argv = list(CASES[case])
    opt = "--figure" if argv[0] == "coupling" else "--plot"
    cap = run_capturing([*argv, opt, str(tmp_path / "fig.png")])
    assert set(cap.figures) == {"fig.png"}
    assert_contract(cap)
    assert (tmp_path / "fig.png").stat().st_size > 5_000


def test_stiffness_labels_list_the_locked_joints(tmp_path: Path) -> None:
    """'every other locked' on paper-prototype locks joints 3, 4 and 7 (the second joint of
    each axis group: x-joints 1, 3, 5, 7 -> 3, 7; y-joints 2, 4, 6 -> 4): the figure says so."""
    seen: list[str] = []

    def hook(fig: Any, path: Path) -> None:
        seen.extend(t.get_text() for t in fig.axes[0].get_xticklabels())

    with capture_figures(hook):
        assert run(["stiffness", "paper-prototype", "--plot", str(tmp_path / "k.png")]) == 0
    other = [t for t in seen if t.startswith("every other locked")]
    assert other and "locked: 4,6" not in other[0]
    from rtrkit.model.robot import Robot

    rb = Robot.load("paper-prototype")
    # the joints the pattern locks, derived here from the axis groups
    expected = sorted(int(g[i]) + 1 for g in rb.groups for i in range(1, len(g), 2))
    assert f"locked: {','.join(map(str, expected))}" in other[0]


def test_statics_without_tip_force_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["statics", "planar-7", "--tension", "t1=0.5"]) == 0
    text = capsys.readouterr().out
    assert "no tip force" in text and "world-fixed" not in text
    assert run(["statics", "planar-7", "--tension", "t1=0.5", "--tip-force", "0,0.01,0"]) == 0
    assert "tip force world-fixed" in capsys.readouterr().out


@pytest.mark.xdist_group("demo")
def test_demo_figures_draw_the_obstacle_and_keep_the_contract(demo_run: DemoRun) -> None:
    """The figures of the session's one ``rtr demo`` (tests/demo_run.py: the command as a
    user runs it, the replay in the loop and the pack run on), checked by :class:`Captured`
    on the very figures it wrote."""
    sc = demo_run.scenario
    assert sc.obstacles, "the demo scenario has its bar"
    names = set(demo_run.figures)
    assert {"summary.png", "trajectory.png", "animation.gif", "step1.png"} <= names
    bad = {name: probs for name, probs in demo_run.figures.items() if probs}
    assert not bad, bad


def test_calibration_figure_shows_the_pulley(tmp_path: Path) -> None:
    """A pulley far to the side (y = 180 mm): the cable's end lies inside the panel."""
    folder = tmp_path / "m"
    assert run(["measure-synth", "paper-prototype", "--out", str(folder), "--frames", "3"]) == 0
    doc = yaml.safe_load((folder / "experiments.yaml").read_text())
    pulley_mm = (0.0, 180.0, 20.0)
    for e in doc["experiments"]:
        if e.get("payload"):
            e["payload"]["pulley_m"] = [v / 1e3 for v in pulley_mm]
    (folder / "experiments.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    limits: list[tuple[tuple[float, float], tuple[float, float]]] = []
    shown: list[bool] = []

    def hook(fig: Any, path: Path) -> None:
        for ax in fig.axes:
            if ax.get_xlabel() == "y (mm)":
                limits.append((ax.get_xlim(), ax.get_ylim()))
        probs = figure_problems(fig)
        shown.append(not probs)
        assert not probs, probs

    with capture_figures(hook):
        argv = ["calibrate", str(folder), "--bootstrap", "0", "--plot", str(tmp_path / "c.png")]
        assert run(argv) == 0
    assert shown == [True]
    with_payload = sum(1 for e in doc["experiments"] if e.get("payload"))
    inside = [x0 < pulley_mm[1] < x1 and y0 < pulley_mm[2] < y1 for (x0, x1), (y0, y1) in limits]
    assert sum(inside) >= with_payload > 0


def test_calibration_markers_drawn_above_the_joints(tmp_path: Path) -> None:
    folder = tmp_path / "m"
    assert run(["measure-synth", "paper-prototype", "--out", str(folder), "--frames", "3"]) == 0
    orders: list[tuple[float, float]] = []

    def hook(fig: Any, path: Path) -> None:
        for ax in fig.axes:
            dots = [ln for ln in ax.lines if ln.get_marker() == "."]
            joints = [ln for ln in ax.lines if ln.get_marker() in ("o", "s")]
            if dots and joints:
                orders.append(
                    (min(d.get_zorder() for d in dots), max(j.get_zorder() for j in joints))
                )

    with capture_figures(hook):
        argv = ["calibrate", str(folder), "--bootstrap", "0", "--plot", str(tmp_path / "c.png")]
        assert run(argv) == 0
    assert orders and all(dot > joint for dot, joint in orders)


def test_workspace_fills_are_translucent_with_outlines(tmp_path: Path) -> None:
    """Which region contains which must show: no opaque fill, one outline per robot."""
    images: list[float] = []
    outlines: list[int] = []
    legend_titles: list[str] = []

    def hook(fig: Any, path: Path) -> None:
        for ax in fig.axes:
            for im in ax.get_images():
                arr = np.asarray(im.get_array())
                images.append(float(arr[..., 3].max()))
            outlines.append(len(ax.collections))
        legend_titles.extend(lg.get_title().get_text() for lg in fig.legends)

    argv = ["workspace", "planar-6", "--compare", "tdr:3,3", "--compare", "tdr:2,2,2"]
    with capture_figures(hook):
        assert run([*argv, "--step", "1mm", "--plot", str(tmp_path / "w.png")]) == 0
    assert len(images) == 3 and max(images) <= 0.5
    assert outlines == [3]
    assert any("outline" in t for t in legend_titles)
