"""Pictures of plans: the trajectory figure and the GIF animation, obstacles included.

Planar robots are drawn in the base y-z plane; spatial robots in two projections (y-z and
x-z), obstacles projected (spheres as discs, boxes as rectangles, capsules as stadiums).
Links are drawn as capsules of the scenario's link radius (to scale). Locked joints are
filled squares, free joints open circles (as in :mod:`rtrkit.viz.plotting`). The GIF plays
the plan's MuJoCo replay when one is given (:func:`replay_frames`: the snaps' swing in slow
motion), else the planner's motion model (snaps as jumps to equilibrium).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.planning.collision import (
    backbone_points,
)
from rtrkit.viz.obstacles import OBSTACLE_STYLE, draw_obstacles
from rtrkit.viz.plotting import (
    FREE_STYLE,
    LOCKED_STYLE,
    notify_figure,
    projections,
    pyplot,
    save,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from rtrkit.planning.planner import Plan
    from rtrkit.sim.motion import MotionSeries

MM = 1e3


def _extent(
    plan: Plan, thetas: NDArray[np.float64], plane: tuple[int, int]
) -> tuple[float, float, float, float]:
    h, v = plane
    pts = backbone_points(plan.scenario.robot, thetas).reshape(-1, 3)
    xs = [pts[:, h].min(), pts[:, h].max()]
    ys = [pts[:, v].min(), pts[:, v].max()]
    for ob in plan.scenario.obstacles:
        d = ob.describe()
        c = np.asarray(d["centre_m"])
        s = np.asarray(d["size_m"])
        if len(c) == 2:
            c = np.array([0.0, c[0], c[1]])
            s = np.array([0.0, s[0], s[1]])
        xs += [c[h] - s[h] / 2, c[h] + s[h] / 2]
        ys += [c[v] - s[v] / 2, c[v] + s[v] / 2]
    goal = plan.scenario.goal
    if hasattr(goal, "position_m"):
        xs.append(goal.position_m[h])
        ys.append(goal.position_m[v])
    pad = 0.006
    return (min(xs) - pad) * MM, (max(xs) + pad) * MM, (min(ys) - pad) * MM, (max(ys) + pad) * MM


def _linewidth_pt(ax: Axes, width_mm: float) -> float:
    """Matplotlib line width (points) for a width in data units (mm), after layout (equal
    aspect: the smaller of the two scales is the one drawn)."""
    fig = ax.figure
    fig.canvas.draw_idle()
    bbox = ax.get_window_extent()
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    px_per_mm = min(bbox.width / abs(x1 - x0), bbox.height / abs(y1 - y0))
    return max(1.0, width_mm * px_per_mm * 72.0 / fig.dpi)


def link_width_pt(ax: Axes, plan: Plan) -> float:
    r = plan.scenario.link_radius_m
    return _linewidth_pt(ax, 2 * r * MM) if r > 0 else 2.0


def draw_robot(
    ax: Axes,
    plan: Plan,
    theta: NDArray[np.float64],
    locked: NDArray[np.bool_],
    plane: tuple[int, int],
    *,
    color: str = "#2b6cb0",
    alpha: float = 1.0,
    joints: bool = True,
    zorder: int = 3,
    lw: float | None = None,
) -> None:
    rb = plan.scenario.robot
    pts = backbone_points(rb, theta)
    h, v = plane
    if lw is None:
        lw = link_width_pt(ax, plan)
    ax.plot(
        pts[:, h] * MM,
        pts[:, v] * MM,
        "-",
        color=color,
        lw=lw,
        alpha=alpha * 0.55,
        solid_capstyle="round",
        zorder=zorder,
    )
    ax.plot(
        pts[:, h] * MM, pts[:, v] * MM, "-", color=color, lw=1.2, alpha=alpha, zorder=zorder + 1
    )
    if joints:
        jp = pts[1:-1]
        lk = np.asarray(locked, dtype=bool)
        if lk.any():
            ls: dict[str, Any] = {**LOCKED_STYLE, "markersize": 5}
            ax.plot(jp[lk, h] * MM, jp[lk, v] * MM, zorder=zorder + 2, alpha=alpha, **ls)
        if (~lk).any():
            fs: dict[str, Any] = {**FREE_STYLE, "markersize": 6}
            ax.plot(jp[~lk, h] * MM, jp[~lk, v] * MM, zorder=zorder + 2, alpha=alpha, **fs)
        ax.plot(
            pts[-1, h] * MM,
            pts[-1, v] * MM,
            marker="^",
            color=color,
            markersize=6,
            linestyle="none",
            zorder=zorder + 2,
        )


def _draw_goal(ax: Axes, plan: Plan, plane: tuple[int, int], lw: float | None = None) -> None:
    goal = plan.scenario.goal
    h, v = plane
    if hasattr(goal, "position_m"):
        p = goal.position_m
        ax.plot(
            p[h] * MM,
            p[v] * MM,
            marker="*",
            color="#d62728",
            markersize=12,
            linestyle="none",
            zorder=6,
        )
        if getattr(goal, "direction", None) is not None:
            d = np.asarray(goal.direction)  # type: ignore[union-attr]
            ax.annotate(
                "",
                xy=(p[h] * MM, p[v] * MM),
                xytext=((p[h] - 0.012 * d[h]) * MM, (p[v] - 0.012 * d[v]) * MM),
                arrowprops={"arrowstyle": "->", "color": "#d62728", "lw": 1.5},
                zorder=6,
            )
    else:
        draw_robot(
            ax,
            plan,
            goal.theta_rad,
            np.ones(plan.scenario.robot.n_joints, dtype=bool),
            plane,
            color="#d62728",
            alpha=0.35,
            joints=False,
            zorder=2,
            lw=lw,
        )


def _timeline(plan: Plan) -> list[dict[str, Any]]:
    """Per step, from the motor program: unlock order and completion times, bend start and
    end, lock completion times (seconds from the start of the program)."""
    out: list[dict[str, Any]] = [{"unlock": [], "lock": [], "bend": (0.0, 0.0)} for _ in plan.steps]
    t = 0.0
    if plan.program is None:
        return out
    for c in plan.program.commands:
        t0, t = t, t + c.duration_s
        rec = out[c.step - 1]
        if c.motor == "winding":
            rec[c.action].append((int(c.detail["joint"]) - 1, t))
        elif c.motor == "bending" and c.action == "bend":  # a relax moves nothing
            rec["bend"] = (t0, t)
    return out


#: Replayed motion (:func:`replay_frames`): a frame each time some joint has moved this far
#: since the last frame (the snaps' swing in slow motion) ...
REPLAY_FRAME_DEG = 10.0
#: ... and at least one per this much of the pack's time.
REPLAY_FRAME_GAP_S = 1.0


def replay_frames(
    plan: Plan,
    motion: MotionSeries,
    *,
    frame_deg: float = REPLAY_FRAME_DEG,
    gap_s: float = REPLAY_FRAME_GAP_S,
) -> list[tuple[NDArray[np.float64], NDArray[np.bool_], str, float]]:
    """(theta, locked, caption, time) frames of the replayed motion (``motion``, the plan's
    MuJoCo replay, :mod:`rtrkit.sim.motion`): a frame wherever some joint has moved
    ``frame_deg`` along the replay since the last one (so a snap's swing, over in tenths of
    a second, gets as many frames as its travel needs: slow motion), at least one every
    ``gap_s`` of the pack's time, and one at every lock change; captions from the motor
    program's phases (:class:`rtrkit.viz.viewer.timeline.Timeline`), "(MuJoCo replay)" and
    "slow motion" where the frames are closer in time than ``gap_s / 4``."""
    from rtrkit.viz.viewer.timeline import Timeline

    tl = Timeline.from_plan(plan)
    t = motion.time_s
    th = motion.theta_rad
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(th, axis=0)).max(axis=1))])
    keep = np.zeros(t.size, dtype=bool)
    keep[0] = keep[-1] = True
    keep[1:] |= np.diff(np.floor(travel / np.radians(frame_deg))) != 0
    keep[1:] |= np.diff(np.floor(t / gap_s)) != 0
    keep[1:] |= np.any(motion.locked[1:] != motion.locked[:-1], axis=1)
    idx = np.flatnonzero(keep)
    frames: list[tuple[NDArray[np.float64], NDArray[np.bool_], str, float]] = []
    end = tl.total_time_s
    for k, i in enumerate(idx):
        ti = float(t[i])
        phase = tl.at(min(ti, end))[2] if ti <= end else f"done: {end:.1f} s on the pack"
        dt_next = float(t[idx[k + 1]] - ti) if k + 1 < idx.size else gap_s
        dt_prev = float(ti - t[idx[k - 1]]) if k else gap_s
        slow = min(dt_next, dt_prev) < gap_s / 4
        caption = f"{phase} (MuJoCo replay{', slow motion' if slow else ''})"
        frames.append((th[i].copy(), motion.locked[i].copy(), caption, ti))
    return frames


def motion_frames(
    plan: Plan, per_step: int = 9, *, motion: MotionSeries | None = None
) -> list[tuple[NDArray[np.float64], NDArray[np.bool_], str, float]]:
    """(theta, locked, caption, time) frames of the whole motion. With ``motion`` (the
    plan's replay): :func:`replay_frames`. Without: the planner's motion model, for each
    step the unlocks one at a time in the motor program's order (each with its snap as a
    jump to equilibrium), the drive, the locks; times from the motor program."""
    if motion is not None:
        return replay_frames(plan, motion)
    frames: list[tuple[NDArray[np.float64], NDArray[np.bool_], str, float]] = []
    st0 = plan.scenario.start
    frames.append((st0.theta_rad, st0.locked, "start", 0.0))
    timeline = _timeline(plan)
    n_steps = len(plan.steps)
    t_end = 0.0
    for i, step in enumerate(plan.steps):
        theta = step.before.theta_rad.copy()
        locked = step.before.locked.copy()
        head = f"step {i + 1}/{n_steps}"
        for j, tj in timeline[i]["unlock"]:
            locked[j] = False
            if abs(step.snapped.theta_rad[j] - theta[j]) > 1e-12:
                frames.append((theta.copy(), locked.copy(), f"{head}: unlock J{j + 1} (snap)", tj))
                for s in np.linspace(0, 1, 3)[1:]:
                    th = theta.copy()
                    th[j] = theta[j] + s * (step.snapped.theta_rad[j] - theta[j])
                    frames.append((th, locked.copy(), f"{head}: unlock J{j + 1} (snap)", tj))
                theta[j] = step.snapped.theta_rad[j]
            else:
                frames.append((theta.copy(), locked.copy(), f"{head}: unlock J{j + 1}", tj))
        locked[list(step.lock)] = False  # joints free at the start (no unlock operation)
        b0, b1 = timeline[i]["bend"]
        ang = ", ".join(f"{'xy'[g]} → {np.degrees(a):+.1f}°" for g, a in step.angle_rad.items())
        for s in np.linspace(0, 1, per_step)[1:]:
            th = step.snapped.theta_rad + s * (step.after.theta_rad - step.snapped.theta_rad)
            frames.append((th, locked.copy(), f"{head}: drive ({ang})", b0 + s * (b1 - b0)))
        for j, tj in timeline[i]["lock"]:
            locked[j] = True
            frames.append((step.after.theta_rad, locked.copy(), f"{head}: lock J{j + 1}", tj))
            t_end = tj
    final = plan.final_state
    for _ in range(6):
        frames.append(
            (
                final.theta_rad,
                final.locked,
                f"done: {plan.total_time_s:.1f} s on the pack",
                max(t_end, plan.total_time_s),
            )
        )
    return frames


def _setup_panel(
    ax: Axes, plan: Plan, frames_theta: NDArray[np.float64], plane: tuple[int, int], ptitle: str
) -> None:
    """Limits (to fit ``frames_theta``), equal aspect, axis labels (mm), title and grid of
    one projection panel (horizontal axis ``plane[0]``, vertical ``plane[1]``; 0 x, 1 y, 2 z)."""
    h, v = plane
    x0, x1, y0, y1 = _extent(plan, frames_theta, plane)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[h]} (mm)")
    ax.set_ylabel(f"{'xyz'[v]} (mm)")
    ax.set_title(ptitle, fontsize=9)
    ax.grid(True, alpha=0.25)


def _new_axes(
    plan: Plan, frames_theta: NDArray[np.float64], title: str, extra_rows: int = 0
) -> tuple[Any, list[Axes]]:
    plt = pyplot()
    rb = plan.scenario.robot
    panels = projections(rb)
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 5.0), squeeze=False)
    axs = list(axes[0])
    for ax, (h, v, ptitle) in zip(axs, panels, strict=True):
        _setup_panel(ax, plan, frames_theta, (h, v), ptitle)
        w = 2.5 * rb.r * MM
        ax.fill_between([-w, w], [-0.6 * w, -0.6 * w], [0, 0], color="#999999", zorder=0)
        draw_obstacles(ax, plan.scenario.obstacles, (h, v), rb.is_planar)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig, axs


def write_animation(
    plan: Plan,
    path: str | Path,
    *,
    fps: float = 8.0,
    on_frame: Any = None,
    motion: MotionSeries | None = None,
) -> Path:
    """Write the GIF of the whole motion (obstacles, links to scale, joint lock states):
    the replayed motion when ``motion`` is given (:func:`replay_frames`), else the
    planner's motion model."""
    import imageio.v2 as imageio

    frames = motion_frames(plan, motion=motion)
    thetas = np.stack([f[0] for f in frames])
    rb = plan.scenario.robot
    images = []
    fig, axs = _new_axes(plan, thetas, f"{plan.scenario.name}: {rb.name}")
    panels = projections(rb)
    dynamic: list[Any] = []
    widths = [link_width_pt(ax, plan) for ax in axs]  # one full draw per panel, not per frame
    for ax, (h, v, _), w in zip(axs, panels, widths, strict=True):
        _draw_goal(ax, plan, (h, v), lw=w)
    axs[0].legend(handles=_scene_handles(plan), fontsize=7, loc="lower left", framealpha=0.85)
    for theta, locked, caption, t in frames:
        for art in dynamic:
            art.remove()
        before = [set(ax.get_children()) for ax in axs]
        for ax, (h, v, _), w in zip(axs, panels, widths, strict=True):
            draw_robot(ax, plan, theta, locked, (h, v), lw=w)
        txt = fig.text(
            0.5,
            0.015,
            f"{caption}    t = {t:.2f} s",
            ha="center",
            va="bottom",
            fontsize=9,
            bbox={"facecolor": "#f4f4f4", "alpha": 0.9, "edgecolor": "none"},
        )
        dynamic = [a for ax, b in zip(axs, before, strict=True) for a in set(ax.get_children()) - b]
        dynamic.append(txt)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        if on_frame is not None:
            on_frame()
    notify_figure(fig, Path(path))  # the last frame, for the figure contract
    pyplot().close(fig)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(p, images, duration=1.0 / fps, loop=0)  # type: ignore[arg-type]
    return p


