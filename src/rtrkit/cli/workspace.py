"""Workspace and dexterity commands: workspace, dexterity, dexterity-map, reproduce workspace/dexterity."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from rtrkit.cli._app import app, reproduce_app
from rtrkit.cli._common import (
    JsonOpt,
    RobotArg,
    console,
    err_console,
    get_robot,
    parse_length_m,
    print_json,
    table,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot


@contextlib.contextmanager
def progress_bar(description: str, *, enabled: bool = True) -> Iterator[Callable[[int, int], None]]:
    """A rich progress bar on stderr; yields ``update(done, total)``."""
    if not enabled:
        yield lambda done, total: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    ) as prog:
        task = prog.add_task(description, total=None)

        def update(done: int, total: int) -> None:
            prog.update(task, completed=done, total=total)

        yield update


def _step(text: str | None, robot: Robot) -> float:
    if text is None:
        return 1e-4 if robot.is_planar else 1e-3
    h = parse_length_m(text, what="--step")
    if not (h > 0):
        raise CommandError(f"--step {text!r}: the grid step must be > 0 (e.g. 0.1mm)")
    return h


@app.command("workspace")
def workspace_cmd(
    robot: RobotArg,
    compare: Annotated[
        list[str] | None,
        typer.Option(
            "--compare",
            help="also compute a TDR of the same robot, e.g. tdr:3,3 (joints per segment); repeatable",
        ),
    ] = None,
    step: Annotated[
        str | None, typer.Option("--step", help="grid step (default 0.1mm planar, 1mm spatial)")
    ] = None,
    converge: Annotated[
        float | None,
        typer.Option(
            "--converge",
            help="halve the step until the measure changes by less than this fraction, e.g. 0.005",
        ),
    ] = None,
    method: Annotated[
        str,
        typer.Option(
            "--method", help="auto | propagation (the paper's lemma) | sampling (brute force)"
        ),
    ] = "auto",
    samples: Annotated[
        int, typer.Option("--samples", help="configurations for --method sampling")
    ] = 2_000_000,
    seed: Annotated[int, typer.Option("--seed", help="random seed for sampling")] = 0,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="write the overlaid workspace figure")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Reachable workspace (area planar, volume spatial) on a grid, with TDR comparisons.

    Planar robots work in the base y-z plane. The measure is the area (volume) of the grid
    cells that the workspace meets; it converges linearly in the step (see --converge).
    """
    from rtrkit.analysis import workspace as ws
    from rtrkit.viz import analysis_plots as figs

    rb = get_robot(robot)
    h = _step(step, rb)
    others = [(spec, ws.parse_compare(rb, spec)) for spec in (compare or [])]
    results = []
    with progress_bar(f"workspace {rb.name}", enabled=not as_json) as upd:
        main = ws.workspace(
            rb, h, method=method, samples=samples, seed=seed, converge=converge, progress=upd
        )
        results.append(main)
        comps = []
        for spec, orb in others:
            m2 = method if (method != "propagation" or orb.is_planar) else "auto"
            res = ws.workspace(
                orb, main.step_m, method=m2, samples=samples, seed=seed, progress=upd
            )
            comps.append(ws.compare(main, res, spec))
    out = main.summary()
    out["compared"] = [
        {
            "label": c.label,
            **{
                k: v for k, v in c.result.summary().items() if k not in ("bbox_min_m", "bbox_max_m")
            },
            "fraction_of_rtr": c.fraction_of_rtr,
            "inside_fraction": c.inside_fraction,
            "cells_outside_rtr": c.cells_outside,
        }
        for c in comps
    ]
    if plot is not None:
        labels = [figs.label_for(main)] + [figs.label_for(c.result) for c in comps]
        out["plot"] = figs.plot_workspaces(
            [main] + [c.result for c in comps],
            labels,
            str(plot),
            title=f"{rb.name}: workspace (grid step {main.step_m * 1e3:g} mm)",
        )
    if as_json:
        print_json(out)
        return
    _print_workspace(main, comps, out)


