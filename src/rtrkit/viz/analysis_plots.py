"""Figures of the analysis layer: workspaces, service arcs, dexterity maps, tip stiffness.

The computations are in :mod:`rtrkit.analysis` and :mod:`rtrkit.model.stiffness`; this module
only draws them (and runs the paper's workspace / dexterity reproductions, which are figures).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.analysis.dexterity_maps import (
    PAPER_MAX_DP,
    PAPER_TARGET_M,
    DexterityMap,
    dexterity_map,
    max_dexterity_sequence,
    planar3,
)
from rtrkit.analysis.divisions import Progress, backbone_yz, divisions_of, forward
from rtrkit.analysis.heading_intervals import TWO_PI, _wrap
from rtrkit.analysis.planar_dexterity import HEADING_CONVENTION, DexterityResult, dexterity
from rtrkit.analysis.workspace import (
    PAPER_COLOURS,
    WorkspaceResult,
    compare,
    parse_compare,
    workspace,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.model.stiffness import PatternStiffness

FloatArray = NDArray[np.float64]


def pattern_label(row: PatternStiffness) -> str:
    """A lock pattern's name with its locked joints by number (``every other locked`` is
    joints 3, 4, 7 on paper-prototype) and the count of free joints."""
    locked = ",".join(str(j) for j in sorted(row.locks_deg)) or "none"
    return f"{row.name}\nlocked: {locked}\n({row.n_free} free)"


def plot_stiffness(robot: Robot, rows: Sequence[PatternStiffness], path: str) -> str:
    """Bar chart (log scale) of the translational directional stiffness per pattern."""
    from rtrkit.viz.plotting import pyplot, save

    plt = pyplot()
    trans = [i for i, lab in enumerate(rows[0].labels) if not lab.startswith("rot")]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.5 * len(rows) + 2), 4.6))
    width = 0.8 / len(trans)
    finite = [
        r.directional_stiffness[i]
        for r in rows
        for i in trans
        if np.isfinite(r.directional_stiffness[i])
    ]
    top = max(finite) * 3 if finite else 1.0
    colors = ["#1b9e77", "#d95f02", "#7570b3"]
    for c, i in enumerate(trans):
        xs = np.arange(len(rows)) + (c - (len(trans) - 1) / 2) * width
        vals = np.array([r.directional_stiffness[i] for r in rows])
        shown = np.where(np.isfinite(vals), vals, top)
        bars = ax.bar(xs, shown, width, label=f"along {rows[0].labels[i]}", color=colors[c % 3])
        for b, v in zip(bars, vals, strict=True):
            if not np.isfinite(v):
                b.set_hatch("//")
                ax.text(
                    b.get_x() + b.get_width() / 2,
                    top,
                    "rigid",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(rows)))
    ax.set_xticklabels([pattern_label(r) for r in rows], fontsize=8)
    ax.set_xlabel("lock pattern (joints locked, by number)")
    ax.set_ylabel("tip stiffness 1/C_ii (N/m)")
    ax.set_title(f"{robot.name}: tip stiffness by lock pattern")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return str(save(fig, path))


FILL_ALPHA = 0.3  # workspace fills: translucent, so that overlaps stay visible
OUTLINE_STYLES: list[Any] = ["-", "--", ":", "-."]


def colour_for(result: WorkspaceResult) -> str:
    if result.kind == "RTR":
        return PAPER_COLOURS["RTR"]
    nseg = result.kind.count(",") + 1
    return PAPER_COLOURS.get(nseg, "#8c564b")


def label_for(result: WorkspaceResult) -> str:
    kind = result.kind.partition(", ")[0]  # "RTR, joints 1..4 locked ..." keeps its tag
    if kind.startswith("TDR ["):
        seg, _, rest = result.kind[4:].partition("]")
        nseg = seg.count(",") + 1
        return f"{nseg}-segment TDR {seg}]{rest}"
    return result.kind


def plot_workspaces(
    results: Sequence[WorkspaceResult],
    labels: Sequence[str],
    path: str,
    *,
    title: str | None = None,
    colours: Sequence[str] | None = None,
) -> str:
    """Planar: overlay the occupied cells (largest first) in distinct colours with a legend.

    Spatial: three maximum projections (y-z, x-z, x-y) of each voxel set, overlaid.
    """
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch

    from rtrkit.viz.plotting import pyplot, save

    plt = pyplot()
    colours = list(colours) if colours else [colour_for(r) for r in results]
    order = np.argsort([-r.measure for r in results])
    dim = results[0].dim
    names = results[0].plane.split("-") if dim == 2 else ["x", "y", "z"]
    panels = [(0, 1)] if dim == 2 else [(1, 2), (0, 2), (0, 1)]
    fig, axs = plt.subplots(
        1, len(panels), figsize=(6.0 * len(panels), 7.0 if dim == 2 else 6.0), squeeze=False
    )
    lo = np.min([r.cells.bbox_m()[0] for r in results], axis=0)
    hi = np.max([r.cells.bbox_m()[1] for r in results], axis=0)
    h = results[0].step_m
    for ax, (ih, iv) in zip(axs[0], panels, strict=True):
        for rank, i in enumerate(order):
            r = results[i]
            occ = r.cells.occupied
            if dim == 3:
                other = ({0, 1, 2} - {ih, iv}).pop()
                occ = occ.any(axis=other)
            # translucent fills and solid outlines (one line style per robot), so that the
            # regions stay visible through each other: which contains which shows
            img = np.zeros((*occ.shape, 4))
            img[occ] = to_rgba(colours[int(i)], alpha=FILL_ALPHA)
            o = np.array(r.cells.origin) * r.step_m
            ext = [
                o[ih] * 1e3,
                (o[ih] + occ.shape[0] * h) * 1e3,
                o[iv] * 1e3,
                (o[iv] + occ.shape[1] * h) * 1e3,
            ]
            ax.imshow(
                np.transpose(img, (1, 0, 2)),
                origin="lower",
                extent=tuple(ext),
                interpolation="nearest",
                zorder=1 + rank,
            )
            padded = np.pad(occ.astype(float), 1)
            cx = (o[ih] + (np.arange(padded.shape[0]) - 0.5) * h) * 1e3
            cy = (o[iv] + (np.arange(padded.shape[1]) - 0.5) * h) * 1e3
            ax.contour(
                cx,
                cy,
                padded.T,
                levels=[0.5],
                colors=[colours[int(i)]],
                linewidths=1.6,
                linestyles=[OUTLINE_STYLES[int(i) % len(OUTLINE_STYLES)]],
                zorder=10 + rank,
            )
        ax.set_xlim(lo[ih] * 1e3 - 2, hi[ih] * 1e3 + 2)
        ax.set_ylim(lo[iv] * 1e3 - 2, hi[iv] * 1e3 + 2)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{names[ih]} (mm)")
        ax.set_ylabel(f"{names[iv]} (mm)")
        ax.grid(True, alpha=0.3, zorder=0)
        if dim == 3:
            ax.set_title(f"{names[ih]}-{names[iv]} projection", fontsize=10)
        ax.plot([0], [0], marker="s", color="black", markersize=6, zorder=20)
    mname = "area" if dim == 2 else "volume"
    unit = "mm²" if dim == 2 else "mm³"
    scale = 1e6 if dim == 2 else 1e9
    handles: list[Any] = [
        Patch(
            facecolor=to_rgba(colours[i], alpha=FILL_ALPHA),
            edgecolor=colours[i],
            linewidth=1.6,
            linestyle=OUTLINE_STYLES[i % len(OUTLINE_STYLES)],
            label=f"{labels[i]}: {mname} {results[i].measure * scale:.5g} {unit}",
        )
        for i in range(len(results))
    ]
    from matplotlib.lines import Line2D

    handles.append(Line2D([], [], marker="s", color="black", linestyle="none", label="base origin"))
    fig.suptitle(title or f"workspace, grid step {h * 1e3:g} mm")
    fig.tight_layout(rect=(0, 0.06 + 0.045 * len(handles) if dim == 2 else 0.2, 1, 1))
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=1 if dim == 2 else 2,
        fontsize=9,
        framealpha=0.9,
        title="translucent fill, outline: each region (an outline inside a fill: contained)",
        title_fontsize=8,
    )
    return str(save(fig, path, layout=False))


def compare_report(
    robot: Robot,
    specs: Sequence[str],
    step_m: float,
    path: str | None,
    *,
    samples: int = 2_000_000,
    progress: Progress = None,
) -> dict[str, Any]:
    """The workspace of ``robot`` and of the TDRs ``specs`` (``tdr:3,3``), optionally a figure."""
    main = workspace(robot, step_m, progress=progress)
    comps = [
        compare(
            main, workspace(parse_compare(robot, s), step_m, samples=samples, progress=progress), s
        )
        for s in specs
    ]
    out: dict[str, Any] = {
        "robot": robot.name,
        "rtr": main.summary(),
        "compared": [c.summary() for c in comps],
    }
    if path is not None:
        res = [main] + [c.result for c in comps]
        labels = [label_for(r) for r in res]
        out["plot"] = plot_workspaces(
            res,
            labels,
            path,
            title=f"{robot.name}: workspaces, grid step {step_m * 1e3:g} mm",
        )
    return out


def reproduce_workspace(
    out_dir: Any,
    *,
    step_m: float = 1e-4,
    spatial_step_m: float | None = 1e-3,
    progress: Progress = None,
) -> dict[str, Any]:
    """planar-6 (RTR, TDR [3, 3], TDR [2, 2, 2]) and optionally spatial-7 (RTR, TDR [4, 3], [3, 2, 2])."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    parts = [
        compare_report(
            Robot.load("planar-6"),
            ["tdr:3,3", "tdr:2,2,2"],
            step_m,
            str(out / "workspace-planar-6.png"),
            progress=progress,
        )
    ]
    if spatial_step_m is not None:
        parts.append(
            compare_report(
                Robot.load("spatial-7"),
                ["tdr:4,3", "tdr:3,2,2"],
                spatial_step_m,
                str(out / "workspace-spatial-7.png"),
                samples=4_000_000,
                progress=progress,
            )
        )
    return {"parts": parts}