def write_trajectory_figure(plan: Plan, path: str | Path) -> Path:
    """The trajectory: postures after each step (colour = step), the tip's path over the
    whole motion (snaps included), the goal; and the joint angles over pack time."""
    plt = pyplot()
    frames = motion_frames(plan, per_step=30)
    thetas = np.stack([f[0] for f in frames])
    times = np.array([f[3] for f in frames])
    rb = plan.scenario.robot
    panels = projections(rb)
    fig = plt.figure(figsize=(5.0 * len(panels) + 4.6, 5.0))
    gs = fig.add_gridspec(1, len(panels) + 1, width_ratios=[1.0] * len(panels) + [0.95])
    axs = [fig.add_subplot(gs[0, i]) for i in range(len(panels))]
    tips = backbone_points(rb, thetas)[:, -1, :]
    cmap = plt.get_cmap("viridis")
    states = [plan.scenario.start] + [s.after for s in plan.steps]
    for ax, (h, v, ptitle) in zip(axs, panels, strict=True):
        _setup_panel(ax, plan, thetas, (h, v), ptitle)
        draw_obstacles(ax, plan.scenario.obstacles, (h, v), rb.is_planar)
    at = fig.add_subplot(gs[0, -1])
    # the joint-angle panel's labels before the layout, so that it leaves room for them
    at.set_xlabel("time on the actuation pack (s)")
    at.set_ylabel("joint angle (°)")
    at.set_title("joint angles (dotted: end of each step)", fontsize=9)
    for j in range(rb.n_joints):
        at.plot(times, np.degrees(thetas[:, j]), lw=1.4, label=f"J{j + 1} ({rb.axis_names[j]})")
    t_acc = 0.0
    for s in plan.steps:
        t_acc += s.duration_s
        at.axvline(t_acc, color="#999999", lw=0.8, ls=":")
    fig.suptitle(
        f"{plan.scenario.name} on {rb.name}: {len(plan.steps)} steps, {plan.total_time_s:.1f} s",
        fontsize=10,
    )
    fig.tight_layout()
    for ax, (h, v, _) in zip(axs, panels, strict=True):
        w = link_width_pt(ax, plan)
        _draw_goal(ax, plan, (h, v), lw=w)
        for k, st in enumerate(states):
            col = cmap(k / max(len(states) - 1, 1))
            draw_robot(
                ax,
                plan,
                st.theta_rad,
                st.locked,
                (h, v),
                color=col,
                alpha=0.9 if k in (0, len(states) - 1) else 0.6,
                joints=k == len(states) - 1,
                lw=w,
            )
        ax.plot(
            tips[:, h] * MM,
            tips[:, v] * MM,
            "--",
            color="#e4572e",
            lw=1.2,
            zorder=7,
            label="tip path",
        )
    handles = _state_handles(cmap, len(states))
    axs[0].legend(handles=handles, fontsize=7, loc="best", framealpha=0.85)
    at.grid(True, alpha=0.3)
    at.legend(fontsize=7, ncol=2)
    return save(fig, path, layout=False)


