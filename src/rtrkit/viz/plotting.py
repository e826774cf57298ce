"""Figures of postures: locked joints drawn differently from free ones, with a legend.

Planar robots are drawn in the base y-z plane (horizontal: y, vertical: z). Spatial
robots get two projections side by side (y-z and x-z). Matplotlib is imported
lazily with the Agg backend, so figures work on machines without a display.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import link_frames
from rtrkit.model.robot import Robot

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

LOCKED_STYLE = {"marker": "s", "color": "#1f3b73", "markersize": 7, "linestyle": "none"}
FREE_STYLE = {
    "marker": "o",
    "markerfacecolor": "white",
    "markeredgecolor": "#e4572e",
    "markeredgewidth": 2.0,
    "markersize": 8,
    "linestyle": "none",
}


def pyplot() -> Any:
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def backbone_points(robot: Robot, theta_rad: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Centre-line points (N + 2, 3): base, joints 1..N, tip; and joint positions (N, 3)."""
    frames = link_frames(robot, theta_rad)
    joints = frames[1:, :3, 3]
    tip = frames[-1, :3, 3] + robot.tip_offset_m * frames[-1, :3, 2]
    pts = np.vstack([np.zeros(3), joints, tip])
    return pts, joints


def projections(robot: Robot) -> list[tuple[int, int, str]]:
    """(horizontal index, vertical index, title) of each panel."""
    if robot.is_planar:
        # a planar robot bends in the plane normal to its common axis: y-z for x-joints,
        # x-z for a robot whose joints are all y-joints
        if robot.groups[0].size == 0:
            return [(0, 2, "x-z plane")]
        return [(1, 2, "y-z plane")]
    return [(1, 2, "y-z projection"), (0, 2, "x-z projection")]


def draw_posture(
    ax: Axes,
    robot: Robot,
    theta_rad: ArrayLike,
    locked: ArrayLike,
    *,
    plane: tuple[int, int] = (1, 2),
    color: str = "#444444",
    alpha: float = 1.0,
    label: str | None = None,
    show_joints: bool = True,
    linestyle: str = "-",
) -> None:
    """Draw one posture in a 2-D projection (units: mm)."""
    pts, joints = backbone_points(robot, theta_rad)
    h, v = plane
    mm = 1e3
    ax.plot(
        pts[:, h] * mm,
        pts[:, v] * mm,
        linestyle,
        color=color,
        lw=2.5,
        alpha=alpha,
        label=label,
        solid_capstyle="round",
    )
    ax.plot(
        pts[-1, h] * mm,
        pts[-1, v] * mm,
        marker="^",
        color=color,
        alpha=alpha,
        markersize=7,
        linestyle="none",
    )
    if show_joints:
        lk = np.asarray(locked, dtype=bool)
        # smaller markers on long chains, so that the backbone stays visible between them
        shrink = min(1.0, math.sqrt(40.0 / max(len(lk), 1)))
        locked_style: dict[str, Any] = {**LOCKED_STYLE, "markersize": 7 * shrink}
        free_style: dict[str, Any] = {
            **FREE_STYLE,
            "markersize": 8 * shrink,
            "markeredgewidth": 2.0 * max(shrink, 0.5),
        }
        if lk.any():
            ax.plot(joints[lk, h] * mm, joints[lk, v] * mm, alpha=alpha, **locked_style)  # type: ignore[arg-type]
        if (~lk).any():
            ax.plot(joints[~lk, h] * mm, joints[~lk, v] * mm, alpha=alpha, **free_style)  # type: ignore[arg-type]


def draw_base(ax: Axes, robot: Robot) -> None:
    w = 2.5 * robot.r * 1e3
    ax.plot([-w, w], [0, 0], color="black", lw=4, solid_capstyle="butt")
    ax.fill_between([-w, w], [-0.6 * w, -0.6 * w], [0, 0], color="#cccccc", zorder=0)


GOAL_COLOUR = "#d62728"


