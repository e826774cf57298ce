"""Figures of postures: locked joints drawn differently from free ones, with a legend.

Planar robots are drawn in the base y-z plane (horizontal: y, vertical: z). Spatial
robots get two projections side by side (y-z and x-z). Matplotlib is imported
lazily with the Agg backend, so figures work on machines without a display.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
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
) -> Path:
    """Write a figure of one posture (with optional faded earlier postures) to ``path``."""
    fig, axs = new_posture_figure(robot, title=title)
    for ax, (h, v, _) in zip(axs, projections(robot), strict=True):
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
    place_legend(axs[0], handles)
    return save(fig, path)


def plot_sequence(
    robot: Robot,
    postures: Sequence[tuple[ArrayLike, ArrayLike]],
    labels: Sequence[str],
    path: str | Path,
    *,
    title: str | None = None,
) -> Path:
    """Overlay several postures in distinct colours (a summary figure)."""
    plt = pyplot()
    fig, axs = new_posture_figure(robot, title=title)
    cmap = plt.get_cmap("viridis")
    n = len(postures)
    for ax, (h, v, _) in zip(axs, projections(robot), strict=True):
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
    place_legend(axs[0])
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


def save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (see :func:`figure_path`) and close it; returns the file."""
    try:
        p = figure_path(path, supported=fig.canvas.get_supported_filetypes())
    except CommandError:
        pyplot().close(fig)
        raise
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    try:
        fig.savefig(p, dpi=110)
    finally:
        pyplot().close(fig)
    return p