def _scene_handles(plan: Plan) -> list[Any]:
    """Legend entries of the animation: the robot, its joints, the obstacles, the goal."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    goal = plan.scenario.goal
    locked: dict[str, Any] = {**LOCKED_STYLE, "markersize": 5}
    free: dict[str, Any] = {**FREE_STYLE, "markersize": 6}
    out: list[Any] = [
        Line2D([], [], color="#2b6cb0", lw=3, label="robot (links to scale)"),
        Line2D([], [], label="locked joint", **locked),
        Line2D([], [], label="free joint", **free),
    ]
    if plan.scenario.obstacles:
        out.append(
            Patch(
                facecolor=OBSTACLE_STYLE["facecolor"],
                edgecolor=OBSTACLE_STYLE["edgecolor"],
                label="obstacle",
            )
        )
    if hasattr(goal, "position_m"):
        out.append(Line2D([], [], marker="*", color="#d62728", ls="none", label="goal"))
    else:
        out.append(Line2D([], [], color="#d62728", alpha=0.35, lw=3, label="goal posture"))
    return out


def _state_handles(cmap: Any, n_states: int) -> list[Any]:
    """Legend entries: one colour per posture (start, after step k), then the tip path."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D(
            [],
            [],
            color=cmap(k / max(n_states - 1, 1)),
            lw=3,
            label="start" if k == 0 else f"after step {k}",
        )
        for k in range(n_states)
    ]
    handles.append(Line2D([], [], color="#e4572e", ls="--", label="tip path"))
    return handles


