"""Figure of a spatial robot's service ball (``rtr dexterity SPATIAL --plot``).

The service ball is the set of unit tip z axes with which the robot reaches the target
(:mod:`rtrkit.analysis.service_ball`); D_s is the area of its hit bins over 4π. The
figure shows the unit sphere in two Lambert azimuthal equal-area projections, the
hemisphere around the base +z axis and the one around −z: a direction (x, y, z) with
z >= 0 maps to ``sqrt(2 (1 − z)) (cos λ, sin λ)``, λ = atan2(y, x) (z < 0: ``1 + z``),
so the shaded areas are proportional to solid angle and the two disks together show the
whole sphere, each to radius √2 (the equator). The hit bins are the very bins
:func:`rtrkit.analysis.service_ball.sphere_bins` counts: each pixel of a disk is mapped
back to its direction and shaded when its bin holds a solution. A third panel draws the
robot in a few of the solutions (their directions marked on the disks with the same
colours) and the target.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.analysis.service_ball import SpatialDexterityResult, sphere_bins
from rtrkit.model.robot import Robot

FloatArray = NDArray[np.float64]

__all__ = ["hemisphere_directions", "plot_service_ball", "project_hemisphere"]

POSTURE_COLOURS = ["#1b7837", "#c51b7d", "#2166ac", "#e08214", "#542788"]


def project_hemisphere(directions: FloatArray, upper: bool) -> FloatArray:
    """Lambert azimuthal equal-area coordinates (..., 2) of unit vectors (..., 3) on the
    hemisphere around +z (``upper``) or −z; radius √2 is the equator."""
    d = np.asarray(directions, dtype=float)
    z = np.clip(d[..., 2], -1.0, 1.0)
    r = np.sqrt(2.0 * (1.0 - z)) if upper else np.sqrt(2.0 * (1.0 + z))
    lam = np.arctan2(d[..., 1], d[..., 0])
    return np.stack([r * np.cos(lam), r * np.sin(lam)], axis=-1)


def hemisphere_directions(xy: FloatArray, upper: bool) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Inverse of :func:`project_hemisphere`: unit vectors (..., 3) of points (..., 2),
    and which points lie inside the disk of radius √2."""
    p = np.asarray(xy, dtype=float)
    r2 = p[..., 0] ** 2 + p[..., 1] ** 2
    inside = r2 <= 2.0
    z = 1.0 - r2 / 2.0
    z = np.where(inside, z, 0.0)
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    r = np.sqrt(r2)
    c = np.where(r > 0, p[..., 0] / np.where(r > 0, r, 1.0), 1.0)
    sn = np.where(r > 0, p[..., 1] / np.where(r > 0, r, 1.0), 0.0)
    out = np.stack([s * c, s * sn, z if upper else -z], axis=-1)
    return out, inside


def _hit_mask(res: SpatialDexterityResult, upper: bool, pixels: int) -> NDArray[np.bool_]:
    hit_bins = np.unique(sphere_bins(res.directions, res.bin_deg)[0])
    g = np.linspace(-math.sqrt(2.0), math.sqrt(2.0), pixels)
    xx, yy = np.meshgrid(g, g)
    dirs, inside = hemisphere_directions(np.stack([xx, yy], axis=-1), upper)
    idx, _ = sphere_bins(dirs, res.bin_deg)
    return np.isin(idx, hit_bins) & inside


def pick_postures(res: SpatialDexterityResult, count: int) -> list[int]:
    """Indices of up to ``count`` solutions whose directions lie far apart (greedy
    farthest-point choice, starting from the solution nearest the mean direction)."""
    d = res.directions
    if d.shape[0] == 0:
        return []
    mean = d.mean(axis=0)
    chosen = [int(np.argmax(d @ mean))]
    dist = np.arccos(np.clip(d @ d[chosen[0]], -1.0, 1.0))
    while len(chosen) < min(count, d.shape[0]):
        k = int(np.argmax(dist))
        if dist[k] <= 0:
            break
        chosen.append(k)
        dist = np.minimum(dist, np.arccos(np.clip(d @ d[k], -1.0, 1.0)))
    return chosen