def draw_scene(ax: Axes, scenario: Any, plane: tuple[int, int]) -> list[Any]:
    """The scenario's obstacles (grey patches, as in the plan figures) and its goal (a red
    star at a goal position, a faint red posture for a goal posture) in the projection
    ``plane``; returns the legend handles of what was drawn."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from rtrkit.viz.obstacles import OBSTACLE_STYLE, draw_obstacles

    handles: list[Any] = []
    if scenario.obstacles:
        draw_obstacles(ax, scenario.obstacles, plane, scenario.robot.is_planar)
        handles.append(
            Patch(
                facecolor=OBSTACLE_STYLE["facecolor"],
                edgecolor=OBSTACLE_STYLE["edgecolor"],
                label="obstacle",
            )
        )
    goal = scenario.goal
    h, v = plane
    if goal is None:
        return handles
    if hasattr(goal, "position_m"):
        p = np.asarray(goal.position_m) * 1e3
        ax.plot(p[h], p[v], marker="*", color=GOAL_COLOUR, markersize=12, linestyle="none")
        handles.append(
            Line2D([], [], marker="*", color=GOAL_COLOUR, linestyle="none", label="goal")
        )
    elif hasattr(goal, "theta_rad"):
        lk = np.ones(scenario.robot.n_joints, dtype=bool)
        draw_posture(
            ax,
            scenario.robot,
            goal.theta_rad,
            lk,
            plane=plane,
            color=GOAL_COLOUR,
            alpha=0.35,
            show_joints=False,
        )
        handles.append(Line2D([], [], color=GOAL_COLOUR, alpha=0.35, lw=2.5, label="goal posture"))
    return handles


def _legend_handles() -> list[Any]:
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], label="locked joint", **LOCKED_STYLE),  # type: ignore[arg-type]
        Line2D([], [], label="free joint", **FREE_STYLE),  # type: ignore[arg-type]
        Line2D([], [], marker="^", color="#444444", linestyle="none", label="tip"),
    ]


def place_legend(ax: Axes, handles: Sequence[Any] | None = None) -> None:
    """The legend under the panel, outside the axes, so it never hides the posture
    (a robot bent toward the lower left would otherwise run under it)."""
    kwargs: dict[str, Any] = {} if handles is None else {"handles": list(handles)}
    n = len(handles) if handles is not None else len(ax.get_legend_handles_labels()[0])
    ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        ncol=min(3, max(n, 1)),
        fontsize=8,
        frameon=False,
        **kwargs,
    )


def new_posture_figure(robot: Robot, *, title: str | None = None) -> tuple[Figure, list[Axes]]:
    plt = pyplot()
    panels = projections(robot)
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 5.2), squeeze=False)
    axs = list(axes[0])
    names = "xyz"
    reach = robot.total_length_m * 1e3 * 1.08
    for ax, (h, v, ptitle) in zip(axs, panels, strict=True):
        ax.set_aspect("equal")
        ax.set_xlabel(f"{names[h]} (mm)")
        ax.set_ylabel(f"{names[v]} (mm)")
        ax.set_title(ptitle, fontsize=10)
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-0.35 * reach, reach)
        ax.grid(True, alpha=0.3)
        draw_base(ax, robot)
    if title:
        fig.suptitle(title)
    return fig, axs


def plot_posture(
    robot: Robot,
    theta_rad: ArrayLike,
    locked: ArrayLike,
    path: str | Path,
    *,
    title: str | None = None,
    ghosts: Sequence[tuple[ArrayLike, ArrayLike]] = (),
    ghost_label: str = "previous posture",
    scenario: Any = None,
) -> Path:
    """Write a figure of one posture (with optional faded earlier postures) to ``path``;
    with ``scenario`` (a :class:`rtrkit.planning.scenario.Scenario`) its obstacles and goal."""
    fig, axs = new_posture_figure(robot, title=title)
    scene: list[Any] = []
    for ax, (h, v, _) in zip(axs, projections(robot), strict=True):
        if scenario is not None:
            scene = draw_scene(ax, scenario, (h, v))
        for i, (gt, gl) in enumerate(ghosts):
            draw_posture(
                ax,
                robot,
                gt,
                gl,
                plane=(h, v),
                color="#999999",
                alpha=0.45,
                label=ghost_label if i == 0 else None,
                show_joints=False,
                linestyle="--",
            )
        draw_posture(ax, robot, theta_rad, locked, plane=(h, v), label="posture")
    handles = _legend_handles()
    if ghosts:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="#999999", linestyle="--", label=ghost_label))
    place_legend(axs[0], handles + scene)
    return save(fig, path)


def plot_sequence(
    robot: Robot,
    postures: Sequence[tuple[ArrayLike, ArrayLike]],
    labels: Sequence[str],
    path: str | Path,
    *,
    title: str | None = None,
    scenario: Any = None,
) -> Path:
    """Overlay several postures in distinct colours (a summary figure); with ``scenario``
    its obstacles and goal."""
    plt = pyplot()
    fig, axs = new_posture_figure(robot, title=title)
    cmap = plt.get_cmap("viridis")
    n = len(postures)
    scene: list[Any] = []
    for ax, (h, v, _) in zip(axs, projections(robot), strict=True):
        if scenario is not None:
            scene = draw_scene(ax, scenario, (h, v))
        for i, ((t, lk), lab) in enumerate(zip(postures, labels, strict=True)):
            draw_posture(
                ax,
                robot,
                t,
                lk,
                plane=(h, v),
                color=cmap(i / max(n - 1, 1)),
                label=lab,
                show_joints=(i == n - 1),
            )
    handles, _ = axs[0].get_legend_handles_labels()
    place_legend(axs[0], handles + _legend_handles()[:2] + scene)
    return save(fig, path)


def figure_path(path: str | Path, *, supported: Iterable[str] | None = None) -> Path:
    """The file a figure will be written to, checked before any work is spent on it.

    A name without a suffix gets ``.png`` (matplotlib would add it silently, and the caller
    would report a file that does not exist); a directory or a suffix matplotlib cannot
    write raises :class:`CommandError` naming the path and the valid suffixes.
    """
    p = Path(path)
    if p.is_dir():
        raise CommandError(f"figure {str(path)!r} is a directory; give a file name such as out.png")
    if not p.suffix:
        p = p.with_suffix(".png")
    if supported is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        supported = FigureCanvasAgg.get_supported_filetypes()
    formats = sorted(supported)
    if p.suffix[1:].lower() not in formats:
        raise CommandError(
            f"figure {str(path)!r}: cannot write {p.suffix!r} files; use one of "
            + ", ".join("." + f for f in formats)
        )
    return p


DEFAULT_DPI = 110.0
FigureHook = Callable[["Figure", Path], None]
_FIGURE_HOOKS: list[FigureHook] = []


@contextmanager
def capture_figures(hook: FigureHook) -> Iterator[None]:
    """Call ``hook(figure, path)`` for every figure :func:`save` writes inside the block,
    after the layout and before the file is written and the figure closed: the figure
    contract (tests/test_figure_contract.py) inspects the very figures a command writes."""
    _FIGURE_HOOKS.append(hook)
    try:
        yield
    finally:
        _FIGURE_HOOKS.remove(hook)


def notify_figure(fig: Figure, path: Path) -> None:
    """Hand ``fig`` to the hooks of :func:`capture_figures` (the animation calls it with
    its last frame; :func:`save` with every figure)."""
    for hook in list(_FIGURE_HOOKS):
        hook(fig, path)


def save(fig: Figure, path: str | Path, *, layout: bool = True, dpi: float | None = None) -> Path:
    """Write ``fig`` to ``path`` (see :func:`figure_path`) and close it; returns the file.

    ``layout``: run ``tight_layout`` first (False where the caller laid the figure out);
    ``dpi``: default :data:`DEFAULT_DPI` (docs/make_gallery.py lowers it)."""
    try:
        p = figure_path(path, supported=fig.canvas.get_supported_filetypes())
    except CommandError:
        pyplot().close(fig)
        raise
    p.parent.mkdir(parents=True, exist_ok=True)
    if layout:
        fig.tight_layout()
    try:
        notify_figure(fig, p)
        fig.savefig(p, dpi=DEFAULT_DPI if dpi is None else dpi)
    finally:
        pyplot().close(fig)
    return p