def _example_postures(res: DexterityResult, count: int = 4) -> list[tuple[FloatArray, float]]:
    sols, hs = res.solutions, res.solution_headings_rad
    if sols.shape[0] == 0:
        return []
    start = res.intervals_rad[0, 0] if res.intervals_rad.shape[0] else -math.pi
    order = np.argsort((hs - start) % TWO_PI)
    picks = np.unique(np.linspace(0, order.size - 1, min(count, order.size)).astype(int))
    return [(sols[order[i]], float(hs[order[i]])) for i in picks]


def _dp_text(res: Any) -> str:
    """D_p, and why it is 0 where it is: Q out of reach, or (fewer than 3 divisions, e.g. a
    2-segment TDR) Q reached at finitely many headings, which span no arc."""
    dp = f"D_p = {100 * res.dexterity:.2f} %"
    if len(res.intervals_rad) or res.dexterity > 0:
        return dp
    k = len(res.directions_rad)
    if k:
        m = len(res.divisions)
        heads = "heading" if k == 1 else "headings"
        return f"{dp}: {k} isolated {heads} (dots)\n({m} divisions: finitely many, no arc)"
    if res.solutions.shape[0] > 0:
        return f"{dp}: Q reached, no arc of headings"
    return f"{dp}: Q is unreachable"