def plot_service_ball(
    res: SpatialDexterityResult,
    robot: Robot,
    path: str | Path,
    *,
    postures: int = 4,
    pixels: int = 400,
) -> str:
    """Write the service-ball figure of ``res`` to ``path``; returns the path."""
    from rtrkit.viz.plotting import backbone_points, pyplot, save

    plt = pyplot()
    fig = plt.figure(figsize=(15.5, 5.4))
    picks = pick_postures(res, postures)
    q = res.target_m
    fig.suptitle(
        f"{robot.name}: service ball at Q = ({q[0] * 1e3:g}, {q[1] * 1e3:g}, {q[2] * 1e3:g}) mm"
        f" — D_s = {100 * res.dexterity:.3f} % ({res.bins_hit} of {res.bins_total} bins of "
        f"about {res.bin_deg:g}°, {res.converged} solutions)"
    )
    edge = np.linspace(0, 2 * math.pi, 361)
    for i, (upper, name) in enumerate(((True, "+z"), (False, "−z"))):
        ax = fig.add_subplot(1, 3, i + 1)
        mask = _hit_mask(res, upper, pixels)
        ext = math.sqrt(2.0)
        img = np.where(mask, 1.0, np.nan)
        ax.imshow(
            img,
            origin="lower",
            extent=(-ext, ext, -ext, ext),
            cmap="Greens",
            vmin=0.0,
            vmax=1.4,
            interpolation="nearest",
        )
        ax.plot(ext * np.cos(edge), ext * np.sin(edge), color="#555555", lw=1)
        for deg in (30, 60):  # polar-angle circles from the centre axis
            rr = math.sqrt(2 * (1 - math.cos(math.radians(deg))))
            ax.plot(rr * np.cos(edge), rr * np.sin(edge), color="#bbbbbb", lw=0.6, ls=":")
            ax.text(rr * 0.72, rr * 0.72, f"{deg}°", color="#999999", fontsize=7)
        ax.plot([0], [0], marker="+", color="#555555", markersize=10)
        for c, k in enumerate(picks):
            d = res.directions[k]
            if (d[2] >= 0) == upper:
                xy = project_hemisphere(d, upper)
                ax.plot(
                    [xy[0]],
                    [xy[1]],
                    marker="o",
                    markersize=8,
                    markeredgecolor="black",
                    color=POSTURE_COLOURS[c % len(POSTURE_COLOURS)],
                    linestyle="none",
                )
        ax.set_aspect("equal")
        ax.set_xlim(-1.55, 1.55)
        ax.set_ylim(-1.55, 1.55)
        ax.set_xlabel("x (equal-area projection, rim √2: equator)")
        ax.set_ylabel("y (equal-area projection)")
        ax.set_title(f"tip z axis near base {name} (seen from +z; rim: equator)")
    ax3: Any = fig.add_subplot(1, 3, 3, projection="3d")
    for c, k in enumerate(picks):
        pts, joints = backbone_points(robot, res.solutions[k])
        col = POSTURE_COLOURS[c % len(POSTURE_COLOURS)]
        p = pts * 1e3
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], color=col, lw=2.2, label=f"solution {c + 1}")
        j = joints * 1e3
        ax3.scatter(j[:, 0], j[:, 1], j[:, 2], color=col, s=10)
        tip, z = p[-1], res.directions[k]
        arrow = 0.12 * robot.total_length_m * 1e3
        ax3.quiver(tip[0], tip[1], tip[2], *(arrow * z), color=col, linewidth=1.2)
    ax3.scatter(
        [q[0] * 1e3], [q[1] * 1e3], [q[2] * 1e3], marker="*", s=160, color="#d62728", label="Q"
    )
    # equal scales on the three axes, around the drawn postures and the target
    drawn = [backbone_points(robot, res.solutions[k])[0] * 1e3 for k in picks]
    allp = np.vstack([*drawn, np.zeros((1, 3)), np.array(q)[None, :] * 1e3])
    mid = 0.5 * (allp.min(axis=0) + allp.max(axis=0))
    half = 0.55 * float((allp.max(axis=0) - allp.min(axis=0)).max()) + 1.0
    ax3.set_xlim(mid[0] - half, mid[0] + half)
    ax3.set_ylim(mid[1] - half, mid[1] + half)
    ax3.set_zlim(mid[2] - half, mid[2] + half)
    ax3.set_box_aspect((1, 1, 1))
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.set_title("postures of a few solutions (arrow: tip z axis)")
    if picks:
        ax3.legend(loc="upper left", fontsize=8)
    else:
        ax3.text2D(0.2, 0.5, "no solution: Q is not reached", transform=ax3.transAxes)
    return str(save(fig, path))