def write_plan_comparison(plans: list[tuple[str, Plan]], path: str | Path) -> Path:
    """Plans of one scenario side by side (one panel per plan, first projection): the
    area its links sweep (every frame of :func:`motion_frames`, snaps included, faint),
    the postures after each step (colour = step), the tip's path and the goal."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(plans), figsize=(5.0 * len(plans), 5.2), squeeze=False)
    cmap = plt.get_cmap("viridis")
    framed = [np.stack([f[0] for f in motion_frames(p, per_step=40)]) for _, p in plans]
    every = np.concatenate(framed)
    for ax, (label, p) in zip(axes[0], plans, strict=True):
        rb = p.scenario.robot
        h, v, _ = projections(rb)[0]
        _setup_panel(
            ax,
            plans[0][1],
            every,
            (h, v),
            f"{label}: {len(p.steps)} steps, {p.total_time_s:.2f} s on the pack",
        )
        draw_obstacles(ax, p.scenario.obstacles, (h, v), rb.is_planar)
    fig.tight_layout()
    for ax, (_, p), thetas in zip(axes[0], plans, framed, strict=True):
        rb = p.scenario.robot
        h, v, _ = projections(rb)[0]
        w = link_width_pt(ax, p)
        for th in thetas:
            pts = backbone_points(rb, th)
            ax.plot(
                pts[:, h] * MM,
                pts[:, v] * MM,
                color="#f4a259",
                lw=w,
                alpha=0.06,
                solid_capstyle="round",
                zorder=1,
            )
        _draw_goal(ax, p, (h, v), lw=w)
        states = [p.scenario.start] + [s.after for s in p.steps]
        for k, st in enumerate(states):
            draw_robot(
                ax,
                p,
                st.theta_rad,
                st.locked,
                (h, v),
                color=cmap(k / max(len(states) - 1, 1)),
                alpha=0.9,
                joints=k == len(states) - 1,
                lw=w,
            )
        tips = backbone_points(rb, thetas)[:, -1, :]
        ax.plot(tips[:, h] * MM, tips[:, v] * MM, "--", color="#e4572e", lw=1.0, zorder=7)
        from matplotlib.lines import Line2D

        handles = _state_handles(cmap, len(states))
        handles.append(Line2D([], [], color="#f4a259", lw=6, alpha=0.4, label="swept by the links"))
        ax.legend(handles=handles, fontsize=7, loc="lower left", framealpha=0.85)
    return save(fig, path, layout=False)