def plot_service_arc(
    results: Sequence[DexterityResult],
    robot: Robot,
    path: str,
    *,
    labels: Sequence[str] | None = None,
    postures: int = 4,
    title: str | None = None,
    overlay: Sequence[DexterityResult] | None = None,
) -> str:
    """The service arc(s) on a ring around the target, with example postures that reach it.

    A heading φ is drawn at ``Q − ρ dir(φ)``: where the tip's last stretch comes from.
    """
    from rtrkit.viz.plotting import pyplot, save

    plt = pyplot()
    ncol = 2 if len(results) == 4 else min(len(results), 3)
    nrow = math.ceil(len(results) / ncol)
    fig, axg = plt.subplots(nrow, ncol, figsize=(5.6 * ncol, 5.8 * nrow), squeeze=False)
    axs = [list(axg.ravel())[: len(results)]]
    for extra in list(axg.ravel())[len(results) :]:
        extra.axis("off")
    colours = ["#3eb489"]
    reach = robot.total_length_m * 1e3
    for ax, res, i in zip(axs[0], results, range(len(results)), strict=True):
        qy, qz = res.target_m[1] * 1e3, res.target_m[2] * 1e3
        rho = 0.22 * reach
        circle = np.linspace(0, TWO_PI, 361)
        ax.plot(
            qy + rho * np.cos(circle),
            qz + rho * np.sin(circle),
            color="#bbbbbb",
            lw=1,
            ls="--",
            label="service ring",
        )
        col = colours[0]
        for k, (lo, hi) in enumerate(res.intervals_rad):
            phi = np.linspace(lo, hi, max(2, int((hi - lo) / 0.01)))
            ax.plot(
                qy + rho * np.sin(phi),
                qz - rho * np.cos(phi),
                color=col,
                lw=6,
                solid_capstyle="butt",
                label="service arc" if k == 0 else None,
                zorder=6,
            )
        for k, phi in enumerate(res.directions_rad):
            ax.plot(
                [qy + rho * math.sin(phi)],
                [qz - rho * math.cos(phi)],
                marker="o",
                color=col,
                markersize=8,
                linestyle="none",
                label="approach directions" if k == 0 else None,
            )
        if overlay is not None:
            ov = overlay[i]
            for k, phi in enumerate(ov.directions_rad):
                ax.plot(
                    [qy + rho * math.sin(phi)],
                    [qz - rho * math.cos(phi)],
                    marker="o",
                    color="#d62728",
                    markersize=9,
                    linestyle="none",
                    label=f"{ov.description}: directions" if k == 0 else None,
                    zorder=7,
                )
            for q, _ in _example_postures(ov, 2):
                pts = backbone_yz(ov.divisions, robot.d3, q) * 1e3
                ax.plot(pts[:, 0], pts[:, 1], color="#d62728", lw=1.5, ls="--", alpha=0.8)
        cmap = plt.get_cmap("plasma")
        ex = _example_postures(res, postures)
        for j, (q, head) in enumerate(ex):
            pts = backbone_yz(res.divisions, robot.d3, q) * 1e3
            c = cmap(0.15 + 0.7 * j / max(len(ex) - 1, 1))
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                color=c,
                lw=2,
                alpha=0.9,
                label=f"posture, heading {math.degrees(_wrap(np.array(head))):.1f}°",
            )
            if res.divisions and res.divisions[0].kind == "joints":
                ax.plot(pts[2:-1, 0], pts[2:-1, 1], "o", color=c, markersize=3.5)
        ax.plot(
            [qy], [qz], marker="*", color="black", markersize=13, linestyle="none", label="target Q"
        )
        w = 2.5 * robot.r * 1e3
        ax.plot([-w, w], [0, 0], color="black", lw=4)
        ax.set_aspect("equal")
        ax.set_xlim(-reach * 1.05, reach * 1.05)
        ax.set_ylim(-reach * 0.6, reach * 1.1)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("y (mm)")
        ax.set_ylabel("z (mm)")
        name = labels[i] if labels else res.description
        ax.set_title(f"{name}\n{_dp_text(res)}", fontsize=10)
        # the legend goes to the lower corner away from the target
        ax.legend(loc="lower right" if qy < 0 else "lower left", fontsize=7, framealpha=0.9)
    fig.suptitle(
        title
        or f"{robot.name}: service arc at Q = ({res.target_m[1] * 1e3:g}, {res.target_m[2] * 1e3:g}) mm"
    )
    save(fig, path)
    return str(path)


