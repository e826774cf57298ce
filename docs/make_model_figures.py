"""Regenerate docs/model-frames.png, the figure of docs/model.md: frames and tendon holes.

Drawn from rtrkit's own geometry (``link_frames``, ``hole_positions``, ``HOLE_XY_UNIT``) of
a 3-joint planar robot with the reference dimensions (d1 = d3 = 5 mm, r = 4 mm,
tip_offset = L): (a) straight, with its dimensions; (b) bent, with the link frames, the
joint numbers and the sign of θ; (c) a link's cross-section with the four holes.

python docs/make_model_figures.py [docs/model-frames.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from rtrkit import Robot
from rtrkit.model.kinematics import hole_positions, link_frames
from rtrkit.model.robot import TENDON_NAMES
from rtrkit.model.tendons import HOLE_XY_UNIT

MM = 1e3
OUT = Path(__file__).resolve().parent / "model-frames.png"
BENT_DEG = (25.0, 20.0, 15.0)
TENDON_COLOURS = ("tab:orange", "tab:purple", "tab:cyan", "tab:brown")
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")  # x, y, z


def robot_3() -> Robot:
    return Robot.from_dict(
        {
            "name": "planar-3",
            "joints": {"axes": "planar", "count": 3},
            "geometry": {"d1": 0.005, "d3": 0.005, "r": 0.004},
        }
    )


def _dim(ax: Axes, a: tuple[float, float], b: tuple[float, float], text: str, **kw: object) -> None:
    """A dimension arrow from a to b (mm) with its label beside the middle."""
    ax.annotate("", xy=b, xytext=a, arrowprops={"arrowstyle": "<->", "lw": 0.9, "color": "0.25"})
    mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
    ax.text(*mid, text, fontsize=9, color="0.15", **kw)  # type: ignore[arg-type]


def _chain(ax: Axes, rb: Robot, theta_rad: np.ndarray, *, tendons: bool) -> None:
    """Centre line, joints, hole planes (and the tendons t1, t2) in the base y-z plane, mm."""
    frames = link_frames(rb, theta_rad)
    holes = hole_positions(rb, theta_rad) * MM  # (n+1, 4, 3)
    org = frames[:, :3, 3] * MM
    tip = (frames[-1, :3, 3] + rb.tip_offset_m * frames[-1, :3, 2]) * MM
    line = np.vstack([[0.0, 0.0, 0.0], org[1:], tip])
    ax.plot(line[:, 1], line[:, 2], color="0.75", lw=4, solid_capstyle="round", zorder=1)
    for n in range(rb.n_joints + 1):
        # hole plane: the segment through the t2 and t1 holes, a little wider
        y_axis = frames[n, :3, 1]
        centre = holes[n, 0] - rb.r * MM * y_axis
        a, b = centre - 1.35 * rb.r * MM * y_axis, centre + 1.35 * rb.r * MM * y_axis
        ax.plot([a[1], b[1]], [a[2], b[2]], color="k", lw=2.2, zorder=2)
        for k in (0, 1):
            ax.plot(*holes[n, k, 1:], "o", ms=4.5, color=TENDON_COLOURS[k], zorder=4)
        ax.plot(*centre[1:], "o", ms=3.5, mfc="white", mec=TENDON_COLOURS[2], zorder=4)
    for n in range(1, rb.n_joints + 1):
        ax.plot(*org[n, 1:], "o", ms=9, mfc="white", mec="k", mew=1.5, zorder=5)
    ax.plot(*tip[1:], "*", ms=12, color="tab:red", zorder=5)
    if tendons:
        for k in (0, 1):
            ax.plot(holes[:, k, 1], holes[:, k, 2], color=TENDON_COLOURS[k], lw=1.0, zorder=3)


def panel_straight(ax: Axes, rb: Robot) -> None:
    _chain(ax, rb, np.zeros(rb.n_joints), tendons=True)
    d1, d3, r, pitch, tip = (v * MM for v in (rb.d1, rb.d3, rb.r, rb.pitch_m, rb.tip_offset_m))
    z_j = [d3 + i * pitch for i in range(rb.n_joints)]  # joint axes
    _dim(ax, (-7.0, 0.0), (-7.0, d3), " d3", ha="left", va="center")
    _dim(ax, (-7.0, d3), (-7.0, d3 + d1), " d1", ha="left", va="center")
    _dim(ax, (-11.0, z_j[0]), (-11.0, z_j[1]), "L = d1 + d3 ", ha="right", va="center")
    _dim(ax, (7.0, z_j[-1]), (7.0, z_j[-1] + tip), " tip_offset", ha="left", va="center")
    _dim(ax, (0.0, 2.2), (r, 2.2), "r", ha="center", va="bottom")
    for i, z in enumerate(z_j):
        ax.text(1.3, z, f"joint {i + 1}", fontsize=9, va="center", ha="left")
    ax.text(5.8, 0.4, "base holes\n(z = 0 in frame 0)", fontsize=8, va="bottom", ha="left")
    ax.text(5.8, d3 + d1 + 0.4, "link 1 holes\n(z = d1 in frame 1)", fontsize=8, va="bottom")
    ax.text(0.0, -1.0, "t2     t3/t4     t1", fontsize=8, ha="center", va="top")
    ax.text(0.6, z_j[-1] + tip + 1.2, "tip P", fontsize=9, color="tab:red")
    ax.set_title("(a) straight: dimensions", fontsize=10)


def panel_bent(ax: Axes, rb: Robot) -> None:
    theta = np.radians(BENT_DEG)
    _chain(ax, rb, theta, tendons=True)
    frames = link_frames(rb, theta)
    size = 4.0
    for n in range(rb.n_joints + 1):
        o = frames[n, :3, 3] * MM
        for col, name in ((1, "y"), (2, "z")):
            colour = AXIS_COLOURS[col]
            d = frames[n, :3, col] * size
            ax.annotate(
                "",
                xy=(o[1] + d[1], o[2] + d[2]),
                xytext=(o[1], o[2]),
                arrowprops={"arrowstyle": "-|>", "lw": 1.3, "color": colour},
                zorder=6,
            )
            at = o + 1.2 * d + (0.0 if col == 1 else 1.6) * frames[n, :3, 1]
            ax.text(
                at[1],
                at[2],
                f"{name}{n}",
                fontsize=8,
                color=colour,
                ha="center",
                va="center",
                bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8},
                zorder=7,
            )
    for n in range(1, rb.n_joints + 1):
        o = frames[n, :3, 3] * MM
        ax.text(
            o[1] + 6.5,
            o[2] - 0.3,
            f"J{n}: θ{n} = {BENT_DEG[n - 1]:+.0f}°",
            fontsize=8,
            ha="left",
            va="top",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85},
            zorder=7,
        )
    ax.plot(0.0, 0.0, marker="o", ms=9, mfc="white", mec="k", zorder=7)
    ax.plot(0.0, 0.0, marker=".", ms=5, color="k", zorder=8)
    ax.text(0.8, -1.5, "x0 out of the page", fontsize=8, va="top")
    ax.text(
        -14.0,
        -5.0,
        "θ > 0 about x tips z toward −y\npull t2 (−y): θ > 0   pull t1 (+y): θ < 0",
        fontsize=8,
        va="top",
    )
    ax.set_title(f"(b) bent θ = {', '.join(f'{v:+.0f}°' for v in BENT_DEG)}: frames", fontsize=10)


def panel_section(ax: Axes, rb: Robot) -> None:
    r = rb.r * MM
    ring = np.linspace(0.0, 2 * np.pi, 200)
    ax.plot(1.6 * r * np.cos(ring), 1.6 * r * np.sin(ring), color="k", lw=1.5)
    ax.plot(r * np.cos(ring), r * np.sin(ring), color="0.6", lw=0.8, ls="--")
    for col, name, colour in ((0, "x", AXIS_COLOURS[0]), (1, "y", AXIS_COLOURS[1])):
        d = np.zeros(2)
        d[col] = 2.05 * r
        ax.annotate(
            "", xy=tuple(d), xytext=(0, 0), arrowprops={"arrowstyle": "-|>", "color": colour}
        )
        ax.text(*(d * 1.07), name, fontsize=10, color=colour, ha="center", va="center")
    ax.plot(0, 0, marker="o", ms=9, mfc="white", mec="k")
    ax.plot(0, 0, marker=".", ms=5, color="k")
    ax.text(0.4, -0.6, "z (out)", fontsize=8, va="top")
    bends = ("x-joints θ < 0", "x-joints θ > 0", "y-joints θ > 0", "y-joints θ < 0")
    where = ("(0, +r)", "(0, −r)", "(+r, 0)", "(−r, 0)")
    offsets = ((0.6, 0.3), (0.6, -0.3), (0.3, -0.6), (-0.3, -0.6))
    aligns = (("left", "bottom"), ("left", "top"), ("left", "top"), ("right", "top"))
    for k, name in enumerate(TENDON_NAMES):
        xy = r * HOLE_XY_UNIT[k]
        ax.plot(*xy, "o", ms=9, color=TENDON_COLOURS[k])
        dx, dy = offsets[k]
        ha, va = aligns[k]
        label = f"{name} {where[k]}\npull: {bends[k]}"
        ax.text(xy[0] + dx, xy[1] + dy, label, fontsize=8, ha=ha, va=va)
    ax.text(-1.2 * r, -2.35 * r, "holes at radius r = 4 mm, seen from the tip", fontsize=8)
    ax.set_title("(c) cross-section: holes t1..t4", fontsize=10)


def main(out: Path = OUT) -> Path:
    rb = robot_3()
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 5.4), gridspec_kw={"width_ratios": [1, 1.25, 1]})
    panel_straight(axes[0], rb)
    panel_bent(axes[1], rb)
    panel_section(axes[2], rb)
    for ax in axes:
        ax.set_aspect("equal")
    for ax in axes[:2]:
        ax.set_xlabel("base y (mm)")
        ax.set_ylabel("base z (mm)")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0].set_xlim(-26, 20)
    axes[0].set_ylim(-5, 38)
    axes[1].set_xlim(-30, 18)
    axes[1].set_ylim(-9, 36)
    axes[2].set_xlim(-11, 11)
    axes[2].set_ylim(-11, 11)
    axes[2].set_xlabel("link x (mm)")
    axes[2].set_ylabel("link y (mm)")
    fig.suptitle(
        "rtrkit frames and tendon holes (planar, 3 joints, d1 = d3 = 5 mm, r = 4 mm)", fontsize=11
    )
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


if __name__ == "__main__":
    print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT))