def _print_workspace(main: Any, comps: list[Any], out: dict[str, Any]) -> None:
    planar = main.dim == 2
    unit, scale = ("mm²", 1e6) if planar else ("mm³", 1e9)
    rows = [
        (main.kind, main.measure * scale, main.cells.cells, 1.0, "-", main.method, main.seconds)
    ]
    for c in comps:
        rows.append(
            (
                c.result.kind,
                c.result.measure * scale,
                c.result.cells.cells,
                c.fraction_of_rtr,
                c.inside_fraction,
                c.result.method,
                c.result.seconds,
            )
        )
    name = "area" if planar else "volume"
    console.print(
        table(
            f"{main.robot}: workspace, grid step {main.step_m * 1e3:g} mm ({main.plane})",
            [
                "robot",
                f"{name} ({unit})",
                "cells",
                "fraction of RTR",
                "inside RTR",
                "method",
                "seconds",
            ],
            rows,
        )
    )
    lo, hi = main.cells.bbox_m()
    console.print(
        "bounding box: "
        + " × ".join(f"[{a * 1e3:.4g}, {b * 1e3:.4g}]" for a, b in zip(lo, hi, strict=True))
        + " mm"
    )
    if main.history:
        console.print(
            "refinements: "
            + ", ".join(f"{s * 1e3:g} mm → {v * scale:.6g}" for s, v in main.history)
            + f"; last change {main.rel_change:.3%}, extrapolated {main.extrapolated * scale:.6g} {unit}"
        )
    if "plot" in out:
        console.print(f"figure: {out['plot']}")


@reproduce_app.command("workspace")
def reproduce_workspace(
    out: Annotated[Path, typer.Option("--out", help="output folder for the figures")] = Path(
        "rtr-reproduce"
    ),
    step: Annotated[str, typer.Option("--step", help="planar grid step")] = "0.1mm",
    spatial_step: Annotated[str, typer.Option("--spatial-step", help="spatial voxel step")] = "1mm",
    spatial: Annotated[
        bool,
        typer.Option("--spatial/--no-spatial", help="also the spatial volume table and figure"),
    ] = True,
    as_json: JsonOpt = False,
) -> None:
    """The paper's workspace figure: planar-6, 2-segment and 3-segment TDRs inside the RTR."""
    from rtrkit.viz.analysis_plots import reproduce_workspace as run

    h = parse_length_m(step, what="--step")
    hs = parse_length_m(spatial_step, what="--spatial-step")
    with progress_bar("reproduce workspace", enabled=not as_json) as upd:
        data = run(out, step_m=h, spatial_step_m=hs if spatial else None, progress=upd)
    if as_json:
        print_json(data)
        return
    for part in data["parts"]:
        unit, scale, name = (
            ("mm²", 1e6, "area_m2") if "area_m2" in part["rtr"] else ("mm³", 1e9, "volume_m3")
        )
        rows = [(part["rtr"]["kind"], part["rtr"][name] * scale, 1.0, "-", part["rtr"]["method"])]
        for c in part["compared"]:
            rows.append(
                (
                    c["kind"],
                    c[name] * scale,
                    c["fraction_of_rtr"],
                    c["inside_fraction"],
                    c["method"],
                )
            )
        console.print(
            table(
                f"{part['robot']}: workspace, step {part['rtr']['step_m'] * 1e3:g} mm",
                [
                    "robot",
                    f"{name.split('_')[0]} ({unit})",
                    "fraction of RTR",
                    "inside RTR",
                    "method",
                ],
                rows,
            )
        )
        console.print(f"figure: {part['plot']}")


def _fmt_pct(v: float) -> str:
    return f"{100 * v:.2f}%" if math.isfinite(v) else "-"


# ---- dexterity -----------------------------------------------------------------------------------


def _parse_target(text: str) -> tuple[float, float, float]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != 3:
        raise CommandError(
            f"--target {text!r}: give X,Y,Z in the base frame, e.g. 0,-20mm,20mm (bare numbers: metres)"
        )
    x, y, z = (parse_length_m(p, what="--target") for p in parts)
    return x, y, z