def plot_dexterity_map(dmap: DexterityMap, path: str, *, title: str | None = None) -> str:
    """Three-division ratios on the simplex, coloured by D_p (yellow: many directions)."""
    from rtrkit.viz.plotting import pyplot, save

    plt = pyplot()
    if dmap.ratios.shape[1] != 3:
        raise CommandError(f"the simplex map needs 3 divisions; got {dmap.ratios.shape[1]}")
    r = dmap.ratios
    x = r[:, 1] + 0.5 * r[:, 2]
    y = (math.sqrt(3) / 2) * r[:, 2]
    fig, ax = plt.subplots(figsize=(7.0, 6.2))
    order = np.argsort(dmap.dexterity)
    sc = ax.scatter(
        x[order], y[order], c=100 * dmap.dexterity[order], cmap="viridis", s=14, edgecolors="none"
    )
    tri = np.array([[0, 0], [1, 0], [0.5, math.sqrt(3) / 2], [0, 0]])
    ax.plot(tri[:, 0], tri[:, 1], color="black", lw=1)
    best, dbest = dmap.best
    ax.plot(
        [best[1] + 0.5 * best[2]],
        [(math.sqrt(3) / 2) * best[2]],
        marker="*",
        color="red",
        markersize=16,
        linestyle="none",
        label=f"max D_p {100 * dbest:.2f} % at " + ":".join(f"{v:.2f}" for v in best),
    )
    for t in (0.2, 0.4, 0.6, 0.8):  # grid lines of constant ratio
        for a, b in (
            ((t, 1 - t, 0), (t, 0, 1 - t)),
            ((1 - t, t, 0), (0, t, 1 - t)),
            ((1 - t, 0, t), (0, 1 - t, t)),
        ):
            pa = (a[1] + 0.5 * a[2], math.sqrt(3) / 2 * a[2])
            pb = (b[1] + 0.5 * b[2], math.sqrt(3) / 2 * b[2])
            ax.plot([pa[0], pb[0]], [pa[1], pb[1]], color="#999999", lw=0.5, alpha=0.6)
    ax.text(-0.03, -0.05, "division 1 (proximal) = 1", ha="left", va="top", fontsize=9)
    ax.text(1.03, -0.05, "division 2 = 1", ha="right", va="top", fontsize=9)
    ax.text(
        0.5,
        math.sqrt(3) / 2 + 0.03,
        "division 3 (distal) = 1",
        ha="center",
        va="bottom",
        fontsize=9,
    )
    ax.set_aspect("equal")
    ax.set_xlim(-0.08, 1.08)
    ax.set_ylim(-0.12, 1.0)
    ax.axis("off")
    fig.colorbar(sc, ax=ax, shrink=0.75, label="D_p (%)")
    ax.legend(loc="upper right", fontsize=8)
    q = dmap.target_m
    ax.set_title(
        title
        or f"{dmap.robot}: D_p over {r.shape[0]} three-division ratios, Q = "
        f"({q[1] * 1e3:g}, {q[2] * 1e3:g}) mm",
        fontsize=10,
    )
    save(fig, path)
    return str(path)


