"""Figure of a calibration: measured against predicted postures, one panel per experiment.

Each panel shows the robot in the plane its x-joints bend in (y-z of the base frame; x-z
for a robot of y-joints only): the measured posture (the frames' mean joint angles, drawn
through the kinematics), the statics' prediction at the fitted parameters, the registered
markers of every frame (base frame, so the tracker noise is visible), and the payload
cable's direction towards its pulley; a bar chart gives the error per joint (measured −
predicted, degrees; whiskers: the standard error of the frames' mean) in a strip below
each panel. The title line carries the experiment's id, role
(train / validate) and its joint-angle error mean ± std.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from rtrkit.analysis.calibration.fit import CalibrationResult, Estimation
from rtrkit.analysis.calibration.registration import to_base
from rtrkit.viz.plotting import draw_base, draw_posture, pyplot, save

__all__ = ["plot_calibration"]

MEASURED = "#2166ac"
PREDICTED = "#b2182b"
MARKERS = "#111111"


def plot_calibration(est: Estimation, result: CalibrationResult, path: str | Path) -> Path:
    """Write the figure to ``path``; returns the file written."""
    plt = pyplot()
    meas = est.measurements
    robot = meas.robot
    n_exp = len(result.experiments)
    cols = min(3, n_exp)
    rows = math.ceil(n_exp / cols)
    fig = plt.figure(figsize=(4.4 * cols, 5.4 * rows + 0.8))
    grid = fig.add_gridspec(2 * rows, cols, height_ratios=[3.2, 1.0] * rows, hspace=0.45)
    h, v = (0, 2) if robot.groups[0].size == 0 else (1, 2)
    names = "xyz"
    reach = robot.total_length_m * 1e3 * 1.1
    by_id = {e.id: e for e in meas.experiments}
    for i, rep in enumerate(result.experiments):
        ax = fig.add_subplot(grid[2 * (i // cols), i % cols])
        ins = fig.add_subplot(grid[2 * (i // cols) + 1, i % cols])
        exp = by_id[rep.id]
        draw_base(ax, robot)
        draw_posture(
            ax,
            robot,
            np.radians(rep.predicted_deg),
            exp.locked,
            plane=(h, v),
            color=PREDICTED,
            show_joints=False,
        )
        draw_posture(
            ax,
            robot,
            np.radians(rep.measured_deg),
            exp.locked,
            plane=(h, v),
            color=MEASURED,
            linestyle="--",
        )
        if exp.markers_tracker_m is not None and est.registration is not None:
            pts = to_base(est.registration.T_base_tracker, exp.markers_tracker_m) * 1e3
            on_links = meas.markers.link > 0
            # above the postures' joint symbols (which would hide them), small and dark
            ax.plot(
                pts[:, on_links, h].ravel(),
                pts[:, on_links, v].ravel(),
                ".",
                color=MARKERS,
                markersize=2.5,
                alpha=0.7,
                zorder=8,
            )
        if exp.payload is not None:
            from rtrkit.model.kinematics import tip_position

            tip = tip_position(robot, np.radians(rep.predicted_deg)) * 1e3
            pul = np.asarray(exp.payload.pulley_m) * 1e3
            ax.plot([tip[h], pul[h]], [tip[v], pul[v]], ":", color="#c51b7d", lw=1.2)
            ax.plot(pul[h], pul[v], "o", color="#c51b7d", markersize=5)
        # below: the error per joint (measured − predicted) with the frames' spread
        joints = np.arange(1, robot.n_joints + 1)
        ins.bar(joints, rep.error_deg, color="#777777", width=0.6)
        ins.errorbar(
            joints,
            rep.error_deg,
            yerr=rep.spread_deg / np.sqrt(rep.n_frames),
            fmt="none",
            ecolor="black",
            elinewidth=0.8,
            capsize=1.5,
        )
        ins.axhline(0.0, color="black", lw=0.6)
        ins.set_xticks(joints)
        ins.tick_params(labelsize=7, length=2)
        ins.set_xlabel("joint (number)", fontsize=7, labelpad=1)
        ins.set_ylabel("error (°)", fontsize=7)
        ins.grid(True, axis="y", alpha=0.3)
        ax.set_aspect("equal")
        # the limits hold the whole reach and, with a payload, the pulley the cable runs to
        x0, x1, y0, y1 = -reach, reach, -0.3 * reach, reach
        if exp.payload is not None:
            pul = np.asarray(exp.payload.pulley_m) * 1e3
            pad = 0.08 * reach
            x0, x1 = min(x0, pul[h] - pad), max(x1, pul[h] + pad)
            y0, y1 = min(y0, pul[v] - pad), max(y1, pul[v] + pad)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel(f"{names[h]} (mm)")
        ax.set_ylabel(f"{names[v]} (mm)")
        ax.set_title(
            f"{rep.id} ({rep.role})\nerror {rep.mean_deg:+.3f} ± {rep.std_deg:.3f}°, "
            f"max {rep.max_deg:.3f}°",
            fontsize=9,
        )
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=MEASURED, lw=2.5, linestyle="--", label="measured (mean over frames)"),
        Line2D([], [], color=PREDICTED, lw=2.5, label="statics at the fit"),
        Line2D([], [], color=MARKERS, marker=".", linestyle="none", label="markers (all frames)"),
        Line2D([], [], color="#c51b7d", marker="o", linestyle=":", label="payload cable, pulley"),
    ]
    fit = ", ".join(f"{p.name} = {p.value:.4g} ± {p.stderr:.2g}" for p in result.parameters)
    fig.suptitle(f"{robot.name}: measured vs predicted postures ({fit})", fontsize=11)
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.subplots_adjust(bottom=0.08, top=0.9)
    with warnings.catch_warnings():  # save()'s tight_layout cannot handle the strips; harmless
        warnings.filterwarnings("ignore", message=".*tight_layout.*")
        return save(fig, path)