def _parse_ints(text: str, what: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CommandError(f"{what} {text!r}: give joint counts per division, e.g. 2,2,2") from None


def _parse_floats(text: str, what: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CommandError(
            f"{what} {text!r}: give fractions of the length, e.g. 0.33,0.47,0.2"
        ) from None


def _interval_rows(res: Any) -> list[tuple[Any, ...]]:
    import numpy as np

    rows = [
        (k + 1, float(np.degrees(lo)), float(np.degrees(hi)), float(np.degrees(hi - lo)))
        for k, (lo, hi) in enumerate(res.intervals_rad)
    ]
    return rows


@app.command("dexterity")
def dexterity_cmd(
    robot: RobotArg,
    target: Annotated[
        str,
        typer.Option(
            "--target",
            help="target X,Y,Z in the base frame (metres, or with mm); planar robots: x = 0",
        ),
    ],
    divisions: Annotated[
        str | None,
        typer.Option("--divisions", help="k-division RTR: joints per division, e.g. 2,2,2"),
    ] = None,
    ratios: Annotated[
        str | None,
        typer.Option("--ratios", help="continuous divisions: length fractions, e.g. 0.33,0.47,0.2"),
    ] = None,
    method: Annotated[
        str, typer.Option("--method", help="auto | analytic (3 one-joint divisions) | contour")
    ] = "auto",
    resolution: Annotated[
        float | None,
        typer.Option(
            "--resolution",
            help="grid of the inner angles, degrees (default 0.5 for 3 angles, 4 for more)",
        ),
    ] = None,
    outer_resolution: Annotated[
        float | None,
        typer.Option(
            "--outer-resolution", help="grid of the outer angles (more than 3), degrees (default 8)"
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="write the service-arc figure with example postures"),
    ] = None,
    samples: Annotated[
        int, typer.Option("--samples", help="spatial robots: inverse-kinematics samples")
    ] = 200_000,
    bin_deg: Annotated[
        float, typer.Option("--bin", help="spatial robots: sphere bin size, degrees")
    ] = 3.0,
    as_json: JsonOpt = False,
) -> None:
    """D_p at a target: the service arc (intervals of tip heading) of a planar robot; for a spatial
    robot D_s, the sampled area of its service ball.

    Heading: angle of the tip z axis from the base +z axis, positive toward -y (the sum of the
    joint angles). Fewer than three independent angles: D_p = 0 and the directions are listed.
    """
    from rtrkit.analysis import dexterity as dx
    from rtrkit.viz import analysis_plots as figs

    rb = get_robot(robot)
    tgt = _parse_target(target)
    if not rb.is_planar:
        _spatial_dexterity(rb, tgt, samples, bin_deg, as_json)
        return
    divs = _parse_ints(divisions, "--divisions") if divisions else None
    rats = _parse_floats(ratios, "--ratios") if ratios else None
    m = (
        len(divs)
        if divs
        else (len(rats) if rats else (len(rb.segments) if rb.segments else rb.n_joints))
    )
    r_in, r_out = dx._default_res(m)
    with progress_bar(f"dexterity {rb.name}", enabled=not as_json) as upd:
        res = dx.dexterity(
            rb,
            tgt,
            divisions=divs,
            ratios=rats,
            method=method,
            resolution_deg=resolution or r_in,
            outer_resolution_deg=outer_resolution or r_out,
            progress=upd,
        )
    out = res.summary()
    if plot is not None:
        out["plot"] = figs.plot_service_arc([res], rb, str(plot))
    if as_json:
        print_json(out)
        return
    console.print(
        table(
            f"{rb.name} ({res.description}): service arc at Q = ({tgt[0] * 1e3:g}, {tgt[1] * 1e3:g}, {tgt[2] * 1e3:g}) mm",
            ["arc", "from_deg", "to_deg", "width_deg"],
            _interval_rows(res),
        )
    )
    if res.independent_angles < 3:
        import numpy as np

        console.print(
            "directions (deg): "
            + (", ".join(f"{v:.4f}" for v in np.degrees(res.directions_rad)) or "none: unreachable")
        )
    console.print(
        f"D_p = {100 * res.dexterity:.3f} %   method {res.method}, {res.independent_angles} independent angles, "
        f"resolution {out['resolution_deg']:g}°, residual {res.residual_m:.2g} m, {res.seconds:.2f} s"
    )
    console.print(
        "heading: tip z axis from base +z, positive toward -y (sum of joint angles)", style="dim"
    )
    if plot is not None:
        console.print(f"figure: {out['plot']}")


def _spatial_dexterity(
    rb: Robot, tgt: tuple[float, float, float], samples: int, bin_deg: float, as_json: bool
) -> None:
    from rtrkit.analysis import dexterity as dx

    if samples < 1 or not (0 < bin_deg <= 45):
        raise CommandError(
            f"--samples {samples} / --bin {bin_deg}: give samples >= 1 and a bin in (0, 45] degrees"
        )
    with progress_bar(f"service ball {rb.name}", enabled=not as_json) as upd:
        res = dx.spatial_dexterity(rb, tgt, samples=samples, bin_deg=bin_deg, progress=upd)
    out = res.summary()
    if as_json:
        print_json(out)
        return
    rows = [
        ("D_s", f"{100 * res.dexterity:.3f} %"),
        ("area", f"{res.area_sr:.4g} sr"),
        ("solutions", f"{res.converged} of {res.samples} samples"),
        ("bins hit", f"{res.bins_hit} of {res.bins_total} (about {res.bin_deg:g}°)"),
        ("residual", f"{res.residual_m:.2g} m"),
        ("seconds", f"{res.seconds:.2f}"),
    ]
    q = f"({tgt[0] * 1e3:g}, {tgt[1] * 1e3:g}, {tgt[2] * 1e3:g}) mm"
    console.print(table(f"{rb.name}: service ball at Q = {q}", ["field", "value"], rows))


@app.command("dexterity-map")
def dexterity_map_cmd(
    robot: RobotArg,
    target: Annotated[
        str, typer.Option("--target", help="target X,Y,Z in the base frame (x = 0)")
    ] = "0,-50mm,0",
    divisions: Annotated[
        int, typer.Option("--divisions", help="number of continuous divisions")
    ] = 3,
    samples: Annotated[
        int, typer.Option("--samples", help="ratio samples, uniform on the simplex")
    ] = 2000,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    resolution: Annotated[
        float, typer.Option("--resolution", help="inner angle grid, degrees")
    ] = 2.0,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="write the simplex colour map (3 divisions)")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """D_p over sampled division-length ratios (continuous, constant-curvature divisions)."""
    from rtrkit.analysis import dexterity as dx
    from rtrkit.viz import analysis_plots as figs

    rb = get_robot(robot)
    tgt = _parse_target(target)
    with progress_bar("dexterity map", enabled=not as_json) as upd:
        dm = dx.dexterity_map(
            rb,
            tgt,
            divisions=divisions,
            samples=samples,
            seed=seed,
            resolution_deg=resolution,
            progress=upd,
        )
    out = dm.summary()
    if plot is not None:
        out["plot"] = figs.plot_dexterity_map(dm, str(plot))
    if as_json:
        out["ratios"] = dm.ratios.tolist()
        out["dexterity_values"] = dm.dexterity.tolist()
        print_json(out)
        return
    best, dbest = dm.best
    console.print(
        table(
            f"{rb.name}: D_p over {samples} ratios of {divisions} divisions",
            ["field", "value"],
            [
                ("target (mm)", ", ".join(f"{v * 1e3:g}" for v in tgt)),
                ("max D_p", f"{100 * dbest:.3f} %"),
                ("at ratios", ":".join(f"{v:.3f}" for v in best)),
                ("mean D_p", f"{100 * out['mean_dexterity']:.3f} %"),
                ("ratios that reach the target", f"{100 * out['reachable_fraction']:.1f} %"),
                ("seconds", f"{dm.seconds:.2f}"),
            ],
        )
    )
    if plot is not None:
        console.print(f"figure: {out['plot']}")


@reproduce_app.command("dexterity")
def reproduce_dexterity(
    out: Annotated[Path, typer.Option("--out", help="output folder for the figures")] = Path(
        "rtr-reproduce"
    ),
    target: Annotated[
        str,
        typer.Option(
            "--target",
            help="the target (default: the paper's 'target 3' as reconstructed, see docs/workspace.md)",
        ),
    ] = "0,-50mm,0",
    max_divisions: Annotated[
        int, typer.Option("--max-divisions", help="table of max D_p for 3..this")
    ] = 6,
    as_json: JsonOpt = False,
) -> None:
    """The paper's dexterity analyses: 3-link TDR vs 3-division RTR, the ratio map, max D_p vs divisions."""
    from rtrkit.viz.analysis_plots import reproduce_dexterity as run

    tgt = _parse_target(target)
    with progress_bar("reproduce dexterity", enabled=not as_json) as upd:
        data = run(out, tgt, max_divisions=max_divisions, progress=upd)
    if as_json:
        print_json(data)
        return
    console.print(
        table(
            "comparison at three targets: 3-link 2-segment TDR vs 3-division RTR (planar-3)",
            ["target (mm)", "TDR D_p", "TDR directions (deg)", "RTR D_p", "RTR arcs"],
            [
                (
                    ", ".join(f"{v * 1e3:g}" for v in c["target_m"][1:]),
                    _fmt_pct(c["tdr"]["dexterity"]),
                    ", ".join(f"{v:.1f}" for v in c["tdr"]["directions_deg"]) or "-",
                    _fmt_pct(c["rtr"]["dexterity"]),
                    len(c["rtr"]["intervals_deg"]),
                )
                for c in data["comparison"]
            ],
        )
    )
    console.print(
        table(
            f"maximum D_p over division ratios at Q = {data['target_m']} m (planar-6, continuous divisions)",
            ["divisions", "max D_p", "paper", "best ratios", "seconds"],
            [
                (
                    r["divisions"],
                    _fmt_pct(r["max_dexterity"]),
                    r.get("paper", "-"),
                    ":".join(f"{v:.3f}" for v in r["best_ratios"]),
                    f"{r['seconds']:.1f}",
                )
                for r in data["max_table"]
            ],
        )
    )
    for k in ("comparison_plot", "map_plot", "examples_plot"):
        console.print(f"figure: {data[k]}")


# ---- scale-out sweeps ------------------------------------------------------------------------------


def _parse_range(text: str, what: str) -> list[float]:
    """``-30mm:30mm:5`` (start:stop:count) or a comma list of lengths -> metres."""
    import numpy as np

    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise CommandError(f"{what} {text!r}: give start:stop:count, e.g. -30mm:30mm:7")
        a, b = parse_length_m(parts[0], what=what), parse_length_m(parts[1], what=what)
        try:
            n = int(parts[2])
        except ValueError:
            raise CommandError(
                f"{what} {text!r}: the count {parts[2]!r} is not an integer"
            ) from None
        if n < 1:
            raise CommandError(f"{what} {text!r}: the count must be >= 1")
        return [float(v) for v in np.linspace(a, b, n)]
    return [parse_length_m(p, what=what) for p in text.split(",") if p.strip()]


# The Dask options shared by the sweep commands (atlas, design-sweep).
SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", help="Dask scheduler address (default: a local cluster)"),
]
SerialOpt = Annotated[bool, typer.Option("--serial", help="run in this process, without Dask")]
WorkersOpt = Annotated[int | None, typer.Option("--workers", help="local cluster workers")]


def _scheduler(scheduler: str | None, serial: bool) -> str:
    if serial and scheduler:
        raise CommandError("give either --serial or --scheduler ADDRESS, not both")
    return "serial" if serial else (scheduler or "local")


@app.command("atlas")
def atlas_cmd(
    robot: RobotArg,
    y: Annotated[
        str, typer.Option("--y", help="target y values: start:stop:count or a list")
    ] = "-40mm:0mm:5",
    z: Annotated[
        str, typer.Option("--z", help="target z values: start:stop:count or a list")
    ] = "0mm:50mm:6",
    divisions: Annotated[
        str, typer.Option("--divisions", help="division counts, e.g. 3,4,5,6")
    ] = "3,4,5,6",
    mode: Annotated[
        str,
        typer.Option(
            "--mode", help="equal (equal continuous divisions) | joints (equal joint counts)"
        ),
    ] = "equal",
    scheduler: SchedulerOpt = None,
    serial: SerialOpt = False,
    workers: WorkersOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Dexterity atlas: D_p over a grid of targets (x = 0) for each division count, on Dask."""
    from rtrkit.analysis.sweep import dexterity_atlas

    rb = get_robot(robot)
    ys, zs = _parse_range(y, "--y"), _parse_range(z, "--z")
    ks = _parse_ints(divisions, "--divisions")
    with progress_bar("atlas", enabled=not as_json) as upd:
        at = dexterity_atlas(
            rb,
            ys,
            zs,
            ks,
            mode=mode,
            scheduler=_scheduler(scheduler, serial),
            workers=workers,
            progress=upd,
        )
    if as_json:
        print_json(at.summary())
        return
    for i, k in enumerate(at.divisions):
        rows = [
            (f"{zs[j] * 1e3:g}", *[_fmt_pct(float(at.dexterity[i, a, j])) for a in range(len(ys))])
            for j in range(len(zs) - 1, -1, -1)
        ]
        console.print(
            table(
                f"{rb.name}: D_p, {k} divisions ({mode}); columns y (mm), rows z (mm)",
                ["z \\ y"] + [f"{v * 1e3:g}" for v in ys],
                rows,
            )
        )


@app.command("design-sweep")
def design_sweep_cmd(
    robot: Annotated[
        str, typer.Argument(help="robot whose stiffness and hole radius are kept")
    ] = "planar-6",
    joints: Annotated[str, typer.Option("--joints", help="joint counts, e.g. 4,6,8")] = "4,6,8",
    limit: Annotated[
        str, typer.Option("--limit", help="joint ranges ± in degrees, e.g. 45,54,60")
    ] = "45,54,60",
    pitch: Annotated[str, typer.Option("--pitch", help="link pitches, e.g. 8mm,10mm")] = "10mm",
    step: Annotated[str, typer.Option("--step", help="grid step")] = "0.4mm",
    scheduler: SchedulerOpt = None,
    serial: SerialOpt = False,
    workers: WorkersOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Design sweep: workspace area of planar RTRs over joint count × range × pitch, on Dask."""
    from rtrkit.analysis.sweep import design_sweep

    rb = get_robot(robot)
    ns = _parse_ints(joints, "--joints")
    lims = _parse_floats(limit, "--limit")
    ps = [parse_length_m(p, what="--pitch") for p in pitch.split(",") if p.strip()]
    with progress_bar("design sweep", enabled=not as_json) as upd:
        rows = design_sweep(
            rb,
            ns,
            lims,
            ps,
            step_m=parse_length_m(step, what="--step"),
            scheduler=_scheduler(scheduler, serial),
            workers=workers,
            progress=upd,
        )
    if as_json:
        print_json({"rows": rows})
        return
    console.print(
        table(
            "workspace area over designs (planar RTR)",
            ["joints", "limit_deg", "pitch_mm", "area_mm2", "length_mm"],
            [
                (
                    r["n_joints"],
                    r["limit_deg"],
                    r["pitch_m"] * 1e3,
                    r["area_m2"] * 1e6,
                    r["length_m"] * 1e3,
                )
                for r in rows
            ],
        )
    )