def reproduce_dexterity(
    out_dir: Any,
    target_m: Sequence[float] = PAPER_TARGET_M,
    *,
    max_divisions: int = 6,
    progress: Progress = None,
) -> dict[str, Any]:
    """Service arcs of a 3-link TDR [2, 1] vs the 3-joint RTR at three targets; the 3-division ratio
    map (2000 samples) at ``target_m`` with four example ratios; max D_p for 3..max_divisions."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p3 = planar3()
    tdr = p3.as_tdr([2, 1])
    # three targets reached by the TDR (so that it has directions to compare): its tips at these angles
    tdr_angles = np.radians([[20.0, -30.0], [-30.0, 45.0], [35.0, 50.0]])
    tdr_divs = divisions_of(tdr)
    ty, tz, _ = forward(tdr_divs, (0.0, p3.d3), tdr_angles)
    comp, rtr_res, tdr_res = [], [], []
    for y, z in zip(ty, tz, strict=True):
        t = (0.0, float(y), float(z))
        r1 = dexterity(p3, t)
        r2 = dexterity(tdr, t)
        rtr_res.append(r1)
        tdr_res.append(r2)
        comp.append({"target_m": list(t), "rtr": r1.summary(), "tdr": r2.summary()})
    comp_plot = plot_service_arc(
        rtr_res,
        p3,
        str(out / "dexterity-comparison.png"),
        overlay=tdr_res,
        labels=[f"target {i + 1}: 3-joint RTR vs TDR [2, 1]" for i in range(3)],
        title="planar-3: service arcs of the RTR (arcs) and the 2-segment TDR (dots)",
    )
    rb = Robot.load("planar-6")
    dm = dexterity_map(rb, target_m, divisions=3, samples=2000, progress=progress)
    map_plot = plot_dexterity_map(dm, str(out / "dexterity-map.png"))
    # four exemplary ratios: the best and three quantiles of the reachable ones
    order = np.argsort(dm.dexterity)
    reach = order[dm.dexterity[order] > 0]
    picks = (
        [reach[int(f * (reach.size - 1))] for f in (0.25, 0.5, 0.85)] + [order[-1]]
        if reach.size
        else []
    )
    ex = [dexterity(rb, target_m, ratios=list(dm.ratios[i])) for i in picks]
    ex_plot = plot_service_arc(
        ex,
        rb,
        str(out / "dexterity-examples.png"),
        labels=["ratios " + ":".join(f"{v:.2f}" for v in dm.ratios[i]) for i in picks],
        title="planar-6, three continuous divisions: example ratios from the map",
    )
    table = []
    for mx in max_dexterity_sequence(rb, target_m, range(3, max_divisions + 1), progress=progress):
        k = mx.divisions
        row = mx.summary()
        if k in PAPER_MAX_DP:
            row["paper"] = f"{PAPER_MAX_DP[k]:.2f}%"
        table.append(row)
    return {
        "target_m": list(dm.target_m),
        "target_note": "the paper's target 3 is not given; the default is reconstructed from its "
        "three-division facts (see PAPER_TARGET_M, docs/workspace.md)",
        "comparison": comp,
        "map": dm.summary(),
        "examples": [e.summary() for e in ex],
        "max_table": table,
        "comparison_plot": comp_plot,
        "map_plot": map_plot,
        "examples_plot": ex_plot,
        "heading_convention": HEADING_CONVENTION,
    }
